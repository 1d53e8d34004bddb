"""Drag, wind, Coriolis and tilt forces against the formulas of docs/physics/model.md section 3, to 1e-12.

The surface integrals are sums over the plugin's own quadrature points (their
accuracy is tested in ``test_drag.py`` and ``test_geometry.py``); here the
integrand is recomputed independently in NumPy, in the world frame, from the
formulas — quadratic ocean stress on the rigid-body relative velocity turned
by θ, quadratic wind stress, ``r × τ`` for the torque — for a rotated,
translating, spinning, non-square floe, in a uniform current (the uniform
kernel) and in sheared and rotating currents and winds (the field kernel).
Body forces are checked term by term: Coriolis ``−m f ẑ × U`` and tilt
``+m f ẑ × u_ocn``.
"""

import math

import numpy as np
import pytest

import floesim

RHO_AIR, CD_AIR, RHO_OCN, CD_OCN = 1.2, 1e-3, 1027.0, 3e-3
BIG = ["domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6", "collision=none", "integrator=ab2",
       "run.substeps=1"]
FLOE = np.array([[2000.0, 1000.0], [3100.0, 1200.0], [3300.0, 2100.0], [2500.0, 2600.0], [1800.0, 1900.0]])
U, V, OMEGA, ALPHA, H = 0.13, -0.07, 4e-5, 0.6, 1.4


def drag_sim(overrides):
    cfg = floesim.compose(["floes.count=0", *BIG, *overrides])
    state = floesim.FloeState(cfg.ice.density)
    state.add([FLOE], H, u=U, v=V, omega=OMEGA, alpha=ALPHA)
    sim = floesim.Simulation(cfg, state=state, output=False)
    drag = next(p for p in sim.plugins if p.key == "drag")
    s = sim.state
    s.force_x[:] = s.force_y[:] = s.torque[:] = 0.0
    drag.floesim_add_forces(state=s, clock=sim.clock)
    return sim, drag


def world_points(sim, drag):
    """The plugin's quadrature points in the world frame: offsets r from the centroid, and weights."""
    s = sim.state
    qx, qy, qw, _ = drag._points(s)
    c, si = math.cos(s.alpha[0]), math.sin(s.alpha[0])
    return c * qx - si * qy, si * qx + c * qy, qw


def reference(sim, drag, turning_deg, ocean=None, wind=None):
    """Force (N) and torque (N m) from the formulas at the plugin's points."""
    s = sim.state
    rx, ry, w = world_points(sim, drag)
    px, py = s.x[0] + rx, s.y[0] + ry
    tx, ty = np.zeros_like(rx), np.zeros_like(ry)
    if ocean is not None:
        uo, vo = ocean(px, py)
        du = uo - (s.u[0] - s.omega[0] * ry)  # rigid-body ice velocity U + ω ẑ × r
        dv = vo - (s.v[0] + s.omega[0] * rx)
        speed = np.hypot(du, dv)
        th = math.radians(turning_deg)
        tx += RHO_OCN * CD_OCN * speed * (math.cos(th) * du - math.sin(th) * dv)
        ty += RHO_OCN * CD_OCN * speed * (math.sin(th) * du + math.cos(th) * dv)
    if wind is not None:
        ua, va = wind(px, py)
        tx += RHO_AIR * CD_AIR * np.hypot(ua, va) * ua
        ty += RHO_AIR * CD_AIR * np.hypot(ua, va) * va
    return (w * tx).sum(), (w * ty).sum(), (w * (rx * ty - ry * tx)).sum()


def assert_forces(sim, want):
    s = sim.state
    fx, fy, t = want
    scale = math.hypot(fx, fy)
    assert s.force_x[0] == pytest.approx(fx, rel=1e-12, abs=1e-12 * scale)
    assert s.force_y[0] == pytest.approx(fy, rel=1e-12, abs=1e-12 * scale)
    assert s.torque[0] == pytest.approx(t, rel=1e-10, abs=1e-12 * abs(t))
    assert abs(t) > 0 and scale > 0


