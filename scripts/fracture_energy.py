"""Does fracture create kinetic energy?  The compression scene with fracture and without it:
kinetic energy (J), the contacts' elastic energy ``U = Σ K A² / (2 c)`` (J; ``A`` the overlap
area, ``c`` its chord, ``K`` the plate stiffness of docs/physics/model.md section 4) and the floe count every
100 s, and at each fracture call ``U`` and the kinetic energy just before and after it (same
positions: the change is what the split itself does).

    python scripts/fracture_energy.py [seconds]      # default 2500 s of model time
"""
import sys

import numpy as np

import floesim


def contact_energy(sim):
    col = next(p for p in sim.plugins if p.key == "collision")
    s = sim.state
    regions, pairs, ovel, _ = col._find_contacts(s, None)
    if regions.n_regions == 0:
        return 0.0, 0.0
    pi, pj = pairs[0][regions.pair], pairs[1][regions.pair]
    E = col.params.E
    ra = np.sqrt(s.area)
    floe_j = pj < s.n
    jj = np.where(floe_j, pj, 0)
    K = np.where(floe_j, E * s.h[pi] * s.h[jj] / (s.h[pi] * ra[jj] + s.h[jj] * ra[pi]), E * s.h[pi] / ra[pi])
    c = np.where(regions.chord > 0, regions.chord, np.sqrt(regions.area))
    return float(np.sum(K * regions.area ** 2 / (2 * c))), float(np.sum(K * regions.area))


def run(fracture, seconds, seed=0, dt=2.5):
    over = ["scene=compression", f"run.dt={dt}", f"run.steps={int(seconds/dt)}", f"run.seed={seed}"]
    if not fracture:
        over.append("fracture=none")
    sim = floesim.Simulation(floesim.compose(over), output=False)
    events = []
    frac = next((p for p in sim.plugins if p.key == "fracture"), None)
    if frac is not None:
        original = frac.floesim_process
        def wrapped(state, clock):
            u0, f0 = contact_energy(sim)
            ke0 = state.kinetic_energy()
            n0 = frac.count
            original(state=state, clock=clock)
            u1, f1 = contact_energy(sim)
            events.append((clock.time, frac.count - n0, ke0, state.kinetic_energy(), u0, u1, f0, f1))
        frac.floesim_process = floesim.hookimpl(wrapped)
        # the hook caller holds the bound method: re-register
        sim.pm.unregister(frac); sim.pm.register(frac, name=frac.key); sim._callers.clear()
    ke = []
    for k in range(int(seconds / dt)):
        sim.step()
        if (k + 1) % int(100 / dt) == 0:
            ke.append((sim.clock.time, sim.state.kinetic_energy(), contact_energy(sim)[0], sim.state.n))
    return ke, events


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 2500.0
    ke_f, ev = run(True, seconds)
    ke_n, _ = run(False, seconds)
    print("t  KE(frac)  U(frac)  n(frac) | KE(none) U(none) n(none)")
    for a, b in zip(ke_f, ke_n):
        print(f"{a[0]:6.0f} {a[1]:9.3g} {a[2]:9.3g} {a[3]:4d} | {b[1]:9.3g} {b[2]:9.3g} {b[3]:4d}")
    print("fracture calls: t, fractured, KE before, KE after, U before, U after, sum F before, after")
    for e in ev:
        print(f"{e[0]:6.0f} {e[1]:3d} {e[2]:9.3g} {e[3]:9.3g} {e[4]:9.3g} {e[5]:9.3g} {e[6]:9.3g} {e[7]:9.3g}")
    late = [(a[1], b[1]) for a, b in zip(ke_f, ke_n) if a[0] > 500]
    if late:
        print(f"mean KE after the first call: {np.mean([a for a, _ in late]):.3g} J with fracture, "
              f"{np.mean([b for _, b in late]):.3g} J without")


if __name__ == "__main__":
    main()
