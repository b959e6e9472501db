"""LAPACK calls that stay unbatched under `jax.vmap`.

Why: jaxlib 0.10's batched LAPACK kernels (getrf, trsm, geev, ...) share a batch out over
XLA's intra-op thread pool and block the calling pool thread until the batch is done
(`jax::ParallelBatchMap`). When every pool thread is in such a wait (two cores, two
batched factorisations of a vmapped Newton running at once) no thread is left to run
their shares, and the process hangs at 0 % CPU (seen in `bench_batched_cases` and
`run_all`; gdb: both XLA workers in `absl::BlockingCounter::Wait` under
`jax::ParallelBatchMap` in `lapack_dgetrf_ffi`).
An unbatched call runs inline (a batch of one is never shared out), so a batch mapped
one matrix at a time (`lax.map`) cannot hang. jaxlib 0.11.1 runs the batch inline again
(jaxlib issue, not ours): from that version on (`BATCHED_LAPACK_CAN_HANG` False) the
batching rule is jax's own.

`one_at_a_time(fn)`: fn with a batching rule that maps it over the batch (where
`BATCHED_LAPACK_CAN_HANG`). Values only, whatever the jaxlib: its inputs are taken as
constants (`stop_gradient`; reverse mode through a `custom_vmap` function is not
supported, and one semantics for every version), so use it where no derivative flows:
factorisations whose solves are differentiated through their right-hand sides
(`vlm.lu_factor`), and the eigenvalues and determinants of the Newton's Jacobians (the
divergence check).
"""

from __future__ import annotations

import functools
import re

import jax
import jax.numpy as jnp
import jaxlib


def batched_lapack_can_hang(jaxlib_version: str) -> bool:
    """Whether this jaxlib's batched LAPACK kernels can deadlock XLA's pool (before
    0.11.1, see the module docstring)."""
    numbers = tuple(int(p) for p in re.findall(r"\d+", jaxlib_version)[:3])
    return numbers < (0, 11, 1)


#: This jaxlib's batched LAPACK kernels can hang a vmapped batch: map it instead.
BATCHED_LAPACK_CAN_HANG = batched_lapack_can_hang(jaxlib.__version__)


def one_at_a_time(fn):
    """`fn(*arrays)` (values only) whose `vmap` maps it over the batch (`lax.map`)
    where `BATCHED_LAPACK_CAN_HANG`, else batched as jax batches fn."""
    if not BATCHED_LAPACK_CAN_HANG:
        @functools.wraps(fn)
        def plain(*args):
            return fn(*jax.lax.stop_gradient(args))

        return plain

    @jax.custom_batching.custom_vmap
    def mapped(*args):
        return fn(*args)

    @mapped.def_vmap
    def rule(axis_size, in_batched, *args):
        full = tuple(a if b else jnp.broadcast_to(a, (axis_size,) + jnp.shape(a)) for a, b in zip(args, in_batched))
        out = jax.lax.map(lambda xs: mapped(*xs), full)
        return out, jax.tree.map(lambda _: True, out)

    @functools.wraps(fn)
    def call(*args):
        return mapped(*jax.lax.stop_gradient(args))

    return call
