# Welding (paper 4.2, eq. 11; Table 3: every 25 steps, P_heat = 150): touching floes fuse
# with probability P_heat * overlap / (smaller floe's area) into their union, in place, of uniform
# thickness: mass and momentum exact, kinetic energy never gained, centre-of-mass shift bounded
# and reported (docs/merges.md).  `when: freezing` needs thermo (e.g. thermo=semtner).
plugin: welding
every: 250s            # model time (Table 3: 25 steps of 10 s); an integer counts steps
P_heat: 150.0
max_area: 1.0e9        # m2: no weld whose union would exceed this
when: freezing         # freezing (T_air < T_ocean at both floes, from thermo) | always
max_shift_ratio: 0.5   # no weld moving the pair's centre of mass more than this x the union's radius of gyration
