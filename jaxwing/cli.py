"""Command line interface.

    jaxwing design  [AIRCRAFT] [--json FILE] [--plots DIR] [--cases NAME,NAME,...] [--t-min M]
                    [--no-stability] [--quiet]
    jaxwing analyse [AIRCRAFT] (--mach M | --speed-eas V) (--altitude-m H | --altitude-ft H)
                    (--load-factor N | --cl CL) [--weight-kg W] [--fuel FRACTION]
                    [--aileron-deg D] [--control NAME=DEG ...] [--thicknesses FILE.json]
                    [--json FILE] [--plots DIR] [--no-divergence] [--quiet]

AIRCRAFT is a built-in name (`jaxwing.io.aircraft.builtin_aircraft()`, default
"a320_200") or a path to a TOML definition.

`design` runs the wingbox self-design (`jaxwing.design.sizing.merged_design`) over the
aircraft's critical load cases (symmetric ones on the half wing, the roll case on the
full-span wing; lateral gusts are skipped, with a note in the output: they need
side-force surfaces), prints one line per case as it finishes (sized wingbox mass, tip
deflection, root bending moment, trimmed alpha, time; `--quiet` turns these progress
lines off), then the merged masses next to the thesis's actual and dAEDalus values
from the file's `[reference]` table, the static aeroelastic stability of the merged
design (`jaxwing.design.stability.design_stability`: per case the divergence dynamic
pressure linearised at its equilibrium and its ratio to the case's q, next to the
coupled solver's own check; the linear aileron effectiveness at the roll case's flight condition and the aileron
reversal dynamic pressure with its EAS, on the full-span model; `--no-stability` skips
them) and the timings. `--json FILE` writes all of it (masses in kg, per-element
thicknesses in m, the critical case per element, per-case tip deflection and root
bending moment; under `merged_analysis` per case `divergence_pressure_pa`,
`divergence_ratio`, `divergence_margin` = q_D / q - 1, `solver_divergence_pressure_pa`;
under `aileron` `aileron_effectiveness`, `reversal_dynamic_pressure_pa`,
`reversal_eas_m_s`; null with a `reason` where a number does not exist; timings);
`--plots DIR` writes PNGs (`jaxwing.plots`).

`analyse` solves one steady flight state (`jaxwing.design.analysis`) on the wingbox
given node by node in `--thicknesses FILE.json` (the keys upper_skin_m,
lower_skin_m, front_spar_m, rear_spar_m, root to tip, m; a `jaxwing design --json`
file works as it is), or else on the self-designed one (the design runs first). It
prints the trimmed state, tip deflection and twist, root bending moment, the largest
stress utilisation, the divergence dynamic pressure at the flight shape and a spanwise
table of the flight shape against the jig shape.

Output contract:
* `--json` and `--plots` are checked before any model is built or compiled
  (`check_destinations`: the JSON's directory exists and takes a file, the JSON is not
  a directory, the plots directory is not a file and can be made).
* The JSON is written whole or not at all (a temporary file renamed over it, removed
  on any failure), at the end, before the plots; a failing plot is reported
  (`jaxwing: error: --plots: ...`, exit status 1) and the JSON rewritten with the plots
  that were written and `plots_reason`.
* No NaN or infinity reaches the JSON (`json_ready`): null, and next to it the key
  `<key>_reason` naming the key path and the value.
* User errors (`JaxwingInputError`: unknown aircraft, bad or implausible file, bad
  option or destination, untrimmable case; an OSError on a path) print one line
  `jaxwing: error: ...` and exit with status 2, without a traceback; no JSON file is
  written then. Doubtful inputs the reader lets through print `jaxwing: warning: ...`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from jaxwing._checks import JaxwingInputError
from jaxwing._compile import enable_compilation_cache as _enable_compilation_cache


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors to `main` (exit status 2, one line)."""

    def error(self, message):
        raise _UsageError(f"{self.prog}: {message}")


def _fail(option: str, reason: str):
    raise JaxwingInputError(f"{option}: {reason}")


def _probe_writable(directory: Path, option: str) -> None:
    """Create and remove a file in `directory` (os.access says yes to root, and no to
    nothing on a read-only file system): `option`'s error if that fails."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".jaxwing-probe-", dir=directory)
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        _fail(option, f"cannot write in directory {str(directory)!r} ({e.strerror or e})")


def _check_json_destination(path) -> None:
    """--json FILE: not a directory nor a special file, in an existing writable directory."""
    p = Path(path)
    if p.is_dir():
        _fail("--json", f"{str(p)!r} is a directory; give the name of the file to write, e.g. "
                        f"{str(p / 'results.json')!r}")
    if p.exists() and not p.is_file():
        _fail("--json", f"{str(p)!r} exists and is not a regular file")
    parent = Path(os.path.realpath(p)).parent
    if not parent.is_dir():
        _fail("--json", f"the directory {str(p.parent)!r} does not exist"
              + (" (it is a file)" if parent.exists() else ""))
    _probe_writable(parent, "--json")


def _check_plots_destination(path) -> None:
    """--plots DIR: an existing writable directory, or one that can be made in the
    nearest existing ancestor (which must be a writable directory)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        _fail("--plots", f"{str(p)!r} is an existing file, not a directory")
    a = p
    while not a.exists():
        a = a.parent
    if not a.is_dir():
        _fail("--plots", f"{str(a)!r} is a file, so the directory {str(p)!r} cannot be made")
    _probe_writable(a, "--plots")


