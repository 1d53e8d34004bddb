"""Overlapping floe pairs for the interval processes that act on contacts (welding, ridging).

Two sources, one result ``(i, j, shift_x, shift_y, overlap_area)``:

* **The contacts product** (:class:`~floesim.engine.products.Contacts`, handed over
  by the engine for the need :data:`CONTACTS_THIS_STEP`;
  :func:`capture_contacts`, :func:`contact_pairs`), when
  the contact process runs every step before the process in the pipeline.  Collision
  computes every overlap region in the force phase of each step, before
  integration; the process runs in the process phase of the same step, after
  the integrator moved the floes by one step and boundaries wrapped them.
  "Current" then means: the pairs, and their overlap areas, *at this step's
  force phase* (the contacts whose forces this step applied).  Pairs that
  begin to overlap during the step's integration are seen at the next call.
  The process copies the contacts during the force phase (as floe ids, shape
  keys and centroids) and maps them to rows in the process phase, skipping
  floes removed or reshaped since (fracture, corner grinding, open sides
  between the two phases) and correcting periodic shifts for floes wrapped in
  between.  Geometric operations (union, difference) always act on the
  polygons *now*; :func:`overlap_areas_now` gives their exact overlap for the
  few pairs a process acts on.
* **Its own search** (:func:`overlapping_pairs`: broad phase + overlap kernel
  on the polygons now), when collision is off, runs less often, comes later in
  the pipeline, or the process is called outside a step (tests, scripts).
"""

from __future__ import annotations

import numba
import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import Contacts, Need
from floesim.geometry.broad_phase import candidate_pairs
from floesim.geometry.overlap import overlap_regions, polygon_is_convex

from .shapes import world_rings

# The contacts of this step's force phase, if the contact process makes them before the
# caller on every step; otherwise the caller searches by itself.
CONTACTS_THIS_STEP = Need(Contacts, before=True, every_step=True, optional=True)

_EMPTY_INT = np.zeros(0, dtype=np.int64)


def _empty():
    return _EMPTY_INT, _EMPTY_INT, np.zeros(0), np.zeros(0), np.zeros(0)


def overlapping_pairs(state, domain):
    """Floe pairs that overlap now: ``(i, j, shift_x, shift_y, overlap_area)``.

    ``i < j``; floe ``j`` translated by ``(shift_x, shift_y)`` (m; periodic
    images, else 0) is the copy that overlaps ``i``; ``overlap_area`` (m²) is the
    total over all overlap regions of the pair.
    """
    if state.n < 2:
        return _empty()
    px, py = state.world_vertices()
    pi, pj, sx, sy = candidate_pairs(state.x, state.y, state.rmax, domain=(domain.x0, domain.x1, domain.y0, domain.y1),
                                     periodic_x=domain.periodic_x, periodic_y=domain.periodic_y)
    if pi.size == 0:
        return _empty()
    convex = polygon_is_convex(state.vx, state.vy, state.offsets)
    regions = overlap_regions(px, py, state.offsets, pi, pj, sx, sy, is_convex=convex)
    area = np.bincount(regions.pair, weights=regions.area, minlength=pi.size)
    keep = area > 0
    return pi[keep], pj[keep], sx[keep], sy[keep], area[keep]


def overlap_areas_now(state, pi, pj, sx, sy):
    """Exact overlap area (m²) of floe ``pi`` with floe ``pj`` shifted by ``(sx, sy)``, now
    (the overlap kernel on the polygons of these floes only)."""
    if pi.size == 0:
        return np.zeros(0)
    floes, index = np.unique(np.concatenate((pi, pj)), return_inverse=True)
    px, py, offsets = world_rings(state, floes)
    regions = overlap_regions(px, py, offsets, index[:pi.size], index[pi.size:], sx, sy)
    return np.bincount(regions.pair, weights=regions.area, minlength=pi.size)


