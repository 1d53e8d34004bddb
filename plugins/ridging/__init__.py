"""Ridging and rafting: overlapping ice piles onto one of the two floes (paper 4.3, eq. 12).

Per call, each overlapping pair ``(i, j)`` is an event with probability
``P_raft`` if both floes are at most ``h_c`` thick, otherwise ``P_ridge``
(the paper: ridging happens when at least one floe exceeds ``h_c``).  Each
floe takes part in at most one event per call (pairs in random order; the
plugin's own random stream, ``simulation.rng_for("ridging")``).

``raft_probability`` sets the rafting chance of a pair: ``constant`` (the
paper) is ``P_raft``; ``overlap`` is ``P_raft · δA / min(A_i, A_j)`` (``δA``
the pair's overlap area, m²; never above ``P_raft``).  SubZero's MATLAB
winter case draws once per floe, rafting floe ``i`` with its neighbours with
probability ``0.5 · δA_i / A_i``, ``δA_i`` the floe's total overlap and
``A_i`` its own area; for a pair the smaller floe's draw is the likelier, and
``overlap`` with ``P_raft = 0.5`` is that draw (the larger floe's own draw,
``0.5 · δA / A_large``, is not added).

Winner (docs/physics/model.md section 6): if exactly one floe exceeds ``h_c``, the thin floe
loses; otherwise (both thick, and likewise both thin) mass moves from ``i``
to ``j`` with probability ``1 / (1 + h_i / h_j)`` (the thicker floe tends to win).

The event: the loser's polygon becomes ``loser − winner`` (GEOS overlay,
checked against the overlap kernel's area, snap-rounded where GEOS errs); the removed area ``A_r`` (its area before minus after) and
its volume ``h_loser A_r`` go onto the winner, spread over the winner's area:
``h_w' = h_w + h_loser A_r / A_w``, so mass is exact.  If the difference
splits the loser, the largest part keeps its id and the others become new
floes (lineage parent: the loser; plugin fields by ``on_split``).  Parts
below ``min_area`` are rubble on the ridge: they go onto the winner with
the overlap (so mass and momentum stay exact and no ice leaves the floe
arrays; with ``min_area: 0`` every part stays a floe and the ``small_floes``
process, when on, dissolves the small ones by its own rule).  A loser lying
wholly inside the winner moves all its mass; a winner wholly inside the loser
(the difference would have a hole) is no event: refused, counted in
``/summary/ridging_refused_holes`` (floes carry no holes).

Momentum rule: every part of the loser keeps the loser's rigid-body motion
(``U + ω ẑ × (X_part − X)``, ``ω``), so the removed ice ``r`` (mass ``m_r``,
centroid ``c_r``, polar moment ``J_r`` about ``c_r``, the loser's rigid
velocity ``V_r`` at ``c_r`` and spin ``ω_l``) carries exactly its own momentum,
angular momentum and kinetic energy; the removed ice's moments are the
loser's minus its parts' (so the bookkeeping closes exactly).  The winner and
the removed ice then merge perfectly inelastically (:mod:`.merge_motion`)::

    U_w' = (m_w U_w + m_r V_r) / (m_w + m_r)                 (momentum exact)
    S    = L* · min(1, sqrt(I_w' / I_rigid)),  ω_w' = S / I_w'

with ``L*`` the angular momentum of winner and removed ice about their centre
of mass ``X*`` in its frame, ``I_rigid`` their inertia as one rigid body about
``X*`` and ``I_w' = I_w h_w'/h_w``.  Kinetic energy never rises (the loss is
``/summary/ridging_kinetic_energy_change``, J, ≤ 0); ``I_w'`` is usually
below ``I_rigid`` (the ridge is at the winner's edge, its spread mass is not),
and then the rigid pair's spin energy is kept and ``|L* − S|`` is summed in
``/summary/ridging_spin_removed`` (kg m²/s).

**Centre of mass.**  The winner's thickness grows uniformly, so the moved ice
goes from ``c_r`` (the overlap, at the contact) to the winner's centroid
``X_w``: the pair's (winner + loser) centre of mass moves by
``m_r (X_w − c_r) / (m_w + m_l)``: at most ``m_r / (m_w + m_l)`` times the
winner's ``rmax`` (``c_r`` lies in the overlap, inside the winner), or times
the largest distance from ``X_w`` to the loser where rubble goes too; ``m_r``
is the overlap's ``ρ h_l A_overlap`` plus the rubble.
Keeping it at ``c_r`` would need a winner that is thicker at the contact (floes
have one thickness) or a winner moved into the loser; so the geometry is kept
and the shift reported: ``/summary/ridging_com_shift`` (m, sum over events)
and ``/summary/ridging_com_shift_max`` (m).  Angular momentum about a fixed
point changes by ``(m_w + m_r)(X_w − X*) × U_w' − (L* − S)``.  The mass moved
is ``/summary/ridging_mass`` (kg, cumulative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import floesim
from floesim.errors import ConfigError
from floesim.geometry.polygons import polygon_properties
from floesim.params import param

from floesim.plugins.toolkit.floe_contacts import PairProcess, greedy_matching, overlap_areas_now
from floesim.plugins.toolkit.merge_motion import Body, merged_motion
from floesim.plugins.toolkit.shapes import traced_overlay


RAFT_PROBABILITY = ("constant", "overlap")


class RidgingRafting(PairProcess):
    """Move overlapping ice onto the winning floe's thickness (mass and momentum exact, no energy gained);
    ``ridging=default``."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "com_shift", "com_shift_max", "events", "kinetic_energy_change", "moved_mass",
             "refused_holes", "spin_removed")

    @dataclass
    class Params:
        P_ridge: float = param(0.1, "1, chance per call of a pair with a floe thicker than h_c")
        P_raft: float = param(0.1, "1, chance per call of a pair of floes both at most h_c thick")
        h_c: float = param(0.25, "m, critical thickness")
        raft_probability: str = param("constant", "constant: P_raft per pair and call | overlap: P_raft * overlap "
                                      "area / area of the smaller floe (P_raft = 0.5 gives SubZero's MATLAB winter rule)")
        min_area: float = param(1.0e5, "m²; loser parts smaller than this go onto the winner as rubble "
                                "(slivers would need a tiny dt)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        for name in ("P_ridge", "P_raft"):
            value = getattr(p, name)
            if not 0 <= value <= 1:
                raise ConfigError(f"{name}: a probability in [0, 1], got {value}")
        if not (p.h_c >= 0 and math.isfinite(p.h_c)):
            raise ConfigError(f"h_c: must be >= 0, got {p.h_c}")
        if not p.min_area >= 0:
            raise ConfigError(f"min_area: must be >= 0, got {p.min_area}")
        if p.raft_probability not in RAFT_PROBABILITY:
            raise ConfigError(f"raft_probability: must be one of {RAFT_PROBABILITY}, got {p.raft_probability!r}")
        self.events = 0
        self.moved_mass = 0.0
        self.refused_holes = 0
        self.kinetic_energy_change = 0.0  # J
        self.com_shift = 0.0  # m, sum over events of the pair's centre-of-mass shift
        self.com_shift_max = 0.0  # m
        self.spin_removed = 0.0  # kg m²/s

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.link_contacts(simulation)

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        (pi, pj, sx, sy, overlap), from_collision = self.take_pairs(state)
        if pi.size == 0:
            return
        p = self.params
        thick_i, thick_j = state.h[pi] > p.h_c, state.h[pj] > p.h_c
        raft = p.P_raft
        if p.raft_probability == "overlap":
            raft = p.P_raft * np.minimum(1.0, overlap / np.minimum(state.area[pi], state.area[pj]))
        chance = np.where(thick_i | thick_j, p.P_ridge, raft)
        cand = np.flatnonzero(self.rng.random(pi.size) < chance)
        if cand.size == 0:
            return
        order = cand[self.rng.permutation(cand.size)]
        take = np.flatnonzero(greedy_matching(order, pi, pj, state.n))
        pi, pj, sx, sy, overlap = pi[take], pj[take], sx[take], sy[take], overlap[take]
        thick_i, thick_j = thick_i[take], thick_j[take]
        if from_collision:
            # Events were drawn on the force-phase contacts; the difference acts on the polygons now.
            overlap = overlap_areas_now(state, pi, pj, sx, sy)
        # Mass moves i -> j with probability 1 / (1 + h_i / h_j) when both are on the same side of h_c.
        to_j = self.rng.random(pi.size) < 1.0 / (1.0 + state.h[pi] / state.h[pj])
        to_j = np.where(thick_i != thick_j, thick_j, to_j)
        loser = np.where(to_j, pi, pj)
        winner = np.where(to_j, pj, pi)
        # Winner's image as seen from the loser: j is the copy shifted by +s.
        sign = np.where(to_j, 1.0, -1.0)
        self.transfer(state, loser, winner, sign * sx, sign * sy, overlap, clock.time)

    def transfer(self, state, loser, winner, dx, dy, overlap, time):
        """Move the overlap of each ``loser`` with ``winner`` (translated by ``dx, dy``; ``overlap``
        the overlap areas, m²) onto the winner."""
        rho = state.ice_density
        parts, event, holed = traced_overlay(state, loser, winner, dx, dy, state.area[loser] - overlap)
        # Events whose difference has a hole (a winner lying inside the loser) are skipped whole:
        # floes carry no holes, and the loser keeps its ice (counted in /summary/ridging_refused_holes).
        self.refused_holes += int((holed & (overlap > 0)).sum())
        # So are those whose difference removed nothing (round-off contacts), measured with the
        # moments kernel that the bookkeeping below (and the state) uses.
        p_area, p_cx, p_cy, p_polar = polygon_properties(*parts)
        removed_area = state.area[loser] - np.bincount(event, weights=p_area, minlength=loser.size)
        real = (removed_area > 0) & ~holed
        if not real.any():
            return
        index = np.cumsum(real) - 1
        loser, winner, dx, dy, removed_area = loser[real], winner[real], dx[real], dy[real], removed_area[real]
        part_real = real[event]
        parts, event = parts.take(np.flatnonzero(part_real)), index[event[part_real]]
        p_area, p_cx, p_cy, p_polar = p_area[part_real], p_cx[part_real], p_cy[part_real], p_polar[part_real]
        big = p_area >= self.params.min_area
        h_l = state.h[loser]
        # Removed ice = loser minus its kept parts: area, first and second moments by difference.
        kept_area = np.bincount(event[big], weights=p_area[big], minlength=loser.size)
        kept_mx = np.bincount(event[big], weights=(p_area * p_cx)[big], minlength=loser.size)
        kept_my = np.bincount(event[big], weights=(p_area * p_cy)[big], minlength=loser.size)
        removed_area = state.area[loser] - kept_area
        cx_r = (state.area[loser] * state.x[loser] - kept_mx) / removed_area
        cy_r = (state.area[loser] * state.y[loser] - kept_my) / removed_area
        # Polar moment of the removed ice about its centroid (loser's about c_r minus parts' about c_r).
        J_l = state.inertia[loser] / (rho * h_l)
        about_c = J_l + state.area[loser] * ((state.x[loser] - cx_r) ** 2 + (state.y[loser] - cy_r) ** 2)
        ev_big = event[big]
        parts_about_c = np.bincount(ev_big, weights=p_polar[big] + p_area[big] * (
            (p_cx[big] - cx_r[ev_big]) ** 2 + (p_cy[big] - cy_r[ev_big]) ** 2), minlength=loser.size)
        J_r = about_c - parts_about_c
        # Parts below min_area are rubble on the ridge: they go with the removed ice.
        m_r = rho * h_l * removed_area
        u_l, v_l, w_l = state.u[loser], state.v[loser], state.omega[loser]
        removed = Body(m_r, cx_r, cy_r, u_l - w_l * (cy_r - state.y[loser]), v_l + w_l * (cx_r - state.x[loser]),
                       rho * h_l * J_r, w_l)
        ok = removed_area > 0
        w = winner[ok]
        xw, yw = state.x[w] + dx[ok], state.y[w] + dy[ok]
        h_new = state.h[w] + h_l[ok] * removed_area[ok] / state.area[w]
        inertia_new = state.inertia[w] * h_new / state.h[w]
        winner_body = Body(state.mass[w], xw, yw, state.u[w], state.v[w], state.inertia[w], state.omega[w])
        motion = merged_motion(winner_body, Body(*(field[ok] for field in removed)), xw, yw, inertia_new)
        # The pair's (winner + loser) centre of mass moves by m_r (X_w - c_r) / (m_w + m_l).
        pair_shift = np.hypot(motion.shift_x, motion.shift_y) * (state.mass[w] + m_r[ok]) / (
            state.mass[w] + state.mass[loser[ok]])
        m_w = state.mass[w]
        state.reshape(w, h=h_new, motion="hold")
        state.u[w], state.v[w], state.omega[w] = motion.u, motion.v, motion.omega
        state.mass[w] = m_w + m_r[ok]  # exactly (reshape's rho h A agrees to round-off)
        state.inertia[w] = inertia_new
        self.moved_mass += float(m_r[ok].sum())
        self.events += int(ok.sum())
        self.kinetic_energy_change -= float(motion.energy_lost.sum())
        self.spin_removed += float(np.abs(motion.spin_removed).sum())
        if pair_shift.size:
            self.com_shift += float(pair_shift.sum())
            self.com_shift_max = max(self.com_shift_max, float(pair_shift.max()))
        big_rows = np.flatnonzero(big)
        self._reshape_losers(state, loser, parts.take(big_rows), event[big], p_area[big], p_cx[big], p_cy[big], time)

    def _reshape_losers(self, state, loser, parts, event, area, cx, cy, time):
        """Loser keeps its largest part in place; further parts become new floes; no part: removed.
        ``parts`` (a Rings) of events ``event``, with their areas (m²) and centroids (m)."""
        order = np.lexsort((-area, event))
        event, cx, cy = event[order], cx[order], cy[order]
        first = np.r_[True, event[1:] != event[:-1]] if event.size else np.zeros(0, dtype=bool)
        gone = np.setdiff1d(np.arange(loser.size), event)
        extra_rows = loser[event[~first]]
        if extra_rows.size:
            # Each new part moves on rigidly with its loser (velocity at the part's centroid).
            u = state.u[extra_rows] - state.omega[extra_rows] * (cy[~first] - state.y[extra_rows])
            v = state.v[extra_rows] + state.omega[extra_rows] * (cx[~first] - state.x[extra_rows])
            state.add(parts.take(order[~first]), state.h[extra_rows], u=u, v=v, omega=state.omega[extra_rows],
                      time=time, parents=[[k] for k in state.id[extra_rows]], alpha=state.alpha[extra_rows],
                      process=self.key)
        state.reshape(loser[event[first]], parts.take(order[first]), motion="rigid")
        if gone.size:
            state.remove(loser[gone])

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {
            "ridging_count": (float(self.events), {"units": "1", "long_name": "cumulative count of ridging/rafting events"}),
            "ridging_refused_holes": (float(self.refused_holes), {
                "units": "1", "long_name": "cumulative count of events refused because the loser would have a hole"}),
            "ridging_mass": (self.moved_mass, {"units": "kg",
                                                     "long_name": "cumulative mass moved by ridging/rafting"}),
            "ridging_kinetic_energy_change": (self.kinetic_energy_change, {
                "units": "J", "long_name": "cumulative kinetic energy change by ridging/rafting (never positive)"}),
            "ridging_com_shift": (self.com_shift, {
                "units": "m", "long_name": "cumulative shift of the pairs' centres of mass by spreading the moved "
                                          "ice over the winners"}),
            "ridging_com_shift_max": (self.com_shift_max, {
                "units": "m", "long_name": "largest centre-of-mass shift of a ridging/rafting pair"}),
            "ridging_spin_removed": (self.spin_removed, {
                "units": "kg m2 s-1", "long_name": "cumulative angular momentum about the merging bodies' centre of "
                                                   "mass not given to winners (spin capped: no energy gain)"}),
        }
