# Corner grinding (paper 4.1.3; every 10 steps as in Table 3).  Needs collision (its contacts).
plugin: corner_grinding
every: 100s          # model time (Table 3: 10 steps of 10 s); an integer counts steps
leg_fraction: 0.2    # legs of the broken isosceles triangle, as a fraction of l = min(l1, l2) (paper: 1/5)
examine_scale: 1.0   # P(a floe in contact is examined) = min(1, examine_scale * overlap area / floe area)
# m2; smaller floes are not examined (fragments are born inside overlaps and would break again
# and again): the small_floes minimum area when that process is on, else 0.
min_area: ${oc.select:small_floes.min_area,0.0}
