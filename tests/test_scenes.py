"""The nares and shear_flow scenes, the jet ocean field, floes.region and the shipped coast."""

import json

import numpy as np
import pytest
import shapely

import floesim
from floesim.engine.config import data_path
from floesim.model.forcing import JetField, field_fill


def coast_union(sim):
    x, y, off = sim.coast
    return shapely.union_all([shapely.Polygon(np.column_stack((x[a:b], y[a:b]))) for a, b in zip(off[:-1], off[1:])])


def test_shipped_nares_coast_is_valid_and_lies_in_the_domain():
    doc = json.loads(open(data_path("nares_coast.geojson")).read())
    polygons = [shapely.Polygon(f["geometry"]["coordinates"][0]) for f in doc["features"]]
    assert 20 <= len(polygons) <= 400
    assert all(p.is_valid and p.area > 1e6 for p in polygons)
    d = doc["domain"]
    box = shapely.box(d["x0"], d["y0"], d["x1"], d["y1"])
    land = shapely.union_all(polygons)
    assert land.difference(box).area < 1.0
    # Land on both sides of the strait (Ellesmere west, Greenland east), open water along its axis.
    assert land.intersects(shapely.Point(-150e3, 0.0)) and land.intersects(shapely.Point(120e3, 0.0))
    strait_axis = shapely.LineString([(-60e3, 200e3), (-60e3, -50e3)])
    assert land.intersection(strait_axis).length < 0.2 * strait_axis.length
    # Vertex count "sensible": simplified, not the raw 1 km raster.
    assert sum(len(p.exterior.coords) for p in polygons) < 5000
    assert "+proj=stere" in doc["crs_proj"]


def test_nares_floes_start_clear_of_land_north_of_the_strait_and_move_into_it(tmp_path):
    cfg = floesim.compose(["scene=nares", "run.steps=1080", "output.every=360", f"output.path={tmp_path / 'n.zarr'}"])
    sim = floesim.Simulation(cfg)
    land = coast_union(sim)
    polygons = [shapely.Polygon(np.column_stack(p)) for p in zip(*_world_rings(sim.state))]
    assert len(polygons) > 50
    assert not any(p.intersects(land) for p in polygons)
    assert np.all(sim.state.y > 245e3 - 1.0)
    y0 = sim.state.y.copy()
    ids0 = sim.state.id.copy()
    sim.run(progress=False)
    # 3 hours of a 10 m/s wind down the strait: the floes drift south (-y), none through land.
    moved = sim.state.y - y0[np.searchsorted(ids0, sim.state.id)]
    assert np.median(moved) < -500.0
    tree = floesim.open_output(tmp_path / "n.zarr")
    assert len(floesim.floe_polygons(tree["coast"].to_dataset())) == len(sim.coast[2]) - 1


def test_floes_cut_to_the_water_have_no_holes_and_tile_cell_minus_land():
    """``floes.on_land: clip``: a cell with an island inside is cut through the island; the pieces
    tile the cell's water exactly (shapely's difference as the reference)."""
    from floesim.model.floe_field import water_pieces

    cell = shapely.box(0.0, 0.0, 10e3, 10e3)
    land = shapely.union_all([shapely.Point(5e3, 5e3).buffer(1e3, 16), shapely.box(8e3, -1e3, 12e3, 3e3)])
    pieces = water_pieces(cell, land)
    assert len(pieces) == 2 and all(not p.interiors and p.is_valid for p in pieces)
    assert sum(p.area for p in pieces) == pytest.approx(cell.difference(land).area, rel=1e-12)
    assert shapely.union_all(pieces).symmetric_difference(cell.difference(land)).area < 1e-6
    assert all(p.intersection(land).area < 1e-6 for p in pieces)
    # whole floes stay whole; a cell on land gives none
    assert water_pieces(shapely.box(20e3, 0, 30e3, 10e3), land)[0].equals(shapely.box(20e3, 0, 30e3, 10e3))
    assert water_pieces(shapely.box(8.5e3, -0.5e3, 9.5e3, 0.5e3), land) == []
    with pytest.raises(floesim.ConfigError, match="floes.on_land"):
        floesim.Simulation(floesim.compose(["floes.on_land=keep"]), output=False)


def _world_rings(state):
    px, py = state.world_vertices()
    return ([px[a:b] for a, b in zip(state.offsets[:-1], state.offsets[1:])],
            [py[a:b] for a, b in zip(state.offsets[:-1], state.offsets[1:])])


def test_floes_region_fills_the_box_only():
    cfg = floesim.compose(["floes.count=40", "floes.concentration=1.0", "floes.region=[0,20000,-10000,10000]"])
    sim = floesim.Simulation(cfg, output=False)
    assert sim.state.n == 40
    assert sim.state.area.sum() == pytest.approx(20000.0 * 20000.0, rel=1e-9)
    px, py = sim.state.world_vertices()
    assert px.min() >= -1e-6 and px.max() <= 20000 + 1e-6 and py.min() >= -10000 - 1e-6


def test_floes_region_is_checked():
    with pytest.raises(floesim.ConfigError, match="floes.region"):
        floesim.Simulation(floesim.compose(["floes.region=[10,0,0,10]"]), output=False)


def test_jet_field_profile_kernel_and_periodicity():
    jet = JetField(speed=0.5, y0=0.0, y1=100e3)
    y = np.array([0.0, 25e3, 50e3, 75e3, 100e3, 125e3, -25e3])
    u, v = jet.velocity(np.zeros_like(y), y, 0.0)
    np.testing.assert_allclose(u, [0.0, 0.25, 0.5, 0.25, 0.0, 0.25, 0.25], atol=1e-15)
    assert np.all(v == 0)
    kind, params, gu, gv = jet.kernel_args(0.0)
    ku, kv = np.empty_like(y), np.empty_like(y)
    field_fill(kind, params, gu, gv, np.zeros_like(y), y, y.size, 0, ku, kv, 0.0, 50e3)
    np.testing.assert_allclose(ku, u, atol=1e-15)


def test_shear_flow_floes_follow_the_jet():
    # A floe in the middle of the box is dragged east faster than one near the side.
    sim = floesim.Simulation(floesim.compose(["scene=shear_flow", "run.steps=150"]), output=False)
    sim.run(progress=False)
    s = sim.state
    mid = np.abs(s.y - 50e3) < 15e3
    side = (s.y < 12e3) | (s.y > 88e3)
    assert mid.any() and side.any()
    assert s.u[mid].mean() > 0.15 and s.u[mid].mean() > 2 * s.u[side].mean()
    assert np.all(s.u[mid] < 0.5)


def test_coast_script_rebuilds_the_shipped_file(tmp_path):
    """scripts/make_nares_coast.py (extra `data`) reproduces core/data/nares_coast.geojson."""
    pytest.importorskip("global_land_mask", reason='the data extra: pip install ".[data]"')
    pytest.importorskip("pyproj", reason='the data extra: pip install ".[data]"')
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "make_nares_coast.py"
    spec = importlib.util.spec_from_file_location("make_nares_coast", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "coast.geojson"
    module.main(["-o", str(out)])
    assert json.loads(out.read_text()) == json.loads(open(data_path("nares_coast.geojson")).read())
