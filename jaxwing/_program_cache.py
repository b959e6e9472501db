"""Compiled design programs kept on disk between processes (`jax.export`).

XLA's persistent compilation cache (which the CLI turns on) saves the compilation, but
a new process still traces and lowers every program before it can look the
compilation up. For the A320 design that is most of a second run: tracing the two
sizing steps and the two roll-stability programs took 17-20 s, lowering them 4-5 s,
against 2 s of computation.

With `enable(directory)`, a `design_jit` program called at the top level is traced
once per signature, exported (`jax.export`: its StableHLO with the input and output
layout) and written to `directory`; a later process with the same signature loads it
(milliseconds), lowers a call to it (about 0.2 s) and takes the compilation from XLA's
cache. In one process a loaded or exported program is kept in memory, so each further
call costs a flatten of the arguments.

The file name is a SHA-256 over everything that decides the traced program: the
function's module and name, the jaxwing sources (every `.py` file of the package), the
versions of jax, jaxlib and equinox, the float64 flag, the backend and device kind,
the compiler options, the structure and shapes/dtypes of the array arguments and every
static (non-array) argument, as `equinox.filter_jit` splits them. So an edited source
file, another mesh or another static setting makes a new entry, never a stale hit.
That holds only where those values say all there is to say, so the disk is used only
for a module-level function of the jaxwing package (no closure) whose static
arguments are plain values (numbers, strings, flags, tuples of them) inside jaxwing's
and equinox's containers; anything else (a user's function, a callable in a static
field) runs by the plain `equinox.filter_jit` path, as do programs that do not export
(a host callback, a custom call without a stable export, outputs that do not pickle).
Such a program leaves an empty `.unsupported` file under its key, so that later
processes take the plain path at once instead of tracing it again only to fail (a host
callback fails at serialisation, after tracing and lowering).

The files hold pickles (the output structure; `PyTreeDef`s of equinox modules do not
pickle themselves): load only a directory you own, as with any cache.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import sys
import tempfile
import threading
import warnings
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

_FORMAT = "jaxwing-program-1"
_SUFFIX = ".jaxwing-program"
_UNSUPPORTED_SUFFIX = ".unsupported"
#: Files kept in the directory: after a write the oldest beyond this are removed (an
#: edited source or a new version keys new files; an A320 design writes four of
#: about 1 MB each).
MAX_FILES = 64

_directory: Path | None = None
_packages: tuple = ("jaxwing",)
_memo: dict = {}  # in-process: signature -> _Program, or _UNSUPPORTED
_locks: dict = {}
_locks_guard = threading.Lock()
_UNSUPPORTED = object()
_source_digest: str | None = None
#: Counters for tests and benchmarks: programs exported, loaded from disk, unsupported.
stats = {"exported": 0, "loaded": 0, "unsupported": 0}
#: The custom-call kernels a program may call, by name: (available, custom_call_targets)
#: functions their module registers when it is imported (`register_custom_calls`), so
#: that this bottom-layer helper keys, loads and exports programs calling them without
#: importing the layer that owns them.
_custom_calls: dict = {}


def register_custom_calls(name: str, available, targets) -> None:
    """Register the kernels `name` whose XLA custom calls traced programs may contain:
    `available()` says whether they are built and registered with XLA (and registers
    them), `targets()` names their custom calls."""
    _custom_calls[name] = (available, targets)


def enable(directory: str | os.PathLike, *, packages: tuple = ("jaxwing",)) -> None:
    """Keep exported design programs in `directory` (created if missing).

    `packages`: top-level modules whose module-level functions may be kept; the
    function's own source file is in the key, and for jaxwing every source file."""
    global _directory, _packages
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    _directory, _packages = path, tuple(packages)


def disable() -> None:
    """Stop using the directory and forget the programs held in memory."""
    global _directory
    _directory = None
    _memo.clear()


def enabled() -> bool:
    return _directory is not None


