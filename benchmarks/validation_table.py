"""Validation report: the wingbox masses against the actual ones and the seed's Tables
7, 3 and 4-6, in both sizing modes, and the convergence of the mass with the mesh.

    python benchmarks/validation_table.py [--n-span N] [--sizing rational|seed|both]
        [--convergence [N ...]] [--aircraft NAMES] [--no-sensitivities] [--json FILE]
        [--markdown FILE]

Table 7 (seed 4.2.2): wingbox and wing masses of the Do-728, A320-200, B747-100 and
Global Express: actual (Ajaj et al. 2011, as the thesis quotes them), dAEDalus (the
thesis's TORNADO column), jaxwing in each sizing mode (`jaxwing.design.sizing
.SIZING_MODES`), deviations in %. Table 3 (seed 4.2.1): the A320's wingbox per design
case (2.5 g pull-up, maximum aileron roll, gusts; the thesis's "gust" row is the gust
cases merged; the roll row is the roll cases merged) and combined. Tables 4-6 (seed
4.2.1, in seed mode): the A320 combined wingbox under finite steps of the seed's
parameters, as the seed did them:
    Table 4  tensile yield strength 230, 240, 250, 260 MPa (FoS 1.5 kept);
    Table 5  secondary wing mass 20, 30, 40 % of the actual wing mass (8811 kg);
    Table 6  design dynamic pressure x 0.9, 1.0, 1.1 (v_C and v_D EAS scaled by its
             square root: the placard's design point, so every case moves).
(Exact derivatives of the same quantities are `jaxwing.optimisation`'s job.)

Convergence (`--convergence`, default meshes 8 16 32 64): every aircraft's wingbox on
each mesh (beam elements = VLM strips per half wing, 4 chordwise panels, point masses
padded to 4 items so that equal meshes share their compilations), the relative change
from the previous mesh and the observed order p = log2(|M_h - M_2h| / |M_h/2 - M_h|)
of the last three.

Every aircraft runs the critical cases of its definition file on `--n-span` elements
(default `DEFAULT_N_SPAN`, the converged mesh).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings

import numpy as np

from jaxwing.aircraft import load_aircraft
from jaxwing.design.mass import wing_mass
from jaxwing.design.sizing import DEFAULT_N_SPAN, SIZING_MODES, design_aircraft, merge
from jaxwing.loads import speeds as sp
from jaxwing.structures.material import Material

FLEET = ("do728", "a320_200", "b747_100", "global_express")
ALL = FLEET + ("box_wing", "c_wing")
#: seed Table 3, TORNADO column, kg
TABLE3 = {"pullup": 4844.4, "roll": 4887.4, "gust": 5079.4, "combined": 5687.8}
#: seed Tables 4-6, TORNADO rows, A320 combined wingbox, kg
TABLE4 = {230e6: 6149.8, 240e6: 5909.8, 250e6: 5687.8, 260e6: 5482.0}
TABLE5 = {0.2: 5770.2, 0.3: 5687.8, 0.4: 5606.2}
TABLE6 = {0.9: 5557.8, 1.0: 5687.8, 1.1: 5838.0}


def _mesh(n_span):
    """One mesh for every aircraft (4 chordwise panels, point masses padded to 4): equal
    shapes, so they share the compilations."""
    return dict(n_span=n_span, n_chord=4, n_point_masses=4)


def _pct(a, b):
    return None if not b or a is None else 100.0 * (a / b - 1.0)


def _fmt(v, w=10, p=1):
    return f"{'-':>{w}}" if v is None else f"{v:{w}.{p}f}"


def design_row(name, n_span, sizing, log=print):
    ac = load_aircraft(name)
    t0 = time.perf_counter()
    r = design_aircraft(ac, **_mesh(n_span), sizing=sizing)
    m = r.design.mass.as_dict(ac.masses.mtow_kg, ac.aero_reference.area_m2)
    ref = ac.reference
    row = {
        "aircraft": name, "sizing": sizing, "n_span": n_span,
        "actual_wingbox_kg": ref.get("actual_wingbox_kg"), "daedalus_wingbox_kg": ref.get("daedalus_tornado_wingbox_kg"),
        "jaxwing_wingbox_kg": m["wingbox_kg"], "actual_wing_kg": ref.get("actual_wing_kg"),
        "daedalus_wing_kg": ref.get("daedalus_tornado_wing_kg", ref.get("daedalus_wing_kg")),
        "jaxwing_wing_kg": m["wing_kg"], "jaxwing_masses": m,
        "E1_pct": m.get("E1_pct"), "thesis_E1_pct": ref.get("E1_pct"),
        "max_skin_mm": 1e3 * float(np.max(np.asarray(r.design.thicknesses.upper_skin))),
        "thesis_max_skin_mm": ref.get("max_skin_mm", ref.get("max_skin_tornado_mm")),
        "cases": [c.name for c in r.cases], "seconds": time.perf_counter() - t0,
        "critical_skin": r.design.critical_skin, "critical_spar": r.design.critical_spar,
        "case_wingbox_kg": {c.name: float(c.mass.wingbox_kg) for c in r.design.case_results}, "_design": r,
    }
    row["deviation_pct"] = _pct(row["jaxwing_wingbox_kg"], row["actual_wingbox_kg"])
    row["deviation_vs_daedalus_pct"] = _pct(row["jaxwing_wingbox_kg"], row["daedalus_wingbox_kg"])
    row["wing_deviation_pct"] = _pct(row["jaxwing_wing_kg"], row["actual_wing_kg"])
    log(f"  {name} ({sizing}, {n_span} el.): {row['jaxwing_wingbox_kg']:.1f} kg ({row['seconds']:.0f} s)")
    return row


def print_table7(rows, modes):
    print("\nTable 7: wingbox mass, kg (actual: Ajaj et al. 2011 via the thesis; dAEDalus: its TORNADO column)")
    head = f"  {'aircraft':<16}{'actual':>9}{'dAEDalus':>10}{'vs act %':>9}"
    for mo in modes:
        head += f"  |{mo:>10}{'vs act %':>9}{'vs dAED %':>10}"
    print(head)
    for name in next(iter(rows.values())):
        r0 = rows[modes[0]][name]
        line = (f"  {name:<16}{_fmt(r0['actual_wingbox_kg'], 9)}{_fmt(r0['daedalus_wingbox_kg'])}"
                f"{_fmt(_pct(r0['daedalus_wingbox_kg'], r0['actual_wingbox_kg']), 9, 1)}")
        for mo in modes:
            r = rows[mo][name]
            line += (f"  |{_fmt(r['jaxwing_wingbox_kg'])}{_fmt(r['deviation_pct'], 9, 1)}"
                     f"{_fmt(r['deviation_vs_daedalus_pct'], 10, 1)}")
        print(line)


def print_cases(rows):
    """Each case's own self-design (the wingbox it alone would need) and the case that
    sizes each node's skins of the merged design, root to tip (seed Fig. 30)."""
    for mode, by_name in rows.items():
        print(f"\nPer case ({mode}): wingbox each case alone needs, kg; critical case per node (skins), root -> tip")
        for name, r in by_name.items():
            per = "  ".join(f"{k} {v:.0f}" for k, v in r["case_wingbox_kg"].items())
            print(f"  {name:<16}{per}")
            print(f"  {'':<16}skins: {' '.join(r['critical_skin'])}")


