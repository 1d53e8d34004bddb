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
  steps: 1000       # total steps of the run, counted from t = 0 (a resumed run finishes at it)
  seed: 0           # seed of every random stream (floe field, Monte-Carlo points, processes)
  substeps: 1       # force/integration sub-steps per step, or auto (fewest within the stable bound)
  max_substeps: 1000  # substeps=auto stops the run (InstabilityError) rather than take more
  substeps_headroom: 0.9   # substeps=auto keeps dt / n within this fraction of the bound (contacts deepen within a step)
  max_speed: 10.0   # m/s: a faster floe stops the run (instability guard)
  progress: null    # null: progress bar only on a terminal
  verbose: false    # print the pipeline table and the sub-step counts (floesim -v is the same)
  resume: null      # checkpoint file to continue (run.steps stays the total step count)
  # Checkpoints (continue a killed run with run.resume=<file>): every checkpoint_wall seconds of
  # wall time and every checkpoint_every steps, whichever comes first.  Each replaces the file
  # only once it is complete; the one before is kept as <file>.prev.  A run that writes no store
  # (output=False in Python) checkpoints only with checkpoint_path set.
  checkpoint_every: 0    # steps between checkpoints (0: none)
  checkpoint_wall: 600   # s of wall time between checkpoints (0: none)
  checkpoint_path: null  # null: beside the store (<store stem>.ckpt)
  threads: null     # numba threads for the parallel kernels; null: numba's default (all cores)
  sort_every: 100   # steps between Z-order sorts of the floe rows (faster contacts on large scenes); 0: never
  sort_min_floes: 2000  # scenes with fewer floes keep their row order (their data fits the cache anyway)

output:
  path: null        # null: <hydra run dir>/floesim.zarr
  every: 10         # steps between records
  buffer: 10        # records buffered between writes
  flush_seconds: 10.0  # s: no record stays unwritten longer (a killed run loses at most this)
  overwrite: false  # true: replace an existing store at output.path (false: refuse, exit 2)

domain:
  x0: -50000.0      # m, the rectangular domain
  x1: 50000.0
  y0: -50000.0
  y1: 50000.0
  north: {type: wall, velocity: 0.0}   # type: wall | periodic | open | moving; velocity: inward speed of a moving wall (m/s)
  south: {type: wall, velocity: 0.0}
  east: {type: wall, velocity: 0.0}
  west: {type: wall, velocity: 0.0}

ice:
  density: 920.0    # kg/m3

floes:
  source: null      # GeoJSON FeatureCollection in model metres; null: Voronoi field
  count: 200        # floes of the generated Voronoi field (when source is null)
  concentration: 0.7  # ice area fraction of the generated field (packed: fraction of the cells kept)
  h: 1.0            # m, floe thickness (also for GeoJSON features without h)
  h_std: 0.0        # m, spread of the thickness
  u: 0.0            # m/s, initial velocity
  v: 0.0            # m/s
  relax: 0         # Lloyd iterations of the Voronoi seeds (rounder floes, no slivers)
  region: null      # [x0, x1, y0, y1] (m): generate the field in this box, not the whole domain
  layout: scaled   # scaled: cells shrunk by sqrt(concentration); packed: fraction c of cells kept, gap m apart
  gap: 0.0         # m, packed layout: distance between neighbouring floes
  allow_overlap: false   # accept initial overlaps: floe-floe beyond max_overlap_fraction, floe-wall, and any
                         # whose contact energy would throw floes faster than run.max_speed (refused otherwise)
  max_overlap_fraction: ${oc.select:collision.pathological_fraction,0.5}  # initial overlap / smaller floe area refused at start

coast:
  source: null      # GeoJSON FeatureCollection of static coast/island polygons (model metres)

# `floesim --help`: the group list and the core keys are built from the code (floesim.config_docs).
hydra:
  help:
    app_name: floesim
    header: |
      floesim: a discrete-element sea-ice model of polygonal floes (SubZero).
      Runs the configured scene and writes a Zarr store (default: outputs/<date>/<time>/floesim.zarr).
    footer: |
      Exit codes: 0 success, 2 configuration or input error, 3 the run stopped (unstable or failed).
      More: README.md and docs/; `floesim --cfg job` prints the composed config, `floesim --hydra-help` Hydra's options.
    template: |
      ${hydra.help.header}
      Usage: floesim [-v] [group=option ...] [key=value ...]    (-m for a sweep: floesim -m run.seed=1,2,3)
      -v, --verbose: print the pipeline table and the sub-step counts (as run.verbose=true)

      == Config groups (group=option) ==
      ${floesim_help:groups}

      Options of each group:
      $APP_CONFIG_GROUPS

      == Core keys (key=value; the defaults a scene starts from) ==
      ${floesim_help:core}

      ${hydra.help.footer}
