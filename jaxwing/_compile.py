"""XLA settings of jaxwing's compiled design programs.

`design_jit` is `equinox.filter_jit` with `DESIGN_PROGRAM_OPTIONS`, for the programs
made of many small operations: the coupled aeroelastic solve, the self-design step,
the stability matrices and the optimisation objective. They are compile-bound: one
call runs for tenths of a second after a compilation of half a minute or more.

XLA's CPU backend compiles them about a third faster with its classic (non-MLIR)
fusion emitters, and they run no slower (measured A/B on two cores, A320 sizing step,
16 elements and 4 x 16 panels per half wing: compile 36.5 s -> 19-28 s, run 160-170 ->
122-142 ms; optimisation objective value + gradient, 4 cases: see `DESIGN_PROGRAM_OPTIONS`).
Programs with large dense kernels keep XLA's defaults: the VLM solve at 1000 panels
runs 1.5 -> 2.0 s with the classic emitters (solve + gradient), so `jaxwing.aerodynamics`
and `jaxwing.structures` do not use `design_jit`.

The option is a field of XLA's DebugOptions, which every backend accepts; only the CPU
compiler reads it. JAX accepts compiler options on top-level programs only: called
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
DESIGN_PROGRAM_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def design_jit(fun):
    """`equinox.filter_jit(fun)`, compiled with `DESIGN_PROGRAM_OPTIONS` when called at
    the top level (see the module docstring)."""
    top = eqx.filter_jit(fun, compiler_options=DESIGN_PROGRAM_OPTIONS)
    nested = eqx.filter_jit(fun)

    @functools.wraps(fun)
    def call(*args, **kwargs):
        return (top if _top_level() else nested)(*args, **kwargs)

    return call
