"""Ocean and atmosphere drag, Coriolis and sea-surface tilt (docs/physics/model.md section 3).

Ocean stress on the ice at a point ``r`` of a floe::

    tau_ocn = rho_ocn * Cd_ocn * |du| * R(theta) du,   du = u_ocn(r) - u_ice(r)
    u_ice(r) = U + omega z × (r - X)                   (rigid-body velocity)

Wind stress ``tau_atm = rho_air * Cd_atm * |u_atm| u_atm`` (ice velocity
neglected against the wind).  Force and torque about the centroid are the
surface integrals of the stresses, by the quadrature of
:mod:`floesim.plugins.drag.quadrature`.  A uniform wind gives force ``A tau_atm``
and no torque, computed without points.

Body forces: Coriolis ``-m f z × U``; sea-surface tilt ``+m f z × u_ocn`` at
the centroid — the pressure gradient of a geostrophic ocean, so ice moving
with the ocean feels no net body force.  (The opposite sign, ``-m f z × u_ocn``,
would double the Coriolis force instead of balancing it.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.errors import ConfigError
from floesim.geometry.parallel import Launcher
from floesim.geometry.polygons import to_world
from floesim.geometry.ragged import gather_index, offsets_from_counts, take_slices
from floesim.model.clock import StableBound
from floesim.params import param

from floesim.model.forcing import _NO_GRID, POINTS, UNIFORM, field_fill
from .quadrature import gauss_points, monte_carlo_points

QUADRATURES = ("gauss", "monte_carlo")


_CHUNK = 64  # floes per parallel chunk (see floesim.geometry.parallel)


def _surface_drag(qx, qy, qw, qoffsets, x, y, alpha, u, v, omega,
                  ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, ocean_coefficient, cos_turn, sin_turn,
                  air, air_kind, air_params, air_grid_u, air_grid_v, air_coefficient,
                  force_x, force_y, torque):
    """Add the surface integrals of ocean stress (and of a non-uniform wind stress
    if ``air``) to force (N) and torque (N m about the centroid).

    Launcher: the uniform-current kernel when the ocean is uniform and there is
    no wind at points, else the field kernel; parallel over chunks of floes when
    that pays (:class:`floesim.geometry.parallel.Launcher`).  Each floe's sums run
    in one thread in a fixed order: results do not depend on the thread count.
    """
    n_floes = u.shape[0]
    if ocean_kind == UNIFORM and not air:
        _UNIFORM_DRAG(n_floes, qx, qy, qw, qoffsets, alpha, u, v, omega, ocean_params[0], ocean_params[1],
                      ocean_coefficient, cos_turn, sin_turn, force_x, force_y, torque)
        return
    _FIELD_DRAG(n_floes, qx, qy, qw, qoffsets, x, y, alpha, u, v, omega,
                ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, ocean_coefficient, cos_turn, sin_turn,
                air, air_kind, air_params, air_grid_u, air_grid_v, air_coefficient, force_x, force_y, torque)


@numba.njit(cache=True, error_model="numpy")
def _field_drag(lo, hi, qx, qy, qw, qoffsets, x, y, alpha, u, v, omega,
                ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, ocean_coefficient, cos_turn, sin_turn,
                air, air_kind, air_params, air_grid_u, air_grid_v, air_coefficient,
                force_x, force_y, torque):
    """Drag on floes ``lo:hi`` with fields evaluated at the points.

    Per floe: its points in the world frame, the fields there
    (``floesim.model.forcing.field_fill``, into scratch buffers), then the stresses.
    """
    most = 0
    for i in range(lo, hi):
        most = max(most, qoffsets[i + 1] - qoffsets[i])
    rx = np.empty(most)
    ry = np.empty(most)
    px = np.empty(most)
    py = np.empty(most)
    uo = np.empty(most)
    vo = np.empty(most)
    ua = np.empty(most)
    va = np.empty(most)
    for i in range(lo, hi):
        c = math.cos(alpha[i])
        s = math.sin(alpha[i])
        first = qoffsets[i]
        n = qoffsets[i + 1] - first
        bx = qx[first:first + n]  # slices indexed from 0: no wraparound tests, loops vectorize
        by = qy[first:first + n]
        bw = qw[first:first + n]
        for k in range(n):
            rx[k] = c * bx[k] - s * by[k]
            ry[k] = s * bx[k] + c * by[k]
            px[k] = x[i] + rx[k]
            py[k] = y[i] + ry[k]
        field_fill(ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, px, py, n, first, uo, vo, x[i], y[i])
        if air:
            field_fill(air_kind, air_params, air_grid_u, air_grid_v, px, py, n, first, ua, va, x[i], y[i])
        fx = 0.0
        fy = 0.0
        t = 0.0
        for k in range(n):
            du = uo[k] - (u[i] - omega[i] * ry[k])
            dv = vo[k] - (v[i] + omega[i] * rx[k])
            speed = math.sqrt(du * du + dv * dv)
            tx = ocean_coefficient * speed * (cos_turn * du - sin_turn * dv)
            ty = ocean_coefficient * speed * (sin_turn * du + cos_turn * dv)
            if air:
                wind = air_coefficient * math.sqrt(ua[k] * ua[k] + va[k] * va[k])
                tx += wind * ua[k]
                ty += wind * va[k]
            w = bw[k]
            fx += w * tx
            fy += w * ty
            t += w * (rx[k] * ty - ry[k] * tx)
        force_x[i] += fx
        force_y[i] += fy
        torque[i] += t


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _field_drag_chunks(n_chunks, qx, qy, qw, qoffsets, x, y, alpha, u, v, omega,
                       ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, ocean_coefficient, cos_turn, sin_turn,
                       air, air_kind, air_params, air_grid_u, air_grid_v, air_coefficient,
                       force_x, force_y, torque):
    n_floes = u.shape[0]
    for chunk in numba.prange(n_chunks):
        _field_drag(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n_floes), qx, qy, qw, qoffsets, x, y, alpha,
                    u, v, omega, ocean_kind, ocean_params, ocean_grid_u, ocean_grid_v, ocean_coefficient,
                    cos_turn, sin_turn, air, air_kind, air_params, air_grid_u, air_grid_v, air_coefficient,
                    force_x, force_y, torque)


_FIELD_DRAG = Launcher(serial_range=_field_drag, parallel=_field_drag_chunks, chunk=_CHUNK)


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _uniform_drag(lo, hi, qx, qy, qw, qoffsets, alpha, u, v, omega, ocean_u, ocean_v, coefficient, cos_turn,
                  sin_turn, force_x, force_y, torque):
    """The uniform-current case of ``_surface_drag`` on floes ``lo:hi``: no field evaluation, one pass.

    Worked in the body frame: the relative velocity at a point is
    ``R^T (u_ocn - U) + omega z × q`` (``q`` the body-frame point), speeds and
    torques are rotation invariant, and the turning rotation commutes with
    ``R``, so each floe needs four sums over its points and one rotation back
    to the world.  ``reassoc`` lets these sums vectorize (each floe's sums stay
    in one thread: results do not depend on the thread count).
    """
    for i in range(lo, hi):
        c = math.cos(alpha[i])
        s = math.sin(alpha[i])
        wu = ocean_u - u[i]
        wv = ocean_v - v[i]
        bu = c * wu + s * wv  # R^T (u_ocn - U)
        bv = c * wv - s * wu
        w_i = omega[i]
        su = 0.0  # sum of w |du| du (body frame)
        sv = 0.0
        t_cross = 0.0  # sum of w |du| (q × du)
        t_dot = 0.0  # sum of w |du| (q · du)
        # Slices indexed from 0: numba then knows the index is non-negative and drops the
        # negative-index wraparound test that keeps the loop from vectorizing (5x here).
        px = qx[qoffsets[i]:qoffsets[i + 1]]
        py = qy[qoffsets[i]:qoffsets[i + 1]]
        pw = qw[qoffsets[i]:qoffsets[i + 1]]
        for k in range(px.shape[0]):
            du = bu + w_i * py[k]
            dv = bv - w_i * px[k]
            ws = pw[k] * math.sqrt(du * du + dv * dv)
            su += ws * du
            sv += ws * dv
            t_cross += ws * (px[k] * dv - py[k] * du)
            t_dot += ws * (px[k] * du + py[k] * dv)
        fu = coefficient * (cos_turn * su - sin_turn * sv)  # turned stress, body frame
        fv = coefficient * (sin_turn * su + cos_turn * sv)
        force_x[i] += c * fu - s * fv
        force_y[i] += s * fu + c * fv
        torque[i] += coefficient * (cos_turn * t_cross + sin_turn * t_dot)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _uniform_drag_chunks(n_chunks, qx, qy, qw, qoffsets, alpha, u, v, omega, ocean_u, ocean_v, coefficient,
                         cos_turn, sin_turn, force_x, force_y, torque):
    n_floes = u.shape[0]
    for chunk in numba.prange(n_chunks):
        _uniform_drag(chunk * _CHUNK, min((chunk + 1) * _CHUNK, n_floes), qx, qy, qw, qoffsets, alpha, u, v,
                      omega, ocean_u, ocean_v, coefficient, cos_turn, sin_turn, force_x, force_y, torque)


_UNIFORM_DRAG = Launcher(serial_range=_uniform_drag, parallel=_uniform_drag_chunks, chunk=_CHUNK)


@numba.njit(cache=True, error_model="numpy")
def _body_forces(area, mass, u, v, wind_x, wind_y, f, force_x, force_y):
    """Uniform wind ``A (rho Cd |u_a| u_a)`` (``wind_x, wind_y``: the bracket, N/m²; 0 when there is
    none, which adds exactly nothing) and Coriolis ``m f (v, -u)`` added to each floe, in one pass:
    per floe the same operations in the same order as the NumPy expressions they replace
    (``f == 0``: no Coriolis term)."""
    for k in range(area.shape[0]):
        fx = force_x[k] + area[k] * wind_x
        fy = force_y[k] + area[k] * wind_y
        if f != 0.0:
            fx = fx + mass[k] * f * v[k]
            fy = fy - mass[k] * f * u[k]
        force_x[k] = fx
        force_y[k] = fy


_BOUND_CHUNK = 256  # floes per parallel chunk of the decay-rate bound
_BOUND_PARALLEL_MIN = 2048  # floes below which it runs serially


@numba.njit(cache=True, error_model="numpy")
def _decay_rate_range(lo, hi, u, v, omega, rmax, h, coef, ice_density):
    """``max(coef (|U| + |omega| r_max) / (rho_ice h))`` over floes ``lo:hi`` (NaN if any is NaN)."""
    top = -np.inf
    for k in range(lo, hi):
        rate = coef * (math.hypot(u[k], v[k]) + abs(omega[k]) * rmax[k]) / (ice_density * h[k])
        if rate != rate:
            return rate
        if rate > top:
            top = rate
    return top


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _decay_rate_chunks(n_chunks, u, v, omega, rmax, h, coef, ice_density):
    n = u.shape[0]
    tops = np.empty(n_chunks)
    for c in numba.prange(n_chunks):
        tops[c] = _decay_rate_range(c * _BOUND_CHUNK, min((c + 1) * _BOUND_CHUNK, n), u, v, omega, rmax, h, coef,
                                    ice_density)
    top = -np.inf
    for c in range(n_chunks):
        if tops[c] != tops[c]:
            return tops[c]
        top = max(top, tops[c])
    return top


_DECAY_RATE = Launcher(serial_range=_decay_rate_range, parallel=_decay_rate_chunks, chunk=_BOUND_CHUNK,
                       min_items=_BOUND_PARALLEL_MIN)


def _max_decay_rate(u, v, omega, rmax, h, coef, ice_density):
    """``max(coef (|U| + |omega| r_max) / (rho_ice h))`` over the floes (NaN if any is NaN, as ``ndarray.max``;
    a maximum: the same number for any chunking)."""
    return _DECAY_RATE(u.shape[0], u, v, omega, rmax, h, coef, ice_density)


class DragPlugin(Plugin):
    """Quadratic ocean and wind drag with rigid-body ice velocity; Coriolis and tilt."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "_q", "_q_keys", "_cache_version", "points_built")

    @dataclass
    class Params:
        ocean_density: float = param(1027.0, "kg/m³")
        air_density: float = param(1.2, "kg/m³")
        ocean_drag_coefficient: float = param(3e-3, "1, ice-ocean quadratic drag coefficient")
        air_drag_coefficient: float = param(1e-3, "1, ice-air quadratic drag coefficient")
        turning_angle: float = param(0.0, "degrees, counter-clockwise turning of the ocean stress "
                                     "(MATLAB SubZero uses 15)")
        coriolis_parameter: float = param(0.0, "s⁻¹ (1.4e-4 in the Arctic)")
        sea_surface_tilt: bool = param(False, "add the sea-surface tilt force of the geostrophic current")
        quadrature: str = param("gauss", "gauss (deterministic) | monte_carlo (the paper's)")
        points: int = param(100, "quadrature points per floe")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if p.quadrature not in QUADRATURES:
            raise ConfigError(f"quadrature: must be one of {QUADRATURES}, got {p.quadrature!r}")
        if p.points < 1:
            raise ConfigError(f"points: must be >= 1, got {p.points}")
        for name in ("ocean_density", "air_density", "ocean_drag_coefficient", "air_drag_coefficient"):
            if getattr(p, name) < 0:
                raise ConfigError(f"{name}: must be >= 0, got {getattr(p, name)}")
        self._cache_version = None
        self._q_keys = None
        self._q = None
        self.points_built = 0

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.ocean = simulation.forcing.ocean
        self.atmos = simulation.forcing.atmos
        if self.params.sea_surface_tilt and self.ocean is None:
            raise ConfigError(f"{self.key}.sea_surface_tilt: needs an ocean field (ocean=none)")
        self.rng = simulation.rng_for(self.key)
        turn = math.radians(self.params.turning_angle)
        self.cos_turn, self.sin_turn = math.cos(turn), math.sin(turn)

    def _points(self, state):
        """Body-frame quadrature points, cached per polygon (``state.shape_key``):
        only floes that are new or were reshaped get new points."""
        keys = state.shape_key
        if self._cache_version == state.topology_version:
            return self._q
        cached = self._q_keys
        if cached is not None and cached.shape == keys.shape and np.array_equal(cached, keys):
            self._cache_version = state.topology_version
            return self._q
        n = keys.size
        order = np.argsort(cached) if cached is not None and cached.size else np.zeros(0, dtype=np.int64)
        pos = np.searchsorted(cached[order], keys) if order.size else np.zeros(n, dtype=np.int64)
        pos = np.minimum(pos, max(order.size - 1, 0))
        hit = cached[order][pos] == keys if order.size else np.zeros(n, dtype=bool)
        missing = np.flatnonzero(~hit)
        index, sub_offsets = take_slices(state.offsets, missing)
        sub_vx, sub_vy = state.vx[index], state.vy[index]
        if self.params.quadrature == "gauss":
            fresh = gauss_points(sub_vx, sub_vy, sub_offsets, self.params.points)
        else:
            fresh = monte_carlo_points(sub_vx, sub_vy, sub_offsets, self.params.points, self.rng,
                                       state.area[missing])
        if missing.size == n:
            q = fresh
        else:
            # Splice: cached slices for known polygons, fresh slices for the others.
            old_q = self._q
            old_off = old_q[3]
            starts = np.empty(n, dtype=np.int64)
            counts = np.empty(n, dtype=np.int64)
            rows_old = order[pos[hit]]
            starts[hit] = old_off[rows_old]
            counts[hit] = old_off[rows_old + 1] - old_off[rows_old]
            starts[missing] = old_off[-1] + fresh[3][:-1]
            counts[missing] = np.diff(fresh[3])
            take = gather_index(starts, counts)
            q = tuple(np.concatenate((a, b))[take] for a, b in zip(old_q[:3], fresh[:3])) + \
                (offsets_from_counts(counts),)
        self._q, self._q_keys = q, keys.copy()
        self._cache_version = state.topology_version
        self.points_built += missing.size
        return self._q

    def _kernel_field(self, field, state, points, clock):
        """``(kind, params, grid_u, grid_v)`` of a field for the drag kernel."""
        args = field.kernel_args(clock.time)
        if args is not None:
            return args
        # A field with no kernel form: evaluate it at the world points.
        qx, qy, _, qoff = points
        wx, wy = np.empty_like(qx), np.empty_like(qy)
        to_world(qx, qy, qoff, state.x, state.y, state.alpha, wx, wy)
        fu, fv = field.velocity(wx, wy, clock.time)
        return POINTS, np.zeros(1), np.asarray(fu, dtype=float)[None], np.asarray(fv, dtype=float)[None]

    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        if state.n == 0:
            return
        p = self.params
        ocean, atmos = self.ocean, self.atmos
        air_coef = p.air_density * p.air_drag_coefficient
        air_at_points = atmos is not None and not atmos.uniform
        if ocean is not None or air_at_points:
            points = self._points(state)
            if ocean is not None:
                o_args, o_coef = self._kernel_field(ocean, state, points, clock), p.ocean_density * p.ocean_drag_coefficient
            else:
                o_args, o_coef = (UNIFORM, np.zeros(2), _NO_GRID, _NO_GRID), 0.0
            a_args = self._kernel_field(atmos, state, points, clock) if air_at_points else (UNIFORM, np.zeros(2),
                                                                                            _NO_GRID, _NO_GRID)
            qx, qy, qw, qoff = points
            _surface_drag(qx, qy, qw, qoff, state.x, state.y, state.alpha, state.u, state.v, state.omega,
                          *o_args, o_coef, self.cos_turn, self.sin_turn, air_at_points, *a_args, air_coef,
                          state.force_x, state.force_y, state.torque)
        f = p.coriolis_parameter
        uniform_wind = atmos is not None and atmos.uniform
        if uniform_wind or f != 0.0:
            # uniform wind force A (rho Cd |u_a| u_a) and Coriolis in one pass over the floes
            wind_x = wind_y = 0.0  # (a gridded wind is in the surface integral above)
            if uniform_wind:
                ua, va = atmos.value(clock.time)
                speed = math.hypot(ua, va)
                wind_x, wind_y = float(air_coef * speed * ua), float(air_coef * speed * va)
            _body_forces(state.area, state.mass, state.u, state.v, wind_x, wind_y, float(f), state.force_x,
                         state.force_y)
        if f != 0.0:
            if p.sea_surface_tilt:
                if ocean.uniform:
                    uo, vo = ocean.value(clock.time)
                else:
                    uo, vo = ocean.velocity(state.x, state.y, clock.time)
                state.force_x -= state.mass * f * vo
                state.force_y += state.mass * f * uo

    @floesim.hookimpl
    def floesim_stable_dt(self, state, clock):
        """AB2 bound for explicit quadratic drag, ``dt * lambda < 1`` with the
        linearized decay rate ``lambda = 2 rho_ocn Cd |du| / (rho_ice h)``, using
        each floe's current speed (rigid-body rim speed included) as ``|du|``; a
        :class:`~floesim.model.clock.StableBound` naming the floe when it is below ``run.dt``."""
        p = self.params
        if self.ocean is None or state.n == 0:
            return None
        coef = float(2 * p.ocean_density * p.ocean_drag_coefficient)
        top = _max_decay_rate(state.u, state.v, state.omega, state.rmax, state.h, coef, float(state.ice_density))
        if not top > 0:
            return None
        ids = ()
        if 1.0 / top < clock.dt:  # the floe is named only when the bound splits the step (a rare, O(N) pass)
            rate = coef * (np.hypot(state.u, state.v) + np.abs(state.omega) * state.rmax) / (state.ice_density * state.h)
            ids = (int(state.id[int(np.argmax(rate))]),)
        return StableBound(1.0 / top, ids, f"{self.key}: the fastest floe for its thickness (quadratic ocean drag)",
                           f"lower {self.key}.ocean_drag_coefficient, or check that floe's speed and thickness")
