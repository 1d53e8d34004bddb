"""floesim.analysis against synthetic truth and the `powerlaw` package."""

import warnings

import numpy as np
import pytest
import shapely

import floesim
from floesim.analysis import (fit_powerlaw, floe_size_distribution, gate_flux, summary_series,
                              thickness_distribution)
from conftest import single_floe_sim, square


def pareto(alpha, n, x_min, rng):
    """Samples of pdf ∝ x^-alpha for x >= x_min (inverse transform)."""
    return x_min * (1.0 - rng.random(n)) ** (-1.0 / (alpha - 1.0))


@pytest.mark.parametrize("alpha", [2.0, 3.0])
def test_fit_recovers_exponent_within_its_error(alpha):
    rng = np.random.default_rng(7)
    # A power-law tail above 1 km² on top of a lognormal body of smaller floes.
    tail = pareto(alpha, 5000, 1e6, rng)
    fit = fit_powerlaw(tail)
    assert abs(fit.alpha - alpha) < 3 * fit.sigma, fit
    assert fit.sigma == pytest.approx((fit.alpha - 1) / np.sqrt(fit.n_tail))
    assert fit.n_tail > 2500
    # With a non-power-law body below x_min, the KS criterion must find the tail's start.
    body = rng.lognormal(np.log(2e5), 0.4, 3000)
    body = body[body < 1e6]
    mixed = fit_powerlaw(np.concatenate([body, tail]))
    assert abs(mixed.alpha - alpha) < 3 * mixed.sigma, mixed
    assert 0.8e6 < mixed.x_min < 2e6, mixed


def test_fit_matches_powerlaw_package():
    powerlaw = pytest.importorskip("powerlaw")
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.lognormal(0.0, 0.5, 2000), pareto(2.2, 3000, 2.0, rng)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = powerlaw.Fit(x, verbose=False)
        ref_fixed = powerlaw.Fit(x, xmin=3.0, verbose=False)
    # Same x_min: the same closed-form estimator, to rounding.
    ours = fit_powerlaw(x, x_min=3.0)
    assert ours.alpha == pytest.approx(ref_fixed.power_law.alpha, rel=1e-9)
    ref_err = getattr(ref_fixed.power_law, "standard_err", None) or ref_fixed.power_law.sigma
    assert ours.sigma == pytest.approx(ref_err, rel=1e-9)
    # x_min by KS: the two implementations choose nearby x_min and agree within the error.
    auto = fit_powerlaw(x)
    assert abs(auto.alpha - ref.power_law.alpha) < 2 * auto.sigma, (auto, ref.power_law.alpha)
    assert abs(np.log(auto.x_min / ref.power_law.xmin)) < np.log(1.5), (auto.x_min, ref.power_law.xmin)


def test_fit_of_too_few_values_is_nan():
    assert np.isnan(fit_powerlaw([1.0, 2.0, 3.0]).alpha)
    assert np.isnan(fit_powerlaw([]).alpha)


def _drifting_floe_store(tmp_path, u=1.0, v=0.0, steps=100, extra=()):
    path = tmp_path / "run.zarr"
    sim = single_floe_sim(["drag=none", "collision=none", "grid=none", "run.dt=10", f"run.steps={steps}",
                           "output.every=5", f"output.path={path}", *extra], u=u, v=v, output=True)
    sim.run()
    return floesim.open_output(path)


def test_gate_flux_of_one_crossing_floe_is_its_area(tmp_path):
    # A 1 km square at the origin moving east at 1 m/s for 1000 s crosses x = 500 m once.
    tree = _drifting_floe_store(tmp_path)
    # Gate drawn from north to south: moving east is to its left (positive).
    flux = gate_flux(tree, (500.0, 3000.0), (500.0, -3000.0))
    area = 1.0e6
    assert float(flux.cumulative_area[-1]) == pytest.approx(area, rel=1e-12)
    assert float(flux.cumulative_mass[-1]) == pytest.approx(area * 920.0, rel=1e-12)
    dt = np.diff(tree["summary"]["time"].values)
    assert float((flux.area_flux_positive * dt).sum()) == pytest.approx(area, rel=1e-12)
    assert float(flux.area_flux_negative.sum()) == 0.0
    # Reversed gate: the same crossing counts negative.
    back = gate_flux(tree, (500.0, -3000.0), (500.0, 3000.0))
    assert float(back.cumulative_area[-1]) == pytest.approx(-area, rel=1e-12)
    # A gate the floe never reaches, and one it passes beside.
    assert float(gate_flux(tree, (1500.0, 3000.0), (1500.0, -3000.0)).cumulative_area[-1]) == 0.0
    assert float(gate_flux(tree, (500.0, 3000.0), (500.0, 100.0)).cumulative_area[-1]) == 0.0


