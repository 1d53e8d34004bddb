# Uniform 10 m/s westerly wind (from the west, blowing towards +x): atmos=uniform with u = 10 m/s.
defaults:
  - uniform
  - _self_
u: 10.0
