"""Initial floe fields: read from GeoJSON or generated as a Voronoi tessellation.

Whatever their source, the initial floes are checked before the run starts
(:func:`check_initial_floes`): a floe wholly outside a wall (or moving wall)
is an error, and so, unless ``floes.allow_overlap``, is a floe partly across
one or overlapping another by more than ``floes.max_overlap_fraction`` of
the smaller one (it would meet a contact force it cannot survive at step 1).
The collision process adds the dynamic check at its start: an overlap whose
elastic energy would throw floes faster than ``run.max_speed`` is refused too.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import shapely

from floesim.errors import ConfigError, FloeError

log = logging.getLogger("floesim")

# A domain this large (m) with every coordinate within ±360 is most likely a file in degrees.
DEGREE_CHECK_SPAN = 10_000.0


def initial_floes(state, cfg, domain, rng, coast=None) -> None:
    """Fill an empty state from the ``floes`` config (see :class:`floesim.engine.config.FloesConfig`).

    ``coast``: the ``(x, y, offsets)`` of :func:`load_coast`; generated floes overlapping it are dropped
    (``floes.on_land: drop``) or cut to the water (``clip``, :func:`water_pieces`).
    """
    if cfg.source:
        polygons, props = read_geojson(cfg.source, default_h=cfg.h)
        _warn_if_degrees(polygons, domain, cfg.source)
        check_initial_floes(polygons, domain, cfg, f"{cfg.source}: ", "feature")
        state.add(polygons, props["h"], u=props["u"], v=props["v"], omega=props["omega"])
        return
    if cfg.count == 0:
        return
    field_domain = domain
    if cfg.region is not None:
        from floesim.model.domain import Domain

        field_domain = Domain(*map(float, cfg.region))  # walls all round: cells clipped to the box
    if cfg.layout == "packed":
        polygons = packed_voronoi_floes(cfg.count, cfg.concentration, cfg.gap, field_domain, rng, relax=cfg.relax)
    else:
        polygons = voronoi_floes(cfg.count, cfg.concentration, field_domain, rng, relax=cfg.relax)
    if coast is not None and len(coast[2]) > 1:
        x, y, offsets = coast
        land = shapely.union_all([shapely.Polygon(np.column_stack((x[a:b], y[a:b])))
                                  for a, b in zip(offsets[:-1], offsets[1:])])
        cells = [shapely.Polygon(p) for p in polygons]
        hits = shapely.intersects(cells, land)
        kept = [p for p, hit in zip(polygons, hits) if not hit]
        if cfg.on_land == "clip":
            kept += [np.asarray(piece.exterior.coords)[:-1] for cell, hit in zip(cells, hits) if hit
                     for piece in water_pieces(cell, land)]
        polygons = kept
    check_initial_floes([shapely.Polygon(p) for p in polygons], domain, cfg, "floes: generated ", "floe")
    h = np.full(len(polygons), cfg.h)
    if cfg.h_std > 0:
        h = np.maximum(rng.normal(cfg.h, cfg.h_std, len(polygons)), 0.1 * cfg.h)
    state.add(polygons, h, u=cfg.u, v=cfg.v)


def water_pieces(cell, land) -> list:
    """The parts of polygon ``cell`` outside ``land`` (m), as hole-free shapely polygons.

    A part with a hole (an island inside the cell) is cut in two by the vertical line through
    the hole's centroid, and again until no part has one; parts of zero area are left out."""
    water = shapely.difference(cell, land)
    out, todo = [], list(getattr(water, "geoms", [water]))
    while todo:
        part = todo.pop()
        if not isinstance(part, shapely.Polygon) or part.is_empty or part.area <= 0:
            continue
        if not part.interiors:
            out.append(part)  # (FloeState.add orients the rings)
            continue
        cx = shapely.Polygon(part.interiors[0]).centroid.x
        x0, y0, x1, y1 = part.bounds
        halves = [shapely.intersection(part, shapely.box(x0 - 1, y0 - 1, cx, y1 + 1)),
                  shapely.intersection(part, shapely.box(cx, y0 - 1, x1 + 1, y1 + 1))]
        for half in halves:
            todo += list(getattr(half, "geoms", [half]))
    return out


