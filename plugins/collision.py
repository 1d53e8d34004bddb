"""Floe–floe, wall and coast contacts (docs/physics/model.md section 4, paper 3.4).

Each step: bounding-circle broad phase on a uniform grid (O(N), with ghost
shifts across periodic sides), exact overlap regions of every candidate pair
(:mod:`floesim.overlap`, convex or concave, several regions per pair), then
per region k:

* normal ``n``, shared by all regions of a pair: the pair's summed
  overlap-area gradient ``g = Σ_k (e_j − e_i)/2`` (``e_i``, ``e_j`` the
  length-weighted outward normals of the region edges on each boundary), the
  direction in which moving floe i shrinks the pair's total overlap fastest.
  For one region with two boundary crossings it is exactly the normal of the
  chord.  Per-region gradients fail for a floe wedged into a gap: its two
  thin jaw overlaps have normals ±y and nothing resists entry along x (a
  4.02 km square at 1 m/s slid into a 4 km mouth and stayed); the pair's sum
  points out of the gap and the square rebounds with its energy;
* normal force on i ``K A_k n``, ``K = E h_i h_j / (h_i r_j + h_j r_i)``,
  ``r = sqrt(area)``; against a wall or coast (infinite stiffness)
  ``K = E h_i / r_i``.  At the force evaluation just after a contact begins
  (or just before it ends) the force is weighted so that the impulse the
  integrator applies is that of a force starting (stopping) between
  evaluations (``_onset_weight``): an elastic collision then returns its
  kinetic energy to fourth order in the step rather than to ``(ω Δt)²/4``;
* tangential force from the rigid-body relative velocity at the region
  centroid ``R``: ``v_t = [(U_j + ω_j ẑ×(R−X_j)) − (U_i + ω_i ẑ×(R−X_i))]·t``;
  ``friction: spring`` (the default) is an incremental tangential spring
  (Cundall–Strack) ``F_t = k_t δ_t``, ``δ_t += v_t Δt``, slipping at
  ``μ|F_n|``, with ``k_t = K (G/E) c_k``: the normal contact's stiffness law
  with the shear modulus (``G c_k`` alone lacks the
  plate's ``h/r`` and would be ~10³ times stiffer than the normal spring —
  unstable at any practical step); ``friction: paper`` is eq. 6–8,
  ``c_k G Δt |F_n| v_t`` capped at ``μ|F_n|``, applied explicitly: its
  coefficient is ~10⁸ above the explicit stability limit, so it chatters at
  ±μ|F_n| (kept for fidelity comparisons); ``friction: capped`` is eq. 6 with
  the coefficient capped at ``C m_t / Δt`` (explicitly stable).  Measured
  (README): in the compression scene ``spring`` changes the kinetic energy by
  7 % from Δt = 2.5 s to 0.625 s, ``capped`` by 2.6×, ``paper`` by 8×, and a
  floe held on a wall keeps |v| at round-off with ``spring``; hence the
  default.  Spring displacements are keyed by (smaller id, larger id or
  obstacle, relative periodic image, region ordinal): see ``_contact_keys``;
* the force acts at ``R``, equal and opposite on the two floes (Newton's
  third law to round-off), with torques about each centroid.  Against a
  straight boundary (wall, coast, a straight edge) this is the exact
  gradient of a Winkler bed of springs ``K ∫ depth dA`` over the overlap:
  contacts do no work that no overlap pays for, and a tilted edge feels the
  bed's restoring torque;
* ``damping`` ζ (default 0, the paper): a normal dashpot ``2 ζ sqrt(K c
  m_eff)`` times the closing speed at ``R``, the total normal force kept
  >= 0 (contacts push, never pull); the stable step shrinks by
  ``sqrt(1 + ζ²) − ζ``;
* floe stress (eq. 9) ``σ_i = 1/(2 V_i) Σ_k (f_k ⊗ r_k + r_k ⊗ f_k)``.

Walls are half-planes beyond each ``wall``/``moving`` side (a moving wall
carries its velocity into friction); coasts are static polygons from
``coast.source``.  Ice-on-ice regions larger than
``pathological_fraction`` of the smaller floe (one floe deep inside another)
and pairs penetrating deeper than they are wide (``A/|g| > |g|``) are
counted, or stop the run (``on_pathological: error``).  The stable step
``C sqrt(m_eff / (K c_k))`` over current contacts (``m_eff`` the effective
mass of the contact along ``n``, rotation included: ``1/m_eff = Σ 1/m + (r ×
n)²/I``) is compared with the step each time forces are computed
(``on_unstable_dt: warn | error``); every exceeding step is counted.  The
counts go to ``/summary`` (``floesim_summary``) and the end-of-run line
(``floesim_report``); repeated warnings are rate-limited and say how many
were suppressed.  ``floesim_stable_dt`` evaluates the contacts of the state
as it is (reused by the next force evaluation) plus approaching pairs, for
``run.substeps=auto``: one broad phase with the bounding circles grown by
each floe's rim travel in ``clock.dt`` serves both (its pairs whose actual
circles overlap go to the narrow phase), and the bound of the current
contacts comes from the force kernel run in its ``bound_only`` mode.

Kernels: ``_pair_normals`` (per pair), ``_region_forces`` (per region, writes
only per-region arrays), ``_accumulate_forces`` (onto floes in region order),
``_contact_keys_kernel`` (spring-history keys, matched to the previous step's
by the exact hash join :func:`floesim.row_match.carry_values`).  With two or
more threads and enough regions the per-region kernels run in fixed-size
chunks (``_REGION_CHUNK``).  From ``_SUM_MIN_REGIONS`` regions (and
``_SUM_MIN_FLOES`` floes) on, whatever the thread count, the accumulation is
``_accumulate_ranges``: two halves of the regions summed apart in region
order, then added onto the floes half by half, so the results are
bit-identical whatever the thread count.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Optional

import numba
import numpy as np

import floesim
from floesim.broad_phase import candidate_obstacle_pairs, candidate_pairs
from floesim.clock import StableBound
from floesim.errors import ConfigError, InstabilityError
from floesim.overlap import decompose_polygons, overlap_regions, polygon_is_convex
from floesim.parallel import Launcher
from floesim.plugin import Plugin
from floesim.products import Contacts
from floesim.row_match import carry_values
from floesim.shape_cache import ShapeCache
from floesim.state import FieldSpec
from floesim.params import param

log = logging.getLogger("floesim.collision")
FRICTIONS = ("paper", "spring", "none", "capped")
ACTIONS = ("warn", "error")
STRESS = "stress"
_NO_LIMIT = StableBound(math.inf)
_REMEDY = "lower collision.E (the contact bound scales as 1/sqrt(E))"


@numba.njit(cache=True, error_model="numpy")
def _pair_normals(pair, n_pairs, eix, eiy, ejx, ejy, area, pair_gx, pair_gy, pair_area):
    """Per pair: the overlap-area gradient summed over its regions and the total area.

    ``g = Σ_k (e_j − e_i)/2`` (m) points where moving floe i shrinks the pair's
    overlap fastest; ``|g|`` is the pair's effective chord.  Sequential in
    region order (deterministic sums).
    """
    for p in range(n_pairs):
        pair_gx[p] = 0.0
        pair_gy[p] = 0.0
        pair_area[p] = 0.0
    for r in range(pair.shape[0]):
        p = pair[r]
        pair_gx[p] += 0.5 * (ejx[r] - eix[r])
        pair_gy[p] += 0.5 * (ejy[r] - eiy[r])
        pair_area[p] += area[r]


_PAIR_CHUNK = 256  # pairs per parallel chunk of the per-pair kernels (see floesim.parallel)
_PAIR_PARALLEL_MIN = 2048  # pairs below which they run serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _pair_normals_chunks(n_chunks, pair, n_pairs, eix, eiy, ejx, ejy, area, pair_gx, pair_gy, pair_area):
    """:func:`_pair_normals` on chunks of pairs: regions are grouped by pair (ascending), so the
    regions of pairs ``lo:hi`` are one run, found by binary search; each pair sums its regions
    in region order, as the sequential loop does (bit-identical whatever the thread count)."""
    for c in numba.prange(n_chunks):
        lo = c * _PAIR_CHUNK
        hi = min(lo + _PAIR_CHUNK, n_pairs)
        r0 = np.searchsorted(pair, lo)
        r1 = np.searchsorted(pair, hi)
        for p in range(lo, hi):
            pair_gx[p] = 0.0
            pair_gy[p] = 0.0
            pair_area[p] = 0.0
        for r in range(r0, r1):
            p = pair[r]
            pair_gx[p] += 0.5 * (ejx[r] - eix[r])
            pair_gy[p] += 0.5 * (ejy[r] - eiy[r])
            pair_area[p] += area[r]


_PAIR_NORMALS = Launcher(serial=_pair_normals, parallel=_pair_normals_chunks, chunk=_PAIR_CHUNK,
                         min_items=_PAIR_PARALLEL_MIN)


def _launch_pair_normals(pair, n_pairs, eix, eiy, ejx, ejy, area, pair_gx, pair_gy, pair_area):
    _PAIR_NORMALS(n_pairs, pair, n_pairs, eix, eiy, ejx, ejy, area, pair_gx, pair_gy, pair_area)


@numba.njit(cache=True, error_model="numpy")
def _onset_weight(area, chord, closing, dt_before, dt_after):
    """Weight (0, 1] of a contact's elastic force at a force evaluation within one step of the
    contact's onset or release (1 otherwise): the impulse the integrator applies from it then
    equals that of a force that begins (ends) between two evaluations.

    The integrators apply each evaluation's force over the half-steps on either side
    (velocity Verlet's two half kicks; leapfrog), weight ``W = (dt_before + dt_after) / 2``,
    and the trapezoid rule is exact for the force ``K c d`` of a depth ``d`` growing linearly
    in time.  A contact that begins a time ``s < dt_before`` before this evaluation (closing,
    ``d = s · closing``) had no force at the previous one, so the step before it gets the
    trapezoid's ``dt_before F / 2`` where the force delivered ``s F / 2``: the weight
    ``1 − (dt_before − s) / (2 W)`` removes the excess.  Release is its mirror image
    (opening, ``s = d / |closing|`` before the depth reaches 0, within ``dt_after``).  Without
    it the energy after an elastic collision is off by up to ``(ω dt)² / 4`` of the
    kinetic energy (``ω`` the contact's frequency), with a sign set by where in the step the
    contact begins and ends; with it the error is fourth order in ``dt``.  ``s`` is estimated
    as ``area / (chord · |closing|)``, exact for an edge contact (area ``c d``); a corner
    contact (area ``c d / 2``, force ``∝ d²``, whose onset error is third order anyway)
    gets a slightly smaller weight than it needs.
    """
    speed = abs(closing)
    h_kink = dt_before if closing > 0.0 else dt_after
    if speed == 0.0 or not h_kink > 0.0:
        return 1.0
    s = area / (chord * speed)
    if s >= h_kink:
        return 1.0
    return 1.0 - (h_kink - s) / (dt_before + dt_after)


@numba.njit(cache=True, error_model="numpy")
def _region_forces(lo, hi, pair, area, cx, cy, chord, pair_gx, pair_gy,
                   pair_i, pair_j, shift_x, shift_y, n_floes,
                   x, y, u, v, omega, h, root_area, inv_mass, inertia, obstacle_u, obstacle_v,
                   E, G, mu, dt, dt_before, friction, tangential, safety, damping, bound_only,
                   region_f, region_n, region_dt, region_torque):
    """Contact force of every overlap region; writes only per-region arrays.

    Per floe: ``root_area`` is ``sqrt(area)`` (the plate's ``r``) and ``inv_mass``
    ``1 / mass``, computed once per call rather than per region (the same
    correctly rounded numbers: the kernel is bound by its divisions and roots).

    ``damping``: the normal dashpot's fraction ζ of critical damping (0: elastic).

    ``dt``: the (sub-)step that starts at this evaluation, ``dt_before`` the one that ended
    at it (s); a contact within one step of its onset or release has its elastic force
    weighted by :func:`_onset_weight`.

    ``friction``: 0 paper, 1 spring, 2 none, 3 capped.  ``tangential`` (m) is
    the spring displacement per region (in: previous, out: updated).  Writes
    ``region_f`` (Fx, Fy on floe i, |F_n|, F_t; N), ``region_n`` (nx, ny),
    ``region_dt`` (the stable step of that contact, s) and ``region_torque``
    (torque of the region's force on i and on j about their centroids, N m).
    ``bound_only``: write ``region_dt`` only (the stable step needs no force).
    Regions ``lo:hi``; they are independent and each writes only its own row of
    each output, so :func:`_region_forces_chunks` runs chunks of them in
    parallel with results bit-identical to one serial call (the sums onto
    floes happen in :func:`_accumulate_forces`).
    """
    g_over_e = G / E
    damp_dt = math.sqrt(1.0 + damping * damping) - damping
    for r in range(lo, hi):
        p = pair[r]
        i = pair_i[p]
        j = pair_j[p]
        floe_j = j < n_floes
        nx = pair_gx[p]
        ny = pair_gy[p]
        norm = math.sqrt(nx * nx + ny * ny)
        if norm == 0.0:
            # Degenerate (one floe wholly inside the other): push apart along the centre line.
            if floe_j:
                nx = x[i] - (x[j] + shift_x[p])
                ny = y[i] - (y[j] + shift_y[p])
            else:
                nx = x[i] - cx[r]
                ny = y[i] - cy[r]
            norm = math.sqrt(nx * nx + ny * ny)
            if norm == 0.0:
                nx, ny, norm = 1.0, 0.0, 1.0
        nx /= norm
        ny /= norm
        ri = root_area[i]
        # Rigid-body velocities at the contact point R (region centroid).
        rix = cx[r] - x[i]
        riy = cy[r] - y[i]
        vix = u[i] - omega[i] * riy
        viy = v[i] + omega[i] * rix
        tx = -ny
        ty = nx
        # Inverse effective masses of the contact along n and along t, rotation included.
        arm_n = rix * ny - riy * nx
        arm_t = rix * ty - riy * tx
        inv_m = inv_mass[i] + arm_n * arm_n / inertia[i]
        inv_m_t = inv_mass[i] + arm_t * arm_t / inertia[i]
        if floe_j:
            rj = root_area[j]
            K = E * h[i] * h[j] / (h[i] * rj + h[j] * ri)
            rjx = cx[r] - (x[j] + shift_x[p])
            rjy = cy[r] - (y[j] + shift_y[p])
            vjx = u[j] - omega[j] * rjy
            vjy = v[j] + omega[j] * rjx
            arm_n = rjx * ny - rjy * nx
            arm_t = rjx * ty - rjy * tx
            inv_m += inv_mass[j] + arm_n * arm_n / inertia[j]
            inv_m_t += inv_mass[j] + arm_t * arm_t / inertia[j]
        else:
            K = E * h[i] / ri
            rjx = 0.0
            rjy = 0.0
            vjx = obstacle_u[j - n_floes]
            vjy = obstacle_v[j - n_floes]
        fn = K * area[r]
        c = chord[r] if chord[r] > 0.0 else math.sqrt(area[r])
        kt = K * g_over_e * c
        stiff = K * c * inv_m
        if friction == 1 and kt * inv_m_t > stiff:
            stiff = kt * inv_m_t
        # A dashpot of damping ratio ζ shrinks the explicit stable ω dt by sqrt(1 + ζ²) - ζ.
        region_dt[r] = safety * damp_dt / math.sqrt(stiff)
        if bound_only:
            continue
        closing = (vjx - vix) * nx + (vjy - viy) * ny
        fn *= _onset_weight(area[r], c, closing, dt_before, dt)
        if damping > 0.0:
            # Closing speed at R times 2 ζ sqrt(k m_eff), k = K c the contact's stiffness; the
            # contact pushes, never pulls (floes separate when the total normal force reaches 0).
            fn += 2.0 * damping * math.sqrt(K * c / inv_m) * closing
            if fn < 0.0:
                fn = 0.0
        vt = (vjx - vix) * tx + (vjy - viy) * ty
        limit = mu * fn
        ft = 0.0
        if friction == 0 or friction == 3:
            eta = c * G * dt * fn
            if friction == 3:
                # Capped at the explicitly stable viscous coefficient C m_t / Δt.
                cap = safety / (inv_m_t * dt) if dt > 0.0 else 0.0
                if eta > cap:
                    eta = cap
            ft = eta * abs(vt)
            if ft > limit:
                ft = limit
            if vt < 0.0:
                ft = -ft
        elif friction == 1:
            tangential[r] += vt * dt
            ft = kt * tangential[r]
            if abs(ft) > limit:
                ft = limit if ft > 0.0 else -limit
                tangential[r] = ft / kt
        fx = fn * nx + ft * tx
        fy = fn * ny + ft * ty
        region_f[r, 0] = fx
        region_f[r, 1] = fy
        region_f[r, 2] = fn
        region_f[r, 3] = ft
        region_n[r, 0] = nx
        region_n[r, 1] = ny
        region_torque[r, 0] = rix * fy - riy * fx
        region_torque[r, 1] = -(rjx * fy - rjy * fx)


_REGION_CHUNK = 128  # regions per parallel chunk of the force kernels (see floesim.parallel)
_REGION_PARALLEL_MIN = 1024  # regions below which they run serially


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _region_forces_chunks(n_chunks, pair, area, cx, cy, chord, pair_gx, pair_gy,
                          pair_i, pair_j, shift_x, shift_y, n_floes,
                          x, y, u, v, omega, h, root_area, inv_mass, inertia, obstacle_u, obstacle_v,
                          E, G, mu, dt, dt_before, friction, tangential, safety, damping, bound_only,
                          region_f, region_n, region_dt, region_torque):
    n = pair.shape[0]
    for c in numba.prange(n_chunks):
        _region_forces(c * _REGION_CHUNK, min((c + 1) * _REGION_CHUNK, n), pair, area, cx, cy, chord, pair_gx,
                       pair_gy, pair_i, pair_j, shift_x, shift_y, n_floes, x, y, u, v, omega, h, root_area, inv_mass,
                       inertia, obstacle_u, obstacle_v, E, G, mu, dt, dt_before, friction, tangential, safety, damping,
                       bound_only, region_f, region_n, region_dt, region_torque)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _add_region(f, r, side, pair, cx, cy, shift_x, shift_y, x, y, h, floe_area,
                region_f, region_torque, force_x, force_y, torque, stress):
    """Add region ``r``'s force, torque and stress onto floe ``f``, its floe i (``side`` 0) or j (1).

    Floe stress (eq. 9) ``σ += (f ⊗ r + r ⊗ f) / (2 V)``, ``V = A h``; floe j
    takes the opposite force (``a - b`` and ``a + (-b)`` are the same number).
    """
    p = pair[r]
    fx = region_f[r, 0]
    fy = region_f[r, 1]
    if side == 0:
        rx = cx[r] - x[f]
        ry = cy[r] - y[f]
        force_x[f] += fx
        force_y[f] += fy
        torque[f] += region_torque[r, 0]
        vol = 2.0 * floe_area[f] * h[f]
        stress[f, 0, 0] += 2.0 * fx * rx / vol
        stress[f, 1, 1] += 2.0 * fy * ry / vol
        sxy = (fx * ry + rx * fy) / vol
    else:
        rx = cx[r] - (x[f] + shift_x[p])
        ry = cy[r] - (y[f] + shift_y[p])
        force_x[f] -= fx
        force_y[f] -= fy
        torque[f] += region_torque[r, 1]
        vol = 2.0 * floe_area[f] * h[f]
        stress[f, 0, 0] -= 2.0 * fx * rx / vol
        stress[f, 1, 1] -= 2.0 * fy * ry / vol
        sxy = -(fx * ry + rx * fy) / vol
    stress[f, 0, 1] += sxy
    stress[f, 1, 0] += sxy


@numba.njit(cache=True, error_model="numpy")
def _accumulate_forces(lo, hi, pair, cx, cy, pair_i, pair_j, shift_x, shift_y, n_floes, x, y, h, floe_area,
                       region_f, region_torque, force_x, force_y, torque, stress):
    """Add the forces of regions ``lo:hi`` onto both floes, sequentially in region order."""
    for r in range(lo, hi):
        p = pair[r]
        _add_region(pair_i[p], r, 0, pair, cx, cy, shift_x, shift_y, x, y, h, floe_area,
                    region_f, region_torque, force_x, force_y, torque, stress)
        if pair_j[p] < n_floes:
            _add_region(pair_j[p], r, 1, pair, cx, cy, shift_x, shift_y, x, y, h, floe_area,
                        region_f, region_torque, force_x, force_y, torque, stress)


_SUM_RANGES = 2  # region ranges summed apart onto the floes (see _accumulate_ranges)
_SUM_MIN_REGIONS = 1024  # regions below which the accumulation is the sequential loop
_SUM_MIN_FLOES = 512  # floes below which likewise


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _accumulate_ranges(pair, cx, cy, pair_i, pair_j, shift_x, shift_y, n_floes, x, y, h, floe_area,
                       region_f, region_torque, force_x, force_y, torque, stress):
    """:func:`_accumulate_forces` on ``_SUM_RANGES`` equal ranges of regions, each summed in region
    order into its own per-floe buffers (in parallel), then added onto the floes range by range.

    The sums' association depends only on the number of regions, never on the thread count: one
    thread runs the same ranges in turn, so the bits are the same for any ``run.threads``.  (A
    per-floe list of regions would keep the sequential loop's bits too, but building it and
    gathering through it cost more than the sequential loop.)"""
    n_reg = pair.shape[0]
    size = (n_reg + _SUM_RANGES - 1) // _SUM_RANGES
    part_x = np.empty((_SUM_RANGES, n_floes))
    part_y = np.empty((_SUM_RANGES, n_floes))
    part_t = np.empty((_SUM_RANGES, n_floes))
    part_s = np.empty((_SUM_RANGES, n_floes, 2, 2))
    for c in numba.prange(_SUM_RANGES):
        px_, py_, pt_, ps_ = part_x[c], part_y[c], part_t[c], part_s[c]
        px_[:] = 0.0
        py_[:] = 0.0
        pt_[:] = 0.0
        ps_[:] = 0.0
        _accumulate_forces(c * size, min((c + 1) * size, n_reg), pair, cx, cy, pair_i, pair_j, shift_x, shift_y,
                           n_floes, x, y, h, floe_area, region_f, region_torque, px_, py_, pt_, ps_)
    for f in numba.prange(n_floes):
        for c in range(_SUM_RANGES):
            force_x[f] += part_x[c, f]
            force_y[f] += part_y[c, f]
            torque[f] += part_t[c, f]
            for a in range(2):
                for b in range(2):
                    stress[f, a, b] += part_s[c, f, a, b]


@numba.njit(cache=True, error_model="numpy")
def _contact_keys_kernel(lo, hi, pair, pair_i, pair_j, shift_x, shift_y, n_floes, ids, x, y,
                         periodic_x, periodic_y, width, height, keys):
    """Rows ``(lo, hi, tag)`` of :meth:`Collision._contact_keys` for regions ``lo:hi`` (regions grouped
    by pair; each row depends only on its own region and the up to 15 before it)."""
    for r in range(lo, hi):
        p = pair[r]
        ordinal = 0
        while ordinal < 15 and r - ordinal > 0 and pair[r - ordinal - 1] == p:
            ordinal += 1
        i = pair_i[p]
        j = pair_j[p]
        id_i = ids[i]
        image_x = 0
        image_y = 0
        if j < n_floes:
            id_j = ids[j]
            # No shift and centres within a quarter period: both quotients round to 0, exactly
            # (the usual interior contact; the divisions are most of this kernel's time).
            if periodic_x and not (shift_x[p] == 0.0 and abs(x[i] - x[j]) < 0.25 * width):
                image_x = np.int64(np.rint(shift_x[p] / width) - np.rint((x[i] - x[j]) / width))
            if periodic_y and not (shift_y[p] == 0.0 and abs(y[i] - y[j]) < 0.25 * height):
                image_y = np.int64(np.rint(shift_y[p] / height) - np.rint((y[i] - y[j]) / height))
        else:
            id_j = -1 - (j - n_floes)
        sign = 1
        if j < n_floes and id_j < id_i:
            keys[r, 0] = id_j
            keys[r, 1] = id_i
            sign = -1
        else:
            keys[r, 0] = id_i
            keys[r, 1] = id_j
        keys[r, 2] = ((sign * image_x + 512) * 1024 + sign * image_y + 512) * 16 + ordinal


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _contact_keys_chunks(n_chunks, pair, pair_i, pair_j, shift_x, shift_y, n_floes, ids, x, y,
                         periodic_x, periodic_y, width, height, keys):
    for c in numba.prange(n_chunks):
        _contact_keys_kernel(c * _REGION_CHUNK, min((c + 1) * _REGION_CHUNK, pair.shape[0]), pair, pair_i, pair_j,
                             shift_x, shift_y, n_floes, ids, x, y, periodic_x, periodic_y, width, height, keys)


@numba.njit(cache=True, error_model="numpy")
def _circles_overlap(lo, hi, x, y, r, pair_i, pair_j, shift_x, shift_y, within):
    """``within[k]`` for pairs ``lo:hi``: do the circles ``r`` of i and of j's image overlap (the broad
    phase's exact test); returns how many do."""
    m = 0
    for k in range(lo, hi):
        a = pair_i[k]
        b = pair_j[k]
        dx = x[b] + shift_x[k] - x[a]
        dy = y[b] + shift_y[k] - y[a]
        rr = r[a] + r[b]
        within[k] = dx * dx + dy * dy < rr * rr
        m += within[k]
    return m


@numba.njit(cache=True, error_model="numpy")
def _split_rows(lo, hi, within, a, b, pair_i, pair_j, shift_x, shift_y, wi, wj, wx, wy, bi, bj, bx, by):
    """Pairs ``lo:hi`` copied, in order, to the overlapping rows from ``a`` and the others from ``b``."""
    for k in range(lo, hi):
        if within[k]:
            wi[a] = pair_i[k]
            wj[a] = pair_j[k]
            wx[a] = shift_x[k]
            wy[a] = shift_y[k]
            a += 1
        else:
            bi[b] = pair_i[k]
            bj[b] = pair_j[k]
            bx[b] = shift_x[k]
            by[b] = shift_y[k]
            b += 1


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _split_by_circles_chunks(n_chunks, x, y, r, pair_i, pair_j, shift_x, shift_y):
    """:func:`_split_by_circles` on chunks of ``_PAIR_CHUNK`` pairs: each chunk counts, then copies to
    its offsets (the prefix of the counts in chunk order): the serial split's arrays."""
    n = pair_i.shape[0]
    within = np.empty(n, dtype=np.bool_)
    count = np.empty(n_chunks, np.int64)
    for c in numba.prange(n_chunks):
        count[c] = _circles_overlap(c * _PAIR_CHUNK, min((c + 1) * _PAIR_CHUNK, n), x, y, r, pair_i, pair_j,
                                    shift_x, shift_y, within)
    first = np.empty(n_chunks + 1, np.int64)
    first[0] = 0
    for c in range(n_chunks):
        first[c + 1] = first[c] + count[c]
    m = first[n_chunks]
    wi, wj, wx, wy = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m), np.empty(m)
    bi, bj, bx, by = np.empty(n - m, np.int64), np.empty(n - m, np.int64), np.empty(n - m), np.empty(n - m)
    for c in numba.prange(n_chunks):
        lo = c * _PAIR_CHUNK
        _split_rows(lo, min(lo + _PAIR_CHUNK, n), within, first[c], lo - first[c], pair_i, pair_j, shift_x, shift_y,
                    wi, wj, wx, wy, bi, bj, bx, by)
    return (wi, wj, wx, wy), (bi, bj, bx, by)


@numba.njit(cache=True, error_model="numpy")
def _split_serial(x, y, r, pair_i, pair_j, shift_x, shift_y):
    """:func:`_split_by_circles` in one pass over the pairs."""
    n = pair_i.shape[0]
    within = np.empty(n, dtype=np.bool_)
    m = _circles_overlap(0, n, x, y, r, pair_i, pair_j, shift_x, shift_y, within)
    wi, wj, wx, wy = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m), np.empty(m)
    bi, bj, bx, by = np.empty(n - m, np.int64), np.empty(n - m, np.int64), np.empty(n - m), np.empty(n - m)
    _split_rows(0, n, within, 0, 0, pair_i, pair_j, shift_x, shift_y, wi, wj, wx, wy, bi, bj, bx, by)
    return (wi, wj, wx, wy), (bi, bj, bx, by)


_SPLIT_BY_CIRCLES = Launcher(serial=_split_serial, parallel=_split_by_circles_chunks, chunk=_PAIR_CHUNK,
                             min_items=_PAIR_PARALLEL_MIN)


def _split_by_circles(x, y, r, pair_i, pair_j, shift_x, shift_y):
    """The pairs whose circles ``r`` overlap and the others, each in input order:
    ``(i, j, shift_x, shift_y)`` twice (one pass instead of eight NumPy selections; chunks in
    parallel when that pays)."""
    return _SPLIT_BY_CIRCLES(pair_i.shape[0], x, y, r, pair_i, pair_j, shift_x, shift_y)


@numba.njit(cache=True, error_model="numpy")
def _same_floats(a, b):
    """Bit-for-bit equality of two float arrays of one length (NaN never equal, as ``np.array_equal``)."""
    if a.shape[0] != b.shape[0]:
        return False
    for k in range(a.shape[0]):
        if a[k] != b[k]:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _approach_bound_kernel(pair_i, pair_j, shift_x, shift_y, skip, x, y, u, v, omega, rmax, h, area, mass,
                           E, safety):
    """Smallest ``safety / sqrt(K chord (1/m_i + 1/m_j))`` over the floe pairs not ``skip``ped that
    close (centre-line approach speed plus the rim speeds of spin > 0), ``chord = 2 min(r_max)``,
    and the pair that has it (the first such); ``(inf, -1)`` if none (see
    :meth:`Collision._approach_bound`)."""
    bound = np.inf
    best = -1
    for k in range(pair_i.shape[0]):
        if skip[k]:
            continue
        i = pair_i[k]
        j = pair_j[k]
        dx = x[j] + shift_x[k] - x[i]
        dy = y[j] + shift_y[k] - y[i]
        dist = max(math.hypot(dx, dy), 1e-300)
        closing = -((u[j] - u[i]) * dx + (v[j] - v[i]) * dy) / dist \
            + abs(omega[i]) * rmax[i] + abs(omega[j]) * rmax[j]
        if not closing > 0:
            continue
        hi = h[i]
        hj = h[j]
        K = E * hi * hj / (hi * math.sqrt(area[j]) + hj * math.sqrt(area[i]))
        chord = 2 * min(rmax[i], rmax[j])
        inv_mass = 1 / mass[i] + 1 / mass[j]
        b = safety / math.sqrt(K * chord * inv_mass)
        if b < bound:
            bound = b
            best = k
    return bound, best


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _approach_bound_chunks(n_chunks, pair_i, pair_j, shift_x, shift_y, skip, x, y, u, v, omega, rmax, h, area,
                           mass, E, safety):
    """:func:`_approach_bound_kernel` on chunks of ``_PAIR_CHUNK`` pairs, then the smallest (the
    first of equal ones, as the serial kernel)."""
    n = pair_i.shape[0]
    best = np.empty(n_chunks)
    where = np.empty(n_chunks, dtype=np.int64)
    for c in numba.prange(n_chunks):
        lo = c * _PAIR_CHUNK
        hi = min(lo + _PAIR_CHUNK, n)
        b, k = _approach_bound_kernel(pair_i[lo:hi], pair_j[lo:hi], shift_x[lo:hi], shift_y[lo:hi], skip[lo:hi],
                                      x, y, u, v, omega, rmax, h, area, mass, E, safety)
        best[c] = b
        where[c] = lo + k if k >= 0 else -1
    bound = np.inf
    first = -1
    for c in range(n_chunks):
        if best[c] < bound:
            bound = best[c]
            first = where[c]
    return bound, first


_APPROACH_BOUND = Launcher(serial=_approach_bound_kernel, parallel=_approach_bound_chunks, chunk=_PAIR_CHUNK,
                           min_items=_PAIR_PARALLEL_MIN)


def _approach_bound_of(pair_i, pair_j, shift_x, shift_y, skip, *args):
    return _APPROACH_BOUND(pair_i.shape[0], pair_i, pair_j, shift_x, shift_y, skip, *args)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _suspect_contacts_chunks(n_chunks, pair, area, pair_i, pair_j, n_floes, floe_area, fraction, pair_gx, pair_gy,
                             pair_area, bad, deep):
    """:func:`_suspect_contacts` on ``n_chunks`` slices of the regions and of the pairs."""
    n_regions = pair.shape[0]
    n_pairs = pair_area.shape[0]
    region_step = (n_regions + n_chunks - 1) // n_chunks
    pair_step = (n_pairs + n_chunks - 1) // n_chunks
    found = np.zeros(n_chunks, dtype=np.bool_)
    for c in numba.prange(n_chunks):
        r0 = min(c * region_step, n_regions)
        r1 = min(r0 + region_step, n_regions)
        p0 = min(c * pair_step, n_pairs)
        p1 = min(p0 + pair_step, n_pairs)
        found[c] = _suspect_contacts(pair[r0:r1], area[r0:r1], pair_i, pair_j, n_floes, floe_area, fraction,
                                     pair_gx[p0:p1], pair_gy[p0:p1], pair_area[p0:p1], bad[r0:r1], deep[p0:p1])
    return found.any()


@numba.njit(cache=True, error_model="numpy")
def _suspect_contacts(pair, area, pair_i, pair_j, n_floes, floe_area, fraction, pair_gx, pair_gy, pair_area,
                      bad, deep):
    """Mark regions larger than ``fraction`` of the smaller floe (``bad``) and pairs whose
    total overlap exceeds their squared chord ``|g|²`` (``deep``); True if any is marked."""
    found = False
    for r in range(pair.shape[0]):
        p = pair[r]
        smaller = floe_area[pair_i[p]]
        if pair_j[p] < n_floes:
            smaller = min(smaller, floe_area[pair_j[p]])
        bad[r] = area[r] > fraction * smaller
        found |= bad[r]
    for p in range(pair_area.shape[0]):
        deep[p] = pair_area[p] > 0 and pair_area[p] > pair_gx[p] * pair_gx[p] + pair_gy[p] * pair_gy[p]
        found |= deep[p]
    return found


_FLOE_CHUNK = 256  # floes per parallel chunk of the per-floe passes
_FLOE_PARALLEL_MIN = 2048  # floes below which they run serially


@numba.njit(cache=True, error_model="numpy")
def _rim_travel_range(lo, hi, u, v, omega, rmax, dt, out):
    for k in range(lo, hi):
        g = (math.hypot(u[k], v[k]) + abs(omega[k]) * rmax[k]) * dt
        out[k] = g if math.isfinite(g) else 0.0


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _rim_travel_chunks(n_chunks, u, v, omega, rmax, dt, out):
    n = u.shape[0]
    for c in numba.prange(n_chunks):
        _rim_travel_range(c * _FLOE_CHUNK, min((c + 1) * _FLOE_CHUNK, n), u, v, omega, rmax, dt, out)


_RIM_TRAVEL = Launcher(serial_range=_rim_travel_range, parallel=_rim_travel_chunks, chunk=_FLOE_CHUNK,
                       min_items=_FLOE_PARALLEL_MIN)


def _rim_travel(u, v, omega, rmax, dt):
    """``(|U| + |omega| r_max) dt`` per floe, 0 where not finite (one pass: the NumPy expression's numbers)."""
    out = np.empty(u.shape[0])
    _RIM_TRAVEL(u.shape[0], u, v, omega, rmax, dt, out)
    return out


_REGION_FORCES = Launcher(serial_range=_region_forces, parallel=_region_forces_chunks, chunk=_REGION_CHUNK,
                          min_items=_REGION_PARALLEL_MIN)
_CONTACT_KEYS = Launcher(serial_range=_contact_keys_kernel, parallel=_contact_keys_chunks, chunk=_REGION_CHUNK,
                         min_items=_REGION_PARALLEL_MIN)
_SUSPECT_CONTACTS = Launcher(serial=_suspect_contacts, parallel=_suspect_contacts_chunks, chunk=_REGION_CHUNK,
                             min_items=_REGION_PARALLEL_MIN)


@numba.njit(cache=True, error_model="numpy")
def _touching_pairs(pair, n_pairs):
    """Mask of the pairs that have at least one overlap region."""
    touching = np.zeros(n_pairs, dtype=np.bool_)
    for r in range(pair.shape[0]):
        touching[pair[r]] = True
    return touching


class Collision(Plugin):
    """Contact forces between floes, against walls and against coasts."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("_spring", "pathological_count", "deep_count", "unstable_dt_steps", "force_steps",
             "_last_counted_step", "_last_unstable_step", "min_contact_dt", "_step_limit", "_previous_dt")

    provides = (Contacts,)
    writes = (STRESS,)

    @dataclass
    class Params:
        E: float = param(5e7, "Pa, Young's modulus")
        nu: float = param(0.3, "Poisson's ratio (G = E / (2 (1 + nu)))")
        mu: float = param(0.25, "friction coefficient")
        friction: str = param("spring", "spring (incremental, Cundall-Strack; stable, dt-converged) | paper (eq. 6-8 "
                              "explicit: chatters, for fidelity) | capped (eq. 6 with the coefficient capped at "
                              "C m_t/dt) | none")
        min_overlap_area: float = param(0.0, "m², smaller overlap regions exert no force")
        pathological_fraction: float = param(0.5, "overlap region area / smaller floe area that counts as pathological")
        on_pathological: str = param("warn", "warn | error")
        stable_dt_safety: float = param(0.3, "C in dt <= C sqrt(m_eff / (K c)), m_eff the contact's effective mass")
        damping: float = param(0.0, "normal dashpot, fraction of critical damping of each contact "
                               "(0: elastic, as the paper)")
        on_unstable_dt: str = param("warn", "warn | error")
        wall_thickness: Optional[float] = param(None, "m, slab depth of walls (null: the domain size)")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if not p.E > 0:
            raise ConfigError(f"E: Young's modulus must be positive, got {p.E}")
        if not -1.0 < p.nu < 0.5:
            raise ConfigError(f"nu: Poisson's ratio must be in (-1, 0.5), got {p.nu}")
        if p.mu < 0:
            raise ConfigError(f"mu: must be >= 0, got {p.mu}")
        for name, allowed in (("friction", FRICTIONS), ("on_pathological", ACTIONS), ("on_unstable_dt", ACTIONS)):
            if getattr(p, name) not in allowed:
                raise ConfigError(f"{name}: must be one of {allowed}, got {getattr(p, name)!r}")
        if not 0 < p.pathological_fraction <= 1:
            raise ConfigError(f"pathological_fraction: must be in (0, 1], got {p.pathological_fraction}")
        if not p.stable_dt_safety > 0:
            raise ConfigError(f"stable_dt_safety: must be positive, got {p.stable_dt_safety}")
        if not (p.damping >= 0 and math.isfinite(p.damping)):
            raise ConfigError(f"damping: the fraction of critical damping must be >= 0, got {p.damping}")
        self.G = p.E / (2 * (1 + p.nu))
        self._shapes = ShapeCache()  # convexity, convex pieces, cell size: rebuilt only for changed floes
        self._spring = {}
        self.pathological_count = 0
        self.deep_count = 0
        self.unstable_dt_steps = 0
        self.force_steps = 0
        self._last_counted_step = None
        self._last_unstable_step = None
        self._unstable_log = RateLimitedLog(log)
        self._pathological_log = RateLimitedLog(log)
        self._deep_log = RateLimitedLog(log)
        self.contacts = None  # the Contacts product (made with the obstacles, see make_products)
        self._cached_contacts = None
        self._no_obstacles = None
        self.min_contact_dt = math.inf
        self._step_limit = _NO_LIMIT  # smallest contact bound of the latest step's force evaluations
        self._previous_dt = None  # s, the (sub-)step that ended at the latest force evaluation

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [FieldSpec(STRESS, "Pa", "floe stress tensor from contacts this step (eq. 9)", shape=(2, 2))]

    def make_products(self, simulation):
        """The :class:`~floesim.products.Contacts` this process updates at each force evaluation."""
        self.obstacles = simulation.obstacles.with_wall_depth(self.params.wall_thickness)
        self.contacts = Contacts(self.obstacles)
        return {Contacts: self.contacts}

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.domain = simulation.domain
        self._auto_substeps = simulation.substeps.auto
        self._headroom = simulation.substeps.headroom
        self.ice_density = simulation.state.ice_density
        floes = simulation.core.floes
        if getattr(simulation, "floes_from_config", False) and not floes.allow_overlap:
            self._refuse_violent_start(simulation.state, simulation.core.run.max_speed, floes.source)

    # ------------------------------------------------------- start-up check
    def _refuse_violent_start(self, state, max_speed, source):
        """Raise :class:`~floesim.errors.FloeError` if an initial overlap would throw its floes
        faster than ``max_speed`` (m/s), naming the floes, the overlap and the speed.

        An overlap of area ``A`` across an effective chord ``L`` (the pair's overlap-area
        gradient) stores the elastic energy of the Winkler bed, ``U = K A² / (2 L)``; released,
        it gives the pair the relative speed ``w = sqrt(2 U / m_red)`` (``m_red`` the reduced
        mass; a wall or coast: the floe's mass) and the lighter floe ``w m_other / (m_i + m_j)``.
        For two equal square floes of side ``s`` overlapping by a depth ``d`` that is
        ``(d / s) sqrt(E / rho) / 2``: 11.7 m/s at 10 % with E = 5e7 Pa, while the instability
        guard stops a run at ``run.max_speed`` (10 m/s).  Drag and rotation only lower it.
        """
        speed, i, j, fraction = self._release_speeds(state)
        bad = np.flatnonzero(speed > max_speed)
        if not bad.size:
            return
        bad = bad[np.argsort(-speed[bad], kind="stable")]
        noun, where = ("feature", f"{source}: ") if source else ("floe", "floes: generated ")
        names = self._obstacle_names()
        pairs = "; ".join(
            (f"{noun}s {state.id[i[k]]} and {state.id[j[k]]}" if j[k] < state.n
             else f"{noun} {state.id[i[k]]} and {names[j[k] - state.n]}")
            + f" overlap by {fraction[k]:.0%} of the smaller floe's area ({speed[k]:.3g} m/s)" for k in bad[:5])
        raise floesim.FloeError(
            f"{where}{pairs}{' ...' if bad.size > 5 else ''}: at start, the elastic energy of such an overlap "
            f"(collision.E = {self.params.E:g} Pa) throws the floes apart faster than run.max_speed = "
            f"{max_speed:g} m/s and the run stops as unstable; separate the floes, or set floes.allow_overlap=true "
            f"to start anyway")

    def _release_speeds(self, state):
        """Per touching pair of the state: the speed (m/s) its overlap's elastic energy would give
        the faster of its floes, the rows ``i, j`` (``j >= state.n``: an obstacle) and the overlap
        area over the smaller floe's area (see :meth:`_refuse_violent_start`)."""
        empty = (np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
        if state.n == 0:
            return empty
        regions, pairs, _, _ = self._find_contacts(state)
        n_pairs = pairs[0].shape[0]
        if regions.n_regions == 0:
            return empty
        gx, gy, area = np.empty(n_pairs), np.empty(n_pairs), np.empty(n_pairs)
        _launch_pair_normals(regions.pair, n_pairs, regions.edge_nx, regions.edge_ny, regions.edge_jx,
                             regions.edge_jy, regions.area, gx, gy, area)
        touching = _touching_pairs(regions.pair, n_pairs)
        i, j = pairs[0][touching], pairs[1][touching]
        A, chord = area[touching], np.hypot(gx[touching], gy[touching])
        floe = j < state.n
        jf = np.where(floe, j, 0)
        h_i, r_i, m_i = state.h[i], np.sqrt(state.area[i]), state.mass[i]
        h_j, r_j, m_j = state.h[jf], np.sqrt(state.area[jf]), state.mass[jf]
        E = self.params.E
        K = np.where(floe, E * h_i * h_j / (h_i * r_j + h_j * r_i), E * h_i / r_i)
        energy = K * A * A / (2 * np.maximum(chord, 1e-300))
        m_red = np.where(floe, m_i * m_j / (m_i + m_j), m_i)
        relative = np.sqrt(2 * energy / m_red)
        speed = np.where(floe, relative * np.maximum(m_i, m_j) / (m_i + m_j), relative)
        smaller = np.where(floe, np.minimum(state.area[i], state.area[jf]), state.area[i])
        return speed, i, j, A / smaller

    def _obstacle_names(self):
        """Names of the obstacles in :meth:`_obstacle_pairs` order: the walls, then the coast polygons."""
        return self.obstacles.names()

    # ------------------------------------------------------------ obstacles
    def _obstacle_pairs(self, state, n_floes, r=None):
        """Floe–obstacle candidates: (floe, obstacle index), obstacle polygons and velocities
        (``r``: bounding radii to use, default ``state.rmax``)."""
        if self._no_obstacles is not None:
            return self._no_obstacles  # (side types and coasts do not change during a run)
        d = self.domain
        obstacles = self.obstacles
        slabs, vel = obstacles.walls()
        n_coast = obstacles.n_coast
        if not slabs and not n_coast:
            # No obstacles (a periodic or open domain without coast): the same empty answer every step.
            if self._no_obstacles is None:
                empty = np.zeros(0, dtype=np.int64)
                self._no_obstacles = (empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                                      np.zeros(1, np.int64), np.zeros((0, 2)), np.zeros(0, dtype=bool))
            return self._no_obstacles
        x, y = state.x, state.y
        r = state.rmax if r is None else r
        fi, oj, sx, sy = [], [], [], []
        ox, oy, counts = [], [], []
        for k, (side, (a, b, c, e)) in enumerate(slabs):
            near = {"north": y + r > d.y1, "south": y - r < d.y0, "east": x + r > d.x1, "west": x - r < d.x0}[side]
            rows = np.flatnonzero(near)
            fi.append(rows)
            oj.append(np.full(rows.size, k, dtype=np.int64))
            sx.append(np.zeros(rows.size))
            sy.append(np.zeros(rows.size))
            ox.append(np.array([a, c, c, a]))
            oy.append(np.array([b, b, e, e]))
            counts.append(4)
        n_slabs = len(slabs)
        cvel = np.zeros((n_coast, 2))
        if n_coast:
            f, o, csx, csy = candidate_obstacle_pairs(
                x, y, r, obstacles.coast_cx, obstacles.coast_cy, obstacles.coast_r,
                domain=(d.x0, d.x1, d.y0, d.y1), periodic_x=d.periodic_x, periodic_y=d.periodic_y)
            fi.append(f)
            oj.append(o + n_slabs)
            sx.append(csx)
            sy.append(csy)
            ox.append(obstacles.coast_x)
            oy.append(obstacles.coast_y)
            counts.extend(np.diff(obstacles.coast_offsets))
        velocities = np.concatenate([np.asarray(vel, dtype=float).reshape(-1, 2), cvel])
        convex = np.concatenate([np.ones(n_slabs, dtype=bool), obstacles.coast_convex])
        if not fi:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(1, np.int64), \
                velocities, convex
        offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
        return (np.concatenate(fi), np.concatenate(oj) + n_floes, np.concatenate(sx), np.concatenate(sy),
                np.concatenate(ox) if ox else np.zeros(0), np.concatenate(oy) if oy else np.zeros(0),
                offsets, velocities, convex)

    # --------------------------------------------------------------- forces
    def _find_contacts(self, state, grow=None):
        """Overlap regions of all floe–floe (ghosts included) and floe–obstacle candidate pairs.

        ``grow`` (m per floe, or None): the broad phase runs with the bounding
        circles grown by it, and the floe pairs whose grown circles overlap but
        whose bounding circles do not are returned too, as ``(i, j, shift_x,
        shift_y)`` (for the approach bound; one broad phase serves both).  The
        contact pairs are the same either way; only their order may differ."""
        n = state.n
        d = self.domain
        px, py = state.world_vertices()
        shapes = self._shapes
        shapes.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
        r = state.rmax if grow is None else state.rmax + grow
        pi, pj, sx, sy = candidate_pairs(state.x, state.y, r, domain=(d.x0, d.x1, d.y0, d.y1),
                                         periodic_x=d.periodic_x, periodic_y=d.periodic_y, cell_size=shapes.cell_size)
        approaching = None
        if grow is not None:
            (pi, pj, sx, sy), approaching = _split_by_circles(state.x, state.y, state.rmax, pi, pj, sx, sy)
        fi, oj, osx, osy, ox, oy, ooff, ovel, oconvex = self._obstacle_pairs(state, n)
        # One polygon list: floes, then obstacles (walls, coasts).
        all_x = np.concatenate((px, ox)) if ox.size else px
        all_y = np.concatenate((py, oy)) if oy.size else py
        offsets = np.concatenate((state.offsets, state.offsets[-1] + ooff[1:])) if ooff.size > 1 else state.offsets
        if fi.size:
            pairs = (np.concatenate((pi, fi)), np.concatenate((pj, oj)), np.concatenate((sx, osx)),
                     np.concatenate((sy, osy)))
        else:
            pairs = (pi, pj, sx, sy)
        convex = np.concatenate((shapes.is_convex, oconvex[:len(offsets) - 1 - n])) if len(offsets) - 1 > n \
            else shapes.is_convex
        regions = overlap_regions(all_x, all_y, offsets, *pairs, is_convex=convex, decomposition=shapes.decomposition,
                                  min_area=self.params.min_overlap_area)
        return regions, pairs, ovel, approaching

    def _forces(self, state, dt, regions, pairs, ovel, tangential, force_x=None, force_y=None, torque=None,
                stress=None, bound_only=False, dt_before=None):
        """Run the contact kernels; return per-region (force, normal, stable dt) and per-pair
        (area gradient x, y; total area).

        ``bound_only``: only the stable step of each region (``tangential`` and the
        accumulators are not used; the force, normal and torque arrays are empty).

        The kernel writes every row of its outputs, so they are not zeroed first (at 16 000
        floes zeroing them was 1.8 ms per step, serial)."""
        nreg = regions.n_regions
        n_pairs = pairs[0].shape[0]
        pair_gx, pair_gy, pair_area = np.empty(n_pairs), np.empty(n_pairs), np.empty(n_pairs)
        rows = 0 if bound_only else nreg
        region_f = np.empty((rows, 4))
        region_n = np.empty((rows, 2))
        region_dt = np.empty(nreg)
        region_torque = np.empty((rows, 2))
        if tangential is None:
            tangential = np.empty(rows)
        _launch_pair_normals(regions.pair, n_pairs, regions.edge_nx, regions.edge_ny, regions.edge_jx,
                             regions.edge_jy, regions.area, pair_gx, pair_gy, pair_area)
        args = (regions.pair, regions.area, regions.cx, regions.cy, regions.chord, pair_gx, pair_gy, *pairs, state.n,
                state.x, state.y, state.u, state.v, state.omega, state.h, np.sqrt(state.area), 1.0 / state.mass,
                state.inertia, ovel[:, 0].copy(), ovel[:, 1].copy(),
                self.params.E, self.G, self.params.mu, dt, dt if dt_before is None else dt_before,
                FRICTIONS.index(self.params.friction),
                tangential, self.params.stable_dt_safety, self.params.damping, bound_only,
                region_f, region_n, region_dt, region_torque)
        _REGION_FORCES(nreg, *args)
        if not bound_only:
            args = (regions.pair, regions.cx, regions.cy, *pairs, state.n, state.x, state.y, state.h, state.area,
                    region_f, region_torque, force_x, force_y, torque, stress)
            # By size alone, never by thread count: the two sum in different orders.
            if nreg >= _SUM_MIN_REGIONS and state.n >= _SUM_MIN_FLOES:
                _accumulate_ranges(*args)
            else:
                _accumulate_forces(0, nreg, *args)
        return region_f, region_n, region_dt, (pair_gx, pair_gy, pair_area)

    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        stress = state.fields[STRESS]
        stress[:] = 0.0
        if state.n == 0:
            self.contacts.clear()
            return
        regions, pairs, ovel, _ = self._contacts_for(state)
        self._cached_contacts = None
        pair_i, pair_j = pairs[0], pairs[1]
        tangential = self._spring_history(state, regions, *pairs)
        dt_before = clock.dt if self._previous_dt is None else self._previous_dt
        self._previous_dt = clock.dt
        region_f, region_n, region_dt, pair_grad = self._forces(state, clock.dt, regions, pairs, ovel, tangential,
                                                                state.force_x, state.force_y, state.torque, stress,
                                                                dt_before=dt_before)
        if self.params.friction == "spring":
            self._store_spring(tangential)
        self.contacts.update(regions, pair_i, pair_j, pairs[2], pairs[3], region_f, region_n)
        self.contacts.cell_size = self._shapes.cell_size
        step = clock.iteration + 1
        new_step = step != self._last_counted_step
        self._last_counted_step = step
        self.force_steps += new_step
        self._check_pathological(state, regions, pair_i, pair_j, state.n, clock, pair_grad)
        limit = self._contact_limit(state, regions, pairs, region_dt, " in the previous step") \
            if regions.n_regions else _NO_LIMIT
        self.min_contact_dt = limit.dt
        if new_step or self._step_limit is None or limit.dt < self._step_limit.dt:
            self._step_limit = limit
        if clock.dt > self.min_contact_dt:
            self._unstable_dt(state, clock, regions, pair_i, pair_j, region_dt, step != self._last_unstable_step)
            self._last_unstable_step = step

    def _contact_keys(self, state, regions, pair_i, pair_j, shift_x, shift_y):
        """Three int64 columns per region that persist while a contact lasts.

        (smaller floe id, larger floe id or ``-1 - k`` for obstacle k, relative
        image and the region's ordinal within its pair).  The relative image is
        the ghost shift counted from the minimum image of the pair
        (``shift/L − round((x_i − x_j)/L)`` per periodic direction): when a floe's
        centroid wraps through a periodic side, shift and minimum image change
        together, so the contact keeps its key (and its spring history).  It is
        0 unless floes are comparable in size with the domain.  Ids are not
        packed into one integer, so no two contacts alias whatever the ids.
        """
        d = self.domain
        keys = np.empty((regions.n_regions, 3), dtype=np.int64)
        args = (regions.pair, pair_i, pair_j, shift_x, shift_y, state.n, state.id, state.x, state.y,
                d.periodic_x, d.periodic_y, float(d.width), float(d.height), keys)
        _CONTACT_KEYS(regions.n_regions, *args)
        return keys

    def _spring_history(self, state, regions, pair_i, pair_j, shift_x, shift_y):
        """Previous tangential displacement of each region's contact (0 for a new contact)."""
        if self.params.friction != "spring":
            return np.zeros(regions.n_regions)
        keys = self._contact_keys(state, regions, pair_i, pair_j, shift_x, shift_y)
        old_keys, old_values = self._spring.get("keys"), self._spring.get("values")
        if old_keys is not None:
            tangential = carry_values(keys, old_keys, old_values)
        else:
            tangential = np.zeros(regions.n_regions)
        self._spring_keys = keys
        return tangential

    def _store_spring(self, tangential):
        self._spring = {"keys": self._spring_keys, "values": tangential.copy()}

    def _check_pathological(self, state, regions, pair_i, pair_j, n, clock, pair_grad):
        """Count (and log, or stop on) two kinds of suspect contact.

        *pathological*: a region larger than ``pathological_fraction`` of the
        smaller floe (one floe deep inside the other);  *deep*: a pair whose
        penetration depth ``A/|g|`` (total overlap over its effective chord
        ``|g|``, the length of the summed area gradient) exceeds ``|g|`` itself —
        a floe wedged into a gap narrower than itself, or a sharp corner driven
        far in, where the overlap model is outside its range.
        """
        if regions.n_regions == 0:
            return
        gx, gy, pair_area = pair_grad
        bad = np.empty(regions.n_regions, dtype=np.bool_)
        deep = np.empty(pair_area.size, dtype=np.bool_)
        args = (regions.pair, regions.area, pair_i, pair_j, n, state.area, self.params.pathological_fraction, gx, gy,
                pair_area, bad, deep)
        if not _SUSPECT_CONTACTS(regions.n_regions, *args):
            return  # the usual case: nothing to count or name
        i = pair_i[regions.pair]
        j = pair_j[regions.pair]
        floe_j = j < n
        deep_pairs = np.flatnonzero(deep)
        if deep_pairs.size:
            self.deep_count += int(deep_pairs.size)
            ids = sorted(set(state.id[pair_i[deep_pairs]].tolist())
                         | set(state.id[pair_j[deep_pairs][pair_j[deep_pairs] < n]].tolist()))
            self._deep_log.warn(clock.iteration + 1, "step %d: %d contact(s) penetrate deeper than they are wide "
                                "(wedged floes or sharp corners; floes %s)", clock.iteration + 1, deep_pairs.size,
                                ids[:10])
        if bad.any():
            count = int(bad.sum())
            self.pathological_count += count
            ids = sorted(set(state.id[i[bad]].tolist()) | set(state.id[j[bad & floe_j]].tolist()))
            message = (f"step {clock.iteration + 1}: {count} contact(s) overlap more than "
                       f"{self.params.pathological_fraction:g} of the smaller floe (floes {ids[:10]})")
            if self.params.on_pathological == "error":
                raise InstabilityError(message + "; stopped by collision.on_pathological=error "
                                       "(collision.on_pathological=warn counts them and goes on)",
                                       step=clock.iteration + 1, time=clock.time, floe_ids=ids)
            self._pathological_log.warn(clock.iteration + 1, "%s", message)

    def _unstable_dt(self, state, clock, regions, pair_i, pair_j, region_dt, new_step):
        self.unstable_dt_steps += new_step
        r = int(np.argmin(region_dt))
        i = pair_i[regions.pair[r]]
        j = pair_j[regions.pair[r]]
        who = f"floes {state.id[i]} and {state.id[j]}" if j < state.n else f"floe {state.id[i]} and a boundary"
        if self._auto_substeps:
            # The sub-step met the bound of the step's start; the contact stiffened within the step.
            remedy = (f"run.substeps=auto met the bound of the step's start; lower run.substeps_headroom "
                      f"(now {self._headroom:g}) to leave more room for contacts that stiffen within a step")
        else:
            remedy = "lower run.dt or use run.substeps=auto"
        message = (f"step {clock.iteration + 1}: time step {clock.dt:g} s exceeds the contact-stable bound "
                   f"{region_dt[r]:.3g} s ({who}); {remedy}")
        if self.params.on_unstable_dt == "error":
            raise InstabilityError(message, step=clock.iteration + 1, time=clock.time,
                                   floe_ids=[int(state.id[i])] + ([int(state.id[j])] if j < state.n else []))
        self._unstable_log.warn(clock.iteration + 1, "%s (%d of %d steps so far)", message, self.unstable_dt_steps,
                                self.force_steps)

    @floesim.hookimpl
    def floesim_stable_dt(self, state, clock):
        """Stable step ``C sqrt(m_eff / (K c_k))`` over the contacts of the current
        state, as a :class:`~floesim.clock.StableBound` naming the two floes (or the
        floe and the boundary) that set it; ``None`` when no floes touch.

        The contacts are found for the state as it is now (not as it was at
        the last force evaluation), so a contact about to form is seen before
        its first step; the smallest bound met during the previous step also
        counts (contacts rock); they are kept and reused by the next force evaluation
        if the floes have not moved in between, so asking costs no second
        overlap computation.
        """
        if state.n == 0:
            return None
        grow = self._approach_growth(state, clock.dt)
        regions, pairs, ovel, approaching = self._contacts_for(state, grow)
        # A contact that rocks (a floe's long edge almost flat on a wall) changes its chord, hence its
        # bound, by 10-30 % from one sub-step to the next: the smallest bound of the step just taken
        # stands for the next one too.
        limits = [self._approach_bound(state, regions, pairs, approaching, grow), self._step_limit or _NO_LIMIT]
        if regions.n_regions:
            region_dt = self._forces(state, 0.0, regions, pairs, ovel, None, bound_only=True)[2]
            limits.append(self._contact_limit(state, regions, pairs, region_dt))
        best = min(limits, key=lambda b: b.dt)
        return None if best.dt == math.inf else best

    def _contact_limit(self, state, regions, pairs, region_dt, when=""):
        """The smallest of the regions' stable steps ``region_dt`` as a ``StableBound`` naming its floes."""
        r = int(np.argmin(region_dt))
        i, j = int(pairs[0][regions.pair[r]]), int(pairs[1][regions.pair[r]])
        n = state.n
        if j < n:
            ids, what = (int(state.id[i]), int(state.id[j])), "the contact of two floes"
        else:
            boundary = "a wall" if j - n < self.obstacles.n_walls else "the coast"
            ids, what = (int(state.id[i]),), f"a floe's contact with {boundary}"
        return StableBound(float(region_dt[r]), ids, f"collision: {what}{when}", _REMEDY)

    def _approach_growth(self, state, dt):
        """Largest rim displacement ``(|U| + |ω| r_max) dt`` of each floe within the next step ``dt`` (s), in m."""
        # A non-finite velocity is the instability guard's to report, after this step.
        return _rim_travel(state.u, state.v, state.omega, state.rmax, float(dt))

    def _approach_bound(self, state, regions, pairs, approaching, grow):
        """Bound (a ``StableBound``) for contacts that may form within the next step ``clock.dt``.

        Pairs not in contact now that close (centre-line approach plus spin
        rim speeds positive) and whose bounding circles, each grown by the
        floe's largest rim speed ``|U| + |ω| r_max`` times ``dt``, overlap: a
        contact could form and deepen within the step, so its step must be
        stable from the start.  Its chord is not known yet: the largest
        possible, ``2 min(r_max)``, with the translational reduced mass (a
        lever arm would only be a guess; most contacts form edge-on), once
        the contact exists its own bound takes over.  Walls likewise (coasts:
        only once touching).

        The candidates come from the contacts' own broad phase, run with the
        grown circles (:meth:`_find_contacts`): ``approaching`` holds the pairs
        whose grown circles overlap but whose bounding circles do not; the
        candidate pairs without an overlap region are the rest.
        """
        n = state.n
        touching = _touching_pairs(regions.pair, pairs[0].size)
        E, safety = self.params.E, self.params.stable_dt_safety
        args = (state.x, state.y, state.u, state.v, state.omega, state.rmax, state.h, state.area, state.mass,
                E, safety)
        floe_pairs = np.flatnonzero(pairs[1] < n) if pairs[1].size and pairs[1][-1] >= n else slice(None)
        candidates = tuple(a[floe_pairs] for a in pairs)
        limit = _NO_LIMIT
        for found, skip in ((approaching, np.zeros(approaching[0].size, dtype=np.bool_)),
                            (candidates, touching[floe_pairs])):
            bound, k = _approach_bound_of(*found, skip, *args)
            if bound < limit.dt:
                limit = StableBound(float(bound), (int(state.id[found[0][k]]), int(state.id[found[1][k]])),
                                    "collision: two floes that may touch within the step", _REMEDY)
        r = state.rmax + grow
        fi, oj = self._obstacle_pairs(state, n, r=r)[:2]
        walls = fi[oj - n < self.obstacles.n_walls] if fi.size else fi
        if walls.size:
            walls = np.setdiff1d(walls, pairs[0][touching & (pairs[1] >= n)])
        if walls.size:
            K = E * state.h[walls] / np.sqrt(state.area[walls])
            inv_mass = 1 / state.mass[walls]
            wall_dt = safety / np.sqrt(K * 2 * state.rmax[walls] * inv_mass)
            k = int(np.argmin(wall_dt))
            if wall_dt[k] < limit.dt:
                limit = StableBound(float(wall_dt[k]), (int(state.id[walls[k]]),),
                                    "collision: a floe that may touch a wall within the step", _REMEDY)
        return limit

    def _fingerprint(self, state, grow):
        return (state.n, state.topology_version, self.domain.y0, self.domain.y1, self.domain.x0, self.domain.x1,
                state.x.copy(), state.y.copy(), state.alpha.copy(), state.shape_key.copy(), grow)

    def _contacts_for(self, state, grow=None):
        """Contacts of the current state, reusing those :meth:`floesim_stable_dt` found if the floes
        have not moved since (with ``grow``: also the approaching pairs, see :meth:`_find_contacts`)."""
        cached = self._cached_contacts
        if cached is not None and len(cached[0]) == 11:  # (a checkpoint of an older layout: recompute)
            fp = cached[0]
            now = (state.n, state.topology_version, self.domain.y0, self.domain.y1, self.domain.x0, self.domain.x1)
            if fp[:6] == now and _same_floats(fp[6], state.x) and _same_floats(fp[7], state.y) and \
                    _same_floats(fp[8], state.alpha) and np.array_equal(fp[9], state.shape_key) and \
                    (grow is None or (fp[10] is not None and _same_floats(fp[10], grow))):
                return cached[1]
        found = self._find_contacts(state, grow)
        self._cached_contacts = (self._fingerprint(state, grow), found)
        return found

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        return {STRESS: (state.fields[STRESS].copy(), {"units": "Pa", "long_name": "floe contact stress tensor"})}

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        counts = {
            "collision_force_steps": (self.force_steps, "steps on which contact forces were computed"),
            "collision_unstable_dt_steps": (self.unstable_dt_steps,
                                            "steps on which the (sub-)step exceeded the contact-stable bound"),
            "collision_pathological_contacts": (self.pathological_count,
                                                "contact regions deeper than pathological_fraction of a floe"),
            "collision_deep_contacts": (self.deep_count, "contact pairs penetrating deeper than they are wide"),
        }
        out = {name: (float(value), {"units": "1", "long_name": f"cumulative count of {text}"})
               for name, (value, text) in counts.items()}
        out["collision_min_stable_dt"] = (self.min_contact_dt, {
            "units": "s", "long_name": "contact-stable time step bound at the last force evaluation (inf: no contact)"})
        return out

    @floesim.hookimpl
    def floesim_report(self, simulation):
        lines = []
        if self.unstable_dt_steps:
            lines.append(f"dt above stable bound on {self.unstable_dt_steps} of {self.force_steps} steps")
        if self.pathological_count or self.deep_count:
            lines.append(f"{self.pathological_count} pathological and {self.deep_count} deep contacts")
        return lines

    @floesim.hookimpl
    def floesim_finalize(self, simulation):
        for limiter in (self._unstable_log, self._pathological_log, self._deep_log):
            limiter.flush()
        if simulation.writer is not None:
            simulation.writer.set_attrs(pathological_contacts=self.pathological_count,
                                        deep_contacts=self.deep_count,
                                        unstable_dt_steps=self.unstable_dt_steps,
                                        contact_force_steps=self.force_steps)


class RateLimitedLog:
    """Log a recurring warning at its first occurrence, then at most once per
    ``every`` steps, saying how many occurrences were suppressed in between."""

    def __init__(self, logger, every=1000):
        self.logger = logger
        self.every = every
        self.last_step = None
        self.suppressed = 0

    def warn(self, step, fmt, *args):
        if self.last_step is not None and step - self.last_step < self.every:
            self.suppressed += 1
            return
        note = f" [{self.suppressed} similar message(s) suppressed since step {self.last_step}]" if self.suppressed else ""
        self.logger.warning(fmt + "%s", *args, note)
        self.last_step = step
        self.suppressed = 0

    def flush(self):
        if self.suppressed:
            self.logger.warning("%d similar message(s) suppressed since step %d", self.suppressed, self.last_step)
            self.suppressed = 0
