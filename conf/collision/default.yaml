# Floe-floe, wall and coast contacts (paper 3.4; Nares values of Table 2).
plugin: collision
every: 1
E: 5.0e7                      # Pa, Young's modulus
nu: 0.3                       # Poisson's ratio (G = E / (2 (1 + nu)))
mu: 0.25                      # friction coefficient
friction: spring              # spring (incremental, Cundall-Strack; stable, dt-converged) | paper (eq. 6-8 explicit: chatters, for fidelity) | capped (eq. 6 with the coefficient capped at C m_t/dt) | none
min_overlap_area: 0.0         # m2; smaller overlap regions exert no force
pathological_fraction: 0.5    # overlap / smaller floe area that counts as pathological
on_pathological: warn         # warn | error
stable_dt_safety: 0.3         # C in dt <= C sqrt(m_red / (K c))
damping: 0.0                  # normal dashpot, fraction of critical damping per contact (0: elastic, as the paper)
on_unstable_dt: warn          # warn | error
wall_thickness: null          # m, slab depth of walls (null: domain size)
