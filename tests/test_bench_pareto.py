"""The time-versus-error benchmark's error measure (benchmarks/bench_pareto.py) on a small packed gyre scene.

The reference against itself must give zero error, and with the time step as
the only knob (one sub-step, the reference's quadrature) the error against a
fine reference must fall as dt shrinks — a real convergence check of the
metric and of the model it measures.
"""

from __future__ import annotations

import logging
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import bench_pareto  # noqa: E402


@pytest.fixture(autouse=True)
def _quiet():
    # dt above the contact bound warns once per step; the test is about the errors.
    logging.disable(logging.WARNING)
    yield
    logging.disable(logging.NOTSET)


def test_wrap_is_periodic_aware():
    assert np.allclose(bench_pareto.wrap(np.array([0.4, 0.6, -0.6, 9.9]), 1.0), [0.4, -0.4, 0.4, -0.1])
    assert np.array_equal(bench_pareto.wrap(np.array([7.0]), None), [7.0])


def test_pareto_front():
    costs = [1.0, 2.0, 3.0, 1.5, 4.0]
    errors = [0.10, 0.05, 0.01, 0.20, float("inf")]
    assert bench_pareto.pareto_front(costs, errors) == [True, True, True, False, False]


@pytest.mark.slow  # ~11 s of CPU; slower on a loaded machine
def test_gyre_errors_zero_for_reference_and_fall_with_dt():
    case = bench_pareto.make_cases(floes=60, hours=1 / 12)[0]  # 60 floes for 5 min
    fine = ("run.dt=0.125", "run.substeps=1", f"drag.points={bench_pareto.REF_POINTS}")
    ref = bench_pareto.run_setting(case, fine)
    again = bench_pareto.run_setting(case, fine)
    zero = case.errors(again["measurement"], ref["measurement"])
    assert zero == {"position": 0.0, "stress": 0.0, "error": 0.0}
    summary = case.summary(ref["measurement"])
    assert summary["rms_displacement_m"] > 30.0  # the floes do move (~60 m in 300 s)
    errors = {}
    for dt in (1.0, 0.5, 0.25):
        run = bench_pareto.run_setting(case, (f"run.dt={dt}", "run.substeps=1",
                                              f"drag.points={bench_pareto.REF_POINTS}"))
        errors[dt] = case.errors(run["measurement"], ref["measurement"])
    # Measured: position 1.2e-2, 5.3e-3, 1.8e-3; stress 2.7e-3, 1.2e-3, 4.2e-4 (about first order).
    for coarse, finer in ((1.0, 0.5), (0.5, 0.25)):
        assert errors[finer]["position"] < 0.7 * errors[coarse]["position"], errors
        assert errors[finer]["stress"] < errors[coarse]["stress"], errors
    assert errors[0.25]["error"] > 0.0
