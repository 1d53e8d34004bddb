"""Per-floe shape data for contacts, rebuilt only for floes whose shape changed.

Contact detection needs, every step, three things that depend only on the
floes' body-frame polygons: which polygons are convex, the convex
decomposition of the concave ones (for degenerate concave pairs in
:func:`floesim.geometry.overlap.overlap_regions`), and the broad-phase grid cell size
(from the bounding radii).  :class:`ShapeCache` keeps them keyed on
``FloeState.shape_key``: on a step where no floe was added, removed or
reshaped the keys are unchanged and nothing is recomputed; otherwise only the
floes with new keys are decomposed and the others' pieces are reused (moved
to their new vertex positions in the flat layout).

Pieces are vertex *indices* computed from body-frame vertices, so they hold
for the world-frame vertices of the same floe at any position and rotation
(the overlap kernel clips the world-frame pieces every step).
"""

from __future__ import annotations

import numba
import numpy as np

from floesim.geometry.broad_phase import choose_cell_size
from floesim.geometry.convex_pieces import Decomposition, decompose_kernel, polygon_is_convex


class ShapeCache:
    """Convexity, convex pieces and broad-phase cell size of the floes, by shape key.

    Call :meth:`update` with the state's body-frame arrays each step (array
    arguments only); read :attr:`is_convex`, :attr:`decomposition`,
    :attr:`cell_size` after it.  ``rebuilt`` counts the floes decomposed so
    far (a test hook: unchanged floes are never rebuilt).
    """

    def __init__(self):
        self.keys = None
        self.offsets = None
        self.is_convex = None
        self.decomposition = None
        self.cell_size = None
        self.rebuilt = 0

    def update(self, vx, vy, offsets, shape_key, rmax) -> None:
        """Bring the cache to the floes described by the arguments (body frame, m)."""
        if (self.keys is not None and self.keys.shape == shape_key.shape and np.array_equal(self.keys, shape_key)
                and np.array_equal(self.offsets, offsets)):
            return
        n = shape_key.shape[0]
        src = np.full(n, -1, dtype=np.int64)
        if self.keys is not None and self.keys.size and n:
            order = np.argsort(self.keys, kind="stable")
            sorted_keys = self.keys[order]
            pos = np.minimum(np.searchsorted(sorted_keys, shape_key), sorted_keys.size - 1)
            hit = sorted_keys[pos] == shape_key
            old = order[pos[hit]]
            # A key is only reused if the vertex count still matches (defensive: keys are per polygon).
            same = np.diff(self.offsets)[old] == np.diff(offsets)[hit]
            src[np.flatnonzero(hit)[same]] = old[same]
        fresh = src < 0
        convex = np.empty(n, dtype=np.bool_)
        if self.is_convex is not None:
            convex[~fresh] = self.is_convex[src[~fresh]]
        if fresh.any():
            convex[fresh] = polygon_is_convex(vx, vy, offsets)[fresh]
        new = Decomposition(*decompose_kernel(vx, vy, offsets, convex, fresh))
        old = self.decomposition if self.decomposition is not None else Decomposition(
            np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int8))
        old_offsets = self.offsets if self.offsets is not None else np.zeros(1, np.int64)
        self.decomposition = Decomposition(*_merge_pieces(src, old_offsets, *old, offsets, *new))
        self.rebuilt += int(fresh.sum())
        self.keys = shape_key.copy()
        self.offsets = offsets.copy()
        self.is_convex = convex
        self.cell_size = choose_cell_size(rmax)


@numba.njit(cache=True)
def _merge_pieces(src, old_offsets, old_poff, old_voff, old_vidx, old_vbnd, offsets, poff, voff, vidx, vbnd):
    """Pieces of every floe k: those of old floe ``src[k]`` (indices moved to the new layout) or,
    where ``src[k] < 0``, the freshly computed ones.  Two passes: sizes, then fill."""
    n = src.shape[0]
    out_poff = np.zeros(n + 1, np.int64)
    n_pieces = 0
    n_entries = 0
    for k in range(n):
        o = src[k]
        if o >= 0:
            n_pieces += old_poff[o + 1] - old_poff[o]
            n_entries += old_voff[old_poff[o + 1]] - old_voff[old_poff[o]]
        else:
            n_pieces += poff[k + 1] - poff[k]
            n_entries += voff[poff[k + 1]] - voff[poff[k]]
        out_poff[k + 1] = n_pieces
    out_voff = np.zeros(n_pieces + 1, np.int64)
    out_vidx = np.empty(n_entries, np.int64)
    out_vbnd = np.empty(n_entries, np.int8)
    q = 0
    t = 0
    for k in range(n):
        o = src[k]
        if o >= 0:
            _copy_pieces(old_poff[o], old_poff[o + 1], offsets[k] - old_offsets[o], old_voff, old_vidx, old_vbnd,
                         out_voff, out_vidx, out_vbnd, q, t)
            q += old_poff[o + 1] - old_poff[o]
        else:
            _copy_pieces(poff[k], poff[k + 1], 0, voff, vidx, vbnd, out_voff, out_vidx, out_vbnd, q, t)
            q += poff[k + 1] - poff[k]
        t = out_voff[q]
    return out_poff, out_voff, out_vidx, out_vbnd


@numba.njit(cache=True)
def _copy_pieces(a, b, shift, voff, vidx, vbnd, out_voff, out_vidx, out_vbnd, q, t):
    """Pieces ``a:b`` to output piece ``q`` / entry ``t`` on, vertex indices moved by ``shift``."""
    for piece in range(a, b):
        for e in range(voff[piece], voff[piece + 1]):
            out_vidx[t] = vidx[e] + shift
            out_vbnd[t] = vbnd[e]
            t += 1
        q += 1
        out_voff[q] = t
