"""Initial floe fields: read from GeoJSON or generated as a Voronoi tessellation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely

from .errors import ConfigError, FloeError


def initial_floes(state, cfg, domain, rng, coast=None) -> None:
    """Fill an empty state from the ``floes`` config (see :class:`floesim.config.FloesConfig`).

    ``coast``: the ``(x, y, offsets)`` of :func:`load_coast`; generated floes touching it are dropped.
    """
    if cfg.source:
        polygons, props = read_geojson(cfg.source, default_h=cfg.h)
        state.add(polygons, props["h"], u=props["u"], v=props["v"], omega=props["omega"])
        return
    if cfg.count == 0:
        return
    if cfg.region is not None:
        from .domain import Domain

        domain = Domain(*map(float, cfg.region))  # walls all round: cells clipped to the box
    polygons = voronoi_floes(cfg.count, cfg.concentration, domain, rng, relax=cfg.relax)
    if coast is not None and len(coast[2]) > 1:
        x, y, offsets = coast
        land = shapely.union_all([shapely.Polygon(np.column_stack((x[a:b], y[a:b])))
                                  for a, b in zip(offsets[:-1], offsets[1:])])
        hits = shapely.intersects([shapely.Polygon(p) for p in polygons], land)
        polygons = [p for p, hit in zip(polygons, hits) if not hit]
    h = np.full(len(polygons), cfg.h)
    if cfg.h_std > 0:
        h = np.maximum(rng.normal(cfg.h, cfg.h_std, len(polygons)), 0.1 * cfg.h)
    state.add(polygons, h, u=cfg.u, v=cfg.v)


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
    for k, feat in enumerate(doc.get("features", [])):
        geom = feat.get("geometry") or {}
        if geom.get("type") != "Polygon":
            raise FloeError(f"{path}: feature {k}: expected a Polygon geometry, got {geom.get('type')!r}")
        rings = geom.get("coordinates") or []
        if len(rings) != 1:
            raise FloeError(f"{path}: feature {k}: polygons with holes are not supported")
        poly = shapely.Polygon(rings[0])
        if not poly.is_valid:
            raise FloeError(f"{path}: feature {k}: invalid polygon ({shapely.is_valid_reason(poly)})")
        p = feat.get("properties") or {}
        h = p.get("h", default_h)
        if h is None or not np.isfinite(h) or h <= 0:
            raise FloeError(f"{path}: feature {k}: property 'h' must be a positive thickness, got {h!r}")
        polygons.append(poly)
        props["h"].append(float(h))
        for name in ("u", "v", "omega"):
            value = float(p.get(name, 0.0))
            if not np.isfinite(value):
                raise FloeError(f"{path}: feature {k}: property {name!r} is not finite")
            props[name].append(value)
    if not polygons:
        raise FloeError(f"{path}: no features")
    return polygons, {k: np.asarray(v) for k, v in props.items()}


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
    seeds = np.column_stack((rng.uniform(domain.x0, domain.x1, count), rng.uniform(domain.y0, domain.y1, count)))
    cells = _voronoi_cells(seeds, domain)
    for _ in range(relax):
        seeds = shapely.get_coordinates(shapely.centroid(cells))
        seeds = _wrap(seeds, domain)
        cells = _voronoi_cells(seeds, domain)
    factor = np.sqrt(concentration)
    out = []
    for cell in cells:
        c = np.array(cell.centroid.coords[0])
        xy = (np.asarray(cell.exterior.coords)[:-1] - c) * factor
        out.append(xy + _wrap(c[None], domain)[0])
    return out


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
