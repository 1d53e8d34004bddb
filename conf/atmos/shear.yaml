# Linear shear u = rate * (y - y_ref).
field: shear
rate: 1.0e-6   # s-1
y_ref: 0.0
