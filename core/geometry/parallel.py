"""One launcher for every parallel kernel: serial or parallel, chosen per call.

Every parallel kernel in floesim is a serial njit function plus a
``parallel=True`` driver whose ``numba.prange`` runs the serial work on chunks
of items (floes, pairs, polygons, grid cells, rows).  A chunk writes only its
own rows, and anything assembled across chunks (compaction of variable-length
output) is done in chunk order, so the results are bit-identical whatever the
thread count.  The chunk size is a constant of each kernel, never derived from
the thread count.

A :class:`Launcher` pairs the two functions with the kernel's chunk size and
``min_items`` and makes the choice at each call::

    _RIM_TRAVEL = Launcher(serial_range=_rim_travel_range, parallel=_rim_travel_chunks,
                           chunk=_FLOE_CHUNK, min_items=_FLOE_PARALLEL_MIN)
    _RIM_TRAVEL(n_floes, u, v, omega, rmax, dt, out)

runs ``_rim_travel_chunks(n_chunks, u, ...)`` with
``n_chunks = ceil(n_floes / chunk)`` when the parallel driver pays, else
``_rim_travel_range(0, n_floes, u, ...)``.  It pays with two threads or more
and at least ``max(2 chunk, min_items)`` items: a parallel launch costs tens of
microseconds, far more on a loaded machine, which dominates small scenes.
Chunks are kept small next to that threshold (a few tens of microseconds of
work): numba hands each thread an equal share of the chunks, so 5 chunks on 2
threads make one thread do 3, while 20 split 10 and 10.

Two variants:

* ``serial=f`` instead of ``serial_range=f``: ``f(*args)`` does all the items
  itself (a reduction or a two-pass split that is simplest written whole).
* ``ranges=k`` instead of ``chunk=``: the driver always gets ``k`` (a kernel
  whose per-range buffers make few ranges cheaper; its result does not depend
  on ``k``); it pays from ``min_items`` items and two threads.

The thread count is read here, in Python: ``numba.get_num_threads()`` inside a
cached parallel kernel would defeat caching.  ``run.threads`` sets it
(``numba.set_num_threads``).  A call costs one Python frame and a few
attribute reads over calling the chosen function directly (well under a
microsecond; numba's own dispatch of the kernel's arguments costs more).
"""

from __future__ import annotations

from collections.abc import Callable

import numba


class Launcher:
    """A kernel's serial function and parallel driver, and the rule that picks one at each call.

    Keyword-only, exactly one of each pair:

    ``serial_range``
        ``serial_range(lo, hi, *args)`` does items ``lo:hi`` (called with ``0, n_items``);
    ``serial``
        ``serial(*args)`` does every item;
    ``parallel``
        ``parallel(n_chunks, *args)``: the ``prange`` driver;
    ``chunk``
        items per chunk: ``n_chunks = ceil(n_items / chunk)``, and the driver's chunk ``c`` is
        items ``c chunk : min((c + 1) chunk, n_items)`` (the driver uses the same constant);
    ``ranges``
        a fixed ``n_chunks`` for the driver, whatever ``n_items``;
    ``min_items``
        fewest items for which the parallel driver runs (in ``chunk`` mode at least two chunks).

    ``launcher(n_items, *args)`` returns what the chosen function returns.
    """

    __slots__ = ("serial", "parallel", "chunk", "ranges", "min_items", "_with_range", "_threshold")

    def __init__(self, *, parallel: Callable, serial_range: Callable | None = None, serial: Callable | None = None,
                 chunk: int = 0, ranges: int = 0, min_items: int = 0):
        if (serial_range is None) == (serial is None):
            raise ValueError("Launcher: give exactly one of serial_range= and serial=")
        if (chunk > 0) == (ranges > 0):
            raise ValueError("Launcher: give exactly one of chunk= and ranges= (a positive number of items/ranges)")
        self.serial = serial_range if serial is None else serial
        self.parallel = parallel
        self.chunk = int(chunk)
        self.ranges = int(ranges)
        self.min_items = int(min_items)
        self._with_range = serial is None
        self._threshold = max(self.min_items, 2 * self.chunk, 1)

    def n_chunks(self, n_items: int) -> int:
        """The ``n_chunks`` the parallel driver gets for ``n_items`` at the current thread count,
        or 0: the serial function runs."""
        if n_items < self._threshold or numba.get_num_threads() < 2:
            return 0
        return self.ranges or (n_items + self.chunk - 1) // self.chunk

    def __call__(self, n_items: int, *args):
        # The rule of n_chunks, inlined: this runs tens of times per step.
        if n_items >= self._threshold and numba.get_num_threads() > 1:
            return self.parallel(self.ranges or (n_items + self.chunk - 1) // self.chunk, *args)
        if self._with_range:
            return self.serial(0, n_items, *args)
        return self.serial(*args)

    def __repr__(self) -> str:
        size = f"chunk={self.chunk}" if self.chunk else f"ranges={self.ranges}"
        return (f"Launcher({getattr(self.parallel, '__name__', self.parallel)!s}, {size}, "
                f"min_items={self.min_items})")

