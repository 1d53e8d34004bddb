"""Ocean and atmosphere velocity fields (m/s) in space and time.

A field is chosen by the ``field:`` key of the ``ocean`` or ``atmos`` config
node; each kind checks its own parameters:

==============  ==============================================================
``none``        no such forcing (its drag term costs nothing)
``uniform``     ``u, v`` everywhere
``shear``       ``u = rate * (y - y_ref)``, ``v = 0`` (a linear shear flow)
``rotation``    solid-body rotation ``rate`` (rad/s) about ``(x_center, y_center)``
``gyres``       four counter-rotating gyres filling the domain, peak ``speed``
``jet``         ``u`` rising linearly from 0 at ``y0`` to ``speed`` mid-way and back
                to 0 at ``y1`` (periodic in y), ``v = 0``: Subzero.jl's shear flow
``gridded``     a file on a regular grid, bilinear in space, linear in time
==============  ==============================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numba
import numpy as np

from floesim.errors import ConfigError
from floesim.params import check_structured, param


# Field kinds evaluated inside the drag kernel (see field_velocity); POINTS means
# velocities precomputed at every quadrature point (a field without a kernel form).
UNIFORM, SHEAR, ROTATION, GYRES, GRID, POINTS = range(6)
JET = 6
_NO_GRID = np.zeros((1, 1))


class VelocityField:
    """``velocity(x, y, t) -> (u, v)`` (m/s, vectorized); ``uniform`` fields also give ``value(t)``.

    ``kernel_args(t)`` returns ``(kind, params, grid_u, grid_v)`` for the
    numba kernels (:func:`field_fill`); a field that has no kernel form returns ``None`` and is
    evaluated with ``velocity`` at the points instead.
    """

    uniform = False

    def velocity(self, x, y, t):
        raise NotImplementedError

    def value(self, t):
        raise NotImplementedError

    def kernel_args(self, t):
        return None


@numba.njit(cache=True, inline="always")
def _sincos_near(phase, centre_sin, centre_cos):
    """sin and cos of ``centre + phase`` from the centre's sin/cos and a short
    series in the phase offset: |error| < 1e-13 for |phase| <= 0.3."""
    # Multiplications by reciprocals: a division per term would cost 3x.
    p2 = phase * phase
    s = phase * (1.0 - p2 * (1.0 / 6.0) * (1.0 - p2 * (1.0 / 20.0) * (1.0 - p2 * (1.0 / 42.0)
                                                                      * (1.0 - p2 * (1.0 / 72.0)))))
    c = 1.0 - p2 * 0.5 * (1.0 - p2 * (1.0 / 12.0) * (1.0 - p2 * (1.0 / 30.0) * (1.0 - p2 * (1.0 / 56.0)
                                                                                * (1.0 - p2 * (1.0 / 90.0)))))
    return centre_sin * c + centre_cos * s, centre_cos * c - centre_sin * s


@numba.njit(cache=True)
def field_fill(kind, params, grid_u, grid_v, x, y, n, first, out_u, out_v, x_ref, y_ref):
    """Velocities (m/s) of a field at points ``x[:n], y[:n]`` into ``out_u, out_v``.

    The kind is dispatched once per call, outside the point loop (a per-point
    dispatch costs 8x in numba).  ``first`` is the global index of point 0
    (POINTS kind: velocities precomputed in ``grid_u[0], grid_v[0]``);
    ``x_ref, y_ref`` is a point near all of them (the floe centroid), about
    which the gyres' trigonometry is expanded (libm once per floe, not per point).
    """
    if kind == UNIFORM:
        for k in range(n):
            out_u[k] = params[0]
            out_v[k] = params[1]
    elif kind == SHEAR:
        for k in range(n):
            out_u[k] = params[0] * (y[k] - params[1])
            out_v[k] = 0.0
    elif kind == ROTATION:
        for k in range(n):
            out_u[k] = -params[0] * (y[k] - params[2])
            out_v[k] = params[0] * (x[k] - params[1])
    elif kind == GYRES:
        ax = 2.0 * math.pi / params[1]
        ay = 2.0 * math.pi / params[3]
        ratio = params[3] / params[1]
        xi0 = ax * (x_ref - params[0])
        eta0 = ay * (y_ref - params[2])
        sx0, cx0 = math.sin(xi0), math.cos(xi0)
        sy0, cy0 = math.sin(eta0), math.cos(eta0)
        # The series holds for phase offsets up to 0.3 rad: decide once per call,
        # so the point loop has no branch (and vectorizes).
        reach = 0.0
        for k in range(n):
            reach = max(reach, abs(ax * (x[k] - x_ref)), abs(ay * (y[k] - y_ref)))
        if reach <= 0.3:
            for k in range(n):
                sx, cx = _sincos_near(ax * (x[k] - x_ref), sx0, cx0)
                sy, cy = _sincos_near(ay * (y[k] - y_ref), sy0, cy0)
                out_u[k] = -params[4] * sx * cy
                out_v[k] = params[4] * ratio * cx * sy
        else:
            for k in range(n):
                xi = ax * (x[k] - params[0])
                eta = ay * (y[k] - params[2])
                out_u[k] = -params[4] * math.sin(xi) * math.cos(eta)
                out_v[k] = params[4] * ratio * math.cos(xi) * math.sin(eta)
    elif kind == JET:
        for k in range(n):
            phase = (y[k] - params[1]) / params[2]
            phase -= math.floor(phase)
            out_u[k] = params[0] * (1.0 - abs(2.0 * phase - 1.0))
            out_v[k] = 0.0
    elif kind == GRID:
        nx = int(params[2])
        ny = int(params[5])
        for k in range(n):
            out_u[k] = _bilinear_at(params[0], params[1], nx, params[3], params[4], ny, grid_u, x[k], y[k])
            out_v[k] = _bilinear_at(params[0], params[1], nx, params[3], params[4], ny, grid_v, x[k], y[k])
    else:
        for k in range(n):
            out_u[k] = grid_u[0, first + k]
            out_v[k] = grid_v[0, first + k]


@dataclass
class UniformField(VelocityField):
    """Uniform velocity (m/s)."""

    u: float = param(0.0, "m/s, velocity along x")
    v: float = param(0.0, "m/s, velocity along y")
    uniform = True

    def value(self, t):
        return self.u, self.v

    def velocity(self, x, y, t):
        return np.full_like(x, self.u), np.full_like(x, self.v)

    def kernel_args(self, t):
        return UNIFORM, np.array([self.u, self.v]), _NO_GRID, _NO_GRID


@dataclass
class ShearField(VelocityField):
    """Linear shear ``u = rate (y - y_ref)``, ``v = 0``."""

    rate: float = param(1e-6, "s⁻¹, du/dy")
    y_ref: float = param(0.0, "m, where u = 0")

    def velocity(self, x, y, t):
        return self.rate * (y - self.y_ref), np.zeros_like(x)

    def kernel_args(self, t):
        return SHEAR, np.array([self.rate, self.y_ref]), _NO_GRID, _NO_GRID


@dataclass
class RotationField(VelocityField):
    """Solid-body rotation about ``(x_center, y_center)``."""

    rate: float = param(1e-5, "rad/s, counter-clockwise")
    x_center: float = param(0.0, "m, centre of rotation")
    y_center: float = param(0.0, "m, centre of rotation")

    def velocity(self, x, y, t):
        return -self.rate * (y - self.y_center), self.rate * (x - self.x_center)

    def kernel_args(self, t):
        return ROTATION, np.array([self.rate, self.x_center, self.y_center]), _NO_GRID, _NO_GRID


@dataclass
class GyresField(VelocityField):
    """Streamfunction ``ψ ∝ sin(2π ξ) sin(2π η)`` over the domain (ξ, η ∈ [0, 1]):
    four gyres of alternating sign, divergence-free, ``speed`` at the gyre edges."""

    speed: float = param(0.1, "m/s at the gyre edges")
    x0: Optional[float] = param(None, "m, west edge of the gyres' box (null: the domain's)", listed=False)
    x1: Optional[float] = param(None, "m, east edge of the gyres' box (null: the domain's)", listed=False)
    y0: Optional[float] = param(None, "m, south edge of the gyres' box (null: the domain's)", listed=False)
    y1: Optional[float] = param(None, "m, north edge of the gyres' box (null: the domain's)", listed=False)

    def velocity(self, x, y, t):
        W, H = self.x1 - self.x0, self.y1 - self.y0
        xi = 2 * np.pi * (x - self.x0) / W
        eta = 2 * np.pi * (y - self.y0) / H
        return -self.speed * np.sin(xi) * np.cos(eta), self.speed * H / W * np.cos(xi) * np.sin(eta)

    def kernel_args(self, t):
        return GYRES, np.array([self.x0, self.x1 - self.x0, self.y0, self.y1 - self.y0, self.speed]), _NO_GRID, _NO_GRID


@dataclass
class JetField(VelocityField):
    """A triangular jet along x: ``u = speed (1 - |2 ξ - 1|)``, ``ξ = (y - y0) / (y1 - y0)`` taken
    modulo 1 (periodic in y: 0 at both ends, ``speed`` in the middle), ``v = 0``.  Subzero.jl's
    shear-flow benchmark ocean (0 → 0.5 → 0 m/s across the box)."""

    speed: float = param(0.5, "m/s, velocity mid-way between y0 and y1")
    y0: Optional[float] = param(None, "m, where u = 0 (null: the domain's south side)")
    y1: Optional[float] = param(None, "m, where u = 0 again (null: the domain's north side)")

    def velocity(self, x, y, t):
        phase = np.mod((y - self.y0) / (self.y1 - self.y0), 1.0)
        return self.speed * (1.0 - np.abs(2.0 * phase - 1.0)), np.zeros_like(x)

    def kernel_args(self, t):
        return JET, np.array([self.speed, self.y0, self.y1 - self.y0]), _NO_GRID, _NO_GRID


@numba.njit(cache=True)
def _bilinear_at(gx0, gdx, nx, gy0, gdy, ny, field, x, y):
    fx = (x - gx0) / gdx
    fy = (y - gy0) / gdy
    # Points outside the grid take the edge value (floes that overhang the domain).
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    a = fx - i
    b = fy - j
    return ((1 - a) * (1 - b) * field[j, i] + a * (1 - b) * field[j, i + 1]
            + (1 - a) * b * field[j + 1, i] + a * b * field[j + 1, i + 1])


@numba.njit(cache=True)
def _bilinear(gx0, gdx, nx, gy0, gdy, ny, field, x, y, out):
    for k in range(x.shape[0]):
        out[k] = _bilinear_at(gx0, gdx, nx, gy0, gdy, ny, field, x[k], y[k])


@dataclass
class GriddedField(VelocityField):
    """Velocities on a regular (time,) y, x grid from a NetCDF or Zarr file.

    The grid must cover the domain (checked at start); points of floes that
    overhang it take the edge value.  Time outside the file's range is an error.
    """

    path: str = param("???", "NetCDF or Zarr file (required)")
    u_name: str = param("u", "variable of the x velocity (m/s)")
    v_name: str = param("v", "variable of the y velocity (m/s)")
    x_name: str = param("x", "coordinate of x (m)")
    y_name: str = param("y", "coordinate of y (m)")
    time_name: str = param("time", "coordinate of time (s), if the file has one")

    def load(self, domain, key):
        self._grid, self._t, (self._u, self._v) = read_grid(
            self.path, (self.u_name, self.v_name), self.x_name, self.y_name, self.time_name, domain, key)

    def _fields_at(self, t):
        return grid_at_time(self._t, (self._u, self._v), t, self.path)

    def velocity(self, x, y, t):
        fu, fv = self._fields_at(t)
        return bilinear(self._grid, fu, x, y), bilinear(self._grid, fv, x, y)

    def kernel_args(self, t):
        fu, fv = self._fields_at(t)
        return GRID, np.array(self._grid, dtype=float), np.ascontiguousarray(fu), np.ascontiguousarray(fv)


def read_grid(path, names, x_name, y_name, time_name, domain, key):
    """Read variables ``names`` on a regular ``(time,) y, x`` grid from a NetCDF or Zarr file.

    Returns ``(grid, times, arrays)``: ``grid = (x0, dx, nx, y0, dy, ny)`` (m), the
    file's times (s; ``[0]`` without a time dimension) and one ``(nt, ny, nx)``
    float array per name.  The grid must cover the domain and hold finite
    values; every error names ``key`` and the file.
    """
    import xarray as xr

    try:
        ds = xr.open_zarr(path) if str(path).rstrip("/").endswith(".zarr") else xr.open_dataset(path)
    except (FileNotFoundError, OSError, ValueError) as err:
        raise ConfigError(f"{key}.path: cannot open {path!r} ({err})") from None
    for name in (*names, x_name, y_name):
        if name not in ds.variables:
            raise ConfigError(f"{key}: variable {name!r} not in {path}")
    gx = np.asarray(ds[x_name], dtype=float)
    gy = np.asarray(ds[y_name], dtype=float)
    for name, g in ((x_name, gx), (y_name, gy)):
        d = np.diff(g)
        if g.size < 2 or not np.allclose(d, d[0], rtol=1e-9) or d[0] <= 0:
            raise ConfigError(f"{key}: coordinate {name!r} in {path} must be regular and increasing")
    if gx[0] > domain.x0 or gx[-1] < domain.x1 or gy[0] > domain.y0 or gy[-1] < domain.y1:
        raise ConfigError(f"{key}.path: grid of {path} does not cover the domain")
    arrays = []
    timed = time_name in ds[names[0]].dims
    for name in names:
        dims = (time_name, y_name, x_name) if timed else (y_name, x_name)
        a = np.ascontiguousarray(ds[name].transpose(*dims).values, dtype=float)
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{key}.path: {path} has non-finite values of {name!r}")
        arrays.append(a if timed else a[None])
    times = np.asarray(ds[time_name], dtype=float) if timed else np.zeros(1)
    return (gx[0], gx[1] - gx[0], gx.size, gy[0], gy[1] - gy[0], gy.size), times, tuple(arrays)


def grid_at_time(times, arrays, t, path):
    """The ``(ny, nx)`` fields of ``arrays`` linearly interpolated to time ``t`` (s)."""
    k, w = _time_weights(times, t, path)
    if w == 0.0:
        return tuple(a[k] for a in arrays)
    return tuple((1 - w) * a[k] + w * a[k + 1] for a in arrays)


def bilinear(grid, field, x, y):
    """``field`` (``(ny, nx)`` on ``grid = (x0, dx, nx, y0, dy, ny)``) at points ``x, y`` (m)."""
    x = np.ascontiguousarray(x, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    out = np.empty_like(x)
    _bilinear(*grid, np.ascontiguousarray(field), x, y, out)
    return out


def _time_weights(times, t, path):
    if times.size == 1:
        return 0, 0.0
    if t < times[0] or t > times[-1]:
        raise ConfigError(f"gridded forcing {path}: model time {t:g} s outside the file's "
                          f"{times[0]:g}..{times[-1]:g} s")
    k = min(int(np.searchsorted(times, t, side="right")) - 1, times.size - 2)
    return k, (t - times[k]) / (times[k + 1] - times[k])


FIELD_KINDS = {
    "uniform": UniformField,
    "shear": ShearField,
    "rotation": RotationField,
    "gyres": GyresField,
    "gridded": GriddedField,
    "jet": JetField,
}


def build_field(node, key: str, domain) -> VelocityField | None:
    """The field a config node describes (``None`` for ``field: none``)."""
    if node is None:
        return None
    kind = node.get("field", None)
    if kind in (None, "none"):
        return None
    if kind not in FIELD_KINDS:
        raise ConfigError(f"{key}.field: unknown field {kind!r} (known: none, {', '.join(FIELD_KINDS)})")
    params = {k: v for k, v in node.items() if k != "field"}
    field = check_structured(FIELD_KINDS[kind], params, key)
    if isinstance(field, GyresField):
        for name in ("x0", "x1", "y0", "y1"):
            if getattr(field, name) is None:
                setattr(field, name, getattr(domain, name))
    if isinstance(field, JetField):
        field.y0 = domain.y0 if field.y0 is None else field.y0
        field.y1 = domain.y1 if field.y1 is None else field.y1
        if not field.y1 > field.y0:
            raise ConfigError(f"{key}.y1: must exceed {key}.y0 ({field.y1} <= {field.y0})")
    if isinstance(field, GriddedField):
        field.load(domain, key)
    if isinstance(field, UniformField) and not (np.isfinite(field.u) and np.isfinite(field.v)):
        raise ConfigError(f"{key}: uniform velocity must be finite")
    return field


__all__ = ["VelocityField", "build_field", "read_grid", "grid_at_time", "bilinear", "FIELD_KINDS"] + [f.__name__ for f in FIELD_KINDS.values()]


class Forcing:
    """The ocean and atmosphere velocity fields of one simulation, each built once on first use.

    ``forcing.ocean`` and ``forcing.atmos`` are the :class:`VelocityField` of the
    config's ``ocean`` and ``atmos`` nodes (``None`` for ``field: none`` or no
    node); every process reading the ocean reads this one object.
    """

    def __init__(self, cfg, domain):
        self._cfg = cfg
        self._domain = domain
        self._built = {}

    def field(self, key: str) -> VelocityField | None:
        """The field of config node ``key`` (``"ocean"`` or ``"atmos"``), built on first use."""
        if key not in self._built:
            self._built[key] = build_field(self._cfg.get(key), key, self._domain)
        return self._built[key]

    @property
    def ocean(self) -> VelocityField | None:
        return self.field("ocean")

    @property
    def atmos(self) -> VelocityField | None:
        return self.field("atmos")
