"""Neighbour overlaps of candidate shapes (plugins/toolkit/neighbour_overlap.py) against GEOS.

The module finds overlapping neighbours with the broad phase and the contact
overlap kernel, and cuts them out with the boundary tracer one neighbour at a
time (GEOS for the shapes the tracer cannot cut); the reference here is
shapely on the whole scene: each shape minus the union of every other floe
and the wall slabs.
"""

import numpy as np
import pytest
import shapely
import shapely.affinity

import floesim
from floesim.plugins.toolkit import neighbour_overlap
from floesim.plugins.toolkit.voronoi_split import row_polygons

RHO = 920.0


def _crowded(extra=()):
    """50 packed Voronoi floes between four walls, every floe grown by 1.5 % about its
    centroid (so it overlaps its neighbours and the walls), every third one notched (concave)."""
    cfg = floesim.compose(["drag=none", "grid=none", "floes.count=50", "floes.concentration=1.0", "floes.relax=2",
                           "domain.x0=0", "domain.x1=50000", "domain.y0=0", "domain.y1=50000",
                           "domain.north.type=wall", "domain.south.type=wall", "domain.east.type=wall",
                           "domain.west.type=wall", *extra])
    sim = floesim.Simulation(cfg, output=False)
    s = sim.state
    polys = row_polygons(s, np.arange(s.n))
    grown = [shapely.affinity.scale(p, 1.015, 1.015, origin="centroid") for p in polys]
    for k in range(0, s.n, 3):
        c = grown[k].centroid
        x0, y0, x1, y1 = grown[k].bounds
        notch = shapely.box(c.x, c.y, x1 + 1.0, c.y + 0.25 * (y1 - y0))
        grown[k] = grown[k].difference(notch)
    s.reshape(np.arange(s.n), grown, motion="conserve")
    collision = next(p for p in sim.plugins if p.key == "collision")
    return sim, collision


def _reference(s, collision, rows, shapes):
    walls = [shapely.box(*box) for _, box in collision.obstacles.walls()[0]]
    polys = row_polygons(s, np.arange(s.n))
    cut, overlap = [], []
    for r, shape in zip(rows, shapes):
        others = [polys[k] for k in range(s.n) if k != r] + walls
        cut.append(shape.difference(shapely.union_all(others)))
        overlap.append(sum(shape.intersection(o).area for o in others))
    return np.array(cut, dtype=object), np.array(overlap)


def test_clip_and_overlap_match_geos_on_a_crowded_walled_scene():
    """Cut shapes equal GEOS's (symmetric difference <= 1e-6 m² on ~1e7 m² floes) and the summed
    pairwise overlaps agree to 1e-9 relative; most shapes are cut by the tracer, not GEOS."""
    sim, collision = _crowded()
    s = sim.state
    rows = np.arange(s.n)
    shapes = row_polygons(s, rows)
    assert np.mean(~shapely.is_valid(shapes)) == 0 and s.n == 50
    cut = neighbour_overlap.clip_to_neighbours(collision.contacts, s, rows, shapes)
    ref_cut, ref_overlap = _reference(s, collision, rows, shapes)
    assert ref_overlap.min() > 1e4  # every floe overlaps something (m²)
    assert np.allclose(neighbour_overlap.overlap_areas(collision.contacts, s, rows, shapes), ref_overlap, rtol=1e-9, atol=1e-6)
    assert shapely.area(shapely.symmetric_difference(cut, ref_cut)).max() <= 1e-6
    x, y, off = neighbour_overlap.rings_of(shapes)
    ev = neighbour_overlap.contact_events(collision.contacts, s, rows, x, y, off)
    traced, failed, _ = neighbour_overlap._trace_cuts(ev, rows.size, x, y, off)
    assert traced.sum() >= 0.9 * rows.size and ev.slot.size > 4 * rows.size  # (here: all 50, 276 neighbours)
    # A subset: the same answers (neighbours are all floes, cut or not).
    sub = rows[::7]
    cut_sub = neighbour_overlap.clip_to_neighbours(collision.contacts, s, sub, shapes[sub])
    assert shapely.area(shapely.symmetric_difference(cut_sub, ref_cut[sub])).max() <= 1e-6
    # Rows may repeat (several candidate shapes of one floe): each is measured on its own.
    moved = shapely.affinity.translate(shapes[sub[0]], 300.0, 0.0)
    _, ref_moved = _reference(s, collision, sub[:1], [moved])
    both = neighbour_overlap.overlap_areas(collision.contacts, s, np.r_[sub, sub[0]], np.r_[shapes[sub], [moved]])
    assert np.allclose(both, np.r_[ref_overlap[sub], ref_moved], rtol=1e-9, atol=1e-6)