@pytest.mark.parametrize("turning", [0.0, 25.0, -15.0])
def test_uniform_current_drag_force_and_torque(turning):
    sim, drag = drag_sim(["ocean=uniform", "ocean.u=0.3", "ocean.v=0.1", "atmos=none",
                          f"drag.turning_angle={turning}"])
    want = reference(sim, drag, turning, ocean=lambda x, y: (np.full_like(x, 0.3), np.full_like(y, 0.1)))
    assert_forces(sim, want)


@pytest.mark.parametrize("turning", [0.0, 25.0])
@pytest.mark.parametrize("field, overrides, velocity", [
    ("shear", ["ocean.rate=2e-5", "ocean.y_ref=500"], lambda x, y: (2e-5 * (y - 500.0), 0.0 * x)),
    ("rotation", ["ocean.rate=3e-5", "ocean.x_center=1000", "ocean.y_center=-400"],
     lambda x, y: (-3e-5 * (y + 400.0), 3e-5 * (x - 1000.0))),
])
def test_field_current_drag_force_and_torque(turning, field, overrides, velocity):
    sim, drag = drag_sim([f"ocean={field}", *(o for o in overrides), "atmos=none", f"drag.turning_angle={turning}"])
    assert_forces(sim, reference(sim, drag, turning, ocean=velocity))


def test_uniform_wind_force_is_area_times_quadratic_stress_and_no_torque():
    sim, _ = drag_sim(["ocean=none", "atmos=uniform", "atmos.u=7", "atmos.v=-9"])
    s = sim.state
    tau = RHO_AIR * CD_AIR * math.hypot(7.0, -9.0) * np.array([7.0, -9.0])
    assert s.force_x[0] == pytest.approx(s.area[0] * tau[0], rel=1e-14)
    assert s.force_y[0] == pytest.approx(s.area[0] * tau[1], rel=1e-14)
    assert s.torque[0] == 0.0


def test_sheared_wind_stress_integral_with_a_current():
    sim, drag = drag_sim(["ocean=uniform", "ocean.u=0.2", "ocean.v=0.0", "atmos=shear", "atmos.rate=4e-3",
                          "atmos.y_ref=-1000", "drag.turning_angle=10"])
    want = reference(sim, drag, 10.0, ocean=lambda x, y: (np.full_like(x, 0.2), 0.0 * y),
                     wind=lambda x, y: (4e-3 * (y + 1000.0), 0.0 * x))
    assert_forces(sim, want)


def test_coriolis_force_is_minus_m_f_z_cross_u():
    f = 1.4e-4
    sim, _ = drag_sim(["ocean=none", "atmos=none", f"drag.coriolis_parameter={f}"])
    s = sim.state
    assert s.force_x[0] == pytest.approx(s.mass[0] * f * V, rel=1e-14)
    assert s.force_y[0] == pytest.approx(-s.mass[0] * f * U, rel=1e-14)
    assert s.torque[0] == 0.0


def test_tilt_force_is_plus_m_f_z_cross_ocean_velocity():
    """With the ice at rest (U = 0, no drag, no Coriolis) only the tilt acts: m f (−v_o, u_o)."""
    f, uo, vo = 1.2e-4, 0.25, -0.15
    cfg = floesim.compose(["floes.count=0", *BIG, "ocean=uniform", f"ocean.u={uo}", f"ocean.v={vo}", "atmos=none",
                           f"drag.coriolis_parameter={f}", "drag.sea_surface_tilt=true",
                           "drag.ocean_drag_coefficient=0"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([FLOE], H)
    sim = floesim.Simulation(cfg, state=state, output=False)
    drag = next(p for p in sim.plugins if p.key == "drag")
    drag.floesim_add_forces(state=state, clock=sim.clock)
    assert state.force_x[0] == pytest.approx(-state.mass[0] * f * vo, rel=1e-14)
    assert state.force_y[0] == pytest.approx(state.mass[0] * f * uo, rel=1e-14)
