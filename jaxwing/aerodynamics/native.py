"""Native (C++) Biot-Savart kernels of the vortex lattice, as XLA FFI custom calls.

Why: on a CPU, XLA fuses the forward kernel over point x filament pairs well, but its
reverse pass writes and re-reads a dozen pair-sized intermediates; for a 1000-panel
lattice the gradient of a solve cost 6x the solve. One hand-written pass over the pairs
evaluates the kernel ~4x faster than XLA's fused loop and, with all derivatives of a
pair reduced on the spot, the coefficients of the tangent ~17x faster than XLA's
reverse pass (2000 points x 2255 filaments, two cores: 5.6 vs 25 ms, 22 vs 378 ms).

How it stays differentiable: `lattice_wash` and `lattice_velocity` are `jax.custom_jvp`
functions whose tangent is one primitive (`_Tangent`), linear in the input tangents:
* forward mode evaluates it as contractions of coefficient arrays (from the native
  "coefficient" kernel, computed from the primal values only) with the input tangents,
  and batches over tangents (jacfwd over many directions becomes matrix products);
* its transpose (reverse mode) is the native "vjp" kernel: one pass over the pairs that
  accumulates the cotangent-weighted derivatives of each pair on the spot, so nothing of
  the size points x filaments (or points x nodes) is written. 1000-panel half wing, two
  cores: the velocity's coefficients took 90 ms and their transposed products more, the
  vjp kernel takes ~25 ms.
Second derivatives through these kernels are not implemented: they raise; use
`VortexLattice(kernels="jax")` for those.

The library is compiled from `_native/lattice_kernels.cc` on first use with the
system's C++ compiler (`$CXX`, else `c++`/`g++`) against the XLA FFI headers that ship
with jaxlib, into `$JAXWING_NATIVE_DIR` (default `~/.cache/jaxwing/native`), keyed by a
hash of the source, the flags, the jaxlib version and the CPU; a build takes ~6 s once.
Without a compiler, on another backend than the CPU, or with `JAXWING_NATIVE=0`,
`available()` is False and the VLM uses its JAX kernels (same values to rounding).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Primitive
from jax.interpreters import ad, batching, mlir

from jaxwing import _program_cache

_SOURCE = Path(__file__).resolve().parent / "_native" / "lattice_kernels.cc"
_FLAGS = ["-O3", "-std=c++17", "-shared", "-fPIC", "-fopenmp-simd", "-fno-math-errno", "-fno-trapping-math", "-w"]
#: `VortexLattice(kernels="auto")` uses the native kernels from this many point-filament
#: pairs (mirror images counted): about a 200-panel half wing. Smaller lattices (the
#: design meshes) keep the JAX kernels, which are fast enough there and differentiable
#: to any order.
AUTO_MIN_PAIRS = 2**17
#: ... and up to this many bytes of derivative coefficients (not chunked: they grow as
#: N^2, ~2.9 GB at 4000 panels); larger lattices keep the JAX kernels, which work in
#: chunks of points.
AUTO_MAX_BYTES = 4 * 2**30

_TARGETS = {"jaxwing_lattice_wash_value": "JwWashValue", "jaxwing_lattice_wash_coef": "JwWashCoef",
            "jaxwing_lattice_velocity_value": "JwVelocityValue", "jaxwing_lattice_velocity_coef": "JwVelocityCoef",
            "jaxwing_lattice_velocity_fields": "JwVelocityFields", "jaxwing_lattice_wash_matrix": "JwWashMatrix", "jaxwing_lattice_vjp": "JwVjp",
            "jaxwing_pivots_to_permutation": "JwPivotsToPermutation"}


def _cpu_flags() -> list[str]:
    """-mavx2 -mfma where the CPU has them (not -march=native: the key names the flags)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    flags = next((ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), [])
    return [f"-m{f}" for f in ("avx2", "fma") if f in flags] if platform.machine() in ("x86_64", "AMD64") else []


