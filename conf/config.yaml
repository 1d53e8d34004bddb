# floesim top-level config.  Core sections are checked against floesim.config;
# each process named in `pipeline` is a config group whose file names its plugin.
defaults:
  - _self_
  - drag: quadratic
  - collision: default
  - stress_history: exponential
  - grid: default
  - integrator: ab2
  - boundaries: domain
  - fracture: none
  - corner_grinding: none
  - welding: none
  - ridging: none
  - thermo: none
  - packing: none
  - simplification: none
  - small_floes: none
  - ocean: uniform
  - atmos: uniform
  - scene: default

# Processes, in the order their hooks run within each phase of a step.  A process
# whose group is `none` (e.g. fracture=none, the default) is skipped and costs
# nothing; `fracture=default` turns it on in this place of the order.
pipeline: [drag, collision, integrator, boundaries, stress_history,
           fracture, corner_grinding, welding, ridging, thermo, packing, simplification, small_floes,
           grid]

run:
  dt: 10.0          # s
  steps: 1000
  seed: 0
  substeps: 1       # force/integration sub-steps per step, or auto (fewest within the stable bound)
  max_substeps: 1000  # substeps=auto stops the run (InstabilityError) rather than take more
  max_speed: 10.0   # m/s: a faster floe stops the run (instability guard)
  progress: null    # null: progress bar only on a terminal

output:
  path: null        # null: <hydra run dir>/floesim.zarr
  every: 10         # steps between records
  buffer: 10        # records buffered between writes
  overwrite: true

domain:
  x0: -50000.0
  x1: 50000.0
  y0: -50000.0
  y1: 50000.0
  north: {type: wall, velocity: 0.0}
  south: {type: wall, velocity: 0.0}
  east: {type: wall, velocity: 0.0}
  west: {type: wall, velocity: 0.0}

ice:
  density: 920.0    # kg/m3

floes:
  source: null      # GeoJSON FeatureCollection in model metres; null: Voronoi field
  count: 200
  concentration: 0.7
  h: 1.0            # m
  h_std: 0.0        # m
  u: 0.0
  v: 0.0
  relax: 0         # Lloyd iterations of the Voronoi seeds (rounder floes, no slivers)

coast:
  source: null      # GeoJSON FeatureCollection of static coast/island polygons (model metres)
