"""Built-in fracture criteria (paper 4.1.2, Figure 5).

Stresses are tension positive, ``sigma1 >= sigma2`` (Pa); see
:class:`floesim.FractureCriterion`.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from floesim.errors import ConfigError
from floesim.fracture_criterion import FractureCriterion


def ocean_area(domain, coast) -> float:
    """Area (m²) of the domain box not covered by the land polygons ``coast = (x, y, offsets)``."""
    x, y, offsets = coast
    if len(offsets) < 2:
        return domain.area
    land = shapely.union_all([shapely.Polygon(np.column_stack((x[a:b], y[a:b])))
                              for a, b in zip(offsets[:-1], offsets[1:])])
    return domain.area - shapely.intersection(land, shapely.box(domain.x0, domain.y0, domain.x1, domain.y1)).area


class Hibler(FractureCriterion):
    """Hibler's (1979) elliptical yield curve as a failure envelope.

    Strength ``P = P_star h exp(-C (1 - c))`` (Pa) from the floe's own
    thickness ``h`` and the ice concentration ``c``.  ``P_star`` is in Pa per
    metre of thickness (N m⁻³): the floe stress of eq. 9 is already divided
    by the thickness, and SubZero compares it with ``P* h`` directly, so a
    thicker floe is stronger.  With ``s_I = (sigma1 + sigma2) / 2`` and
    ``s_II = (sigma1 - sigma2) / 2`` the ellipse is::

        ((s_I + P/2) / (P/2))² + (s_II / (P / (2 e)))² = 1

    centred on isotropic compression ``-P/2``, through the origin (no
    tensile strength) and through ``-P``; a floe fails strictly outside it.
    ``concentration``: a fixed value (1: ``P = P* h``, the paper's strength
    "for fully ice-covered regions"; MATLAB SubZero's main loop passes
    ``compactness = 1``), or ``None`` (the default) for the ice concentration
    of the domain at each call: total floe area over the ocean area (the
    domain minus the land of ``coast.source`` inside it).  With ``C = 20`` a
    concentration of 0.8 weakens the ice 50-fold, 0.2 (the Nares strait box)
    10⁷-fold (README, "Where it disagrees").
    """

    def __init__(self, P_star=1e5, C=20.0, e=2.0, concentration=None):
        if not P_star > 0:
            raise ConfigError(f"P_star: must be positive (Pa per m of thickness), got {P_star}")
        if not e > 0:
            raise ConfigError(f"e: ellipse axis ratio must be positive, got {e}")
        if C < 0:
            raise ConfigError(f"C: must be >= 0, got {C}")
        if concentration is not None and not 0 < concentration <= 1:
            raise ConfigError(f"concentration: must be in (0, 1] or null, got {concentration}")
        self.P_star, self.C, self.e = float(P_star), float(C), float(e)
        self.concentration = concentration
        self._ocean_area = None

    def setup(self, simulation):
        self._ocean_area = ocean_area(simulation.domain, simulation.coast)

    def strength(self, state) -> np.ndarray:
        """``P`` (Pa) per floe."""
        c = self.concentration
        if c is None:
            c = float(state.area.sum()) / self._ocean_area if self._ocean_area else 1.0
        return self.P_star * state.h * math.exp(-self.C * (1.0 - c))

    def failed(self, state, sigma1, sigma2):
        half = 0.5 * self.strength(state)
        mean = 0.5 * (sigma1 + sigma2)
        shear = 0.5 * (sigma1 - sigma2)
        return ((mean + half) / half) ** 2 + (shear * self.e / half) ** 2 > 1.0


class MohrCoulomb(FractureCriterion):
    """Coulombic failure (Weiss & Schulson 2009; paper Figure 5), closed in compression as in
    both peers' Mohr's cone.

    In compressive principal stresses ``p1 = -sigma2 >= p2 = -sigma1`` the
    Coulomb envelope is ``p1 = q p2 + sigma_c``: a floe fails where
    ``q sigma1 - sigma2 > sigma_c`` (uniaxial tensile strength ``sigma_c / q``;
    the cone's apex is isotropic tension ``sigma_c / (q - 1)``).  MATLAB SubZero
    (``fracture.m``) and Subzero.jl (``MohrsConeFractureCriteria``) close the
    cone into a triangle in (sigma1, sigma2) space with the vertex
    ``(-Sig11, -(q Sig11 + sigma_c))`` and its mirror image, ``Sig11 =
    -3.375e4`` Pa: its third side is the cap ``sigma1 + sigma2 = -2 p_cap``,
    ``p_cap = ((1 + q) Sig11 + sigma_c) / 2`` = 20 375 Pa.  Here the cap is
    given by that mean compressive stress, ``cap_pressure`` (Pa; its default
    is the peers' triangle, and unlike ``Sig11`` it stays a cap when
    ``sigma_c`` changes): a floe also fails where ``-(sigma1 + sigma2)/2 >
    cap_pressure``, however it is confined (the uniaxial compressive strength
    is then ``min(sigma_c, 2 cap_pressure)``).  Without the cap
    (``cap_pressure=None``: the paper's equation alone) a confined floe never
    fails: a packed box under compression jams into an elastic solid storing
    the walls' work until a floe squeezed between two deep overlaps pops out
    (docs/notes/compression_runaway.md).
    """

    def __init__(self, q=5.2, sigma_c=2.5e5, cap_pressure=20375.0):
        if not q > 1:
            raise ConfigError(f"q: must be > 1 (the cone must close in tension), got {q}")
        if not sigma_c > 0:
            raise ConfigError(f"sigma_c: must be positive (Pa), got {sigma_c}")
        if cap_pressure is not None and not cap_pressure > 0:
            raise ConfigError(f"cap_pressure: the mean compressive stress of the cap must be positive (Pa) or null, "
                              f"got {cap_pressure}")
        self.q, self.sigma_c = float(q), float(sigma_c)
        self.cap_pressure = np.inf if cap_pressure is None else float(cap_pressure)

    def failed(self, state, sigma1, sigma2):
        return (self.q * sigma1 - sigma2 > self.sigma_c) | (sigma1 + sigma2 < -2.0 * self.cap_pressure)


CRITERIA = {"hibler": Hibler, "mohr_coulomb": MohrCoulomb}
