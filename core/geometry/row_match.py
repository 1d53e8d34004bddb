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

from floesim.geometry.parallel import Launcher

_EMPTY = -1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _mix(h, value):
    """Fold one int64 ``value`` into the running 64-bit hash ``h`` (splitmix64 finalizer)."""
    z = h ^ (numba.uint64(value) + numba.uint64(0x9E3779B97F4A7C15))
    z = (z ^ (z >> numba.uint64(30))) * numba.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> numba.uint64(27))) * numba.uint64(0x94D049BB133111EB)
    return z ^ (z >> numba.uint64(31))


@numba.njit(cache=True, error_model="numpy")
def _row_hash(table, row):
    """64-bit hash of one row: each column times its own odd constant, summed, then one
    splitmix64 finalizer (a slot choice only: matches are decided by comparing every column)."""
    h = numba.uint64(0)
    k = numba.uint64(0x9E3779B97F4A7C15)
    for c in range(table.shape[1]):
        h += numba.uint64(table[row, c]) * k
        k += numba.uint64(0x632BE59BD9B4E01A)  # even step: every column's multiplier stays odd
    return _mix(numba.uint64(0), np.int64(h))


@numba.njit(cache=True, error_model="numpy")
def _rows_equal(a, ra, b, rb):
    for c in range(a.shape[1]):
        if a[ra, c] != b[rb, c]:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _build_table(old):
    """Open-addressing table of the rows of ``old`` (linear probing, load <= 1/2): row index per slot."""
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
    return slots


@numba.njit(cache=True, error_model="numpy")
def _probe(lo, hi, new, old, slots, hit):
    """``hit[a]``: the row of ``old`` equal to ``new[a]``, or -1, for ``a`` in ``lo:hi``."""
    mask = numba.uint64(slots.shape[0] - 1)
    for a in range(lo, hi):
        hit[a] = -1
        s = np.int64(_row_hash(new, a) & mask)
        while slots[s] != _EMPTY:
            b = slots[s]
            if _rows_equal(new, a, old, b):
                hit[a] = b
                break
            s = (s + 1) & (slots.shape[0] - 1)


_CHUNK = 128  # rows of ``new`` per parallel chunk (see floesim.geometry.parallel)
_PARALLEL_MIN = 1024  # rows below which the probe runs serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _probe_chunks(n_chunks, new, old, slots, hit):
    for c in numba.prange(n_chunks):
        _probe(c * _CHUNK, min((c + 1) * _CHUNK, new.shape[0]), new, old, slots, hit)


_PROBE = Launcher(serial_range=_probe, parallel=_probe_chunks, chunk=_CHUNK, min_items=_PARALLEL_MIN)


def _hits(new, old):
    """Per row of ``new``: the index of the equal row of ``old``, or -1 (hash join, chunks in parallel)."""
    slots = _build_table(old)
    hit = np.empty(new.shape[0], dtype=np.int64)
    _PROBE(new.shape[0], new, old, slots, hit)
    return hit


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
    hit = _hits(new, old)
    a = np.flatnonzero(hit >= 0)
    return a, hit[a]


@numba.njit(cache=True, error_model="numpy")
def _gather_hits(hit, values, out):
    for a in range(hit.shape[0]):
        out[a] = values[hit[a]] if hit[a] >= 0 else 0.0


def carry_values(new, old, values):
    """``out[a] = values[b]`` where ``new[a] == old[b]`` row-wise (see :func:`match_rows`), else 0.

    The same join as :func:`match_rows` with the gather done in the kernel
    (the spring history of contacts: one value per row of ``old``).
    """
    if new.shape[0] == 0 or old.shape[0] == 0:
        return np.zeros(new.shape[0])
    if new.shape[1] != old.shape[1] or new.dtype != np.int64 or old.dtype != np.int64:
        raise ValueError(f"carry_values: tables of shape {new.shape} and {old.shape} do not have the same columns")
    new = np.ascontiguousarray(new)
    old = np.ascontiguousarray(old)
    hit = _hits(new, old)
    out = np.empty(new.shape[0])  # every row written
    _gather_hits(hit, np.ascontiguousarray(values, dtype=np.float64), out)
    return out
