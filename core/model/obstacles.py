"""The fixed and moving obstacles floes meet: wall slabs beyond the domain's sides and coast polygons.

Belongs to the model beside :class:`~floesim.model.domain.Domain`: the contact
process computes its forces against these, and any process that must not
push a floe into them (fracture, simplification) asks the same object.
"""

from __future__ import annotations

import numpy as np

from floesim.geometry.overlap import polygon_is_convex
from floesim.geometry.polygons import bounding_radius, polygon_properties
from floesim.geometry.ragged import offsets_from_counts

SIDES = ("north", "south", "east", "west")


class Obstacles:
    """Walls and coasts of one simulation.

    :param domain: the :class:`~floesim.model.domain.Domain` (read on every call: moving walls move)
    :param coast: ``(x, y, offsets)`` flat CCW coast rings (m), see :func:`floesim.model.floe_field.load_coast`
    :param wall_depth: m, depth of the slab beyond each wall (None: the larger side of the domain)
    """

    def __init__(self, domain, coast, wall_depth=None):
        self.domain = domain
        self.wall_depth = wall_depth
        self.coast_x, self.coast_y, self.coast_offsets = (np.asarray(coast[0], dtype=float),
                                                          np.asarray(coast[1], dtype=float),
                                                          np.asarray(coast[2], dtype=np.int64))
        self.n_coast = len(self.coast_offsets) - 1
        self.coast_convex = np.zeros(0, dtype=bool)
        if self.n_coast:
            _, cx, cy, _ = polygon_properties(self.coast_x, self.coast_y, self.coast_offsets)
            counts = np.diff(self.coast_offsets)
            self.coast_cx, self.coast_cy = cx, cy
            self.coast_r = bounding_radius(self.coast_x - np.repeat(cx, counts), self.coast_y - np.repeat(cy, counts),
                                           self.coast_offsets)
            self.coast_convex = polygon_is_convex(self.coast_x, self.coast_y, self.coast_offsets)

    def with_wall_depth(self, depth) -> "Obstacles":
        """The same obstacles with walls ``depth`` m deep (None: keep this one's)."""
        if depth is None or depth == self.wall_depth:
            return self
        return Obstacles(self.domain, (self.coast_x, self.coast_y, self.coast_offsets), depth)

    def walls(self):
        """``[(side, (x0, y0, x1, y1))], [(u, v)]``: a slab beyond each wall or moving side and its velocity (m/s)."""
        d = self.domain
        depth = self.wall_depth or max(d.width, d.height)
        X0, X1, Y0, Y1 = d.x0 - depth, d.x1 + depth, d.y0 - depth, d.y1 + depth
        slabs, vel = [], []
        for side, box, velocity in (
            ("north", (X0, d.y1, X1, Y1), (0.0, -d.north_velocity)),
            ("south", (X0, Y0, X1, d.y0), (0.0, d.south_velocity)),
            ("east", (d.x1, Y0, X1, Y1), (-d.east_velocity, 0.0)),
            ("west", (X0, Y0, d.x0, Y1), (d.west_velocity, 0.0)),
        ):
            if getattr(d, side) in ("wall", "moving"):
                slabs.append((side, box))
                vel.append(velocity)
        return slabs, vel

    @property
    def n_walls(self) -> int:
        return sum(getattr(self.domain, side) in ("wall", "moving") for side in SIDES)

    @property
    def empty(self) -> bool:
        """No wall and no coast (a periodic or open domain without land)."""
        return self.n_walls == 0 and self.n_coast == 0

    def names(self) -> list[str]:
        """Obstacle names in order: the walls, then the coast polygons."""
        slabs, _ = self.walls()
        return [f"the {side} wall" for side, _ in slabs] + [f"coast polygon {k}" for k in range(self.n_coast)]

    def rings(self):
        """Flat CCW rings ``(x, y, offsets)`` (m) of the wall slabs, then the coasts."""
        slabs, _ = self.walls()
        xs, ys, counts = [], [], []
        for _, (x0, y0, x1, y1) in slabs:
            xs.append(np.array([x0, x1, x1, x0], dtype=float))
            ys.append(np.array([y0, y0, y1, y1], dtype=float))
            counts.append(4)
        if self.n_coast:
            xs.append(self.coast_x)
            ys.append(self.coast_y)
            counts.extend(np.diff(self.coast_offsets))
        if not counts:
            return np.zeros(0), np.zeros(0), np.zeros(1, dtype=np.int64)
        return np.concatenate(xs), np.concatenate(ys), offsets_from_counts(counts)
