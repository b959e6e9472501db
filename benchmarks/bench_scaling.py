"""How the cost grows with the mesh: beam elements and aerodynamic panels.

Series (each size compiles once; medians after warm-up):
    * beam: the cantilever of `bench_structures` (tip load F L^2/EI = 3) with 16 ... 512
      corotational elements: nonlinear solve (Newton, load steps) and the gradient of the
      tip deflection w.r.t. every element's EI (implicit adjoint); linear solve too.
    * VLM: the tapered swept half wing of `bench_aerodynamics` with 100 ... 4000 panels:
      solve (CL) and gradient of the sum of squared strip lifts w.r.t. every vertex.
For each series the growth exponent p of t ~ c n^p is fitted by least squares on
log t against log n (`timing.fit_exponent`) and printed. Dense LU of the VLM is O(N^3)
and its assembly O(N^2), so p tends to 3 at large N and lies near 2 where assembly
dominates; the block-tridiagonal beam solve is O(n).

    python benchmarks/bench_scaling.py [--quick] [--reps R] [--beam 16 32 ...] [--panels 100 400 ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import equinox as eqx
import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_aerodynamics import half_wing, run_size  # noqa: E402
from bench_structures import cantilever  # noqa: E402
from timing import fit_exponent, print_table, time_call  # noqa: E402

from jaxwing.aerodynamics.vlm import VortexLattice  # noqa: E402
from jaxwing.structures.solve import linear_solve, nonlinear_solve  # noqa: E402

BEAM = (16, 32, 64, 128, 256, 512)
PANELS = (100, 400, 1000, 2000, 4000)
QUICK_BEAM = (16, 64, 256)
QUICK_PANELS = (100, 400, 1000)


def lattice(n_panels: int) -> tuple[int, int]:
    """(chordwise, spanwise) panel counts: 4 chordwise up to 1000 panels, then 8."""
    nc = 4 if n_panels <= 1000 else 8
    return nc, n_panels // nc


def beam_series(sizes, reps, gradients=True) -> list:
    rows = {"linear beam solve": [], "nonlinear beam solve": [], "nonlinear beam gradient": []}
    for n in sizes:
        model, loads = cantilever(n)

        def tip(EI, solve):
            return solve(eqx.tree_at(lambda m: m.section.EI_flap, model, EI), loads).displacements[n, 2]

        EI0 = model.section.EI_flap
        cases = [("linear beam solve", jax.jit(lambda EI: tip(EI, linear_solve))),
                 ("nonlinear beam solve", jax.jit(lambda EI: tip(EI, nonlinear_solve)))]
        if gradients:
            cases.append(("nonlinear beam gradient", jax.jit(jax.grad(lambda EI: tip(EI, nonlinear_solve)))))
        for name, f in cases:
            t, _ = time_call(f"{name}, {n} elements", f, EI0, repeats=reps, group="scaling", size=f"{n} elements")
            rows[name].append((n, t))
            print(t.row(), flush=True)
    return _with_exponents(rows)


def vlm_series(sizes, reps, gradients=True) -> list:
    method = VortexLattice()
    rows = {"VLM solve": [], "VLM gradient": []}
    for n in sizes:
        got = run_size(None, reps, method, mesh=half_wing(*lattice(n)), gradient=gradients)
        for key, t in zip(("VLM solve", "VLM gradient"), got):
            t.group = "scaling"
            rows[key].append((n, t))
    return _with_exponents(rows)


def _with_exponents(rows: dict) -> list:
    """Rows in order; the largest size of each series carries the fitted exponent."""
    out = []
    for name, series in rows.items():
        if not series:
            continue
        p = fit_exponent([n for n, _ in series], [t.median_s for _, t in series])
        series[-1][1].notes[f"growth exponent ({series[0][0]}..{series[-1][0]})"] = round(p, 2)
        print(f"{name}: t ~ n^{p:.2f} over n = {[n for n, _ in series]}", flush=True)
        out += [t for _, t in series]
    return out


def run(quick: bool = False, beam=None, panels=None, reps=None) -> list:
    """Both series (group "scaling"); quick: 16/64/256 elements, 100/400/1000 panels,
    solves only (the gradients compile as long again; `bench_structures` and
    `bench_aerodynamics` time them at one size)."""
    reps = reps or (3 if quick else 5)
    return (beam_series(beam or (QUICK_BEAM if quick else BEAM), reps, gradients=not quick)
            + vlm_series(panels or (QUICK_PANELS if quick else PANELS), reps, gradients=not quick))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--reps", type=int, default=None)
    p.add_argument("--beam", type=int, nargs="*", default=None)
    p.add_argument("--panels", type=int, nargs="*", default=None)
    a = p.parse_args(argv)
    rows = run(a.quick, a.beam, a.panels, a.reps)
    print_table("Scaling with the mesh", rows, {f"{r.name}: {k}": v for r in rows for k, v in r.notes.items()})


if __name__ == "__main__":
    main()
