# Corner grinding (paper 4.1.3): convex corners near a contact break off as isosceles
# triangles (apex angle alpha, legs leg_fraction * min(l1, l2)) with probability
# 1 - alpha / (360 - 180 / N); floes examined with probability overlap area / floe area.
plugin: corner_grinding
every: 10            # steps (paper, winter: 10)
leg_fraction: 0.2    # paper: l / 5
