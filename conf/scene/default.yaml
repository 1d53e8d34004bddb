# @package _global_
# Default scene: 200 floes drifting for 4 h in a periodic 100 km box, under a
# uniform 10 m/s wind over four ocean gyres.
defaults:
  - override /ocean: gyres
run:
  dt: 10.0
  steps: 1440
domain:
  north: {type: periodic}
  south: {type: periodic}
  east: {type: periodic}
  west: {type: periodic}
floes:
  count: 200
  concentration: 0.7
atmos:
  u: 10.0
  v: 0.0
output:
  every: 60
