"""Scalar forcing (air temperature, heat flux, ...) in space and time.

A thermodynamic parameter such as ``thermo.T_air`` is given in one of four
forms; :func:`build_scalar` turns it into a :class:`ScalarForcing`:

=================================  =============================================
``-20.0``                           uniform and constant
``"-20 + 5 * sin(2 * pi * t / 86400)"``  an expression of model time ``t`` (s);
                                    names: ``t``, ``pi``, ``e``, and numpy's
                                    ``sin cos tan exp log sqrt abs minimum
                                    maximum where clip``
``{times: [0, 86400], values: [-20, -5]}``  a table, linear in time; a time
                                    outside the table is an error
``{path: f.nc, variable: T_air}``   gridded: a NetCDF/Zarr file on a regular
                                    ``(time,) y, x`` grid, read and interpolated
                                    as gridded velocity forcing is
                                    (:func:`floesim.model.forcing.read_grid`);
                                    optional ``x_name``, ``y_name``, ``time_name``
=================================  =============================================

An expression is evaluated with no Python builtins, only the names above (the
config is trusted input; this is a convenience, not a sandbox).
"""

from __future__ import annotations

import math

import numpy as np
from omegaconf import DictConfig, ListConfig, OmegaConf

from floesim.errors import ConfigError

from floesim.model.forcing import bilinear, grid_at_time, read_grid

_EXPRESSION_NAMES = {
    "pi": math.pi, "e": math.e,
    **{name: getattr(np, name) for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "minimum",
                                            "maximum", "where", "clip")},
}


class ScalarForcing:
    """``at(x, y, t)``: values at points ``x, y`` (m) at time ``t`` (s), one per point.

    ``uniform`` forcings (the same everywhere) also give ``value(t)``.
    """

    uniform = True

    def value(self, t: float) -> float:
        raise NotImplementedError

    def at(self, x, y, t):
        return np.full(np.shape(x), self.value(t), dtype=float)


class ConstantScalar(ScalarForcing):
    def __init__(self, value: float):
        self._value = float(value)

    def value(self, t):
        return self._value

    def __repr__(self):
        return f"{self._value:g}"


class ExpressionScalar(ScalarForcing):
    def __init__(self, text: str, key: str):
        self.text = text
        try:
            self._code = compile(text, f"<{key}>", "eval")
        except SyntaxError as err:
            raise ConfigError(f"{key}: cannot parse expression {text!r} ({err.msg})") from None
        self.key = key
        self.value(0.0)  # fail at start, not at the first call

    def value(self, t):
        try:
            out = float(eval(self._code, {"__builtins__": {}}, {**_EXPRESSION_NAMES, "t": float(t)}))
        except Exception as err:
            raise ConfigError(f"{self.key}: expression {self.text!r} failed at t = {t:g} s ({err})") from None
        if not math.isfinite(out):
            raise ConfigError(f"{self.key}: expression {self.text!r} is not finite at t = {t:g} s")
        return out

    def __repr__(self):
        return repr(self.text)

    def __getstate__(self):  # code objects do not pickle (checkpoints): recompile on load
        return {"text": self.text, "key": self.key}

    def __setstate__(self, d):
        self.__init__(d["text"], d["key"])


class TableScalar(ScalarForcing):
    def __init__(self, times, values, key: str):
        self.times = np.asarray(times, dtype=float)
        self.values = np.asarray(values, dtype=float)
        self.key = key
        if self.times.ndim != 1 or self.times.shape != self.values.shape or self.times.size < 1:
            raise ConfigError(f"{key}: 'times' and 'values' must be lists of the same length >= 1")
        if np.any(np.diff(self.times) <= 0) or not np.all(np.isfinite(self.times)):
            raise ConfigError(f"{key}.times: must be finite and increasing")
        if not np.all(np.isfinite(self.values)):
            raise ConfigError(f"{key}.values: must be finite")

    def value(self, t):
        if self.times.size == 1:
            return float(self.values[0])
        if t < self.times[0] or t > self.times[-1]:
            raise ConfigError(f"{self.key}: model time {t:g} s outside the table's "
                              f"{self.times[0]:g}..{self.times[-1]:g} s")
        return float(np.interp(t, self.times, self.values))

    def __repr__(self):
        return f"table({self.times.size} rows)"


class GriddedScalar(ScalarForcing):
    uniform = False

    def __init__(self, path, variable, key, domain, x_name="x", y_name="y", time_name="time"):
        self.path = path
        self._grid, self._t, (self._values,) = read_grid(path, (variable,), x_name, y_name, time_name, domain, key)

    def value(self, t):
        raise TypeError("a gridded forcing has no single value; use at(x, y, t)")

    def at(self, x, y, t):
        (field,) = grid_at_time(self._t, (self._values,), t, self.path)
        return bilinear(self._grid, field, np.atleast_1d(x), np.atleast_1d(y))

    def __repr__(self):
        return f"gridded({self.path})"


def build_scalar(spec, key: str, domain) -> ScalarForcing:
    """The :class:`ScalarForcing` a config value describes (see the module docstring)."""
    if isinstance(spec, (DictConfig, ListConfig)):
        spec = OmegaConf.to_container(spec, resolve=True)
    if isinstance(spec, bool):
        raise ConfigError(f"{key}: expected a number, an expression, a table or a gridded file, got {spec!r}")
    if isinstance(spec, (int, float)):
        if not math.isfinite(spec):
            raise ConfigError(f"{key}: must be finite, got {spec!r}")
        return ConstantScalar(spec)
    if isinstance(spec, str):
        return ExpressionScalar(spec, key)
    if isinstance(spec, dict):
        if "path" in spec:
            allowed = {"path", "variable", "x_name", "y_name", "time_name"}
            unknown = set(spec) - allowed
            if unknown or "variable" not in spec:
                raise ConfigError(f"{key}: a gridded forcing takes 'path' and 'variable' (optional x_name, "
                                  f"y_name, time_name); got keys {sorted(spec)}")
            return GriddedScalar(key=key, domain=domain, **spec)
        if set(spec) == {"times", "values"}:
            return TableScalar(spec["times"], spec["values"], key)
        raise ConfigError(f"{key}: a mapping must be a table {{times, values}} or a gridded file "
                          f"{{path, variable}}; got keys {sorted(spec)}")
    raise ConfigError(f"{key}: expected a number, an expression, a table or a gridded file, got {spec!r}")
