"""Contact mechanics of issue 7: friction without chatter, spring memory across periodic sides and
for large ids, wedged floes, counted (not hidden) bound exceedances, the validated stable bound."""

import logging
import math

import numpy as np
import pytest
import shapely

import floesim
from conftest import square

BIG = ["domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"]
WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]
PERIODIC = [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]
NO_ENV = ["drag=none", "ocean=none", "atmos=none"]


def sim_of(polygons, overrides, h=1.0, u=0.0, v=0.0, omega=0.0, output=False, ids=None):
    cfg = floesim.compose(["floes.count=0", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=u, v=v, omega=omega)
    if ids is not None:
        state.id[:] = ids
    return floesim.Simulation(cfg, state=state, output=output)


def collision_of(sim):
    return sim.plugins[[p.key for p in sim.plugins].index("collision")]


# ------------------------------------------------------------------ friction
def wall_push(friction, dt=1.0, steps=2000):
    """A 1 km floe held by a 10 m/s wind against the east wall (still water), starting at
    the overlap where the wall's normal force K A balances the wind stress."""
    wind = 1.2 * 1e-3 * 10.0 * 10.0 * 1e6  # N: rho_air Cd |U| U A
    x_eq = 100.0 - wind / (5e7 / 1000) / 1000  # overlap area wind / K over the 1 km edge
    sim = sim_of([square(x_eq, 0, 1000)], ["atmos=uniform", "atmos.u=10", "atmos.v=0", "ocean=uniform", "ocean.u=0",
                                           "ocean.v=0", "domain.x0=-5000", "domain.x1=600", "domain.y0=-5000",
                                           "domain.y1=5000", *WALLS, f"collision.friction={friction}", f"run.dt={dt}"])
    sim.run(steps, progress=False)
    s = sim.state
    return abs(s.v[0]), abs(s.omega[0]) * s.rmax[0]


def test_wall_push_default_friction_keeps_the_floe_still():
    """Nothing drives the floe along the wall, so the default friction law must keep |v|
    and |ω| r_max at round-off; friction=paper (eq. 6 applied explicitly, its coefficient
    ~1e8 above the explicit stability limit) chatters at ±μ|F_n| and drives ~1e-5 m/s."""
    v, spin = wall_push(floesim.compose([]).collision.friction)
    assert v < 1e-10 and spin < 1e-10, (v, spin)  # round-off (grown by AB2 over 2000 steps)
    v_paper, spin_paper = wall_push("paper")
    assert v_paper > 1e-7 and spin_paper > 1e-7  # why it is not the default


@pytest.mark.slow
def test_compression_kinetic_energy_converges_in_dt():
    """compression scene, default friction: KE after 10 000 s at dt = 2.5 s within 10 % of dt = 0.625 s."""
    ke = {}
    for dt in (2.5, 0.625):
        # The contact law alone, as measured for the issue: no fracture or small-floe removal.
        cfg = floesim.compose(["scene=compression", f"run.dt={dt}", "run.substeps=1", "fracture=none",
                               "small_floes=none"])
        sim = floesim.Simulation(cfg, output=False)
        sim.run(int(round(10000.0 / dt)), progress=False)
        ke[dt] = sim.state.kinetic_energy()
    assert abs(ke[2.5] - ke[0.625]) < 0.1 * ke[0.625], ke


# ---------------------------------------------------------- spring history
def sliding_pair(x0, period=True, ids=None, steps=60):
    """Floe 0 slides along floe 1 (closing in y, sliding in x) for a whole contact;
    returns the force history.  ``x0`` places the pair; near 10 km the contact
    crosses the periodic east side while floe 0's centroid wraps."""
    T = math.pi * math.sqrt((920.0 * 1e6 / 2) / (5e7 / 2000 * 1000))
    sides = PERIODIC if period else WALLS
    sim = sim_of([square(x0, 5000, 1000), square(x0 - 300, 5000 - 999.5, 1000)],
                 [*NO_ENV, "domain.x0=0", "domain.x1=10000", "domain.y0=0", "domain.y1=10000", *sides,
                  "collision.friction=spring", "collision.mu=0.6", f"run.dt={T / 50}"],
                 u=[0.2, 0.0], v=[-0.01, 0.01], ids=ids)
    history = []
    for _ in range(steps):
        sim.step()
        history.append(np.r_[sim.state.force_x, sim.state.force_y, sim.state.torque])
    return np.array(history), sim


def test_spring_history_survives_a_wrap_through_a_periodic_side():
    inner, _ = sliding_pair(5000.0)
    across, sim = sliding_pair(9999.0)
    assert sim.state.x[0] < 1000  # floe 0's centroid wrapped mid-contact
    forces = slice(0, 4)
    scale = np.abs(inner[:, forces]).max()
    assert scale > 0 and np.abs(inner[-1]).max() == 0  # contact made, then released
    assert np.abs(inner[:, forces] - across[:, forces]).max() <= 1e-12 * scale
    torque = np.abs(inner[:, 4:]).max()
    assert np.abs(inner[:, 4:] - across[:, 4:]).max() <= 1e-12 * torque


def test_spring_history_keys_do_not_alias_for_large_ids():
    """Two separate sliding contacts whose ids packed as id_i 2**24 + id_j would collide."""
    polys = [square(0, 0, 1000), square(-300, -999.5, 1000), square(5000, 0, 1000), square(4700, -999.5, 1000)]
    kw = dict(u=[0.2, 0.0, 0.05, 0.0], v=[-0.01, 0.01, -0.01, 0.01])
    T = math.pi * math.sqrt((920.0 * 1e6 / 2) / (5e7 / 2000 * 1000))
    cfg = [*NO_ENV, *BIG, *WALLS, "collision.friction=spring", "collision.mu=0.6", f"run.dt={T / 50}"]
    small = sim_of(polys, cfg, ids=[10, 11, 12, 13], **kw)
    large = sim_of(polys, cfg, ids=[1, 2**24 + 5, 2, 5], **kw)
    largest = 0.0
    for _ in range(40):
        small.step()
        large.step()
        assert np.array_equal(small.state.force_y, large.state.force_y)
        largest = max(largest, np.abs(small.state.force_y).max())
    assert largest > 0


# ------------------------------------------------------------------- wedge
def wedge(steps, dt=2.0):
    """A 4.02 km square at 1 m/s into the 4 km mouth of a C-shaped floe (10 m overlap with each jaw).

    Returns the simulation, the initial kinetic energy and the deepest entry of the
    square's front past the mouth (m)."""
    c_floe = shapely.Polygon([(0, -5000), (12000, -5000), (12000, 5000), (0, 5000), (0, 2000), (4000, 2000),
                              (4000, -2000), (0, -2000)])
    sim = sim_of([square(-2011.0, 0.0, 4020.0), c_floe], [*NO_ENV, *BIG, *WALLS, "collision.friction=none",
                                                          f"run.dt={dt}"], u=[1.0, 0.0])
    ke0 = sim.state.kinetic_energy()
    mouth_offset = -sim.state.x[1]  # mouth x minus the C's centroid x
    deepest = -np.inf
    for _ in range(steps):
        sim.step()
        deepest = max(deepest, sim.state.x[0] + 2010.0 - (sim.state.x[1] + mouth_offset))
    return sim, ke0, deepest


def test_wedged_square_rebounds_at_the_mouth_and_keeps_its_energy():
    """The jaws' overlap regions have normals near ±y (their own area gradients), so per
    region almost nothing resists entry and the square slides in to the back of the
    mouth.  The pair's summed area gradient points along −x: the pair resists further
    entry, the square stops near the mouth and bounces out with its energy (no friction)."""
    sim, ke0, deepest = wedge(2500)
    s = sim.state
    assert 0 < deepest < 1000.0, deepest  # stopped near the mouth, far from the back (4 km in)
    assert s.u[0] < 0 and collision_of(sim).contacts.regions.n_regions == 0  # out again
    assert abs(s.kinetic_energy() - ke0) / ke0 < 1e-3
    assert collision_of(sim).deep_count > 0  # penetration deeper than the contact is wide: flagged


# ------------------------------------------------------------------ counts
def test_bound_exceedances_are_counted_in_summary_and_run_line(tmp_path, caplog):
    """Head-on contact at a step above the bound: every exceeding step is counted, per
    output time in /summary and in the end-of-run line; the log says how many it suppressed."""
    T = math.pi * math.sqrt((920.0 * 1e6 / 2) / (5e7 / 2000 * 1000))
    dt = T / 5  # bound 0.3 sqrt(m_eff / K c) = 0.3 T / pi: exceeded on every contact step
    sim = sim_of([square(-505, 0, 1000), square(505, 0, 1000)],
                 [*NO_ENV, *BIG, *WALLS, "collision.friction=none", "integrator=verlet", f"run.dt={dt}",
                  "run.substeps=1", "output.every=5", f"output.path={tmp_path / 'run.zarr'}"], u=[0.5, -0.5], output=True)
    col = collision_of(sim)
    in_contact = []
    with caplog.at_level(logging.WARNING, logger="floesim.collision"):
        for _ in range(30):
            sim.step()
            in_contact.append(col.contacts.regions.n_regions > 0)
        summary = sim.run(0, progress=False)
    exceeded = sum(in_contact)
    assert 2 <= exceeded < 30 and col.unstable_dt_steps == exceeded and col.force_steps == 30
    assert f"dt above stable bound on {exceeded} of 30 steps" in str(summary)
    messages = [r.getMessage() for r in caplog.records if "contact-stable bound" in r.getMessage()]
    assert len(messages) == 1  # rate-limited ...
    assert f"{exceeded - 1} similar message(s) suppressed" in caplog.text  # ... and says how many it held back
    import xarray as xr

    ds = xr.open_zarr(tmp_path / "run.zarr", group="summary", consolidated=False)
    counts = ds["collision_unstable_dt_steps"].values
    assert counts[-1] == exceeded and np.all(np.diff(counts) >= 0) and counts.size == 6  # steps 5, 10 ... 30
    assert ds["collision_force_steps"].values[-1] == 30


# ------------------------------------------------------------ contact torque
def lopsided_corner():
    """A 1 km square (floe 0) with the corner of a 2 km square rotated by 30° (floe 1) driven
    200 m into its top edge: a triangular overlap whose area centroid lies 38 m off the
    chord midpoint along the chord."""
    apex = np.array([100.0, 300.0])
    u1 = np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)])
    u2 = np.array([-u1[1], u1[0]])
    corner = np.array([apex, apex + 2000 * u1, apex + 2000 * (u1 + u2), apex + 2000 * u2])
    return [square(0, 0, 1000), corner]


