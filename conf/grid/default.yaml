# Eulerian grid diagnostics at output steps: concentration, thickness, velocity, stress.
plugin: eulerian_grid
nx: 10
ny: 10
concentration: union   # union: area covered, in [0, 1] (shapely, output steps); sum: floe areas (fast, > 1 where floes overlap)
