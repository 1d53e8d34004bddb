# Eulerian grid diagnostics at output steps: concentration, thickness, velocity, stress.
plugin: eulerian_grid
nx: 10
ny: 10
