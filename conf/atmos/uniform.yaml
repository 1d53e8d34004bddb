# Uniform velocity (m/s).
field: uniform
u: 0.0
v: 0.0
