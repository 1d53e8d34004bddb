# @package _global_
# Free drift of floes in a channel: wind along x, periodic east-west, open north-south.
defaults:
  - override /atmos: westerly
run:
  steps: 720
domain:
  north: {type: open}
  south: {type: open}
  east: {type: periodic}
  west: {type: periodic}
