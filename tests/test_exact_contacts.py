"""Contact forces against their closed forms (docs/physics/model.md sections 4 and 5, eq. 9), to 1e-9.

Each test puts two axis-aligned squares (or a square and a wall) in a known
overlap, evaluates the contact forces once and compares them with the formula
computed here from shapely geometry: a 1 % change of any coefficient fails.
"""

import math

import numpy as np
import pytest

import floesim
from conftest import square

E, NU, MU = 5e7, 0.3, 0.25
G = E / (2 * (1 + NU))
RHO = 920.0
QUIET = ["drag=none", "ocean=none", "atmos=none", "integrator=ab2", "run.substeps=1", "domain.x0=-1e5",
         "domain.x1=1e5", "domain.y0=-1e5", "domain.y1=1e5", f"collision.E={E}", f"collision.nu={NU}",
         f"collision.mu={MU}"]
WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]

# Floe i: 1 km square, 1.0 m thick, at the origin.  Floe j: 600 m square, 2.5 m thick, its west
# edge 12 m inside i's east edge and its centre 100 m north: the overlap is the 12 m x 600 m strip
# [488, 500] x [-200, 400], whose two boundary crossings are 600 m apart.
SIDE_I, SIDE_J, H_I, H_J, DEPTH, NORTH = 1000.0, 600.0, 1.0, 2.5, 12.0, 100.0
X_J = SIDE_I / 2 + SIDE_J / 2 - DEPTH


def pair_sim(overrides=(), u=(0.0, 0.0), v=(0.0, 0.0), omega=(0.0, 0.0)):
    cfg = floesim.compose(["floes.count=0", *QUIET, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 0.0, SIDE_I), square(X_J, NORTH, SIDE_J)], [H_I, H_J], u=list(u), v=list(v),
              omega=list(omega))
    return floesim.Simulation(cfg, state=state, output=False)


def collision_of(sim):
    return next(p for p in sim.plugins if p.key == "collision")


def forces_of(sim):
    s = sim.state
    s.force_x[:] = 0.0
    s.force_y[:] = 0.0
    s.torque[:] = 0.0
    collision_of(sim).floesim_add_forces(state=s, clock=sim.clock)
    return s


def overlap_of(sim):
    a, b = sim.state.polygons()[:2]
    return a.intersection(b)


def plate_stiffness(h_i, a_i, h_j, a_j):
    """K = E h_i h_j / (h_i sqrt(A_j) + h_j sqrt(A_i)) (N m⁻³)."""
    return E * h_i * h_j / (h_i * math.sqrt(a_j) + h_j * math.sqrt(a_i))


def test_floe_floe_normal_force_is_plate_stiffness_times_overlap_area():
    sim = pair_sim(["collision.friction=none"])
    s = forces_of(sim)
    inter = overlap_of(sim)
    assert inter.area == pytest.approx(DEPTH * SIDE_J, rel=1e-12)
    K = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2)
    F = K * inter.area
    # i is pushed west (away from j), j east; nothing along y.
    assert s.force_x[0] == pytest.approx(-F, rel=1e-9)
    assert s.force_x[1] == pytest.approx(F, rel=1e-9)
    assert abs(s.force_y).max() < 1e-9 * F
    # The force acts at the overlap's centroid: torque (R − X) × F about each centroid.
    R = inter.centroid
    assert s.torque[0] == pytest.approx(-(R.y - 0.0) * -F, rel=1e-9)
    assert s.torque[1] == pytest.approx(-(R.y - NORTH) * F, rel=1e-9)


def test_plate_stiffness_uses_each_floe_thickness_and_area_in_the_right_place():
    """Swapping the thicknesses changes K by the formula (h and √A are not symmetric in K)."""
    sim = pair_sim(["collision.friction=none"])
    sim.state.set_thickness(np.array([H_J, H_I]))
    s = forces_of(sim)
    K = plate_stiffness(H_J, SIDE_I ** 2, H_I, SIDE_J ** 2)
    assert s.force_x[1] == pytest.approx(K * overlap_of(sim).area, rel=1e-9)


