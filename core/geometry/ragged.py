"""Index arithmetic on ragged (flat + offsets) arrays.

The floe polygons, the drag plugin's quadrature points and the output's
nodes are all stored as one flat array plus int64 ``offsets`` (slice ``k`` is
``flat[offsets[k]:offsets[k + 1]]``).  These helpers gather, reorder and
splice such arrays without a Python loop over slices.
"""

from __future__ import annotations

import numpy as np


def offsets_from_counts(counts) -> np.ndarray:
    """``[0, c0, c0 + c1, ...]`` as int64."""
    counts = np.asarray(counts, dtype=np.int64)
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets


def gather_index(starts, counts) -> np.ndarray:
    """Flat index picking ``counts[k]`` consecutive items from ``starts[k]``, slice after slice."""
    starts = np.asarray(starts, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    first = offsets_from_counts(counts)[:-1]
    return np.repeat(starts - first, counts) + np.arange(total, dtype=np.int64)


def take_slices(offsets, rows):
    """Flat index and new offsets of slices ``rows`` (any order, repeats allowed)."""
    offsets = np.asarray(offsets, dtype=np.int64)
    rows = np.asarray(rows, dtype=np.int64)
    counts = offsets[rows + 1] - offsets[rows]
    return gather_index(offsets[rows], counts), offsets_from_counts(counts)


def replace_slices(offsets, rows, new_offsets):
    """Splice: slices ``rows`` of a ragged array (``offsets``) are replaced by the slices
    of a second ragged array (``new_offsets``, one slice per row, in the order of ``rows``).

    Returns ``(index, offsets_out)``: ``index`` indexes ``concatenate((old, new))``.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    new_offsets = np.asarray(new_offsets, dtype=np.int64)
    rows = np.asarray(rows, dtype=np.int64)
    counts = np.diff(offsets)
    starts = offsets[:-1].copy()
    counts[rows] = np.diff(new_offsets)
    starts[rows] = offsets[-1] + new_offsets[:-1]
    return gather_index(starts, counts), offsets_from_counts(counts)