def check_destinations(args) -> None:
    """The output destinations of `design` / `analyse`, checked before any model is
    built or compiled (`JaxwingInputError` naming the option and the reason)."""
    if getattr(args, "json", None):
        _check_json_destination(args.json)
    if getattr(args, "plots", None):
        _check_plots_destination(args.plots)
    if getattr(args, "json", None) and getattr(args, "plots", None):
        if os.path.realpath(args.json) == os.path.realpath(args.plots):
            _fail("--json", "the same path as --plots")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _nonfinite(x: float) -> str:
    return "NaN" if math.isnan(x) else ("+inf" if x > 0 else "-inf")


def json_ready(data):
    """`data` with every value JSON can hold as it is, and every NaN or infinity
    replaced by null with a reason next to it: for `d[k]` (or an entry of the list
    `d[k]`) the key `k + "_reason"` in the same table, naming the key path and the value
    (`"nodes.upper_skin_m[3]: NaN is not a number ..."`). numpy and JAX scalars and
    arrays become numbers and lists; tuples lists."""

    def scalar(x):
        if hasattr(x, "tolist") and not isinstance(x, (list, tuple, dict)):  # numpy / JAX
            x = x.tolist()
        return x

    def clean(x, path, bad):
        x = scalar(x)
        if isinstance(x, dict):
            out = {}
            for k, v in x.items():
                sub = f"{path}.{k}" if path else str(k)
                here: list[str] = []
                out[k] = clean(v, sub, here)
                if here:
                    shown = ", ".join(here[:5]) + (f" and {len(here) - 5} more" if len(here) > 5 else "")
                    reason = f"{shown}: not a number JSON can hold, written as null"
                    rk = f"{k}_reason"
                    out[rk] = f"{x[rk]}; {reason}" if isinstance(x.get(rk), str) else reason
            return out
        if isinstance(x, (list, tuple)):
            return [clean(v, f"{path}[{i}]", bad) for i, v in enumerate(x)]
        if isinstance(x, float) and not math.isfinite(x):
            bad.append(f"{path} = {_nonfinite(x)}")
            return None
        return x

    top: list[str] = []
    out = clean(data, "", top)
    if top:  # a bare non-finite number or list at the top
        return {"value": out, "value_reason": f"{', '.join(top)}: not a number JSON can hold, written as null"}
    return out


def _write_json(path, data) -> None:
    """Write `data` (made `json_ready`: no NaN or inf) to `path` whole or not at all: a
    temporary file in the same directory, flushed to disk, then renamed over `path`
    (an existing symlink: over its target); the temporary file is removed on any
    failure. OSError: `JaxwingInputError` naming --json and the reason."""
    text = json.dumps(json_ready(data), indent=2, allow_nan=False)
    target = Path(os.path.realpath(path))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=".jaxwing-", suffix=".json", dir=target.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # as an ordinary new file, not mkstemp's 0600
        os.replace(tmp, target)
        tmp = None
    except OSError as e:
        raise JaxwingInputError(f"--json: cannot write {str(path)!r} ({e.strerror or e})") from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _plot_dir(path) -> Path:
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise JaxwingInputError(f"--plots: cannot create directory {str(p)!r} ({e.strerror or e})") from None
    return p


def _write_outputs(args, results: dict | None, plot_steps) -> int:
    """The JSON first (`results`, with --json), then the plots: `plot_steps(out_dir)`
    yields (file name, thunk) pairs, each thunk writing one plot and returning its path.
    A failing plot is reported (stderr, `jaxwing: error: --plots: ...`) and the others
    still run; the JSON is then rewritten with the plots written and the failures
    (`plots_reason`). Returns the exit status: 0, or 1 when a plot failed."""
    if results is not None and args.plots:
        results = dict(results, plots=[], plots_reason=f"not written yet (the plots follow the JSON, in {args.plots})")
    if results is not None:
        _write_json(args.json, results)
        print(f"  wrote {args.json}")
    if not args.plots:
        return 0
    written, failed = [], []
    try:
        out = _plot_dir(args.plots)
        steps = list(plot_steps(out))
    except Exception as e:  # noqa: BLE001  (the results are out: report, do not lose them)
        steps, failed = [], [f"preparing the plots: {type(e).__name__}: {e}"]
    for name, write in steps:
        try:
            written.append(str(write()))
        except Exception as e:  # noqa: BLE001
            failed.append(f"{name}: {type(e).__name__}: {e}")
    print(f"  wrote {len(written)} plots to {args.plots}")
    if results is not None:
        _write_json(args.json, dict(results, plots=written,
                                    plots_reason=("; ".join(failed) if failed else None)))
    for f in failed:
        print(f"jaxwing: error: --plots: {f}" + (f" (the results are in {args.json})" if args.json else ""),
              file=sys.stderr)
    return 1 if failed else 0


