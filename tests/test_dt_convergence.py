"""Halving run.dt keeps the physics: process intervals are simulated time."""

import pytest

import floesim


def compression_end(dt, seconds=5000.0, seed=0):
    cfg = floesim.compose(["scene=compression", f"run.dt={dt}", f"run.steps={int(round(seconds / dt))}",
                           f"run.seed={seed}"])
    sim = floesim.Simulation(cfg, output=False)
    sim.run(progress=False)
    fracture = next(p for p in sim.plugins if p.key == "fracture")
    return fracture.count, fracture.calls, sim.state.n


@pytest.mark.slow
def test_compression_fracture_statistics_converge_in_dt():
    """scene=compression for 5 000 s at dt = 2.5 and 1.25 s: the same number of fracture calls,
    fracture and floe counts within 15 % (3 seeds at both steps: within 3 % of each other, with a
    seed-to-seed spread of 2-3 %; counting intervals in steps gave x0.56 per halving)."""
    coarse, fine = compression_end(2.5), compression_end(1.25)
    assert coarse[1] == fine[1] == 10  # one call every 500 s of model time
    for a, b, name in zip(coarse, fine, ["fractures", "calls", "floes"]):
        assert abs(b - a) <= 0.15 * a, (name, a, b)
