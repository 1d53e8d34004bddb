# @package _global_
# Winter growth with every process on (paper section 7.3, Table 3): 100 fully packed
# Voronoi floes 0.25 m thick in a 100 km box with fixed walls (Table 3: N_b = 0, no
# coast), no wind, four counter-rotating ocean gyres (peak 0.15 m/s, the paper's
# Figure 13), continuous freezing, five weeks at dt = 10 s.
#
#   floesim scene=winter                       # 35 days (302 400 steps)
#   floesim scene=winter run.steps=8640        # 1 day
#
# Air temperature: the paper gives none ("a fixed negative heat flux").  We use
# T_air = -20 degC (thermo's default, a typical winter surface temperature); Stefan
# growth alone then takes 0.25 m to 0.97 m in 35 days (the paper's mean of ~1.5 m
# would need T_ocean - T_air ~ 46 K from growth alone; ridging adds the rest there).
# Domain size: not given in the paper's text; 100 km as in Figure 13's axes.
# Ridging interval: the paper gives none; ridging=default's 10 steps.
defaults:
  - override /ocean: gyres
  - override /integrator: verlet
  - override /atmos: none
  - override /fracture: default
  - override /corner_grinding: default
  - override /welding: default
  - override /ridging: default
  - override /thermo: semtner
  - override /packing: default
  - override /simplification: default
  - override /small_floes: default
run:
  dt: 10.0                  # Table 3 (the largest step)
  substeps: auto            # AB2 at a fixed 10 s exceeded the contact bound (~4 s) on 26 % of steps and went unstable on day 7
  steps: 302400             # 35 days
output:
  every: 360                # hourly
domain:
  x0: -50000.0
  x1: 50000.0
  y0: -50000.0
  y1: 50000.0
  north: {type: wall}
  south: {type: wall}
  east: {type: wall}
  west: {type: wall}
floes:
  count: 100
  concentration: 1.0        # fully packed
  relax: 3
  h: 0.25                   # m, all floes (the paper's initial delta ITD)
ocean:
  speed: 0.15               # m/s
collision:
  E: 6.0e6                  # Table 3
  nu: 0.3
  mu: 0.3
fracture:
  every: 750s                # Table 3: 75 steps of the paper's 10 s
  pieces: 3
  criterion: hibler
  P_star: 5.0e3             # Table 3 (N/m, per metre of thickness: Pa)
corner_grinding:
  every: 100s                # Table 3: 10 steps
welding:
  every: 250s                # Table 3: 25 steps
  P_heat: 150.0
ridging:
  P_ridge: 0.1
  P_raft: 0.1
  h_c: 0.25
thermo:
  T_air: -20.0              # degC: see above
  T_ocean: -1.8
  k: 2.14
  L: 2.93e5
packing:
  every: 55000s              # Table 3: 5500 steps
simplification:
  every: 200s                # Table 3: 20 steps
small_floes:
  min_area: 2.0e6           # Table 3
  advect: ocean