def _compiler() -> str | None:
    for c in (os.environ.get("CXX"), "c++", "g++", "clang++"):
        if c and shutil.which(c):
            return c
    return None


def _build() -> Path:
    cxx = _compiler()
    if cxx is None:
        raise RuntimeError("no C++ compiler found ($CXX, c++, g++, clang++)")
    flags = _FLAGS + _cpu_flags()
    include = jax.ffi.include_dir()
    key = hashlib.sha256(b"\0".join([_SOURCE.read_bytes(), " ".join(flags).encode(), cxx.encode(),
                                     jax.__version__.encode(), include.encode()])).hexdigest()[:16]
    root = Path(os.environ.get("JAXWING_NATIVE_DIR") or Path.home() / ".cache" / "jaxwing" / "native")
    lib = root / f"lattice_kernels-{key}.so"
    if lib.exists():
        return lib
    root.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=root)  # build aside, then an atomic rename
    os.close(fd)
    cmd = [cxx, *flags, "-isystem", include, str(_SOURCE), "-o", tmp]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{run.stderr[-2000:]}")
    os.replace(tmp, lib)
    return lib


@functools.cache
def _load() -> bool:
    if os.environ.get("JAXWING_NATIVE", "1") == "0" or jax.default_backend() != "cpu":
        return False
    try:
        lib = ctypes.cdll.LoadLibrary(str(_build()))
        for name, symbol in _TARGETS.items():
            jax.ffi.register_ffi_target(name, jax.ffi.pycapsule(getattr(lib, symbol)), platform="cpu")
    except Exception as e:  # noqa: BLE001  (any failure: the JAX kernels serve)
        warnings.warn(f"jaxwing: native lattice kernels unavailable, using the JAX kernels ({e})", stacklevel=3)
        return False
    return True


def available() -> bool:
    """True where the native kernels are built and registered (CPU backend only)."""
    return _load()


def custom_call_targets() -> tuple[str, ...]:
    """The names of the native kernels' XLA custom calls (for `jax.export`, which
    refuses custom calls it does not know unless told; `jaxwing._program_cache`)."""
    return tuple(_TARGETS)


_program_cache.register_custom_calls("native", available, custom_call_targets)


# ------------------------------------------------------------------------------ wash


def _ffi(name, shapes, *args, sym):
    if not _load():
        raise RuntimeError("jaxwing: the native lattice kernels are not available (see jaxwing.aerodynamics.native)")
    return jax.ffi.ffi_call(name, tuple(shapes), vmap_method="sequential")(*args, sym=np.int64(sym))


def _wash_call(coef: bool, X, W, E, d, s, sl, idx, rc2, sym):
    ia, ib, il = idx
    C, Fs, Fl, K, f64 = X.shape[0], ia.shape[0], il.shape[0], E.shape[0], X.dtype
    shapes = [jax.ShapeDtypeStruct((C, Fs), f64), jax.ShapeDtypeStruct((C, Fl), f64)]
    if coef:
        shapes += [jax.ShapeDtypeStruct((C, 3), f64)] * 3 + [jax.ShapeDtypeStruct((C, K, 3), f64)]
    name = "jaxwing_lattice_wash_coef" if coef else "jaxwing_lattice_wash_value"
    return _ffi(name, shapes, X, W, E, d, s, sl, ia, ib, il, rc2, sym=sym)


def _velocity_call(coef: bool, X, E, d, s, sl, idx, own, rc2, sym):
    ia, ib, il = idx
    C, Fs, Fl, K, f64 = X.shape[0], ia.shape[0], il.shape[0], E.shape[0], X.dtype
    shapes = [jax.ShapeDtypeStruct((C, 3), f64)]
    if coef:
        shapes += [jax.ShapeDtypeStruct((3, C, Fs), f64), jax.ShapeDtypeStruct((3, C, Fl), f64),
                   jax.ShapeDtypeStruct((C, 3, 3), f64), jax.ShapeDtypeStruct((C, 3, 3), f64),
                   jax.ShapeDtypeStruct((C, 3, K, 3), f64)]
    name = "jaxwing_lattice_velocity_coef" if coef else "jaxwing_lattice_velocity_value"
    out = _ffi(name, shapes, X, E, d, s, sl, ia, ib, il, own, rc2, sym=sym)
    return out if coef else out[0]