def check_initial_floes(polygons, domain, cfg, where: str, noun: str) -> None:
    """Reject floes outside walls or overlapping at start (see the module docstring).

    ``where`` and ``noun`` shape the message (``"f.geojson: feature 3 ..."``); floes are
    numbered as in their source.  Overlaps through periodic sides are not checked.
    """
    polygons = np.asarray(polygons, dtype=object)
    if polygons.size == 0:
        return
    bounds = shapely.bounds(polygons)  # minx, miny, maxx, maxy
    tol = 1e-9 * max(domain.width, domain.height)
    walls = {"east": (2, 0, domain.x1, 1), "west": (0, 2, domain.x0, -1),
             "north": (3, 1, domain.y1, 1), "south": (1, 3, domain.y0, -1)}
    for side, (near, far, line, sign) in walls.items():
        if getattr(domain, side) not in ("wall", "moving"):
            continue
        # sign * (coordinate - line) > 0 is beyond the wall.
        wholly = sign * (bounds[:, far] - line) >= -tol
        partly = sign * (bounds[:, near] - line) > tol
        for mask, how in ((wholly, "wholly"), (partly & ~wholly, "partly")):
            if mask.any() and (how == "wholly" or not cfg.allow_overlap):
                idx = np.flatnonzero(mask)
                raise FloeError(f"{where}{noun}{'s' if idx.size > 1 else ''} {_list(idx)}: {how} beyond the "
                                f"{side} wall at {line:g} m"
                                + ("" if how == "wholly" else " (floes.allow_overlap=true accepts it)"))
    if cfg.allow_overlap:
        return
    # Candidates by bounding box; areas by floesim's own clipper (GEOS can return a whole
    # floe as the intersection of two Voronoi neighbours sharing near-coincident vertices).
    i, j = shapely.STRtree(polygons).query(polygons)
    keep = i < j
    i, j = i[keep].astype(np.int64), j[keep].astype(np.int64)
    if i.size == 0:
        return
    from floesim.geometry.overlap import overlap_regions

    rings = [np.asarray(ring.coords)[:-1] for ring in shapely.get_exterior_ring(shapely.orient_polygons(polygons))]
    offsets = np.concatenate(([0], np.cumsum([len(r) for r in rings]))).astype(np.int64)
    xy = np.concatenate(rings)
    zero = np.zeros(i.size)
    regions = overlap_regions(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), offsets, i, j,
                              zero, zero)
    overlap = np.bincount(regions.pair, weights=regions.area, minlength=i.size)
    areas = shapely.area(polygons)
    fraction = overlap / np.minimum(areas[i], areas[j])
    bad = np.flatnonzero(fraction > cfg.max_overlap_fraction)
    if bad.size:
        pairs = ", ".join(f"{i[k]} and {j[k]} ({fraction[k]:.0%})" for k in bad[:5])
        raise FloeError(f"{where}{noun}s overlap by more than floes.max_overlap_fraction = "
                        f"{cfg.max_overlap_fraction:g} of the smaller floe at start: {pairs}"
                        f"{' ...' if bad.size > 5 else ''} (floes.allow_overlap=true accepts deliberate overlaps)")


def _list(idx) -> str:
    return ", ".join(map(str, idx[:10])) + (" ..." if idx.size > 10 else "")


def _warn_if_degrees(polygons, domain, source) -> None:
    xy = shapely.get_coordinates(np.asarray(polygons, dtype=object))
    if max(domain.width, domain.height) >= DEGREE_CHECK_SPAN and np.all(np.abs(xy) <= 360.0):
        log.warning("%s: every coordinate is within ±360 but the domain spans %g km: the file looks like "
                    "longitude/latitude degrees; floes.source must be in model metres", source,
                    max(domain.width, domain.height) / 1000)


def load_coast(source):
    """Coast/island polygons as flat ``(x, y, offsets)`` arrays (CCW), empty without a source."""
    if not source:
        return np.zeros(0), np.zeros(0), np.zeros(1, dtype=np.int64)
    polygons, _ = read_geojson(source, default_h=1.0, key="coast.source")
    rings = [np.asarray(shapely.orient_polygons(p).exterior.coords)[:-1] for p in polygons]
    offsets = np.concatenate(([0], np.cumsum([len(r) for r in rings]))).astype(np.int64)
    xy = np.concatenate(rings)
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), offsets


