"""Benchmark of the wingbox optimisation (A320-200 by default).

Prints: compile time and median run time of one optimiser evaluation (all load cases:
the vmapped symmetric cases and the full-span roll case, value and gradient of the
augmented Lagrangian) and of the forward evaluation alone (gradient/forward ratio);
the wall time of one self-design (`merged_design`); then a full optimisation from the
self-design: outer and inner iterations, evaluations, total time.

    python benchmarks/bench_optimisation.py [AIRCRAFT] [--repeats N] [--twist] [--ks] [--no-run]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import HEADER, time_call  # noqa: E402

from jaxwing.optimisation import AugmentedLagrangian, evaluate_jit, initial_design, minimise, wingbox_problem  # noqa: E402
from jaxwing.optimisation import report  # noqa: E402
from jaxwing.optimisation.optimiser import lagrangian_value_and_grad  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("aircraft", nargs="?", default="a320_200")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--twist", action="store_true")
    p.add_argument("--ks", action="store_true")
    p.add_argument("--no-run", action="store_true", help="skip the full optimisation")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    ac, dm, full, aero, cases, _ = report.aircraft_setup(args.aircraft)
    md, t_self = report.self_design(dm, full, cases, aero, say=lambda *_: None)
    prob = wingbox_problem(dm, cases, full=full, aero=aero, design_twist=args.twist,
                           aggregate="ks" if args.ks else "elements")
    x0 = initial_design(prob, md.thicknesses)
    z = prob.to_vector(x0)
    lam, mu = jnp.zeros(len(prob.constraint_names)), jnp.asarray(10.0)
    print(f"{ac.name}: {dm.n_elements} elements, VLM {dm.aero.meshes[0].shape} per half wing, cases "
          f"{list(prob.case_names)}, {z.shape[0]} design variables, {len(prob.constraint_names)} constraints")
    print(HEADER)
    tg, _ = time_call("optimiser evaluation (value + gradient, all cases)",
                      lambda z: lagrangian_value_and_grad(prob, z, lam, mu), z, repeats=args.repeats)
    print(tg.row())
    tf, _ = time_call("forward evaluation (all cases)", lambda x: evaluate_jit(prob, x), x0, repeats=args.repeats)
    print(tf.row())
    print(f"gradient/forward ratio: {tg.median_s / tf.median_s:.2f}")
    print(f"one self-design (merged_design, incl. its compilation): {t_self:.1f} s")
    if not args.no_run:
        res = minimise(prob, x0, AugmentedLagrangian(), progress=None)
        inner = sum(h.inner_steps for h in res.history)
        print(f"optimisation: {res.status}, {len(res.history)} outer / {inner} inner iterations, {res.evaluations} "
              f"evaluations, {res.seconds:.1f} s (compiled already), mass {float(res.evaluation.mass_kg):.1f} kg "
              f"vs self-design {float(md.mass.wing_kg):.1f} kg; = {res.seconds / t_self:.1f} self-designs")


if __name__ == "__main__":
    main()