def _divergence_text(q_d: float, q: float, at: str, q_dive: float | None = None,
                     nan_reason: str = "not computed") -> str:
    """One phrase for a divergence dynamic pressure `q_d` (Pa; inf: none, nan: not
    computed) of a state of dynamic pressure `q` linearised `at` ("at the flight
    shape"), with its ratio to `q` and, given `q_dive`, to the design dive q."""
    if math.isnan(q_d):
        return f"divergence: {nan_reason}"
    if math.isinf(q_d):
        return f"divergence: none at this Mach number (no positive real root of det(K - q Q) {at})"
    dive = f", {q_d / q_dive:.4g} x the design dive q {q_dive:.0f} Pa" if q_dive is not None else ""
    return f"divergence dynamic pressure {q_d:.4g} Pa {at} ({q_d / q:.4g} x the flight q{dive})"


# ------------------------------------------------------------------------------ design


def _run_design(ac, args, say):
    """Self-design of `ac` over its critical cases; returns a dict of everything the
    commands report. `say(line)` prints progress (or nothing with --quiet)."""
    import numpy as np

    from jaxwing.design.sizing import DESIGN_MAX_MACH, merged_design, prepare_design

    t_start = time.perf_counter()
    include = None
    if getattr(args, "cases", None):
        include = [c.strip() for c in args.cases.split(",") if c.strip()]
    setup = prepare_design(ac, include=include, n_span=args.n_span, sizing=args.sizing,
                           symmetric_only=args.symmetric_only)
    dm, full, run, skipped, aero = setup.half, setup.full, setup.cases, setup.skipped, setup.aero
    t_setup = time.perf_counter() - t_start
    print(f"  half-wing model: {dm.n_elements} beam elements, VLM "
          f"{dm.aero.meshes[0].shape[0]} x {dm.aero.meshes[0].shape[1]} panels; material allowables "
          f"sigma = {float(dm.material.allowable_stress()) / 1e6:.1f} MPa, "
          f"tau = {float(dm.material.allowable_shear_stress()) / 1e6:.1f} MPa (from the file, FoS included)")
    print(f"  sizing: {setup.sizing}; design cases: {', '.join(c.name for c in run)}"
          + (f"; skipped: {', '.join(skipped)}" if skipped else "")
          + (f"; roll cases on the full-span model ({_ROLL_WORDS[run_kind]})" if full is not None
             and (run_kind := next(c.kind for c in run if not c.symmetric)) else ""))
    if any(float(c.mach) > 0.7 for c in run):
        print(f"  note: Prandtl-Glauert VLM used up to M = {max(float(c.mach) for c in run):.3f} "
              f"(limit set to {DESIGN_MAX_MACH}; linear theory, as the seed's TORNADO)")
    say("")
    say(f"  {'case':<18}{'n':>7}{'M':>7}{'EAS m/s':>9}{'iter':>6}{'wingbox kg':>12}{'tip defl m':>12}"
        f"{'root M MN m':>13}{'alpha deg':>11}{'time s':>8}")

    def show(r):
        c = next(c for c in run if c.name == r.name)
        say(f"  {r.name:<18}{float(c.load_factor):7.3f}{float(c.mach):7.3f}{float(c.eas_m_s):9.1f}"
            f"{r.iterations:6d}{float(r.mass.wingbox_kg):12.1f}{r.tip_deflection_m:12.3f}"
            f"{r.root_bending_moment_nm / 1e6:13.3f}{np.degrees(r.alpha_rad):11.3f}{r.seconds:8.1f}"
            + ("" if r.converged else "  NOT CONVERGED"))

    md = merged_design(dm, run, aero, refinement_passes=args.refinement_passes, t_min=args.t_min,
                       progress=show, full_model=full, workers=args.workers)
    return dict(dm=dm, full=full, aero=aero, slope=setup.slope, run=run, skipped=skipped, md=md, mesh=setup.mesh,
                sizing=setup.sizing, t_setup=t_setup, t_total=time.perf_counter() - t_start)


#: How the first roll case on the full-span model reacts its rolling moment (design output).
_ROLL_WORDS = {
    "roll_steady": "steady roll rate and roll acceleration reacted by the roll inertia, CS 25.349(a)",
    "roll_acceleration": "roll acceleration reacted by the roll inertia, CS 25.349(a)(1)",
    "roll_root": "full aileron, no roll rate, the rolling moment reacted at the root",
}