def test_shapes_without_overlap_are_returned_untouched():
    sim, collision = _crowded()
    s = sim.state
    rows = np.array([0, 1])
    far = np.array([shapely.box(1e6, 1e6, 1e6 + 10, 1e6 + 10), shapely.box(2e6, 0, 2e6 + 5, 5)], dtype=object)
    # Candidate shapes far from everything (their floes' bounding circles are grown to reach them).
    out = neighbour_overlap.clip_to_neighbours(collision.contacts, s, rows, far)
    assert out[0] is far[0] and out[1] is far[1]
    assert np.all(neighbour_overlap.overlap_areas(collision.contacts, s, rows, far) == 0.0)


def test_a_neighbour_inside_the_shape_is_cut_by_geos():
    """A floe lying inside the shape would leave a hole: the tracer leaves it to GEOS, whose
    answer (with the hole, and the cut of a second, edge-on neighbour) is returned."""
    cfg = floesim.compose(["drag=none", "grid=none", "floes.count=0", "domain.x0=-1e5", "domain.x1=1e5",
                           "domain.y0=-1e5", "domain.y1=1e5"])
    state = floesim.FloeState(RHO)
    big, inner, edge = shapely.box(0, 0, 10000, 10000), shapely.box(4000, 4000, 5000, 5000), \
        shapely.box(9000, 2000, 14000, 6000)
    state.add([big, inner, edge], 1.0)
    sim = floesim.Simulation(cfg, state=state, output=False)
    collision = next(p for p in sim.plugins if p.key == "collision")
    shapes = row_polygons(sim.state, [0])
    x, y, off = neighbour_overlap.rings_of(shapes)
    ev = neighbour_overlap.contact_events(collision.contacts, sim.state, [0], x, y, off)
    assert np.allclose(np.sort(ev.area), [1e6, 4e6], rtol=1e-12)
    assert neighbour_overlap._trace_cuts(ev, 1, x, y, off)[1][0]  # left to GEOS
    cut = neighbour_overlap.clip_to_neighbours(collision.contacts, sim.state, [0], shapes)[0]
    assert shapely.get_num_interior_rings(cut) == 1
    assert cut.symmetric_difference(big.difference(inner).difference(edge)).area <= 1e-6


def test_coasts_count_as_neighbours():
    """Nares scene (145 coast polygons, three walls): candidate shapes 3 km larger than the
    floes near the coast are cut like GEOS cuts them (symmetric difference <= 1e-5 m² on
    ~1e8 m² shapes), overlaps to 1e-9 relative."""
    cfg = floesim.compose(["scene=nares", "grid=none", "floes.count=150", "thermo=none", "run.seed=3"])
    sim = floesim.Simulation(cfg, output=False)
    s = sim.state
    collision = next(p for p in sim.plugins if p.key == "collision")
    counts = np.diff(collision.obstacles.coast_offsets)
    coast = shapely.polygons(shapely.linearrings(np.column_stack((collision.obstacles.coast_x, collision.obstacles.coast_y)),
                                                 indices=np.repeat(np.arange(counts.size), counts)))
    walls = [shapely.box(*box) for _, box in collision.obstacles.walls()[0]]
    polys = row_polygons(s, np.arange(s.n))
    candidates = shapely.buffer(polys, 3000.0, quad_segs=2)
    rows = np.flatnonzero(shapely.intersects(candidates[:, None], coast[None, :]).any(axis=1))
    assert rows.size == 3
    cut = neighbour_overlap.clip_to_neighbours(collision.contacts, s, rows, candidates[rows])
    ref_cut, ref_overlap = [], []
    for r in rows:
        others = [polys[k] for k in range(s.n) if k != r] + walls + list(coast)
        ref_cut.append(candidates[r].difference(shapely.union_all(others)))
        ref_overlap.append(sum(candidates[r].intersection(o).area for o in others))
    assert shapely.area(shapely.symmetric_difference(cut, np.array(ref_cut, dtype=object))).max() <= 1e-5
    assert np.allclose(neighbour_overlap.overlap_areas(collision.contacts, s, rows, candidates[rows]), ref_overlap,
                       rtol=1e-9, atol=1e-6)
