"""Contact mechanics: conservation, energy, friction direction, walls, periodic invariance."""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square

BIG = ["domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"]
WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]
NO_ENV = ["drag=none", "ocean=none", "atmos=none", *BIG, *WALLS]


def sim_of(polygons, overrides, h=1.0, u=0.0, v=0.0, omega=0.0, output=False):
    # These tests pin AB2 at fixed steps (the default scene uses verlet and substeps=auto).
    cfg = floesim.compose(["floes.count=0", "integrator=ab2", "run.substeps=1", *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add(polygons, h, u=u, v=v, omega=omega)
    return floesim.Simulation(cfg, state=state, output=output)


def contact_time(L=1000.0, h=1.0, E=5e7, rho=920.0):
    """Half-period of two equal squares in edge contact: k = K c = E h / 2 * L / L ... (reduced mass m/2)."""
    K = E * h / (2 * L)
    m = rho * h * L * L
    return np.pi * np.sqrt((m / 2) / (K * L))


def test_frictionless_head_on_conserves_momentum_and_energy():
    T = contact_time()
    dt = T / 30
    sim = sim_of([square(-520, 0, 1000), square(520, 0, 1000)],
                 [*NO_ENV, "collision.friction=none", f"run.dt={dt}"], u=[0.5, -0.5])
    p0 = np.array(sim.state.momentum())
    ke0 = sim.state.kinetic_energy()
    scale = sim.state.mass.sum() * 0.5
    touched = False
    for _ in range(400):
        sim.step()
        p = np.array(sim.state.momentum())
        assert np.all(np.abs(p - p0) <= 1e-10 * scale)
        touched |= sim.state.u[0] < 0.49
    assert touched and sim.state.u[0] < 0 < sim.state.u[1]  # bounced
    assert abs(sim.state.kinetic_energy() - ke0) / ke0 < 0.02
    assert abs(sim.state.omega).max() < 1e-12  # symmetric: no spin


def oblique_run(dt, steps_time=None):
    sim = sim_of([square(-520, 0, 1000), square(520, 300, 1000)],
                 [*NO_ENV, "collision.friction=paper", f"run.dt={dt}"], u=[0.5, -0.5], v=[0.05, 0.0])
    L0 = sim.state.angular_momentum()
    p0 = np.array(sim.state.momentum())
    ke0 = sim.state.kinetic_energy()
    t_end = steps_time or 400 * contact_time() / 30
    for _ in range(int(round(t_end / dt))):
        sim.step()
    return sim, L0, p0, ke0


def test_oblique_collision_with_friction():
    dt = contact_time() / 30
    sim, L0, p0, ke0 = oblique_run(dt)
    s = sim.state
    scale = s.mass.sum() * 0.5
    assert np.all(np.abs(np.array(s.momentum()) - p0) <= 1e-10 * scale)
    assert s.kinetic_energy() < ke0
    assert abs(s.omega).max() > 1e-6  # friction and the offset spun them
    dL = abs(s.angular_momentum() - L0) / abs(L0)
    assert dL < 1e-3
    sim2, L02, _, _ = oblique_run(dt / 2, steps_time=400 * contact_time() / 30)
    dL2 = abs(sim2.state.angular_momentum() - L02) / abs(L02)
    assert dL2 < dL / 2.5, (dL, dL2)  # converges with dt (second order: ~4x)


def test_friction_opposes_rigid_body_rim_velocity():
    """A spinning floe pressed on a still one: friction on the spinner opposes ω ẑ × r at the contact.

    Spinner centred at the origin, ω > 0, contact on its +x side: the rim moves
    in +y there, so friction on the spinner must point in −y (and +y on the
    other floe).  The peers' radial formula u + ω (x − xc) gives a velocity along
    +x there, i.e. no tangential slip and no friction.
    """
    sim = sim_of([square(0, 0, 1000), square(990, 0, 1000)], [*NO_ENV, "collision.mu=0.3", "collision.friction=paper"],
                 omega=[1e-3, 0.0])
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    s = sim.state
    assert s.force_x[0] < 0 < s.force_x[1]
    assert s.force_y[0] < 0 < s.force_y[1]
    assert np.isclose(abs(s.force_y[0]), 0.3 * abs(s.force_x[0]), rtol=1e-9)  # saturated Coulomb
    assert s.torque[0] < 0  # friction spins the spinner down


def test_wall_bounce_reverses_velocity_without_loss():
    T = contact_time()
    sim = sim_of([square(0, 0, 1000)], ["drag=none", "ocean=none", "atmos=none", "domain.x0=-5000", "domain.x1=540",
                                        "domain.y0=-5000", "domain.y1=5000", *WALLS, "collision.friction=none",
                                        f"run.dt={T / 40}"], u=0.3)
    ke0 = sim.state.kinetic_energy()
    for _ in range(600):
        sim.step()
    assert sim.state.u[0] < 0
    assert abs(sim.state.kinetic_energy() - ke0) / ke0 < 0.02
    assert sim.state.x[0] + 500 < 540  # back inside


def test_periodic_contact_matches_interior_contact():
    """The same contact through a periodic side gives the same forces as in the interior."""
    per = ["drag=none", "ocean=none", "atmos=none", "domain.x0=0", "domain.x1=10000", "domain.y0=0",
           "domain.y1=10000"] + [f"domain.{s}.type=periodic" for s in ("north", "south", "east", "west")]
    inner = sim_of([square(4500, 5000, 1000), square(5430, 5200, 900)], per, u=[0.1, -0.2], omega=[1e-4, 0])
    across = sim_of([square(9500, 5000, 1000), square(430, 5200, 900)], per, u=[0.1, -0.2], omega=[1e-4, 0])
    for sim in (inner, across):
        sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    for name in ("force_x", "force_y", "torque"):
        a, b = inner.state[name], across.state[name]
        assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(a).max()), name
    assert np.abs(inner.state.force_x).max() > 0


def test_interlocking_concave_floes_give_several_regions():
    comb_a = shapely.Polygon([(0, 0), (3000, 0), (3000, 400), (2600, 400), (2600, 1500), (2200, 1500), (2200, 400),
                              (1400, 400), (1400, 1500), (1000, 1500), (1000, 400), (0, 400)])
    comb_b = shapely.affinity.translate(shapely.affinity.rotate(comb_a, 180, origin=(1500, 750)), -150, 0)
    sim = sim_of([comb_a, comb_b], NO_ENV)
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    regions = sim.plugins[0].contacts.regions
    a, b = sim.state.polygons()
    inter = a.intersection(b)
    parts = [g for g in getattr(inter, "geoms", [inter]) if g.area > 0]
    assert regions.n_regions == len(parts) >= 2
    assert np.isclose(regions.area.sum(), inter.area, rtol=1e-9)
    assert np.isclose(sim.state.force_x.sum(), 0, atol=1e-9 * abs(sim.state.force_x).max())


def test_stress_tensor_of_uniaxial_squeeze():
    """Two walls squeeze a floe along x: σxx is negative (compression), σyy ≈ 0, σ symmetric."""
    sim = sim_of([square(0, 0, 1000)], ["drag=none", "ocean=none", "atmos=none", "domain.x0=-495",
                                        "domain.x1=495", "domain.y0=-5000", "domain.y1=5000", *WALLS])
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    st = sim.state.fields["stress"][0]
    assert st[0, 0] < 0 and abs(st[1, 1]) < 1e-9 * abs(st[0, 0]) and st[0, 1] == st[1, 0]
    # Each wall: F = K A with K = E h / r, A = 5 m * 1000 m, at lever arm 497.5 m; eq. 9 sums
    # f⊗r + r⊗f over both walls: σxx = 2 * 2 (-F) 497.5 / (2 V).
    F = 5e7 * 1.0 / 1000.0 * 5.0 * 1000.0
    assert np.isclose(st[0, 0], -4 * F * 497.5 / (2 * 1e6 * 1.0), rtol=1e-9)


def test_moving_walls_compress_and_stress_rises_with_E():
    """Uniaxial compression (paper 7.1, scaled down): N/S walls move in at 0.1 m/s, still ocean."""
    means = []
    steps, dt = 1500, 1.0
    for E in (5e7, 1e8, 1.5e8):
        cfg = floesim.compose(["integrator=ab2", "ocean=uniform", "atmos=none", "floes.count=40", "floes.concentration=1.0", "floes.relax=3",
                               "domain.x0=0", "domain.x1=20000", "domain.y0=0", "domain.y1=20000", *WALLS,
                               "domain.north.type=moving", "domain.south.type=moving", "domain.north.velocity=0.1",
                               "domain.south.velocity=0.1", f"collision.E={E}", f"run.dt={dt}", "run.seed=3",
                               "collision.on_unstable_dt=error"])
        sim = floesim.Simulation(cfg, output=False)
        syy = []
        for _ in range(steps):
            sim.step()
            st = sim.state.fields["stress"]
            V = sim.state.area * sim.state.h
            syy.append(np.sum(V * st[:, 1, 1]) / V.sum())
        d = sim.domain
        assert np.isclose(d.y1, 20000 - steps * dt * 0.1) and np.isclose(d.y0, steps * dt * 0.1)
        # Floes stay inside (up to the elastic overlap with the walls).
        assert np.all(sim.state.y > d.y0) and np.all(sim.state.y < d.y1)
        means.append(-np.mean(syy[-300:]))
    assert 0 < means[0] < means[1] < means[2], means


def test_stable_dt_bound_reported():
    T = contact_time()
    fine = sim_of([square(-520, 0, 1000), square(520, 0, 1000)], [*NO_ENV, f"run.dt={T / 30}",
                                                                     "collision.on_unstable_dt=error"], u=[0.3, -0.3])
    fine.run(100, progress=False)  # just below the bound: runs
    coarse = sim_of([square(-520, 0, 1000), square(520, 0, 1000)], [*NO_ENV, f"run.dt={T}",
                                                                       "collision.on_unstable_dt=error"], u=[0.3, -0.3])
    with pytest.raises(floesim.InstabilityError, match="exceeds the contact-stable bound"):
        coarse.run(100, progress=False)
    sub = sim_of([square(-520, 0, 1000), square(520, 0, 1000)], [*NO_ENV, f"run.dt={T}", "run.substeps=40",
                                                                    "collision.on_unstable_dt=error"], u=[0.3, -0.3])
    sub.run(20, progress=False)  # sub-stepping keeps it within the bound
    assert sub.state.u[0] < 0.3


def test_pathological_overlap_counted_or_fatal(caplog):
    polys = [square(0, 0, 1000), square(100, 0, 400)]
    sim = sim_of(polys, NO_ENV)
    sim.plugins[0].floesim_add_forces(state=sim.state, clock=sim.clock)
    assert sim.plugins[0].pathological_count == 1
    assert "overlap more than" in caplog.text
    strict = sim_of(polys, [*NO_ENV, "collision.on_pathological=error"])
    with pytest.raises(floesim.InstabilityError, match="pathological"):
        strict.step()


def test_coast_polygon_blocks_floe(tmp_path):
    from floesim.model.floe_field import write_geojson

    island = shapely.Polygon([(540, -3000), (2540, -3000), (2540, 3000), (1540, 3500), (540, 3000)])
    write_geojson(tmp_path / "coast.geojson", [island], h=1.0)
    sim = sim_of([square(0, 0, 1000)], [*NO_ENV, f"coast.source={tmp_path / 'coast.geojson'}",
                                        "collision.friction=none", f"run.dt={contact_time() / 30}"], u=0.4)
    for _ in range(1500):
        sim.step()
    assert sim.state.u[0] < 0  # bounced off the island
    assert not sim.state.polygons()[0].intersects(island)


def test_spring_friction_sticks_then_slips():
    """Incremental spring: a small tangential push is held elastically (stick)."""
    sim = sim_of([square(0, 0, 1000), square(895, 0, 800)], [*NO_ENV, "collision.friction=spring",
                                                               "collision.mu=0.5", "run.dt=0.5"], v=[0.0, 1e-4])
    sim.step()
    fy1 = sim.plugins[0].contacts.force[0, 1]
    sim.step()
    fy2 = sim.plugins[0].contacts.force[0, 1]
    # Floe 1 slides in +y along floe 0: the spring drags floe 0 along +y, growing while it sticks.
    assert 0 < fy1 < fy2
    assert abs(sim.plugins[0].contacts.force[0, 3]) < 0.5 * sim.plugins[0].contacts.force[0, 2]


def wall_bounces(integrator, dt, bounces=20):
    """Kinetic energy after a frictionless floe bounces ``bounces`` times between two walls."""
    sim = sim_of([square(0, 0, 1000)], ["drag=none", "ocean=none", "atmos=none", "domain.x0=-1000", "domain.x1=1000",
                                        "domain.y0=-5000", "domain.y1=5000", *WALLS, "collision.friction=none",
                                        f"run.dt={dt}", f"integrator={integrator}"], u=0.3)
    ke0 = sim.state.kinetic_energy()
    sim.run(int(round(bounces * (1000 / 0.3) / dt)), progress=False)
    return sim.state.kinetic_energy() / ke0


@pytest.mark.slow  # ~120 s: 20 wall bounces with each integrator
def test_symplectic_euler_keeps_contact_energy_where_ab2_gains():
    dt = contact_time() / 10
    ab2 = wall_bounces("ab2", dt)
    symplectic = wall_bounces("symplectic_euler", dt)
    assert abs(symplectic - 1) < 0.01  # bounded energy error
    assert ab2 > 1.2  # AB2 pumps energy into undamped contacts at this step


def test_rim_travel_matches_numpy():
    """The approach growth kernel gives the NumPy expression's bits, non-finite entries zeroed."""
    from floesim.plugins.collision import _rim_travel

    rng = np.random.default_rng(4)
    n = 1000
    u, v, omega = rng.normal(size=n) * 0.3, rng.normal(size=n) * 0.3, rng.normal(size=n) * 1e-4
    rmax = rng.uniform(50, 5000, n)
    u[:3] = [np.nan, np.inf, 1e308]
    v[:3] = [0.0, 1.0, 1e308]
    with np.errstate(over="ignore", invalid="ignore"):
        ref = (np.hypot(u, v) + np.abs(omega) * rmax) * 2.5
    ref[~np.isfinite(ref)] = 0.0
    assert _rim_travel(u, v, omega, rmax, 2.5).tobytes() == ref.tobytes()
