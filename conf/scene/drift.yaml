# @package _global_
# Free drift of floes in a channel: wind along x, periodic east-west, open north-south.
run:
  steps: 720
domain:
  north: {type: open}
  south: {type: open}
  east: {type: periodic}
  west: {type: periodic}
atmos:
  u: 10.0
  v: 2.0