def table3(design):
    """Per-case wingbox masses of the A320 (`AircraftDesign`): each case alone, the
    gust cases merged, the roll cases merged, and the combined design."""
    md, dm = design.design, design.half
    out = {r.name: float(r.mass.wingbox_kg) for r in md.case_results}
    for key, prefix in (("gust", "gust"), ("roll", "roll")):
        group = [r for r in md.case_results if r.name.startswith(prefix)]
        if group:
            t, _, _ = merge([r.thicknesses for r in group], [r.name for r in group])
            out[key] = float(wing_mass(dm, t).wingbox_kg)
    out["combined"] = float(md.mass.wingbox_kg)
    return out


def print_table3(t3s):
    print("\nTable 3: A320-200 wingbox per design case, kg (thesis TORNADO)")
    modes = list(t3s)
    print(f"  {'case':<14}{'dAEDalus':>10}" + "".join(f"  |{m:>10}{'dev %':>8}" for m in modes))
    for key, label in (("pullup", "2.5g"), ("roll", "max aileron"), ("gust", "gust"), ("combined", "combined")):
        line = f"  {label:<14}{_fmt(TABLE3[key])}"
        for m in modes:
            j = t3s[m].get(key)
            line += f"  |{_fmt(j)}{_fmt(None if j is None else _pct(j, TABLE3[key]), 8, 1)}"
        print(line)


