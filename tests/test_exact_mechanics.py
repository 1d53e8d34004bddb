"""Momentum and angular momentum stay exact when processes change floes between steps.

Each case is a cluster of floes in contact (internal forces only: no drag, walls far away) with
one process that changes floes on every step: rafting/ridging, welding, fracture, corner grinding,
simplification, packing, small-floe removal, the Z-order row sort, and a checkpoint restart.  A
probe records the integrator's settled velocities (what the processes are handed) at the start
and at the end of each process phase.  Between the end of one process phase and the start of the
next, only the integrator acts, with equal and opposite contact forces: the total momentum, and
for velocity Verlet and symplectic Euler the spin + orbital angular momentum, must not change
(1e-12 of their scales).  AB2's position update mixes two velocities, so its angular momentum is
exact only to its truncation error and is not checked.
"""

import numpy as np
import pytest

import floesim
from floesim.plugins.integrators import settled_velocities
from conftest import square

BASE = ["floes.count=0", "drag=none", "stress_history=none", "output.every=1000",
        "domain.x0=-20000", "domain.x1=20000", "domain.y0=-20000", "domain.y1=20000"]
STEPPING = {
    "ab2": ["integrator=ab2", "run.substeps=1", "run.dt=1"],
    "ab2-auto": ["integrator=ab2", "run.substeps=auto", "run.dt=5"],
    "symplectic_euler": ["integrator=symplectic_euler", "run.substeps=1", "run.dt=1"],
    "verlet": ["integrator=verlet", "run.substeps=1", "run.dt=1"],
    "verlet-auto": ["integrator=verlet", "run.substeps=auto", "run.dt=5"],
}
CONSERVES_ANGULAR_MOMENTUM = {"symplectic_euler", "verlet", "verlet-auto"}


def noisy_square(cx, cy, side, per_edge, rng):
    """A square with ``per_edge`` vertices per edge, each moved up to 2 m off the edge."""
    t = np.linspace(-0.5, 0.5, per_edge, endpoint=False)
    edges = [np.column_stack((t, -0.5 + 0 * t)), np.column_stack((0.5 + 0 * t, t)),
             np.column_stack((-t, 0.5 + 0 * t)), np.column_stack((-0.5 + 0 * t, -t))]
    ring = np.concatenate(edges) * side + rng.uniform(-2.0, 2.0, size=(4 * per_edge, 2))
    return ring + [cx, cy]


def cluster(kind):
    """Floes (world polygons), thicknesses and velocities of a case: a 3 x 3 block of 1 km
    squares overlapping their neighbours by 1 m, moving apart and spinning."""
    rng = np.random.default_rng(7)
    polygons = []
    for i in range(3):
        for j in range(3):
            c = ((i - 1) * 999.0, (j - 1) * 999.0)
            polygons.append(noisy_square(*c, 1000.0, 12, rng) if kind == "noisy" else square(*c, 1000.0))
    h = rng.uniform(0.15, 0.4, len(polygons)) if kind == "thin" else rng.uniform(0.6, 1.6, len(polygons))
    if kind == "small":
        polygons.append(square(0.0, 1698.0, 400.0))  # overlaps the top-middle floe; below small_floes.min_area
        h = np.append(h, 1.0)
    n = len(polygons)
    return polygons, h, rng.uniform(-0.05, 0.05, n), rng.uniform(-0.05, 0.05, n), rng.uniform(-1e-4, 1e-4, n)


CASES = {
    "rafting": ("thin", ["ridging=default", "ridging.every=1", "ridging.P_raft=1", "ridging.P_ridge=1"]),
    "ridging": ("thick", ["ridging=default", "ridging.every=1", "ridging.P_raft=1", "ridging.P_ridge=1"]),
    "welding": ("thick", ["welding=default", "welding.every=1", "welding.when=always", "welding.P_heat=1e4",
                          "welding.max_area=2.5e6"]),
    "fracture": ("thick", ["fracture=default", "fracture.every=1", "fracture.stress=instantaneous",
                           "fracture.P_star=1", "fracture.min_area=1e5", "fracture.child_wait=0"]),
    "corner_grinding": ("thick", ["corner_grinding=default", "corner_grinding.every=2",
                                  "corner_grinding.examine_scale=1e6", "corner_grinding.min_area=1e5"]),
    "simplification": ("noisy", ["simplification=default", "simplification.every=1",
                                 "simplification.max_vertices=10"]),
    "packing": ("thick", ["packing=default", "packing.every=1", "packing.h=0.3", "packing.velocity=zero",
                          "packing.floe_area=4e6", "packing.min_area=1e4", "packing.nx=4", "packing.ny=4"]),
    "small_floes": ("small", ["small_floes=default", "small_floes.min_area=5e5", "small_floes.advect=none"]),
    "row_sort": ("thick", ["run.sort_every=1", "run.sort_min_floes=2"]),
}


