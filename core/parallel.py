"""When to run a kernel's parallel version.

Every parallel kernel in floesim is a serial njit function over a range of
items (floes, pairs, polygons, grid cells) plus a ``parallel=True`` driver
whose ``numba.prange`` runs that function on fixed-size chunks.  A chunk
writes only its own rows, and anything assembled across chunks (compaction of
variable-length output) is done in chunk order, so the results are
bit-identical whatever the thread count.  The chunk size is a constant of
each kernel, never derived from the thread count.

The launcher asks :func:`parallel_chunks` whether the parallel driver pays:
with one thread, or with too few items for two chunks, it calls the serial
range function directly (a parallel launch costs tens of microseconds, far
more on a loaded machine, which dominates small scenes).  The thread count is
read here, in Python: ``numba.get_num_threads()`` inside a cached parallel
kernel would defeat caching.  ``run.threads`` sets it (``numba.set_num_threads``).
"""

from __future__ import annotations

import numba


def parallel_chunks(n_items: int, chunk: int) -> int:
    """Number of chunks of ``chunk`` items for the parallel driver, or 0: run the serial range function."""
    if n_items < 2 * chunk or numba.get_num_threads() < 2:
        return 0
    return (n_items + chunk - 1) // chunk
