"""Thermodynamic thickness change: Semtner zero-layer growth and melt (paper 4.4).

Per call, over the time ``Δt`` since the previous call (the first call: since
the start of the run), each floe with its forcing at its centroid:

* freezing (``T_air < T_ocean``): conductive growth through a linear
  temperature profile, ``dh/dt = k (T_ocean − T_air) / (ρ_ice L h)``,
  integrated exactly: ``h'² = h² + 2 k ΔT Δt / (ρ_ice L)``.  A floe therefore
  follows Stefan's law ``h(t)² = h0² + 2 k ΔT t / (ρ_ice L)`` to round-off
  whatever the call interval (``every``);
* otherwise: melt by the prescribed heat flux ``F`` (W m⁻², positive = melt),
  ``h' = h − F Δt / (ρ_ice L)``, and, with ``lateral_melt_rate`` ``w`` (m/s),
  the polygon shrinks by ``w Δt`` normal to its edges (mitred negative
  buffer); a polygon the shrink splits becomes several floes (each with the
  parent's rigid-body velocity at its centroid and its spin).  The heat flux
  acts only while the air is not freezing.

Forcing (``T_air``, ``heat_flux``, ``lateral_melt_rate``) is uniform,
a function of time or gridded (:mod:`floesim.plugins.toolkit.scalar_forcing`), and is
evaluated at the middle of the call interval: exact for constant forcing,
second order in the interval otherwise.

Sub-resolution ice (``state.sub_resolution``, :mod:`floesim.model.sub_resolution`)
grows and melts by the same law, each cell with its forcing at the cell
centre and its mean thickness; its area is kept (lateral melt acts on floes
only) and a cell thinned to ``h_min`` or below loses its ice.

A floe whose thickness falls to ``h_min`` or below, or whose polygon melts
away, is removed: it melted, so its mass is part of the thermodynamic mass
change (not dissolved ice).  Mass and moment of inertia follow the thickness;
velocity and spin are held, so momentum changes with the mass.  The signed
cumulative mass change (floes and sub-resolution ice) is
``/summary/thermo_mass_change`` (kg), so
``total_mass + exported_mass (+ dissolved) − thermo_mass_change`` is constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import AirTemperature
from floesim.errors import ConfigError
from floesim.params import param

from floesim.plugins.toolkit.ice_growth import stefan_thickness
from floesim.plugins.toolkit.scalar_forcing import ConstantScalar, build_scalar
from floesim.plugins.toolkit.shapes import floe_polygons


class SemtnerThermodynamics(Plugin):
    """Zero-layer growth, flux melt, optional lateral melt; ``thermo=semtner``."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("last_time", "mass_change", "melted_floes")

    provides = (AirTemperature,)

    @dataclass
    class Params:
        T_air: Any = param(-20.0, "°C, air temperature at the ice surface: a number, an expression of t, "
                           "{times, values} or {path, variable}")
        T_ocean: float = param(-1.8, "°C, the ice-ocean interface (freezing point)")
        k: float = param(2.14, "W m⁻¹ K⁻¹, ice conductivity")
        L: float = param(2.93e5, "J kg⁻¹, latent heat of freezing")
        heat_flux: Any = param(0.0, "W m⁻² into the ice while not freezing (positive = melt)")
        h_min: float = param(0.05, "m; floes melted thinner than this are removed (melted)")
        lateral_melt_rate: Any = param(0.0, "m s⁻¹, edge retreat while not freezing")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        for name in ("k", "L"):
            if not getattr(p, name) > 0:
                raise ConfigError(f"{name}: must be positive, got {getattr(p, name)}")
        if not (math.isfinite(p.T_ocean) and p.h_min >= 0):
            raise ConfigError(f"h_min: must be >= 0 (and T_ocean finite), got h_min={p.h_min}, T_ocean={p.T_ocean}")
        self.mass_change = 0.0
        self.melted_floes = 0

    def make_products(self, simulation):
        """:class:`~floesim.engine.products.AirTemperature`: where ``T_air < T_ocean``."""
        self.air_temperature = build_scalar(self.params.T_air, f"{self.key}.T_air", simulation.domain)
        return {AirTemperature: AirTemperature(self.freezing)}

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        p, d = self.params, simulation.domain
        self.heat_flux = build_scalar(p.heat_flux, f"{self.key}.heat_flux", d)
        self.lateral_melt_rate = build_scalar(p.lateral_melt_rate, f"{self.key}.lateral_melt_rate", d)
        rate = self.lateral_melt_rate
        self.lateral = not (isinstance(rate, ConstantScalar) and rate.value(0.0) == 0.0)
        self.last_time = simulation.clock.time

    # ------------------------------------------------------------ queries
    def freezing(self, x, y, t):
        """Whether the air is freezing (``T_air < T_ocean``) at points ``x, y`` (m), time ``t`` (s)."""
        return self.air_temperature.at(x, y, t) < self.params.T_ocean

    # ------------------------------------------------------------ process
    @floesim.hookimpl
    def floesim_process(self, state, clock):
        dt = clock.time - self.last_time
        self.last_time = clock.time
        if dt <= 0:
            return
        t_mid = clock.time - 0.5 * dt
        if state.sub_resolution is not None:
            self.mass_change += self._grow_sub_resolution(state.sub_resolution, dt, t_mid)
        if state.n == 0:
            return
        p = self.params
        mass_before = state.total_mass()
        delta_t_air = p.T_ocean - self.air_temperature.at(state.x, state.y, t_mid)
        growing = delta_t_air > 0
        melting = ~growing
        if not melting.any():  # (all freezing, as in winter: no masks)
            h_new = stefan_thickness(state.h, delta_t_air, dt, p.k, state.ice_density, p.L)
        else:
            h_new = state.h.copy()
            h_new[growing] = stefan_thickness(state.h[growing], delta_t_air[growing], dt, p.k,
                                              state.ice_density, p.L)
        if melting.any():
            flux = self.heat_flux.at(state.x[melting], state.y[melting], t_mid)
            h_new[melting] -= flux * dt / (state.ice_density * p.L)
        gone = h_new <= p.h_min
        if gone.any():
            alive = np.flatnonzero(~gone)
            state.reshape(alive, h=h_new[alive], motion="hold")
        else:  # (every floe stays: no row bookkeeping)
            state.set_thickness(h_new)
        if self.lateral and melting.any():
            melted_away = self._lateral_melt(state, melting & ~gone, dt, t_mid, clock.time)
            # Parts of split floes were appended after the existing rows.
            gone = np.pad(gone, (0, state.n - gone.size)) | melted_away
        if gone.any():
            self.melted_floes += int(gone.sum())
            state.remove(gone)
        self.mass_change += state.total_mass() - mass_before

    def _grow_sub_resolution(self, ice, dt, t_mid) -> float:
        """Grow or melt the sub-resolution ice by the floes' law at each cell centre over ``dt``
        (s); return its mass change (kg).  Its area is kept (no lateral melt); a cell thinned to
        ``h_min`` or below loses its ice (melted)."""
        if not ice.area.any():
            return 0.0
        p = self.params
        xc, yc = ice.cell_centres()
        h = ice.thickness()
        delta_t_air = np.broadcast_to(p.T_ocean - self.air_temperature.at(xc, yc, t_mid), h.shape)
        growing = delta_t_air > 0
        h_new = np.where(growing, stefan_thickness(np.nan_to_num(h), np.where(growing, delta_t_air, 0.0), dt, p.k,
                                                    ice.ice_density, p.L), h)
        if not growing.all():
            flux = np.broadcast_to(self.heat_flux.at(xc, yc, t_mid), h.shape)
            h_new = np.where(growing, h_new, h - flux * dt / (ice.ice_density * p.L))
        h_new = np.where(h_new > p.h_min, h_new, 0.0)
        before = ice.total_mass()
        ice.set_thickness(h_new)
        return ice.total_mass() - before

    def _lateral_melt(self, state, rows_mask, dt, t_mid, time):
        """Shrink the polygons of ``rows_mask`` by ``w dt``; return the mask of floes melted away."""
        rows = np.flatnonzero(rows_mask)
        retreat = self.lateral_melt_rate.at(state.x[rows], state.y[rows], t_mid) * dt
        act = retreat > 0
        rows, retreat = rows[act], retreat[act]
        gone = np.zeros(state.n, dtype=bool)
        if rows.size == 0:
            return gone
        polys = floe_polygons(state, rows)
        shrunk = shapely.buffer(polys, -retreat, join_style="mitre")
        parts, index = shapely.get_parts(shrunk, return_index=True)
        keep = shapely.area(parts) > 0
        parts, index = parts[keep], index[keep]
        gone[rows[np.setdiff1d(np.arange(rows.size), index)]] = True
        # The largest part keeps the floe; further parts become new floes.
        order = np.lexsort((-shapely.area(parts), index))
        parts, index = parts[order], index[order]
        first = np.r_[True, index[1:] != index[:-1]]
        state.reshape(rows[index[first]], list(parts[first]), motion="rigid")
        if (~first).any():
            extra_rows = rows[index[~first]]
            cen = shapely.get_coordinates(shapely.centroid(parts[~first]))
            u = state.u[extra_rows] - state.omega[extra_rows] * (cen[:, 1] - state.y[extra_rows])
            v = state.v[extra_rows] + state.omega[extra_rows] * (cen[:, 0] - state.x[extra_rows])
            state.add(list(parts[~first]), state.h[extra_rows], u=u, v=v, omega=state.omega[extra_rows],
                      time=time, parents=[[i] for i in state.id[extra_rows]], alpha=state.alpha[extra_rows],
                      process=self.key)
            gone = np.concatenate((gone, np.zeros(state.n - gone.size, dtype=bool)))
        return gone

    # --------------------------------------------------------------- output
    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        return {
            "thermo_mass_change": (self.mass_change, {
                "units": "kg", "long_name": "cumulative thermodynamic ice mass change (growth - melt)"}),
            "thermo_melted_floes": (float(self.melted_floes), {
                "units": "1", "long_name": "cumulative count of floes melted away"}),
        }
