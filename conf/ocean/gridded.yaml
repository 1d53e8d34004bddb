# Regular-grid velocities from a NetCDF or Zarr file (x, y[, time] coordinates).
field: gridded
path: ???
u_name: u
v_name: v
x_name: x
y_name: y
time_name: time
