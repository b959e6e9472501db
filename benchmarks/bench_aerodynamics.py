"""Benchmark of the vortex lattice method (jaxwing.aerodynamics.vlm).

For lattices of about 100, 500, 1000 and 4000 panels (a symmetric half wing, AR 10,
tapered and swept, 4 or 8 chordwise panels) it prints:

* compile time of the solve and of its gradient (s),
* median run time of one solve: geometry, influence-matrix assembly, LU solve,
  Kutta-Joukowski forces with the induced velocity, Trefftz drag (s),
* median run time of the gradient of a lift-distribution functional (the sum of the
  squared strip lifts, N^2) with respect to all mesh vertices, and its ratio to the solve,
* the memory of the influence matrix (N^2 float64).

With --frozen (default size 1000) it prints the frozen-influence path instead
(`VortexLattice.influence` on the jig mesh, then solves of a deformed mesh with it):
the time of `influence()`, of one frozen solve against one full solve, and of the
Jacobian of the strip forces w.r.t. 250 random vertex-displacement directions (jvp in a
vmap, i.e. jacfwd w.r.t. 250 structural DOFs), frozen against full; the full path's
Jacobian is timed on fewer directions (--full-dirs, default 25) and scaled linearly
(forward mode costs one tangent per direction).

Medians are printed as asked; the minimum of solve + gradient is printed too, because
on a shared machine the median mostly measures the other jobs.

`--kernels` picks the Biot-Savart kernels (`VortexLattice.kernels`): auto (default:
the native C++ kernels from about 200 panels where they are available), native, jax;
`--kernels jax native` times both, one after the other, for a side by side.

Usage: python benchmarks/bench_aerodynamics.py [--sizes 100 500 1000 4000] [--reps 5] [--frozen]
       [--kernels auto|native|jax ...]
Timings are wall-clock medians after one warm-up call, on whatever machine runs this.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import jaxwing  # noqa: F401  (float64)
from jaxwing.aerodynamics.interface import Reference, SurfaceMesh, flight_state
from jaxwing.aerodynamics.vlm import VortexLattice

try:
    from timing import ratio, time_call
except ImportError:  # run as a module from the repository root
    from benchmarks.timing import ratio, time_call

LATTICES = {100: (4, 25), 500: (4, 125), 1000: (4, 250), 4000: (8, 500)}


def half_wing(nc, ns, span=30.0, root=4.0, taper=0.4, sweep_le=np.deg2rad(25.0)):
    eta = np.sin(0.5 * np.pi * np.linspace(0, 1, ns + 1))
    y = eta * span / 2
    c = root * (1 - (1 - taper) * eta)
    xi = np.linspace(0, 1, nc + 1)
    V = np.zeros((nc + 1, ns + 1, 3))
    V[..., 0] = (np.tan(sweep_le) * y)[None] + xi[:, None] * c[None]
    V[..., 1] = y[None]
    return SurfaceMesh(jnp.asarray(V), jnp.zeros((nc, ns)), -jnp.ones((nc, ns), int), jnp.zeros((nc, ns)),
                       symmetric=True)


def _reference_and_flight(mesh):
    area = float(np.sum(0.5 * (mesh.vertices[-1, 1:, 0] - mesh.vertices[0, 1:, 0]
                               + mesh.vertices[-1, :-1, 0] - mesh.vertices[0, :-1, 0])
                        * np.diff(mesh.vertices[0, :, 1]))) * 2
    ref = Reference(jnp.asarray(area), jnp.asarray(area / 30.0), jnp.asarray(30.0), jnp.zeros(3))
    return ref, flight_state(200.0, 0.4, alpha=np.deg2rad(3.0), mach=0.6)


def run_size(n, reps, method, mesh=None, gradient=True) -> list:
    """Solve (CL) and gradient (of the sum of squared strip lifts w.r.t. all vertices)
    of the lattice with about n panels, or of `mesh` when given: two `Timing` rows
    (one without `gradient`)."""
    mesh = mesh if mesh is not None else half_wing(*LATTICES[n])
    nc, ns = mesh.shape
    ref, flight = _reference_and_flight(mesh)

    def solve(vertices):
        m = SurfaceMesh(vertices, mesh.camber_slope, mesh.control_index, mesh.control_gain, symmetric=True)
        return method((m,), flight, ref)

    def functional(vertices):
        return jnp.sum(solve(vertices).strip_forces[0][:, 2] ** 2)

    N = nc * ns
    kw = dict(repeats=reps, group="vlm", size=f"{N} panels ({nc} x {ns})")
    tf, _ = time_call(f"VLM solve, {N} panels", jax.jit(lambda v: solve(v).CL), mesh.vertices, **kw)
    tf.notes["kernels"] = "native" if _native(method, mesh) else "jax"
    tf.notes["AIC MiB"] = round(N * N * 8 / 2**20, 1)
    if not gradient:
        print(tf.row(), flush=True)
        return [tf]
    tg, _ = time_call(f"VLM gradient (strip lifts w.r.t. vertices), {N} panels", jax.jit(jax.grad(functional)),
                      mesh.vertices, **kw)
    tg.notes["gradient/forward"] = ratio(tg, tf)
    print(f"{N:6d} panels ({nc:2d} x {ns:3d}), {tf.notes['kernels']:6s} kernels | compile solve {tf.compile_s:6.2f} s, gradient {tg.compile_s:6.2f} s | "
          f"solve {tf.median_s * 1e3:8.1f} ms | gradient {tg.median_s * 1e3:8.1f} ms (x{tg.median_s / tf.median_s:4.1f}) | "
          f"solve + gradient {1e3 * (tf.median_s + tg.median_s):8.1f} ms (min {1e3 * (tf.min_s + tg.min_s):8.1f}) | "
          f"AIC {N * N * 8 / 2**20:6.1f} MiB", flush=True)
    return [tf, tg]


def _native(method, mesh) -> bool:
    """Whether `method` solves `mesh` with the native kernels."""
    from jaxwing.aerodynamics import vlm
    nc, ns = mesh.shape
    ref, flight = _reference_and_flight(mesh)
    return vlm._native_kernels(method, vlm._frame(method, (mesh,), flight), nc * ns)


def run(quick: bool = False) -> list:
    """The VLM rows of the summary: 100 and 1000 panels (quick: 500, 3 repetitions)."""
    method = VortexLattice()
    return [t for n in ((500,) if quick else (100, 1000)) for t in run_size(n, 3 if quick else 5, method)]


def run_frozen(n, reps, method, n_dirs=250, full_dirs=25):
    nc, ns = LATTICES[n]
    mesh = half_wing(nc, ns)
    ref = Reference(jnp.asarray(100.0), jnp.asarray(3.0), jnp.asarray(30.0), jnp.zeros(3))
    flight = flight_state(200.0, 0.4, alpha=np.deg2rad(3.0), mach=0.6)
    rng = np.random.default_rng(0)
    y = np.asarray(mesh.vertices[..., 1]) / 15.0
    # A deformed mesh (tip 1 m up, quadratic bending) and random small displacement modes.
    V1 = mesh.vertices + jnp.stack([0 * y, 0 * y, 1.0 * y**2], -1)
    dirs = jnp.asarray(rng.standard_normal((max(n_dirs, full_dirs),) + mesh.vertices.shape) * 1e-2)

    def strip_forces(vertices, infl):
        m = SurfaceMesh(vertices, mesh.camber_slope, mesh.control_index, mesh.control_gain, symmetric=True)
        return method((m,), flight, ref, influence=infl).strip_forces[0]

    build = jax.jit(lambda v: method.influence((SurfaceMesh(v, mesh.camber_slope, mesh.control_index,
                                                            mesh.control_gain, symmetric=True),), flight))
    tb, infl = time_call("influence()", build, mesh.vertices, repeats=reps)
    c_build, t_build = tb.compile_s, tb.median_s
    frozen = jax.jit(strip_forces)
    full = jax.jit(lambda v: strip_forces(v, None))
    jac = lambda f: jax.jit(lambda v, D: jax.vmap(lambda d: jax.jvp(f, (v,), (d,))[1])(D))
    jac_frozen = jac(lambda v: strip_forces(v, infl))
    jac_full = jac(lambda v: strip_forces(v, None))
    res = {}
    for name, fn, args in [("frozen solve", frozen, (V1, infl)), ("full solve", full, (V1,)),
                           ("frozen jacfwd", jac_frozen, (V1, dirs[:n_dirs])),
                           ("full jacfwd", jac_full, (V1, dirs[:full_dirs]))]:
        t, _ = time_call(name, jax.jit(fn), *args, repeats=reps if name != "full jacfwd" else 1)
        res[name] = (t.compile_s, t.median_s, t.min_s)
    N = nc * ns
    err = float(jnp.linalg.norm(frozen(V1, infl) - full(V1)) / jnp.linalg.norm(full(V1)))
    print(f"frozen influence, {N} panels: influence() compile {c_build:5.2f} s, run {t_build * 1e3:7.1f} ms "
          f"({2 * N * N * 3 * 8 / 2**20:.0f} MiB)", flush=True)
    for name, (comp, med, mn) in res.items():
        extra = ""
        if name == "full jacfwd":
            extra = f" ({full_dirs} directions; x{n_dirs / full_dirs:.0f} for {n_dirs}: {med * n_dirs / full_dirs:7.2f} s)"
        elif name == "frozen jacfwd":
            extra = f" ({n_dirs} directions)"
        print(f"  {name:14s} compile {comp:6.2f} s | median {med * 1e3:9.1f} ms (min {mn * 1e3:9.1f}){extra}", flush=True)
    print(f"  frozen vs full strip forces on the deformed mesh (tip deflection 1 m of 30 m span): "
          f"relative difference {err:.2e}", flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 500, 1000, 4000], choices=sorted(LATTICES))
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--chunk", type=int, default=128)
    p.add_argument("--linear-forces", action="store_true",
                   help="Kutta-Joukowski with the onset flow only (near_field_induced=False)")
    p.add_argument("--frozen", action="store_true",
                   help="time the frozen-influence path (VortexLattice.influence) instead, default size 1000")
    p.add_argument("--full-dirs", type=int, default=25,
                   help="directions of the full path's jacfwd in --frozen (scaled to 250)")
    p.add_argument("--kernels", nargs="+", default=["auto"], choices=["auto", "native", "jax"],
                   help="Biot-Savart kernels of the assembled solve (VortexLattice.kernels)")
    a = p.parse_args()
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, devices {jax.devices()}, chunk {a.chunk}, "
          f"near_field_induced {not a.linear_forces}")
    for kernels in a.kernels:
        method = VortexLattice(chunk_size=a.chunk, near_field_induced=not a.linear_forces, kernels=kernels)
        if a.frozen:
            sizes = a.sizes if a.sizes != [100, 500, 1000, 4000] else [1000]
            for n in sizes:
                run_frozen(n, a.reps, method, full_dirs=a.full_dirs)
            continue
        for n in a.sizes:
            run_size(n, a.reps, method)


if __name__ == "__main__":
    main()
