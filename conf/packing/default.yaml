# New floes in open water (paper 3.2, eq. 1; Table 3: every 5500 steps): Voronoi pieces of
# the open water of each grid cell, until the cell's concentration reaches `target`.
plugin: packing
every: 55000s                       # model time (Table 3: 5500 steps of 10 s); an integer counts steps
target: 0.9                         # scalar, or an ny x nx list of lists (row 0 = south)
nx: 10                              # grid cells over the domain
ny: 10
h: null                             # m; null: eq. 1 from T_air and the time since the last call
T_air: ${oc.select:thermo.T_air,-20.0}   # degC: thermo's when thermo is on
T_ocean: ${oc.select:thermo.T_ocean,-1.8}
k: ${oc.select:thermo.k,2.14}        # W m-1 K-1
L: ${oc.select:thermo.L,2.93e5}      # J kg-1
velocity: ocean                     # ocean (local ocean velocity) | zero
floe_area: 2.0e7                    # m2 of open water per Voronoi point (new-floe size)
min_area: ${oc.select:small_floes.min_area,2.0e6}   # m2: smaller pieces are not created (no mass booked)
min_roundness: 0.2                  # 4 pi A / P^2: slivers (a ~13:1 rectangle or thinner) are not created