@jax.custom_jvp
def _no_second_order(x):
    return x


@_no_second_order.defjvp
def _no_second_order_jvp(primals, tangents):
    raise NotImplementedError("jaxwing: second derivatives through the native lattice kernels are not "
                              "implemented; use VortexLattice(kernels='jax') for them")


def _zero(t) -> bool:
    return isinstance(t, jax.custom_derivatives.SymbolicZero)


def _no_core_tangent(t):
    if not _zero(t):
        raise NotImplementedError("jaxwing: the native lattice kernels have no derivative w.r.t. the core "
                                  "radius; use VortexLattice(kernels='jax') to differentiate it")


def wash_matrix(X, W, E, d, idx, core_radius, sym: bool, shape: tuple[int, int]):
    """(C, nc ns) normal-wash matrix of one surface's unit horseshoes (nc x ns panels):
    w_i . v at point X_i (and its mirror image with `sym`) of horseshoe (r, c), its
    bound segment plus the trailing legs behind lattice nodes (r, c + 1) and (r, c), the
    filaments ordered as `vlm._surface_lattices` gives them (bound segments, side edges,
    wake legs), each filament's wash summed into its horseshoes in the kernel (no
    per-filament (C, Fs) fields written). Values only: the inputs are taken as constants."""
    sg = jax.lax.stop_gradient
    ia, ib, il = idx = _indices(idx)
    nc, ns = shape
    if ia.shape[0] != nc * ns + nc * (ns + 1) or il.shape[0] != ns + 1:
        raise ValueError(f"wash_matrix: {ia.shape[0]} segments and {il.shape[0]} legs are not the lattice of "
                         f"{nc} x {ns} horseshoes")
    if not _load():
        raise RuntimeError("jaxwing: the native lattice kernels are not available (see jaxwing.aerodynamics.native)")
    out = jax.ShapeDtypeStruct((X.shape[0], nc * ns), X.dtype)
    return jax.ffi.ffi_call("jaxwing_lattice_wash_matrix", out, vmap_method="sequential")(
        sg(X), sg(W), sg(E), sg(d), *idx, sg(core_radius) ** 2, sym=np.int64(sym), nc=np.int64(nc),
        ns=np.int64(ns))


@functools.partial(jax.custom_jvp, nondiff_argnums=(7, 8))
def _wash(X, W, E, d, s, sl, rc2, idx, sym):
    # The value as a product with the fields, so that it is linear (and transposable)
    # in the strengths: `lax.custom_linear_solve` transposes its matvec.
    phi, psi = _wash_call(False, *(jax.lax.stop_gradient(a) for a in (X, W, E, d)), jnp.zeros_like(s),
                          jnp.zeros_like(sl), idx.a, jax.lax.stop_gradient(rc2), sym)
    return phi @ s + psi @ sl


def _wash_jvp(idx, sym, primals, tangents):
    X, W, E, d, s, sl, rc2 = (_no_second_order(p) for p in primals)
    _no_core_tangent(tangents[-1])
    val = _wash(X, W, E, d, s, sl, rc2, idx, sym)
    return val, _tangent("wash", (X, W, E, d, s, sl, rc2), tangents[:-1], idx=idx, own=None, sym=sym)


_wash.defjvp(_wash_jvp, symbolic_zeros=True)


def _wash_tangent(primals, tangents, idx, own, sym):
    """Forward mode of the wash: (B, C) for tangents with a leading batch axis B."""
    X, W, E, d, s, sl, rc2 = primals
    dX, dW, dE, dd, ds, dsl = tangents
    phi, psi, rx, rw, gd, me = _wash_call(True, X, W, E, d, s, sl, idx.a, rc2, sym)
    C = X.shape[0]
    return _sum_terms([None if dX is None else jnp.sum(rx * dX, -1), None if dW is None else jnp.sum(rw * dW, -1),
                       None if dE is None else dE.reshape(dE.shape[0], -1) @ me.reshape(C, -1).T,
                       None if dd is None else dd @ gd.T, None if ds is None else ds @ phi.T,
                       None if dsl is None else dsl @ psi.T])


