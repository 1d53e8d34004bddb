# Velocity Verlet (kick-drift-kick) with a second-order velocity predictor for drag and friction:
# second order for forced drift, bounded energy for contacts.
plugin: verlet
every: 1
