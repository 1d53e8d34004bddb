"""Build the Nares Strait coastline shipped as ``floesim/data/nares_coast.geojson``.

    pip install ".[data]"            # global-land-mask, pyproj
    python scripts/make_nares_coast.py [-o core/data/nares_coast.geojson]

Source: the 30-arc-second GLOBE land mask that the ``global-land-mask`` PyPI
package ships (~1 km).  The mask is sampled on a 1 km grid of a polar
stereographic projection (WGS84, true scale at 70° N) whose central meridian
100° W turns Nares Strait parallel to the model y axis (the wind there is
steered along the channel, so "southward" in the scene means down the
strait); the model origin is shifted to the middle of the strait (false
easting/northing in the PROJ string written into the file).  The land cells
are merged into polygons, simplified (Douglas–Peucker, 1.5 km), islands
under 20 km² and lakes dropped, clipped to the model domain and cut into
50 km tiles (small, nearly convex obstacles: cheap for the contact broad
phase; the SubZero paper used 18 static floes).  The domain spans about
76° N (south side) to 82.5° N (north side) along the strait.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import shapely

# Polar stereographic, true scale at 70° N, central meridian 100° W; origin in Kane Basin.
CENTRE = (625_000.0, -865_000.0)  # strait centre in the un-shifted projection (m)
PROJ = (f"+proj=stere +lat_0=90 +lat_ts=70 +lon_0=-100 +x_0={-CENTRE[0]:.0f} +y_0={-CENTRE[1]:.0f} "
        "+datum=WGS84 +units=m +no_defs")
# Model domain (m, shifted frame): north side near 82.5° N, south side near 76° N.
DOMAIN = (-175_000.0, 175_000.0, -385_000.0, 385_000.0)
RESOLUTION = 1_000.0  # m
SIMPLIFY = 1_500.0  # m
MIN_ISLAND = 20e6  # m²
TILE = 50_000.0  # m


def land_mask(x, y):
    """``True`` where the GLOBE mask has land, at projected points ``x, y`` (m)."""
    from global_land_mask import globe
    from pyproj import Transformer

    to_lonlat = Transformer.from_crs(PROJ, "EPSG:4326", always_xy=True)
    lon, lat = to_lonlat.transform(x, y)
    return globe.is_land(lat, lon)


def mask_polygons(mask, x0, y0, step):
    """Union of the land cells of ``mask[j, i]`` (cell ``i, j`` spans ``x0 + i step`` …) as polygons."""
    boxes = []
    for j, row in enumerate(mask):
        padded = np.concatenate(([False], row, [False]))
        change = np.flatnonzero(padded[1:] != padded[:-1])
        starts, stops = change[::2], change[1::2]
        boxes.append(shapely.box(x0 + starts * step, y0 + j * step, x0 + stops * step, y0 + (j + 1) * step))
    return shapely.get_parts(shapely.union_all(np.concatenate(boxes)))


def build():
    x0, x1, y0, y1 = DOMAIN
    margin = 5 * RESOLUTION
    xs = np.arange(x0 - margin, x1 + margin, RESOLUTION)
    ys = np.arange(y0 - margin, y1 + margin, RESOLUTION)
    gx, gy = np.meshgrid(xs + RESOLUTION / 2, ys + RESOLUTION / 2)
    mask = land_mask(gx, gy)
    land = mask_polygons(mask, xs[0], ys[0], RESOLUTION)
    land = shapely.simplify(land, SIMPLIFY, preserve_topology=True)
    land = [shapely.Polygon(p.exterior) for p in land if p.area >= MIN_ISLAND]  # no lakes
    land = shapely.intersection(np.asarray(land), shapely.box(x0, y0, x1, y1))
    tiles = [shapely.box(a, b, a + TILE, b + TILE)
             for a in np.arange(x0, x1, TILE) for b in np.arange(y0, y1, TILE)]
    pieces = shapely.get_parts(shapely.intersection(shapely.union_all(land), np.asarray(tiles)))
    # Coordinates rounded to 0.1 m as written; slivers of tile cuts (< 1 km²) dropped.
    pieces = [shapely.orient_polygons(shapely.set_precision(p, 0.1)) for p in pieces
              if isinstance(p, shapely.Polygon) and p.area > 1e6]
    pieces = [p for p in pieces if isinstance(p, shapely.Polygon) and p.is_valid and not p.interiors]
    return pieces, int(mask.sum())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(Path(__file__).resolve().parents[1] / "core" / "data" /
                                                   "nares_coast.geojson"))
    args = ap.parse_args(argv)
    pieces, land_cells = build()
    doc = {
        "type": "FeatureCollection",
        "name": "Nares Strait coast (Ellesmere Island, Greenland), ~76-82.5 N",
        "crs_proj": PROJ,
        "domain": dict(zip(("x0", "x1", "y0", "y1"), DOMAIN)),
        "source": "GLOBE 30-arc-second land mask as shipped by the global-land-mask package; "
                  f"sampled at {RESOLUTION:g} m, simplified at {SIMPLIFY:g} m, tiles of {TILE:g} m",
        "features": [{"type": "Feature", "properties": {},
                      "geometry": {"type": "Polygon",
                                   "coordinates": [np.asarray(p.exterior.coords).tolist()]}}
                     for p in pieces],
    }
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    vertices = sum(len(p.exterior.coords) - 1 for p in pieces)
    print(f"{out}: {len(pieces)} polygons, {vertices} vertices, land {sum(p.area for p in pieces) / 1e6:.0f} km² "
          f"({land_cells} land cells of {RESOLUTION / 1e3:g} km)")


if __name__ == "__main__":
    main()