def _design_plots(ac, d, out):
    """The design's PNGs from the results in `d` (no new solve), as `_write_outputs`'s
    (name, thunk) steps."""
    from jaxwing import plots
    from jaxwing.design.analysis import postprocess

    md, dm, full = d["md"], d["dm"], d["full"]
    cache = []

    def per_case():
        if not cache:
            cache.append([postprocess(dm if c.symmetric else full, c, md.thicknesses, r)
                          for c, r in zip(d["run"], md.refined_results)])
        return cache[0]

    return [
        ("planform.png", lambda: plots.plot_planform(dm, out / "planform.png", f"{ac.name}: half-wing model")),
        ("lift_distribution.png", lambda: plots.plot_lift_distribution(
            per_case(), out / "lift_distribution.png", f"{ac.name}: spanwise lift per case (merged structure)")),
        ("deflected_shape.png", lambda: plots.plot_deflected_shape(
            per_case(), out / "deflected_shape.png",
            f"{ac.name}: jig and deflected shape per case (merged structure)")),
        ("thicknesses.png", lambda: plots.plot_thicknesses(dm, md, out / "thicknesses.png",
                                                           f"{ac.name}: merged wall thicknesses")),
        ("vn_diagram.png", lambda: plots.plot_vn(ac, out / "vn_diagram.png", lift_slope_per_rad=d["slope"],
                                                 cases=d["run"])),
    ]


def _print_stability(st) -> None:
    print("  static aeroelastic stability of the merged design")
    print("  divergence, linearised at each case's equilibrium on the merged structure (last refinement "
          "pass; the case's alpha and Mach fixed; in brackets the coupled solver's check, VLM influence "
          "frozen on the deformed shape):")
    for name, v in st["divergence"].items():
        q_d = v["divergence_pressure_pa"]
        if q_d is None:
            q_d = float("nan") if v["reason"].startswith("not computed") else float("inf")
        q_s = v["solver_divergence_pressure_pa"]
        solver = f" [solver {q_s:.4g} Pa]" if q_s is not None else " [solver: none]"
        print(f"    {'case ' + name + ':':<20}"
              + _divergence_text(q_d, v["dynamic_pressure_pa"], "at its equilibrium",
                                 nan_reason="not computed (--no-stability)") + solver)
    a = st["aileron"]
    if a["aileron_effectiveness"] is None:
        print(f"  aileron effectiveness and reversal: none ({a['reason']})")
        return
    print(f"  aileron effectiveness eta = C_l,delta flexible / rigid (seed eq. 87) {a['aileron_effectiveness']:.4f} "
          f"at the {a['case']} case's q {a['dynamic_pressure_pa']:.0f} Pa (EAS {a['eas_m_s']:.1f} m/s, "
          f"M {a['mach']:.3f}, {a['altitude_m']:.0f} m); 1: rigid, 0: reversal")
    print(f"    (linearised about the {a['linearised_at']})")
    if a["reversal_dynamic_pressure_pa"] is None:
        print(f"  aileron reversal: none ({a['reversal_reason']})")
    else:
        print(f"  aileron reversal dynamic pressure {a['reversal_dynamic_pressure_pa']:.4g} Pa, EAS "
              f"{a['reversal_eas_m_s']:.1f} m/s (q = rho0 EAS^2 / 2; {a['reversal_ratio']:.4g} x the {a['case']} "
              f"case's q): eta(q_R) = 0")


