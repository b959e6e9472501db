"""The vortex kernel against closed-form results of potential flow."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxwing.aerodynamics.biot_savart import (
    horseshoe_velocity,
    segment_velocity,
    semi_infinite_velocity,
)


def test_long_segment_tends_to_infinite_line():
    # Infinite straight vortex along +y: v = Gamma/(2 pi d) (y x z) = +x above it.
    d = 0.7
    a = jnp.array([0.0, -1e5, 0.0])
    b = jnp.array([0.0, 1e5, 0.0])
    v = segment_velocity(jnp.array([0.0, 0.0, d]), a, b)
    np.testing.assert_allclose(v, [1 / (2 * np.pi * d), 0, 0], rtol=1e-8, atol=1e-14)


def test_finite_segment_against_angle_formula():
    # v = Gamma/(4 pi d) (cos b1 - cos b2) for a point at distance d from the line.
    a = jnp.array([0.0, 0.0, 0.0])
    b = jnp.array([0.0, 2.0, 0.0])
    p = jnp.array([0.0, 0.5, 1.5])
    d = 1.5
    cos1 = 0.5 / np.hypot(0.5, d)
    cos2 = -1.5 / np.hypot(1.5, d)
    ref = (cos1 - cos2) / (4 * np.pi * d)
    v = segment_velocity(p, a, b)
    np.testing.assert_allclose(np.linalg.norm(v), ref, rtol=1e-12)


def test_semi_infinite_is_half_of_infinite_at_its_foot():
    d = 0.3
    v = semi_infinite_velocity(jnp.array([0.0, 0.0, d]), jnp.zeros(3), jnp.array([1.0, 0, 0]))
    np.testing.assert_allclose(np.linalg.norm(v), 1 / (4 * np.pi * d), rtol=1e-12)


def test_finite_and_differentiable_on_filaments():
    a = jnp.array([0.0, 0.0, 0.0])
    b = jnp.array([0.0, 1.0, 0.0])
    e = jnp.array([1.0, 0.0, 0.0])
    for p in (a, b, 0.5 * (a + b), jnp.array([0.0, 3.0, 0.0])):
        v = horseshoe_velocity(p, a, b, e, core_radius=1e-3)
        g = jax.jacfwd(lambda q: horseshoe_velocity(q, a, b, e, core_radius=1e-3))(p)
        assert np.all(np.isfinite(v)) and np.all(np.isfinite(g))


def test_velocity_gradient_on_a_filament_extension_is_exact():
    # On the line of a segment, beyond its ends (where a straight lattice's bound
    # midpoints lie with respect to their neighbours' bound segments), the velocity is
    # zero but its gradient across the line is not: at axial distances y1 from a and y2
    # from b, |v| = (cos t1 - cos t2) / (4 pi h) -> h (1/y2^2 - 1/y1^2) / (8 pi) as the
    # distance h -> 0. Likewise upstream of a semi-infinite leg, at distance L from its
    # origin, |v| -> h / (8 pi L^2). The vortex core must not act there (a core added to
    # |r1 x r2|^2 would give a zero gradient). Rounding only: 1e-12.
    a, b = jnp.zeros(3), jnp.array([0.0, 1.0, 0.0])
    p = jnp.array([0.0, 2.0, 0.0])  # y1 = 2, y2 = 1
    dv = jax.jacfwd(lambda q: segment_velocity(q, a, b))(p)[:, 2]  # d v / d z
    np.testing.assert_allclose(dv, [(1 - 1 / 4) / (8 * np.pi), 0, 0], rtol=1e-12, atol=1e-14)
    d, L = jnp.array([1.0, 0.0, 0.0]), 3.0
    dv = jax.jacfwd(lambda q: semi_infinite_velocity(q, jnp.zeros(3), d))(jnp.array([-L, 0.0, 0.0]))[:, 2]
    np.testing.assert_allclose(dv, [0, -1 / (8 * np.pi * L**2), 0], rtol=1e-12, atol=1e-14)
    # and the value close to the line, against the angle formula (h = 1e-3)
    h = 1e-3
    cos1, cos2 = 2 / np.hypot(2, h), 1 / np.hypot(1, h)
    v = segment_velocity(p + jnp.array([0.0, 0.0, h]), a, b)
    np.testing.assert_allclose(v, [(cos1 - cos2) / (4 * np.pi * h), 0, 0], rtol=1e-9, atol=1e-15)
