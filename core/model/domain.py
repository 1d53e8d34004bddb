"""The rectangular model domain and the kind of each side."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Domain:
    """``[x0, x1] × [y0, y1]`` (m) with a type per side: wall, periodic, open or moving.

    ``*_velocity`` is the inward speed (m/s) of a moving wall; the wall
    positions ``x0 .. y1`` move with it as the run goes.
    """

    x0: float
    x1: float
    y0: float
    y1: float
    north: str = "wall"
    south: str = "wall"
    east: str = "wall"
    west: str = "wall"
    north_velocity: float = 0.0
    south_velocity: float = 0.0
    east_velocity: float = 0.0
    west_velocity: float = 0.0

    @classmethod
    def from_config(cls, cfg) -> "Domain":
        return cls(cfg.x0, cfg.x1, cfg.y0, cfg.y1,
                   cfg.north.type, cfg.south.type, cfg.east.type, cfg.west.type,
                   cfg.north.velocity, cfg.south.velocity, cfg.east.velocity, cfg.west.velocity)

    @property
    def periodic_x(self) -> bool:
        return self.east == "periodic"

    @property
    def periodic_y(self) -> bool:
        return self.north == "periodic"

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.height

    def box(self):
        import shapely

        return shapely.box(self.x0, self.y0, self.x1, self.y1)
