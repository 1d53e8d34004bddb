"""Corner grinding (paper 4.1.3): sharp corners of floes in contact break off.

Per call (``every``, paper: 10 steps), with the contacts the collision
plugin found on that step:

1. each floe in contact is examined with probability
   ``min(1, examine_scale · Σ_k A_k / A)`` (``A_k`` its overlap regions,
   ``A`` its area; ``examine: proportional``).  The paper says "proportional
   to overlap area / floe area" without a constant; ``examine_scale``
   (default 1) is it.  With ``examine: fixed`` every floe in contact is
   examined with probability ``examine_probability`` whatever its overlap
   (SubZero's MATLAB winter case: 0.7).  With ``always_above_overlap`` set
   (MATLAB winter: 0.15), a floe whose ``Σ_k A_k / A`` exceeds it is always
   examined, under either rule.
2. In an examined floe, a convex corner (interior angle α < 180°) with
   adjacent edges ``l1``, ``l2`` is eligible when a contact point (an
   overlap region's centroid, where the contact force acts) lies within
   ``l = min(l1, l2)`` of it; it breaks with probability
   ``1 − α / A_norm``, ``A_norm = 360° − 180°/N`` (N the floe's vertex
   count; ``break_angle_norm: paper``) or ``A_norm = 180°`` (``break_angle_norm:
   180``, the MATLAB code's rule: a right angle breaks with probability 1/2).
   Reflex corners (α > 180°) cannot lose a triangle of the floe and never
   break.
3. A broken corner loses the isosceles triangle with apex angle α at the
   corner and legs ``leg_fraction · l`` (paper: l/5) along its two edges: the
   parent gains one vertex per broken corner (the corner is replaced by the
   two base points) and loses the triangle's area.  Several corners of a
   floe may break in one call (legs ≤ l/5 never meet on an edge).  A
   remainder that would not be a valid polygon (a concave floe whose other
   boundary reaches into the triangle) keeps all its corners this call.

Floes smaller than ``min_area`` (m²; the default config takes
``small_floes.min_area`` when that process is on, else 0) are not examined.
This matters: a fragment is born inside the overlap region that broke it,
so its overlap / area is large and, examined again at the next call, it
breaks again — without a floor (or ``small_floes`` dissolving fragments
in the same step) fragments multiply geometrically in a packed field (1 000
floes → 10⁶ fragments in 11 consecutive calls, measured).

Each triangle becomes a floe of the parent's thickness (``parents=[[id]]``,
process ``corner_grinding``) moving as part of the rigid parent,
``U_k = U + ω ẑ × (c_k − X)``, ``ω_k = ω``, and the parent is reshaped with
``motion="rigid"``: mass, momentum, angular momentum (and the kinetic energy
of rigid motion) are conserved to round-off.  Fragments below the minimum
floe area are created as floes too: the ``small_floes`` process decides
what becomes dissolved ice — nothing is deleted here.

The contacts come from the collision plugin (its ``contacts`` attribute,
read only).  This plugin copies them on its due steps, during the force
phase right after collision computed them, as floe ids, shape keys and
contact points in each floe's body frame — so floes removed, added or
reshaped between the force phase and the process phase (open sides,
fracture) are matched by id and skipped if their shape changed.  Random
numbers come from the plugin's own stream (``simulation.rng_for(key)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numba
import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import Contacts, Need
from floesim.errors import ConfigError
from floesim.geometry.polygons import polygon_properties, to_world
from floesim.geometry.ragged import offsets_from_counts, take_slices
from floesim.params import param

EXAMINE = ("proportional", "fixed")
ANGLE_NORMS = {"paper": 0.0, "180": 180.0}  # degrees; 0: the paper's 360 - 180/N


@numba.njit(cache=True)
def breaking_corners(px, py, offsets, contact_start, cx, cy, draws, fraction, angle_norm=0.0):
    """Which corners of the rings break, and their leg lengths.

    Rings (body frame, CCW) ``k`` have contact points
    ``cx/cy[contact_start[k]:contact_start[k+1]]`` (same frame) and one
    uniform random number per vertex in ``draws``; an eligible corner of
    angle α (degrees) breaks when its draw is below ``1 − α / A_norm``, with
    ``A_norm = angle_norm`` (degrees) if positive, else ``360 − 180 / N``.
    Returns ``broken`` (bool per vertex) and ``leg`` (m per vertex,
    ``fraction · min(l1, l2)``, the config's ``leg_fraction``).
    """
    broken = np.zeros(px.shape[0], dtype=np.bool_)
    leg = np.zeros(px.shape[0])
    for k in range(offsets.shape[0] - 1):
        s = offsets[k]
        n = offsets[k + 1] - s
        a_norm = angle_norm if angle_norm > 0.0 else 360.0 - 180.0 / n
        for v in range(n):
            b = s + v
            a = s + (v - 1) % n
            c = s + (v + 1) % n
            ax = px[a] - px[b]
            ay = py[a] - py[b]
            qx = px[c] - px[b]
            qy = py[c] - py[b]
            # Interior angle of a CCW ring at b: from edge b->c counter-clockwise to edge b->a.
            alpha = math.degrees(math.atan2(qx * ay - qy * ax, qx * ax + qy * ay))
            if alpha <= 0.0 or alpha >= 180.0:
                continue
            ell = min(math.sqrt(ax * ax + ay * ay), math.sqrt(qx * qx + qy * qy))
            near = False
            for t in range(contact_start[k], contact_start[k + 1]):
                if (cx[t] - px[b]) ** 2 + (cy[t] - py[b]) ** 2 <= ell * ell:
                    near = True
                    break
            if near and draws[b] < 1.0 - alpha / a_norm:
                broken[b] = True
                leg[b] = fraction * ell
    return broken, leg


@numba.njit(cache=True)
def cut_corners(px, py, offsets, broken, leg):
    """Remainder rings (one per ring) and the triangles cut at ``broken`` corners.

    Returns ``rx, ry, roffsets`` (each broken corner replaced by its two base
    points, CCW), ``tx, ty`` (3 vertices per triangle: base point on the
    incoming edge, corner, base point on the outgoing edge; CCW) and
    ``tri_ring`` (the ring each triangle came from).
    """
    nring = offsets.shape[0] - 1
    nb = 0
    for b in range(px.shape[0]):
        if broken[b]:
            nb += 1
    rx = np.empty(px.shape[0] + nb)
    ry = np.empty(px.shape[0] + nb)
    roff = np.zeros(nring + 1, dtype=np.int64)
    tx = np.empty(3 * nb)
    ty = np.empty(3 * nb)
    tri_ring = np.empty(nb, dtype=np.int64)
    w = 0
    t = 0
    for k in range(nring):
        s = offsets[k]
        n = offsets[k + 1] - s
        for v in range(n):
            b = s + v
            if not broken[b]:
                rx[w] = px[b]
                ry[w] = py[b]
                w += 1
                continue
            a = s + (v - 1) % n
            c = s + (v + 1) % n
            la = math.sqrt((px[a] - px[b]) ** 2 + (py[a] - py[b]) ** 2)
            lc = math.sqrt((px[c] - px[b]) ** 2 + (py[c] - py[b]) ** 2)
            p1x = px[b] + leg[b] * (px[a] - px[b]) / la
            p1y = py[b] + leg[b] * (py[a] - py[b]) / la
            p2x = px[b] + leg[b] * (px[c] - px[b]) / lc
            p2y = py[b] + leg[b] * (py[c] - py[b]) / lc
            rx[w] = p1x
            ry[w] = p1y
            rx[w + 1] = p2x
            ry[w + 1] = p2y
            w += 2
            tx[3 * t] = p1x
            ty[3 * t] = p1y
            tx[3 * t + 1] = px[b]
            ty[3 * t + 1] = py[b]
            tx[3 * t + 2] = p2x
            ty[3 * t + 2] = p2y
            tri_ring[t] = k
            t += 1
        roff[k + 1] = w
    return rx, ry, roff, tx, ty, tri_ring


class CornerGrinding(Plugin):
    """Sharp corners of floes in contact break off as new floes (paper 4.1.3)."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "calls", "count", "examined", "last_call_mass", "mass_moved")

    needs = (Need(Contacts, before=True, every_step=True, why="it grinds the corners in this step's contacts"),)

    def need_remedy(self, product):
        return f"turn collision on (collision=default) before it in pipeline, or set {self.key}=none"

    @dataclass
    class Params:
        leg_fraction: float = param(0.2, "1, legs of the broken isosceles triangle, as a fraction of "
                                    "l = min(l1, l2) (paper: 1/5)")
        examine_scale: float = param(1.0, "1, used by examine: proportional")
        min_area: float = param(0.0, "m²; smaller floes are not examined (fragments are born inside overlaps "
                                "and would break again and again)", follows="small_floes.min_area")
        examine: str = param("proportional", "proportional: P(a floe in contact is examined) = min(1, examine_scale "
                             "* overlap / area) | fixed: P = examine_probability (SubZero's MATLAB winter case)")
        examine_probability: float = param(0.7, "1, used by examine: fixed (MATLAB winter: 0.7)")
        always_above_overlap: Optional[float] = param(None, "1: a floe with overlap area / floe area above this "
                                                      "is always examined (MATLAB: 0.15)")
        break_angle_norm: str = param("paper", "an eligible corner of angle alpha breaks with P = 1 - alpha/A_norm; "
                                      "paper: A_norm = 360 - 180/N degrees (N vertices); \"180\": A_norm = 180 "
                                      "degrees (MATLAB code)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if not 0 < params.leg_fraction < 0.5:
            raise ConfigError(f"leg_fraction: must be in (0, 0.5) so two legs never meet on an edge, "
                              f"got {params.leg_fraction}")
        if not params.examine_scale > 0:
            raise ConfigError(f"examine_scale: must be positive, got {params.examine_scale}")
        if not params.min_area >= 0:
            raise ConfigError(f"min_area: must be >= 0 m², got {params.min_area}")
        if params.examine not in EXAMINE:
            raise ConfigError(f"examine: must be one of {EXAMINE}, got {params.examine!r}")
        if not 0 <= params.examine_probability <= 1:
            raise ConfigError(f"examine_probability: a probability in [0, 1], got {params.examine_probability}")
        if params.always_above_overlap is not None and not params.always_above_overlap >= 0:
            raise ConfigError(f"always_above_overlap: must be >= 0 or null, got {params.always_above_overlap}")
        if params.break_angle_norm not in ANGLE_NORMS:
            raise ConfigError(f"break_angle_norm: must be one of {tuple(ANGLE_NORMS)}, got {params.break_angle_norm!r}")
        self._snapshot = None
        self.count = 0  # corners broken off = fragments created
        self.examined = 0  # floe examinations
        self.mass_moved = 0.0  # kg, cumulative
        self.last_call_mass = 0.0  # kg moved by the latest call
        self.calls = 0

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.contacts = simulation.products.get(self, Contacts)
        self.rng = simulation.rng_for(self.key)

    # ----------------------------------------------------------- contacts
    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        """Copy this step's contacts (adds no force): ids, shape keys, body-frame contact points."""
        contacts = self.contacts
        self._snapshot = None
        if not contacts.any:
            return
        reg = contacts.regions
        p = reg.pair
        i, j = contacts.pair_i[p], contacts.pair_j[p]
        # Region coordinates are those of floe i; floe j's copy there is shifted by (shift_x, shift_y).
        on_j = j < state.n
        rows = np.concatenate((i, j[on_j]))
        px = np.concatenate((reg.cx, reg.cx[on_j] - contacts.shift_x[p][on_j]))
        py = np.concatenate((reg.cy, reg.cy[on_j] - contacts.shift_y[p][on_j]))
        area = np.concatenate((reg.area, reg.area[on_j]))
        dx, dy = px - state.x[rows], py - state.y[rows]
        ca, sa = np.cos(state.alpha[rows]), np.sin(state.alpha[rows])
        self._snapshot = {"id": state.id[rows], "shape_key": state.shape_key[rows],
                          "bx": ca * dx + sa * dy, "by": -sa * dx + ca * dy, "area": area}

    def _current_contacts(self, state):
        """Rows (now) of the snapshot's floes, skipping floes gone or reshaped since."""
        snap = self._snapshot
        order = np.argsort(state.id)
        pos = np.minimum(np.searchsorted(state.id[order], snap["id"]), state.n - 1)
        rows = order[pos]
        ok = (state.id[rows] == snap["id"]) & (state.shape_key[rows] == snap["shape_key"])
        return rows[ok], snap["bx"][ok], snap["by"][ok], snap["area"][ok]

    # ------------------------------------------------------------ process
    @floesim.hookimpl
    def floesim_process(self, state, clock):
        self.calls += 1
        self.last_call_mass = 0.0
        if self._snapshot is None or state.n == 0:
            return
        rows, bx, by, area = self._current_contacts(state)
        self._snapshot = None
        floes, inverse = np.unique(rows, return_inverse=True)
        overlap = np.bincount(inverse, weights=area, minlength=floes.size)
        p_examine = self.examine_probabilities(overlap / state.area[floes])
        p_examine[state.area[floes] < self.params.min_area] = 0.0
        examined = self.rng.random(floes.size) < p_examine
        self.examined += int(examined.sum())
        if not examined.any():
            return
        pick = examined[inverse]
        order = np.argsort(inverse[pick], kind="stable")
        which = np.flatnonzero(examined)
        contact_start = offsets_from_counts(np.bincount(inverse[pick], minlength=floes.size)[which])
        self.grind(state, floes[which], contact_start, bx[pick][order], by[pick][order], clock.time)

    def examine_probabilities(self, overlap_ratio):
        """P(examined) of floes in contact with overlap area / floe area ``overlap_ratio`` (1)."""
        p = self.params
        if p.examine == "fixed":
            chance = np.full(overlap_ratio.shape, p.examine_probability)
        else:
            chance = np.minimum(1.0, p.examine_scale * overlap_ratio)
        if p.always_above_overlap is not None:
            chance[overlap_ratio > p.always_above_overlap] = 1.0
        return chance

    def grind(self, state, rows, contact_start, cx, cy, time):
        """Break corners of floes ``rows`` given their contact points (body frame, CSR by row).

        Returns the ids of the fragments created.
        """
        idx, off = take_slices(state.offsets, rows)
        px, py = state.vx[idx], state.vy[idx]
        draws = self.rng.random(px.size)
        broken, leg = breaking_corners(px, py, off, contact_start, cx, cy, draws, self.params.leg_fraction,
                                       ANGLE_NORMS[self.params.break_angle_norm])
        if not broken.any():
            return np.zeros(0, dtype=np.int64)
        rx, ry, roff, tx, ty, tri_ring = cut_corners(px, py, off, broken, leg)
        hit = np.bincount(tri_ring, minlength=rows.size) > 0
        counts = np.diff(roff)
        ring_of = np.repeat(np.arange(rows.size), counts)
        remainder = shapely.polygons(shapely.linearrings(np.column_stack((rx, ry)), indices=ring_of))
        good = hit & shapely.is_valid(remainder)
        tri_good = good[tri_ring]
        if not tri_good.any():
            return np.zeros(0, dtype=np.int64)
        keep_ring = np.flatnonzero(good)
        ridx, roff2 = take_slices(roff, keep_ring)
        prow = rows[keep_ring]
        wx, wy = np.empty(ridx.size), np.empty(ridx.size)
        to_world(rx[ridx], ry[ridx], roff2, state.x[prow], state.y[prow], state.alpha[prow], wx, wy)
        remainders = shapely.polygons(shapely.linearrings(np.column_stack((wx, wy)),
                                                          indices=np.repeat(np.arange(prow.size), np.diff(roff2))))
        # Fragments: world frame, velocity of the parent's rigid motion at their centroids.
        trow = rows[tri_ring[tri_good]]
        tvx = tx.reshape(-1, 3)[tri_good].ravel()
        tvy = ty.reshape(-1, 3)[tri_good].ravel()
        toff = offsets_from_counts(np.full(trow.size, 3))
        fx, fy = np.empty(tvx.size), np.empty(tvy.size)
        to_world(tvx, tvy, toff, state.x[trow], state.y[trow], state.alpha[trow], fx, fy)
        _, tcx, tcy, _ = polygon_properties(fx, fy, toff)
        X, Y, U, V, W = state.x[trow], state.y[trow], state.u[trow], state.v[trow], state.omega[trow]
        pieces = shapely.polygons(np.stack((fx.reshape(-1, 3), fy.reshape(-1, 3)), axis=-1))
        ids = state.add(list(pieces), state.h[trow], u=U - W * (tcy - Y), v=V + W * (tcx - X), omega=W,
                        alpha=state.alpha[trow], time=time, parents=[[int(i)] for i in state.id[trow]],
                        process=self.key)
        state.reshape(prow, list(remainders), motion="rigid")
        moved = float(state.mass[state.n - ids.size:].sum())
        self.count += int(ids.size)
        self.mass_moved += moved
        self.last_call_mass += moved
        return ids

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_mass": (self.mass_moved, {"units": "kg", "long_name": "mass of corners broken off (cumulative)"}),
            f"{k}_last_call_mass": (self.last_call_mass, {
                "units": "kg", "long_name": "mass of corners broken off by the latest call (not cumulative)"}),
            f"{k}_count": (float(self.count), {"units": "1", "long_name": "corners broken off (fragments created)"}),
            f"{k}_examined": (float(self.examined), {"units": "1", "long_name": "floe examinations"}),
            f"{k}_calls": (float(self.calls), {"units": "1", "long_name": "corner grinding calls"}),
        }
