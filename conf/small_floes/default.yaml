# Minimum floe area (paper 5.1): smaller floes become dissolved ice on the Eulerian grid
# (same nx, ny and cell centres as the grid plugin), advected with the ocean or held.
plugin: small_floes
every: 1
min_area: 2.0e6     # m2 (paper: 2 km2 Nares, 4 km2 compression)
advect: ocean       # ocean | none
nx: null            # null: the grid plugin's nx, ny (10 x 10 without one)
ny: null
