"""The fused (one scalar per pair) VLM kernels equal the shared Biot-Savart kernels
projected on a direction: values and gradients."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxwing.aerodynamics import vlm_kernels
from jaxwing.aerodynamics.biot_savart import segment_velocity, semi_infinite_velocity


def _soa(x):
    return tuple(x[..., k] for k in range(3))


def test_projected_kernels_equal_biot_savart_values_and_gradients():
    rng = np.random.default_rng(1)
    p = jnp.asarray(rng.normal(size=(7, 1, 3)))
    w = jnp.asarray(rng.normal(size=(7, 1, 3)))
    a = jnp.asarray(rng.normal(size=(1, 5, 3)))
    b = a + jnp.asarray(rng.normal(size=(1, 5, 3)))
    d = jnp.array([0.9, 0.1, 0.3]) / jnp.linalg.norm(jnp.array([0.9, 0.1, 0.3]))
    core = 1e-3

    def ref(p, w):
        return (jnp.sum(w * segment_velocity(p, a, b, core), -1), jnp.sum(w * semi_infinite_velocity(p, a, d, core), -1))

    def new(p, w):
        return (vlm_kernels.segment_dot(_soa(p), _soa(a), _soa(b), _soa(w), core),
                vlm_kernels.semi_infinite_dot(_soa(p), _soa(a), tuple(d), _soa(w), core))

    # Lagrange's identity for |r1 x r2|^2 costs a few ulps of the products: 1e-12.
    for x, y in zip(jax.jit(new)(p, w), jax.jit(ref)(p, w)):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-14)
    # Same gradient with respect to the points, including a point on a segment end.
    p = p.at[0, 0].set(a[0, 0])
    g_ref = jax.jit(jax.grad(lambda p: sum(jnp.sum(v**2) for v in ref(p, w))))(p)
    g = jax.jit(jax.grad(lambda p: sum(jnp.sum(v**2) for v in new(p, w))))(p)
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, g_ref, rtol=1e-10, atol=1e-12)


def test_vector_kernels_equal_biot_savart_values_and_gradients():
    rng = np.random.default_rng(1)
    p = jnp.asarray(rng.normal(size=(7, 1, 3)))
    a = jnp.asarray(rng.normal(size=(1, 5, 3)))
    b = a + jnp.asarray(rng.normal(size=(1, 5, 3)))
    d = jnp.array([0.9, 0.1, 0.3]) / jnp.linalg.norm(jnp.array([0.9, 0.1, 0.3]))
    core = 1e-3
    ref_s, ref_w = jax.jit(lambda p: (segment_velocity(p, a, b, core), semi_infinite_velocity(p, a, d, core)))(p)
    new_s, new_w = jax.jit(lambda p: (jnp.stack(vlm_kernels.segment(_soa(p), _soa(a), _soa(b), core), -1),
                                      jnp.stack(vlm_kernels.semi_infinite(_soa(p), _soa(a), tuple(d), core), -1)))(p)
    np.testing.assert_allclose(new_s, ref_s, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(new_w, ref_w, rtol=1e-13, atol=1e-15)
    # Same gradient with respect to the points, including a point on a segment end.
    p = p.at[0, 0].set(a[0, 0])
    g_ref = jax.jit(jax.grad(lambda p: jnp.sum(segment_velocity(p, a, b, core) ** 2)))(p)
    g = jax.jit(jax.grad(lambda p: sum(jnp.sum(v**2) for v in vlm_kernels.segment(_soa(p), _soa(a), _soa(b), core))))(p)
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, g_ref, rtol=1e-10, atol=1e-12)


def test_trailing_legs_are_the_reversed_running_sum_in_value_tangent_and_cotangent():
    # leg(i) = wake + sum_{i' >= i} edge(i'): its value (sliced sum), its tangent and
    # its transpose (triangular product) against numpy's reversed cumulative sum.
    from jaxwing.aerodynamics.vlm import _trailing_legs

    rng = np.random.default_rng(3)
    edges, wake = jnp.asarray(rng.normal(size=(5, 7, 4))), jnp.asarray(rng.normal(size=(5, 4)))
    ref = lambda e, w: np.flip(np.cumsum(np.flip(e, 1), 1), 1) + w[:, None]  # noqa: E731
    np.testing.assert_allclose(_trailing_legs(edges, wake), ref(edges, wake), rtol=1e-13, atol=1e-13)
    de, dw = jnp.asarray(rng.normal(size=edges.shape)), jnp.asarray(rng.normal(size=wake.shape))
    _, tangent = jax.jvp(_trailing_legs, (edges, wake), (de, dw))
    np.testing.assert_allclose(tangent, ref(de, dw), rtol=1e-13, atol=1e-13)
    ct = jnp.asarray(rng.normal(size=(5, 7, 4)))
    ce, cw = jax.vjp(_trailing_legs, edges, wake)[1](ct)
    # the transpose of the reversed running sum is the forward running sum
    np.testing.assert_allclose(ce, np.cumsum(np.asarray(ct), 1), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(cw, np.asarray(ct).sum(1), rtol=1e-13, atol=1e-13)


def test_lu_factor_solves_the_system_and_its_transpose():
    """vlm.lu_factor factors A^T (A's row-major layout, no transposing copy) with the
    row permutation from one native pass where available; vlm.lu_solve then solves
    A x = b and A^T x = b, for vectors and matrices, batched, to rounding (1e-12); the
    permutation is jax.lax.linalg.lu's."""
    from jaxwing.aerodynamics import vlm

    rng = np.random.default_rng(0)
    A = jnp.asarray(rng.normal(size=(40, 40)))
    b, B = jnp.asarray(rng.normal(size=40)), jnp.asarray(rng.normal(size=(40, 3)))
    f = jax.jit(vlm.lu_factor)(A)
    np.testing.assert_array_equal(f[1], jax.lax.linalg.lu(A.T)[2])
    for rhs in (b, B):
        np.testing.assert_allclose(A @ vlm.lu_solve(f, rhs), rhs, atol=1e-12)
        np.testing.assert_allclose(A.T @ vlm.lu_solve(f, rhs, trans=True), rhs, atol=1e-12)
    As = jnp.stack([A, A + 3 * jnp.eye(40)])
    x = jax.jit(jax.vmap(lambda M: vlm.lu_solve(vlm.lu_factor(M), b)))(As)
    np.testing.assert_allclose(jnp.einsum("kij,kj->ki", As, x), jnp.stack([b, b]), atol=1e-12)
