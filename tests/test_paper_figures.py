"""Figures on the paper's axes (issue 20): the size spectrum's binning and slope, the gamma ITD fit,
the Hibler ellipse and the floe stresses against it, and the floesim-plot commands that draw them."""

import math

import numpy as np
import pytest
from PIL import Image

import floesim
from floesim.analysis import statistics as analysis
from floesim.analysis import plot_cli
from floesim.plugins.fracture.criteria import Hibler
from conftest import square


# ------------------------------------------------------------------ size spectrum
def test_size_bins_and_counts_by_hand():
    # L = 150, 300 | 350, 900 | 1200 | 5000 m; two bins per decade: edges 100, 316, 1000, 3162, 10000 m.
    sizes = np.array([150.0, 300.0, 350.0, 900.0, 1200.0, 5000.0])
    spec = analysis.spectrum_of(sizes ** 2, 4e6, per_decade=2)  # a 4 km² region
    np.testing.assert_allclose(spec.edges, [100, 10 ** 2.5, 1000, 10 ** 3.5, 10000], rtol=1e-12)
    assert spec.counts.tolist() == [2, 2, 1, 1]
    np.testing.assert_allclose(spec.per_bin, [0.5, 0.5, 0.25, 0.25], rtol=1e-12)  # floes per km²
    widths_km = np.diff(spec.edges) / 1e3
    np.testing.assert_allclose(spec.per_size, spec.per_bin / widths_km, rtol=1e-12)
    np.testing.assert_allclose(spec.centres, np.sqrt(spec.edges[1:] * spec.edges[:-1]), rtol=1e-12)
    # Given edges are used as they are; a floe on an inner edge counts in the bin above it.
    spec = analysis.spectrum_of(sizes ** 2, 1e6, bins=[100.0, 350.0, 6000.0])
    assert spec.counts.tolist() == [2, 4]


@pytest.mark.parametrize("alpha", [2.0, 1.75])
def test_slope_of_power_law_samples(alpha):
    """p(A) ∝ A^-alpha from A = 1 km²: floes per km² per km of L go as L^(1 - 2 alpha), per log bin as
    L^(2 - 2 alpha).  20 000 floes, populated bins from L = 1 km: the slopes within 0.1."""
    rng = np.random.default_rng(7)
    areas = 1e6 * rng.uniform(size=20_000) ** (-1.0 / (alpha - 1.0))
    spec = analysis.spectrum_of(areas, 1e10, fit_min=1000.0)
    assert spec.fit_bins >= 5
    assert spec.slope == pytest.approx(1 - 2 * alpha, abs=0.1)
    assert spec.slope_per_bin == pytest.approx(2 - 2 * alpha, abs=0.1)
    assert spec.slope_per_bin - spec.slope == pytest.approx(1.0, abs=1e-9)  # log bins: width ∝ L
    assert spec.alpha.alpha == pytest.approx(alpha, abs=0.05)
    assert spec.slope_from_alpha == pytest.approx(spec.slope, abs=0.15)


# ------------------------------------------------------------------ gamma ITD
@pytest.mark.parametrize("k, theta", [(4.0, 0.3), (1.6, 0.9)])
def test_gamma_fit_recovers_parameters(k, theta):
    rng = np.random.default_rng(3)
    h = rng.gamma(k, theta, size=40_000)
    mle = analysis.fit_gamma(h)
    moments = analysis.fit_gamma(h, method="moments")
    # Standard errors at n = 40 000 are ~0.7 % (k) and ~0.8 % (theta): 3 % is four of them.
    for fit in (mle, moments):
        assert fit.shape == pytest.approx(k, rel=0.03)
        assert fit.scale == pytest.approx(theta, rel=0.03)
    # The MLE's defining equations: mean = k theta exactly, ln k - psi(k) = ln mean - <ln h>.
    from scipy.special import digamma

    assert mle.mean == pytest.approx(h.mean(), rel=1e-12)
    assert math.log(mle.shape) - digamma(mle.shape) == pytest.approx(math.log(h.mean()) - np.log(h).mean(), rel=1e-9)
    # The density integrates to one.
    x = np.linspace(0, 40 * theta * k, 400_001)
    assert np.trapezoid(mle.pdf(x), x) == pytest.approx(1.0, abs=1e-6)


