# Triangular jet along x: u = 0 at y0, `speed` mid-way, 0 at y1 (periodic in y); v = 0.
field: jet
speed: 0.5     # m/s
y0: null       # null: the domain's
y1: null
