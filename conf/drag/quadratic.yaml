# Quadratic ocean and wind drag (rigid-body ice velocity), Coriolis, sea-surface tilt.
plugin: drag
every: 1
ocean_density: 1027.0          # kg/m3
air_density: 1.2               # kg/m3
ocean_drag_coefficient: 3.0e-3
air_drag_coefficient: 1.0e-3
turning_angle: 0.0             # degrees (MATLAB SubZero uses 15)
coriolis_parameter: 0.0        # s-1 (1.4e-4 in the Arctic)
sea_surface_tilt: false
quadrature: gauss              # gauss (deterministic) | monte_carlo (the paper's)
points: 100                    # per floe
