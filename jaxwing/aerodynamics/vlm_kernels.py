"""Fused Biot-Savart kernels for the vortex lattice assembly.

The regularised formulas of `jaxwing.aerodynamics.biot_savart` (the same sums of
squares with the same core, zero-safe norms), on separate x, y, z component arrays.
`segment_dot` and `semi_infinite_dot` return one scalar per (point, filament) pair:
the velocity projected on a direction w given per point, w . v (the normal wash of the
influence matrix), with the cross product only inside the triple product
w . (r1 x r2). With a single output XLA fuses the whole kernel into one loop; with the
three velocity components as three outputs the CPU backend splits it into several
loops and writes the intermediates to memory, which made the assembly five times slower
(1000 panels, two cores). `tests/test_vlm_kernels.py` checks values and gradients
against biot_savart.

`segment` and `semi_infinite` return the three components (x, y, z) instead, for the
velocity matrices: one kernel with three outputs is cheaper there than three projected
ones (the cross product is shared), although XLA splits it into several loops.

Every argument is a tuple (x, y, z) of broadcast-compatible arrays.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxwing.aerodynamics.biot_savart import _FOUR_PI, _TINY


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _triple(w, u, v):
    """w . (u x v)."""
    return (w[0] * (u[1] * v[2] - u[2] * v[1]) + w[1] * (u[2] * v[0] - u[0] * v[2])
            + w[2] * (u[0] * v[1] - u[1] * v[0]))


def _segment_coeff(r1, r2):
    """(|r1| + |r2|) / (2 pi den) with den = | |r2| r1 + |r1| r2 |^2 + r_c^2 |r1 - r2|^2
    (see biot_savart): the velocity is (r1 x r2) times it. Returns (numerator, den)."""
    n1 = jnp.sqrt(_dot(r1, r1) + _TINY**2)
    n2 = jnp.sqrt(_dot(r2, r2) + _TINY**2)
    g = [n2 * u + n1 * v for u, v in zip(r1, r2)]
    r0 = [u - v for u, v in zip(r1, r2)]
    return n1 + n2, _dot(g, g), _dot(r0, r0)


def _leg_den(r1, d, core_radius):
    """| |r1| d - r1 |^2 + r_c^2 (see biot_savart): the velocity is (d x r1) / (2 pi den)."""
    n1 = jnp.sqrt(_dot(r1, r1) + _TINY**2)
    h = [n1 * di - ri for di, ri in zip(d, r1)]
    return _dot(h, h) + core_radius**2 + _TINY**4


def segment_dot(p, a, b, w, core_radius):
    """w . v at points p of a unit segment a -> b (see biot_savart.segment_velocity)."""
    r1 = [pi - ai for pi, ai in zip(p, a)]
    r2 = [pi - bi for pi, bi in zip(p, b)]
    num, g2, r0sq = _segment_coeff(r1, r2)
    return _triple(w, r1, r2) * num / (0.5 * _FOUR_PI * (g2 + core_radius**2 * r0sq + _TINY**4))


def semi_infinite_dot(p, a, d, w, core_radius):
    """w . v at p of a unit semi-infinite filament from a along the unit vector d."""
    r1 = [pi - ai for pi, ai in zip(p, a)]
    return _triple(w, d, r1) / (0.5 * _FOUR_PI * _leg_den(r1, d, core_radius))


def segment(p, a, b, core_radius):
    """Velocity at points p of a unit segment a -> b (see biot_savart.segment_velocity)."""
    r1 = [pi - ai for pi, ai in zip(p, a)]
    r2 = [pi - bi for pi, bi in zip(p, b)]
    cx = r1[1] * r2[2] - r1[2] * r2[1]
    cy = r1[2] * r2[0] - r1[0] * r2[2]
    cz = r1[0] * r2[1] - r1[1] * r2[0]
    num, g2, r0sq = _segment_coeff(r1, r2)
    coeff = num / (0.5 * _FOUR_PI * (g2 + core_radius**2 * r0sq + _TINY**4))
    return cx * coeff, cy * coeff, cz * coeff


def semi_infinite(p, a, d, core_radius):
    """Velocity at p of a unit semi-infinite filament from a along the unit vector d."""
    r1 = [pi - ai for pi, ai in zip(p, a)]
    cx = d[1] * r1[2] - d[2] * r1[1]
    cy = d[2] * r1[0] - d[0] * r1[2]
    cz = d[0] * r1[1] - d[1] * r1[0]
    coeff = 1.0 / (0.5 * _FOUR_PI * _leg_den(r1, d, core_radius))
    return cx * coeff, cy * coeff, cz * coeff
