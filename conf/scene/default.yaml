# @package _global_
# Default scene: 300 packed floes (concentration 0.9) in a periodic 100 km box
# for 3 h, under a uniform 10 m/s wind over four ocean gyres, with contacts.
defaults:
  - override /ocean: gyres
  - override /atmos: westerly
  - override /integrator: verlet
run:
  dt: 3.0           # s, the largest step; substeps=auto splits a step when contacts need it
  substeps: auto
  steps: 3600
domain:
  north: {type: periodic}
  south: {type: periodic}
  east: {type: periodic}
  west: {type: periodic}
floes:
  count: 300
  concentration: 0.9
output:
  every: 200