def read_geojson(path, *, default_h=None, key="floes.source"):
    """Polygons and per-floe properties from a GeoJSON FeatureCollection (model metres).

    Each feature is a Polygon (holes are an error) with properties ``h`` (m;
    ``default_h`` when absent), optional ``u``, ``v`` (m/s) and ``omega``
    (rad/s).  Errors name the file and feature index.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{key}: no such file {str(path)!r}") from None
    except json.JSONDecodeError as err:
        raise ConfigError(f"{key}: {path} is not valid JSON ({err})") from None
    if doc.get("type") != "FeatureCollection":
        raise FloeError(f"{path}: expected a GeoJSON FeatureCollection, got type {doc.get('type')!r}")
    polygons, props = [], {"h": [], "u": [], "v": [], "omega": []}
    without_h = 0
    for k, feat in enumerate(doc.get("features", [])):
        geom = feat.get("geometry") or {}
        if geom.get("type") != "Polygon":
            raise FloeError(f"{path}: feature {k}: expected a Polygon geometry, got {geom.get('type')!r}")
        rings = geom.get("coordinates") or []
        if len(rings) != 1:
            raise FloeError(f"{path}: feature {k}: polygons with holes are not supported")
        poly = shapely.Polygon(_ring_coordinates(rings[0], path, k))
        if not poly.is_valid:
            raise FloeError(f"{path}: feature {k}: invalid polygon ({shapely.is_valid_reason(poly)})")
        p = feat.get("properties") or {}
        if "h" not in p:
            without_h += 1
        h = p.get("h", default_h)
        _check_number(h, path, k, "h", "a positive thickness (m)")
        if h <= 0:
            raise FloeError(f"{path}: feature {k}: property 'h' must be a positive thickness, got {h!r}")
        polygons.append(poly)
        props["h"].append(float(h))
        for name, what in (("u", "a velocity (m/s)"), ("v", "a velocity (m/s)"), ("omega", "an angular velocity (rad/s)")):
            value = p.get(name, 0.0)
            _check_number(value, path, k, name, what)
            props[name].append(float(value))
    if not polygons:
        raise FloeError(f"{path}: no features")
    if without_h and key == "floes.source":
        log.info("%s: %d of %d features have no 'h'; they take floes.h = %g m", path, without_h, len(polygons),
                 default_h)
    return polygons, {k: np.asarray(v) for k, v in props.items()}


def _ring_coordinates(ring, path, k) -> np.ndarray:
    """A GeoJSON ring as an ``(n, 2)`` float array; an error names the file, feature and vertex
    of a vertex that is not two finite numbers (Python's JSON reader accepts NaN and Infinity)."""
    if not isinstance(ring, list):
        raise FloeError(f"{path}: feature {k}: a polygon ring must be a list of [x, y] vertices, got {ring!r}")
    for v, vertex in enumerate(ring):
        if (not isinstance(vertex, list) or len(vertex) < 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in vertex[:2])):
            raise FloeError(f"{path}: feature {k}: vertex {v} must be [x, y] numbers (m), got {vertex!r}")
        if not (np.isfinite(vertex[0]) and np.isfinite(vertex[1])):
            raise FloeError(f"{path}: feature {k}: vertex {v} is not finite: {vertex!r}")
    if len(ring) < 4:
        raise FloeError(f"{path}: feature {k}: a polygon ring needs at least 3 vertices and the closing one, "
                        f"got {len(ring)}")
    return np.asarray([vertex[:2] for vertex in ring], dtype=np.float64)


def _check_number(value, path, k, name, what) -> None:
    """A GeoJSON property must be a finite JSON number (not a string, bool or null)."""
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FloeError(f"{path}: feature {k}: property {name!r} must be a number ({what}), "
                        f"got {type(value).__name__} {value!r}")
    if not np.isfinite(value):
        raise FloeError(f"{path}: feature {k}: property {name!r} must be finite, got {value!r}")


def write_geojson(path, polygons, h, u=None, v=None) -> None:
    """Write polygons (model metres) and thickness as a GeoJSON FeatureCollection."""
    n = len(polygons)
    u = np.zeros(n) if u is None else np.broadcast_to(u, n)
    v = np.zeros(n) if v is None else np.broadcast_to(v, n)
    h = np.broadcast_to(h, n)
    feats = [{"type": "Feature", "properties": {"h": float(h[k]), "u": float(u[k]), "v": float(v[k])},
              "geometry": shapely.geometry.mapping(shapely.Polygon(p) if not isinstance(p, shapely.Polygon) else p)}
             for k, p in enumerate(polygons)]
    doc = {"type": "FeatureCollection", "features": feats}
    Path(path).write_text(json.dumps(doc))