def test_gate_flux_ignores_periodic_jumps(tmp_path):
    # Periodic east-west domain of 10 km: the floe wraps once but crosses a gate at x = 0 twice
    # (x: 0 -> 12 km in 12 000 s with u = 1 m/s, gate at x = 1 km crossed at 1 000 s and 11 000 s).
    tree = _drifting_floe_store(tmp_path, steps=1200, extra=[
        "domain.x0=-5000", "domain.x1=5000", "domain.east.type=periodic", "domain.west.type=periodic"])
    flux = gate_flux(tree, (1000.0, 3000.0), (1000.0, -3000.0))
    assert float(flux.cumulative_area[-1]) == pytest.approx(2.0e6, rel=1e-12)


def test_thickness_distribution_and_fsd_per_time(tmp_path):
    rng = np.random.default_rng(0)
    cfg = floesim.compose(["floes.count=0", "drag=none", "collision=none", "grid=none", "run.steps=20",
                           "output.every=10", f"output.path={tmp_path / 'r.zarr'}",
                           "domain.x0=-1e6", "domain.x1=1e6", "domain.y0=-1e6", "domain.y1=1e6"])
    state = floesim.FloeState(920.0)
    sides = np.sqrt(pareto(2.5, 600, 1e6, rng))
    h = rng.choice([0.5, 1.0, 2.0], sides.size)
    centres = np.column_stack((np.arange(sides.size) % 30, np.arange(sides.size) // 30)) * 40_000.0 - 6e5
    state.add([square(cx, cy, s) for (cx, cy), s in zip(centres, sides)], h)
    floesim.Simulation(cfg, state=state).run()
    tree = floesim.open_output(tmp_path / "r.zarr")
    areas = sides ** 2

    itd = thickness_distribution(tree, bins=[0.0, 0.75, 1.5, 2.5])
    assert itd.sizes["time"] == 3
    weights = np.array([areas[h == v].sum() for v in (0.5, 1.0, 2.0)]) / areas.sum()
    np.testing.assert_allclose(itd.area_fraction.values[-1], weights, rtol=1e-12)
    np.testing.assert_allclose((itd.g * np.diff([0.0, 0.75, 1.5, 2.5])).sum("h"), 1.0, rtol=1e-12)
    mean = np.sum(areas * h) / areas.sum()
    assert float(itd["mean"][0]) == pytest.approx(mean, rel=1e-12)
    assert float(itd["std"][0]) == pytest.approx(np.sqrt(np.sum(areas * (h - mean) ** 2) / areas.sum()), rel=1e-12)

    fsd = floe_size_distribution(tree)
    direct = fit_powerlaw(areas)
    np.testing.assert_allclose(fsd.alpha.values, direct.alpha, rtol=1e-10)
    assert abs(direct.alpha - 2.5) < 3 * direct.sigma
    # Inside a polygon: the floes whose centroid is in the left half.
    left = shapely.box(-1e6, -1e6, -1000.0, 1e6)
    inside = floe_size_distribution(tree, within=left)
    assert int(inside.floe_count[0]) == int((centres[:, 0] < 0).sum())
    assert float(inside.alpha[0]) == pytest.approx(fit_powerlaw(areas[centres[:, 0] < 0]).alpha, rel=1e-10)


def test_summary_series_mass_budget(tmp_path):
    tree = _drifting_floe_store(tmp_path, steps=20)
    ds = summary_series(tree)
    assert float(ds.days[-1]) == pytest.approx(200.0 / 86400.0)
    assert float(abs(ds.mass_budget_residual).max()) == 0.0
    assert "kinetic_energy" in ds and "floe_count" in ds


def test_coast_travels_with_the_run(tmp_path):
    coast = [shapely.box(2000.0, -1000.0, 3000.0, 1000.0), shapely.Polygon([(-4000, 0), (-3000, -500), (-3000, 500)])]
    from floesim.model.floe_field import write_geojson

    write_geojson(tmp_path / "coast.geojson", coast, 1.0)
    tree = _drifting_floe_store(tmp_path, steps=5, extra=[f"coast.source={tmp_path / 'coast.geojson'}"])
    polygons = floesim.floe_polygons(tree["coast"].to_dataset())
    assert len(polygons) == 2
    for got, want in zip(polygons, coast):
        assert got.is_valid
        assert got.symmetric_difference(want).area < 1e-9
    assert tree["coast"]["node_x"].attrs["units"] == "m"
