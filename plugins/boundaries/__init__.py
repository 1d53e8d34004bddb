"""Domain constraints after each step: periodic wrap and open-side removal.

* periodic: a centroid that crossed a side re-enters at the opposite side
  (the polygon moves with it; contacts across the side use ghost copies);
* open: a floe whose bounding circle lies entirely beyond an open side has
  left the domain; it is removed and its mass added to
  ``state.exported_mass`` (and to this plugin's per-side tally);
* moving: the side moves inward at its ``velocity`` (m/s) each step;
* wall and moving sides are contact boundaries, handled by the collision
  plugin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import floesim
from floesim.engine.plugin import Plugin
from floesim.errors import InstabilityError

SIDES = ("north", "south", "east", "west")


class DomainBoundaries(Plugin):
    """Periodic wrap and open-side removal with mass accounting."""

    saved = ("exported_by_side",)  # checkpoint state (state_dict); the rest is rebuilt by floesim_initialize

    @dataclass
    class Params:
        pass

    @floesim.hookimpl
    def floesim_initialize(self, simulation):
        self.domain = simulation.domain
        self.exported_by_side = {side: 0.0 for side in SIDES}

    @floesim.hookimpl
    def floesim_constrain(self, state, clock):
        d = self.domain
        if d.north == "moving":
            d.y1 -= d.north_velocity * clock.dt
        if d.south == "moving":
            d.y0 += d.south_velocity * clock.dt
        if d.east == "moving":
            d.x1 -= d.east_velocity * clock.dt
        if d.west == "moving":
            d.x0 += d.west_velocity * clock.dt
        if d.x1 <= d.x0 or d.y1 <= d.y0:
            # A run-time event, not a bad config: the store keeps everything up to here.
            raise InstabilityError(f"domain: moving walls met at step {clock.iteration} (t = {clock.time:g} s; "
                                   f"x0 = {d.x0:g}, x1 = {d.x1:g}, y0 = {d.y0:g}, y1 = {d.y1:g} m); a run with "
                                   f"moving sides ends before they meet: fewer run.steps or a slower "
                                   f"domain.<side>.velocity", step=clock.iteration, time=clock.time, floe_ids=[])
        if d.periodic_x:
            state.x[:] = d.x0 + np.mod(state.x - d.x0, d.width)
        if d.periodic_y:
            state.y[:] = d.y0 + np.mod(state.y - d.y0, d.height)
        leaving = {
            "east": d.east == "open" and (state.x - state.rmax > d.x1),
            "west": d.west == "open" and (state.x + state.rmax < d.x0),
            "north": d.north == "open" and (state.y - state.rmax > d.y1),
            "south": d.south == "open" and (state.y + state.rmax < d.y0),
        }
        gone = np.zeros(state.n, dtype=bool)
        for side, mask in leaving.items():
            if mask is False:
                continue
            mask = mask & ~gone
            if mask.any():
                mass = float(state.mass[mask].sum())
                self.exported_by_side[side] += mass
                state.exported_mass += mass
                gone |= mask
        if gone.any():
            state.remove(gone)

    @floesim.hookimpl
    def floesim_finalize(self, simulation):
        if simulation.writer is not None:
            simulation.writer.set_attrs(exported_mass_by_side=self.exported_by_side)
