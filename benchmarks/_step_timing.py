"""Interleaved step timing and per-process hook timing, for the process benchmarks.

Not a benchmark.  On a shared machine the load changes during a run, so the
variants' steps are interleaved in chunks (each chunk runs every variant for
the same number of steps) and ratios are taken per chunk, then their median
reported; wall time (``time.perf_counter``) and process CPU time
(``time.process_time``, which another job's load does not inflate, though it
still slows caches) are both recorded.

:func:`time_hooks` wraps the hook implementations of named plugins so the
time spent inside them (all their hooks: process phase, and the contact
copies some take in the force phase) is summed per plugin: that is a
process's own overhead, apart from what the changed scene costs the other
plugins (contacts, drag) afterwards.

Python's cyclic garbage collector runs when allocations pile up; a full
(generation 2) pass over the interpreter's long-lived objects (numba
dispatchers and their compiled libraries among them) takes tens of ms and
lands in whichever hook allocated last, often an interval process creating
many shapely objects.  :func:`interleaved_steps` records the CPU time of all
collections per simulation (``gc_cpu``, seconds per step), so a reader can
tell the interpreter's pauses from the processes' own work.
"""

from __future__ import annotations

import gc
import time

import numpy as np

HOOKS = ("floesim_add_forces", "floesim_integrate", "floesim_constrain", "floesim_process")


def time_hooks(sim, keys):
    """Sum wall and CPU seconds spent in the hooks of plugins ``keys`` of ``sim``.

    Returns ``{key: [wall_s, cpu_s]}``, updated as the simulation steps.
    """
    totals = {k: [0.0, 0.0] for k in keys}
    for name in HOOKS:
        for impl in getattr(sim.pm.hook, name).get_hookimpls():
            key = getattr(impl.plugin, "key", None)
            if key not in totals:
                continue
            inner = impl.function

            def timed(*args, _inner=inner, _acc=totals[key], **kwargs):
                w, c = time.perf_counter(), time.process_time()
                try:
                    return _inner(*args, **kwargs)
                finally:
                    _acc[0] += time.perf_counter() - w
                    _acc[1] += time.process_time() - c

            impl.function = timed
    return totals


def interleaved_steps(sims, chunks, per_chunk, hooks=None):
    """Step every simulation ``per_chunk`` steps per chunk, in turn, for ``chunks`` chunks.

    ``hooks``: per simulation, ``None`` or the dict of :func:`time_hooks`.
    Returns per simulation a dict of arrays over the chunks (seconds per step):
    ``wall``, ``cpu`` and, with hooks, ``hook_wall``, ``hook_cpu`` (all timed
    plugins together) and ``per_hook`` ({key: cpu s/step per chunk}); ``gc_cpu``
    (CPU s/step in the cyclic garbage collector) and ``gc_full_collections`` (a count).
    """
    hooks = hooks or [None] * len(sims)
    out = [{"wall": np.zeros(chunks), "cpu": np.zeros(chunks), "hook_wall": np.zeros(chunks),
            "hook_cpu": np.zeros(chunks), "per_hook": {k: np.zeros(chunks) for k in (h or {})},
            "gc_cpu": np.zeros(chunks), "gc_full_collections": 0}
           for sim, h in zip(sims, hooks)]
    pause = {"start": 0.0, "total": 0.0, "full": 0}

    def on_gc(phase, info):
        if phase == "start":
            pause["start"] = time.process_time()
        else:
            pause["total"] += time.process_time() - pause["start"]
            pause["full"] += info["generation"] == 2

    gc.callbacks.append(on_gc)
    try:
        for c in range(chunks):
            for sim, h, o in zip(sims, hooks, out):
                _chunk(sim, h, o, c, per_chunk, pause)
    finally:
        gc.callbacks.remove(on_gc)
    return out


def _chunk(sim, h, o, c, per_chunk, pause):
    """One chunk of ``per_chunk`` steps of ``sim``, recorded in ``o`` at index ``c``."""
    before = {k: list(v) for k, v in (h or {}).items()}
    gc_before, full_before = pause["total"], pause["full"]
    w, p = time.perf_counter(), time.process_time()
    for _ in range(per_chunk):
        sim.step()
    o["wall"][c] = (time.perf_counter() - w) / per_chunk
    o["cpu"][c] = (time.process_time() - p) / per_chunk
    o["gc_cpu"][c] = (pause["total"] - gc_before) / per_chunk
    o["gc_full_collections"] += pause["full"] - full_before
    for k, v in (h or {}).items():
        o["hook_wall"][c] += (v[0] - before[k][0]) / per_chunk
        o["hook_cpu"][c] += (v[1] - before[k][1]) / per_chunk
        o["per_hook"][k][c] = (v[1] - before[k][1]) / per_chunk


def summary(arr):
    """Median and quartiles of per-chunk values, as floats."""
    q1, med, q3 = np.percentile(arr, [25, 50, 75])
    return {"median": float(med), "q1": float(q1), "q3": float(q3)}


def changed_scene_cost(base, full, chunks, per_chunk):
    """Cost of the scene the processes left behind: contacts alone (``base``'s config) on a
    copy of ``full``'s state, interleaved with ``base``.  Returns per-chunk CPU and wall
    ratios (final-state contacts / base), summarized, and the final state's step times."""
    import pickle

    import floesim

    same = floesim.Simulation(base.config, state=pickle.loads(pickle.dumps(full.state)), output=False)
    for _ in range(2):
        same.step()
    b, s = interleaved_steps([base, same], chunks, per_chunk)
    return {"ratio_cpu": summary(s["cpu"] / b["cpu"]), "ratio_wall": summary(s["wall"] / b["wall"]),
            "final_state_cpu_s": summary(s["cpu"]), "final_state_wall_s": summary(s["wall"]),
            "floes": same.state.n}
