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

Second option: no YNNPACK library fusions (`xla_cpu_experimental_ynn_fusion_type`
empty). By default XLA's CPU backend hands dots and the elementwise code around them
to the YNNPACK library, one library call per fusion; the design programs' dots are
small (12 x 12 element blocks, 199 tangent directions of a 4 x 32-panel mesh), where
that call costs more than XLA's own loops. Measured A/B on two cores, interleaved,
two runs each: the full-span roll step (6 Newton iterations) 216-221 -> 163-169 ms,
the half-model pull-up step 60-69 -> 45-47 ms, compile time unchanged; the warm
`jaxwing design` of the A320 2.73-3.16 s -> 2.29-2.74 s. The 1000-panel VLM solve +
gradient, whose dots are large, is 8 % faster with YNNPACK and keeps it.

The options are fields of XLA's DebugOptions, which all backends share; only the CPU
compiler reads them (not yet tried on a GPU: this project's sessions had none). JAX
accepts compiler options on top-level programs only: called
inside another transformation (an outer jit, grad or vmap), a `design_jit` function is
a plain `equinox.filter_jit` one, inlined into the outer program and compiled with the
outer program's options.
"""

from __future__ import annotations

import functools

import equinox as eqx

try:  # True when no JAX transformation is being traced
    from jax._src.core import trace_state_clean as _top_level
except ImportError:  # a JAX without it: never pass the options
    def _top_level() -> bool:
        return False

#: XLA compiler options of the design programs (see the module docstring).
DESIGN_PROGRAM_OPTIONS = {"xla_cpu_use_fusion_emitters": False, "xla_cpu_experimental_ynn_fusion_type": ""}


def design_jit(fun):
    """`equinox.filter_jit(fun)`, compiled with `DESIGN_PROGRAM_OPTIONS` when called at
    the top level (see the module docstring)."""
    top = eqx.filter_jit(fun, compiler_options=DESIGN_PROGRAM_OPTIONS)
    nested = eqx.filter_jit(fun)

    @functools.wraps(fun)
    def call(*args, **kwargs):
        return (top if _top_level() else nested)(*args, **kwargs)

    return call
