"""Lifting-line benchmark: compile time, median solve and gradient time and the
gradient/forward ratio for a tapered half wing (AR 8, stall model at alpha = 8 deg)
with ns strips per semi-span. Run: python benchmarks/bench_lifting_line.py"""

import jax
import jax.numpy as jnp
import numpy as np

import jaxwing  # noqa: F401  (float64)
from jaxwing.aerodynamics.airfoil import StallAirfoil
from jaxwing.aerodynamics.interface import Reference, SurfaceMesh, flight_state
from jaxwing.aerodynamics.lifting_line import LiftingLine

try:
    from timing import print_table, ratio, time_call
except ImportError:  # run as a module from the repository root
    from benchmarks.timing import print_table, ratio, time_call


def half_wing(ns, span=10.0):
    """One chordwise row (the lifting line only uses the quarter-chord line), cosine spacing."""
    y = 0.5 * span * np.sin(np.linspace(0, 0.5 * np.pi, ns + 1))
    c = np.linspace(1.6, 0.8, ns + 1)
    x = np.array([-0.25, 0.75])[:, None] * c[None]
    v = np.stack([x, np.broadcast_to(y, x.shape), np.zeros_like(x)], -1)
    return SurfaceMesh(jnp.asarray(v), jnp.zeros((1, ns)), -jnp.ones((1, ns), int), jnp.zeros((1, ns)), True)


def run(quick: bool = False, sizes=None, reps=None) -> list:
    """Solve and gradient timings (`Timing` rows, group "lifting line");
    `quick`: 40 strips only, 3 repetitions."""
    ll = LiftingLine(airfoil=StallAirfoil(cl_max=1.4))
    ref = Reference(jnp.asarray(12.0), jnp.asarray(1.2), jnp.asarray(10.0), jnp.zeros(3))
    a = jnp.asarray(np.deg2rad(8.0))
    rows = []
    for ns in sizes or ((40,) if quick else (20, 40, 80, 160)):
        m = half_wing(ns)

        def cl(v, alpha):
            mm = SurfaceMesh(v, m.camber_slope, m.control_index, m.control_gain, True)
            return ll(mm, flight_state(50.0, 1.225, alpha=alpha), ref).CL

        kw = dict(repeats=reps or (3 if quick else 7), group="lifting line", size=f"{ns} strips")
        tf, _ = time_call(f"lifting line solve, {ns} strips", jax.jit(cl), m.vertices, a, **kw)
        tg, _ = time_call(f"lifting line gradient (vertices, alpha), {ns} strips",
                          jax.jit(jax.grad(cl, argnums=(0, 1))), m.vertices, a, **kw)
        tg.notes["gradient/forward"] = ratio(tg, tf)
        rows += [tf, tg]
    return rows


def main():
    rows = run()
    print_table("Nonlinear lifting line (Phillips & Snyder), half wing", rows,
                {f"{t.name}: gradient/forward": t.notes["gradient/forward"] for t in rows if t.notes})


if __name__ == "__main__":
    main()
