"""Welding: two floes in contact freeze together into one (paper 4.2, eq. 11).

Per call, every overlapping pair ``(i, j)`` (overlap area ``δA``) welds with
probability ``P = P_heat · δA / min(A_i, A_j)`` (eq. 11 with ``A_i`` the smaller
floe, the one for which the contact is the larger part; a ``P`` above 1 is
certainty), only where the air is freezing at both centroids (``when:
freezing``, read from the thermodynamics plugin) or always (``when: always``),
and only if the union stays below ``max_area``.  Each floe welds at most once
per call (pairs taken in random order).  The plugin's own random stream
(``simulation.rng_for("welding")``): the same seed gives the same welds.

The welded floe is the union polygon (a new floe, parents ``i`` and ``j`` in
the lineage) with

* mass ``M = m_i + m_j`` and thickness ``M / (ρ_ice A_union)`` (the volume of
  the overlap is kept: ice is neither lost nor created);
* centroid velocity ``U' = (m_i U_i + m_j U_j) / M`` (linear momentum exact);
* spin from angular momentum about the new centroid ``X'``::

      ω' = [I_i ω_i + I_j ω_j + m_i (X_i − X') × U_i + m_j (X_j − X') × U_j] / I'

  (``a × b = a_x b_y − a_y b_x``, ``I' = ρ_ice h' ∫∫|r − X'|² dA``), so spin +
  orbital angular momentum about any fixed point is exact too;
* kinetic energy changes (lost, as in an inelastic collision; the uniform
  thickness of the welded floe redistributes the mass, so the change is
  computed, not assumed negative): the cumulative change is
  ``/summary/welding_kinetic_energy_change`` (J);
* plugin fields by their ``FieldSpec.on_merge`` rule (stresses mass-weighted,
  AB2 history restarted); lineage process ``welding``.

Unions with holes (two C shapes closing a ring of water) are refused: no weld,
counted in ``/summary/welding_refused_holes``.  Filling the hole would create
ice from nothing (or swallow the floes inside it), and floes carry no holes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import floesim
from floesim.errors import ConfigError
from floesim.geometry import polygon_properties

from .floe_contacts import PairProcess, greedy_matching, overlap_areas_now
from .shapes import traced_overlay

WHEN = ("freezing", "always")


def cross(ax, ay, bx, by):
    return ax * by - ay * bx


class Welding(PairProcess):
    """Fuse touching floes, conserving mass, momentum and angular momentum; ``welding=default``."""

    @dataclass
    class Params:
        P_heat: float = 150.0  # 1: welding probability coefficient
        max_area: float = 1.0e9  # m2: no weld whose union would exceed this
        when: str = "freezing"  # freezing (needs a thermo process) | always

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if p.when not in WHEN:
            raise ConfigError(f"when: must be one of {WHEN}, got {p.when!r}")
        if not (p.P_heat >= 0 and math.isfinite(p.P_heat)):
            raise ConfigError(f"P_heat: must be >= 0, got {p.P_heat}")
        if not p.max_area > 0:
            raise ConfigError(f"max_area: must be positive, got {p.max_area}")
        self.welds = 0
        self.welded_mass = 0.0
        self.refused_holes = 0
        self.kinetic_energy_change = 0.0

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.link_contacts(simulation)
        self.thermo = None
        if self.params.when == "freezing":
            found = [p for p in simulation.plugins if callable(getattr(p, "freezing", None))]
            if not found:
                raise ConfigError(f"{self.key}.when: 'freezing' needs a thermodynamics process "
                                  f"(thermo=semtner) to say where it freezes; or set {self.key}.when=always")
            self.thermo = found[0]

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        (pi, pj, sx, sy, overlap), from_collision = self.take_pairs(state)
        if pi.size == 0:
            return
        p = self.params
        ok = state.area[pi] + state.area[pj] - overlap < p.max_area
        if self.thermo is not None:
            freezing = self.thermo.freezing(state.x, state.y, clock.time)
            ok &= freezing[pi] & freezing[pj]
        chance = p.P_heat * overlap / np.minimum(state.area[pi], state.area[pj])
        ok &= self.rng.random(pi.size) < chance
        cand = np.flatnonzero(ok)
        if cand.size == 0:
            return
        order = cand[self.rng.permutation(cand.size)]
        take = np.flatnonzero(greedy_matching(order, pi, pj, state.n))
        pi, pj, sx, sy, overlap = pi[take], pj[take], sx[take], sy[take], overlap[take]
        if from_collision:
            # The chance used the force-phase overlap; the union acts on the polygons now.
            overlap = overlap_areas_now(state, pi, pj, sx, sy)
            now = (overlap > 0) & (state.area[pi] + state.area[pj] - overlap < p.max_area)
            pi, pj, sx, sy, overlap = pi[now], pj[now], sx[now], sy[now], overlap[now]
        self.weld(state, pi, pj, sx, sy, overlap, clock.time)

    def weld(self, state, i, j, shift_x, shift_y, overlap, time):
        """Weld floe rows ``i`` with rows ``j`` (translated by the shifts; ``overlap`` their
        overlap areas, m²); each row at most once."""
        parts, pair, holed = traced_overlay(state, i, j, shift_x, shift_y, state.area[i] + state.area[j] - overlap,
                                            union=True)
        # A union of overlapping floes is one polygon; with a hole it is refused.
        self.refused_holes += int(holed.sum())
        single = (np.bincount(pair, minlength=i.size) == 1) & ~holed
        part_of = np.zeros(i.size, dtype=np.int64)
        part_of[pair] = np.arange(pair.size)  # (the part of each single-part event)
        union = parts.take(part_of[single])
        i, j = i[single], j[single]
        shift_x, shift_y = shift_x[single], shift_y[single]
        if i.size == 0:
            return
        m_i, m_j = state.mass[i], state.mass[j]
        mass = m_i + m_j
        area, cx, cy, polar = polygon_properties(*union)
        h = mass / (state.ice_density * area)
        inertia = state.ice_density * h * polar
        u = (m_i * state.u[i] + m_j * state.u[j]) / mass
        v = (m_i * state.v[i] + m_j * state.v[j]) / mass
        xj, yj = state.x[j] + shift_x, state.y[j] + shift_y
        spin = (state.inertia[i] * state.omega[i] + state.inertia[j] * state.omega[j]
                + m_i * cross(state.x[i] - cx, state.y[i] - cy, state.u[i], state.v[i])
                + m_j * cross(xj - cx, yj - cy, state.u[j], state.v[j]))
        omega = spin / inertia
        energy_before = 0.5 * np.sum(m_i * (state.u[i] ** 2 + state.v[i] ** 2) + state.inertia[i] * state.omega[i] ** 2
                                     + m_j * (state.u[j] ** 2 + state.v[j] ** 2) + state.inertia[j] * state.omega[j] ** 2)
        ids = state.add(union, h, u=u, v=v, omega=omega, time=time,
                        parents=[[a, b] for a, b in zip(state.id[i], state.id[j])], process=self.key)
        new_rows = np.arange(state.n - ids.size, state.n)
        # The polygon's own moments (state.add) and ours agree; keep the inertia used for omega.
        state.inertia[new_rows] = inertia
        state.mass[new_rows] = mass
        energy_after = 0.5 * np.sum(mass * (u * u + v * v) + inertia * omega * omega)
        self.kinetic_energy_change += float(energy_after - energy_before)
        self.welds += int(i.size)
        self.welded_mass += float(mass.sum())
        state.remove(np.concatenate((i, j)))

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {
            "welding_count": (float(self.welds), {"units": "1", "long_name": "cumulative count of welds"}),
            "welding_mass": (self.welded_mass, {"units": "kg", "long_name": "cumulative mass of floes made by welding"}),
            "welding_refused_holes": (float(self.refused_holes), {
                "units": "1", "long_name": "cumulative count of welds refused because the union had a hole"}),
            "welding_kinetic_energy_change": (self.kinetic_energy_change, {
                "units": "J", "long_name": "cumulative kinetic energy change by welding (negative: lost)"}),
        }
