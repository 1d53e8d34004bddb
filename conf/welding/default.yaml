# Welding (paper 4.2, eq. 11; Table 3: every 25 steps, P_heat = 150): touching floes fuse
# with probability P_heat * overlap / (smaller floe's area), conserving mass, momentum and
# angular momentum.  `when: freezing` needs thermo (e.g. thermo=semtner).
plugin: welding
every: 250s            # model time (Table 3: 25 steps of 10 s); an integer counts steps
P_heat: 150.0
max_area: 1.0e9        # m2: no weld whose union would exceed this
when: freezing         # freezing (T_air < T_ocean at both floes, from thermo) | always
