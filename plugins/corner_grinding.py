"""Corner grinding (paper 4.1.3): sharp corners in contact break off.

Per call (``every`` steps; paper 10):

1. Contacts are the collision plugin's overlap regions of this step (floe–floe
   and floe–wall/coast), taken right after the contact forces; a region's
   contact point is its centroid, carried with the floe through the
   integration step (held in the floe's body frame).
2. A floe in contact is examined with probability ``overlap area / floe
   area`` (summed over its regions; certain if the ratio exceeds 1).
3. A convex corner of an examined floe (interior angle ``α`` < 180°, ``N``
   vertices) with a contact point within ``l = min(l1, l2)`` of it (``l1,
   l2`` its two edges) breaks with probability ``1 − α / A_norm``,
   ``A_norm = 360° − 180° / N``.  Reflex corners do not break.
4. The broken piece is the isosceles triangle with apex angle ``α`` at the
   corner and legs ``leg_fraction * l`` (paper: ``l / 5``) along its two
   edges; all broken corners of a floe are cut at once (the legs take at most
   2/5 of an edge, so cuts never meet).

The fragment becomes a floe (parent's thickness, angle, lineage
``corner_grinding``) moving with the rigid parent, ``U_k = U + ω ẑ × (c_k −
X)``, ``ω_k = ω``; the remainder keeps moving rigidly
(:meth:`FloeState.reshape` ``motion="rigid"``).  Fragment and remainder tile
the parent, so mass, momentum and angular momentum are exact.  A fragment
below the minimum floe area is dissolved by ``small_floes`` later in the step
(never silently deleted).

``/summary``: ``corner_grinding_count`` (corners broken),
``corner_grinding_mass`` (kg moved into fragments), ``corner_grinding_examined``
(floes examined), cumulative.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

import floesim
from floesim.errors import ConfigError
from floesim.plugin import Plugin
from floesim.ragged import gather_index, offsets_from_counts, take_slices


# Each grinding plugin's collision plugin, kept outside the plugin's __dict__: a checkpoint
# pickles plugin dicts, and a restored run must read its own collision plugin, not a copy.
_COLLISION = weakref.WeakKeyDictionary()


def break_probability(alpha_degrees, n_vertices):
    """``1 − α / A_norm`` with ``A_norm = 360 − 180 / N`` (paper 4.1.3)."""
    return 1.0 - np.asarray(alpha_degrees) / (360.0 - 180.0 / np.asarray(n_vertices))


class CornerGrinding(Plugin):
    """Break sharp corners near contacts off floes into rigidly moving fragments."""

    @dataclass
    class Params:
        leg_fraction: float = 0.2  # legs of the broken triangle, fraction of min(l1, l2)

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        if not 0 < params.leg_fraction <= 0.4:
            raise ConfigError(f"leg_fraction: must be in (0, 0.4] (two cuts must not meet on an edge), "
                              f"got {params.leg_fraction}")
        self.count = 0
        self.mass_moved = 0.0
        self.examined = 0
        self._contacts = None

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        collision = next((p for p in simulation.plugins if hasattr(p, "contacts")), None)
        if collision is None:
            raise ConfigError(f"{self.key}: corner grinding needs the contacts of a collision process")
        _COLLISION[self] = collision
        self.rng = simulation.rng_for(self.key)

    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        """Keep this step's contact points in each floe's body frame (collision ran just before)."""
        contacts = _COLLISION[self].contacts
        if not contacts or contacts["regions"].n_regions == 0:
            self._contacts = None
            return
        reg = contacts["regions"]
        i = contacts["pair_i"][reg.pair]
        j = contacts["pair_j"][reg.pair]
        sx, sy = contacts["shift_x"][reg.pair], contacts["shift_y"][reg.pair]
        floe_j = j < state.n
        rows = np.concatenate((i, j[floe_j]))
        px = np.concatenate((reg.cx, (reg.cx - sx)[floe_j]))
        py = np.concatenate((reg.cy, (reg.cy - sy)[floe_j]))
        area = np.concatenate((reg.area, reg.area[floe_j]))
        c, s = np.cos(state.alpha[rows]), np.sin(state.alpha[rows])
        dx, dy = px - state.x[rows], py - state.y[rows]
        self._contacts = (state.id[rows].copy(), c * dx + s * dy, -s * dx + c * dy, area)

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        if self._contacts is None or state.n == 0:
            return
        ids, bx, by, area = self._contacts
        self._contacts = None
        alive = np.isin(ids, state.id)  # floes fractured earlier in this step have gone
        if not alive.any():
            return
        rows = state.row_of(ids[alive])
        bx, by, area = bx[alive], by[alive], area[alive]
        c, s = np.cos(state.alpha[rows]), np.sin(state.alpha[rows])
        wx, wy = state.x[rows] + c * bx - s * by, state.y[rows] + s * bx + c * by
        overlap = np.bincount(rows, weights=area, minlength=state.n)
        touched = np.flatnonzero(overlap > 0)
        examine = touched[self.rng.random(touched.size) < overlap[touched] / state.area[touched]]
        self.examined += examine.size
        if examine.size:
            pick = np.isin(rows, examine)
            self.grind(state, examine, rows[pick], wx[pick], wy[pick], self.rng, clock.time)

    def grind(self, state, floes, contact_row, contact_x, contact_y, rng, time=0.0):
        """Break corners of floes ``floes`` near the contact points (world, m) of rows ``contact_row``.

        Returns the ids of the fragments made.
        """
        floes = np.asarray(floes, dtype=np.int64)
        px, py = state.world_vertices()
        vidx, voff = take_slices(state.offsets, floes)
        counts = np.diff(voff)
        owner = np.repeat(np.arange(floes.size), counts)  # examined-floe index of each corner
        local = np.arange(vidx.size) - voff[owner]
        prev = voff[owner] + (local - 1) % counts[owner]
        nxt = voff[owner] + (local + 1) % counts[owner]
        vx, vy = px[vidx], py[vidx]
        ax, ay = vx[prev] - vx, vy[prev] - vy
        bx, by = vx[nxt] - vx, vy[nxt] - vy
        l1, l2 = np.hypot(ax, ay), np.hypot(bx, by)
        turn = bx * ay - by * ax  # > 0: convex corner of a counter-clockwise ring
        alpha = np.degrees(np.arctan2(np.abs(turn), ax * bx + ay * by))
        length = np.minimum(l1, l2)
        # Corner–contact pairs of the same floe: is a contact within l of the corner?
        slot = np.full(state.n, -1)
        slot[floes] = np.arange(floes.size)
        cslot = slot[contact_row]
        order = np.argsort(cslot, kind="stable")
        cslot, cx, cy = cslot[order], np.asarray(contact_x)[order], np.asarray(contact_y)[order]
        c_count = np.bincount(cslot, minlength=floes.size)
        c_off = offsets_from_counts(c_count)
        per_corner = c_count[owner]
        corner = np.repeat(np.arange(vidx.size), per_corner)
        contact = gather_index(c_off[owner], per_corner)
        near = np.hypot(cx[contact] - vx[corner], cy[contact] - vy[corner]) <= length[corner]
        has_contact = np.zeros(vidx.size, dtype=bool)
        has_contact[corner[near]] = True
        candidate = has_contact & (turn > 0) & (alpha < 180.0)
        chance = break_probability(alpha, counts[owner])
        broken = candidate & (rng.random(vidx.size) < chance)
        if not broken.any():
            return np.zeros(0, dtype=np.int64)
        leg = self.params.leg_fraction * length
        cut_ax, cut_ay = vx + ax * (leg / l1), vy + ay * (leg / l1)
        cut_bx, cut_by = vx + bx * (leg / l2), vy + by * (leg / l2)
        # Remainders: each broken corner replaced by its two cut points.
        emit = np.where(broken, 2, 1)
        first = offsets_from_counts(emit)[:-1]
        total = int(emit.sum())
        rx, ry = np.empty(total), np.empty(total)
        rx[first], ry[first] = np.where(broken, cut_ax, vx), np.where(broken, cut_ay, vy)
        second = first[broken] + 1
        rx[second], ry[second] = cut_bx[broken], cut_by[broken]
        r_off = offsets_from_counts(np.bincount(owner, weights=emit, minlength=floes.size).astype(np.int64))
        import shapely

        changed = np.flatnonzero(np.bincount(owner, weights=broken, minlength=floes.size) > 0)
        rings = shapely.linearrings(np.column_stack((rx, ry)), indices=np.repeat(np.arange(floes.size),
                                                                                 np.diff(r_off)))
        remainders = shapely.polygons(rings)
        k = np.flatnonzero(broken)
        tri = np.stack([np.column_stack((cut_ax[k], cut_ay[k])), np.column_stack((vx[k], vy[k])),
                        np.column_stack((cut_bx[k], cut_by[k]))], axis=1)
        tri_owner = owner[k]
        tri_area = 0.5 * leg[k] ** 2 * np.sin(np.radians(alpha[k]))
        # A remainder that is not a valid polygon (a concave floe folding into the cut) keeps its corners.
        parent_area = state.area[floes]
        cut_area = np.bincount(tri_owner, weights=tri_area, minlength=floes.size)
        ok = shapely.is_valid(remainders) & (np.abs(shapely.area(remainders) + cut_area - parent_area)
                                             <= 1e-9 * parent_area)
        changed = changed[ok[changed]]
        tri_keep = ok[tri_owner]
        if not changed.size:
            return np.zeros(0, dtype=np.int64)
        tri, tri_owner = tri[tri_keep], tri_owner[tri_keep]
        parents = floes[tri_owner]
        X, Y = state.x[parents], state.y[parents]
        U, V, W = state.u[parents], state.v[parents], state.omega[parents]
        first_new = state.n
        ids = state.add(list(tri), state.h[parents], alpha=state.alpha[parents], time=time,
                        parents=state.id[parents][:, None].tolist(), process=self.key)
        new = np.arange(first_new, state.n)
        state.u[new] = U - W * (state.y[new] - Y)
        state.v[new] = V + W * (state.x[new] - X)
        state.omega[new] = W
        state.reshape(floes[changed], list(remainders[changed]), motion="rigid")
        self.count += ids.size
        self.mass_moved += float(state.mass[new].sum())
        return ids

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_count": (self.count, {"units": "1", "long_name": "corners broken off (cumulative)"}),
            f"{k}_mass": (self.mass_moved, {"units": "kg", "long_name": "mass moved into corner fragments "
                                                                       "(cumulative)"}),
            f"{k}_examined": (self.examined, {"units": "1", "long_name": "floe examinations (cumulative)"}),
        }
