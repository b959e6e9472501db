"""Set-up, tables, JSON and plots shared by the `optimise/` scripts."""

from __future__ import annotations

import json
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from jaxwing._compile import enable_compilation_cache
from jaxwing.optimisation.problem import DesignVariables, Evaluation, WingboxProblem, case_status

_WALLS = ("upper_skin", "lower_skin", "front_spar", "rear_spar")


def script_jax_setup(cache: bool = True):
    """The persistent compilation cache of `jaxwing design` for the `optimise/` scripts
    (`~/.cache/jaxwing/xla`, `$JAXWING_CACHE_DIR`, empty disables; `cache=False` leaves
    it off, for timing compilations): a second run skips them."""
    if cache:
        enable_compilation_cache()


def aircraft_setup(name: str):
    """(aircraft, half model, full model or None, aero, cases run, names skipped) for the
    aircraft's critical cases: symmetric ones on the half wing, roll on the full span;
    lateral gusts are skipped (they need side-force surfaces), as `jaxwing design` does."""
    from jaxwing.io.aircraft import load_aircraft
    from jaxwing.design.build import build_design_model
    from jaxwing.design.sizing import default_aero, lift_slope_function
    from jaxwing.loads.cases import ROLL_KINDS, critical_load_cases

    ac = load_aircraft(name)
    dm = build_design_model(ac)
    aero = default_aero()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cases = critical_load_cases(ac, lift_slope_function(dm, aero))
    run = [c for c in cases if c.symmetric or c.kind in ROLL_KINDS]
    skipped = [c.name for c in cases if c not in run]
    full = build_design_model(ac, full_span=True) if any(not c.symmetric for c in run) else None
    return ac, dm, full, aero, run, skipped


def compile_in_background(problem: WingboxProblem) -> threading.Thread:
    """Start compiling the optimiser's value-and-gradient program of `problem` in a
    background thread (one call at uniform 10 mm walls from the jig, result thrown
    away); `join()` it before the optimisation. The compilation depends on the
    problem's shapes only, so it overlaps the self-design, whose own compilations and
    solves leave the second core mostly idle."""
    import jax.numpy as jnp

    from jaxwing.optimisation.optimiser import lagrangian_value_and_grad
    from jaxwing.optimisation.problem import initial_design
    from jaxwing.structures.section import WingboxThicknesses

    nn = problem.n_nodes
    x = initial_design(problem, WingboxThicknesses.uniform(jnp.full(nn, 0.01), jnp.full(nn, 0.01)))

    def work():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lagrangian_value_and_grad(problem, problem.to_vector(x), jnp.zeros(len(problem.constraint_names)),
                                      jnp.asarray(1.0), problem.cold_start())

    th = threading.Thread(target=work, name="jaxwing-compile", daemon=True)
    th.start()
    return th


def self_design(dm, full, cases, aero, say=print):
    """The fully-stressed merged design (engineer B's `merged_design`), timed."""
    from jaxwing.design.sizing import merged_design

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        md = merged_design(dm, cases, aero, full_model=full)
    say(f"  self-design (fully stressed): {md.refinement_passes} refinement passes, "
        f"{time.perf_counter() - t0:.1f} s, wingbox {float(md.mass.wingbox_kg):.1f} kg")
    return md, time.perf_counter() - t0


def mass_rows(before, after) -> list[str]:
    """Side-by-side mass items of two `WingMass` (kg)."""
    rows = [f"  {'mass item':<12}{'self-design':>13}{'optimised':>13}{'change':>9}"]
    for label, key in (("skins", "skins_kg"), ("spars", "spars_kg"), ("ribs", "ribs_kg"),
                       ("wingbox", "wingbox_kg"), ("secondary", "secondary_kg"), ("wing", "wing_kg")):
        a, b = float(getattr(before, key)), float(getattr(after, key))
        rows.append(f"  {label:<12}{a:13.1f}{b:13.1f}{100 * (b / a - 1):+8.2f}%")
    return rows


def feasibility_rows(problem: WingboxProblem, ev: Evaluation, label: str) -> list[str]:
    gmax = np.max(np.asarray(ev.g_stress), axis=1)
    rows = [f"  {label}: max element stress utilisation per case (<= 1 admissible)"]
    for i, n in enumerate(problem.case_names):
        rows.append(f"    {n:<16}{1 + gmax[i]:8.4f}   alpha {np.degrees(float(ev.alpha_rad[i])):6.2f} deg   "
                    f"tip {float(ev.tip_deflection_m[i]):6.3f} m   C_Di {float(ev.CDi[i]):.5f}"
                    + ("" if int(ev.status[i]) == 0 else f"   {case_status(ev.status[i]).upper()}"))
    return rows