def test_wall_normal_force_is_E_h_over_root_area_times_overlap():
    """Against a wall (infinite stiffness) K = E h / sqrt(A)."""
    h, side, depth = 1.3, 800.0, 7.0
    cfg = floesim.compose(["floes.count=0", *QUIET[:4], "domain.x0=-5000", f"domain.x1={side / 2 - depth}",
                           "domain.y0=-5000", "domain.y1=5000", *WALLS, f"collision.E={E}",
                           "collision.friction=none"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 250.0, side)], h)
    sim = floesim.Simulation(cfg, state=state, output=False)
    s = forces_of(sim)
    F = E * h / side * depth * side
    assert s.force_x[0] == pytest.approx(-F, rel=1e-9)
    assert abs(s.force_y[0]) < 1e-9 * F
    assert abs(s.torque[0]) < 1e-9 * F * side  # the overlap strip's centroid is level with the floe's


def test_contact_stress_is_eq_9():
    """σ = (f ⊗ r + r ⊗ f) / (2 A h) per floe, r from its centroid to the overlap centroid."""
    sim = pair_sim(["collision.friction=spring"], v=(0.0, 0.01))
    s = forces_of(sim)
    R = np.array(overlap_of(sim).centroid.coords[0])
    for row, sign in ((0, 1.0), (1, -1.0)):
        f = np.array([s.force_x[row], s.force_y[row]])
        r = R - np.array([s.x[row], s.y[row]])
        want = (np.outer(f, r) + np.outer(r, f)) / (2 * s.area[row] * s.h[row])
        got = s.fields["stress"][row]
        assert np.allclose(got, want, rtol=1e-9, atol=1e-9 * abs(want).max()), (row, got, want)
        assert abs(f[1]) > 0  # the tangential force enters the off-diagonal terms


def test_spring_friction_first_step_is_kt_vt_dt():
    """First step of a new contact: F_t = k_t v_t Δt, k_t = K (G/E) c, c the chord (600 m), v_t the
    relative rigid-body velocity along t = ẑ × n at the overlap centroid (spin included)."""
    dt = 10.0
    omega_i = 2e-6
    sim = pair_sim(["collision.friction=spring", f"run.dt={dt}"], v=(0.0, 0.01), omega=(omega_i, 0.0))
    s = forces_of(sim)
    inter = overlap_of(sim)
    R = inter.centroid
    K = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2)
    chord = SIDE_J
    assert collision_of(sim).contacts.regions.chord[0] == pytest.approx(chord, rel=1e-12)
    # n = (−1, 0) on i (pushes i west), t = ẑ × n = (0, −1); v_t = (v_j(R) − v_i(R)) · t.
    vi_y = 0.0 + omega_i * (R.x - 0.0)
    vt = -(0.01 - vi_y)
    ft = K * (G / E) * chord * vt * dt
    assert abs(ft) < MU * K * inter.area  # below the Coulomb cap: the spring law itself is tested
    fn = K * inter.area
    assert s.force_x[0] == pytest.approx(-fn, rel=1e-9)
    assert s.force_y[0] == pytest.approx(-ft, rel=1e-9)  # F_t t with t = (0, −1)
    assert s.force_y[1] == pytest.approx(ft, rel=1e-9)


def test_spring_friction_slips_at_mu_times_normal_force():
    sim = pair_sim(["collision.friction=spring"], v=(0.0, 5.0))
    s = forces_of(sim)
    fn = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2) * overlap_of(sim).area
    assert s.force_y[0] == pytest.approx(MU * fn, rel=1e-9)
    assert s.force_y[1] == pytest.approx(-MU * fn, rel=1e-9)


def test_paper_friction_saturates_at_mu_times_normal_force():
    """Eq. 6–8: c G Δt |F_n| |v_t| is far above μ|F_n| for any slip, so F_t = μ|F_n| against v_t."""
    sim = pair_sim(["collision.friction=paper"], v=(0.0, 1e-6))
    s = forces_of(sim)
    fn = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2) * overlap_of(sim).area
    assert s.force_y[0] == pytest.approx(MU * fn, rel=1e-9)