def _load_aircraft(args):
    """The aircraft of `args.aircraft`, its `PlausibilityWarning`s printed as one line
    each (`jaxwing: warning: ...`), and the mesh this run builds (`--n-span` spanwise
    panels, the file's chordwise ones) checked against memory before any model."""
    import warnings

    from jaxwing.io.aircraft import PlausibilityWarning, check_mesh_memory, load_aircraft

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PlausibilityWarning)
        ac = load_aircraft(args.aircraft)
    for w in caught:
        if issubclass(w.category, PlausibilityWarning):
            print(f"jaxwing: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    check_mesh_memory(ac, n_span=args.n_span, where=f"--n-span {args.n_span}")
    return ac


def _design(args) -> int:
    import numpy as np

    t0 = time.perf_counter()
    ac = _load_aircraft(args)
    print(f"jaxwing design: {ac.name} ({ac.source})")
    say = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))  # noqa: E731
    d = _run_design(ac, args, say)
    md, dm, run = d["md"], d["dm"], d["run"]
    mtow = ac.masses.mtow_kg
    area = ac.aero_reference.area_m2
    masses = md.mass.as_dict(mtow, area)
    ref = ac.reference
    print()
    print(f"  merged design: {md.refinement_passes} refinement pass(es), last relative change "
          f"{md.refinement_change:.2e}")
    if md.refinement_passes and not md.refinement_converged:
        print(f"  warning: the merged design's refinement did not converge in {md.refinement_passes} pass(es) "
              "(raise --refinement-passes); its thicknesses are the last pass's", flush=True)
    rows = [("skins", "skins_kg", None, None), ("spars", "spars_kg", None, None),
            ("ribs (eq. 16)", "ribs_kg", None, None),
            ("wingbox", "wingbox_kg", "actual_wingbox_kg", "daedalus_tornado_wingbox_kg"),
            ("secondary", "secondary_kg", "secondary_wing_mass_kg", None),
            ("wing", "wing_kg", "actual_wing_kg", "daedalus_tornado_wing_kg"),
            ("E1 %", "E1_pct", "E1_pct", None), ("E2 kg/m^2", "E2_kg_m2", "E2_kg_m2", None)]
    print(f"  {'mass item':<16}{'jaxwing':>11}{'actual':>11}{'dAEDalus':>11}{'vs actual':>11}")
    for label, key, ka, kd in rows:
        a = ref.get(ka) if ka else None
        dd = ref.get(kd) if kd else None
        fmt = lambda v: f"{v:11.1f}" if isinstance(v, (int, float)) else f"{'-':>11}"  # noqa: E731
        dev = f"{100 * (masses[key] / a - 1):+10.1f}%" if isinstance(a, (int, float)) and a else f"{'':>11}"
        print(f"  {label:<16}{fmt(masses[key])}{fmt(a)}{fmt(dd)}{dev}")
    print("  (wingbox = skins + spars + ribs, the thesis's wingbox = wing - secondary; "
          "dAEDalus = the thesis's TORNADO column, with the roll case)")
    print(f"  critical case per node (skins), root to tip: {', '.join(md.critical_skin)}")
    mesh_summary = dict(d["mesh"], check=None)
    if args.no_mesh_check:
        print(f"  mesh: {d['mesh']['n_span']} elements per half wing, {d['mesh']['n_chord']} chordwise panels "
              "(no mesh check: --no-mesh-check)")
    else:
        from jaxwing.design.sizing import mesh_check

        tm = time.perf_counter()
        mc = mesh_check(ac, d["mesh"]["n_span"], masses["wingbox_kg"], include=[c.name for c in run],
                        n_chord=d["mesh"]["n_chord"], sizing=d["sizing"], refinement_passes=args.refinement_passes,
                        t_min=args.t_min, workers=args.workers)
        mesh_summary["check"] = dict(mc, seconds=time.perf_counter() - tm)
        print(f"  mesh: {d['mesh']['n_span']} elements per half wing, {d['mesh']['n_chord']} chordwise panels; "
              f"at {mc['coarse_n_span']} elements the wingbox is {mc['coarse_wingbox_kg']:.1f} kg "
              f"({100 * mc['relative_change']:+.2f} % to this mesh), estimated error of this mesh "
              f"{100 * abs(mc['estimated_relative_error']):.2f} % (order {mc['assumed_order']:g})")
    ts = time.perf_counter()
    from jaxwing.design.stability import design_stability

    stability = design_stability(ac, md, run, d["aero"], dm, d["full"],
                                 divergence=not args.no_stability, aileron=not args.no_stability)
    t_stability = time.perf_counter() - ts
    _print_stability(stability)
    t_design = time.perf_counter() - t0
    print(f"  timings: setup {d['t_setup']:.1f} s, sizing {md.seconds:.1f} s "
          f"(first case includes compilation: {md.case_results[0].seconds:.1f} s), stability "
          f"{t_stability:.1f} s, total {t_design:.1f} s")

    out = None
    if args.json:
        t = md.thicknesses
        out = {
            "aircraft": ac.name,
            "source": ac.source,
            "sizing": d["sizing"],
            "mesh": mesh_summary,
            "cases_run": [c.name for c in run],
            "cases_skipped": d["skipped"],
            "masses": masses,
            "reference": ref,
            "allowable_stress_pa": float(dm.material.allowable_stress()),
            "allowable_shear_pa": float(dm.material.allowable_shear_stress()),
            "nodes": {
                "eta": np.asarray(dm.node_eta).tolist(),
                "y_m": np.asarray(dm.axis.nodes[:, 1]).tolist(),
                "upper_skin_m": np.asarray(t.upper_skin).tolist(),
                "lower_skin_m": np.asarray(t.lower_skin).tolist(),
                "front_spar_m": np.asarray(t.front_spar).tolist(),
                "rear_spar_m": np.asarray(t.rear_spar).tolist(),
                "critical_case_skin": md.critical_skin,
                "critical_case_spar": md.critical_spar,
            },
            "elements": md.element_critical_cases(),
            "cases": {
                r.name: {
                    "load_factor": float(c.load_factor), "mach": float(c.mach), "eas_m_s": float(c.eas_m_s),
                    "altitude_m": float(c.altitude_m), "mass_kg": float(c.mass_kg),
                    "iterations": r.iterations, "converged": r.converged,
                    "masses": r.mass.as_dict(mtow, area),
                    "tip_deflection_m": r.tip_deflection_m,
                    "root_bending_moment_nm": r.root_bending_moment_nm,
                    "alpha_rad": r.alpha_rad, "seconds": r.seconds,
                    "upper_skin_m": np.asarray(r.thicknesses.upper_skin).tolist(),
                    "front_spar_m": np.asarray(r.thicknesses.front_spar).tolist(),
                } for c, r in zip(run, md.case_results)
            },
            "merged_analysis": {
                r.name: {"tip_deflection_m": r.tip_deflection_m, "root_bending_moment_nm": r.root_bending_moment_nm,
                         "alpha_rad": r.alpha_rad, **stability["divergence"][r.name]} for r in md.refined_results
            },
            "aileron": stability["aileron"],
            "refinement_passes": md.refinement_passes,
            "refinement_change": md.refinement_change,
            "refinement_converged": md.refinement_converged,
            "timings_s": {"setup": d["t_setup"], "sizing": md.seconds, "stability": t_stability, "total": t_design,
                          "first_case_incl_compile": md.case_results[0].seconds,
                          "per_case": {r.name: r.seconds for r in md.case_results}},
            "plots": [],
        }
    return _write_outputs(args, out, lambda where: _design_plots(ac, d, where))


