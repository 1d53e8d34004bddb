"""Reference mechanics for the merge and reshape tests, computed apart from the code under test:
polygon moments by the shoelace sums of shapely's vertices, rigid-body sums over floes."""

import numpy as np
import shapely


def polygon_moments(polygon):
    """Area (m²), centroid (m) and polar second moment about the centroid (m⁴) of a shapely
    polygon without holes, from the triangle fan of its exterior ring."""
    xy = np.asarray(polygon.exterior.coords)[:-1]
    x0, y0 = xy.mean(axis=0)  # (a local origin, for round-off)
    x, y = xy[:, 0] - x0, xy[:, 1] - y0
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = 0.5 * c.sum()
    cx = (c * (x + xn)).sum() / (6 * area)
    cy = (c * (y + yn)).sum() / (6 * area)
    ixx = (c * (y * y + y * yn + yn * yn)).sum() / 12
    iyy = (c * (x * x + x * xn + xn * xn)).sum() / 12
    polar = ixx + iyy - area * (cx * cx + cy * cy)
    return abs(area), cx + x0, cy + y0, abs(polar)


def centre_of_mass(state, rows=None):
    """Mass-weighted centroid ``(x, y)`` (m) of floes ``rows`` (default all)."""
    rows = np.arange(state.n) if rows is None else np.asarray(rows)
    m = state.mass[rows]
    return np.array([m @ state.x[rows], m @ state.y[rows]]) / m.sum()


def rigid_sums(mass, x, y, u, v, inertia, omega):
    """Of bodies given by arrays: total mass, centre of mass, velocity of the centre of mass,
    angular momentum about it in its frame ``L*`` and the inertia ``I_rigid`` of all of them
    moving as one rigid body (parallel axes), and the kinetic energy of the motion relative
    to the centre of mass (J)."""
    M = mass.sum()
    X, Y = mass @ x / M, mass @ y / M
    U, V = mass @ u / M, mass @ v / M
    rx, ry, du, dv = x - X, y - Y, u - U, v - V
    L = np.sum(inertia * omega + mass * (rx * dv - ry * du))
    I_rigid = np.sum(inertia + mass * (rx * rx + ry * ry))
    relative = 0.5 * np.sum(mass * (du * du + dv * dv) + inertia * omega * omega)
    return dict(M=M, X=X, Y=Y, U=U, V=V, L=L, I_rigid=I_rigid, relative_energy=relative)


def floe_energy(state, rows):
    """Kinetic energy (J) of floes ``rows``, each."""
    rows = np.asarray(rows)
    return 0.5 * (state.mass[rows] * (state.u[rows] ** 2 + state.v[rows] ** 2)
                  + state.inertia[rows] * state.omega[rows] ** 2)


def union(*polygons):
    return shapely.union_all([shapely.Polygon(p) for p in polygons])
