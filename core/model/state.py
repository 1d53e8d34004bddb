"""The floe state: a struct of arrays, one row per living floe.

Polygons are kept in the body frame (vertices relative to the centroid, at
rotation angle 0) as one flat vertex array plus offsets, the layout used by
every kernel and by the output store.  Rows are added and removed in batches
(once per phase), so arrays are rebuilt at most once per changing phase; floe
ids never change and are never reused, and every floe created from others
records its parents in :attr:`FloeState.lineage`.

Core fields (docs/physics/model.md section 1, SI units):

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

Topology changes (the machinery every process that splits, merges or
reshapes floes uses; the core knows no particular process):

* :meth:`FloeState.add` with ``parents=`` makes floes from others: each
  plugin field follows its :class:`FieldSpec` rule (``on_split`` for one
  parent, ``on_merge`` for several), the link is recorded in
  :attr:`FloeState.lineage` with the process name.  Add the children first,
  then :meth:`FloeState.remove` the parents (parents must be alive while
  their children are added, so their values can be inherited).
* :meth:`FloeState.reshape` changes the polygon and/or thickness of a batch
  of floes in place, recomputing area, centroid, mass, inertia and rmax, with
  a stated rule for velocity and spin (``motion=``).
* :meth:`FloeState.reorder` permutes the rows (the stepper's Z-order sort,
  ``run.sort_every``): rows are not stable across steps, ids are.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from floesim.errors import FloeError
from floesim.geometry.polygons import bounding_radius, polygon_properties, to_world
from floesim.geometry.ragged import gather_index, offsets_from_counts, replace_slices, take_slices
from floesim.geometry.ring_check import DOUBTFUL, SIMPLE_CW, reverse_rings, ring_status

KINEMATIC = ("x", "y", "alpha", "u", "v", "omega")
ACCUMULATORS = ("force_x", "force_y", "torque")
FLOAT_FIELDS = KINEMATIC + ("h", "area", "mass", "inertia", "rmax") + ACCUMULATORS + ("birth_time",)


SPLIT_RULES = ("copy", "fill", "share")
MOTIONS = ("conserve", "rigid", "hold", "inelastic")  # reshape's rules for velocity and spin
ADD_MOTIONS = ("rigid",)  # add's rules for the velocity and spin of children (from their parents)
MERGE_RULES = ("mass_mean", "sum", "max", "min", "fill")


class Rings(NamedTuple):
    """World-frame polygons as flat arrays: polygon ``k`` is ``x, y[offsets[k]:offsets[k + 1]]``
    (m, vertices not closed, either orientation).  :meth:`FloeState.add` and
    :meth:`FloeState.reshape` take one in place of a list of polygons, which spares a process
    that already holds flat rings (a boundary tracer's output) the round trip through shapely."""

    x: np.ndarray
    y: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:  # (the number of polygons, as for a list of them)
        return len(self.offsets) - 1

    def take(self, index) -> "Rings":
        """The polygons ``index`` (an index array, in its order)."""
        flat, offsets = take_slices(self.offsets, index)
        return Rings(self.x[flat], self.y[flat], offsets)


@dataclass(frozen=True)
class FieldSpec:
    """A per-floe field a plugin asks the core to carry.

    ``shape`` is the trailing shape of one row (``()`` for a scalar,
    ``(2, 2)`` for a tensor).  A floe added without parents gets ``fill``.
    A floe made from others (``FloeState.add(..., parents=...)``) gets:

    ``on_split`` (exactly one parent: fracture, a ground-off corner)
        ``copy``  the parent's value (intensive: stress, stress history, age);
        ``fill``  ``fill`` (solver state that must restart, e.g. AB2 tendencies);
        ``share`` the parent's value times child mass / parent mass
                  (extensive quantities, so the children sum to the parent).
    ``on_merge`` (several parents: welding)
        ``mass_mean`` the mass-weighted mean (= volume-weighted at one ice
                      density; rounded for integer and bool fields);
        ``sum`` (extensive), ``max``, ``min``, ``fill``.

    The defaults, ``copy`` and ``mass_mean``, suit intensive physical fields;
    declare ``fill`` for anything a new floe must start afresh.
    """

    name: str
    units: str
    description: str
    shape: tuple[int, ...] = ()
    dtype: str = "float64"
    fill: float = 0.0
    on_split: str = "copy"
    on_merge: str = "mass_mean"

    def __post_init__(self):
        if self.on_split not in SPLIT_RULES:
            raise FloeError(f"state field {self.name!r}: on_split must be one of {SPLIT_RULES}, got {self.on_split!r}")
        if self.on_merge not in MERGE_RULES:
            raise FloeError(f"state field {self.name!r}: on_merge must be one of {MERGE_RULES}, got {self.on_merge!r}")


@dataclass
class Lineage:
    """Parent links of floes created by processes: ``child[k]`` came from
    ``parent[k]`` at model time ``time[k]`` (s) by process ``process[k]``.

    Append-only; the output writer copies the links added since its last
    record into the ``/lineage`` group.
    """

    child: list[int] = field(default_factory=list)
    parent: list[int] = field(default_factory=list)
    time: list[float] = field(default_factory=list)
    process: list[str] = field(default_factory=list)

    def record(self, child_ids, parent_ids, time, process=""):
        """Links ``child_ids[k] <- parent_ids[k]`` (equal-length id arrays), all at ``time`` (s)
        by ``process``."""
        child_ids = np.asarray(child_ids, dtype=np.int64)
        parent_ids = np.asarray(parent_ids, dtype=np.int64)
        if child_ids.shape != parent_ids.shape:
            raise FloeError(f"lineage: {child_ids.size} children for {parent_ids.size} parents")
        self.child.extend(child_ids.tolist())
        self.parent.extend(parent_ids.tolist())
        self.time.extend([float(time)] * child_ids.size)
        self.process.extend([str(process)] * child_ids.size)

    def __len__(self) -> int:
        return len(self.child)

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
        # Ice below the floe resolution on a grid (floesim.model.sub_resolution.SubResolutionIce),
        # kept by the process that makes it (small_floes); None without one.
        self.sub_resolution = None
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
            if not _same_spec(self.specs[spec.name], spec):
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
    def add(self, polygons, h, *, u=0.0, v=0.0, omega=0.0, time=0.0, parents=None, alpha=0.0, process="",
            motion=None):
        """Add floes from world-frame polygons; return their new ids.

        ``polygons`` is a sequence of ``(n_k, 2)`` vertex arrays (or shapely
        polygons), or a :class:`Rings`.  Rings are made counter-clockwise; invalid polygons,
        non-positive thickness or non-finite values raise :class:`FloeError`
        naming the offending input index.

        ``parents``: one list of parent **ids** per new floe (ids, not rows:
        rows shift when floes are removed, ids never do).  Parents must be
        alive (add the children before removing the parents).  Each plugin
        field of a child follows its spec's ``on_split`` rule (one parent)
        or ``on_merge`` rule (several; weights are the parents' masses); an
        empty list means no parent (``fill``).  The links are recorded in
        :attr:`lineage` with ``time`` (s) and ``process`` (the process
        name, e.g. ``"fracture"``).

        ``motion``: ``None`` takes the velocities ``u, v`` (m/s) and spins
        ``omega`` (rad/s) as given; ``"rigid"`` (one parent per child) sets
        them so that each child moves on as a part of its rigid parent
        (centroid ``X``, velocity ``U``, spin ``ω``; child centroid ``c``)::

            U' = U + ω ẑ × (c − X),   ω' = ω

        When the children tile their parent, their momenta and angular
        momenta (about any point) sum to the parent's, and so does the
        kinetic energy (fracture's pieces, a floe cut in two).
        """
        if motion is not None and motion not in ADD_MOTIONS:
            raise FloeError(f"add: motion must be None or one of {ADD_MOTIONS}, got {motion!r}")
        rings = _as_rings(polygons)
        m = len(rings[2])
        if m == 0:
            return np.zeros(0, dtype=np.int64)
        h = _broadcast(h, m, "h")
        _check_thickness(h)
        alpha = _broadcast(alpha, m, "alpha")
        body = _body_frame(rings, alpha)
        ids = np.arange(self.next_id, self.next_id + m, dtype=np.int64)
        mass = self.ice_density * h * body.area
        if motion == "rigid":
            u, v, omega = self._rigid_parts(parents, m, body.cx, body.cy)
        new = {
            "x": body.cx, "y": body.cy, "alpha": alpha,
            "u": _broadcast(u, m, "u"), "v": _broadcast(v, m, "v"), "omega": _broadcast(omega, m, "omega"),
            "h": h, "area": body.area, "mass": mass,
            "inertia": self.ice_density * h * body.polar,
            "rmax": body.rmax,
            "birth_time": np.full(m, float(time)),
        }
        inherited = self._inherited_fields(parents, m, mass) if parents is not None else None
        self.next_id += m
        for name in ACCUMULATORS:
            new[name] = np.zeros(m)
        for name in FLOAT_FIELDS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))
        self.id = np.concatenate((self.id, ids))
        self.shape_key = np.concatenate((self.shape_key, self.new_shape_keys(m)))
        self.offsets = np.concatenate((self.offsets, self.offsets[-1] + body.offsets[1:]))
        self.vx = np.concatenate((self.vx, body.bx))
        self.vy = np.concatenate((self.vy, body.by))
        for name, spec in self.specs.items():
            values = inherited[name] if inherited is not None else np.full((m, *spec.shape), spec.fill,
                                                                            dtype=spec.dtype)
            self.fields[name] = np.concatenate((self.fields[name], values))
        if parents is not None:
            self.lineage.record(np.repeat(ids, [len(p) for p in parents]), _flat_ids(parents), time, process)
        self.topology_version += 1
        return ids

    def _rigid_parts(self, parents, m, cx, cy):
        """Velocities ``u, v`` (m/s) and spins (rad/s) of ``m`` children with centroids ``cx, cy`` (m)
        moving as parts of their one rigid parent each (``parents``: one-id lists)."""
        if parents is None or len(parents) != m or any(len(p) != 1 for p in parents):
            raise FloeError('add: motion="rigid" needs parents= with exactly one parent id per new floe')
        prow = self.row_of(_flat_ids(parents))
        W = self.omega[prow]
        return self.u[prow] - W * (cy - self.y[prow]), self.v[prow] + W * (cx - self.x[prow]), W.copy()

    def _inherited_fields(self, parents, m, child_mass):
        """Plugin field values of ``m`` new floes made from ``parents`` (lists of ids)."""
        if len(parents) != m:
            raise FloeError(f"parents: expected one list of parent ids per new floe ({m}), got {len(parents)}")
        n_par = np.array([len(p) for p in parents], dtype=np.int64)
        flat = _flat_ids(parents)
        prow = self.row_of(flat) if flat.size else flat
        child = np.repeat(np.arange(m), n_par)
        weight = self.mass[prow]
        total = np.zeros(m)
        np.add.at(total, child, weight)
        single = n_par == 1
        many = n_par > 1
        # Row of the single parent of each one-parent child (index into prow).
        first = np.concatenate(([0], np.cumsum(n_par)[:-1]))
        single_rows = prow[first[single]] if single.any() else np.zeros(0, dtype=np.int64)
        out = {}
        for name, spec in self.specs.items():
            data = self.fields[name]
            values = np.full((m, *spec.shape), spec.fill, dtype=spec.dtype)
            if single.any() and spec.on_split != "fill":
                src = data[single_rows]
                if spec.on_split == "share":
                    ratio = child_mass[single] / self.mass[single_rows]
                    src = src * ratio.reshape((-1,) + (1,) * len(spec.shape))
                values[single] = src
            if many.any() and spec.on_merge != "fill":
                pick = many[child]
                c, rows = child[pick], prow[pick]
                trail = (1,) * len(spec.shape)
                if spec.on_merge in ("mass_mean", "sum"):
                    acc = np.zeros((m, *spec.shape))
                    w = weight[pick].reshape((-1,) + trail) if spec.on_merge == "mass_mean" else 1.0
                    np.add.at(acc, c, w * data[rows])
                    if spec.on_merge == "mass_mean":
                        acc /= total.reshape((-1,) + trail)
                    merged = acc[many]
                    if np.dtype(spec.dtype).kind in "biu":
                        merged = np.rint(merged)
                else:
                    acc = np.full((m, *spec.shape), -np.inf if spec.on_merge == "max" else np.inf)
                    (np.maximum if spec.on_merge == "max" else np.minimum).at(acc, c, data[rows].astype(float))
                    merged = acc[many]
                values[many] = merged.astype(spec.dtype)
            out[name] = values
        return out

    # ---------------------------------------------------- removing floes
    def remove(self, rows) -> None:
        """Remove the floes at the given rows (boolean mask or indices), in one batch."""
        keep = np.ones(self.n, dtype=bool)
        keep[rows] = False
        if keep.all():
            return
        self._take_rows(np.flatnonzero(keep))

    def reorder(self, order) -> None:
        """Put the floes in the row order ``order`` (a permutation of ``0 .. n - 1``): floe ``order[k]``
        becomes row ``k``.  Ids, shape keys and every field move with their floe; nothing else changes,
        but caches keyed on rows must rebuild (``topology_version`` is bumped)."""
        order = np.asarray(order, dtype=np.int64)
        if order.shape != (self.n,) or not np.array_equal(np.sort(order), np.arange(self.n)):
            raise FloeError(f"reorder: {order.size} indices are not a permutation of the {self.n} rows")
        self._take_rows(order)

    def _take_rows(self, rows) -> None:
        """Keep rows ``rows`` (int64 indices, no repeats) in that order."""
        index, self.offsets = take_slices(self.offsets, rows)
        self.vx = self.vx[index]
        self.vy = self.vy[index]
        self.id = self.id[rows]
        self.shape_key = self.shape_key[rows]
        for name in FLOAT_FIELDS:
            setattr(self, name, getattr(self, name)[rows])
        for name in self.fields:
            self.fields[name] = self.fields[name][rows]
        self.topology_version += 1

    # ------------------------------------------------- in-place changes
    def reshape(self, rows, polygons=None, *, h=None, motion="conserve"):
        """Change the polygon and/or thickness of floes ``rows`` in place, in one batch.

        ``polygons``: one world-frame polygon per row (vertex array or
        shapely, or all of them as a :class:`Rings`), at the floe's current angle ``alpha`` (kept); ``None``
        keeps the polygons.  ``h``: new thicknesses (m), ``None`` keeps them.
        Area, centroid, mass ``rho h A``, inertia, rmax are recomputed; a
        changed polygon gets a fresh ``shape_key``.  Plugin fields keep
        their values.

        ``motion`` sets velocity ``U`` and spin ``ω`` from the old values
        (``m, I, c`` before, ``m', I', c'`` after):

        ``"conserve"``  the floe's own linear and angular momentum are kept::

                U' = m U / m'
                ω' = (I ω + m (c − c') × U) / I'

            (angular momentum about any fixed point is conserved: the
            orbital part changes by ``m (c' − c) × U``, which the spin takes up).
            Where the centroid moves that spin depends on the frame's velocity
            ``U`` and can add kinetic energy: shape fixes use ``"inelastic"``.
        ``"rigid"``  the floe keeps moving as the same rigid body
            (a piece was cut off and moves on as its own rigid part, as in
            corner grinding)::

                U' = U + ω ẑ × (c' − c),   ω' = ω

            The remainder and the cut pieces, each moving rigidly, then carry
            exactly the parent's momentum and angular momentum.
        ``"hold"``  ``U' = U``, ``ω' = ω`` (thermodynamic growth or melt: the
            momentum of the mass gained or lost is exchanged with the ocean).
        ``"inelastic"``  the ice of the floe is rearranged within it (a shape
            fix, mass moved by a thickness change), adding no kinetic energy
            and not depending on the frame::

                U' = U min(1, m / m'),   I'ω' = I ω min(1, sqrt(I' / I))

            The spin angular momentum about the centroid is kept where
            ``I' >= I``; where ``I' < I`` keeping it would raise the spin
            energy, so the spin energy is kept and ``Iω (1 − sqrt(I'/I))`` is
            given up.  Linear
            momentum is kept where the mass does not drop (a mass kept to
            round-off, as the thickness fixes do).  Kinetic energy after is
            ``½ m' U'² + ½ (Iω)²/max(I, I') <= ½ m U² + ½ I ω²``.  Unlike
            ``"conserve"``, a centroid moved by ``c' − c`` gives the spin
            nothing: angular momentum about a fixed point changes by
            ``m (c' − c) × U`` (the caller moved that mass) plus the capped spin.

        Returns the new shape keys of the rows (unchanged keys if
        ``polygons`` is ``None``).
        """
        rows = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        m = rows.size
        if motion not in MOTIONS:
            raise FloeError(f"reshape: motion must be one of {MOTIONS}, got {motion!r}")
        if m == 0:
            return np.zeros(0, dtype=np.int64)
        if m > 1 and not np.all(rows[1:] > rows[:-1]) and np.unique(rows).size != m:  # (increasing: no repeat)
            raise FloeError("reshape: rows must not repeat")
        moves = motion != "hold"  # (a "hold" needs none of the old motion: thermodynamics every step)
        old_inertia = self.inertia[rows]
        if moves:
            old_mass = self.mass[rows]
            old_x, old_y = self.x[rows], self.y[rows]
            old_u, old_v, old_omega = self.u[rows], self.v[rows], self.omega[rows]
        new_h = self.h[rows] if h is None else _broadcast(h, m, "h")
        _check_thickness(new_h, ids=self.id[rows])
        if polygons is not None:
            if len(polygons) != m:
                raise FloeError(f"reshape: expected {m} polygons, got {len(polygons)}")
            rings = _as_rings(polygons, names=[f"floe id {int(i)}" for i in self.id[rows]])
            body = _body_frame(rings, self.alpha[rows])
            index, offsets = replace_slices(self.offsets, rows, body.offsets)
            self.vx = np.concatenate((self.vx, body.bx))[index]
            self.vy = np.concatenate((self.vy, body.by))[index]
            self.offsets = offsets
            self.x[rows], self.y[rows] = body.cx, body.cy
            self.area[rows] = body.area
            self.rmax[rows] = body.rmax
            polar = body.polar
            self.shape_key[rows] = self.new_shape_keys(m)
        else:
            polar = old_inertia / (self.ice_density * self.h[rows])
        self.h[rows] = new_h
        self.mass[rows] = self.ice_density * new_h * self.area[rows]
        self.inertia[rows] = self.ice_density * new_h * polar
        if moves:
            dx, dy = self.x[rows] - old_x, self.y[rows] - old_y
        if motion == "rigid":
            self.u[rows] = old_u - old_omega * dy
            self.v[rows] = old_v + old_omega * dx
        elif motion == "conserve":
            ratio = old_mass / self.mass[rows]
            self.u[rows] = ratio * old_u
            self.v[rows] = ratio * old_v
            # (c - c') x U = -(dx v - dy u)
            self.omega[rows] = (old_inertia * old_omega - old_mass * (dx * old_v - dy * old_u)) / self.inertia[rows]
        elif motion == "inelastic":
            keep = np.minimum(1.0, old_mass / self.mass[rows])
            self.u[rows], self.v[rows] = keep * old_u, keep * old_v
            spin = old_inertia * old_omega * np.minimum(1.0, np.sqrt(self.inertia[rows] / old_inertia))
            self.omega[rows] = spin / self.inertia[rows]
        if polygons is not None:  # a thickness change alone leaves every shape cache valid
            self.topology_version += 1
        return self.shape_key[rows].copy()

    def set_thickness(self, h):
        """Every floe's thickness to ``h`` (m, one value per floe), shapes, velocities and spins
        kept: :meth:`reshape` of all rows with ``motion="hold"`` and no polygons (the same values),
        without its row bookkeeping (thermodynamics every step).  Mass and inertia follow."""
        h = np.asarray(h, dtype=np.float64)
        if h.shape != (self.n,):
            raise FloeError(f"set_thickness: expected {self.n} thicknesses, got shape {h.shape}")
        _check_thickness(h, ids=self.id)
        polar = self.inertia / (self.ice_density * self.h)
        self.h[:] = h
        np.multiply(self.ice_density * h, self.area, out=self.mass)
        np.multiply(self.ice_density * h, polar, out=self.inertia)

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