def _wash_cotangent(primals, ct, idx, own, sym):
    """Reverse mode of the wash: the cotangents of (X, W, E, d, s, sl) for the output's ct (C,)."""
    X, W, E, d, s, sl, rc2 = primals
    return _vjp_call(X, W, E, d, s, sl, idx.a, np.full(X.shape[0], -1, np.int32), rc2, ct, sym)


def lattice_wash(X, W, E, d, s, sl, idx, core_radius, sym: bool):
    """(C,): sum_f s_f w_i . v_f(X_i) + sum_l sl_l w_i . v_l(X_i), the wash at points X
    (C, 3) along W (C, 3) of the filaments of one lattice with strengths s (Fs,) and sl
    (Fl,) (the unit segment E[ia[f]] -> E[ib[f]] and the unit semi-infinite leg from
    E[il[l]] along d); with `sym` the point's mirror image (y -> -y) adds its
    part (R w) . v(R X). Differentiable (first order) w.r.t. X, W, E, d, s and sl.

    E (K, 3): lattice nodes; idx = (ia, ib, il): static node indices (numpy) of the
    segments ia -> ib and of the wake legs' origins; d (3,): unit wake direction;
    core_radius: scalar (not differentiable here)."""
    return _wash(X, W, E, d, s, sl, jnp.asarray(core_radius, X.dtype) ** 2, _Static(idx), int(sym))


# -------------------------------------------------------------------------- velocity


@functools.partial(jax.custom_jvp, nondiff_argnums=(6, 7, 8))
def _velocity(X, E, d, s, sl, rc2, idx, own, sym):
    return _velocity_call(False, X, E, d, s, sl, idx.a, own.a[0], rc2, sym)


def _velocity_jvp(idx, own, sym, primals, tangents):
    X, E, d, s, sl, rc2 = (_no_second_order(p) for p in primals)
    _no_core_tangent(tangents[-1])
    val = _velocity(X, E, d, s, sl, rc2, idx, own, sym)
    return val, _tangent("velocity", (X, E, d, s, sl, rc2), tangents[:-1], idx=idx, own=own, sym=sym)


_velocity.defjvp(_velocity_jvp, symbolic_zeros=True)


def _velocity_tangent(primals, tangents, idx, own, sym):
    """Forward mode of the velocity: (B, C, 3) for tangents with a leading batch axis B."""
    X, E, d, s, sl, rc2 = primals
    dX, dE, dd, ds, dsl = tangents
    _, V, Vl, jx, jd, me = _velocity_call(True, X, E, d, s, sl, idx.a, own.a[0], rc2, sym)
    C = X.shape[0]
    # 2-D matrix products (a transposed one in reverse mode): XLA's dots on the 4-D
    # layouts copied the arrays first (72 against 5 ms for the 3000 x 3765 one)
    t = _sum_terms([None if dX is None else jnp.einsum("ckj,bcj->bck", jx, dX),
                    None if dE is None else (dE.reshape(dE.shape[0], -1) @ me.reshape(3 * C, -1).T).reshape(-1, C, 3),
                    None if dd is None else jnp.einsum("ckj,bj->bck", jd, dd),
                    None if ds is None else jnp.swapaxes((ds @ V.reshape(3 * C, -1).T).reshape(-1, 3, C), 1, 2),
                    None if dsl is None else jnp.swapaxes((dsl @ Vl.reshape(3 * C, -1).T).reshape(-1, 3, C), 1, 2)])
    return t


