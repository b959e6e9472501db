"""Benchmark of the beam solver: compile time and median run time of the linear
solve, the nonlinear solve (Newton, 5 load steps) and the gradient of the tip
deflection w.r.t. all element stiffnesses (EI_flap), for cantilever chains of
16/64/256 elements under a tip load F L^2/EI = 3, and the gradient/forward ratio.

Usage: python benchmarks/bench_structures.py [n_elements ...] [--reps R]
"""

from __future__ import annotations

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import jaxwing  # noqa: F401  (float64)
from jaxwing.structures.loads import point_load
from jaxwing.structures.model import beam_model
from jaxwing.structures.solve import linear_solve, nonlinear_solve
from jaxwing.structures.stiffness import SectionStiffness

try:
    from timing import print_table, ratio, time_call
except ImportError:  # run as a module from the repository root
    from benchmarks.timing import print_table, ratio, time_call


def cantilever(n, L=30.0, EI=2e7):
    x = np.linspace(0, L, n + 1)
    sec = SectionStiffness.euler_bernoulli(
        np.full(n, 3e4 * EI / L**2), np.full(n, 0.8 * EI), np.full(n, EI), np.full(n, 3 * EI), np.full(n, 50.0)
    )
    model = beam_model(np.stack([x, 0 * x, 0 * x], 1), sec)
    return model, point_load(model, n, force=(0.0, 0.0, 3 * EI / L**2))


def run(quick: bool = False, sizes=None, reps=None) -> list:
    """Timings of the linear and nonlinear solves and of the nonlinear gradient
    (`Timing` rows, group "structures"); `quick`: 64 elements, 3 repetitions."""
    sizes = sizes or ([64] if quick else [16, 64, 256])
    reps = reps or (3 if quick else 5)
    timings = []
    for n in sizes:
        model, loads = cantilever(n)

        def tip(EI, nonlinear):
            m = eqx.tree_at(lambda m: m.section.EI_flap, model, EI)
            solve = nonlinear_solve if nonlinear else linear_solve
            return solve(m, loads).displacements[n, 2]

        EI0 = model.section.EI_flap
        rows = {}
        for name, f in (("linear beam solve", jax.jit(lambda EI: tip(EI, False))),
                        ("nonlinear beam solve", jax.jit(lambda EI: tip(EI, True))),
                        ("nonlinear beam gradient (tip w.r.t. EI)", jax.jit(jax.grad(lambda EI: tip(EI, True))))):
            t, _ = time_call(f"{name}, {n} el", f, EI0, repeats=reps, group="structures", size=f"{n} elements")
            timings.append(t)
            rows[name] = t
            print(t.row(), flush=True)
        sol = nonlinear_solve(model, loads)
        g = rows["nonlinear beam gradient (tip w.r.t. EI)"]
        g.notes["gradient/forward"] = ratio(g, rows["nonlinear beam solve"])
        rows["nonlinear beam solve"].notes["Newton iterations"] = int(sol.num_steps)
    return timings


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sizes", nargs="*", type=int, default=[16, 64, 256])
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()
    timings = run(sizes=a.sizes, reps=a.reps)
    print_table("Beam solver, cantilever F L^2/EI = 3", timings,
                {f"{t.name}: {k}": v for t in timings for k, v in t.notes.items()})


if __name__ == "__main__":
    main()