class _Program:
    """A compiled exported program and how to rebuild its output pytree."""

    def __init__(self, compiled, out_tree, out_static):
        self.compiled, self.out_tree, self.out_static = compiled, out_tree, out_static

    def __call__(self, leaves):
        out = jax.tree.unflatten(self.out_tree, self.compiled(*leaves))
        return eqx.combine(out, self.out_static)


def call(fun, options: dict, fallback, args, kwargs):
    """`fallback(*args, **kwargs)` (the jitted `fun`), through the exported program of
    this signature when the cache is enabled and the program exports."""
    if _directory is None or not _cacheable_function(fun):
        return fallback(*args, **kwargs)
    dynamic, static = eqx.partition((args, kwargs), eqx.is_array)
    leaves, treedef = jax.tree.flatten(dynamic)
    avals = tuple(jax.api_util.shaped_abstractify(x) for x in leaves)
    static_leaves, static_tree = jax.tree.flatten(static)
    signature = (fun, treedef, avals, static_tree, tuple(static_leaves), tuple(sorted(options.items())))
    try:
        hash(signature)
    except TypeError:  # an unhashable static argument: filter_jit will say so
        return fallback(*args, **kwargs)
    program = _memo.get(signature)
    if program is None:
        with _lock(signature):
            program = _memo.get(signature)
            if program is None:
                plain = _plain_tree(static_tree) and all(map(_plain, static_leaves))
                program = _load_or_export(fun, options, treedef, avals, static) if plain else _UNSUPPORTED
                _memo[signature] = program
    if program is _UNSUPPORTED:
        return fallback(*args, **kwargs)
    return program(leaves)


def _cacheable_function(fun) -> bool:
    module, name = getattr(fun, "__module__", "") or "", getattr(fun, "__qualname__", "")
    return (module.split(".")[0] in _packages and "<" not in name
            and getattr(fun, "__closure__", None) is None)


_PLAIN = (bool, int, float, complex, str, bytes, type(None), np.generic, np.dtype)
_CONTAINERS = (tuple, list, dict, type(None))


def _plain(x) -> bool:
    """A value whose repr is all of it (see the module docstring)."""
    if isinstance(x, _PLAIN) or type(x).__name__ == "_Missing":  # equinox's empty-field marker
        return True
    if isinstance(x, (tuple, list, frozenset)):
        return all(map(_plain, x))
    if isinstance(x, dict):
        return all(_plain(k) and _plain(v) for k, v in x.items())
    if isinstance(x, eqx.Module) and type(x).__module__.startswith("jaxwing."):
        leaves, tree = jax.tree.flatten(x)
        return _plain_tree(tree) and all(map(_plain, leaves))
    return False


def _plain_tree(tree) -> bool:
    """Every node of `tree` a builtin container or a jaxwing/equinox type, with plain
    static data (an equinox module's static fields are in its node data)."""
    data = tree.node_data()
    if data is not None:
        kind, aux = data
        if not (kind in _CONTAINERS or kind.__module__.startswith(("jaxwing.", "equinox."))):
            return False
        if kind not in _CONTAINERS and not _plain(aux):
            return False
    return all(_plain_tree(c) for c in tree.children())


def _lock(signature):
    with _locks_guard:
        return _locks.setdefault(signature, threading.Lock())


def _sources() -> str:
    global _source_digest
    if _source_digest is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
        _source_digest = h.hexdigest()
    return _source_digest


def _module_source(fun) -> str:
    path = getattr(sys.modules.get(fun.__module__), "__file__", None)
    return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else ""


def _key(fun, options, treedef, avals, static) -> str:
    import jaxlib

    device = jax.devices()[0]
    parts = [
        _FORMAT, _sources(), jax.__version__, jaxlib.__version__, eqx.__version__,
        str(jax.config.jax_enable_x64), device.platform, getattr(device, "device_kind", ""),
        # the traced programs call the registered kernels where they are available
        *(f"{name}={available()}" for name, (available, _) in _custom_calls.items()),
        f"{fun.__module__}.{fun.__qualname__}", _module_source(fun), repr(sorted(options.items())),
        str(treedef), repr(avals), str(jax.tree.structure(static)), repr(jax.tree.leaves(static)),
    ]
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()