# ----------------------------------------------------------------------------- analyse


def _parse_controls(ac, args) -> dict:
    out = {}
    if args.aileron_deg is not None:
        ail = [c.name for c in ac.controls if c.antisymmetric]
        if not ail:
            raise JaxwingInputError("--aileron-deg: the aircraft has no antisymmetric control (aileron)")
        out.update({n: args.aileron_deg for n in ail})
    for item in args.control or []:
        name, sep, val = item.partition("=")
        if not sep:
            raise JaxwingInputError(f"--control: expected NAME=DEG, got {item!r}")
        try:
            out[name.strip()] = float(val)
        except ValueError:
            raise JaxwingInputError(f"--control {name.strip()}: {val!r} is not a number (deg)") from None
    return out


def _analyse(args) -> int:
    import numpy as np

    from jaxwing.design.analysis import analyse, analysis_summary, flight_case, load_thicknesses
    from jaxwing.design.build import build_design_model
    from jaxwing.loads.atmosphere import ft_to_m

    t0 = time.perf_counter()
    ac = _load_aircraft(args)
    if args.altitude_ft is not None:
        if not math.isfinite(args.altitude_ft):
            raise JaxwingInputError("--altitude-ft: must be finite")
        h = float(ft_to_m(args.altitude_ft))
    else:
        h = args.altitude_m
    case = flight_case(ac, altitude_m=h, mach=args.mach, eas_m_s=args.speed_eas, mass_kg=args.weight_kg,
                       fuel_fraction=args.fuel, load_factor=args.load_factor, cl=args.cl,
                       control_deflections_deg=_parse_controls(ac, args))
    dm = build_design_model(ac, n_span=args.n_span)
    t_file = load_thicknesses(args.thicknesses, dm.n_nodes) if args.thicknesses else None  # fail before any solve
    print(f"jaxwing analyse: {ac.name} ({ac.source})")
    q = float(case.dynamic_pressure_pa)
    print(f"  flight state: M {float(case.mach):.3f}, EAS {float(case.eas_m_s):.1f} m/s, "
          f"TAS {float(case.tas_m_s):.1f} m/s, altitude {h:.0f} m ({h / 0.3048:.0f} ft), q {q:.0f} Pa")
    lvl = " (level flight at the given C_L)" if args.cl is not None and args.weight_kg is None else ""
    print(f"  mass {float(case.mass_kg):.0f} kg{lvl}, wing fuel {float(case.wing_fuel_mass_kg):.0f} kg, "
          f"load factor {float(case.load_factor):.3f}"
          + (f", target C_L {args.cl:g}" if args.cl is not None else ""))
    defl = np.degrees(np.asarray(case.control_deflections_rad))
    if np.any(defl != 0):
        print("  controls: " + ", ".join(f"{c.name} {d:+.1f} deg" + (" (right; left opposite)" if c.antisymmetric
                                                                         else "")
                                         for c, d in zip(ac.controls, defl) if d != 0))
    design = None
    if t_file is not None:
        t = t_file
        print(f"  wingbox: {dm.n_nodes} nodes from {args.thicknesses}")
    else:
        print("  wingbox: self-designed over the critical cases first")
        say = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))  # noqa: E731
        design = _run_design(ac, args, say)
        t = design["md"].thicknesses
        print(f"  self-design: wingbox {float(design['md'].mass.wingbox_kg):.0f} kg in "
              f"{design['t_total']:.1f} s")
    full = None
    if not case.symmetric:
        full = design["full"] if design is not None and design["full"] is not None else \
            build_design_model(ac, full_span=True, n_span=args.n_span)
    ta = time.perf_counter()
    res = analyse(dm, t, case, full_model=full, divergence=not args.no_divergence)
    t_an = time.perf_counter() - ta

    deg = math.degrees
    print()
    print(f"  trimmed alpha {deg(float(res.alpha_rad)):.3f} deg, C_L {float(res.CL):.4f}, "
          f"lift {float(res.lift_n) / 1e3:.1f} kN")
    tw = np.degrees(np.asarray(res.twist_flight_rad)), np.degrees(np.asarray(res.twist_jig_rad))
    print(f"  tip deflection {res.tip_deflection_m:.3f} m (z, flight - jig); tip twist {deg(res.tip_twist_rad):+.3f} "
          f"deg elastic (jig {tw[1][-1]:+.3f}, flight {tw[0][-1]:+.3f} deg, nose up positive)")
    u = np.asarray(res.utilisation)
    e, w = np.unravel_index(np.argmax(u), u.shape)
    walls = ("upper skin", "lower skin", "front spar", "rear spar")
    print(f"  root bending moment {float(res.root_bending_moment_nm) / 1e6:.3f} MN m; largest stress utilisation "
          f"{u.max():.3f} ({walls[w]}, element {e}; sigma/sigma_alw or tau/tau_alw)")
    q_dive = float(ac.speeds.design_speeds().design_dynamic_pressure)
    print("  " + _divergence_text(float(res.divergence_q_pa), q, "at the flight shape", q_dive,
                                  nan_reason="not computed (--no-divergence)"))
    print()
    print(f"  {'eta':>6}{'z jig m':>10}{'z flight m':>12}{'dz m':>9}{'twist jig':>11}{'twist flt':>11}"
          f"{'lift kN/m':>11}{'M2 kN m':>10}{'util':>7}")
    eta_n = np.asarray(res.node_eta)
    jig, fl = np.asarray(res.nodes_jig_m), np.asarray(res.nodes_flight_m)
    st_eta = np.asarray(res.station_eta)
    order = np.argsort(st_eta)
    s_eta = np.asarray(res.strip_eta)
    so = np.argsort(s_eta)
    lift = np.asarray(res.lift_per_span_n_m)
    m2 = np.max(np.abs(np.asarray(res.forces.M2)), axis=1)
    ne_model = len(m2)
    for i in np.nonzero(eta_n >= -1e-12)[0]:
        x = eta_n[i]
        el = min(i, ne_model - 1)  # the element outboard of node i (the last node: its own)
        print(f"  {x:6.3f}{jig[i, 2]:10.3f}{fl[i, 2]:12.3f}{fl[i, 2] - jig[i, 2]:9.3f}"
              f"{np.interp(x, st_eta[order], tw[1][order]):11.3f}{np.interp(x, st_eta[order], tw[0][order]):11.3f}"
              f"{np.interp(x, s_eta[so], lift[so]) / 1e3:11.2f}{m2[el] / 1e3:10.1f}{u[el].max():7.3f}")
    print("  (twist in deg; lift, M2 and utilisation interpolated / of the element outboard of the node)")
    print(f"  timings: analysis {t_an:.1f} s (includes compilation when not designed first), "
          f"total {time.perf_counter() - t0:.1f} s")

    def plot_steps(out):
        from jaxwing import plots

        model = dm if case.symmetric else full
        steps = [
            ("planform.png", lambda: plots.plot_planform(model, out / "planform.png",
                                                         f"{ac.name}: structural and aerodynamic mesh")),
            ("lift_distribution.png", lambda: plots.plot_lift_distribution(
                [res], out / "lift_distribution.png", f"{ac.name}: spanwise lift")),
            ("deflected_shape.png", lambda: plots.plot_deflected_shape(
                [res], out / "deflected_shape.png", f"{ac.name}: jig and flight shape, M {float(case.mach):.2f}, "
                                                     f"n {float(case.load_factor):.2f}, {h:.0f} m")),
        ]
        if design is not None:
            steps.append(("thicknesses.png", lambda: plots.plot_thicknesses(
                dm, design["md"], out / "thicknesses.png", f"{ac.name}: self-designed wall thicknesses")))
        # gust lines need the lift slope: the design computed it, else they are left out
        steps.append(("vn_diagram.png", lambda: plots.plot_vn(ac, out / "vn_diagram.png", cases=[case],
                                                              lift_slope_per_rad=design["slope"] if design else None)))
        return steps

    out = None
    if args.json:
        out = {"aircraft": ac.name, "source": ac.source,
               "wingbox": args.thicknesses or "self-designed",
               **analysis_summary(res),
               "timings_s": {"analysis": t_an, "total": time.perf_counter() - t0},
               "plots": []}
    return _write_outputs(args, out, plot_steps)