class Probe:
    """Records settled totals at the start (``tryfirst``) or end (``trylast``) of each process phase."""

    def __init__(self):
        self.records = []

    def totals(self, state):
        u, v, omega = state.u, state.v, state.omega  # settled: the core calls this inside the phase
        px, py = float(state.mass @ u), float(state.mass @ v)
        orbital = state.mass * (state.x * v - state.y * u)
        L = float(np.sum(state.inertia * omega + orbital))
        scale_p = float(np.sum(state.mass * np.hypot(u, v)))
        scale_L = float(np.sum(state.inertia * np.abs(omega) + np.abs(orbital)))
        return dict(px=px, py=py, L=L, scale_p=scale_p, scale_L=scale_L, n=state.n,
                    ids=state.id.copy(), mass=state.mass.copy())


class First(Probe):
    @floesim.hookimpl(tryfirst=True)
    def floesim_process(self, state, clock):
        self.records.append(self.totals(state))


class Last(Probe):
    @floesim.hookimpl(trylast=True)
    def floesim_process(self, state, clock):
        self.records.append(self.totals(state))


def build(case, stepping):
    kind, overrides = CASES[case]
    # Ground-off corners are small and stiff: every integrator needs sub-steps within their bound.
    fine = ["run.substeps=auto"] if case == "corner_grinding" else []
    cfg = floesim.compose([*BASE, *STEPPING[stepping], *overrides, *fine])
    polygons, h, u, v, omega = cluster(kind)
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=u, v=v, omega=omega)
    sim = floesim.Simulation(cfg, state=state, output=False)
    first, last = First(), Last()
    sim.pm.register(first, name="probe_first")
    sim.pm.register(last, name="probe_last")
    return sim, first, last


def assert_integration_exact(first, last, stepping, tolerance=1e-12):
    """From the end of each process phase to the start of the next only the integrator acts."""
    for k in range(len(last.records) - 1):
        end, start = last.records[k], first.records[k + 1]
        assert np.array_equal(end["ids"], start["ids"])
        scale_p, scale_L = max(end["scale_p"], start["scale_p"]), max(end["scale_L"], start["scale_L"])
        for name in ("px", "py"):
            assert abs(start[name] - end[name]) <= tolerance * scale_p, (k, name, (start[name] - end[name]) / scale_p)
        if stepping in CONSERVES_ANGULAR_MOMENTUM:
            assert abs(start["L"] - end["L"]) <= tolerance * scale_L, (k, (start["L"] - end["L"]) / scale_L)


def changed(first, last):
    """Whether the processes changed any floe's existence or mass during the run."""
    return any(not np.array_equal(a["ids"], b["ids"]) or not np.array_equal(a["mass"], b["mass"])
               for a, b in zip(first.records, last.records))


# AB2 starts a floe made without parents (packing) with forward Euler (docs/physics/model.md section 2:
# not AB2 with a zero previous tendency), so its contacts in that first step break momentum by (r/2) h F: ab2 x
# packing is not exact by design (docs/mechanics.md) and is left out.
EXACT = [(case, stepping) for case in CASES if case != "row_sort" for stepping in STEPPING
         if not (case == "packing" and stepping.startswith("ab2"))]


@pytest.mark.parametrize("case, stepping", EXACT)
def test_momentum_exact_through_every_process(case, stepping):
    sim, first, last = build(case, stepping)
    # Ground-off corners of 1 100 m2 start to spin up after step 5 (their rotational contact
    # frequency exceeds the translational one the stable bound uses): stop before.
    sim.run(4 if case == "corner_grinding" else 6, progress=False)
    assert changed(first, last), f"{case}: the process changed nothing; the case tests nothing"
    assert_integration_exact(first, last, stepping)


