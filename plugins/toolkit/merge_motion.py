"""Motion of a floe made by merging two bodies of ice, with no kinetic energy gained.

Welding (two floes) and ridging/rafting (a winner and the ice it takes from the
loser) both end with one uniform-thickness floe made from two rigid bodies
``a`` and ``b`` (mass ``m``, centroid ``X``, velocity ``U``, polar inertia
``I`` about ``X``, spin ``ω``).  Physically the two stick: a perfectly
inelastic merge.  The pair's own quantities (independent of the frame) are

* total mass ``M = m_a + m_b``, centre of mass ``X* = (m_a X_a + m_b X_b) / M``;
* velocity ``U' = (m_a U_a + m_b U_b) / M`` (linear momentum);
* angular momentum about ``X*`` in the centre-of-mass frame::

      L* = I_a ω_a + I_b ω_b + Σ_k m_k (X_k − X*) × (U_k − U')

* the inertia of the two moving as one rigid body, ``I_rigid = Σ_k I_k + m_k |X_k − X*|²``
  (parallel axes), whose kinetic energy ``½ M U'² + ½ L*² / I_rigid`` is the
  least any motion with that momentum and angular momentum has: a perfectly
  inelastic merge ends there, never higher.

The merged floe is a uniform-thickness polygon: its mass centroid is its area
centroid ``c``, which is generally not ``X*`` (``Δ = c − X*`` is the centre-of-mass
shift, reported by the callers), and its inertia ``I'`` about ``c`` is not
``I_rigid``.  Its motion (:func:`merged_motion`):

* ``U'`` (momentum exact);
* spin angular momentum ``S = L* · min(1, sqrt(I' / I_rigid))``, ``ω' = S / I'``.
  Where ``I' >= I_rigid`` that is ``L*`` (angular momentum about the centre of
  mass exact); where ``I' < I_rigid`` keeping ``L*`` would give the spin more
  energy than the rigid merge has, so the spin energy is kept at the rigid
  merge's, ``½ L*² / I_rigid``, and ``L* − S`` is given up (a uniform floe
  cannot carry it without gaining energy; the callers sum it in ``/summary``).
  Kinetic energy
  after, ``½ M U'² + ½ L*² / max(I', I_rigid)``, never exceeds the energy
  before (to round-off).

Why not angular momentum about a fixed point: with ``Δ ≠ 0`` that would need
``I'ω' = L* − M Δ × U'``, a spin set by the frame's velocity ``U'`` (two floes
drifting together at one velocity, no relative motion, would start to spin,
gaining energy from nothing).  The rule above is Galilean invariant; about a
fixed point ``O`` the angular momentum changes by ``M Δ × U' − (L* − S)``, the
first term being the momentum carried by the mass the uniform thickness moved.
Rules and measured cases: ``docs/merges.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def cross(ax, ay, bx, by):
    """z component of ``a × b`` (arrays)."""
    return ax * by - ay * bx


class Body(NamedTuple):
    """Rigid bodies (arrays, one entry per merge): mass (kg), centroid (m), velocity (m/s),
    polar inertia about the centroid (kg m²), spin (rad/s)."""

    mass: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    inertia: np.ndarray
    omega: np.ndarray


class Merged(NamedTuple):
    """Outcome of :func:`merged_motion` per merge."""

    u: np.ndarray  # m/s, velocity of the merged floe
    v: np.ndarray
    omega: np.ndarray  # rad/s, its spin
    shift_x: np.ndarray  # m, Δ = c − X*: where the merged floe puts the mass minus where it was
    shift_y: np.ndarray
    spin_removed: np.ndarray  # kg m²/s, L* − S (0 where I' >= I_rigid)
    energy_lost: np.ndarray  # J, kinetic energy before minus after (>= 0 to round-off)


def merged_motion(a: Body, b: Body, x_new, y_new, inertia_new) -> Merged:
    """Velocity and spin of the floes made from ``a`` and ``b`` (module docstring), whose
    centroids are ``x_new, y_new`` (m) and inertias about them ``inertia_new`` (kg m²)."""
    mass = a.mass + b.mass
    u = (a.mass * a.u + b.mass * b.u) / mass
    v = (a.mass * a.v + b.mass * b.v) / mass
    X = (a.mass * a.x + b.mass * b.x) / mass
    Y = (a.mass * a.y + b.mass * b.y) / mass
    spin = a.inertia * a.omega + b.inertia * b.omega
    rigid = a.inertia + b.inertia
    relative_energy = 0.5 * (a.inertia * a.omega ** 2 + b.inertia * b.omega ** 2)
    for body in (a, b):
        rx, ry, du, dv = body.x - X, body.y - Y, body.u - u, body.v - v
        spin = spin + body.mass * cross(rx, ry, du, dv)
        rigid = rigid + body.mass * (rx * rx + ry * ry)
        relative_energy = relative_energy + 0.5 * body.mass * (du * du + dv * dv)
    kept = spin * np.minimum(1.0, np.sqrt(inertia_new / rigid))
    omega = kept / inertia_new
    return Merged(u, v, omega, x_new - X, y_new - Y, spin - kept, relative_energy - 0.5 * kept * omega)