def effective_tangential_inverse_mass(s, R):
    """1/m_t = Σ_k 1/m_k + (r_k × t)²/I_k along t = (0, −1), I of a square = m a²/6."""
    total = 0.0
    for row, side in ((0, SIDE_I), (1, SIDE_J)):
        m = RHO * s.h[row] * side * side
        inertia = m * side * side / 6
        rx = R.x - s.x[row]
        arm = rx * -1.0  # (r × t) with t = (0, −1): rx ty − ry tx
        total += 1 / m + arm * arm / inertia
    return total


def test_capped_friction_is_the_stable_viscous_coefficient_times_slip():
    """friction=capped: eq. 6's coefficient capped at C m_t / Δt, so F_t = C m_t |v_t| / Δt below μ|F_n|."""
    dt, safety = 10.0, 0.3
    sim = pair_sim(["collision.friction=capped", f"run.dt={dt}", f"collision.stable_dt_safety={safety}"],
                   v=(0.0, 1e-4))
    s = forces_of(sim)
    R = overlap_of(sim).centroid
    m_t = 1 / effective_tangential_inverse_mass(s, R)
    ft = safety * m_t / dt * 1e-4
    assert ft < MU * plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2) * overlap_of(sim).area
    assert s.force_y[0] == pytest.approx(ft, rel=1e-9)


def test_region_stable_dt_is_safety_over_root_of_stiffness_over_effective_mass():
    """Stable step of a contact C / sqrt(K c / m_eff) along n (spring friction: the stiffer of
    the normal and tangential springs; here the normal one), 1/m_eff = Σ 1/m + (r × n)²/I."""
    safety = 0.3
    sim = pair_sim(["collision.friction=none", f"collision.stable_dt_safety={safety}"])
    forces_of(sim)
    s = sim.state
    R = overlap_of(sim).centroid
    inv_m = 0.0
    for row, side in ((0, SIDE_I), (1, SIDE_J)):
        m = RHO * s.h[row] * side * side
        ry = R.y - s.y[row]
        arm = -ry * -1.0  # (r × n), n = (−1, 0): rx ny − ry nx
        inv_m += 1 / m + arm * arm / (m * side * side / 6)
    K = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2)
    want = safety / math.sqrt(K * SIDE_J * inv_m)
    assert collision_of(sim).min_contact_dt == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("damping", [0.2])
def test_normal_dashpot_adds_two_zeta_root_k_m_times_closing_speed(damping):
    """F_n = K A + 2 ζ sqrt(K c m_eff) v_close, c the chord, m_eff the effective normal mass."""
    closing = 0.02
    sim = pair_sim(["collision.friction=none", f"collision.damping={damping}"], u=(closing, 0.0))
    s = forces_of(sim)
    R = overlap_of(sim).centroid
    inv_m = 0.0
    for row, side in ((0, SIDE_I), (1, SIDE_J)):
        m = RHO * s.h[row] * side * side
        arm = R.y - s.y[row]
        inv_m += 1 / m + arm * arm / (m * side * side / 6)
    K = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2)
    # i moves east into j: closing speed along n = (−1, 0) is (v_j − v_i)·n = +closing.
    fn = K * overlap_of(sim).area + 2 * damping * math.sqrt(K * SIDE_J / inv_m) * closing
    assert s.force_x[0] == pytest.approx(-fn, rel=1e-9)


def test_paper_friction_below_saturation_is_c_G_dt_Fn_times_slip():
    """Eq. 6 unsaturated: F_t = c G Δt |F_n| |v_t| when that is below μ|F_n| (a slip of 1e-22 m/s)."""
    dt, slip = 10.0, 1e-22
    sim = pair_sim(["collision.friction=paper", f"run.dt={dt}"], v=(0.0, slip))
    s = forces_of(sim)
    fn = plate_stiffness(H_I, SIDE_I ** 2, H_J, SIDE_J ** 2) * overlap_of(sim).area
    ft = SIDE_J * G * dt * fn * slip
    assert ft < 1e-3 * MU * fn
    assert s.force_y[0] == pytest.approx(ft, rel=1e-9)
    assert s.force_y[1] == pytest.approx(-ft, rel=1e-9)