def convergence(names, meshes, sizing, log=print, failures=None):
    """{aircraft: {n_span: wingbox kg, or None where that design failed}}; the failures'
    messages go to `failures` (keyed (aircraft, n_span)) and to the log."""
    out = {}
    failures = {} if failures is None else failures
    for name in names:
        ac = load_aircraft(name)
        out[name] = {}
        for n in meshes:
            t0 = time.perf_counter()
            try:
                m = float(design_aircraft(ac, **_mesh(n), sizing=sizing).design.mass.wingbox_kg)
            except Exception as e:  # noqa: BLE001  (one mesh that fails is reported, the table goes on)
                out[name][n] = None
                failures[(name, n)] = f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"
                log(f"  convergence {name} ({sizing}) {n} el.: FAILED {failures[(name, n)]}")
                continue
            out[name][n] = m
            log(f"  convergence {name} ({sizing}) {n} el.: {m:.1f} kg ({time.perf_counter() - t0:.0f} s)")
    return out


def observed_order(masses: dict):
    ns = sorted(masses)
    if len(ns) < 3 or any(masses[n] is None for n in ns[-3:]):
        return None
    a, b, c = (masses[n] for n in ns[-3:])
    if b == c or a == b:
        return None
    return math.log2(abs(a - b) / abs(b - c))


def convergence_lines(conv, sizing) -> list[str]:
    meshes = sorted(next(iter(conv.values())))
    lines = [f"| aircraft ({sizing}) | " + " | ".join(f"{n} el. kg" for n in meshes) + " | "
             + " | ".join(f"{a} -> {b}" for a, b in zip(meshes, meshes[1:])) + " | observed order |",
             "|---" * (2 * len(meshes) + 1) + "|"]
    for name, m in conv.items():
        ch = ["-" if None in (m[a], m[b]) else f"{_pct(m[b], m[a]):+.2f} %" for a, b in zip(meshes, meshes[1:])]
        p = observed_order(m)
        lines.append(f"| {name} | " + " | ".join("failed" if m[n] is None else f"{m[n]:.0f}" for n in meshes)
                     + " | " + " | ".join(ch)
                     + f" | {'-' if p is None else f'{p:.2f}'} |")
    return lines


def sensitivities(n_span, log=print):
    ac = load_aircraft("a320_200")
    m = ac.material
    wing_actual = ac.reference["actual_wing_kg"]
    out = {"table4_yield": {}, "table5_secondary": {}, "table6_q_design": {}}

    def run(**kw):
        return float(design_aircraft(ac, **_mesh(n_span), sizing="seed", **kw).design.mass.wingbox_kg)

    for s in TABLE4:
        mat = Material(m.youngs_modulus_pa, m.shear_modulus_pa, m.density_kg_m3, s, m.factor_of_safety,
                       m.allowable_shear_pa / m.allowable_stress_pa)
        out["table4_yield"][s / 1e6] = run(material=mat)
        log(f"  yield {s / 1e6:.0f} MPa: {out['table4_yield'][s / 1e6]:.1f} kg")
    for f in TABLE5:
        out["table5_secondary"][f] = run(secondary_mass_kg=f * wing_actual)
        log(f"  secondary {f:.0%}: {out['table5_secondary'][f]:.1f} kg")
    ds = ac.speeds.design_speeds()
    for k in TABLE6:
        s = float(np.sqrt(k))
        d = sp.design_speeds_from_eas(ds.v_c_eas * s, ds.mach_c, ds.v_d_eas * s, ds.mach_d)
        out["table6_q_design"][k] = run(design_speeds=d)
        log(f"  q_design x {k}: {out['table6_q_design'][k]:.1f} kg")
    return out


