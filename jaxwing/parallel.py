"""Batches of designs or load cases spread over several devices with `jax.sharding`.

A batch is any pytree whose array leaves share a leading axis (a `LoadCase` stacked
with `jaxwing.loads.cases.stack_load_cases`, a tuple of thickness vectors, a stacked
`FlightState`, ...). `shard_batch(fn, batch, *shared)` evaluates

    jax.vmap(lambda item: fn(item, *shared))(batch)

as one `jax.jit` whose input and output shardings split the batch axis over a 1-D
device mesh (`jax.sharding.Mesh` with axis "batch", `NamedSharding(mesh, P("batch"))`);
`shared` (the aircraft model, the aerodynamic method) is replicated on every device.
XLA then runs each device's slice of the vmapped computation where the slice lives;
nothing here is CPU-specific, and float64 is kept (the package enables x64).

With one device (or `devices=[d]`) it is the plain `jit(vmap(fn))` on that device.
A batch whose size does not divide by the number of devices is padded with copies of
its last item (a valid problem, so no NaN or non-convergence from zero padding) and
the padding is cut from the result.

Compiled functions are cached per (fn, devices, shapes, static structure): pass the
same `fn` object (not a new lambda per call) to reuse the compilation.

To try several devices on a CPU-only machine, set, before JAX is imported,

    XLA_FLAGS=--xla_force_host_platform_device_count=4
"""

from __future__ import annotations

from typing import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxwing._checks import JaxwingInputError

BATCH_AXIS = "batch"


def batch_size(batch) -> int:
    """Common leading-axis length of the array leaves of `batch` (raises if they differ)."""
    leaves = [x for x in jax.tree.leaves(batch) if eqx.is_array(x)]
    if not leaves:
        raise JaxwingInputError("batch: has no array leaves to batch over")
    sizes = {int(np.shape(x)[0]) if np.ndim(x) else -1 for x in leaves}
    if len(sizes) != 1 or -1 in sizes:
        raise JaxwingInputError(f"batch: every array leaf needs the same leading (batch) axis, got sizes {sorted(sizes)}")
    n = sizes.pop()
    if n == 0:
        raise JaxwingInputError("batch: is empty (leading axis of length 0)")
    return n


def batch_mesh(devices: Sequence | None = None) -> Mesh:
    """1-D device mesh with axis "batch" over `devices` (default: all of `jax.devices()`)."""
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise JaxwingInputError("devices: need at least one device")
    return Mesh(np.asarray(devs, dtype=object), (BATCH_AXIS,))


def _pad(dyn, n: int, n_pad: int):
    if n_pad == n:
        return dyn
    take = jnp.concatenate([jnp.arange(n), jnp.full(n_pad - n, n - 1)])
    return jax.tree.map(lambda x: jnp.take(x, take, axis=0), dyn)


_CACHE: dict = {}


def _compiled(fn, mesh: Mesh, static_batch, static_shared):
    key = (fn, tuple(d.id for d in mesh.devices.flat), static_batch, static_shared)
    try:
        hit = _CACHE.get(key)
    except TypeError:  # unhashable static structure: no caching
        key, hit = None, None
    if hit is not None:
        return hit
    split = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
    whole = NamedSharding(mesh, PartitionSpec())

    def batched(dyn_batch, dyn_shared):
        shared = eqx.combine(dyn_shared, static_shared)
        return jax.vmap(lambda d: fn(eqx.combine(d, static_batch), *shared))(dyn_batch)

    compiled = jax.jit(batched, in_shardings=(split, whole), out_shardings=split)
    if key is not None:
        _CACHE[key] = compiled
    return compiled


def shard_batch(fn: Callable, batch, *shared, devices: Sequence | None = None):
    """`vmap(lambda item: fn(item, *shared))(batch)`, the batch axis split over devices.

    Args:
        fn: `fn(item, *shared) -> pytree of arrays`, for one item of the batch (a
            design, a load case); pure and jit-compatible.
        batch: pytree whose array leaves all have the same leading (batch) axis;
            non-array leaves (static fields of equinox modules) are shared by all items.
        *shared: pytrees passed unbatched to every call (replicated on every device).
        devices: the devices to use (default `jax.devices()`: every GPU, or every
            CPU device that `--xla_force_host_platform_device_count` created).

    Returns:
        The pytree `fn` returns, with a leading batch axis, sharded over the devices
        (`jax.Array`s; `np.asarray` gathers one to the host).

    Differentiable like any jitted function (the result's sharding carries over).
    """
    if not callable(fn):
        raise JaxwingInputError(f"fn: must be callable, got {type(fn).__name__}")
    n = batch_size(batch)
    mesh = batch_mesh(devices)
    n_dev = mesh.devices.size
    n_pad = -(-n // n_dev) * n_dev
    dyn_b, static_b = eqx.partition(batch, eqx.is_array)
    dyn_s, static_s = eqx.partition(shared, eqx.is_array)
    dyn_b = _pad(dyn_b, n, n_pad)
    out = _compiled(fn, mesh, static_b, static_s)(dyn_b, dyn_s)
    return out if n_pad == n else jax.tree.map(lambda x: x[:n], out)
