"""Eulerian grid fields (paper 6.2, eq. 10) against shapely polygon ∩ cell areas, every field.

Four floes of different thickness, velocity and stress, two of them
overlapping and one across a cell corner, on a 3 × 2 grid of non-square
cells (so a swapped axis shows): concentration (the union of the floes),
thickness (volume / ice area), mass per area, mass-weighted velocity and
volume-weighted stress, each to 1e-12.
"""

import numpy as np
import pytest
import shapely

import floesim
from conftest import square

RHO = 920.0
NX, NY = 3, 2
X0, X1, Y0, Y1 = 0.0, 30_000.0, 0.0, 12_000.0  # cells 10 km × 6 km
WALLS = [f"domain.{s}.type=wall" for s in ("north", "south", "east", "west")]

FLOES = [square(5_000.0, 3_000.0, 2_000.0), square(9_500.0, 6_200.0, 3_000.0),
         square(10_500.0, 6_800.0, 1_500.0), np.array([[21_000.0, 1_000.0], [27_000.0, 2_000.0], [24_000.0, 5_500.0]])]
H = np.array([0.7, 1.9, 1.2, 2.6])
U = np.array([0.3, -0.1, 0.05, 0.2])
V = np.array([-0.2, 0.15, 0.4, 0.0])
STRESS = np.array([[[-3e4, 1e4], [1e4, -5e3]], [[2e3, -7e3], [-7e3, -4e4]], [[-1e5, 0.0], [0.0, 6e3]],
                   [[5e3, 2e3], [2e3, 1e3]]])


@pytest.fixture(scope="module")
def gridded():
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "atmos=none", f"grid.nx={NX}", f"grid.ny={NY}",
                           f"domain.x0={X0}", f"domain.x1={X1}", f"domain.y0={Y0}", f"domain.y1={Y1}", *WALLS,
                           "floes.allow_overlap=true"])
    state = floesim.FloeState(cfg.ice.density)
    state.add(FLOES, H, u=U, v=V)
    sim = floesim.Simulation(cfg, state=state, output=False)
    state.fields["stress"][:] = STRESS
    grid = next(p for p in sim.plugins if p.key == "grid")
    fields = {name: values for name, (values, _) in grid.fields(state).items()}
    return sim, fields


def cell_pieces():
    """(iy, ix) → (cell polygon, per-floe piece areas)."""
    polys = [shapely.Polygon(f) for f in FLOES]
    dx, dy = (X1 - X0) / NX, (Y1 - Y0) / NY
    out = {}
    for iy in range(NY):
        for ix in range(NX):
            cell = shapely.box(X0 + ix * dx, Y0 + iy * dy, X0 + (ix + 1) * dx, Y0 + (iy + 1) * dy)
            out[iy, ix] = (cell, np.array([p.intersection(cell).area for p in polys]), polys)
    return out


def test_grid_fields_are_the_area_mass_and_volume_weighted_cell_means(gridded):
    sim, fields = gridded
    for (iy, ix), (cell, a, polys) in cell_pieces().items():
        union = shapely.union_all(polys).intersection(cell).area
        assert fields["concentration"][iy, ix] == pytest.approx(union / cell.area, rel=1e-12, abs=1e-15)
        mass = RHO * (a * H).sum()
        assert fields["mass"][iy, ix] == pytest.approx(mass / cell.area, rel=1e-12, abs=1e-12)
        if a.sum() == 0:
            for name in ("thickness", "u", "v", "stress_xx", "stress_xy", "stress_yy"):
                assert np.isnan(fields[name][iy, ix]), name
            continue
        assert fields["thickness"][iy, ix] == pytest.approx((a * H).sum() / a.sum(), rel=1e-12)
        w = a * H * RHO
        assert fields["u"][iy, ix] == pytest.approx((w * U).sum() / w.sum(), rel=1e-12)
        assert fields["v"][iy, ix] == pytest.approx((w * V).sum() / w.sum(), rel=1e-12)
        vol = a * H
        for name, (r, c) in (("stress_xx", (0, 0)), ("stress_xy", (0, 1)), ("stress_yy", (1, 1))):
            assert fields[name][iy, ix] == pytest.approx((vol * STRESS[:, r, c]).sum() / vol.sum(), rel=1e-12), name


def test_the_scene_has_overlap_empty_cells_and_floes_across_cells(gridded):
    pieces = cell_pieces()
    polys = pieces[0, 0][2]
    assert polys[1].intersection(polys[2]).area > 0  # an overlap: concentration < sum of areas / cell
    assert any(a.sum() == 0 for _, a, _ in pieces.values())
    assert sum(a[1] > 0 for _, a, _ in pieces.values()) == 4  # floe 1 covers a cell corner


def test_sum_concentration_counts_overlaps_twice():
    cfg = floesim.compose(["floes.count=0", "drag=none", "ocean=none", "atmos=none", f"grid.nx={NX}", f"grid.ny={NY}",
                           "grid.concentration=sum", f"domain.x0={X0}", f"domain.x1={X1}", f"domain.y0={Y0}",
                           f"domain.y1={Y1}", *WALLS, "floes.allow_overlap=true"])
    state = floesim.FloeState(cfg.ice.density)
    state.add(FLOES, H)
    sim = floesim.Simulation(cfg, state=state, output=False)
    conc = next(p for p in sim.plugins if p.key == "grid").fields(state)["concentration"][0]
    for (iy, ix), (cell, a, _) in cell_pieces().items():
        assert conc[iy, ix] == pytest.approx(a.sum() / cell.area, rel=1e-12, abs=1e-15)