def print_sensitivities(s):
    for title, key, ref, unit in (("Table 4: tensile yield strength", "table4_yield", {k / 1e6: v for k, v in TABLE4.items()}, "MPa"),
                                  ("Table 5: secondary wing mass, fraction of the actual wing", "table5_secondary", TABLE5, ""),
                                  ("Table 6: design dynamic pressure factor", "table6_q_design", TABLE6, "")):
        print(f"\n{title} (A320 wingbox in seed mode, kg; relative differences to the next row as the seed prints them)")
        print(f"  {unit or 'value':<10}{'dAEDalus':>10}{'rel %':>8}{'jaxwing':>10}{'rel %':>8}")
        keys = sorted(ref)
        for i, k in enumerate(keys):
            nxt = keys[i + 1] if i + 1 < len(keys) else None
            rd = _pct(ref[k], ref[nxt]) if nxt is not None else None
            rj = _pct(s[key][k], s[key][nxt]) if nxt is not None else None
            print(f"  {k:<10g}{_fmt(ref[k])}{_fmt(rd, 8, 2)}{_fmt(s[key][k])}{_fmt(rj, 8, 2)}")
        lo, hi = s[key][keys[0]], s[key][keys[-1]]
        print(f"  over the range: dAEDalus {100 * (ref[keys[-1]] / ref[keys[0]] - 1):+.2f} %, "
              f"jaxwing {100 * (hi / lo - 1):+.2f} %  ({keys[0]} -> {keys[-1]})")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n-span", type=int, default=DEFAULT_N_SPAN,
                   help=f"beam elements per half wing (default {DEFAULT_N_SPAN})")
    p.add_argument("--sizing", choices=SIZING_MODES + ("both",), default="both")
    p.add_argument("--aircraft", default=",".join(FLEET), help="comma-separated names for Table 7")
    p.add_argument("--convergence", type=int, nargs="*", metavar="N",
                   help="also the convergence table on these meshes (default 8 16 32 64) for all six aircraft")
    p.add_argument("--no-sensitivities", action="store_true", help="no Tables 4-6")
    p.add_argument("--json", metavar="FILE", help="write all numbers as JSON")
    p.add_argument("--markdown", metavar="FILE", help="write the tables as Markdown (docs/validation.md's source)")
    a = p.parse_args(argv)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    modes = list(SIZING_MODES) if a.sizing == "both" else [a.sizing]
    names = [n.strip() for n in a.aircraft.split(",") if n.strip()]
    rows = {mo: {n: design_row(n, a.n_span, mo, log) for n in names} for mo in modes}
    t3 = {mo: table3(rows[mo]["a320_200"]["_design"]) for mo in modes if "a320_200" in rows[mo]}
    conv = {}
    if a.convergence is not None:
        meshes = a.convergence or [8, 16, 32, 64]
        conv_failures = {mo: {} for mo in modes}
        conv = {mo: convergence(ALL, meshes, mo, log, conv_failures[mo]) for mo in modes}
    sens = None if a.no_sensitivities or "seed" not in modes else sensitivities(a.n_span, log)
    print_table7(rows, modes)
    print_cases(rows)
    if t3:
        print_table3(t3)
    md = []
    for mo, c in conv.items():
        lines = convergence_lines(c, mo)
        print(f"\nConvergence with the mesh ({mo}), wingbox kg:")
        print("\n".join(lines))
        md += lines + [""]
        for (name, n), why in conv_failures[mo].items():
            print(f"  {name} at {n} el. failed: {why}")
            md.append(f"- {name} at {n} elements failed: {why}")
        md.append("")
    if sens:
        print_sensitivities(sens)
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    if a.markdown:
        with open(a.markdown, "w") as fh:
            fh.write("\n".join(md))
        print(f"wrote {a.markdown}")
    if a.json:
        strip = lambda r: {k: v for k, v in r.items() if k != "_design"}  # noqa: E731
        out = {"n_span": a.n_span, "table7": {mo: {n: strip(r) for n, r in by.items()} for mo, by in rows.items()},
               "table3_a320": {"daedalus_tornado": TABLE3, "jaxwing": t3},
               "convergence": {mo: {n: {str(k): v for k, v in m.items()} for n, m in c.items()} for mo, c in conv.items()},
               "sensitivities_a320_seed_mode": None if sens is None else {
                   "daedalus_tornado": {"table4_yield": {k / 1e6: v for k, v in TABLE4.items()},
                                        "table5_secondary": TABLE5, "table6_q_design": TABLE6},
                   "jaxwing": sens}}
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2, default=float)
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
