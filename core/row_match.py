"""Exact matching of the rows of two int64 tables (a hash join in O(n)).

:func:`match_rows` finds the rows two tables share, comparing every column
exactly: keys are never packed into one integer or hashed without a full
comparison, so distinct rows never alias, whatever their values.  Used for
contact keys (spring history carried from step to step) and for pair lists
(which candidate pairs are already touching).
"""

from __future__ import annotations

import numba
import numpy as np

_EMPTY = -1


@numba.njit(cache=True, inline="always")
def _mix(h, value):
    """Fold one int64 ``value`` into the running 64-bit hash ``h`` (splitmix64 finalizer)."""
    z = h ^ (numba.uint64(value) + numba.uint64(0x9E3779B97F4A7C15))
    z = (z ^ (z >> numba.uint64(30))) * numba.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> numba.uint64(27))) * numba.uint64(0x94D049BB133111EB)
    return z ^ (z >> numba.uint64(31))


@numba.njit(cache=True)
def _row_hash(table, row):
    h = numba.uint64(0)
    for c in range(table.shape[1]):
        h = _mix(h, table[row, c])
    return h


@numba.njit(cache=True)
def _rows_equal(a, ra, b, rb):
    for c in range(a.shape[1]):
        if a[ra, c] != b[rb, c]:
            return False
    return True


@numba.njit(cache=True)
def _match_rows_kernel(new, old):
    """Open-addressing table (linear probing, load <= 1/2) of ``old``, probed with every row of ``new``."""
    n_old = old.shape[0]
    size = 2
    while size < 2 * n_old:
        size *= 2
    mask = numba.uint64(size - 1)
    slots = np.full(size, _EMPTY, np.int64)
    for b in range(n_old):
        s = np.int64(_row_hash(old, b) & mask)
        while slots[s] != _EMPTY:
            s = (s + 1) & (size - 1)
        slots[s] = b
    hit_new = np.empty(min(new.shape[0], n_old), np.int64)
    hit_old = np.empty(min(new.shape[0], n_old), np.int64)
    m = 0
    for a in range(new.shape[0]):
        s = np.int64(_row_hash(new, a) & mask)
        while slots[s] != _EMPTY:
            b = slots[s]
            if _rows_equal(new, a, old, b):
                hit_new[m] = a
                hit_old[m] = b
                m += 1
                break
            s = (s + 1) & (size - 1)
    return hit_new[:m], hit_old[:m]


def match_rows(new, old):
    """Indices ``(a, b)`` with ``new[a] == old[b]`` row-wise, ``a`` ascending.

    ``new``, ``old``: int64 ``(n, k)`` tables with the same ``k``, rows unique
    within ``old`` (a row of ``new`` is matched to one row of ``old``).  Every
    column is compared exactly; the hash only chooses where to look.
    """
    new = np.ascontiguousarray(new, dtype=np.int64)
    old = np.ascontiguousarray(old, dtype=np.int64)
    if new.ndim != 2 or old.ndim != 2 or new.shape[1] != old.shape[1]:
        raise ValueError(f"match_rows: tables of shape {new.shape} and {old.shape} do not have the same columns")
    if new.shape[0] == 0 or old.shape[0] == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    return _match_rows_kernel(new, old)