def test_contact_torques_are_r_cross_f_about_each_centroid():
    """A floe j whose centroid is not level with the overlap's: both torques are (R − X) × F with R the
    overlap centroid, F = ±(F_x, F_y) (normal and friction), for floe i and floe j alike."""
    # j's west edge x = 488 for y in [−200, 400], then a slanted edge leaving i's east side at y ≈ 454: the two
    # boundary crossings lie on x = 500, so the normal is along x; j's centroid is well north of the overlap's.
    j = np.array([[488.0, -200.0], [1088.0, -200.0], [1088.0, 900.0], [600.0, 900.0], [488.0, 400.0]])
    cfg = floesim.compose(["floes.count=0", *QUIET, "collision.friction=spring"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 0.0, SIDE_I), j], [H_I, H_J], v=[0.0, 0.01])
    sim = floesim.Simulation(cfg, state=state, output=False)
    s = forces_of(sim)
    a, b = s.polygons()
    R = a.intersection(b).centroid
    assert abs(R.y - s.y[1]) > 100 and abs(s.force_y[0]) > 1e-3 * abs(s.force_x[0])
    for row in (0, 1):
        want = (R.x - s.x[row]) * s.force_y[row] - (R.y - s.y[row]) * s.force_x[row]
        assert s.torque[row] == pytest.approx(want, rel=1e-9), row
    assert s.force_x[1] == -s.force_x[0] and s.force_y[1] == -s.force_y[0]


@pytest.mark.parametrize("offset", [(30.0, -40.0), (0.0, 0.0)])
def test_a_floe_wholly_inside_another_is_pushed_out_along_the_centre_line(offset):
    """Degenerate contact (the overlap is all of the small floe: no boundary crossing, zero area
    gradient): the normal is the line between the centroids, or x when they coincide; the force is
    still K A with A the small floe's area, equal and opposite."""
    cfg = floesim.compose(["floes.count=0", *QUIET, "collision.friction=none", "floes.allow_overlap=true"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 0.0, SIDE_I), square(offset[0], offset[1], 100.0)], [H_I, H_J])
    sim = floesim.Simulation(cfg, state=state, output=False)
    s = forces_of(sim)
    F = plate_stiffness(H_I, SIDE_I ** 2, H_J, 100.0 ** 2) * 100.0 ** 2
    d = np.array([0.0 - offset[0], 0.0 - offset[1]])
    n = d / np.linalg.norm(d) if np.any(d) else np.array([1.0, 0.0])
    assert s.force_x[0] == pytest.approx(F * n[0], rel=1e-9, abs=1e-9 * F)
    assert s.force_y[0] == pytest.approx(F * n[1], rel=1e-9, abs=1e-9 * F)
    assert s.force_x[1] == -s.force_x[0] and s.force_y[1] == -s.force_y[0]


def test_dashpot_against_a_moving_wall_sees_the_wall_velocity():
    """A floe at rest touching the north wall as it moves in at w: closing speed w, so
    F_n = K A + 2 ζ sqrt(K c m) w with K = E h / sqrt(A), c the contact's chord (the floe's side)."""
    h, side, depth, w, zeta = 1.2, 800.0, 6.0, 0.3, 0.4
    cfg = floesim.compose(["floes.count=0", *QUIET[:4], "domain.x0=-5000", "domain.x1=5000", "domain.y0=-5000",
                           f"domain.y1={side / 2 - depth}", *WALLS, "domain.north.type=moving",
                           f"domain.north.velocity={w}", f"collision.E={E}", "collision.friction=none",
                           f"collision.damping={zeta}"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(0.0, 0.0, side)], h)
    sim = floesim.Simulation(cfg, state=state, output=False)
    s = forces_of(sim)
    K = E * h / side
    m = RHO * h * side * side
    fn = K * depth * side + 2 * zeta * math.sqrt(K * side * m) * w
    assert s.force_y[0] == pytest.approx(-fn, rel=1e-9)
    assert abs(s.force_x[0]) < 1e-9 * fn
