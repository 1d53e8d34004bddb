# Uniform 10 m/s westerly wind (from the west, blowing towards +x).
field: uniform
u: 10.0
v: 0.0
