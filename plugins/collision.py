"""Floe–floe, wall and coast contacts (PHYSICS.md section 4, paper 3.4).

Each step: bounding-circle broad phase on a uniform grid (O(N), with ghost
shifts across periodic sides), exact overlap regions of every candidate pair
(:mod:`floesim.overlap`, convex or concave, several regions per pair), then
per region k:

* normal ``n``: perpendicular to the chord when the region has exactly two
  boundary crossings, otherwise the length-weighted mean of the inward
  normals of the region's edges on floe i's boundary; its sign is chosen so
  that moving i along ``n`` shrinks the overlap to first order
  (``n · (e_j − e_i) > 0`` with ``e_i``, ``e_j`` the length-weighted outward
  normals of the region edges on each boundary: the area derivative);
* normal force on i ``K A_k n``, ``K = E h_i h_j / (h_i r_j + h_j r_i)``,
  ``r = sqrt(area)``; against a wall or coast (infinite stiffness)
  ``K = E h_i / r_i``;
* tangential force from the rigid-body relative velocity at the region
  centroid ``R``: ``v_t = [(U_j + ω_j ẑ×(R−X_j)) − (U_i + ω_i ẑ×(R−X_i))]·t``;
  ``friction: paper`` is eq. 6–8, ``c_k G Δt |F_n| v_t`` capped at
  ``μ|F_n|``; ``friction: spring`` is an incremental tangential spring
  (Cundall–Strack) ``F_t = k_t δ_t``, ``δ_t += v_t Δt``, slipping at
  ``μ|F_n|``, with ``k_t = K (G/E) c_k``: the normal contact's stiffness law
  with the shear modulus (``G c_k`` alone, as PHYSICS.md writes it, lacks the
  plate's ``h/r`` and would be ~10³ times stiffer than the normal spring —
  unstable at any practical step);
* the force acts at ``R``, equal and opposite on the two floes (Newton's
  third law to round-off), with torques about each centroid;
* floe stress (eq. 9) ``σ_i = 1/(2 V_i) Σ_k (f_k ⊗ r_k + r_k ⊗ f_k)``.

Walls are half-planes beyond each ``wall``/``moving`` side (a moving wall
carries its velocity into friction); coasts are static polygons from
``coast.source``.  Ice-on-ice regions larger than
``pathological_fraction`` of the smaller floe (one floe deep inside another)
are counted and logged every step they occur, or stop the run
(``on_pathological: error``).  The stable step ``C sqrt(m_eff / (K c_k))``
over current contacts (``m_eff`` the effective mass of the contact along
``n``, rotation included: ``1/m_eff = Σ 1/m + (r × n)²/I``) is compared
with the step each time forces are
computed (``on_unstable_dt: warn | error``); ``run.substeps`` sub-steps the
force/integration cycle.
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
from floesim.errors import ConfigError, InstabilityError
from floesim.overlap import decompose_polygons, overlap_regions, polygon_is_convex
from floesim.plugin import Plugin
from floesim.shape_cache import ShapeCache
from floesim.state import FieldSpec

log = logging.getLogger("floesim.collision")
FRICTIONS = ("paper", "spring", "none")
ACTIONS = ("warn", "error")
STRESS = "stress"


@numba.njit(cache=True)
def _contact_forces(pair, area, cx, cy, n_points, c0x, c0y, c1x, c1y, chord, eix, eiy, ejx, ejy,
                    pair_i, pair_j, shift_x, shift_y, n_floes,
                    x, y, u, v, omega, h, floe_area, mass, inertia, obstacle_u, obstacle_v,
                    E, G, mu, dt, friction, tangential, safety,
                    force_x, force_y, torque, stress, region_f, region_n, region_dt):
    """Contact forces of every overlap region; accumulate on both floes.

    ``friction``: 0 paper, 1 spring, 2 none.  ``tangential`` (m) is the spring
    displacement per region (in: previous, out: updated).  Writes per region
    ``region_f`` (Fx, Fy on floe i, |F_n|, F_t), ``region_n`` (nx, ny) and
    ``region_dt`` (the stable step of that contact, s).
    """
    g_over_e = G / E
    for r in range(pair.shape[0]):
        p = pair[r]
        i = pair_i[p]
        j = pair_j[p]
        floe_j = j < n_floes
        dx = ejx[r] - eix[r]
        dy = ejy[r] - eiy[r]
        if n_points[r] == 2 and chord[r] > 0.0:
            nx = -(c1y[r] - c0y[r]) / chord[r]
            ny = (c1x[r] - c0x[r]) / chord[r]
        else:
            nx = -eix[r]
            ny = -eiy[r]
        norm = math.sqrt(nx * nx + ny * ny)
        if norm == 0.0 or (dx == 0.0 and dy == 0.0):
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
            dx, dy = nx, ny
        nx /= norm
        ny /= norm
        if nx * dx + ny * dy < 0.0:
            nx = -nx
            ny = -ny
        ri = math.sqrt(floe_area[i])
        # Rigid-body velocities at the contact point R (region centroid).
        rix = cx[r] - x[i]
        riy = cy[r] - y[i]
        vix = u[i] - omega[i] * riy
        viy = v[i] + omega[i] * rix
        # Inverse effective mass of the contact along n, rotation included.
        arm = rix * ny - riy * nx
        inv_mass = 1.0 / mass[i] + arm * arm / inertia[i]
        if floe_j:
            rj = math.sqrt(floe_area[j])
            K = E * h[i] * h[j] / (h[i] * rj + h[j] * ri)
            rjx = cx[r] - (x[j] + shift_x[p])
            rjy = cy[r] - (y[j] + shift_y[p])
            vjx = u[j] - omega[j] * rjy
            vjy = v[j] + omega[j] * rjx
            arm = rjx * ny - rjy * nx
            inv_mass += 1.0 / mass[j] + arm * arm / inertia[j]
        else:
            K = E * h[i] / ri
            rjx = 0.0
            rjy = 0.0
            vjx = obstacle_u[j - n_floes]
            vjy = obstacle_v[j - n_floes]
        fn = K * area[r]
        c = chord[r] if chord[r] > 0.0 else math.sqrt(area[r])
        region_dt[r] = safety / math.sqrt(K * c * inv_mass)
        tx = -ny
        ty = nx
        vt = (vjx - vix) * tx + (vjy - viy) * ty
        limit = mu * fn
        ft = 0.0
        if friction == 0:
            ft = c * G * dt * fn * abs(vt)
            if ft > limit:
                ft = limit
            if vt < 0.0:
                ft = -ft
        elif friction == 1:
            kt = K * g_over_e * c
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
        force_x[i] += fx
        force_y[i] += fy
        torque[i] += rix * fy - riy * fx
        vol = 2.0 * floe_area[i] * h[i]
        stress[i, 0, 0] += 2.0 * fx * rix / vol
        stress[i, 1, 1] += 2.0 * fy * riy / vol
        sxy = (fx * riy + rix * fy) / vol
        stress[i, 0, 1] += sxy
        stress[i, 1, 0] += sxy
        if floe_j:
            force_x[j] -= fx
            force_y[j] -= fy
            torque[j] -= rjx * fy - rjy * fx
            vol = 2.0 * floe_area[j] * h[j]
            stress[j, 0, 0] -= 2.0 * fx * rjx / vol
            stress[j, 1, 1] -= 2.0 * fy * rjy / vol
            sxy = -(fx * rjy + rjx * fy) / vol
            stress[j, 0, 1] += sxy
            stress[j, 1, 0] += sxy


class Collision(Plugin):
    """Contact forces between floes, against walls and against coasts."""

    @dataclass
    class Params:
        E: float = 5e7  # Pa, Young's modulus
        nu: float = 0.3  # Poisson's ratio
        mu: float = 0.25  # friction coefficient
        friction: str = "paper"  # paper | spring | none
        min_overlap_area: float = 0.0  # m²; smaller regions exert no force
        pathological_fraction: float = 0.5  # region area / smaller floe area counted as pathological
        on_pathological: str = "warn"  # warn | error
        stable_dt_safety: float = 0.3  # C in dt <= C sqrt(m_eff / (K c)), m_eff the contact's effective mass
        on_unstable_dt: str = "warn"  # warn | error
        wall_thickness: Optional[float] = None  # m, slab depth of walls (default: domain size)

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
        self.G = p.E / (2 * (1 + p.nu))
        self._shapes = ShapeCache()  # convexity, convex pieces, cell size: rebuilt only for changed floes
        self._spring = {}
        self.pathological_count = 0
        self.unstable_dt_steps = 0
        self.contacts = None
        self.min_contact_dt = math.inf

    @floesim.hookimpl
    def floesim_state_fields(self):
        return [FieldSpec(STRESS, "Pa", "floe stress tensor from contacts this step (eq. 9)", shape=(2, 2))]

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.domain = simulation.domain
        coast = simulation.coast
        self.coast_x, self.coast_y, self.coast_offsets = coast
        n_coast = len(self.coast_offsets) - 1
        self.coast_convex = np.zeros(0, dtype=bool)
        if n_coast:
            from floesim.geometry import bounding_radius, polygon_properties

            _, cxs, cys, _ = polygon_properties(self.coast_x, self.coast_y, self.coast_offsets)
            counts = np.diff(self.coast_offsets)
            self.coast_cx, self.coast_cy = cxs, cys
            self.coast_r = bounding_radius(self.coast_x - np.repeat(cxs, counts),
                                           self.coast_y - np.repeat(cys, counts), self.coast_offsets)
            self.coast_convex = polygon_is_convex(self.coast_x, self.coast_y, self.coast_offsets)
        self.ice_density = simulation.state.ice_density

    # ------------------------------------------------------------ obstacles
    def _walls(self):
        """Slab polygons beyond each wall or moving side, with their velocities."""
        d = self.domain
        depth = self.params.wall_thickness or max(d.width, d.height)
        X0, X1, Y0, Y1 = d.x0 - depth, d.x1 + depth, d.y0 - depth, d.y1 + depth
        slabs, vel = [], []
        for side, box, velocity in (
            ("north", (X0, d.y1, X1, Y1), (0.0, -d.north_velocity)),
            ("south", (X0, Y0, X1, d.y0), (0.0, d.south_velocity)),
            ("east", (d.x1, Y0, X1, Y1), (-d.east_velocity, 0.0)),
            ("west", (X0, Y0, d.x0, Y1), (d.west_velocity, 0.0)),
        ):
            if getattr(d, side) in ("wall", "moving"):
                slabs.append((side, box))
                vel.append(velocity)
        return slabs, vel

    def _obstacle_pairs(self, state, n_floes):
        """Floe–obstacle candidates: (floe, obstacle index), obstacle polygons and velocities."""
        d = self.domain
        slabs, vel = self._walls()
        x, y, r = state.x, state.y, state.rmax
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
        n_coast = len(self.coast_offsets) - 1
        cvel = np.zeros((n_coast, 2))
        if n_coast:
            f, o, csx, csy = candidate_obstacle_pairs(
                x, y, r, self.coast_cx, self.coast_cy, self.coast_r,
                domain=(d.x0, d.x1, d.y0, d.y1), periodic_x=d.periodic_x, periodic_y=d.periodic_y)
            fi.append(f)
            oj.append(o + n_slabs)
            sx.append(csx)
            sy.append(csy)
            ox.append(self.coast_x)
            oy.append(self.coast_y)
            counts.extend(np.diff(self.coast_offsets))
        velocities = np.concatenate([np.asarray(vel, dtype=float).reshape(-1, 2), cvel])
        convex = np.concatenate([np.ones(n_slabs, dtype=bool), self.coast_convex])
        if not fi:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(1, np.int64), \
                velocities, convex
        offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
        return (np.concatenate(fi), np.concatenate(oj) + n_floes, np.concatenate(sx), np.concatenate(sy),
                np.concatenate(ox) if ox else np.zeros(0), np.concatenate(oy) if oy else np.zeros(0),
                offsets, velocities, convex)

    # --------------------------------------------------------------- forces
    def _find_contacts(self, state):
        """Overlap regions of all floe–floe (ghosts included) and floe–obstacle candidate pairs."""
        n = state.n
        d = self.domain
        px, py = state.world_vertices()
        shapes = self._shapes
        shapes.update(state.vx, state.vy, state.offsets, state.shape_key, state.rmax)
        pi, pj, sx, sy = candidate_pairs(state.x, state.y, state.rmax, domain=(d.x0, d.x1, d.y0, d.y1),
                                         periodic_x=d.periodic_x, periodic_y=d.periodic_y, cell_size=shapes.cell_size)
        fi, oj, osx, osy, ox, oy, ooff, ovel, oconvex = self._obstacle_pairs(state, n)
        # One polygon list: floes, then obstacles (walls, coasts).
        all_x = np.concatenate((px, ox)) if ox.size else px
        all_y = np.concatenate((py, oy)) if oy.size else py
        offsets = np.concatenate((state.offsets, state.offsets[-1] + ooff[1:])) if ooff.size > 1 else state.offsets
        pairs = (np.concatenate((pi, fi)), np.concatenate((pj, oj)), np.concatenate((sx, osx)),
                 np.concatenate((sy, osy)))
        convex = np.concatenate((shapes.is_convex, oconvex[:len(offsets) - 1 - n]))
        regions = overlap_regions(all_x, all_y, offsets, *pairs, is_convex=convex, decomposition=shapes.decomposition,
                                  min_area=self.params.min_overlap_area)
        return regions, pairs, ovel

    def _forces(self, state, dt, regions, pairs, ovel, tangential, force_x, force_y, torque, stress):
        """Run the contact kernel; return per-region (force, normal, stable dt)."""
        nreg = regions.n_regions
        region_f = np.zeros((nreg, 4))
        region_n = np.zeros((nreg, 2))
        region_dt = np.full(nreg, np.inf)
        _contact_forces(regions.pair, regions.area, regions.cx, regions.cy, regions.n_points,
                        regions.chord_x0, regions.chord_y0, regions.chord_x1, regions.chord_y1, regions.chord,
                        regions.edge_nx, regions.edge_ny, regions.edge_jx, regions.edge_jy,
                        *pairs, state.n,
                        state.x, state.y, state.u, state.v, state.omega, state.h, state.area, state.mass, state.inertia,
                        ovel[:, 0].copy(), ovel[:, 1].copy(),
                        self.params.E, self.G, self.params.mu, dt, FRICTIONS.index(self.params.friction),
                        tangential, self.params.stable_dt_safety,
                        force_x, force_y, torque, stress, region_f, region_n, region_dt)
        return region_f, region_n, region_dt

    @floesim.hookimpl
    def floesim_add_forces(self, state, clock):
        stress = state.fields[STRESS]
        stress[:] = 0.0
        if state.n == 0:
            self.contacts = None
            return
        regions, pairs, ovel = self._find_contacts(state)
        pair_i, pair_j = pairs[0], pairs[1]
        tangential = self._spring_history(state, regions, *pairs)
        region_f, region_n, region_dt = self._forces(state, clock.dt, regions, pairs, ovel, tangential,
                                                     state.force_x, state.force_y, state.torque, stress)
        if self.params.friction == "spring":
            self._store_spring(tangential)
        self.contacts = {"regions": regions, "pair_i": pair_i, "pair_j": pair_j, "shift_x": pairs[2],
                         "shift_y": pairs[3], "force": region_f, "normal": region_n}
        self._check_pathological(state, regions, pair_i, pair_j, state.n, clock)
        self.min_contact_dt = float(region_dt.min()) if regions.n_regions else math.inf
        if clock.dt > self.min_contact_dt:
            self._unstable_dt(state, clock, regions, pair_i, pair_j, region_dt)

    def _contact_keys(self, state, regions, pair_i, pair_j, shift_x, shift_y):
        """An int64 key per region that persists while a contact lasts.

        Built from the two floe ids (an obstacle k counts as id ``2**24 - 1 - k``),
        the ghost-shift direction and the region's ordinal within its pair.
        """
        p = regions.pair
        n = state.n
        i = pair_i[p]
        j = pair_j[p]
        id_i = state.id[i]
        id_j = np.where(j < n, state.id[np.minimum(j, n - 1)], (1 << 24) - 1 - (j - n))
        first = np.r_[True, p[1:] != p[:-1]] if p.size else np.zeros(0, dtype=bool)
        ordinal = np.arange(p.size) - np.maximum.accumulate(np.where(first, np.arange(p.size), 0))
        side = (np.sign(shift_x[p]).astype(np.int64) + 1) * 3 + np.sign(shift_y[p]).astype(np.int64) + 1
        return ((id_i * (1 << 24) + id_j) * 9 + side) * 16 + np.minimum(ordinal, 15)

    def _spring_history(self, state, regions, pair_i, pair_j, shift_x, shift_y):
        """Previous tangential displacement of each region's contact (0 for a new contact)."""
        tangential = np.zeros(regions.n_regions)
        if self.params.friction != "spring":
            return tangential
        keys = self._contact_keys(state, regions, pair_i, pair_j, shift_x, shift_y)
        old_keys, old_values = self._spring.get("keys"), self._spring.get("values")
        if old_keys is not None and old_keys.size:
            pos = np.minimum(np.searchsorted(old_keys, keys), old_keys.size - 1)
            hit = old_keys[pos] == keys
            tangential[hit] = old_values[pos[hit]]
        self._spring_keys = keys
        return tangential

    def _store_spring(self, tangential):
        order = np.argsort(self._spring_keys)
        self._spring = {"keys": self._spring_keys[order], "values": tangential[order]}

    def _check_pathological(self, state, regions, pair_i, pair_j, n, clock):
        if regions.n_regions == 0:
            return
        i = pair_i[regions.pair]
        j = pair_j[regions.pair]
        floe_j = j < n
        smaller = np.where(floe_j, np.minimum(state.area[i], state.area[np.where(floe_j, j, 0)]), state.area[i])
        bad = regions.area > self.params.pathological_fraction * smaller
        if bad.any():
            count = int(bad.sum())
            self.pathological_count += count
            ids = sorted(set(state.id[i[bad]].tolist()) | set(state.id[j[bad & floe_j]].tolist()))
            message = (f"step {clock.iteration + 1}: {count} contact(s) overlap more than "
                       f"{self.params.pathological_fraction:g} of the smaller floe (floes {ids[:10]})")
            if self.params.on_pathological == "error":
                raise InstabilityError(message + "; collision.on_pathological=error", step=clock.iteration + 1,
                                       time=clock.time, floe_ids=ids)
            log.warning(message)

    def _unstable_dt(self, state, clock, regions, pair_i, pair_j, region_dt):
        self.unstable_dt_steps += 1
        r = int(np.argmin(region_dt))
        i = pair_i[regions.pair[r]]
        j = pair_j[regions.pair[r]]
        who = f"floes {state.id[i]} and {state.id[j]}" if j < state.n else f"floe {state.id[i]} and a boundary"
        message = (f"step {clock.iteration + 1}: time step {clock.dt:g} s exceeds the contact-stable bound "
                   f"{region_dt[r]:.3g} s ({who}); lower run.dt or raise run.substeps")
        if self.params.on_unstable_dt == "error":
            raise InstabilityError(message, step=clock.iteration + 1, time=clock.time,
                                   floe_ids=[int(state.id[i])] + ([int(state.id[j])] if j < state.n else []))
        if self.unstable_dt_steps == 1 or self.unstable_dt_steps % 1000 == 0:
            log.warning("%s (%d step(s) so far)", message, self.unstable_dt_steps)

    @floesim.hookimpl
    def floesim_stable_dt(self, state):
        """Stable step ``C sqrt(m_eff / (K c_k))`` over the contacts of the current
        state (evaluated into scratch arrays if forces were not computed yet);
        ``None`` when no floes touch."""
        if self.contacts is None:
            if state.n == 0:
                return None
            regions, pairs, ovel = self._find_contacts(state)
            scratch = [np.zeros(state.n) for _ in range(3)] + [np.zeros((state.n, 2, 2))]
            _, _, region_dt = self._forces(state, 0.0, regions, pairs, ovel, np.zeros(regions.n_regions), *scratch)
            return float(region_dt.min()) if regions.n_regions else None
        return self.min_contact_dt if self.contacts["regions"].n_regions else None

    @floesim.hookimpl
    def floesim_diagnostics(self, state, clock):
        return {STRESS: (state.fields[STRESS].copy(), {"units": "Pa", "long_name": "floe contact stress tensor"})}

    @floesim.hookimpl
    def floesim_finalize(self, simulation):
        if simulation.writer is not None:
            simulation.writer.set_attrs(pathological_contacts=self.pathological_count,
                                        unstable_dt_steps=self.unstable_dt_steps)
