# Douglas-Peucker simplification of floes with more than max_vertices vertices (paper 5.2);
# thickness rescaled so mass is unchanged; momentum and angular momentum exact.
plugin: simplification
every: 20             # steps (paper, winter: 20)
max_vertices: 30
tolerance: 200.0      # m: largest Hausdorff distance a simplification may make