def test_gamma_weights_are_repetitions():
    """Area weights: a floe of weight 3 counts as three floes of weight 1."""
    rng = np.random.default_rng(4)
    h = rng.gamma(3.0, 0.4, size=200)
    w = rng.integers(1, 5, size=200)
    weighted, repeated = analysis.fit_gamma(h, w), analysis.fit_gamma(np.repeat(h, w))
    assert weighted.shape == pytest.approx(repeated.shape, rel=1e-10)
    assert weighted.scale == pytest.approx(repeated.scale, rel=1e-10)
    assert math.isnan(analysis.fit_gamma(np.full(5, 0.5)).shape)


# ------------------------------------------------------------------ yield curve
def test_hibler_ellipse_closed_form():
    P, e = 3.0e4, 2.0
    s1, s2 = analysis.hibler_ellipse(P, e, n=721)
    s_i, s_ii = 0.5 * (s1 + s2), 0.5 * (s1 - s2)
    np.testing.assert_allclose(((s_i + P / 2) / (P / 2)) ** 2 + (s_ii / (P / (2 * e))) ** 2, 1.0, rtol=1e-12)
    assert (s1[0], s2[0]) == pytest.approx((0.0, 0.0), abs=1e-9)  # through the origin
    assert (s1[360], s2[360]) == pytest.approx((-P, -P), rel=1e-12)  # and isotropic compression -P
    assert s_ii.max() == pytest.approx(P / (2 * e), rel=1e-5)  # widest shear at s_I = -P/2
    # The criterion the fracture plugin runs agrees: just inside holds, just outside fails.
    hibler = Hibler(P_star=1.0, C=20.0, e=e)
    centre = -P / 2
    inside = hibler._outside(P, centre + 0.99 * (s1 - centre), centre + 0.99 * (s2 - centre))
    outside = hibler._outside(P, centre + 1.01 * (s1 - centre), centre + 1.01 * (s2 - centre))
    assert not inside.any() and outside.all()


@pytest.fixture(scope="module")
def fracture_store(tmp_path_factory):
    """16 overlapping 10 km squares in a 40 km walled box under a westerly wind, Hibler fracture (P* = 300)."""
    path = tmp_path_factory.mktemp("figures") / "run.zarr"
    cfg = floesim.compose(["floes.count=0", "run.steps=60", "run.dt=10", "output.every=10", f"output.path={path}",
                           "atmos=westerly", "domain.x0=-20000", "domain.x1=20000", "domain.y0=-20000",
                           "domain.y1=20000", "fracture=default", "fracture.P_star=300", "fracture.every=10",
                           "grid.nx=4", "grid.ny=4"])
    state = floesim.FloeState(920.0)
    gx, gy = np.meshgrid(np.arange(-15e3, 15.1e3, 10e3), np.arange(-15e3, 15.1e3, 10e3))
    state.add([square(x, y, 10_040.0) for x, y in zip(gx.ravel(), gy.ravel())],
              np.random.default_rng(2).uniform(0.5, 2.0, gx.size))
    floesim.Simulation(cfg, state=state).run()
    return path