def winkler_energy(square_poly, corner_poly, K):
    """Elastic energy of the overlap as a bed of normal springs on the square's top edge
    (Winkler foundation): ``K ∫ depth dA`` over the overlap, depth measured from the line of
    that edge (``K A`` × the depth of the overlap's centroid), by shapely."""
    (x0, y0), (x1, y1) = np.asarray(square_poly.exterior.coords)[2:4]  # top edge, counter-clockwise
    nx, ny = (y1 - y0), -(x1 - x0)  # outward normal of the square's top edge
    norm = math.hypot(nx, ny)
    region = shapely.intersection(square_poly, corner_poly)
    c = region.centroid
    depth = -((c.x - x0) * nx + (c.y - y0) * ny) / norm
    return K * region.area * depth


def test_contact_force_and_torque_are_the_gradient_of_the_winkler_energy():
    """Against a straight edge the normal force K A n at the overlap's area centroid is the
    exact gradient of a Winkler bed of springs ``K ∫ depth dA``: translating either floe
    changes it by the force, rotating either about its centroid by the torque — so the
    contact does no work that no overlap pays for, and a tilted edge feels the bed's
    restoring torque (an overlap-area energy ``K A²/(2|g|)`` has none for a flat contact:
    applied at the chord midpoint, it let the compression pack crush).  The corner of a 2 km
    square driven 200 m into the top edge of a 1 km square, its overlap's centroid 38 m off
    the chord midpoint; central differences of shapely intersections (1 mm, 1e-6 rad),
    tolerance 1e-5 relative."""
    polygons = lopsided_corner()
    sim = sim_of(polygons, [*BIG, *NO_ENV, "collision.friction=none"])
    s = sim.state
    s.force_x[:] = s.force_y[:] = s.torque[:] = 0.0
    collision_of(sim).floesim_add_forces(state=s, clock=sim.clock)
    contacts = collision_of(sim).contacts
    assert contacts.regions.n_regions == 1
    K = contacts.force[0, 2] / contacts.regions.area[0]
    p = [shapely.Polygon(q) for q in polygons]
    translate, rotate = shapely.affinity.translate, shapely.affinity.rotate

    def energy(k, moved):
        return winkler_energy(moved, p[1], K) if k == 0 else winkler_energy(p[0], moved, K)

    d, theta = 1e-3, 1e-6
    for k in (0, 1):
        fx = -(energy(k, translate(p[k], d, 0)) - energy(k, translate(p[k], -d, 0))) / (2 * d)
        fy = -(energy(k, translate(p[k], 0, d)) - energy(k, translate(p[k], 0, -d))) / (2 * d)
        origin = (s.x[k], s.y[k])
        tau = -(energy(k, rotate(p[k], theta, origin=origin, use_radians=True))
                - energy(k, rotate(p[k], -theta, origin=origin, use_radians=True))) / (2 * theta)
        scale = math.hypot(fx, fy)
        assert s.force_x[k] == pytest.approx(fx, abs=1e-5 * scale), (k, s.force_x[k], fx)
        assert s.force_y[k] == pytest.approx(fy, abs=1e-5 * scale), (k, s.force_y[k], fy)
        assert s.torque[k] == pytest.approx(tau, rel=1e-5), (k, s.torque[k], tau)
    # Newton's third law and angular momentum about the origin: the same line of action.
    assert s.force_x[0] == pytest.approx(-s.force_x[1], abs=1e-9 * scale)
    moment = s.torque.sum() + s.x @ s.force_y - s.y @ s.force_x
    assert abs(moment) < 1e-9 * scale * 1000


