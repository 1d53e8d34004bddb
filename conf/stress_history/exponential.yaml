# Accumulated stress S <- (1 - w) S + w * stress each step, w = 1 - exp(-dt / timescale):
# a memory of `timescale` seconds whatever run.dt (11.2 s: Subzero.jl's 0.2 at dt = 2.5 s).
# timescale: null uses Subzero.jl's fixed per-step w = rate (memory dt / rate: changes with dt).
plugin: stress_exponential
every: 1
timescale: 11.2
rate: 0.2