def test_floe_stresses_against_the_store(fracture_store):
    tree = floesim.open_output(fracture_store)
    assert float(tree["summary"]["fracture_count"][-1]) > 0
    cfg, frac = analysis._fracture_config(tree)
    lin = tree["lineage"].to_dataset()
    times = tree["summary"]["time"].values
    for k in range(times.size):
        fs = analysis.floe_stresses(tree, k)
        floes = floesim.floes_at(tree, k)
        # Principal values of the stored tensor, by numpy's eigen-solver.
        eig = np.linalg.eigvalsh(np.asarray(floes["stress_accumulated"].values))
        np.testing.assert_allclose(fs.sigma1, eig[:, 1], rtol=1e-9, atol=1e-9 * np.abs(eig).max())
        np.testing.assert_allclose(fs.sigma2, eig[:, 0], rtol=1e-9, atol=1e-9 * np.abs(eig).max())
        # The criterion's stored P = P* h̄ exp(-C (1 - c)), h̄ the mean floe thickness (fracture.thickness:
        # mean), c = floe area / domain area (fixed walls), at most 1 (the squares overlap: 1.008).
        assert fs.strength_source == "stored"
        c = min(1.0, floes["area"].values.sum() / 1.6e9)
        np.testing.assert_allclose(fs.strength, 300.0 * floes["h"].values.mean() * np.exp(-20.0 * (1 - c)), rtol=1e-12)
        np.testing.assert_allclose(analysis._strength_from_config(tree, cfg, frac, k, floes["h"].values,
                                                                  floes["area"].values), fs.strength, rtol=1e-12)
        # What the criterion failed (eligible floes) lies outside the ellipse.
        assert not (np.asarray(floes["fracture_failing"].values, bool) & ~fs.outside).any()
        # Floes flagged as fracturing are exactly the parents of fracture pieces made in the next interval.
        if k + 1 < times.size:
            made = (lin["time"].values > times[k]) & (lin["time"].values <= times[k + 1])
            parents = set(lin["parent"].values[made].tolist())
            assert set(fs.floe_id[fs.fractures].tolist()) == parents
    assert not analysis.floe_stresses(tree, -1).fractures.any()


def test_region_area_and_spectrum_of_store(fracture_store):
    tree = floesim.open_output(fracture_store)
    assert analysis.region_area(tree) == pytest.approx(1.6e9, rel=1e-12)
    assert analysis.region_area(tree, within=[0, 20000, -20000, 20000]) == pytest.approx(8e8, rel=1e-12)
    spec = analysis.size_spectrum(tree, -1)
    assert spec.counts.sum() == int(tree["summary"]["floe_count"][-1])
    series = analysis.size_spectrum_series(tree)
    assert series.slope.values[-1] == pytest.approx(spec.slope, rel=1e-12) or np.isnan(spec.slope)
    ds = analysis.thickness_distribution(tree)
    gamma = analysis.thickness_gamma(tree, -1)
    assert float(ds.gamma_shape[-1]) == pytest.approx(gamma.shape, rel=1e-12)
    assert float(ds["mode"][-1]) in ds.h.values


# ------------------------------------------------------------------ floesim-plot
def _png_size(path):
    assert path.stat().st_size > 1000
    with Image.open(path) as im:
        return im.size


def test_plot_commands_write_pngs(fracture_store, tmp_path, capsys):
    for command, size, extra in (("fsd", (1100, 450), []), ("fsd", (1100, 450), ["--convention", "per_bin"]),
                                 ("itd", (1100, 450), []), ("stress", (650, 600), []),
                                 ("stress", (650, 600), ["--time", "3", "--within", "-20000,0,-20000,20000"])):
        out = tmp_path / f"{command}.png"
        assert plot_cli.main([command, str(fracture_store), "-o", str(out), *extra]) == 0
        assert _png_size(out) == size, command
    assert "wrote" in capsys.readouterr().out


def test_stress_needs_a_fracture_run(tmp_path, capsys):
    path = tmp_path / "plain.zarr"
    cfg = floesim.compose(["floes.count=4", "run.steps=2", "output.every=1", f"output.path={path}"])
    floesim.Simulation(cfg).run()
    assert plot_cli.main(["stress", str(path), "-o", str(tmp_path / "s.png")]) == 2
    assert "no fracture" in capsys.readouterr().err
