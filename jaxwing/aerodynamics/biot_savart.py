"""Induced velocity of straight vortex filaments (Biot-Savart law), shared by the
vortex lattice method and the lifting line.

All functions broadcast over leading dimensions: `points` (..., 3) against filament
end points (..., 3), so an influence matrix is one call on `points[:, None]` and
`a[None, :]`. Circulation is unity; multiply by Gamma (m^2/s).

Regularisation. The classical kernels
    v = (r1 x r2) (|r1| + |r2|) / (4 pi |r1| |r2| (|r1| |r2| + r1 . r2))   (segment a -> b),
    v = (d x r) / (4 pi |r| (|r| - d . r))                                (semi-infinite),
with r1 = p - a, r2 = p - b, r = p - a, are singular only on the filament itself, where
|r1| |r2| + r1 . r2 (or |r| - d . r) vanishes. Written as sums of squares,
    2 |r1| |r2| (|r1| |r2| + r1 . r2) = | |r2| r1 + |r1| r2 |^2,
    2 |r| (|r| - d . r) = | |r| d - r |^2,
they get a core of radius `core_radius` r_c (m) by adding r_c^2 |r0|^2 (r0 = b - a),
or r_c^2, to those squares: near the filament at distance h they equal the Rankine-like
h / (h^2 + r_c^2) form, and the core acts nowhere else. In particular a point on a
segment's extension beyond its ends (a bound midpoint of a straight lattice lies on its
neighbours' bound lines) keeps the exact, smooth velocity and its exact gradient; a
core added to |r1 x r2|^2 instead would zero the gradient across the line there (a
1e-3 error in vertex gradients of a straight wing's lift). The squares also need no
cancelling difference (r1 . r2 -> -|r1| |r2| near a segment), so they stay accurate
in floating point. Norms use sqrt(r.r + tiny^2) so that a point on a filament end
(|r| = 0) has a finite gradient too (the "double-where" trap of the design notes).
Note: the gradient of the velocity with respect to a point moving off a filament scales
like 1/r_c^2; evaluate self-induction of a bound segment only where it is exactly zero
by construction, or mask it out.
"""

from __future__ import annotations

import jax.numpy as jnp

# Below this length (m) a norm is treated as zero-safe; well under any panel size.
_TINY = 1e-12
_FOUR_PI = 4.0 * jnp.pi


def _safe_norm(r):
    return jnp.sqrt(jnp.sum(r * r, axis=-1) + _TINY**2)


def segment_velocity(points, a, b, core_radius=1e-8):
    """Velocity (..., 3) induced at `points` by a unit-strength segment from `a` to `b`.

    Vorticity points from `a` to `b` (right-hand rule). Exact for a point off the line
    and off the core; zero on the line's extension beyond the segment.
    """
    r0 = b - a
    r1 = points - a
    r2 = points - b
    n1 = _safe_norm(r1)[..., None]
    n2 = _safe_norm(r2)[..., None]
    g = n2 * r1 + n1 * r2  # |g|^2 = 2 |r1| |r2| (|r1| |r2| + r1 . r2)
    den = jnp.sum(g * g, axis=-1) + core_radius**2 * jnp.sum(r0 * r0, axis=-1) + _TINY**4
    return jnp.cross(r1, r2) * ((n1 + n2)[..., 0] / (0.5 * _FOUR_PI * den))[..., None]


def semi_infinite_velocity(points, a, direction, core_radius=1e-8):
    """Velocity at `points` of a unit semi-infinite filament from `a` to infinity along
    the unit vector `direction` (vorticity pointing away from `a`)."""
    r1 = points - a
    h = _safe_norm(r1)[..., None] * direction - r1  # |h|^2 = 2 |r1| (|r1| - d . r1)
    den = jnp.sum(h * h, axis=-1) + core_radius**2 + _TINY**4
    return jnp.cross(direction, r1) / (0.5 * _FOUR_PI * den)[..., None]


def horseshoe_velocity(points, a, b, direction, core_radius=1e-8, include_bound=True):
    """Velocity at `points` of a unit horseshoe vortex: a trailing leg from infinity to
    `a` (along -`direction`), a bound segment `a` -> `b`, and a trailing leg from `b`
    to infinity along `direction` (the freestream direction, unit vector).

    With `include_bound=False` only the two trailing legs are returned (Trefftz-plane
    and lifting-line self-induction use this).
    """
    v = semi_infinite_velocity(points, b, direction, core_radius) - semi_infinite_velocity(
        points, a, direction, core_radius
    )
    if include_bound:
        v = v + segment_velocity(points, a, b, core_radius)
    return v
