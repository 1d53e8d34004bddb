# Accumulated stress: mean over the last `window` steps (MATLAB SubZero: 1000).
plugin: stress_moving_average
every: 1
window: 1000
