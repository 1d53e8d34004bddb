"""A row order for the floes that follows space (``run.sort_every``).

Every per-pair kernel (narrow phase, contact forces, their accumulation onto
floes) reads the two floes of a pair by row.  With floes in creation order,
neighbours in space sit anywhere in memory and on large scenes most of those
reads miss the cache; with rows in Z-order (Morton order) of their centroids,
neighbours are mostly near in memory too.  Floes drift, so the order is
renewed every ``run.sort_every`` steps.

Sorting changes nothing but the rows: ids, shapes and every field move with
their floe.  Sums over a floe's contacts are taken in another order, so a
sorted run differs from an unsorted one at round-off, and processes that draw
random numbers row by row draw them for other floes (the same statistics).
Results stay identical for any thread count.
"""

from __future__ import annotations

import numpy as np

_BITS = 16  # bits per axis of the Z-order key: 65 536 cells across the floes' extent


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Bits ``b`` of ``v`` (uint64, < 2**16) moved to bits ``2 b``."""
    v = v & np.uint64(0xFFFF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x00FF00FF)
    v = (v | (v << np.uint64(4))) & np.uint64(0x0F0F0F0F)
    v = (v | (v << np.uint64(2))) & np.uint64(0x33333333)
    v = (v | (v << np.uint64(1))) & np.uint64(0x55555555)
    return v


def morton_order(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows in Z-order of the points ``(x, y)`` (m), on a 2**16 × 2**16 grid over their bounding box;
    ties keep their row order."""
    if x.shape[0] < 2:
        return np.arange(x.shape[0], dtype=np.int64)
    cells = (1 << _BITS) - 1
    keys = []
    for c in (x, y):
        lo, hi = float(c.min()), float(c.max())
        scale = cells / (hi - lo) if hi > lo else 0.0
        keys.append(_spread_bits(np.minimum((c - lo) * scale, cells).astype(np.uint64)))
    return np.argsort(keys[0] | (keys[1] << np.uint64(1)), kind="stable")
