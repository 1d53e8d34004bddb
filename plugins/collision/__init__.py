"""Floe–floe, wall and coast contacts (docs/physics/model.md section 4, paper 3.4).

Each step: bounding-circle broad phase on a uniform grid (O(N), with ghost
shifts across periodic sides), exact overlap regions of every candidate pair
(:mod:`floesim.geometry.overlap`, convex or concave, several regions per pair), then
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

The numba kernels are in :mod:`floesim.plugins.collision.kernels`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.engine.products import Contacts
from floesim.errors import ConfigError, InstabilityError
from floesim.geometry.broad_phase import candidate_obstacle_pairs, candidate_pairs
from floesim.geometry.overlap import decompose_polygons, overlap_regions, polygon_is_convex
from floesim.geometry.row_match import carry_values
from floesim.geometry.shape_cache import ShapeCache
from floesim.model.clock import StableBound
from floesim.model.state import FieldSpec
from floesim.params import param

from .kernels import (
    _CONTACT_KEYS, _REGION_FORCES, _SUM_MIN_FLOES, _SUM_MIN_REGIONS, _SUSPECT_CONTACTS, _accumulate_forces,
    _accumulate_ranges, _approach_bound_of, _launch_pair_normals, _rim_travel, _same_floats,
    _split_by_circles, _touching_pairs,
)

log = logging.getLogger("floesim.collision")
FRICTIONS = ("paper", "spring", "none", "capped")
ACTIONS = ("warn", "error")
STRESS = "stress"
_NO_LIMIT = StableBound(math.inf)
_REMEDY = "lower collision.E (the contact bound scales as 1/sqrt(E))"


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
        """The :class:`~floesim.engine.products.Contacts` this process updates at each force evaluation."""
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
        names = self.obstacles.names()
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

    # ------------------------------------------------------------ obstacles
    def _obstacle_pairs(self, state, n_floes, r=None):
        """Floe–obstacle candidates: (floe, obstacle index), obstacle polygons and velocities
        (``r``: bounding radii to use, default ``state.rmax``)."""
        obstacles = self.obstacles
        if obstacles.empty:
            # No obstacles (a periodic or open domain without coast): the same empty answer every step.
            if self._no_obstacles is None:
                empty = np.zeros(0, dtype=np.int64)
                self._no_obstacles = (empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                                      np.zeros(1, np.int64), np.zeros((0, 2)), np.zeros(0, dtype=bool))
            return self._no_obstacles
        d = self.domain
        slabs, vel = obstacles.walls()
        n_slabs, n_coast = len(slabs), obstacles.n_coast
        x, y = state.x, state.y
        r = state.rmax if r is None else r
        fi, oj, sx, sy = [], [], [], []
        for k, (side, _) in enumerate(slabs):
            near = {"north": y + r > d.y1, "south": y - r < d.y0, "east": x + r > d.x1, "west": x - r < d.x0}[side]
            rows = np.flatnonzero(near)
            fi.append(rows)
            oj.append(np.full(rows.size, k, dtype=np.int64))
            sx.append(np.zeros(rows.size))
            sy.append(np.zeros(rows.size))
        if n_coast:
            f, o, csx, csy = candidate_obstacle_pairs(
                x, y, r, obstacles.coast_cx, obstacles.coast_cy, obstacles.coast_r,
                domain=(d.x0, d.x1, d.y0, d.y1), periodic_x=d.periodic_x, periodic_y=d.periodic_y)
            fi.append(f)
            oj.append(o + n_slabs)
            sx.append(csx)
            sy.append(csy)
        ox, oy, offsets = obstacles.rings()  # the slabs, then the coasts: the obstacle index order
        velocities = np.concatenate([np.asarray(vel, dtype=float).reshape(-1, 2), np.zeros((n_coast, 2))])
        convex = np.concatenate([np.ones(n_slabs, dtype=bool), obstacles.coast_convex])
        return (np.concatenate(fi), np.concatenate(oj) + n_floes, np.concatenate(sx), np.concatenate(sy),
                ox, oy, offsets, velocities, convex)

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
        state, as a :class:`~floesim.model.clock.StableBound` naming the two floes (or the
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
