# Semtner zero-layer thermodynamics (paper 4.4; Table 3 constants): exact Stefan growth
# while T_air < T_ocean, melt by heat_flux otherwise.  T_air, heat_flux and
# lateral_melt_rate take a number, an expression of t (s) such as
# "-20 + 10 * sin(2 * pi * t / 86400)", a table {times: [...], values: [...]}, or a
# gridded file {path: f.nc, variable: T_air}.
plugin: semtner
every: 1                  # steps (or "1h") between calls; growth is exact for any interval
T_air: -20.0              # degC, air temperature at the ice surface
T_ocean: -1.8             # degC, ice-ocean interface (freezing point)
k: 2.14                   # W m-1 K-1, ice conductivity
L: 2.93e5                 # J kg-1, latent heat of freezing
heat_flux: 0.0            # W m-2 into the ice while not freezing (positive = melt)
h_min: 0.05               # m: floes melted thinner than this are removed (melted)
lateral_melt_rate: 0.0    # m s-1 edge retreat while not freezing
