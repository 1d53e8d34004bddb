# @package _global_
# Summer ice through Nares Strait (paper section 7.2, Table 2): the real coast of
# Ellesmere Island (west) and Greenland (east), ~76 N (south side) to 82.5 N (north
# side), built by scripts/make_nares_coast.py from the GLOBE land mask and shipped
# with the package.  Model frame: polar stereographic (true scale 70 N, central
# meridian 100 W) with y along the strait; origin in Kane Basin.  Large floes
# fill the Lincoln Sea north of Robeson Channel; a uniform 10 m/s wind blows down
# the strait (-y: the channel steers the wind along its axis) over a still ocean;
# 10 days at dt = 10 s; floes leave through the open south side.
#
#   floesim scene=nares                       # 10 days
#   floesim scene=nares run.steps=8640        # 1 day
#
# Collisions and Hibler-ellipse fracture only (Table 2: every 150 steps, 3 pieces,
# P* = 1e5 N/m); floes under A_min = 2 km2 become dissolved ice on the grid (held:
# the ocean is still).
#
# Floe size: the paper gives none ("relatively large floes", dozens of them).
# 60 Voronoi cells (~330 km2, ~18 km): dozens of floes, as in the paper's Figure 11a.
defaults:
  - override /atmos: uniform
  - override /integrator: verlet
  - override /fracture: default
  - override /small_floes: default
  - override /stress_history: moving_average
run:
  dt: 10.0                  # Table 2; process intervals count these steps
  substeps: auto            # the contact-stable bound falls to ~2.3 s as fracture makes 2 km2 pieces; a fixed 4 exceeded it on 38 % of steps
  steps: 86400              # 10 days
output:
  every: 360                # hourly
domain:
  x0: -175000.0
  x1: 175000.0
  y0: -385000.0
  y1: 385000.0
  north: {type: wall}
  south: {type: open}
  east: {type: wall}
  west: {type: wall}
coast:
  source: ${floesim_data:nares_coast.geojson}
floes:
  region: [-175000.0, -20000.0, 245000.0, 385000.0]   # Lincoln Sea, north of Robeson Channel
  count: 60                 # Voronoi cells (~330 km2); those touching land are dropped
  concentration: 0.9
  relax: 2
  h: 1.0                    # m, uniform (the paper gives no value)
atmos:
  u: 0.0
  v: -10.0                  # m/s, down the strait
collision:
  E: 5.0e7                  # Table 2
  nu: 0.3
  mu: 0.25
drag:
  coriolis_parameter: 0.0   # Table 2 lists none
fracture:
  criterion: hibler
  every: 1500s              # Table 2: 150 steps of the paper's 10 s
  pieces: 3
  P_star: 1.0e5             # N/m: Table 2, and MATLAB SubZero's README recipe for the paper's Nares run (fracture.m
                            # with P* = 1e5); the jam in Robeson Channel holds with it too (docs/experiments.md)
  concentration: 1.0        # P = P* h: MATLAB's fracture.m and Subzero.jl (fractures.jl) take compactness 1;
                            # the strait box's ice cover (0.2) would make the packed strait ice 10^7 times weaker
stress_history:             # MATLAB SubZero: fracture reads the mean stress of the last 1 000 steps
  window: 10000.0           # s: MATLAB's 1 000 steps of 10 s, kept in seconds when run.dt changes
small_floes:
  min_area: 2.0e6           # Table 2
  advect: none              # still ocean
grid:
  nx: 14
  ny: 30