# -------------------------------------------------------------------------------- main


def _int_at_least(lo: int):
    """argparse type: an integer >= lo (checked before any model is built)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"must be at least {lo}, got {n}")
        return n

    return parse


_positive_int, _non_negative_int = _int_at_least(1), _int_at_least(0)


def _positive_length(text: str) -> float:
    """argparse type: a finite length > 0, m."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (m), got {text!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a positive length in m, got {text}")
    return x


#: `jaxwing.design.sizing.DEFAULT_N_SPAN` (kept here so that `--help` imports no JAX;
#: tests/test_cli.py checks that the two agree).
DEFAULT_N_SPAN = 32
#: `jaxwing.design.sizing.SIZING_MODES`, likewise.
SIZING_MODES = ("rational", "seed")
#: `jaxwing.design.sizing.REFINEMENT_PASSES`, likewise.
REFINEMENT_PASSES = 10


def _design_options(p) -> None:
    p.add_argument("aircraft", nargs="?", default="a320_200",
                   help="built-in aircraft name or path to a TOML definition (default a320_200)")
    p.add_argument("--cases", metavar="NAMES", help="comma-separated critical case names to design for "
                   "(default: the file's [critical_cases] include)")
    p.add_argument("--n-span", type=_positive_int, default=DEFAULT_N_SPAN, metavar="N",
                   help=f"beam elements per half wing; the VLM strips follow (default {DEFAULT_N_SPAN}, a mesh "
                        "on which the wingbox mass is converged to 1 %%)")
    p.add_argument("--sizing", choices=SIZING_MODES, default="rational",
                   help="rational (default): the file's gust model and the CS 25.349(a) roll cases; seed: the "
                        "thesis's sharp-edged gusts and roll reacted at the wing root")
    p.add_argument("--refinement-passes", type=_non_negative_int, default=REFINEMENT_PASSES,
                   help=f"max refinement passes (default {REFINEMENT_PASSES})")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="threads the load cases run on (default 2, or 1 on a one-core machine)")
    p.add_argument("--symmetric-only", action="store_true",
                   help="skip the roll cases (they need a second, full-span model and its compilation)")
    p.add_argument("--t-min", type=_positive_length, default=0.5e-3,
                   help="minimum gauge, m (default 0.5e-3, the seed's)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON to FILE")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots to directory DIR")
    p.add_argument("--quiet", action="store_true", help="no progress line per design case")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jaxwing", description="jaxwing: static aeroelastic wingbox design")
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("design", help="design the wingbox of an aircraft (default: A320-200)")
    _design_options(d)
    d.add_argument("--no-stability", action="store_true",
                   help="skip the divergence and aileron eigenproblems of the merged design (their compilation)")
    d.add_argument("--no-mesh-check", action="store_true",
                   help="skip the discretisation check (the same design on half the spanwise elements)")
    a = sub.add_parser("analyse", help="analyse one steady flight state on a given or self-designed wingbox")
    _design_options(a)
    speed = a.add_mutually_exclusive_group(required=True)
    speed.add_argument("--mach", type=float, help="Mach number")
    speed.add_argument("--speed-eas", type=float, metavar="V", help="equivalent airspeed, m/s")
    alt = a.add_mutually_exclusive_group(required=True)
    alt.add_argument("--altitude-m", type=float, metavar="H", help="ISA altitude, m")
    alt.add_argument("--altitude-ft", type=float, metavar="H", help="ISA altitude, ft")
    lift = a.add_mutually_exclusive_group(required=True)
    lift.add_argument("--load-factor", type=float, metavar="N", help="load factor n = L / (m g)")
    lift.add_argument("--cl", type=float, help="lift coefficient to trim to (on the file's reference area)")
    a.add_argument("--weight-kg", type=float, metavar="W",
                   help="aircraft mass, kg (default MTOW; with --cl: level flight at that C_L)")
    a.add_argument("--fuel", type=float, metavar="FRACTION",
                   help="wing fuel as a fraction of the wing tank capacity (default min(capacity, mass - MZFW))")
    a.add_argument("--aileron-deg", type=float, metavar="D",
                   help="aileron deflection, deg, right side trailing edge down (the left opposite; full-span model)")
    a.add_argument("--control", action="append", metavar="NAME=DEG", help="deflect control NAME by DEG (repeatable)")
    a.add_argument("--thicknesses", metavar="FILE.json",
                   help="nodal wall thicknesses, m (keys upper_skin_m, lower_skin_m, front_spar_m, rear_spar_m, "
                        "root to tip; a `jaxwing design --json` file works); default: self-design first")
    a.add_argument("--no-divergence", action="store_true", help="skip the divergence eigenproblem")
    return parser


def main(argv=None) -> int:
    """The `jaxwing` command. Exit status 0; 2 for a user error (`jaxwing: error: ...`,
    one line, no traceback: bad options, files, output destinations, definitions,
    untrimmable cases, and any OSError on a path, with the path and the reason); 1
    when the results are complete and written but a plot failed; 130 on Ctrl-C."""
    try:
        args = build_parser().parse_args(argv)
        check_destinations(args)  # before any model is built or compiled
        _enable_compilation_cache()
        if args.command == "design":
            return _design(args)
        if args.command == "analyse":
            return _analyse(args)
    except (JaxwingInputError, _UsageError) as e:
        print(f"jaxwing: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a path the options or the file name, unreadable or unwritable
        where = f"{e.filename}: " if e.filename else ""
        print(f"jaxwing: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jaxwing: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
