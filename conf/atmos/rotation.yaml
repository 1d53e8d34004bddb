# Solid-body rotation about (x_center, y_center).
field: rotation
rate: 1.0e-5   # rad/s
x_center: 0.0
y_center: 0.0
