"""A user-written fracture criterion, outside the floesim package (used by test_fracture.py)."""

import numpy as np

from floesim.plugins.fracture import FractureCriterion


class MaxShear(FractureCriterion):
    """Fails where the maximum shear stress (sigma1 - sigma2) / 2 exceeds ``tau`` (Pa)."""

    def __init__(self, tau=1e5):
        self.tau = float(tau)

    def failed(self, state, sigma1, sigma2):
        return 0.5 * (sigma1 - sigma2) > self.tau


class Always(FractureCriterion):
    """Every floe fails (tests of the splitting itself)."""

    def failed(self, state, sigma1, sigma2):
        return np.ones(state.n, dtype=bool)
