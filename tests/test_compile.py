"""`jaxwing.design_jit`: equinox.filter_jit with XLA options, at the top level and
inside other transformations (where JAX refuses compiler options on a nested jit)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxwing import design_jit
from jaxwing._compile import DESIGN_PROGRAM_OPTIONS, SMALL_DOT_OPTIONS


def _f(x, n: int):
    return jnp.sin(x) ** n + jnp.cumsum(x)


def test_design_jit_equals_filter_jit_at_top_level_and_nested():
    x = jnp.linspace(0.1, 1.0, 5)
    ref = _f(x, 3)
    f = design_jit(_f)
    # non-array arguments are static, as with filter_jit
    np.testing.assert_allclose(f(x, 3), ref, rtol=1e-15)
    np.testing.assert_allclose(jax.jit(lambda y: f(y, 3))(x), ref, rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(lambda y: f(y, 3))(x[None]), ref[None], rtol=1e-15)
    # derivative inside grad: d/dx sum(sin^3 x + cumsum x) = 3 sin^2 x cos x + (n - i)
    g = jax.grad(lambda y: jnp.sum(f(y, 3)))(x)
    np.testing.assert_allclose(g, 3 * np.sin(x) ** 2 * np.cos(x) + np.arange(5, 0, -1), rtol=1e-13)


def test_design_jit_passes_its_options_to_the_compiler():
    x = jnp.ones(3)
    # XLA accepts the options on this backend (an unknown option is refused at compile time)
    for options in (DESIGN_PROGRAM_OPTIONS, {**DESIGN_PROGRAM_OPTIONS, **SMALL_DOT_OPTIONS}):
        compiled = eqx.filter_jit(_f, compiler_options=options).lower(x, 2).compile()
        np.testing.assert_allclose(compiled(x, 2), _f(x, 2), rtol=1e-15)
    assert DESIGN_PROGRAM_OPTIONS == {"xla_cpu_use_fusion_emitters": False}
    assert SMALL_DOT_OPTIONS == {"xla_cpu_experimental_ynn_fusion_type": ""}


def test_design_jit_small_dots_is_the_same_function():
    x = jnp.linspace(0.1, 1.0, 4)
    for f in (design_jit(_f, small_dots=True), design_jit(small_dots=True)(_f)):
        np.testing.assert_allclose(f(x, 3), _f(x, 3), rtol=1e-15)
        g = jax.grad(lambda y: jnp.sum(f(y, 3)))(x)  # nested: a plain filter_jit inside grad
        np.testing.assert_allclose(g, 3 * np.sin(x) ** 2 * np.cos(x) + np.arange(4, 0, -1), rtol=1e-13)


def _traces_a_check() -> bool:
    """Whether `run_time_check` puts its `error_if` into a trace here (the predicate
    `x < 0` is traced either way)."""
    from jaxwing._checks import run_time_check

    jaxpr = jax.make_jaxpr(lambda x: run_time_check(x, x < 0.0, "x: negative"))(1.0)
    return any(e.primitive.name != "lt" for e in jaxpr.eqns)


def test_trusted_inputs_is_per_thread():
    """Two threads tracing at once (the CLI's two workers): one leaving
    `trusted_inputs()` must not put the checks (host callbacks, which keep a program
    out of the persistent cache) back into the other's trace."""
    import threading

    from jaxwing._checks import trusted_inputs

    a_inside, b_left = threading.Event(), threading.Event()
    seen = {}

    def a():
        with trusted_inputs():
            a_inside.set()
            b_left.wait(30)
            seen["a, after b left"] = _traces_a_check()

    def b():
        a_inside.wait(30)
        with trusted_inputs():
            seen["b, inside"] = _traces_a_check()
        seen["b, after leaving"] = _traces_a_check()
        b_left.set()

    threads = [threading.Thread(target=a), threading.Thread(target=b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert seen == {"b, inside": False, "a, after b left": False, "b, after leaving": True}
    assert _traces_a_check()  # this thread never entered