def _same_spec(a: FieldSpec, b: FieldSpec) -> bool:
    """Equal specs, a NaN ``fill`` equal to a NaN ``fill`` (a field whose NaN means 'none yet')."""
    if a == b:
        return True
    both_nan = isinstance(a.fill, float) and isinstance(b.fill, float) and np.isnan(a.fill) and np.isnan(b.fill)
    return both_nan and a == dataclasses.replace(b, fill=a.fill)


def _flat_ids(parents):
    """The parent ids of all new floes (lists of ids, one per floe), in order, as one int64 array."""
    if not any(len(p) for p in parents):
        return np.zeros(0, dtype=np.int64)
    return np.concatenate([np.asarray(p, dtype=np.int64).ravel() for p in parents])


def _broadcast(value, m, name):
    arr = np.asarray(value, dtype=np.float64)
    try:
        return np.array(np.broadcast_to(arr, (m,)))
    except ValueError:
        raise FloeError(f"{name}: expected a scalar or {m} values, got shape {arr.shape}") from None


def _check_thickness(h, ids=None):
    bad = ~np.isfinite(h) | ~(h > 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        who = f"floe {k}" if ids is None else f"floe id {int(ids[k])}"
        raise FloeError(f"{who}: thickness must be positive and finite, got h={h[k]!r}")


@dataclass
class _Body:
    offsets: np.ndarray
    area: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    polar: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    rmax: np.ndarray


def _body_frame(rings, alpha) -> _Body:
    """Geometry of world-frame rings ``(wx, wy, counts)`` at angles ``alpha``: body-frame vertices and properties."""
    wx, wy, counts = rings
    offsets = offsets_from_counts(counts)
    area, cx, cy, polar = polygon_properties(wx, wy, offsets)
    bx = wx - np.repeat(cx, counts)
    by = wy - np.repeat(cy, counts)
    if np.any(alpha != 0):
        # Given polygons are world-frame at angle alpha: un-rotate into the body frame.
        ca, sa = np.repeat(np.cos(alpha), counts), np.repeat(np.sin(alpha), counts)
        bx, by = ca * bx + sa * by, -sa * bx + ca * by
    return _Body(offsets, area, cx, cy, polar, bx, by, bounding_radius(bx, by, offsets))


def _as_rings(polygons, names=None):
    """Validate polygons (vertex arrays or shapely) in one vectorized pass.

    Returns the exterior rings, counter-clockwise and not closed, as flat
    ``(wx, wy, counts)``.  Errors name the offending polygon: ``floe <k>`` (its
    index in ``polygons``) or ``names[k]``.

    Rings that :func:`floesim.geometry.ring_check.ring_status` proves simple are
    accepted (and reversed if clockwise) without GEOS; the doubtful ones, and
    shapely polygons with holes, get GEOS's ``is_valid`` and orientation (the
    same vertices, in the same order, as GEOS gives every ring).
    """
    import shapely

    name = (lambda k: f"floe {k}") if names is None else (lambda k: names[k])
    if isinstance(polygons, Rings):
        return _flat_rings(polygons, name)
    polygons = list(polygons)
    m = len(polygons)
    geoms = np.empty(m, dtype=object)
    is_geom = np.zeros(m, dtype=bool)
    arrays = []
    for k, poly in enumerate(polygons):
        if isinstance(poly, shapely.Polygon):
            geoms[k] = poly
            is_geom[k] = True
            continue
        arr = np.asarray(poly, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
            raise FloeError(f"{name(k)}: a polygon needs an (n>=3, 2) vertex array, got shape {arr.shape}")
        arrays.append(arr)
    where_geom, where_array = np.flatnonzero(is_geom), np.flatnonzero(~is_geom)
    counts = np.zeros(m, dtype=np.int64)
    doubtful = np.zeros(m, dtype=bool)
    if arrays:
        coords = np.concatenate(arrays)
        if not np.all(np.isfinite(coords)):
            bad = next(k for k, a in zip(where_array, arrays) if not np.all(np.isfinite(a)))
            raise FloeError(f"{name(bad)}: polygon has non-finite vertices")
        counts[where_array] = [len(a) for a in arrays]
    else:
        coords = np.zeros((0, 2))
    if where_geom.size:
        given = geoms[where_geom]
        # Empty polygons and polygons with holes: GEOS decides (and names the reason).
        odd = shapely.is_empty(given) | (shapely.get_num_interior_rings(given) > 0)
        doubtful[where_geom[odd]] = True
        plain = where_geom[~odd]
        exterior = shapely.get_exterior_ring(given[~odd])
        geom_xy = shapely.get_coordinates(exterior)
        closed = shapely.get_num_coordinates(exterior)
        keep = np.ones(geom_xy.shape[0], dtype=bool)
        keep[np.cumsum(closed) - 1] = False  # each ring's repeated closing vertex
        geom_xy = geom_xy[keep]
        counts[plain] = closed - 1
    else:
        plain, geom_xy = where_geom, np.zeros((0, 2))
    offsets = offsets_from_counts(counts)
    xy = np.empty((offsets[-1], 2))
    for rows, block in ((where_array, coords), (plain, geom_xy)):
        xy[gather_index(offsets[rows], counts[rows])] = block
    wx, wy = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    return _oriented(wx, wy, offsets, geoms, doubtful, name)


def _flat_rings(rings, name):
    """:func:`_as_rings` of a :class:`Rings` (copied: the caller's arrays are not changed)."""
    offsets = np.asarray(rings.offsets, dtype=np.int64)
    wx = np.array(rings.x, dtype=np.float64)
    wy = np.array(rings.y, dtype=np.float64)
    if offsets.ndim != 1 or offsets.size == 0 or offsets[0] != 0 or wx.shape != (offsets[-1],) or wy.shape != wx.shape:
        raise FloeError(f"Rings: offsets must run from 0 to the vertex count {wx.shape}, got {offsets.shape} offsets")
    counts = np.diff(offsets)
    if (counts < 3).any():
        k = int(np.flatnonzero(counts < 3)[0])
        raise FloeError(f"{name(k)}: a polygon needs n>=3 vertices, got {counts[k]}")
    if not (np.all(np.isfinite(wx)) and np.all(np.isfinite(wy))):
        k = int(np.searchsorted(offsets, np.flatnonzero(~np.isfinite(wx) | ~np.isfinite(wy))[0], side="right") - 1)
        raise FloeError(f"{name(k)}: polygon has non-finite vertices")
    m = counts.size
    return _oriented(wx, wy, offsets, np.empty(m, dtype=object), np.zeros(m, dtype=bool), name)


def _oriented(wx, wy, offsets, geoms, doubtful, name):
    """Flat rings ``wx, wy, offsets`` made counter-clockwise in place where proven simple
    (:func:`floesim.geometry.ring_check.ring_status`); the ``doubtful`` ones, and those it cannot prove,
    by GEOS (``geoms[k]`` the given shapely polygon, ``None``: made from the ring).  Returns
    ``(wx, wy, counts)``."""
    import shapely

    counts = np.diff(offsets)
    status = ring_status(wx, wy, offsets)
    doubtful |= status == DOUBTFUL
    reverse_rings(wx, wy, offsets, np.flatnonzero((status == SIMPLE_CW) & ~doubtful))
    if not doubtful.any():
        return wx, wy, counts
    rows = np.flatnonzero(doubtful)
    for k in rows:
        if geoms[k] is None:
            geoms[k] = shapely.Polygon(np.column_stack((wx[offsets[k]:offsets[k + 1]], wy[offsets[k]:offsets[k + 1]])))
    gx, gy, g_counts = _geos_rings(geoms[rows], [name(k) for k in rows])
    index, _ = replace_slices(offsets, rows, offsets_from_counts(g_counts))
    counts[rows] = g_counts
    return np.concatenate((wx, gx))[index], np.concatenate((wy, gy))[index], counts


def _geos_rings(geoms, names):
    """GEOS validity and orientation of shapely polygons: their exterior rings, CCW, not closed,
    as flat ``(wx, wy, counts)``; an invalid one raises a FloeError with its name and reason."""
    import shapely

    valid = shapely.is_valid(geoms) & ~shapely.is_empty(geoms) & (shapely.area(geoms) > 0)
    if not valid.all():
        k = int(np.flatnonzero(~valid)[0])
        reason = "empty" if geoms[k].is_empty else shapely.is_valid_reason(geoms[k])
        raise FloeError(f"{names[k]}: invalid polygon ({reason})")
    holes = shapely.get_num_interior_rings(geoms) > 0
    if holes.any():
        raise FloeError(f"{names[int(np.flatnonzero(holes)[0])]}: polygons with holes are not supported")
    if hasattr(shapely, "orient_polygons"):  # shapely >= 2.1
        oriented = shapely.orient_polygons(geoms)
    else:
        from shapely.geometry.polygon import orient

        oriented = np.array([orient(g) for g in geoms], dtype=object)
    exterior = shapely.get_exterior_ring(oriented)
    xy = shapely.get_coordinates(exterior)
    closed = shapely.get_num_coordinates(exterior)
    # Drop each ring's repeated closing vertex.
    keep = np.ones(xy.shape[0], dtype=bool)
    keep[np.cumsum(closed) - 1] = False
    xy = xy[keep]
    return np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), (closed - 1).astype(np.int64)