def _velocity_cotangent(primals, ct, idx, own, sym):
    """Reverse mode of the velocity: the cotangents of (X, E, d, s, sl) for the output's
    ct (C, 3): the wash's reverse pass with the cotangent as the direction."""
    X, E, d, s, sl, rc2 = primals
    gX, _, gE, gd, gs, gsl = _vjp_call(X, ct, E, d, s, sl, idx.a, own.a[0], rc2, jnp.ones(X.shape[0], X.dtype), sym)
    return gX, gE, gd, gs, gsl


def _vjp_call(X, W, E, d, s, sl, idx, own, rc2, lam, sym):
    ia, ib, il = idx
    C, K, f64 = X.shape[0], E.shape[0], X.dtype
    shapes = [jax.ShapeDtypeStruct((C, 3), f64)] * 2 + [jax.ShapeDtypeStruct((K, 3), f64), jax.ShapeDtypeStruct((3,), f64),
                                                       jax.ShapeDtypeStruct((ia.shape[0],), f64),
                                                       jax.ShapeDtypeStruct((il.shape[0],), f64)]
    return _ffi("jaxwing_lattice_vjp", shapes, X, W, E, d, s, sl, ia, ib, il, np.ascontiguousarray(own, np.int32),
                rc2, lam, sym=sym)


# ------------------------------------------------------------- the tangent primitive


def _sum_terms(terms):
    terms = [t for t in terms if t is not None]
    return sum(terms[1:], terms[0])


_KINDS = {"wash": (7, _wash_tangent, _wash_cotangent), "velocity": (6, _velocity_tangent, _velocity_cotangent)}
_tangent_p = Primitive("jaxwing_lattice_tangent")


def _tangent(kind, primals, tangents, **params):
    """The tangent of the wash or the velocity: one `_tangent_p` on the primals and the
    nonzero tangents (`present` says which)."""
    present = tuple(not _zero(t) for t in tangents)
    if not any(present):
        n_out = (primals[0].shape[0],) if kind == "wash" else primals[0].shape
        return jnp.zeros(n_out, primals[0].dtype)
    return _tangent_p.bind(*primals, *(t for t, p in zip(tangents, present) if p), kind=kind, present=present, **params)


def _unpack(args, kind, present):
    n = _KINDS[kind][0]
    it = iter(args[n:])
    return args[:n], [next(it) if p else None for p in present]


def _tangent_forward(*args, kind, present, **params):
    primals, tangents = _unpack(args, kind, present)
    out = _KINDS[kind][1](primals, [None if t is None else t[None] for t in tangents], **params)
    return out[0]


def _tangent_abstract(*avals, kind, present, **params):
    C = avals[0].shape[0]
    return jax.core.ShapedArray((C,) if kind == "wash" else (C, 3), avals[0].dtype)


def _tangent_transpose(ct, *args, kind, present, **params):
    n = _KINDS[kind][0]
    if any(ad.is_undefined_primal(a) for a in args[:n]):
        raise NotImplementedError("jaxwing: the native lattice tangent is linear in the tangents only")
    primals = args[:n]
    if type(ct) is ad.Zero:
        cts = [None] * len(present)
    else:
        cts = list(_KINDS[kind][2](primals, ct, **params))
    # one cotangent per tangent argument; a tangent that is a constant (not linear in
    # this transpose, e.g. explicit zeros) gets none
    cts = [c for c, p in zip(cts, present) if p]
    return [None] * n + [c if ad.is_undefined_primal(a) else None for a, c in zip(args[n:], cts)]


def _tangent_batch(args, dims, *, kind, present, **params):
    n = _KINDS[kind][0]
    size = next(a.shape[d] for a, d in zip(args, dims) if d is not None)
    if all(d is None for d in dims[:n]):
        # directions only (jacfwd): the coefficients once, contracted with all of them
        primals, tangents = _unpack([a if d is None else jnp.moveaxis(a, d, 0)
                                     for a, d in zip(args, dims)], kind, present)
        _, dims_t = _unpack(list(dims), kind, present)
        tangents = [None if t is None else (jnp.broadcast_to(t, (size,) + t.shape) if dt is None else t)
                    for t, dt in zip(tangents, dims_t)]
        return _KINDS[kind][1](primals, tangents, **params), 0
    # batched primals (vmap over flight states): one case after the other
    moved = [jnp.moveaxis(a, d, 0) for a, d in zip(args, dims) if d is not None]

    def one(xs):
        it = iter(xs)
        full = [a if d is None else next(it) for a, d in zip(args, dims)]
        return _tangent_p.bind(*full, kind=kind, present=present, **params)

    return jax.lax.map(one, moved), 0


