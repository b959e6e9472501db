"""Sharding a batch over several devices gives the single-device result.

JAX fixes its devices when it is imported, so the several-device case runs in a
subprocess that sets XLA_FLAGS=--xla_force_host_platform_device_count=4 first: four
CPU devices, which go through the same `jax.sharding` path as four GPUs.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing._checks import JaxwingInputError
from jaxwing.parallel import batch_size, shard_batch

ROOT = Path(__file__).resolve().parents[1]

# A batch of VLM solves: eight flight states (alpha, airspeed, density) of one small
# swept wing, two per device; then six items of a cheap function over four devices
# for the padding.
SCRIPT = r"""
import json, jax, jax.numpy as jnp, numpy as np
import jaxwing
from jaxwing.aerodynamics.interface import Reference, flight_state
from jaxwing.aerodynamics.vlm import VortexLattice
from jaxwing.geometry.mesh import surface_mesh
from jaxwing.geometry.planform import LiftingSurface, Partition
from jaxwing.parallel import shard_batch

mesh = surface_mesh(LiftingSurface("w", [0, 0, 0], [Partition(6.0, 1.5, tip_chord=0.6, n_span=6, sweep=0.3)], n_chord=2))
ref = Reference(jnp.asarray(12.6), jnp.asarray(1.1), jnp.asarray(12.0), jnp.zeros(3))
vlm = VortexLattice()
flights = [flight_state(40.0 + 5 * i, 1.225 - 0.1 * i, alpha=0.02 * i - 0.03) for i in range(8)]
batch = jax.tree.map(lambda *a: jnp.stack(a), *flights)

def one(flight, mesh, ref):
    loads = vlm((mesh,), flight, ref)
    return {"CL": loads.CL, "CDi": loads.CD_induced, "strips": loads.strip_forces[0]}

sharded = shard_batch(one, batch, mesh, ref)
single = shard_batch(one, batch, mesh, ref, devices=jax.devices()[:1])
cl = jax.jit(lambda f: vlm((mesh,), f, ref).CL)
loop = [cl(f) for f in flights]
x = jnp.linspace(0.0, 1.0, 6)
padded = shard_batch(lambda xi, s: {"y": jnp.sin(s * xi), "z": jnp.stack([xi, s])}, x, jnp.asarray(2.0))
err = lambda a, b: float(max(np.max(np.abs(np.asarray(x) - np.asarray(y))) / max(np.max(np.abs(np.asarray(y))), 1e-300)
                             for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b))))
print(json.dumps({
    "n_devices": len(jax.devices()),
    "devices_used": len(sharded["CL"].sharding.device_set),
    "dtypes": sorted({str(x.dtype) for x in jax.tree.leaves(sharded)}),
    "shape": list(sharded["strips"].shape),
    "sharded_vs_single": err(sharded, single),
    "padded_vs_numpy": err(padded["y"], np.sin(2.0 * np.asarray(x))),
    "padded_shape": list(padded["z"].shape),
    "sharded_vs_loop": err(sharded["CL"], jnp.stack(loop)),
    "CL": [float(c) for c in sharded["CL"]],
}))
"""


def test_sharded_batch_equals_single_device_on_four_fake_devices():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["n_devices"] == 4 and r["devices_used"] == 4  # the batch really is split
    assert r["dtypes"] == ["float64"]  # float64 survives the sharding
    assert r["shape"] == [8, 6, 3]
    # The same arithmetic per item on every device: equal to round-off.
    assert r["sharded_vs_single"] < 1e-12
    assert r["sharded_vs_loop"] < 1e-12
    # six items on four devices: padded to eight, the padding cut off again
    assert r["padded_shape"] == [6, 2] and r["padded_vs_numpy"] < 1e-15
    # and the batch is not degenerate: lift grows with alpha
    assert np.all(np.diff(r["CL"]) > 0)


def test_one_device_is_plain_vmap_and_differentiable():
    x = jnp.linspace(0.0, 1.0, 5)
    f = lambda xi, s: jnp.sin(s * xi)
    out = shard_batch(f, x, jnp.asarray(2.0))
    np.testing.assert_allclose(out, jnp.sin(2.0 * x), rtol=1e-15)
    assert out.dtype == jnp.float64
    g = jax.grad(lambda s: jnp.sum(shard_batch(f, x, s)))(jnp.asarray(2.0))
    np.testing.assert_allclose(g, jnp.sum(x * jnp.cos(2.0 * x)), rtol=1e-13)


def test_bad_batches_are_refused_with_the_reason():
    with pytest.raises(JaxwingInputError, match="same leading"):
        batch_size({"a": jnp.zeros(3), "b": jnp.zeros(4)})
    with pytest.raises(JaxwingInputError, match="no array leaves"):
        batch_size({"a": 1.0})
    with pytest.raises(JaxwingInputError, match="callable"):
        shard_batch(3.0, jnp.zeros(2))
