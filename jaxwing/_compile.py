"""XLA settings of jaxwing's compiled design programs.

`design_jit` is `equinox.filter_jit` with `DESIGN_PROGRAM_OPTIONS`, for the programs
made of many small operations: the self-design step (with the coupled aeroelastic
solve inside it), the stability matrices and the optimisation objective. They are
compile-bound: one call runs for tenths of a second after a compilation of half a
minute or more.

XLA's CPU backend compiles them about twice as fast with its classic (non-MLIR) fusion
emitters, and they run no slower. Measured A/B on two cores: the A320 sizing step (16
elements, 4 x 16 panels per half wing) compile 36.5 s -> 19-28 s, run 160-170 ms ->
122-142 ms; the optimiser's value and gradient over four cases compile 246 s -> 179 s,
run 420 ms -> 302 ms warm; a cold `jaxwing design` 168 s -> 88 s. Programs with large
dense kernels keep XLA's defaults: with the classic emitters the 1000-panel VLM solve
+ gradient runs 1.5 s -> 2.0 s and the 1000-panel coupled solve 6.2 s -> 6.9 s, so
`jaxwing.aerodynamics`, `jaxwing.structures` and `solve_aeroelastic` itself do not
use `design_jit`.

`design_jit(fun, small_dots=True)` adds `SMALL_DOT_OPTIONS`: no YNNPACK library
fusions (`xla_cpu_experimental_ynn_fusion_type` empty). By default XLA's CPU backend
hands dots and the elementwise code around them to the YNNPACK library, one library
call per fusion. Where every dot is small (12 x 12 element blocks, 199 tangent
directions of a 4 x 32-panel mesh) that call costs more than XLA's own loops; where
the dots are large it pays. Measured A/B on two cores, interleaved: the full-span
roll step (6 Newton iterations) 216-221 -> 163-169 ms and the half-model pull-up step
60-69 -> 45-47 ms without YNNPACK, compile time unchanged; the optimiser's value and
gradient over four cases 820 -> 651 ms cold, 289 -> 270 ms warm; the warm `jaxwing
design` of the A320 2.63-2.94 s -> 2.40-2.49 s (stability report 0.38-0.60 ->
0.36-0.38 s), its JSON equal to 2.2e-8. But the value and total derivatives of the
OpenAeroStruct tube wing (60 elements and 60 panels per side, dense 366-DOF
Jacobians) 615 -> 964 ms, and the 1000-panel VLM solve + gradient 1.21 -> 1.31 s: those
keep YNNPACK. So the sizing step, its vmapped batch, the stability matrices and the
optimiser's programs use `small_dots=True`, and `design_jit`'s default keeps it.

The options are fields of XLA's DebugOptions, which all backends share (an option this
jaxlib's XLA does not know is left out, `supported_options`: jaxlib 0.6.2, the newest
on Python 3.10, refuses the YNNPACK one); only the CPU compiler reads them (not yet tried on a GPU: this project's sessions had none). JAX
accepts compiler options on top-level programs only: called
inside another transformation (an outer jit, grad or vmap), a `design_jit` function is
a plain `equinox.filter_jit` one, inlined into the outer program and compiled with the
outer program's options.

At the top level a `design_jit` call also goes through `jaxwing._program_cache`: when
enabled (the CLI does, next to XLA's persistent cache), the traced program is exported
to disk and a later process loads it instead of tracing and lowering it again.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import equinox as eqx

from jaxwing import _program_cache

try:  # True when no JAX transformation is being traced
    from jax._src.core import trace_state_clean as _top_level
except ImportError:  # a JAX without it: never pass the options
    def _top_level() -> bool:
        return False

#: XLA compiler options of the design programs (see the module docstring).
DESIGN_PROGRAM_OPTIONS = {"xla_cpu_use_fusion_emitters": False}
#: Added with `design_jit(..., small_dots=True)`: no YNNPACK library fusions.
SMALL_DOT_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}


@functools.cache
def _supported(name: str, value) -> bool:
    """Whether this jaxlib's XLA accepts compiler option `name` = `value` (XLA refuses
    an option it does not know: 'No such compile option')."""
    import jax

    try:
        jax.jit(lambda x: x + 1.0).lower(1.0).compile({name: value})
    except Exception as e:  # noqa: BLE001 (XLA's error types vary between jaxlib versions)
        if "no such compile option" in str(e).lower():
            return False
        raise
    return True


def supported_options(options: dict) -> dict:
    """`options` without those this jaxlib's XLA does not know."""
    return {k: v for k, v in options.items() if _supported(k, v)}


def design_jit(fun=None, *, small_dots: bool = False):
    """`equinox.filter_jit(fun)`, compiled with `DESIGN_PROGRAM_OPTIONS` (and with
    `small_dots`, `SMALL_DOT_OPTIONS`) when called at the top level (see the module
    docstring). Also a decorator: `@design_jit` or `@design_jit(small_dots=True)`."""
    if fun is None:
        return functools.partial(design_jit, small_dots=small_dots)
    wanted = {**DESIGN_PROGRAM_OPTIONS, **(SMALL_DOT_OPTIONS if small_dots else {})}
    nested = eqx.filter_jit(fun)
    top = []  # built at the first top-level call: probing the options compiles a program

    @functools.wraps(fun)
    def call(*args, **kwargs):
        if _top_level():
            if not top:
                options = supported_options(wanted)
                top.append((options, eqx.filter_jit(fun, compiler_options=options)))
            options, jitted = top[0]
            return _program_cache.call(fun, options, jitted, args, kwargs)
        return nested(*args, **kwargs)

    return call


def enable_compilation_cache() -> None:
    """Keep XLA's compiled solves on disk between runs: a design is a few seconds of
    computation behind tens of seconds of compilation, and the compiled code only
    depends on the mesh sizes, so a second `jaxwing design` of the same aircraft (or of
    another with the same mesh) skips most of it. The directory is `$JAXWING_CACHE_DIR`
    (empty: no cache), else `~/.cache/jaxwing/xla`; a cache the caller already set (the
    test suite does) is left alone. Entries are keyed by the program, the jax version
    and the flags, so a stale one is never used. The exported design programs go to
    its `programs` subdirectory (`jaxwing._program_cache`, keyed by the sources too)."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return
    path = os.environ.get("JAXWING_CACHE_DIR", os.path.join(Path.home(), ".cache", "jaxwing", "xla"))
    if path:
        jax.config.update("jax_compilation_cache_dir", path)
        # Every program, the small ones too: a run dispatches a few hundred eager
        # operations while building the models, each far quicker to load than to compile.
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        # and the traced design programs themselves (jaxwing._program_cache), so that
        # a second run neither traces nor lowers them
        try:
            _program_cache.enable(os.path.join(path, "programs"))
        except OSError as e:  # an unwritable cache costs time, not the run
            print(f"jaxwing: note: no program cache in {path}: {e}", file=sys.stderr)