class PairProcess(Plugin):
    """Base of the processes that act on pairs of touching floes (welding, ridging).

    Call :meth:`link_contacts` from ``floesim_initialize``; the force-phase hook
    copies the contacts on due steps, and :meth:`take_pairs` in
    ``floesim_process`` returns this step's pairs (see :func:`contact_pairs`).
    """

    saved = ("rng",)  # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize

    needs = (CONTACTS_THIS_STEP,)

    def link_contacts(self, simulation) -> None:
        """Domain, own random stream, and the contacts handed over (or None: own search)."""
        self.domain = simulation.domain
        self.rng = simulation.rng_for(self.key)
        self._contacts = None
        self._source = simulation.products.get(self, Contacts)

    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        """Copy this step's contacts (adds no force)."""
        self._contacts = capture_contacts(self._source, state)

    def take_pairs(self, state):
        """``(i, j, shift_x, shift_y, overlap_area), from_collision`` of this step (once)."""
        pairs = contact_pairs(self._contacts, state, self.domain)
        self._contacts = None
        return pairs


def capture_contacts(contacts, state):
    """In a consumer's ``floesim_add_forces`` (its due steps, after the contact process's):
    the floe–floe contacts of :class:`~floesim.engine.products.Contacts` ``contacts`` as floe ids,
    shape keys, centroids, shifts and overlap areas; ``None`` when there is no such product."""
    if contacts is None:
        return None
    if not contacts.any:
        return {"id_i": _EMPTY_INT}
    reg = contacts.regions
    pi, pj = contacts.pair_i, contacts.pair_j
    area = np.bincount(reg.pair, weights=reg.area, minlength=pi.size)
    keep = (pj < state.n) & (area > 0)  # floe–floe pairs (obstacles are numbered from n)
    i, j = pi[keep], pj[keep]
    return {"id_i": state.id[i], "id_j": state.id[j], "key_i": state.shape_key[i], "key_j": state.shape_key[j],
            "x_i": state.x[i], "y_i": state.y[i], "x_j": state.x[j], "y_j": state.y[j],
            "shift_x": contacts.shift_x[keep], "shift_y": contacts.shift_y[keep], "area": area[keep]}


def contact_pairs(snapshot, state, domain):
    """``(i, j, shift_x, shift_y, overlap_area), from_collision`` for the rows now.

    ``snapshot`` from :func:`capture_contacts` this step, or ``None``: then the
    process's own search (:func:`overlapping_pairs`).  From a snapshot, pairs
    with a floe removed or reshaped since are skipped, and the shifts are
    corrected for floes a periodic side wrapped since; ``overlap_area`` is that
    of the force phase.
    """
    if snapshot is None:
        return overlapping_pairs(state, domain), False
    if snapshot["id_i"].size == 0 or state.n < 2:
        return _empty(), True
    order = np.argsort(state.id)
    sorted_ids = state.id[order]

    def rows_of(ids, keys):
        rows = order[np.minimum(np.searchsorted(sorted_ids, ids), state.n - 1)]
        return rows, (state.id[rows] == ids) & (state.shape_key[rows] == keys)

    i, ok_i = rows_of(snapshot["id_i"], snapshot["key_i"])
    j, ok_j = rows_of(snapshot["id_j"], snapshot["key_j"])
    ok = ok_i & ok_j
    i, j = i[ok], j[ok]
    sx, sy = snapshot["shift_x"][ok], snapshot["shift_y"][ok]
    # A floe wrapped by a periodic side since the force phase jumped by a whole period.
    if domain.periodic_x:
        period = domain.x1 - domain.x0
        sx = sx + period * (np.round((state.x[i] - snapshot["x_i"][ok]) / period)
                            - np.round((state.x[j] - snapshot["x_j"][ok]) / period))
    if domain.periodic_y:
        period = domain.y1 - domain.y0
        sy = sy + period * (np.round((state.y[i] - snapshot["y_i"][ok]) / period)
                            - np.round((state.y[j] - snapshot["y_j"][ok]) / period))
    return (i, j, sx, sy, snapshot["area"][ok]), True


@numba.njit(cache=True)
def greedy_matching(order, pair_i, pair_j, n_floes):
    """Pairs taken in ``order`` (indices), skipping any pair with a floe already taken:
    each floe in at most one pair.  Returns a bool mask over the pairs."""
    used = np.zeros(n_floes, dtype=np.bool_)
    take = np.zeros(pair_i.shape[0], dtype=np.bool_)
    for k in order:
        a = pair_i[k]
        b = pair_j[k]
        if not used[a] and not used[b]:
            used[a] = True
            used[b] = True
            take[k] = True
    return take