def _tangent_jvp(primals, tangents, **params):
    raise NotImplementedError("jaxwing: second derivatives through the native lattice kernels are not "
                              "implemented; use VortexLattice(kernels='jax') for them")


_tangent_p.def_impl(_tangent_forward)
_tangent_p.def_abstract_eval(_tangent_abstract)
mlir.register_lowering(_tangent_p, mlir.lower_fun(_tangent_forward, multiple_results=False))
ad.primitive_transposes[_tangent_p] = _tangent_transpose
ad.primitive_jvps[_tangent_p] = _tangent_jvp
batching.primitive_batchers[_tangent_p] = _tangent_batch


def velocity_fields(X, E, d, idx, own, core_radius, sym: bool):
    """Per-filament unit velocities (V (3, C, Fs), Vl (3, C, Fl)) at points X (C, 3) of
    the segments and wake legs of one lattice (arguments as in `lattice_velocity`), the
    mirror image's R v(R X) added with `sym`, point i skipping segment own[i]. Values
    only, no derivative: the inputs are taken as constants."""
    sg = jax.lax.stop_gradient
    ia, ib, il = idx = _indices(idx)
    C, Fs, Fl = X.shape[0], ia.shape[0], il.shape[0]
    shapes = [jax.ShapeDtypeStruct((3, C, Fs), X.dtype), jax.ShapeDtypeStruct((3, C, Fl), X.dtype)]
    return _ffi("jaxwing_lattice_velocity_fields", shapes, sg(X), sg(E), sg(d), ia, ib, il,
                np.ascontiguousarray(own, np.int32), sg(jnp.asarray(core_radius, X.dtype)) ** 2, sym=int(sym))


def lattice_velocity(X, E, d, s, sl, idx, own, core_radius, sym: bool):
    """(C, 3): the velocity at points X (C, 3) of the filaments of one lattice with
    strengths s (Fs,) and sl (Fl,) (arguments as in `lattice_wash`), with `sym` plus
    the mirror image's R v(R X); point i skips segment own[i] (its own bound vortex;
    -1: none; static numpy (C,)). Differentiable (first order) w.r.t. X, E, d, s, sl."""
    return _velocity(X, E, d, s, sl, jnp.asarray(core_radius, X.dtype) ** 2, _Static(idx), _Static((own,)),
                     int(sym))


def pivots_to_permutation(pivots):
    """The row permutation (N,) int32 of LAPACK pivots (N,) int32 (0-based), as
    `jax.lax.linalg.lu_pivots_to_permutation(pivots, N)` (an XLA loop of N iterations,
    ~9 us each on a CPU) in one native pass. No derivative (integers)."""
    return jax.ffi.ffi_call("jaxwing_pivots_to_permutation", jax.ShapeDtypeStruct(pivots.shape, jnp.int32),
                            vmap_method="sequential")(pivots.astype(jnp.int32))


def _indices(idx):
    return tuple(np.ascontiguousarray(i, np.int32) for i in idx)


class _Static:
    """Static numpy index arrays as a hashable argument (compared by value)."""

    def __init__(self, arrays):
        self.a = _indices(arrays)
        self._h = hash(tuple((x.shape, x.tobytes()) for x in self.a))

    def __hash__(self):
        return self._h

    def __eq__(self, other):
        return isinstance(other, _Static) and len(self.a) == len(other.a) and all(
            x.shape == y.shape and np.array_equal(x, y) for x, y in zip(self.a, other.a))
