"""The floe state: a struct of arrays, one row per living floe.

Polygons are kept in the body frame (vertices relative to the centroid, at
rotation angle 0) as one flat vertex array plus offsets, the layout used by
every kernel and by the output store.  Rows are added and removed in batches
(once per phase), so arrays are rebuilt at most once per changing phase; floe
ids never change and are never reused, and every floe created from others
records its parents in :attr:`FloeState.lineage`.

Core fields (PHYSICS.md section 1, SI units):

==============  ======  ===============================================
name            units   meaning
==============  ======  ===============================================
id              —       stable integer id
x, y            m       centroid
alpha           rad     rotation angle of the body frame
u, v            m/s     centroid velocity
omega           rad/s   angular velocity (counter-clockwise positive)
h               m       thickness
area            m²      polygon area
mass            kg      ``rho_ice * h * area``
inertia         kg m²   ``rho_ice * h * ∫∫|r - X|² dA`` (exact)
rmax            m       largest centroid–vertex distance
force_x/y       N       force accumulated during the current step
torque          N m     torque about the centroid, current step
birth_time      s       model time the floe appeared
shape_key       —       int64, unique per polygon: a new floe or an in-place
                        change of a floe's shape gets a fresh key, so a
                        cache keyed on it rebuilds only the floes that changed
==============  ======  ===============================================

Plugins that need more per-floe data (stress tensors, tendencies of a
multistep integrator) declare it with :class:`FieldSpec` through the
``floesim_state_fields`` hook; the core allocates only what is declared.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import FloeError
from .geometry import bounding_radius, polygon_properties, to_world

KINEMATIC = ("x", "y", "alpha", "u", "v", "omega")
ACCUMULATORS = ("force_x", "force_y", "torque")
FLOAT_FIELDS = KINEMATIC + ("h", "area", "mass", "inertia", "rmax") + ACCUMULATORS + ("birth_time",)


@dataclass(frozen=True)
class FieldSpec:
    """A per-floe field a plugin asks the core to carry.

    ``shape`` is the trailing shape of one row (``()`` for a scalar,
    ``(2, 2)`` for a tensor); new floes get ``fill``.
    """

    name: str
    units: str
    description: str
    shape: tuple[int, ...] = ()
    dtype: str = "float64"
    fill: float = 0.0


@dataclass
class Lineage:
    """Parent links of floes created by processes: ``child[k]`` came from ``parent[k]``."""

    child: list[int] = field(default_factory=list)
    parent: list[int] = field(default_factory=list)
    time: list[float] = field(default_factory=list)

    def record(self, child_ids, parent_ids, time):
        for c in child_ids:
            for p in parent_ids:
                self.child.append(int(c))
                self.parent.append(int(p))
                self.time.append(float(time))

    def parents_of(self, floe_id):
        return [p for c, p in zip(self.child, self.parent) if c == floe_id]


class FloeState:
    """Struct of arrays of all living floes.  See the module docstring for fields."""

    def __init__(self, ice_density: float):
        if not ice_density > 0:
            raise FloeError(f"ice density must be positive, got {ice_density!r}")
        self.ice_density = float(ice_density)
        self.id = np.zeros(0, dtype=np.int64)
        self.shape_key = np.zeros(0, dtype=np.int64)
        self.next_shape_key = 0
        for name in FLOAT_FIELDS:
            setattr(self, name, np.zeros(0))
        self.vx = np.zeros(0)
        self.vy = np.zeros(0)
        self.offsets = np.zeros(1, dtype=np.int64)
        self.specs: dict[str, FieldSpec] = {}
        self.fields: dict[str, np.ndarray] = {}
        self.lineage = Lineage()
        self.next_id = 0
        # Mass (kg) that left through open sides, kept so total mass can be audited.
        self.exported_mass = 0.0
        # Incremented whenever rows or shapes change; plugins key caches on it.
        self.topology_version = 0

    # ------------------------------------------------------------------ size
    @property
    def n(self) -> int:
        return self.id.shape[0]

    def __len__(self) -> int:
        return self.n

    # -------------------------------------------------------------- fields
    def declare(self, spec: FieldSpec) -> None:
        """Allocate a plugin field (idempotent for an identical spec)."""
        if spec.name in self.specs:
            if self.specs[spec.name] != spec:
                raise FloeError(f"state field {spec.name!r} declared twice with different specs")
            return
        if hasattr(self, spec.name):
            raise FloeError(f"state field {spec.name!r} clashes with a core field")
        self.specs[spec.name] = spec
        self.fields[spec.name] = np.full((self.n, *spec.shape), spec.fill, dtype=spec.dtype)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.fields:
            return self.fields[name]
        if name in FLOAT_FIELDS or name == "id":
            return getattr(self, name)
        raise KeyError(f"no floe field {name!r}; plugins declare extra fields with FieldSpec")

    # ------------------------------------------------------------ geometry
    def world_vertices(self):
        """World-frame vertex arrays ``(px, py)`` (m) for the current positions."""
        px = np.empty_like(self.vx)
        py = np.empty_like(self.vy)
        to_world(self.vx, self.vy, self.offsets, self.x, self.y, self.alpha, px, py)
        return px, py

    def polygon(self, row: int) -> np.ndarray:
        """World-frame vertices of one floe as an ``(n, 2)`` array."""
        s, e = self.offsets[row], self.offsets[row + 1]
        c, s_ = np.cos(self.alpha[row]), np.sin(self.alpha[row])
        bx, by = self.vx[s:e], self.vy[s:e]
        return np.column_stack((self.x[row] + c * bx - s_ * by, self.y[row] + s_ * bx + c * by))

    def polygons(self):
        """All floes as shapely polygons in the world frame (set-up, tests, output)."""
        import shapely

        px, py = self.world_vertices()
        return [shapely.Polygon(np.column_stack((px[s:e], py[s:e])))
                for s, e in zip(self.offsets[:-1], self.offsets[1:])]

    def row_of(self, floe_ids) -> np.ndarray:
        """Rows of the given floe ids (KeyError for an id that is not alive)."""
        floe_ids = np.atleast_1d(np.asarray(floe_ids, dtype=np.int64))
        order = np.argsort(self.id)
        pos = np.searchsorted(self.id[order], floe_ids)
        pos = np.clip(pos, 0, max(self.n - 1, 0))
        if self.n == 0 or np.any(self.id[order][pos] != floe_ids):
            raise KeyError(f"floe ids not alive: {floe_ids[(self.n == 0) | (self.id[order][pos] != floe_ids)]}")
        return order[pos]

    def new_shape_keys(self, m: int) -> np.ndarray:
        """``m`` fresh shape keys (for new floes or floes whose polygon changed in place)."""
        keys = np.arange(self.next_shape_key, self.next_shape_key + m, dtype=np.int64)
        self.next_shape_key += m
        return keys

    # ------------------------------------------------------ adding floes
    def add(self, polygons, h, *, u=0.0, v=0.0, omega=0.0, time=0.0, parents=None, alpha=0.0):
        """Add floes from world-frame polygons; return their new ids.

        ``polygons`` is a sequence of ``(n_k, 2)`` vertex arrays (or shapely
        polygons).  Rings are made counter-clockwise; invalid polygons,
        non-positive thickness or non-finite values raise :class:`FloeError`
        naming the offending input index.  ``parents`` (a list of parent-id
        lists, one per new floe) is recorded in :attr:`lineage`.
        """
        rings = [_as_ring(p, k) for k, p in enumerate(polygons)]
        m = len(rings)
        if m == 0:
            return np.zeros(0, dtype=np.int64)
        h = _broadcast(h, m, "h")
        if np.any(~np.isfinite(h)) or np.any(h <= 0):
            bad = int(np.flatnonzero(~(h > 0) | ~np.isfinite(h))[0])
            raise FloeError(f"floe {bad}: thickness must be positive and finite, got h={h[bad]!r}")
        counts = np.array([len(r) for r in rings], dtype=np.int64)
        offsets = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        wx = np.concatenate([r[:, 0] for r in rings])
        wy = np.concatenate([r[:, 1] for r in rings])
        area, cx, cy, polar = polygon_properties(wx, wy, offsets)
        bx = wx - np.repeat(cx, counts)
        by = wy - np.repeat(cy, counts)
        alpha = _broadcast(alpha, m, "alpha")
        if np.any(alpha != 0):
            # Given polygons are world-frame at angle alpha: un-rotate into the body frame.
            ca, sa = np.repeat(np.cos(alpha), counts), np.repeat(np.sin(alpha), counts)
            bx, by = ca * bx + sa * by, -sa * bx + ca * by
        ids = np.arange(self.next_id, self.next_id + m, dtype=np.int64)
        self.next_id += m
        new = {
            "x": cx, "y": cy, "alpha": alpha,
            "u": _broadcast(u, m, "u"), "v": _broadcast(v, m, "v"), "omega": _broadcast(omega, m, "omega"),
            "h": h, "area": area, "mass": self.ice_density * h * area,
            "inertia": self.ice_density * h * polar,
            "rmax": bounding_radius(bx, by, offsets),
            "birth_time": np.full(m, float(time)),
        }
        for name in ACCUMULATORS:
            new[name] = np.zeros(m)
        for name in FLOAT_FIELDS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))
        self.id = np.concatenate((self.id, ids))
        self.shape_key = np.concatenate((self.shape_key, self.new_shape_keys(m)))
        self.offsets = np.concatenate((self.offsets, self.offsets[-1] + offsets[1:]))
        self.vx = np.concatenate((self.vx, bx))
        self.vy = np.concatenate((self.vy, by))
        for name, spec in self.specs.items():
            fill = np.full((m, *spec.shape), spec.fill, dtype=spec.dtype)
            self.fields[name] = np.concatenate((self.fields[name], fill))
        if parents is not None:
            for cid, par in zip(ids, parents):
                self.lineage.record([cid], par, time)
        self.topology_version += 1
        return ids

    # ---------------------------------------------------- removing floes
    def remove(self, rows) -> None:
        """Remove the floes at the given rows (boolean mask or indices), in one batch."""
        keep = np.ones(self.n, dtype=bool)
        keep[rows] = False
        if keep.all():
            return
        counts = np.diff(self.offsets)
        vkeep = np.repeat(keep, counts)
        self.vx = self.vx[vkeep]
        self.vy = self.vy[vkeep]
        self.offsets = np.concatenate(([0], np.cumsum(counts[keep]))).astype(np.int64)
        self.id = self.id[keep]
        self.shape_key = self.shape_key[keep]
        for name in FLOAT_FIELDS:
            setattr(self, name, getattr(self, name)[keep])
        for name in self.fields:
            self.fields[name] = self.fields[name][keep]
        self.topology_version += 1

    # ------------------------------------------------------ diagnostics
    def total_mass(self) -> float:
        return float(self.mass.sum())

    def momentum(self):
        """Total linear momentum ``(px, py)`` (kg m/s)."""
        return float(self.mass @ self.u), float(self.mass @ self.v)

    def angular_momentum(self, x0=0.0, y0=0.0) -> float:
        """Spin plus orbital angular momentum about ``(x0, y0)`` (kg m²/s)."""
        orbital = self.mass * ((self.x - x0) * self.v - (self.y - y0) * self.u)
        return float(np.sum(self.inertia * self.omega + orbital))

    def kinetic_energy(self) -> float:
        return float(0.5 * np.sum(self.mass * (self.u**2 + self.v**2) + self.inertia * self.omega**2))


def _broadcast(value, m, name):
    arr = np.asarray(value, dtype=np.float64)
    try:
        return np.array(np.broadcast_to(arr, (m,)))
    except ValueError:
        raise FloeError(f"{name}: expected a scalar or {m} values, got shape {arr.shape}") from None


def _as_ring(poly, index) -> np.ndarray:
    """Validate one polygon and return its exterior ring, CCW, not closed."""
    import shapely

    if not isinstance(poly, shapely.Polygon):
        arr = np.asarray(poly, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
            raise FloeError(f"floe {index}: a polygon needs an (n>=3, 2) vertex array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise FloeError(f"floe {index}: polygon has non-finite vertices")
        poly = shapely.Polygon(arr)
    if poly.is_empty or not poly.is_valid or poly.area <= 0:
        reason = shapely.is_valid_reason(poly) if not poly.is_empty else "empty"
        raise FloeError(f"floe {index}: invalid polygon ({reason})")
    if len(poly.interiors):
        raise FloeError(f"floe {index}: polygons with holes are not supported")
    ring = shapely.orient_polygons(poly) if hasattr(shapely, "orient_polygons") else shapely.geometry.polygon.orient(poly)
    coords = np.asarray(ring.exterior.coords)[:-1]
    return coords