def design_dict(problem: WingboxProblem, x: DesignVariables, ev: Evaluation) -> dict:
    d = {w + "_m": np.asarray(getattr(x.thicknesses, w)).tolist() for w in _WALLS}
    d["twist_change_rad"] = [0.0] + np.asarray(x.twist).tolist()
    d["masses"] = {k: float(getattr(ev.mass, k)) for k in ("skins_kg", "spars_kg", "ribs_kg", "secondary_kg")}
    d["masses"]["wingbox_kg"] = float(ev.mass.wingbox_kg)
    d["masses"]["wing_kg"] = float(ev.mass.wing_kg)
    d["cases"] = {n: {"max_utilisation": float(1 + np.max(np.asarray(ev.g_stress)[i])), "ks": float(ev.ks[i]),
                      "alpha_rad": float(ev.alpha_rad[i]), "tip_deflection_m": float(ev.tip_deflection_m[i]),
                      "CL": float(ev.CL[i]), "CDi": float(ev.CDi[i]), "converged": int(ev.status[i]) == 0,
                      "strip_y_m": np.asarray(ev.strip_y_m[i]).tolist(),
                      "strip_lift_n": np.asarray(ev.strip_lift_n[i]).tolist()}
                  for i, n in enumerate(problem.case_names)}
    return d


def write_json(path, data: dict):
    with open(path, "w") as f:
        json.dump(data, f, indent=2)


def write_plots(directory, problem: WingboxProblem, x0: DesignVariables, ev0: Evaluation, x1: DesignVariables,
                ev1: Evaluation, result, title: str) -> list[str]:
    """PNG files (matplotlib Agg): convergence history, thicknesses and twist before
    and after, lift distributions before and after. Returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    eta = np.asarray(problem.half.node_eta)
    eta_n = eta  # thicknesses are nodal
    paths = []

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    it = [h.iteration for h in result.history]
    ax[0].plot(it, [h.objective_kg for h in result.history], "o-")
    ax[0].set_xlabel("outer iteration")
    ax[0].set_ylabel("objective mass, kg")
    viol = np.array([h.max_violation for h in result.history])
    names = result.summary_names
    if viol.shape[1] <= 12:
        for j in range(viol.shape[1]):
            ax[1].semilogy(it, np.maximum(viol[:, j], 1e-12), "o-", label=names[j])
        ax[1].legend(fontsize=7)
    else:
        ax[1].semilogy(it, np.maximum(viol.max(axis=1), 1e-12), "o-", label="max over constraints")
    ax[1].set_xlabel("outer iteration")
    ax[1].set_ylabel("max(0, g)")
    fig.suptitle(f"{title}: convergence")
    fig.tight_layout()
    paths.append(str(out / "convergence.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for k, w in enumerate(_WALLS):
        c = f"C{k}"
        ax[k // 2].plot(eta_n, 1e3 * np.asarray(getattr(x0.thicknesses, w)), color=c, ls="--",
                        label=f"{w} self-design")
        ax[k // 2].plot(eta_n, 1e3 * np.asarray(getattr(x1.thicknesses, w)), color=c,
                        label=f"{w} optimised")
    for a, lab in zip(ax, ("skins", "spars")):
        a.set_xlabel("eta (span fraction)")
        a.set_ylabel(f"{lab} thickness, mm")
        a.legend(fontsize=7)
    fig.suptitle(f"{title}: thicknesses")
    fig.tight_layout()
    paths.append(str(out / "thicknesses.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(eta, np.degrees(np.concatenate([[0.0], np.asarray(x0.twist)])), "--", label="self-design (file's jig twist)")
    ax.plot(eta, np.degrees(np.concatenate([[0.0], np.asarray(x1.twist)])), "o-", label="optimised")
    ax.set_xlabel("eta (span fraction)")
    ax.set_ylabel("jig twist change, deg (nose up +)")
    ax.legend()
    fig.tight_layout()
    paths.append(str(out / "twist.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, n in enumerate(problem.case_names):
        for ev, ls, lab in ((ev0, "--", "self-design"), (ev1, "-", "optimised")):
            y = np.asarray(ev.strip_y_m[i])
            ax.plot(y, np.asarray(ev.strip_lift_n[i]) / 1e3, ls, color=f"C{i}", label=f"{n} {lab}")
    ax.set_xlabel("y, m")
    ax.set_ylabel("strip vertical force, kN")
    ax.legend(fontsize=7)
    fig.suptitle(f"{title}: lift distributions")
    fig.tight_layout()
    paths.append(str(out / "lift.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