# ------------------------------------------------------------------ normal damping
def head_on_restitution(damping, dt=0.02):
    """A 1 km square and a 1 km × 800 m rectangle meeting head-on at 1 m/s, edges parallel
    and centred (no torque): the overlap is a rectangle of chord 800 m, so the contact is a
    linear spring ``K · 800 m`` in its depth.  Returns the restitution coefficient."""
    rect = np.array([[501.0, -400.0], [1501.0, -400.0], [1501.0, 400.0], [501.0, 400.0]])
    sim = sim_of([square(0, 0, 1000), rect], [*BIG, *NO_ENV, "collision.friction=none", "integrator=verlet",
                                              f"collision.damping={damping}", f"run.dt={dt}"], u=0.0)
    s = sim.state
    s.u[:] = [0.5, -0.5]
    sim.run(int(round(40.0 / dt)), progress=False)
    assert collision_of(sim).contacts.regions.n_regions == 0  # apart again
    return (s.u[1] - s.u[0]) / 1.0, s


def restitution_reference(damping, m_eff, k):
    """The same contact as an ODE for the depth d: m_eff d'' = -max(k d + c d', 0),
    c = 2 ζ sqrt(k m_eff), solved by scipy to 1e-12; it ends when the force returns to zero."""
    from scipy.integrate import solve_ivp

    c = 2 * damping * math.sqrt(k * m_eff)

    def force(t, y):
        return k * y[0] + c * y[1]

    force.terminal, force.direction = True, -1
    sol = solve_ivp(lambda t, y: [y[1], -max(force(t, y), 0.0) / m_eff], (0, 200), [0.0, 1.0], events=force,
                    rtol=1e-12, atol=1e-12, first_step=1e-6)
    return -sol.y_events[0][0][1]  # minus the depth rate at separation: the restitution (1 m/s in)


@pytest.mark.parametrize("damping", [0.0, 0.3])
def test_normal_damping_gives_the_restitution_of_a_spring_dashpot(damping):
    """``collision.damping`` is the fraction of critical damping of each contact: a head-on
    collision of a linear contact rebounds with the restitution of the spring–dashpot ODE
    (scipy, to 1e-12), within 1e-3 at dt = 0.02 s (~700 steps per contact); undamped it is
    elastic (e = 1 to 1e-3).  Momentum is conserved to round-off."""
    e, s = head_on_restitution(damping)
    K = 5e7 * 1.0 / (math.sqrt(s.area[0]) + math.sqrt(s.area[1]))
    m_eff = s.mass[0] * s.mass[1] / (s.mass[0] + s.mass[1])
    expected = restitution_reference(damping, m_eff, K * 800.0)
    assert e == pytest.approx(expected, abs=1e-3), (e, expected)
    assert abs(s.mass @ s.u - (s.mass[0] - s.mass[1]) * 0.5) < 1e-9 * s.mass.sum()
    if damping:
        assert e < 0.6  # the dashpot dissipates (e ≈ 0.45 at ζ = 0.3)
