"""Welding: two floes in contact freeze together into one (paper 4.2, eq. 11).

Per call, every overlapping pair ``(i, j)`` (overlap area ``δA``) welds with
probability ``P = P_heat · δA / min(A_i, A_j)`` (eq. 11 with ``A_i`` the smaller
floe, the one for which the contact is the larger part; a ``P`` above 1 is
certainty), only where the air is freezing at both centroids (``when:
freezing``, read from the thermodynamics plugin) or always (``when: always``),
and only if the union stays below ``max_area``.  Each floe welds at most once
per call (pairs taken in random order).  The plugin's own random stream
(``simulation.rng_for("welding")``): the same seed gives the same welds.

**Size limits** (the set-up of SubZero's MATLAB winter case; all off by
default).  A pair is a candidate only if it passes every limit that is on,
evaluated with the floes at the call (and again on the polygons of the
process phase when the contacts came from the force phase):

* ``max_floe_fraction`` (1; MATLAB winter: 1/3): neither floe's area reaches
  this fraction of ``A_max``, the largest floe area seen so far in the run
  (the initial floes and every call; a running maximum that never decreases,
  kept in checkpoints with the plugin);
* ``max_union_fraction`` (1; MATLAB: 1/5): the union area
  ``A_i + A_j − δA`` is at most this fraction of the total floe area at the
  call (the sum of all floe areas);
* ``min_union_area`` (m²; MATLAB: 2e4): the union area is at least this;
* ``bins: [nx, ny]`` (MATLAB winter: 3 × 3): both floes' centroids lie in the
  same cell of an ``nx × ny`` grid over the initial domain (cells do not wrap
  across periodic sides; a floe whose centroid is outside the initial domain
  welds with nobody).  MATLAB changes the bins on a schedule (2 × 2 every
  500 steps, 1 × 1 every 5000 steps, where its size limit is also ``A_max/2``);
  this plugin keeps one fixed grid.

The welded floe is the union polygon, in place (a new floe, parents ``i``
and ``j`` in the lineage): the ice keeps its footprint, so no contact with a
neighbour is deepened.  It has

* mass ``M = m_i + m_j`` and the uniform thickness ``M / (ρ_ice A_union)``
  (the volume of the overlap is kept: ice is neither lost nor created);
* velocity ``U' = (m_i U_i + m_j U_j) / M`` (linear momentum exact);
* the spin of a perfectly inelastic merge (:mod:`.merge_motion`): the pair's
  angular momentum ``L*`` about its centre of mass ``X*``, in its own frame,
  or less where the welded floe's inertia ``I'`` is below the pair's rigid
  inertia ``I_rigid`` (then the spin energy of the rigid pair is kept, and the
  rest of ``L*`` is given up).  Kinetic energy never rises; what is lost is
  ``/summary/welding_kinetic_energy_change`` (J, ≤ 0).

**Centre of mass.**  A floe of uniform thickness has its mass centroid at its
area centroid, so the welded floe puts the pair's mass at the union's centroid
``c``, not at ``X*``: the mass of the thicker floe is spread over the thinner
one.  The shift ``Δ = c − X*`` is zero for floes of one thickness and grows
with the thickness contrast (``|Δ| ≈ d a_i a_j |h_i − h_j| / h̄`` for area
fractions ``a`` of the union, mean thickness ``h̄`` and centroid distance
``d``: 1.05 km for two 4 km squares of 1.0 m and 0.3 m).  Moving the union
onto ``X*`` instead would push it that far into its neighbours, creating
contact energy, so the footprint is kept and the shift is bounded and
reported:

* a weld with ``|Δ| > max_shift_ratio · R_g`` (``R_g = sqrt(J_union / A_union)``
  the union's radius of gyration) is refused (no weld, counted in
  ``/summary/welding_refused_shift``): the mass moved then carries at most
  ``M Δ² <= max_shift_ratio² I'`` of inertia.  The default 0.5 refuses, for
  two equal squares side by side, thickness ratios above about 4.6 (and the 8 km,
  0.1 m floe against a 2 km, 3 m one: ``|Δ| = 2.9 km = 0.86 R_g``); a
  small floe welding onto a large one moves the mass little (``|Δ|`` grows
  with its area fraction);
* ``/summary/welding_com_shift`` (m, the sum of ``|Δ|`` over welds) and
  ``/summary/welding_com_shift_max`` (m, the largest);
* angular momentum about a fixed point changes by ``M Δ × U' − (L* − S)``
  (``S`` the spin kept); ``/summary/welding_spin_removed`` (kg m²/s) sums
  ``|L* − S|``.

Plugin fields follow their ``FieldSpec.on_merge`` rule (stresses mass-weighted,
AB2 history restarted); lineage process ``welding``.

Unions with holes (two C shapes closing a ring of water) are refused: no weld,
counted in ``/summary/welding_refused_holes``.  Filling the hole would create
ice from nothing (or swallow the floes inside it), and floes carry no holes.

The rules of all merges and shape fixes, with measured cases: ``docs/merges.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

import floesim
from floesim.engine.products import AirTemperature, Need
from floesim.errors import ConfigError
from floesim.geometry.polygons import polygon_properties
from floesim.params import param

from floesim.plugins.toolkit.floe_contacts import CONTACTS_THIS_STEP, PairProcess, greedy_matching, overlap_areas_now
from floesim.plugins.toolkit.merge_motion import Body, Merged, merged_motion
from floesim.plugins.toolkit.shapes import traced_overlay

WHEN = ("freezing", "always")

class Welding(PairProcess):
    """Fuse touching floes (mass and momentum exact, no energy gained); ``welding=default``."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "largest_area", "com_shift", "com_shift_max", "kinetic_energy_change", "refused_holes",
             "refused_shift", "spin_removed", "welded_mass", "welds")

    @property
    def needs(self):
        if self.params.when != "freezing":
            return (CONTACTS_THIS_STEP,)
        return (CONTACTS_THIS_STEP, Need(AirTemperature, why=f"{self.key}.when: 'freezing' welds only where it freezes"))

    def need_remedy(self, product):
        return f"turn on a thermodynamics process (thermo=semtner), or set {self.key}.when=always"

    @dataclass
    class Params:
        P_heat: float = param(150.0, "1, welding probability coefficient: P = P_heat * overlap / smaller floe's area")
        max_area: float = param(1.0e9, "m²; no weld whose union would exceed this")
        when: str = param("freezing", "freezing (T_air < T_ocean at both floes, from thermo) | always")
        max_shift_ratio: float = param(0.5, "1, no weld moving the pair's centre of mass more than this x the "
                                       "union's radius of gyration")
        # Size and bin limits (SubZero's MATLAB winter case; null / 0 = off).
        max_floe_fraction: Optional[float] = param(None, "1: a floe with area >= this x the largest floe area seen "
                                                   "so far in the run (a running maximum) does not weld "
                                                   "(MATLAB winter: 1/3); null: off")
        max_union_fraction: Optional[float] = param(None, "1: no weld whose union area exceeds this x the total floe "
                                                    "area at the call (MATLAB: 0.2); null: off")
        min_union_area: float = param(0.0, "m²; no weld whose union area is smaller (MATLAB: 2e4)")
        bins: Optional[List[int]] = param(None, "[nx, ny]: both centroids must lie in one cell of an nx x ny grid "
                                          "over the initial domain (MATLAB winter: [3, 3]; MATLAB also uses 2x2 "
                                          "every 500 steps and 1x1 every 5000 steps, which this fixed grid does "
                                          "not follow); null: off")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if p.when not in WHEN:
            raise ConfigError(f"when: must be one of {WHEN}, got {p.when!r}")
        if not (p.P_heat >= 0 and math.isfinite(p.P_heat)):
            raise ConfigError(f"P_heat: must be >= 0, got {p.P_heat}")
        if not p.max_area > 0:
            raise ConfigError(f"max_area: must be positive, got {p.max_area}")
        if not p.max_shift_ratio >= 0:
            raise ConfigError(f"max_shift_ratio: must be >= 0, got {p.max_shift_ratio}")
        for name in ("max_floe_fraction", "max_union_fraction"):
            value = getattr(p, name)
            if value is not None and not 0 < value <= 1:
                raise ConfigError(f"{name}: a fraction in (0, 1] or null, got {value}")
        if not (p.min_union_area >= 0 and math.isfinite(p.min_union_area)):
            raise ConfigError(f"min_union_area: must be >= 0 m², got {p.min_union_area}")
        if p.bins is not None and not (len(p.bins) == 2 and min(p.bins) >= 1):
            raise ConfigError(f"bins: [nx, ny] with nx, ny >= 1, or null; got {p.bins}")
        self.largest_area = 0.0  # m², running maximum of the floe areas (A_max)
        self.welds = 0
        self.welded_mass = 0.0
        self.refused_holes = 0
        self.refused_shift = 0
        self.kinetic_energy_change = 0.0
        self.com_shift = 0.0  # m, sum of |Δ|
        self.com_shift_max = 0.0  # m
        self.spin_removed = 0.0  # kg m²/s, sum of |L* - S|

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.link_contacts(simulation)
        d = simulation.domain
        self.bin_box = (d.x0, d.x1, d.y0, d.y1)  # m, the initial domain the bins divide
        if simulation.state.n:
            self.largest_area = max(self.largest_area, float(simulation.state.area.max()))
        self.air = simulation.products.get(self, AirTemperature) if self.params.when == "freezing" else None

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        (pi, pj, sx, sy, overlap), from_collision = self.take_pairs(state)
        if pi.size == 0:
            return
        p = self.params
        self.largest_area = max(self.largest_area, float(state.area.max()))
        total_area = float(state.area.sum())
        ok = self.within_limits(state, pi, pj, overlap, total_area)
        if self.air is not None:
            freezing = self.air.freezing(state.x, state.y, clock.time)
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
            now = (overlap > 0) & self.within_limits(state, pi, pj, overlap, total_area)
            pi, pj, sx, sy, overlap = pi[now], pj[now], sx[now], sy[now], overlap[now]
        self.weld(state, pi, pj, sx, sy, overlap, clock.time)

    def within_limits(self, state, i, j, overlap, total_area):
        """Which pairs ``(i, j)`` (overlap areas ``overlap``, m²) pass the size and bin limits;
        ``total_area`` (m²) is the floe area of the call."""
        p = self.params
        union = state.area[i] + state.area[j] - overlap
        ok = (union < p.max_area) & (union >= p.min_union_area)
        if p.max_union_fraction is not None:
            ok &= union <= p.max_union_fraction * total_area
        if p.max_floe_fraction is not None:
            small = state.area < p.max_floe_fraction * self.largest_area
            ok &= small[i] & small[j]
        if p.bins is not None:
            cell = self.bin_of(state.x, state.y)
            ok &= (cell[i] >= 0) & (cell[i] == cell[j])
        return ok

    def bin_of(self, x, y):
        """Cell index (row-major) of centroids ``x, y`` (m) in the ``bins`` grid over the initial
        domain; -1 outside it."""
        nx, ny = self.params.bins
        x0, x1, y0, y1 = self.bin_box
        ix = np.floor((x - x0) / (x1 - x0) * nx)
        iy = np.floor((y - y0) / (y1 - y0) * ny)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return np.where(inside, iy * nx + ix, -1).astype(np.int64)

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
        motion = merged_motion(self._body(state, i, 0.0, 0.0), self._body(state, j, shift_x, shift_y), cx, cy, inertia)
        shift = np.hypot(motion.shift_x, motion.shift_y)
        # A uniform union moves the pair's centre of mass: past the bound, no weld.
        near = shift <= self.params.max_shift_ratio * np.sqrt(polar / area)
        self.refused_shift += int((~near).sum())
        if not near.all():
            i, j, shift, mass, h, inertia = i[near], j[near], shift[near], mass[near], h[near], inertia[near]
            motion = Merged(*(field[near] for field in motion))
            union = union.take(np.flatnonzero(near))
            if i.size == 0:
                return
        ids = state.add(union, h, u=motion.u, v=motion.v, omega=motion.omega, time=time,
                        parents=[[a, b] for a, b in zip(state.id[i], state.id[j])], process=self.key)
        new_rows = np.arange(state.n - ids.size, state.n)
        # The polygon's own moments (state.add) and ours agree; keep the inertia used for omega.
        state.inertia[new_rows] = inertia
        state.mass[new_rows] = mass
        self.kinetic_energy_change -= float(motion.energy_lost.sum())
        self.com_shift += float(shift.sum())
        self.com_shift_max = max(self.com_shift_max, float(shift.max()))
        self.spin_removed += float(np.abs(motion.spin_removed).sum())
        self.welds += int(i.size)
        self.welded_mass += float(mass.sum())
        state.remove(np.concatenate((i, j)))

    @staticmethod
    def _body(state, rows, shift_x, shift_y):
        """The floes ``rows`` as rigid bodies, moved by the shifts (m; periodic images)."""
        return Body(state.mass[rows], state.x[rows] + shift_x, state.y[rows] + shift_y, state.u[rows],
                    state.v[rows], state.inertia[rows], state.omega[rows])

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {
            "welding_count": (float(self.welds), {"units": "1", "long_name": "cumulative count of welds"}),
            "welding_mass": (self.welded_mass, {"units": "kg", "long_name": "cumulative mass of floes made by welding"}),
            "welding_refused_holes": (float(self.refused_holes), {
                "units": "1", "long_name": "cumulative count of welds refused because the union had a hole"}),
            "welding_refused_shift": (float(self.refused_shift), {
                "units": "1", "long_name": "cumulative count of welds refused because they moved the centre of mass "
                                          "more than max_shift_ratio radii of gyration"}),
            "welding_kinetic_energy_change": (self.kinetic_energy_change, {
                "units": "J", "long_name": "cumulative kinetic energy change by welding (never positive)"}),
            "welding_com_shift": (self.com_shift, {
                "units": "m", "long_name": "cumulative shift of the welded pairs' centres of mass by the uniform "
                                          "thickness of the welded floes"}),
            "welding_com_shift_max": (self.com_shift_max, {
                "units": "m", "long_name": "largest centre-of-mass shift of a weld"}),
            "welding_spin_removed": (self.spin_removed, {
                "units": "kg m2 s-1", "long_name": "cumulative angular momentum about the pairs' centres of mass "
                                                   "not given to welded floes (spin capped: no energy gain)"}),
        }