def voronoi_floes(count: int, concentration: float, domain, rng, relax: int = 0) -> list:
    """``count`` Voronoi floes covering ``concentration`` of the domain.

    Seeds are uniform random points (reproducible from ``rng``), optionally
    moved ``relax`` times to their cell's centroid (Lloyd relaxation: rounder,
    more equal floes and no slivers, whose contact stiffness would demand a
    tiny time step).  Each cell is shrunk about its own centroid by
    ``sqrt(concentration)``, so the floe count and the concentration are both
    exact and no two floes overlap (a convex cell scaled about an interior
    point stays inside itself).  In a periodic direction the seeds are tiled
    across the side, so cells are continuous through it and may stick out of
    the domain (their centroids do not); against other sides the cells are
    clipped to the domain.
    """
    cells = _relaxed_cells(count, domain, rng, relax)
    factor = np.sqrt(concentration)
    out = []
    for cell in cells:
        c = np.array(cell.centroid.coords[0])
        xy = (np.asarray(cell.exterior.coords)[:-1] - c) * factor
        out.append(xy + _wrap(c[None], domain)[0])
    return out


def packed_voronoi_floes(count: int, concentration: float, gap: float, domain, rng, relax: int = 0) -> list:
    """``count`` Voronoi floes that nearly touch: a packed field with contacts throughout.

    ``round(count / concentration)`` cells are made (Voronoi of uniform seeds,
    ``relax`` Lloyd iterations), ``count`` of them kept at random (so
    ``concentration`` is the fraction of cells kept: the open water comes as
    whole missing cells), and each kept cell is offset inward by ``gap / 2`` (m,
    mitred corners), so neighbours face each other across a uniform gap of
    ``gap`` metres instead of the ``(1 - sqrt(c))``-proportional gaps of the
    scaled layout.  Periodic directions tile as in :func:`voronoi_floes`.
    """
    n_cells = max(count, int(round(count / concentration)))
    cells = _relaxed_cells(n_cells, domain, rng, relax)
    keep = np.sort(rng.choice(n_cells, size=count, replace=False)) if n_cells > count else np.arange(count)
    cells = cells[keep]
    shrunk = shapely.buffer(cells, -gap / 2, join_style="mitre") if gap > 0 else cells
    bad = np.flatnonzero(shapely.is_empty(shrunk) | (shapely.get_type_id(shrunk) != 3))
    if bad.size:
        raise ConfigError(f"floes.gap: {gap:g} m is too wide for {bad.size} of the generated cells "
                          f"(the smallest has area {shapely.area(cells[bad]).min():.3g} m2)")
    out = []
    for cell, floe in zip(cells, shrunk):
        c = np.array(cell.centroid.coords[0])
        xy = np.asarray(shapely.orient_polygons(floe).exterior.coords)[:-1]
        out.append(xy - c + _wrap(c[None], domain)[0])
    return out


def _relaxed_cells(count, domain, rng, relax):
    seeds = np.column_stack((rng.uniform(domain.x0, domain.x1, count), rng.uniform(domain.y0, domain.y1, count)))
    cells = _voronoi_cells(seeds, domain)
    for _ in range(relax):
        seeds = shapely.get_coordinates(shapely.centroid(cells))
        seeds = _wrap(seeds, domain)
        cells = _voronoi_cells(seeds, domain)
    return cells


def _wrap(points, domain):
    """Periodic directions: bring points into the domain."""
    points = np.array(points, dtype=float)
    if domain.periodic_x:
        points[:, 0] = domain.x0 + (points[:, 0] - domain.x0) % domain.width
    if domain.periodic_y:
        points[:, 1] = domain.y0 + (points[:, 1] - domain.y0) % domain.height
    return points


def _voronoi_cells(seeds, domain):
    """Voronoi cells of the seeds, one per seed in seed order, tiled or clipped per side."""
    count = len(seeds)
    W, H = domain.width, domain.height
    sx = (-W, 0.0, W) if domain.periodic_x else (0.0,)
    sy = (-H, 0.0, H) if domain.periodic_y else (0.0,)
    tiled = np.concatenate([seeds + (dx, dy) for dx in sx for dy in sy])
    # The central copy's index in the tiling.
    centre = sx.index(0.0) * len(sy) + sy.index(0.0)
    extent = shapely.box(domain.x0 - 2 * W, domain.y0 - 2 * H, domain.x1 + 2 * W, domain.y1 + 2 * H)
    cells = shapely.voronoi_polygons(shapely.MultiPoint(tiled), extend_to=extent, ordered=True)
    cells = np.asarray(shapely.get_parts(cells))[centre * count:(centre + 1) * count]
    big_x = (domain.x0 - 2 * W, domain.x1 + 2 * W) if domain.periodic_x else (domain.x0, domain.x1)
    big_y = (domain.y0 - 2 * H, domain.y1 + 2 * H) if domain.periodic_y else (domain.y0, domain.y1)
    return shapely.intersection(cells, shapely.box(big_x[0], big_y[0], big_x[1], big_y[1]))
