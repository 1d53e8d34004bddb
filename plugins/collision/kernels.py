"""The numba kernels of the collision process (:mod:`floesim.plugins.collision`); not a public API.

Kernels: ``_pair_normals`` (per pair), ``_region_forces`` (per region, writes
only per-region arrays), ``_accumulate_forces`` (onto floes in region order),
``_contact_keys_kernel`` (spring-history keys, matched to the previous step's
by the exact hash join :func:`floesim.geometry.row_match.carry_values`).  With two or
more threads and enough regions the per-region kernels run in fixed-size
chunks (``_REGION_CHUNK``).  From ``_SUM_MIN_REGIONS`` regions (and
``_SUM_MIN_FLOES`` floes) on, whatever the thread count, the accumulation is
``_accumulate_ranges``: two halves of the regions summed apart in region
order, then added onto the floes half by half, so the results are
bit-identical whatever the thread count.
"""

import math

import numba
import numpy as np

from floesim.geometry.parallel import Launcher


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


_PAIR_CHUNK = 256  # pairs per parallel chunk of the per-pair kernels (see floesim.geometry.parallel)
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


_REGION_CHUNK = 128  # regions per parallel chunk of the force kernels (see floesim.geometry.parallel)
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