@pytest.mark.parametrize("stepping", list(STEPPING))
def test_momentum_exact_through_the_row_sort(stepping):
    sim, first, last = build("row_sort", stepping)
    rows = []
    for _ in range(6):
        sim.step()
        rows.append(sim.state.id.copy())
    assert any(not np.array_equal(a, rows[0]) for a in rows)  # the sort moved rows
    # The sort runs at the step's start, between the previous process phase and the integrator.
    for k in range(len(last.records) - 1):
        end, start = last.records[k], first.records[k + 1]
        assert abs(start["px"] - end["px"]) <= 1e-12 * end["scale_p"]
        assert abs(start["py"] - end["py"]) <= 1e-12 * end["scale_p"]


@pytest.mark.parametrize("stepping", ["ab2", "verlet", "verlet-auto"])
def test_restart_continues_the_settled_momentum(tmp_path, stepping):
    """A checkpoint between two rafting steps: the restored run's first step continues the run's totals."""
    sim, first, last = build("rafting", stepping)
    sim.run(3, progress=False)
    sim.checkpoint(tmp_path / "run.ckpt")
    restored = floesim.Simulation.restore(tmp_path / "run.ckpt", output=False)
    first2 = First()
    restored.pm.register(first2, name="probe_first")
    restored.step()
    end, start = last.records[-1], first2.records[0]
    assert abs(start["px"] - end["px"]) <= 1e-12 * end["scale_p"]
    assert abs(start["py"] - end["py"]) <= 1e-12 * end["scale_p"]


def test_rafting_pair_keeps_its_momentum():
    """The issue's case: two 0.2 m floes overlapping by 100 m, moving together at 0.05 m/s, one
    rafting event: the pair's settled momentum is that of the start, to round-off."""
    for stepping in ("ab2", "verlet", "symplectic_euler"):
        cfg = floesim.compose([*BASE, *STEPPING[stepping], "ridging=default", "ridging.every=1",
                               "ridging.P_raft=1", "ridging.min_area=0"])
        state = floesim.FloeState(cfg.ice.density)
        state.add([square(0, 0, 1000), square(900, 0, 1000)], 0.2, u=0.05)
        sim = floesim.Simulation(cfg, state=state, output=False)
        p0 = sim.state.momentum()
        sim.run(5, progress=False)
        ridge = next(p for p in sim.plugins if p.key == "ridging")
        assert ridge.events == 1
        u, v, _ = settled_velocities(sim.state)
        px, py = float(sim.state.mass @ u), float(sim.state.mass @ v)
        assert abs(px - p0[0]) <= 1e-12 * abs(p0[0]) and abs(py) <= 1e-12 * abs(p0[0]), stepping


@pytest.mark.parametrize("settled_weights, exact", [(True, True), (False, False)])
def test_ab2_weights_after_a_mass_change_at_a_new_step_size(settled_weights, exact):
    """Two floes pushed apart by equal and opposite forces; between two steps a process moves mass
    from one to the other (settled velocities conserve the momentum); the next step is twice as
    long.  AB2's settled weights keep the momentum exact; the variable-step weights do not."""
    from floesim.plugins.integrators import _ab2_step, _shift_velocities

    x, y, alpha = np.array([0.0, 1.0]), np.zeros(2), np.zeros(2)
    u, v, omega = np.array([0.1, -0.1]), np.zeros(2), np.zeros(2)
    force = np.array([-5.0, 5.0])
    mass, inertia = np.array([2.0, 3.0]), np.ones(2)
    offset, previous = np.full((2, 3), np.nan), np.full((2, 3), np.nan)
    zeros = np.zeros(2)
    for _ in range(2):
        _ab2_step(1.0, 1.0, False, x, y, alpha, u, v, omega, force, zeros, zeros, mass, inertia, offset, previous)
    _shift_velocities(-1.0, u, v, omega, offset)
    p_settled = mass @ u
    dm = 0.5  # rafting: mass moves from floe 0 to floe 1 with floe 0's velocity
    u[1] = (mass[1] * u[1] + dm * u[0]) / (mass[1] + dm)
    mass = mass + [-dm, dm]
    assert abs(mass @ u - p_settled) < 1e-15
    _shift_velocities(1.0, u, v, omega, offset)
    _ab2_step(2.0, 2.0, settled_weights, x, y, alpha, u, v, omega, force, zeros, zeros, mass, inertia, offset,
              previous)
    _shift_velocities(-1.0, u, v, omega, offset)
    assert (abs(mass @ u - p_settled) < 1e-14) == exact
