# @package _global_
# Subzero.jl's shear-flow benchmark (examples/shear_flow.jl): a doubly periodic
# 100 km box at concentration 0.75, floes 0.25 m thick, no wind, an ocean jet along
# x rising from 0 at the south side to 0.5 m/s mid-box and back to 0 at the north
# side, dt = 20 s, 2000 steps, collisions on.  The published floe counts:
#
#   floesim scene=shear_flow                                   # 50 floes
#   floesim scene=shear_flow floes.count=1000 collision.E=4.7e6
#
# Subzero.jl sets E = 1.5e3 (mean sqrt(A) + min sqrt(A)) Pa from the field:
# 2.6e7 Pa for our 50-floe field, 4.7e6 Pa for the 1000-floe one (seed 0).
# Compare wall time per step, not trajectories (different floe fields and drag
# quadrature: Subzero.jl samples sub-grid points, we use `drag.quadrature`).
defaults:
  - override /ocean: jet
  - override /atmos: none
  - override /integrator: verlet
run:
  dt: 20.0          # Subzero.jl's step, the largest taken
  substeps: auto    # at a fixed 20 s the contact bound was exceeded on 16 % (50 floes) / 35 % (1000) of steps
  steps: 2000
output:
  every: 50
domain:
  x0: 0.0
  x1: 100000.0
  y0: 0.0
  y1: 100000.0
  north: {type: periodic}
  south: {type: periodic}
  east: {type: periodic}
  west: {type: periodic}
floes:
  count: 50
  concentration: 0.75
  h: 0.25      # m
ocean:
  speed: 0.5   # m/s at mid-box
collision:
  E: 2.6e7     # Pa, Subzero.jl's formula for the 50-floe field
