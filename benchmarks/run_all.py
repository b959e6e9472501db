"""The one benchmark entry point: runs every benchmark module and prints one summary.

    python benchmarks/run_all.py [--quick] [--json FILE] [--only NAME ...] [--skip NAME ...]

Each module `benchmarks/bench_<name>.py` exposes `run(quick: bool) -> list[Timing]`
(rows as in `benchmarks/timing.py`); it is imported and called in this process, so
JAX is imported once. A module that is missing, or has no `run`, or needs an optional
package that is absent (`openaerostruct`), is skipped with a line saying so; a module
that raises is reported as FAILED with its error, the others still run, and the exit
status is then 1.

The summary has, per row: the group, the case, the problem size, the compile time
(first call minus the median run), and median, min and max over the repetitions after
warm-up, with the notes (gradient/forward ratios, iterations, speed-ups). `--json`
writes the same rows with the machine description (`timing.machine()`).

Budget: the whole run must finish within 10 minutes on the two-core CI machine;
`--quick` (fewer sizes and repetitions) is what CI runs. Compile times dominate there.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parent))

import jaxwing  # noqa: E402,F401  (float64)
from timing import as_timing, dump_json, machine  # noqa: E402

#: (module, what it times), in the order of the data flow.
BENCHMARKS = (
    ("bench_structures", "beam solves (linear, nonlinear, gradient)"),
    ("bench_aerodynamics", "vortex lattice solve and gradient"),
    ("bench_lifting_line", "nonlinear lifting line"),
    ("bench_aeroelastic", "trimmed static aeroelastic solve (engineer A)"),
    ("bench_batched_cases", "batched (vmapped) trimmed load cases vs a Python loop"),
    ("bench_design", "one full critical design of the A320 (engineer B)"),
    ("bench_optimisation", "value + gradient of the optimisation objective (engineer D)"),
    ("bench_scaling", "growth with beam elements and panels"),
    ("bench_openaerostruct", "side by side with OpenAeroStruct (optional extra)"),
)


def _fmt_notes(notes: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in notes.items())


def print_summary(rows, status: dict) -> None:
    print("\n" + "=" * 120)
    m = machine()
    print(f"jaxwing benchmark summary: {m['platform']}, {m['cpu_count']} CPUs, backend {m['backend']} "
          f"{m['devices']}, jax {m['jax']}, x64 {m['x64']}")
    print(f"{'group':<13s} {'case':<50s} {'size':<22s} {'compile s':>9s} {'median ms':>10s} "
          f"{'min ms':>9s} {'max ms':>9s} {'reps':>4s}  notes")
    for t in rows:
        print(f"{t.group[:13]:<13s} {t.name[:50]:<50s} {t.size[:22]:<22s} {t.compile_s:9.2f} "
              f"{t.median_s * 1e3:10.2f} {t.min_s * 1e3:9.2f} {t.max_s * 1e3:9.2f} {t.repeats:4d}  "
              f"{_fmt_notes(t.notes)}")
    print("-" * 120)
    for name, s in status.items():
        print(f"{name:<22s} {s}")


def run_all(quick: bool, only=(), skip=()) -> tuple[list, dict]:
    rows, status = [], {}
    for name, what in BENCHMARKS:
        short = name.removeprefix("bench_")
        if (only and short not in only and name not in only) or short in skip or name in skip:
            continue
        print(f"\n### {name}: {what}", flush=True)
        if not (HERE / f"{name}.py").exists():
            status[name] = f"skipped: benchmarks/{name}.py does not exist (yet)"
            print(status[name])
            continue
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(name)
            if not hasattr(mod, "run"):
                status[name] = f"skipped: benchmarks/{name}.py has no run(quick) -> list[Timing]"
                print(status[name])
                continue
            out = mod.run(quick=quick)
        except ModuleNotFoundError as e:  # an optional extra (openaerostruct) is absent
            if e.name and e.name.split(".")[0] in ("openaerostruct", "openmdao"):
                status[name] = f"skipped: optional package {e.name!r} is not installed (pip install openaerostruct)"
                print(status[name])
                continue
            raise
        except Exception as e:  # noqa: BLE001  (report and go on with the others)
            traceback.print_exc()
            status[name] = f"FAILED after {time.perf_counter() - t0:.1f} s: {type(e).__name__}: {e}"[:300]
            continue
        got = [as_timing(r) for r in (out or [])]
        for r in got:
            r.group = r.group or short
        rows += got
        status[name] = f"ok, {len(got)} rows, {time.perf_counter() - t0:.1f} s wall"
    return rows, status


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer sizes and repetitions (what CI runs)")
    p.add_argument("--json", metavar="FILE", help="write the summary rows as JSON")
    p.add_argument("--only", nargs="+", default=(), help="run only these (e.g. structures design)")
    p.add_argument("--skip", nargs="+", default=(), help="skip these")
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    rows, status = run_all(a.quick, a.only, a.skip)
    wall = time.perf_counter() - t0
    status["total"] = f"{wall:.1f} s wall ({'quick' if a.quick else 'full'})"
    print_summary(rows, status)
    if a.json:
        dump_json(a.json, rows, {"status": status, "quick": a.quick, "wall_s": wall})
        print(f"written {a.json}")
    return 1 if any(s.startswith("FAILED") for s in status.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
