# Four counter-rotating gyres filling the domain (winter experiment).
field: gyres
speed: 0.1     # m/s
