"""Thermodynamic growth laws shared by the processes that grow ice (thermodynamics, packing)."""

from __future__ import annotations

import numpy as np


def stefan_thickness(h, delta_t_air, dt, k, ice_density, latent_heat):
    """Thickness (m) after ``dt`` (s) of Semtner zero-layer growth from ``h`` (m) under
    ``delta_t_air = T_ocean − T_air`` (K, > 0): ``sqrt(h² + 2 k ΔT dt / (ρ L))``, with ``k``
    the ice conductivity (W m-1 K-1), ``ice_density`` (kg m-3) and ``latent_heat`` (J kg-1)."""
    return np.sqrt(h * h + 2.0 * k * delta_t_air * dt / (ice_density * latent_heat))
