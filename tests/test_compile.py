"""`jaxwing.design_jit`: equinox.filter_jit with XLA options, at the top level and
inside other transformations (where JAX refuses compiler options on a nested jit)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing import design_jit
from jaxwing._compile import DESIGN_PROGRAM_OPTIONS, SMALL_DOT_OPTIONS, supported_options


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
    # XLA accepts the options that it knows (an unknown option is refused at compile time)
    for options in (DESIGN_PROGRAM_OPTIONS, {**DESIGN_PROGRAM_OPTIONS, **SMALL_DOT_OPTIONS}):
        compiled = eqx.filter_jit(_f, compiler_options=supported_options(options)).lower(x, 2).compile()
        np.testing.assert_allclose(compiled(x, 2), _f(x, 2), rtol=1e-15)
    assert DESIGN_PROGRAM_OPTIONS == {"xla_cpu_use_fusion_emitters": False}
    assert SMALL_DOT_OPTIONS == {"xla_cpu_experimental_ynn_fusion_type": ""}


def test_options_this_xla_does_not_know_are_left_out():
    # jaxlib 0.6.2 (the newest on Python 3.10) refuses the YNNPACK option: every design
    # program failed there with 'No such compile option' instead of compiling without it
    assert supported_options({"xla_cpu_no_such_option_anywhere": True}) == {}
    assert supported_options(DESIGN_PROGRAM_OPTIONS) == DESIGN_PROGRAM_OPTIONS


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


# ------------------------------------------------------------- the program cache


def _step(x, w, n: int, label: str):
    """A small 'design program': arrays, a static int, non-array outputs."""
    return {"y": jnp.cumsum(jnp.sin(x) ** n) @ w, "label": label, "n": n}, jnp.linalg.solve(w, x)


def _checked_step(x):
    return eqx.error_if(x, x < 0.0, "x: negative")  # a host callback: does not export


@pytest.fixture
def program_cache(tmp_path):
    from jaxwing import _program_cache as pc

    pc.disable()
    pc.enable(tmp_path, packages=(__name__.split(".")[0],))
    before = dict(pc.stats)
    yield pc, tmp_path, lambda: {k: pc.stats[k] - before[k] for k in before}
    pc.disable()


def _expected(x, w, n):
    return np.cumsum(np.sin(x) ** n) @ w, np.linalg.solve(w, x)


def test_program_cache_exports_once_then_loads_the_same_program(program_cache):
    pc, directory, counts = program_cache
    x, w = jnp.linspace(0.1, 1.0, 4), jnp.eye(4) * 2.0 + 0.1
    f = design_jit(_step)
    out, solved = f(x, w, 3, "a")
    y, s = _expected(np.asarray(x), np.asarray(w), 3)
    np.testing.assert_allclose(out["y"], y, rtol=1e-14)
    np.testing.assert_allclose(solved, s, rtol=1e-14)
    assert out["label"] == "a" and out["n"] == 3  # static outputs come back as they were
    assert counts() == {"exported": 1, "loaded": 0, "unsupported": 0}
    f(x + 1.0, w, 3, "a")  # same signature: held in memory
    assert counts()["exported"] == 1 and len(list(directory.iterdir())) == 1
    # a new process (memory forgotten) loads the file instead of tracing
    pc.disable()
    pc.enable(directory, packages=(__name__.split(".")[0],))
    out2, solved2 = f(x, w, 3, "a")
    assert counts() == {"exported": 1, "loaded": 1, "unsupported": 0}
    np.testing.assert_array_equal(out2["y"], out["y"])
    np.testing.assert_array_equal(solved2, solved)
    # an unreadable file (truncated, another format) is replaced, not trusted
    (path,) = directory.iterdir()
    path.write_bytes(b"not a program")
    pc.disable()
    pc.enable(directory, packages=(__name__.split(".")[0],))
    np.testing.assert_array_equal(f(x, w, 3, "a")[0]["y"], out["y"])
    assert counts() == {"exported": 2, "loaded": 1, "unsupported": 0} and path.read_bytes() != b"not a program"
    # another static value or shape is another program
    np.testing.assert_allclose(f(x, w, 2, "a")[0]["y"], _expected(np.asarray(x), np.asarray(w), 2)[0], rtol=1e-14)
    assert f(x, w, 3, "b")[0]["label"] == "b"
    f(jnp.ones(3), jnp.eye(3), 3, "a")
    assert counts()["exported"] == 5 and len(list(directory.iterdir())) == 4
    # the directory stays bounded: the oldest files go first
    pc.MAX_FILES, kept = 2, pc.MAX_FILES
    try:
        f(jnp.ones(2), jnp.eye(2), 3, "a")
    finally:
        pc.MAX_FILES = kept
    assert len(list(directory.iterdir())) == 2


def test_program_cache_keeps_to_the_plain_path_where_it_cannot_be_sure(program_cache):
    pc, directory, counts = program_cache
    x, w = jnp.linspace(0.1, 1.0, 4), jnp.eye(4)
    # a host callback does not export: run as before, its check still raises
    g = design_jit(_checked_step)
    np.testing.assert_array_equal(g(x), x)
    with pytest.raises(Exception, match="x: negative"):
        jax.block_until_ready(g(-x))
    assert counts()["unsupported"] == 1
    # a closure or a callable static argument: never to disk
    k = 2.0
    np.testing.assert_allclose(design_jit(lambda y: k * y)(x), 2.0 * x, rtol=1e-15)
    np.testing.assert_allclose(design_jit(_step)(x, w, 3, np.sin)[1], x, rtol=1e-15)
    # inside a transformation: the plain nested jit
    np.testing.assert_allclose(jax.jit(lambda y: design_jit(_step)(y, w, 2, "a")[1])(x), x, rtol=1e-15)
    assert counts() == {"exported": 0, "loaded": 0, "unsupported": 1}
    # the failed export is remembered: a later process does not try it again
    (marker,) = directory.iterdir()
    assert marker.suffix == ".unsupported" and marker.stat().st_size == 0
    pc.disable()
    pc.enable(directory, packages=(__name__.split(".")[0],))
    tried = []
    real_export, pc._export = pc._export, lambda *a: tried.append(a) or real_export(*a)
    try:
        np.testing.assert_array_equal(g(x), x)
    finally:
        pc._export = real_export
    assert not tried and counts()["unsupported"] == 2


def test_program_cache_serves_a_second_process(tmp_path):
    """The real case: two processes, the second loads what the first exported."""
    import subprocess
    import sys
    import textwrap

    (tmp_path / "prog_mod.py").write_text(textwrap.dedent("""
        import sys
        import jax.numpy as jnp
        import jaxwing
        from jaxwing import _program_cache as pc

        def step(x, n: int):
            return jnp.cumsum(x ** n)

        pc.enable(sys.argv[1], packages=("prog_mod", "__main__"))
        print(float(jaxwing.design_jit(step)(jnp.arange(4.0), 2)[-1]), pc.stats["exported"], pc.stats["loaded"])
    """))
    runs = [subprocess.run([sys.executable, str(tmp_path / "prog_mod.py"), str(tmp_path / "cache")],
                           capture_output=True, text=True, timeout=120, cwd=tmp_path) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr[-2000:]
    assert [r.stdout.split() for r in runs] == [["14.0", "1", "0"], ["14.0", "0", "1"]]


@pytest.mark.parametrize("given", [None, "20"])
def test_import_shortens_openblas_spin_unless_the_user_set_it(given):
    """Importing jaxwing sets OPENBLAS_THREAD_TIMEOUT=4 before scipy's OpenBLAS (JAX's CPU
    LAPACK) loads, so that its threads sleep after an LU instead of spinning on the cores
    the next kernel needs; a value the user set is kept."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_THREAD_TIMEOUT"}
    if given is not None:
        env["OPENBLAS_THREAD_TIMEOUT"] = given
    code = ("import os, jaxwing\n"
            "loaded = 'scipy.libs' in open('/proc/self/maps').read() if os.path.exists('/proc/self/maps') else False\n"
            "print(os.environ['OPENBLAS_THREAD_TIMEOUT'], loaded)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == (given or "4")
    assert out[1] == "False"  # not yet loaded at import: the setting takes effect


def test_lapack_workaround_is_gated_on_the_jaxlib_version(monkeypatch):
    """`jaxwing._lapack` maps a vmapped LAPACK call one matrix at a time only on the
    jaxlibs whose batched kernels can deadlock (before 0.11.1); elsewhere jax batches it.
    Either way `one_at_a_time(fn)` gives fn's values under vmap, and no derivative."""
    import re

    from jaxwing import _lapack

    assert _lapack.batched_lapack_can_hang("0.10.2") and _lapack.batched_lapack_can_hang("0.11.0")
    assert not _lapack.batched_lapack_can_hang("0.11.1") and not _lapack.batched_lapack_can_hang("0.12.0.dev20260101")
    As = jnp.asarray(np.stack([np.eye(3) * 2.0, -np.eye(3), np.diag([1.0, -2.0, 3.0])]))
    for gated in (True, False):
        monkeypatch.setattr(_lapack, "BATCHED_LAPACK_CAN_HANG", gated)
        sign = _lapack.one_at_a_time(lambda A: jnp.linalg.slogdet(A)[0])
        batched = jax.jit(jax.vmap(sign))
        dims = re.findall(r"custom_call @lapack_dgetrf_ffi.*?num_batch_dims = \"(\d+)\"", batched.lower(As).as_text())
        assert dims and all(d == ("0" if gated else "1") for d in dims)
        np.testing.assert_array_equal(batched(As), [1.0, -1.0, -1.0])
        logdet = _lapack.one_at_a_time(lambda A: jnp.linalg.slogdet(A)[1])  # d/dA = A^-T without the wrapper
        np.testing.assert_allclose(float(logdet(As[0])), 3 * np.log(2.0), rtol=1e-15)
        assert not np.any(np.asarray(jax.grad(logdet)(As[0])))


def test_program_cache_keeps_programs_with_the_native_kernels(tmp_path):
    """A design program calls jaxwing's native custom calls (the LU's pivots, the
    lattice kernels) where they are available; `jax.export` refuses custom calls it
    does not know unless told, and the cache once kept nothing but `.unsupported`
    markers (issue 31 item 11). A program with the VLM's LU (`vlm.lu_factor`, whose
    permutation is the native `jaxwing_pivots_to_permutation`) exports in one process
    and loads in the next, with the same values and no warning."""
    import subprocess
    import sys
    import textwrap

    (tmp_path / "lu_mod.py").write_text(textwrap.dedent("""
        import sys, warnings
        warnings.simplefilter("error")
        import jax.numpy as jnp
        import jaxwing
        from jaxwing import _program_cache as pc
        from jaxwing.aerodynamics import native
        from jaxwing.aerodynamics.vlm import lu_factor, lu_solve

        def solve(A, b):
            return lu_solve(lu_factor(A), b)

        pc.enable(sys.argv[1], packages=("lu_mod", "__main__"))
        A = jnp.asarray([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 2.0, 5.0]])
        x = jaxwing.design_jit(solve)(A, jnp.asarray([1.0, 2.0, 3.0]))
        print(repr(float(x[1])), pc.stats["exported"], pc.stats["loaded"], pc.stats["unsupported"], native.available())
    """))
    runs = [subprocess.run([sys.executable, str(tmp_path / "lu_mod.py"), str(tmp_path / "cache")],
                           capture_output=True, text=True, timeout=300, cwd=tmp_path) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr[-2000:] + runs[1].stderr[-2000:]
    (x1, *first), (x2, *second) = (r.stdout.split() for r in runs)
    assert x1 == x2 and abs(float(x1) - np.linalg.solve([[4, 1, 0], [1, 3, 1], [0, 2, 5]], [1, 2, 3])[1]) < 1e-14
    assert first[:3] == ["1", "0", "0"] and second[:3] == ["0", "1", "0"]
    assert not list((tmp_path / "cache").glob("*.unsupported"))
