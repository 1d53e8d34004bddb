# Dynamic simplification of floe boundaries (paper 5.2; every 20 steps as in Table 3):
# greedy Douglas-Peucker, area-preserving edge offset, thickness fix (mass exact),
# momentum and angular momentum exact.
plugin: simplification
every: 200s             # model time (Table 3: 20 steps of 10 s); an integer counts steps
max_vertices: 30        # floes with more vertices are simplified to at most this many
tolerance: 0.0          # m; > 0 also simplifies any floe that can lose vertices within this distance
area_preserving: true   # offset the edges so the area is unchanged (else only the thickness fix)
max_hausdorff: null     # m; a cap: keep more than max_vertices rather than deviate farther (null: none)
