"""Fracture of floes whose stress lies outside a failure envelope (paper 4.1.2).

Every ``every`` steps the plugin takes each floe's stress (``stress:
accumulated`` — the ``stress_accumulated`` field of the stress-history
plugin — or ``instantaneous`` — the collision plugin's ``stress``), its
principal values ``sigma1 >= sigma2`` (Pa, tension positive), and asks the
criterion (a :class:`floesim.plugins.fracture.FractureCriterion`: ``hibler``,
``mohr_coulomb`` or a user's class via ``_target_``, resolved by
:func:`floesim.engine.plugin.import_target`) which floes fail.  A criterion with
``needs_stress = False`` (one on floe area or thickness) runs without the
stress field, so with ``stress_history=none`` and ``collision=none``.  A
failed floe of area at least ``min_area`` splits into ``pieces`` Voronoi
pieces of random seeds drawn from the plugin's own random stream, clipped to
the floe (:mod:`.voronoi_split`; concave floes may give more pieces).

A failed floe first yields: its overlaps with its neighbours (floes,
walls, coasts) are cut out of it, mass kept by the thickness, momentum
exact, kinetic energy not raised, the centre-of-mass shift reported
(:meth:`Fracture.relieve`), so the pieces do not start with more contact
energy than the parent had.  Pieces move as parts of the rigid parent: piece ``k`` with centroid
``c_k`` gets ``U_k = U + ω ẑ × (c_k − X)`` and ``ω_k = ω`` (``FloeState.add(..., motion="rigid")``), its own exact
area, centroid and inertia, the parent's thickness and angle.  Because the
pieces tile the parent, their masses, momenta and angular momenta (spin +
orbital, about any point) sum to the parent's, and so does the kinetic
energy of rigid motion.  Plugin fields follow their ``FieldSpec`` split rule
(accumulated stress is copied; AB2 restarts with forward Euler).

**Re-fracture rule.**  Children inherit the parent's stress history (it is
the loading history of that ice, and welding/ridging rely on it).  Left
alone, a child would fail again at the next call from the inherited stress
alone (for the moving-average history, whose window is longer than the
fracture interval, the inherited part dominates), shattering the floe in a
cascade from one loading event.  So a floe made by fracture is not
examined for ``child_wait`` calls (default 1): at the call after that, its
stress is mostly its own (exponential history, λ = 0.2: the inherited part
is weighted 0.8^100 ≈ 2e-10 after 100 steps).  ``child_wait: 0`` lets
children fracture at the very next call.

Pieces below the minimum floe area are left to the ``small_floes`` process
(later in the pipeline), which moves them to dissolved ice, so dissolution
has one owner and nothing is counted twice.

``/floes`` (at output times): ``fracture_failing`` (1 where the criterion fails
the floe's current stress) and, for Hibler, ``fracture_strength`` (``P``, Pa).
The stress itself is the stored ``stress_accumulated`` or ``stress``.

``/summary``: ``fracture_count`` (floes fractured), ``fracture_pieces``
(floes created), ``fracture_mass`` (kg of ice in fractured floes), all
cumulative, ``fracture_overlap_relieved`` (m² of overlap cut out of failed floes),
``fracture_unrelieved`` (failed floes split uncut), ``fracture_relief_com_shift`` and
``fracture_relief_com_shift_max`` (m: centre-of-mass shift by the cuts, :meth:`Fracture.relieve`),
``fracture_relief_spin_removed`` (kg m²/s), ``fracture_calls`` and ``fracture_last_call`` (floes fractured
at the latest call).  The store's root attribute ``fracture_per_call`` lists
``[time (s), floes fractured]`` for every call that fractured something.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import shapely

import floesim
from floesim.engine.plugin import Plugin, import_target
from floesim.engine.products import Contacts, FloeSizeLimit, Need
from floesim.errors import ConfigError
from floesim.params import param
from .criterion import FractureCriterion

from floesim.plugins.toolkit import neighbour_overlap
from .criteria import CRITERIA, Hibler, MohrCoulomb
from floesim.plugins.toolkit.voronoi_split import row_polygons, voronoi_pieces

STRESS_FIELDS = {"accumulated": "stress_accumulated", "instantaneous": "stress"}
log = logging.getLogger("floesim.fracture")

__all__ = ["Fracture", "Hibler", "MohrCoulomb", "principal_stresses", "build_criterion"]


def principal_stresses(stress):
    """Principal values ``(sigma1, sigma2)``, ``sigma1 >= sigma2``, of ``(n, 2, 2)`` tensors (symmetrized)."""
    a = stress[:, 0, 0]
    d = stress[:, 1, 1]
    b = 0.5 * (stress[:, 0, 1] + stress[:, 1, 0])
    mean = 0.5 * (a + d)
    radius = np.hypot(0.5 * (a - d), b)
    return mean + radius, mean - radius


def build_criterion(spec, params, key="fracture") -> FractureCriterion:
    """The criterion a config names: ``hibler`` / ``mohr_coulomb`` (parameters from
    the fracture config) or ``{_target_: module.Class, **kwargs}``."""
    if isinstance(spec, str):
        if spec not in CRITERIA:
            raise ConfigError(f"{key}.criterion: unknown criterion {spec!r} (built in: {', '.join(CRITERIA)}; "
                              f"or {{_target_: module.Class, ...}})")
        if spec == "hibler":
            return Hibler(params.P_star, params.C, params.e, params.concentration, params.concentration_cell,
                          params.thickness)
        return MohrCoulomb(params.q, params.sigma_c, params.cap_pressure)
    if isinstance(spec, dict) and "_target_" in spec:
        kwargs = {k: v for k, v in spec.items() if k != "_target_"}
        cls = import_target(spec["_target_"], f"{key}.criterion._target_")
        if not (isinstance(cls, type) and issubclass(cls, FractureCriterion)):
            raise ConfigError(f"{key}.criterion._target_: {spec['_target_']} is not a floesim.plugins.fracture.FractureCriterion")
        try:
            return cls(**kwargs)
        except TypeError as err:
            raise ConfigError(f"{key}.criterion: {err}") from None
    raise ConfigError(f"{key}.criterion: give a name ({', '.join(CRITERIA)}) or {{_target_: module.Class, ...}}, "
                      f"got {spec!r}")


class Fracture(Plugin):
    """Split floes whose principal stresses fail the criterion into Voronoi pieces."""

    # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize
    saved = ("rng", "_recent", "calls", "count", "last_call", "mass_fractured", "overlap_relieved",
             "pieces_made", "relief_com_shift", "relief_com_shift_max", "relief_spin_removed", "unrelieved")

    @dataclass
    class Params:
        criterion: Any = param("hibler", "hibler | mohr_coulomb | {_target_: module.Class, ...} "
                               "(a floesim.plugins.fracture.FractureCriterion)")
        stress: str = param("accumulated", "accumulated (stress_history) | instantaneous (collision)")
        pieces: int = param(3, "Voronoi pieces of a fractured floe")
        min_area: Optional[float] = param(None, "m²; null: small_floes.min_area (0 without small_floes)")
        child_wait: int = param(1, "calls a fracture child is not examined (see the plugin docstring)")
        # Hibler ellipse
        P_star: float = param(2.25e5, "Pa per m of thickness, Hibler ellipse: P = P_star h exp(-C (1 - c)) "
                              "(the reference codes'; docs/experiments.md, \"Where the paper and the codes disagree\")")
        C: float = param(20.0, "1, Hibler ellipse: concentration exponent")
        e: float = param(2.0, "1, Hibler ellipse: aspect ratio")
        thickness: str = param("mean", "mean: h = mean thickness of all floes (both reference codes); "
                               "own: each floe's h")
        concentration: Any = param(None, "null: all ice area (floes + sub-resolution ice) / ocean area (domain "
                                   "minus land), at most 1; 1.0: P = P* h (MATLAB SubZero passes compactness = 1); "
                                   "local: ice-covered fraction of the ocean of the grid cell holding each "
                                   "floe's centroid")
        concentration_cell: Optional[float] = param(None, "m, cell side of concentration=local; null: the grid "
                                                    "plugin's cells (grid.nx x grid.ny), 10 km without it")
        # Mohr-Coulomb
        q: float = param(5.2, "1, Mohr-Coulomb: fails where q sigma1 - sigma2 > sigma_c (tension positive)")
        sigma_c: float = param(2.5e5, "Pa, Mohr-Coulomb: compressive strength")
        cap_pressure: Optional[float] = param(20375.0, "Pa, Mohr-Coulomb: mean compressive stress closing the "
                                              "cone, sigma1 + sigma2 < -2 cap_pressure fails (the peers' triangle, "
                                              "Sig11 = -3.375e4); null: open cone")

    def __init__(self, params, *, key):
        super().__init__(params, key=key)
        p = params
        if p.stress not in STRESS_FIELDS:
            raise ConfigError(f"stress: must be one of {tuple(STRESS_FIELDS)}, got {p.stress!r}")
        if p.pieces < 2:
            raise ConfigError(f"pieces: must be >= 2, got {p.pieces}")
        if p.min_area is not None and p.min_area < 0:
            raise ConfigError(f"min_area: must be >= 0 (m²), got {p.min_area}")
        if p.child_wait < 0:
            raise ConfigError(f"child_wait: must be >= 0, got {p.child_wait}")
        self.criterion = build_criterion(p.criterion, p, key)
        self.count = 0
        self.pieces_made = 0
        self.mass_fractured = 0.0
        self.calls = 0
        self.last_call = 0
        self.per_call = []
        self.overlap_relieved = 0.0
        self.unrelieved = 0
        self.relief_com_shift = 0.0  # m
        self.relief_com_shift_max = 0.0  # m
        self.relief_spin_removed = 0.0  # kg m²/s
        self._recent = deque(maxlen=max(p.child_wait, 1))

    # Contacts: the obstacles a fractured floe's pieces must not be pushed into (none without them);
    # FloeSizeLimit: the default of min_area (pieces below it would be dissolved anyway).
    needs = (Need(Contacts, optional=True), Need(FloeSizeLimit, optional=True))

    @property
    def reads(self):
        return (STRESS_FIELDS[self.params.stress],) if self.criterion.needs_stress else ()

    @property
    def parts(self):
        return (self.criterion,)

    def field_remedy(self, field):
        owner = "stress_history" if self.params.stress == "accumulated" else "collision"
        return (f" ({self.key}.stress: {self.params.stress} stress needs the {owner} process; a criterion "
                f"with needs_stress = False runs without it)")

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        # None: the criterion declares needs_stress = False and reads no stress field
        self.field = STRESS_FIELDS[self.params.stress] if self.criterion.needs_stress else None
        self.min_area = self.params.min_area
        if self.min_area is None:
            limit = simulation.products.get(self, FloeSizeLimit)
            self.min_area = 0.0 if limit is None else limit.min_area
        self.rng = simulation.rng_for(self.key)
        self.contacts = simulation.products.get(self, Contacts)
        self.criterion.setup(simulation)

    def failing(self, state) -> np.ndarray:
        """The criterion's verdict on every floe: its principal stresses, or ``None, None``
        without a stress field (a criterion that declares ``needs_stress = False``)."""
        if self.field is None:
            sigma1 = sigma2 = None
        else:
            sigma1, sigma2 = principal_stresses(state.fields[self.field])
        return np.asarray(self.criterion.failed(state, sigma1, sigma2), dtype=bool)

    def eligible(self, state) -> np.ndarray:
        """Floes the criterion is asked about: large enough, not a child still waiting."""
        ok = state.area >= self.min_area
        if self.params.child_wait and self._recent:
            ok &= ~np.isin(state.id, np.concatenate(list(self._recent)))
        return ok

    @floesim.hookimpl
    def floesim_process(self, state, clock):
        self.calls += 1
        self.last_call = 0
        if state.n == 0:
            self._recent.append(np.zeros(0, dtype=np.int64))
            return
        failed = self.failing(state)
        if failed.shape != (state.n,):
            raise ConfigError(f"{self.key}.criterion: {self.criterion!r}.failed returned shape {failed.shape}, "
                              f"expected ({state.n},)")
        rows = np.flatnonzero(failed & self.eligible(state))
        children = self.split(state, rows, clock.time) if rows.size else np.zeros(0, dtype=np.int64)
        if rows.size:
            self.per_call.append([float(clock.time), int(rows.size)])
        self._recent.append(children)

    def relieve(self, state, rows) -> None:
        """Cut the overlaps with their neighbours (floes, walls, coasts) out of the failed floes ``rows``.

        A failed floe yields: the elastic energy its contacts store goes into
        the fracture, and its pieces start without overlap.  Left in place,
        each piece would carry its share of the parent's overlap with a
        stiffer contact (``K`` grows as ``1/sqrt(area)``) and a third of the
        mass: in the ``ALL_PROCESSES`` set-up of ``tests/test_small_floes.py``
        a call raised the overlap energy ``Σ K A²/2c`` from 1.0e12 to 1.8e12 J
        and pieces shot off at 4-5 m/s within 4 steps (walls at 1 m/s).  The
        mass is kept by the thickness fix ``h' = m / (ρ A')`` and the floe is
        reshaped with ``motion="inelastic"`` before it is split: momentum
        exact, the spin angular momentum about the centre of mass kept unless
        the floe's inertia fell (then its spin energy is kept), so kinetic
        energy never rises.  A floe whose clipped shape would fall
        apart, hold a hole or lose more than half its area (deep or
        pathological contact) is split unclipped, counted in ``fracture_unrelieved``.

        The thickness fix spreads the cut ice over the rest of the floe, so
        the centre of mass moves to the clipped shape's centroid, away from
        the contact, by ``A_cut |c_cut − c| / A'`` (``c_cut`` the cut's
        centroid; at most ``rmax``, since at most half the area is cut).
        Moving the shape back would push it into the neighbour it was cut
        from, so the shift is reported: ``fracture_relief_com_shift`` (m,
        cumulative) and ``fracture_relief_com_shift_max`` (m).  Angular
        momentum about a fixed point changes by ``m (c' − c) × U`` and by the
        spin given up, ``fracture_relief_spin_removed`` (kg m²/s, cumulative).

        Every overlap is cut, however small (no tolerance): the overlaps and
        the cuts come from the contact overlap kernel and the boundary tracer
        (:func:`.neighbour_overlap.clip_to_neighbours`), ~30 µs per failed
        floe, and a floe without overlap costs nothing beyond the broad phase.
        """
        if self.contacts is None:
            return
        before = row_polygons(state, rows)
        after, had_overlap = neighbour_overlap.clip_to_neighbours(self.contacts, state, rows, before, return_cut=True)
        changed = np.flatnonzero(had_overlap)  # (the others come back as they were)
        area = state.area[rows].copy()
        area[changed] = shapely.area(after[changed])
        whole = np.ones(rows.size, dtype=bool)
        c_after = after[changed]
        whole[changed] = (shapely.get_type_id(c_after) == shapely.GeometryType.POLYGON) & shapely.is_valid(c_after)
        whole[changed[whole[changed]]] &= shapely.get_num_interior_rings(after[changed[whole[changed]]]) == 0
        ok = whole & (area >= 0.5 * state.area[rows])
        cut = ok & (area < (1.0 - 1e-9) * state.area[rows])  # an overlap, not a touch or round-off
        self.unrelieved += int((~ok).sum())
        take = rows[cut]
        if take.size:
            self.overlap_relieved += float((state.area[take] - area[cut]).sum())
            h = state.mass[take] / (state.ice_density * area[cut])
            x0, y0, spin = state.x[take].copy(), state.y[take].copy(), state.inertia[take] * state.omega[take]
            state.reshape(take, list(after[cut]), h=h, motion="inelastic")
            shift = np.hypot(state.x[take] - x0, state.y[take] - y0)
            self.relief_com_shift += float(shift.sum())
            self.relief_com_shift_max = max(self.relief_com_shift_max, float(shift.max()))
            self.relief_spin_removed += float(np.abs(spin - state.inertia[take] * state.omega[take]).sum())

    def split(self, state, rows, time) -> np.ndarray:
        """Replace floes ``rows`` by their Voronoi pieces moving with the rigid parent; return the new ids."""
        self.relieve(state, rows)
        polys = row_polygons(state, rows)
        pieces, parent = voronoi_pieces(polys, self.params.pieces, self.rng)
        prow = rows[parent]
        ids = state.add(pieces, state.h[prow], alpha=state.alpha[prow], time=time,
                        parents=state.id[prow][:, None].tolist(), process=self.key, motion="rigid")
        self.count += rows.size
        self.last_call = int(rows.size)
        self.pieces_made += ids.size
        self.mass_fractured += float(state.mass[rows].sum())
        state.remove(rows)
        return ids

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        """Per floe at output times: ``fracture_failing`` (1 where the criterion fails the floe's
        current stress and the floe is eligible) and, for a criterion with a ``strength``
        (Hibler), ``fracture_strength`` ``P`` (Pa) as the criterion computes it now."""
        out = {}
        if hasattr(self.criterion, "strength"):
            P = np.broadcast_to(np.asarray(self.criterion.strength(state), dtype=float), (state.n,)).copy() \
                if state.n else np.zeros(0)
            out[f"{self.key}_strength"] = (P, {"units": "Pa", "long_name": f"strength P of the {self.key} criterion"})
        if state.n:
            failing = self.failing(state) & self.eligible(state)
        else:
            failing = np.zeros(0, dtype=bool)
        out[f"{self.key}_failing"] = (failing.astype(np.int8), {
            "units": "1", "long_name": f"1 where the {self.key} criterion fails the floe's current stress"})
        return out

    @floesim.hookimpl
    def floesim_finalize(self, simulation):
        if simulation.writer is not None:
            simulation.writer.set_attrs(**{f"{self.key}_per_call": self.per_call})

    @floesim.hookimpl
    def floesim_summary(self, state, clock):
        k = self.key
        return {
            f"{k}_count": (self.count, {"units": "1", "long_name": "floes fractured (cumulative)"}),
            f"{k}_pieces": (self.pieces_made, {"units": "1", "long_name": "floes created by fracture (cumulative)"}),
            f"{k}_mass": (self.mass_fractured, {"units": "kg", "long_name": "mass of fractured floes (cumulative)"}),
            f"{k}_overlap_relieved": (self.overlap_relieved, {
                "units": "m2", "long_name": "overlap with neighbours cut out of fractured floes (cumulative)"}),
            f"{k}_unrelieved": (self.unrelieved, {
                "units": "1", "long_name": "fractured floes split without cutting their overlaps (cumulative)"}),
            f"{k}_relief_com_shift": (self.relief_com_shift, {
                "units": "m", "long_name": "centre-of-mass shift of failed floes by cutting out their overlaps "
                                          "(cumulative)"}),
            f"{k}_relief_com_shift_max": (self.relief_com_shift_max, {
                "units": "m",
                "long_name": "largest centre-of-mass shift of a failed floe by cutting out its overlaps"}),
            f"{k}_relief_spin_removed": (self.relief_spin_removed, {
                "units": "kg m2 s-1", "long_name": "spin angular momentum given up by failed floes whose overlaps "
                                                   "were cut (no energy gain; cumulative)"}),
            f"{k}_calls": (self.calls, {"units": "1", "long_name": "fracture calls (cumulative)"}),
            f"{k}_last_call": (self.last_call, {"units": "1",
                                                "long_name": "floes fractured at the latest call (not cumulative)"}),
        }
