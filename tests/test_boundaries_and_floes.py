"""Periodic wrap, open-side removal with mass accounting, initial floe fields."""

import json

import numpy as np
import pytest
import shapely

import floesim
from floesim import FloeError, ConfigError
from floesim.model.floe_field import write_geojson
from conftest import single_floe_sim, square

BOX = ["run.dt=10", "domain.x0=0", "domain.x1=10000", "domain.y0=0", "domain.y1=10000", "ocean=none", "atmos=none"]
WALLS = [f"domain.{side}.type=wall" for side in ("north", "south", "east", "west")]


def sides(**types):
    """Overrides giving each side a type (wall unless named)."""
    return [f"domain.{s}.type={types.get(s, 'wall')}" for s in ("north", "south", "east", "west")]


def cover_counts(polys, domain, n=20000, seed=0):
    """How many polygons cover each of n random points of the domain (robust overlap test)."""
    rng = np.random.default_rng(seed)
    pts = shapely.points(rng.uniform(domain.x0, domain.x1, n), rng.uniform(domain.y0, domain.y1, n))
    tree = shapely.STRtree(polys)
    hit_point, _ = tree.query(pts, predicate="within")
    return np.bincount(hit_point, minlength=n)


def test_periodic_wrap_keeps_shape_and_momentum():
    sim = single_floe_sim([*BOX, *sides(east="periodic", west="periodic")],
                          polygon=square(9500, 5000, 400), u=1.0, v=0.0)
    area0, mass0 = sim.state.area[0], sim.state.mass[0]
    sim.run(100, progress=False)  # 1000 m east: crosses x1 = 10 km
    assert np.isclose(sim.state.x[0], 500.0, atol=1e-9) and sim.state.n == 1
    assert sim.state.area[0] == area0 and sim.state.mass[0] == mass0 and sim.state.u[0] == 1.0


def test_open_side_removal_accounts_mass(tmp_path):
    cfg = floesim.compose([*BOX, *sides(east="open"), "floes.count=0", "output.every=10",
                           f"output.path={tmp_path / 'o.zarr'}"])
    state = floesim.FloeState(cfg.ice.density)
    state.add([square(9000, 2000, 500), square(5000, 6000, 500)], [1.0, 2.0], u=[1.0, 0.0])
    total = state.total_mass()
    leaving = state.mass[0]
    sim = floesim.Simulation(cfg, state=state)
    sim.run(150, progress=False)  # floe 0 moves 1500 m: its circle (r = 354 m) passes x1 = 10 km at ~1354 m
    assert sim.state.n == 1 and sim.state.id[0] == 1
    assert sim.state.exported_mass == leaving
    assert np.isclose(sim.state.total_mass() + sim.state.exported_mass, total, rtol=1e-15)
    tree = floesim.open_output(sim.output_path)
    s = tree["summary"].to_dataset()
    assert np.allclose(s.total_mass + s.exported_mass, total, rtol=1e-14)
    assert json.loads(tree.attrs["exported_mass_by_side"])["east"] == leaving


def test_floe_partly_outside_open_side_is_kept():
    sim = single_floe_sim([*BOX, *sides(east="open")], polygon=square(10100, 5000, 400))
    sim.run(1, progress=False)
    assert sim.state.n == 1


def test_voronoi_field_reproducible_and_exact_concentration():
    over = ["floes.count=150", "floes.concentration=0.6", "floes.layout=scaled", "run.seed=7"]
    a = floesim.Simulation(floesim.compose(over), output=False).state
    b = floesim.Simulation(floesim.compose(over), output=False).state
    c = floesim.Simulation(floesim.compose(over[:-1] + ["run.seed=8"]), output=False).state
    assert a.n == 150 and np.array_equal(a.x, b.x) and np.array_equal(a.vx, b.vx)
    assert not np.array_equal(a.x, c.x)
    sim = floesim.Simulation(floesim.compose(over), output=False)
    assert np.isclose(a.area.sum(), 0.6 * sim.domain.area, rtol=1e-9)
    assert cover_counts(a.polygons(), sim.domain).max() == 1  # no overlaps


def test_voronoi_periodic_cells_tile_through_sides():
    sim = floesim.Simulation(floesim.compose(["floes.count=80", "floes.concentration=1.0"]), output=False)
    d = sim.domain
    s = sim.state
    assert np.all((s.x >= d.x0) & (s.x < d.x1) & (s.y >= d.y0) & (s.y < d.y1))
    # Fold the polygons back into the box: a fully packed periodic field covers it exactly.
    pieces = []
    for p in s.polygons():
        for dx in (-d.width, 0, d.width):
            for dy in (-d.height, 0, d.height):
                pieces.append(shapely.affinity.translate(p, dx, dy).intersection(d.box()))
    pieces = [q for q in pieces if not q.is_empty]
    assert np.isclose(sum(q.area for q in pieces), d.area, rtol=1e-9)
    assert np.all(cover_counts(pieces, d) == 1)


