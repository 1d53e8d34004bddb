"""When to run a kernel's parallel version.

Every parallel kernel in floesim is a serial njit function over a range of
items (floes, pairs, polygons, grid cells) plus a ``parallel=True`` driver
whose ``numba.prange`` runs that function on fixed-size chunks.  A chunk
writes only its own rows, and anything assembled across chunks (compaction of
variable-length output) is done in chunk order, so the results are
bit-identical whatever the thread count.  The chunk size is a constant of
each kernel, never derived from the thread count.

The launcher asks :func:`parallel_chunks` whether the parallel driver pays:
with one thread, or with too few items (fewer than two chunks, or than the
kernel's ``min_items``), it calls the serial range function directly (a parallel launch costs tens of microseconds, far
more on a loaded machine, which dominates small scenes).  Chunks are kept
small next to that threshold (a few tens of microseconds of work): numba
hands each thread an equal share of the chunks, so 5 chunks on 2 threads
make one thread do 3, while 20 split 10 and 10.  The thread count is
read here, in Python: ``numba.get_num_threads()`` inside a cached parallel
kernel would defeat caching.  ``run.threads`` sets it (``numba.set_num_threads``).
"""

from __future__ import annotations

import numba


def parallel_chunks(n_items: int, chunk: int, min_items: int = 0) -> int:
    """Number of chunks of ``chunk`` items for the parallel driver, or 0: run the serial range function
    (fewer than ``max(2 chunk, min_items)`` items, or one thread)."""
    if n_items < 2 * chunk or n_items < min_items or numba.get_num_threads() < 2:
        return 0
    return (n_items + chunk - 1) // chunk


def parallel_pays(n_items: int, min_items: int) -> bool:
    """Whether a kernel that splits its items into a fixed number of ranges (whose result does not
    depend on that number) should run its parallel driver: two threads or more, ``min_items`` items."""
    return n_items >= min_items and numba.get_num_threads() >= 2