def _load_or_export(fun, options, treedef, avals, static):
    path = _directory / (_key(fun, options, treedef, avals, static) + _SUFFIX)
    marker = path.with_suffix(_UNSUPPORTED_SUFFIX)
    if marker.exists():  # tried before and it did not export: straight to the plain path
        stats["unsupported"] += 1
        return _UNSUPPORTED
    try:
        for available, _ in _custom_calls.values():
            available()  # registers the kernels' custom calls, which a loaded program may call
        loaded = None
        if path.exists():
            try:
                loaded = _read(path)
                stats["loaded"] += 1
            except Exception:  # noqa: BLE001  (truncated, another format): export it anew
                path.unlink(missing_ok=True)
        if loaded is None:
            loaded = _export(fun, treedef, avals, static)
            _write(path, *loaded)
            stats["exported"] += 1
        exported, out_tree, out_static = loaded
        compiled = jax.jit(exported.call).lower(*avals).compile(compiler_options=options or None)
    except Exception as e:  # noqa: BLE001  (anything that does not export runs as before)
        stats["unsupported"] += 1
        # Remembered, so that later processes do not trace it once more only to fail
        # again (a host callback fails at serialisation, after tracing and lowering).
        marker.touch()
        warnings.warn(f"jaxwing: the program cache does not keep {fun.__module__}.{fun.__qualname__} "
                      f"(it runs traced each process): {type(e).__name__}: {str(e).splitlines()[0][:300]}",
                      stacklevel=3)
        return _UNSUPPORTED
    return _Program(compiled, out_tree, out_static)


def _export(fun, treedef, avals, static):
    found = {}

    def flat(*leaves):
        args, kwargs = eqx.combine(jax.tree.unflatten(treedef, leaves), static)
        out_dynamic, out_static = eqx.partition(fun(*args, **kwargs), eqx.is_array)
        out_leaves, found["tree"] = jax.tree.flatten(out_dynamic)
        found["static"] = out_static
        return out_leaves

    # the registered kernels' custom calls are jaxwing's own: keyed by the sources and by
    # whether the kernels are available (`_key`), and registered before a load compiles
    disabled = [jax.export.DisabledSafetyCheck.custom_call(name)
                for _, targets in _custom_calls.values() for name in targets()]
    exported = jax.export.export(jax.jit(flat), disabled_checks=disabled)(*avals)
    return exported, found["tree"], found["static"]


def _write(path: Path, exported, out_tree, out_static) -> None:
    # The output structure travels as a skeleton (the output with integers for its
    # arrays), pickled: PyTreeDefs of equinox modules do not survive pickling.
    skeleton = jax.tree.unflatten(out_tree, list(range(out_tree.num_leaves)))
    blob = pickle.dumps({"format": _FORMAT, "exported": bytes(exported.serialize()),
                         "skeleton": skeleton, "static": out_static})
    back = pickle.loads(blob)
    if jax.tree.structure(back["skeleton"]) != out_tree or not _same_static(back["static"], out_static):
        raise ValueError("the output does not survive pickling")
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        f.write(blob)
    os.replace(tmp, path)  # atomic: a concurrent reader sees all or nothing
    _prune(path.parent)


def _prune(directory: Path) -> None:
    files = [p for p in directory.iterdir() if p.suffix in (_SUFFIX, _UNSUPPORTED_SUFFIX)]
    files.sort(key=lambda p: p.stat().st_mtime)
    for p in files[:max(0, len(files) - MAX_FILES)]:
        p.unlink(missing_ok=True)


def _read(path: Path):
    d = pickle.loads(path.read_bytes())
    if d.get("format") != _FORMAT:
        raise ValueError(f"{path}: not a {_FORMAT} file")
    return jax.export.deserialize(bytearray(d["exported"])), jax.tree.structure(d["skeleton"]), d["static"]


def _same_static(a, b) -> bool:
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    return ta == tb and all(type(x) is type(y) and x == y for x, y in zip(la, lb))