def test_voronoi_walls_clip_to_domain():
    cfg = floesim.compose(["floes.count=60", "floes.concentration=1.0", *WALLS])
    sim = floesim.Simulation(cfg, output=False)
    polys = sim.state.polygons()
    assert np.isclose(sim.state.area.sum(), sim.domain.area, rtol=1e-9)
    assert all(sim.domain.box().buffer(1e-6).contains(p) for p in polys)
    # Fully packed: every point of the domain is in exactly one floe.
    assert np.all(cover_counts(polys, sim.domain) == 1)


def test_geojson_round_trip(tmp_path):
    polys = [square(0, 0, 1000), shapely.Polygon([(2000, 0), (4000, 0), (4000, 1000), (3000, 1000), (3000, 2000),
                                                  (2000, 2000)])]
    write_geojson(tmp_path / "f.geojson", polys, h=[1.5, 0.7], u=[0.1, 0.0])
    cfg = floesim.compose([f"floes.source={tmp_path / 'f.geojson'}"])
    s = floesim.Simulation(cfg, output=False).state
    assert s.n == 2 and np.allclose(s.h, [1.5, 0.7]) and np.allclose(s.u, [0.1, 0.0])
    assert np.isclose(s.area[1], polys[1].area) and np.isclose(s.mass[0], 920 * 1.5 * 1e6)


@pytest.mark.parametrize("feature, message", [
    ({"type": "Feature", "properties": {"h": -1}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}, "feature 0: property 'h'"),
    ({"type": "Feature", "properties": {"h": 1}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]]}}, "feature 0: invalid polygon"),
    ({"type": "Feature", "properties": {"h": 1}, "geometry": {"type": "Point", "coordinates": [0, 0]}}, "feature 0: expected a Polygon"),
])
def test_geojson_errors_name_file_and_feature(tmp_path, feature, message):
    path = tmp_path / "bad.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    with pytest.raises(FloeError, match=message) as info:
        floesim.Simulation(floesim.compose([f"floes.source={path}"]), output=False)
    assert "bad.geojson" in str(info.value)


def test_missing_geojson_names_key(tmp_path):
    with pytest.raises(ConfigError, match="floes.source"):
        floesim.Simulation(floesim.compose([f"floes.source={tmp_path / 'none.geojson'}"]), output=False)


@pytest.mark.parametrize("poly, h, message", [
    (square(0, 0, 10), 0.0, "floe 0: thickness"),
    (square(0, 0, 10), np.nan, "floe 0: thickness"),
    (np.array([[0, 0], [1, 1], [1, 0], [0, 1]]), 1.0, "floe 0: invalid polygon"),
    (np.array([[0, 0], [np.nan, 1], [1, 0]]), 1.0, "floe 0: polygon has non-finite"),
])
def test_state_rejects_bad_floes(poly, h, message):
    with pytest.raises(FloeError, match=message):
        floesim.FloeState(920.0).add([poly], h)


def test_state_add_remove_lineage():
    s = floesim.FloeState(920.0)
    ids = s.add([square(0, 0, 10), square(50, 0, 20)], 1.0)
    kids = s.add([square(100, 0, 5)], 2.0, parents=[[ids[0], ids[1]]], time=30.0)
    s.remove(s.row_of(ids))
    assert s.n == 1 and s.id[0] == kids[0] == 2
    assert s.lineage.parents_of(2) == [0, 1] and s.birth_time[0] == 30.0
    assert np.isclose(s.inertia[0], 920 * 2 * 5**4 / 6)
    assert s.offsets.tolist() == [0, 4] and np.allclose(s.polygon(0), square(100, 0, 5))


def test_lloyd_relaxation_removes_slivers():
    base = ["floes.count=200", "floes.concentration=1.0", *sides()]
    plain = floesim.Simulation(floesim.compose([*base, "floes.relax=0"]), output=False)
    relaxed = floesim.Simulation(floesim.compose([*base, "floes.relax=3"]), output=False)
    for sim in (plain, relaxed):
        assert np.isclose(sim.state.area.sum(), sim.domain.area, rtol=1e-9)
        assert np.all(cover_counts(sim.state.polygons(), sim.domain) == 1)
    # Relaxed cells are rounder: their bounding radius is closer to the equal-area disc's.
    roundness = lambda s: np.max(s.rmax / np.sqrt(s.area / np.pi))
    assert roundness(relaxed.state) < 0.6 * roundness(plain.state)
    assert relaxed.state.area.min() > 3 * plain.state.area.min()


def test_shape_keys_are_unique_and_survive_removal():
    state = floesim.FloeState(920.0)
    square = np.array([[0, 0], [1000, 0], [1000, 1000], [0, 1000]], float)
    state.add([square, square + 5000, square + 9000], 1.0)
    keys = state.shape_key.copy()
    assert len(set(keys.tolist())) == 3
    state.remove([1])
    assert np.array_equal(state.shape_key, keys[[0, 2]])
    state.add([square - 5000], 1.0)
    assert state.shape_key[-1] not in keys
