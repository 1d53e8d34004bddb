# Accumulated stress S <- (1 - rate) S + rate * stress (Subzero.jl).
plugin: stress_exponential
every: 1
rate: 0.2
