"""Input validation shared by every module.

Two kinds of checks:

* `check_positive`, `check_finite`, ... run on concrete (non-traced) inputs in Python,
  where a clear `ValueError` naming the input is the friendliest answer. Under a JAX
  transformation (jit, grad, vmap) the values are tracers and cannot be inspected;
  there the same functions fall back to `equinox.error_if`, which raises at run time
  with the same message.
* Solvers report non-convergence through a status in their result (see
  `jaxwing.structures.solve`), never by returning NaN as if it were valid.

`run_time_check` is that `equinox.error_if`, except inside `trusted_inputs()`: a jitted
internal step whose inputs were checked on entry, and whose own failures are reported
by an explicit status, traces without the checks. Every `error_if` is a host callback,
and JAX never writes a program with a host callback to the persistent compilation
cache, so a check inside a hot jitted step would mean recompiling it in every run.
`run_time_checks` ties several checks to one callback (one `branched_error_if` that
raises the message of the first failed check).

A traced check only runs if its returned value is used: `x = check_positive("x", x)`,
never a bare `check_positive("x", x)`, whose check a JAX transformation drops.

How a failed run-time check reaches the user:
* under `jax.grad` or `jax.vmap` with no outer jit, a check runs where it is reached:
  `run_time_check` and `run_time_checks` raise `JaxwingInputError` with jaxwing's
  message alone there; a check inside one of jaxwing's own compiled programs fails
  when that program runs, and the public entry point around it (`leading_message`)
  raises `JaxwingInputError` (or the entry point's own solver error) likewise;
* inside an outer `jax.jit`, the check runs when the compiled program runs, outside
  every jaxwing frame: the error is XLA's (`JaxRuntimeError`, or a `ValueError`), and
  jaxwing's message is in its text after XLA's traceback of the callback. Wrapping the
  program in `equinox.filter_jit` instead gives an `EquinoxRuntimeError` whose text
  also holds it; `EQX_ON_ERROR=nan` turns the checks into NaN results.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class JaxwingInputError(ValueError):
    """Raised for bad user input (wrong sign, NaN, inconsistent sizes, ...)."""


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _fail(name: str, reason: str):
    raise JaxwingInputError(f"{name}: {reason}")


# A context variable, so that each thread has its own: the CLI traces two load cases in
# two threads at once, and a shared flag let one thread's exit from `trusted_inputs()`
# put the checks (host callbacks) back into the other's program, which then neither hit
# nor entered the persistent cache (a 16-18 s recompile in most second runs).
_TRUSTED = contextvars.ContextVar("jaxwing_trusted_inputs", default=False)


@contextlib.contextmanager
def trusted_inputs():
    """While tracing inside this block, `run_time_check` adds no check (see the module
    docstring). Concrete inputs are still checked in Python."""
    token = _TRUSTED.set(True)
    try:
        yield
    finally:
        _TRUSTED.reset(token)


def _leading(check):
    """`check()`, an `equinox` error check; one that fails at once (under `jax.grad` or
    `jax.vmap` with no outer jit, where a check runs as it is reached) is raised as
    `JaxwingInputError` with jaxwing's message alone, without equinox's text before it."""
    try:
        return check()
    except (RuntimeError, ValueError) as e:
        msg = equinox_message(e)
        if msg is None:
            raise
        raise JaxwingInputError(msg) from None


def run_time_check(x, pred, msg: str):
    """`equinox.error_if(x, pred, msg)`, or `x` itself inside `trusted_inputs()`."""
    return x if _TRUSTED.get() else _leading(lambda: eqx.error_if(x, pred, msg))


def run_time_checks(x, conditions):
    """`x` with one run-time check of several `conditions`, (pred, msg) pairs: raises
    the message of the first pred that holds anywhere (one host callback for all; no
    check inside `trusted_inputs()`)."""
    if _TRUSTED.get() or not conditions:
        return x
    bad = jnp.stack([jnp.any(p) for p, _ in conditions])
    # under vmap equinox reports the largest index over the batch: a passing member's
    # argmax is 0, so the message is always that of a failed check
    return _leading(lambda: eqx.branched_error_if(x, jnp.any(bad), jnp.argmax(bad), [m for _, m in conditions]))


def finite_conditions(name: str, x) -> list:
    """The condition of `check_finite` as a (pred, msg) pair for `run_time_checks`."""
    return [(~jnp.all(jnp.isfinite(x)), f"{name}: must be finite (NaN or inf found)")]


def positive_conditions(name: str, x, *, allow_zero: bool = False) -> list:
    """The conditions of `check_positive` (finite, then the sign) for `run_time_checks`."""
    word = "non-negative" if allow_zero else "positive"
    return finite_conditions(name, x) + [(jnp.any(x < 0) if allow_zero else jnp.any(x <= 0), f"{name}: must be {word}")]


def tied_checks(anchor, items):
    """`(anchor, values)` with each of `items`, (name, value, kind) with kind "finite"
    or "positive", checked: concrete values as `check_finite` / `check_positive` check
    them (raising in Python), traced ones by one run-time check tied to `anchor` as
    well as to the values. For inputs that a result may not use (a reference length,
    the deflection of a control no panel carries): XLA drops them from the compiled
    program, and a check tied to them alone with them; `anchor` is a value every
    result uses (the angle of attack)."""
    values, conditions = [], []
    for name, v, kind in items:
        if _is_concrete(v):
            values.append(check_positive(name, v) if kind == "positive" else check_finite(name, v))
        else:
            values.append(v)
            conditions += positive_conditions(name, v) if kind == "positive" else finite_conditions(name, v)
    if not conditions:
        return anchor, tuple(values)
    return run_time_checks((anchor, tuple(values)), conditions)


def check_finite(name: str, x):
    """Return `x`; raise if any entry is NaN or inf."""
    if _is_concrete(x):
        a = np.asarray(x)
        if not np.all(np.isfinite(a)):
            _fail(name, f"must be finite, got {a!r}" if a.size <= 8 else "contains NaN or inf")
        return x
    return run_time_check(x, ~jnp.all(jnp.isfinite(x)), f"{name}: must be finite (NaN or inf found)")


def check_positive(name: str, x, *, allow_zero: bool = False):
    """Return `x`; raise if any entry is not strictly positive (or negative, with allow_zero)."""
    x = check_finite(name, x)
    word = "non-negative" if allow_zero else "positive"
    if _is_concrete(x):
        a = np.asarray(x)
        bad = (a < 0) if allow_zero else (a <= 0)
        if np.any(bad):
            shown = a if a.size <= 8 else a[bad][:8]
            _fail(name, f"must be {word}, got {shown!r}")
        return x
    bad = (x < 0) if allow_zero else (x <= 0)
    return run_time_check(x, jnp.any(bad), f"{name}: must be {word}")


def check_range(name: str, x, lo=-np.inf, hi=np.inf, *, inclusive: bool = True):
    """Return `x`; raise if any entry lies outside [lo, hi] (or (lo, hi))."""
    x = check_finite(name, x)
    if _is_concrete(x):
        a = np.asarray(x)
        bad = ((a < lo) | (a > hi)) if inclusive else ((a <= lo) | (a >= hi))
        if np.any(bad):
            br = "[]" if inclusive else "()"
            _fail(name, f"must lie in {br[0]}{lo}, {hi}{br[1]}, got {a[bad][:8]!r}")
        return x
    bad = ((x < lo) | (x > hi)) if inclusive else ((x <= lo) | (x >= hi))
    return run_time_check(x, jnp.any(bad), f"{name}: must lie in [{lo}, {hi}]")


# equinox's message inside its own error text: `EquinoxRuntimeError: <msg>` followed by
# a blank line and a rule of dashes (equinox.filter_jit's text, and XLA's text of the
# callback's `_EquinoxRuntimeError`)
_EQX_MESSAGE = re.compile(r"EquinoxRuntimeError: (.*?)\n\n+-{5,}", re.S)


def equinox_message(error: BaseException) -> str | None:
    """The message of the `equinox.error_if` check that raised `error`, or None when
    `error` did not come from one."""
    from equinox._errors import EquinoxTracetimeError

    if isinstance(error, EquinoxTracetimeError):
        return str(error)
    if isinstance(error, (eqx.EquinoxRuntimeError, jax.errors.JaxRuntimeError, ValueError)):
        m = _EQX_MESSAGE.search(str(error))
        return m.group(1).strip() if m else None
    return None


def leading_message(solver_error: type | None = None, solver_messages=()):
    """Decorator for public entry points: a run-time check (`equinox.error_if`) that
    fails while the function runs (under `jax.grad` or `jax.vmap`, or in its own
    compiled solve) is raised again as `JaxwingInputError` whose message is jaxwing's
    own, without equinox's stack and advice before it; a message in `solver_messages`
    (a solver's status) as `solver_error` instead. Other errors pass unchanged."""

    def wrap(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except JaxwingInputError:
                raise
            except (RuntimeError, ValueError) as e:
                msg = equinox_message(e)
                if msg is None:
                    raise
                cls = solver_error if solver_error is not None and msg in solver_messages else JaxwingInputError
                raise cls(msg) from None

        return wrapper

    return wrap


def check_shape(name: str, x, shape: tuple):
    """Raise if `x.shape` does not match `shape` (None entries match any size)."""
    s = jnp.shape(x)
    if len(s) != len(shape) or any(e is not None and e != g for e, g in zip(shape, s)):
        _fail(name, f"expected shape {shape}, got {s}")
    return x
