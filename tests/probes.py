"""The probe table of issue 31, rerun: every example of its items 1-12 that the issue's
text lets one reconstruct, each in a process of its own (with a time limit), classified
as

    ok              a valid input that works as it should (items 6, 7, 11, 12: they
                    used to fail)
    clear error     refused with jaxwing's message naming the input and the reason
                    (the CLI: `jaxwing: error: ...`, status 2, no traceback, no model
                    built first where the probe is about the order)
    status          a reported status or warning (not converged, beyond validity)
    misleading      refused, but the text does not lead with jaxwing's message
    silent nonsense a number or a normal-looking report for an input that has none
    crash           a traceback
    hang            no answer within the probe's time limit
    lost result     the work was done and its output is not there
    differs by machine  the same input takes another numerical path elsewhere
    not rerun       what the probe needs is not on this machine

Not collected by pytest (no test_ prefix). Usage, from the repository root:

    python tests/probes.py            # every probe, then the counts per category
    python tests/probes.py --quick    # without the three probes that run a design or
                                      # the OpenAeroStruct benchmark (minutes each)
    python tests/probes.py --one NAME # one probe, its JSON line
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
#: probes that run a whole design or a benchmark (left out by --quick)
SLOW = {"plot_failure_keeps_json", "program_cache_serves_second_run", "oas_num_y_121"}
PROBES = {}


def probe(item: str, seconds: int = 300):
    def deco(fn):
        PROBES[fn.__name__] = (item, seconds, fn)
        return fn
    return deco


# ----------------------------------------------------------------------- helpers

def _jaxwing():
    sys.path[:0] = [str(ROOT), str(TESTS)]
    import jaxwing  # noqa: F401  (float64)


def _refused(f, *, leading=True):
    """Run f: a number back is silent nonsense; JaxwingInputError a clear error; an
    error holding jaxwing's message a clear error (under the user's own jit, where it
    sits inside XLA's text) or misleading (`leading`: a public entry point, where it
    should lead); anything else a crash."""
    import jax

    from jaxwing._checks import JaxwingInputError, equinox_message

    try:
        out = jax.block_until_ready(f())
    except JaxwingInputError as e:
        return "clear error", str(e)
    except Exception as e:  # noqa: BLE001
        msg = equinox_message(e)
        if msg is None:
            return "crash", f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"
        if leading and not str(e).startswith(msg):
            return "misleading", f"{type(e).__name__} whose text starts {str(e)[:60]!r}; jaxwing's message: {msg}"
        return "clear error", msg + ("" if leading else " (inside XLA's error text: the user's own jit)")
    return "silent nonsense", f"returned {out}"


def _cli(*argv, timeout=120, env=None, cwd=None):
    """`jaxwing` in a subprocess: (category, message, seconds, completed process)."""
    e = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), **(env or {}))
    t = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "jaxwing.cli", *argv], env=e, cwd=cwd, capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "hang", f"no answer in {timeout} s", timeout, None
    dt = time.perf_counter() - t
    err = p.stderr.strip()
    if "Traceback" in p.stderr:
        return "crash", err.splitlines()[-1][:300], dt, p
    if p.returncode == 2 and err.startswith("jaxwing: error:"):
        return "clear error", err.splitlines()[-1], dt, p
    if p.returncode == 0:
        return "silent nonsense", "accepted (status 0)", dt, p
    return "crash", f"status {p.returncode}: {err[-300:]}", dt, p


def _small_wing(tmp, **edits):
    """The test wing of tests/test_analysis.py (15 m half span, pull-up only) as a file."""
    _jaxwing()
    from test_analysis import WING_TOML

    text = WING_TOML
    for a, b in edits.items():
        text = text.replace(a, b)
    p = Path(tmp) / "wing.toml"
    p.write_text(text)
    return p


def _a320_dict():
    _jaxwing()
    from importlib import resources

    from jaxwing.aircraft import tomllib

    return tomllib.loads((resources.files("jaxwing.data") / "aircraft" / "a320_200.toml").read_text())


def _parse(d):
    from jaxwing.aircraft import parse_aircraft

    return _refused(lambda: parse_aircraft(d, "a320_200.toml").masses.mtow_kg)


def _rect_cl(nc=1, **flight):
    """CL of the VLM (JAX kernels) on an 8 m x 1 m half wing, as a function of the
    `flight_state` keyword named by the single key of `flight` whose value is None."""
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.aerodynamics.interface import Reference, flight_state
    from jaxwing.aerodynamics.vlm import VortexLattice
    from vlm_meshes import rectangle

    ref = Reference(jnp.asarray(8.0), jnp.asarray(1.0), jnp.asarray(8.0), jnp.zeros(3))
    mesh = rectangle(8.0, 1.0, nc, 4)
    (free,) = [k for k, v in flight.items() if v is None]

    def cl(x):
        kw = dict(flight, **{free: [x] if free == "control_deflections" else x})
        return VortexLattice(kernels="jax")(mesh, flight_state(50.0, 1.2, **kw), ref).CL
    return cl


# ------------------------------------------- item 1: checks dropped under transformations

def _cantilever_tip(GJ, solve="linear", F=1e3):
    import jax.numpy as jnp
    import numpy as np

    from jaxwing.structures.loads import point_load
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.solve import linear_solve, nonlinear_solve
    from jaxwing.structures.stiffness import SectionStiffness

    n = 4
    nodes = np.stack([np.linspace(0, 10.0, n + 1), np.zeros(n + 1), np.zeros(n + 1)], 1)
    sec = SectionStiffness.euler_bernoulli(jnp.full(n, 1e9), jnp.full(n, 1.0) * GJ, jnp.full(n, 2e5), jnp.full(n, 4e5))
    m = beam_model(nodes, sec)
    s = linear_solve if solve == "linear" else nonlinear_solve
    return s(m, point_load(m, n, force=(0.0, 0.0, F))).displacements[n, 2]


@probe("1")
def negative_gj_nonlinear_under_jit():
    """The issue's probe: GJ = -2e5 under jax.jit gave a tip deflection of 0.532 m."""
    import jax
    _jaxwing()
    return _refused(lambda: jax.jit(lambda g: _cantilever_tip(g, "nonlinear"))(-2e5), leading=False)


@probe("1")
def negative_gj_under_vmap():
    import jax
    import jax.numpy as jnp
    _jaxwing()
    return _refused(lambda: jax.vmap(_cantilever_tip)(jnp.array([2e5, -2e5])))


@probe("1")
def nan_point_load_under_jit():
    """structures/loads.py: the force check of `point_load`."""
    import jax
    _jaxwing()
    return _refused(lambda: jax.jit(lambda f: _cantilever_tip(2e5, F=f))(float("nan")), leading=False)


@probe("1")
def nan_nodal_loads_under_grad():
    """structures/solve.py: the solve's own check of loads built directly."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    _jaxwing()
    from jaxwing.structures.loads import Loads
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.solve import linear_solve
    from jaxwing.structures.stiffness import SectionStiffness

    nodes = np.stack([np.linspace(0, 10.0, 5), np.zeros(5), np.zeros(5)], 1)
    m = beam_model(nodes, SectionStiffness.euler_bernoulli(*(jnp.full(4, v) for v in (1e9, 2e5, 2e5, 4e5))))

    def tip(F):
        return linear_solve(m, Loads(jnp.zeros((5, 6)).at[4, 2].set(F), jnp.zeros((5, 6)),
                                     jnp.zeros((4, 3)))).displacements[4, 2]
    return _refused(lambda: jax.grad(tip)(float("nan")))


def _altered_coupled(where, value, jit=False):
    """The coupled solve of the small wing whose model had `where` (the section's GJ, the
    reference area) replaced after it was built (eqx.tree_at), as an optimiser does;
    traced under jax.jit with `jit`."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.aerodynamics.vlm import VortexLattice
    from jaxwing.coupling.equilibrium import solve_aeroelastic
    from jaxwing.structures.loads import Loads

    m, fl = _ll_model()
    get = {"GJ": lambda x: x.structure.section.GJ, "reference.area": lambda x: x.reference.area}[where]

    def tip(v):
        mm = eqx.tree_at(get, m, jnp.zeros_like(get(m)) + v)
        return solve_aeroelastic(mm, VortexLattice(kernels="jax"), fl, Loads.zeros(m.structure),
                                 lift_target=9000.0).q[-1, 2]
    return _refused(lambda: jax.jit(tip)(value) if jit else tip(value), leading=not jit)


@probe("1")
def coupled_solve_structure_replaced_negative_gj():
    """The coupled solve did not check the structure again (the beam solves do): GJ
    replaced by -2e5 after beam_model gave a tip deflection."""
    return _altered_coupled("GJ", -2e5)


@probe("1")
def coupled_solve_structure_replaced_negative_gj_under_jit():
    return _altered_coupled("GJ", -2e5, jit=True)


@probe("1")
def coupled_solve_reference_area_nan():
    """The VLM in the coupled solve runs unchecked and model.reference was not checked:
    a NaN area reported "diverged", a negative one a number."""
    return _altered_coupled("reference.area", float("nan"))


@probe("1")
def coupled_solve_negative_reference_area_under_jit():
    return _altered_coupled("reference.area", -20.0, jit=True)


def _divergence(gj, vmap=False):
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.aerodynamics.vlm import VortexLattice
    from jaxwing.coupling.stability import divergence_dynamic_pressure

    m, fl = _ll_model()

    def qd(g):
        mm = eqx.tree_at(lambda x: x.structure.section.GJ, m, jnp.full(m.structure.n_elements, g))
        return divergence_dynamic_pressure(mm, VortexLattice(kernels="jax"), fl)
    return _refused(lambda: jax.vmap(qd)(jnp.array([2e5, gj])) if vmap else qd(gj))


@probe("1")
def divergence_structure_replaced_negative_gj():
    """divergence_dynamic_pressure checked nothing: a negative GJ gave a q_D."""
    return _divergence(-2e5)


@probe("4")
def divergence_structure_replaced_nan_gj():
    """... and a NaN one numpy's LinAlgError."""
    return _divergence(float("nan"))


@probe("4")
def divergence_under_vmap():
    """A host eigenproblem: under vmap it raised TracerArrayConversionError."""
    return _divergence(3e5, vmap=True)


@probe("1")
def nan_reference_chord_under_jit():
    """A check of an input the result does not use (CL uses no reference chord)."""
    import jax
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.aerodynamics.interface import Reference, flight_state
    from jaxwing.aerodynamics.vlm import VortexLattice
    from vlm_meshes import rectangle

    def cl(c):
        ref = Reference(jnp.asarray(8.0), c, jnp.asarray(8.0), jnp.zeros(3))
        return VortexLattice(kernels="jax")(rectangle(8.0, 1.0, 1, 4), flight_state(50.0, 1.2, alpha=0.05), ref).CL
    return _refused(lambda: jax.jit(cl)(float("nan")), leading=False)


@probe("2")
def point_load_beyond_the_nodes():
    """JAX drops a load scattered beyond the model's nodes: point_load at node 99 of a
    5-node cantilever gave a tip deflection of 0."""
    import jax.numpy as jnp
    import numpy as np
    _jaxwing()
    from jaxwing.structures.loads import point_load
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.solve import linear_solve
    from jaxwing.structures.stiffness import SectionStiffness

    nodes = np.stack([np.linspace(0, 10.0, 5), np.zeros(5), np.zeros(5)], 1)
    m = beam_model(nodes, SectionStiffness.euler_bernoulli(*(jnp.full(4, v) for v in (1e9, 2e5, 2e5, 4e5))))
    return _refused(lambda: linear_solve(m, point_load(m, 99, force=(0.0, 0.0, 1e3))).displacements[4, 2])


# ---------------------------------------- item 2: consistent but absurd definitions

@probe("2")
def mtow_20_kg_everything_scaled():
    """Printed E1 = 23390 %."""
    d = _a320_dict()
    k = 20.0 / d["masses"]["mtow_kg"]
    for key in ("mtow_kg", "mzfw_kg", "mlw_kg", "oew_kg", "secondary_structure_mass_kg"):
        d["masses"][key] *= k
    for group in ("engines", "landing_gear"):
        for item in d[group]:
            item["mass_kg"] *= k
    d["fuel"]["mass_kg"] *= k
    return _parse(d)


@probe("2")
def two_99_t_engines_on_a320():
    """Printed "-0.7 % vs actual"."""
    d = _a320_dict()
    d["engines"][0]["mass_kg"] = 99000.0
    return _parse(d)


@probe("2")
def secondary_structure_400_t():
    d = _a320_dict()
    d["masses"]["secondary_structure_mass_kg"] = 400000.0
    return _parse(d)


@probe("2")
def reference_area_in_square_feet():
    d = _a320_dict()
    d["aero_reference"]["area_m2"] = 1318.0  # the Jane's figure, ft^2
    return _parse(d)


@probe("2")
def aileron_hinge_ahead_of_rear_spar():
    d = _a320_dict()
    d["surfaces"][0]["controls"][0]["hinge"] = 0.5  # rear spar 0.592 there
    return _parse(d)


# ----------------------------------------------------------- item 3: output lost late

@probe("3")
def plots_destination_is_a_file():
    """Failed only after the whole A320 design (minutes), writing nothing."""
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "plots"
        f.write_text("x")
        cat, msg, dt, _ = _cli("design", "a320_200", "--plots", str(f), timeout=600)
    return cat, f"{msg} ({dt:.1f} s: {'before' if dt < 30 else 'after'} the design)"


@probe("3")
def json_directory_missing():
    with tempfile.TemporaryDirectory() as tmp:
        cat, msg, dt, _ = _cli("design", "a320_200", "--json", str(Path(tmp) / "no" / "r.json"), timeout=600)
    return cat, f"{msg} ({dt:.1f} s: {'before' if dt < 30 else 'after'} the design)"


@probe("3")
def json_is_a_directory_no_orphan():
    """Left an orphan .jaxwing-*.json behind."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "out"
        d.mkdir()
        cat, msg, dt, _ = _cli("design", "a320_200", "--json", str(d), timeout=600)
        orphans = list(Path(tmp).rglob(".jaxwing-*"))
    if orphans:
        return "lost result", f"{msg}; left {[o.name for o in orphans]}"
    return cat, f"{msg} ({dt:.1f} s; no temporary file left)"


@probe("3", seconds=600)
def plot_failure_keeps_json():
    """A plot that fails after the design: the JSON must be there (in-process `main`
    on the small wing, one plot function made to raise)."""
    with tempfile.TemporaryDirectory() as tmp:
        wing = _small_wing(tmp)
        from jaxwing import cli, plots

        def broken(*a, **k):
            raise OSError(28, "No space left on device")

        plots.plot_deflected_shape = broken
        out = Path(tmp) / "r.json"
        rc = cli.main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability", "--quiet",
                       "--json", str(out), "--plots", str(Path(tmp) / "p")])
        if not out.exists():
            return "lost result", f"status {rc}, no JSON"
        r = json.loads(out.read_text())
        return ("status" if rc == 1 else "silent nonsense",
                f"status {rc}; JSON kept with {len(r['plots'])} plots and plots_reason {r['plots_reason']!r}")


# ------------------------------------------------------------------- item 4: crashes

@probe("4")
def definition_not_utf8():
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "latin1.toml"
        p.write_bytes(b'[aircraft]\nname = "caf\xe9"\n')
        return _cli("design", str(p))[:2]


@probe("4")
def definition_is_a_directory():
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "plane.toml"
        p.mkdir()
        return _cli("design", str(p))[:2]


@probe("4")
def t_min_negative():
    return _cli("design", "a320_200", "--t-min", "-0.01")[:2]


@probe("4")
def refinement_passes_negative():
    return _cli("design", "a320_200", "--refinement-passes", "-3")[:2]


@probe("4")
def include_empty_list():
    with tempfile.TemporaryDirectory() as tmp:
        p = _small_wing(tmp, **{'include = ["pullup"]': "include = []"})
        return _cli("design", str(p))[:2]


@probe("4")
def nan_in_reference_table():
    """Was written as NaN into the JSON (not JSON)."""
    with tempfile.TemporaryDirectory() as tmp:
        p = _small_wing(tmp)
        p.write_text(p.read_text() + "\n[reference]\nactual_wing_kg = nan\n")
        out = Path(tmp) / "r.json"
        cat, msg, dt, _ = _cli("design", str(p), "--n-span", "6", "--no-mesh-check", "--no-stability",
                               "--json", str(out), timeout=600)
        if out.exists() and "NaN" in out.read_text():
            return "silent nonsense", "NaN written into the JSON"
        return cat, msg


@probe("4", seconds=180)
def mesh_500_by_100():
    """Accepted, then hung (no memory estimate, no limit)."""
    with tempfile.TemporaryDirectory() as tmp:
        p = _small_wing(tmp, **{"n_span = 6": "n_span = 500", "n_chord = 4 ": "n_chord = 100 "})
        cat, msg, dt, _ = _cli("design", str(p), "--n-span", "500", timeout=150)
        return cat, msg


@probe("4", seconds=180)
def cli_n_span_beyond_memory():
    """The same through the command line: --n-span 20000 on the A320's 4 chordwise panels."""
    return _cli("design", "a320_200", "--n-span", "20000", timeout=150)[:2]


# ---------------------------------------------------------------- item 5: Python 3.10

@probe("5")
def python_310_definition_reader():
    """`import tomllib` failed on 3.10. Rerun where a Python 3.10 interpreter with
    jaxwing's dependencies is at hand (JAXWING_PYTHON310, else python3.10 on PATH, as
    tests/test_python310.py finds it); else reported as not rerun."""
    _jaxwing()
    from test_python310 import _python310

    exe = _python310()
    if exe is None:
        return "not rerun", "no Python 3.10 with jaxwing's dependencies here (set JAXWING_PYTHON310; pyproject: " \
                            "requires-python >= 3.10, tomli for < 3.11)"
    p = subprocess.run([exe, "-c", "import jaxwing.aircraft as a; print(a.load_aircraft('a320_200').name)"],
                       capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    return ("ok", p.stdout.strip()) if p.returncode == 0 else ("crash", p.stderr.strip().splitlines()[-1])


# ------------------------------------------- item 6: the lifting line in coupled solves

def _ll_model(full=False, control=False):
    import jax.numpy as jnp

    from jaxwing.aerodynamics.interface import Reference, flight_state
    from jaxwing.coupling.equilibrium import AeroelasticModel
    from jaxwing.geometry import ControlSurface, LiftingSurface, Partition, elastic_axis, mesh_beam_map, surface_mesh
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.stiffness import SectionStiffness

    # the aileron behind the hinge at 0.7 of the chord: two chordwise panels, the rear
    # one's midpoint (0.75) behind it (one panel, midpoint 0.5, would carry no control)
    ctl = (ControlSurface("aileron", 0.6, 0.95, 0.7, antisymmetric=True),) if control else ()
    s = LiftingSurface("wing", [0, 0, 0], [Partition(10.0, 1.0, n_span=8, front_spar=0.3, rear_spar=0.5)], ctl,
                       n_chord=2 if control else 1)
    ax = elastic_axis(s, full_span=full)
    ne = ax.n_elements
    sec = SectionStiffness.euler_bernoulli(*(jnp.full(ne, v) for v in (1e9, 2e5, 1e6, 5e7)))
    S = beam_model(ax.nodes, sec, ax.up, clamped=(ax.root_node,))
    ref = Reference(jnp.asarray(20.0), jnp.asarray(1.0), jnp.asarray(20.0), jnp.zeros(3))
    model = AeroelasticModel(S, (surface_mesh(s, full_span=full),), (mesh_beam_map(ax),), ref)
    return model, flight_state(50.0, 1.225, alpha=0.05, control_deflections=[0.0])


def _ll_coupled(**kw):
    """The lifting line in `solve_aeroelastic` on the small wing: (category, message)."""
    _jaxwing()
    from jaxwing.aerodynamics.lifting_line import LiftingLine
    from jaxwing.coupling.equilibrium import solve_aeroelastic
    from jaxwing.structures.loads import Loads

    m, fl = _ll_model()
    s = solve_aeroelastic(m, LiftingLine(), fl, Loads.zeros(m.structure), throw=False, **kw)
    if not bool(s.converged):
        return "status", f"result {int(s.result)}"
    return "ok", f"{int(s.num_steps)} iterations, CL {float(s.loads.CL):.4f}"


@probe("6")
def lifting_line_coupled_newton():
    """Raised "can't apply forward-mode autodiff (jvp) to a custom_vjp function"."""
    return _ll_coupled(lift_target=0.3 * 1531.25 * 20.0)


@probe("6")
def lifting_line_staggered():
    from jaxwing.coupling.equilibrium import Staggered

    return _ll_coupled(solver=Staggered())


@probe("6")
def lifting_line_divergence():
    _jaxwing()
    from jaxwing.aerodynamics.lifting_line import LiftingLine
    from jaxwing.coupling.stability import divergence_dynamic_pressure

    m, fl = _ll_model()
    q = float(divergence_dynamic_pressure(m, LiftingLine(), fl))
    return ("ok", f"q_D = {q:.4g} Pa") if math.isfinite(q) and q > 0 else ("silent nonsense", f"q_D = {q}")


@probe("6")
def lifting_line_aileron_reversal():
    _jaxwing()
    from jaxwing.aerodynamics.lifting_line import LiftingLine
    from jaxwing.coupling.stability import reversal_dynamic_pressure

    m, fl = _ll_model(full=True, control=True)
    q = float(reversal_dynamic_pressure(m, LiftingLine(), fl))
    return "ok", f"q_R = {q:.4g} Pa"


# ------------------------------------------ item 7: the beam Newton at high axial stiffness

@probe("7")
def beam_newton_stiff_axial_cantilever():
    """E A L^2 / EI = 1e6, P L^2 / EI = 10: failed, with residual inf after a failed
    first load step."""
    import jax.numpy as jnp
    import numpy as np
    _jaxwing()
    from jaxwing.structures.loads import point_load
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.solve import Newton, nonlinear_solve
    from jaxwing.structures.stiffness import SectionStiffness

    n, L, EI = 10, 1.0, 1.0
    nodes = np.stack([np.linspace(0, L, n + 1), np.zeros(n + 1), np.zeros(n + 1)], 1)
    m = beam_model(nodes, SectionStiffness.euler_bernoulli(*(jnp.full(n, v) for v in (1e6 * EI / L**2, EI, EI, EI))))
    s = nonlinear_solve(m, point_load(m, n, force=(0.0, 0.0, 10.0 * EI / L**2)), solver=Newton(), throw=False)
    ok = int(s.result) == 0
    return ("ok" if ok else "status"), f"result {int(s.result)}, {int(s.num_steps)} iterations, residual " \
                                      f"{float(s.residual):.2e}, tip {float(s.displacements[n, 2]):.4f} m"


# ---------------------------------------------- item 8: fixed alpha beyond validity

@probe("8")
def vlm_alpha_80_deg():
    """CL 5.8 with no warning."""
    import warnings

    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.aerodynamics.interface import Reference, flight_state
    from jaxwing.aerodynamics.vlm import VortexLattice
    from vlm_meshes import rectangle

    ref = Reference(jnp.asarray(8.0), jnp.asarray(1.0), jnp.asarray(8.0), jnp.zeros(3))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            sol = VortexLattice(kernels="jax").solve(rectangle(8.0, 1.0, 2, 8), flight_state(50.0, 1.2, alpha=math.radians(80)), ref)
        except Exception as e:  # noqa: BLE001
            return ("clear error" if "alpha" in str(e) else "crash"), str(e)[:200]
    status = [str(x.message) for x in w] + [f"{k}={getattr(sol, k)}" for k in ("result", "status") if hasattr(sol, k)]
    if status:
        return "status", "; ".join(status)[:300]
    return "silent nonsense", f"CL {float(sol.loads.CL):.2f} at alpha 80 deg, no warning or status"


@probe("8")
def coupled_alpha_80_deg():
    """A 3.5 m tip deflection with no warning."""
    import warnings
    _jaxwing()
    from jaxwing.aerodynamics.interface import flight_state
    from jaxwing.aerodynamics.vlm import VortexLattice
    from jaxwing.coupling.equilibrium import solve_aeroelastic
    from jaxwing.structures.loads import Loads

    m, _ = _ll_model()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            s = solve_aeroelastic(m, VortexLattice(kernels="jax"), flight_state(50.0, 1.225, alpha=math.radians(80)),
                                  Loads.zeros(m.structure), throw=False)
        except Exception as e:  # noqa: BLE001
            return ("clear error" if "alpha" in str(e) else "crash"), str(e)[:200]
    if w or int(s.result) != 0:
        return "status", f"result {int(s.result)}; " + "; ".join(str(x.message) for x in w)[:300]
    return "silent nonsense", f"converged, tip deflection {float(s.q[-1, 2]):.2f} m at alpha 80 deg, no status"


# ------------------------------------------------- item 9: results depend on the machine

@probe("9")
def newton_defaults_follow_the_kernels():
    """The coupled Newton's defaults (structural_steps, jacobian_reuse_rtol) depended on
    whether the native kernels (a C++ compiler) are there."""
    _jaxwing()
    from jaxwing.aerodynamics.vlm import VortexLattice
    from jaxwing.coupling.equilibrium import solve_aeroelastic
    from jaxwing.structures.loads import Loads

    m, fl = _ll_model()
    runs = {}
    for k in ("jax", "native"):
        try:
            s = solve_aeroelastic(m, VortexLattice(kernels=k), fl, Loads.zeros(m.structure), throw=False)
        except Exception as e:  # noqa: BLE001
            return "ok", f"native kernels unavailable here ({type(e).__name__}): one path only"
        runs[k] = (int(s.num_steps), float(s.q[-1, 2]))
    same = runs["jax"][0] == runs["native"][0]
    return ("ok" if same else "differs by machine"), \
        f"iterations JAX kernels {runs['jax'][0]}, native {runs['native'][0]}; tip {runs['jax'][1]:.9f} / " \
        f"{runs['native'][1]:.9f} m"


# ------------------------------------------------------------- item 10: the messages

@probe("10")
def nan_gj_under_jit_message():
    """Reported "diverged"."""
    import jax
    _jaxwing()
    return _refused(lambda: jax.jit(lambda g: _cantilever_tip(g, "nonlinear"))(float("nan")), leading=False)


@probe("10")
def element_of_1e_9_m():
    """Reported "mechanism or buckled"."""
    import jax.numpy as jnp
    import numpy as np
    _jaxwing()
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.stiffness import SectionStiffness

    nodes = np.stack([np.array([0.0, 2.5, 5.0, 5.0 + 1e-9, 7.5]), np.zeros(5), np.zeros(5)], 1)
    return _refused(lambda: beam_model(nodes, SectionStiffness.euler_bernoulli(
        *(jnp.full(4, v) for v in (1e9, 2e5, 2e5, 4e5)))).n_dof)


@probe("10")
def negative_mach_under_grad_message():
    import jax

    return _refused(lambda: jax.grad(_rect_cl(alpha=0.05, mach=None))(-0.3))


@probe("10")
def wingbox_geometry_under_vmap_message():
    """A public constructor under jax.vmap (no outer jit)."""
    import jax
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.structures.section import WingboxGeometry

    return _refused(lambda: jax.vmap(lambda c: WingboxGeometry(c, 0.12).width)(jnp.array([2.0, -1.0])))


@probe("10")
def material_under_vmap_message():
    import jax
    import jax.numpy as jnp
    _jaxwing()
    from jaxwing.structures.material import Material

    return _refused(lambda: jax.vmap(lambda E: Material(E, 2.7e10, 2800.0, 3.5e8).E)(jnp.array([7e10, -1.0])))


@probe("10")
def surface_mesh_under_grad_message():
    """A check inside jaxwing's own compiled mesh program, under the user's grad."""
    import jax
    _jaxwing()
    from jaxwing.geometry import LiftingSurface, Partition, surface_mesh

    def area(span):
        s = LiftingSurface("w", [0, 0, 0], [Partition(span, 1.0, n_span=4)], n_chord=1)
        return surface_mesh(s).vertices.sum()
    return _refused(lambda: jax.grad(area)(-3.0))


@probe("10")
def coupled_solve_under_grad_message():
    import jax
    _jaxwing()
    from jaxwing.aerodynamics.interface import flight_state
    from jaxwing.aerodynamics.vlm import VortexLattice
    from jaxwing.coupling.equilibrium import solve_aeroelastic
    from jaxwing.structures.loads import Loads

    m, _ = _ll_model()

    def tip(v):
        fl = flight_state(v, 1.225, alpha=0.05, control_deflections=[0.0])
        return solve_aeroelastic(m, VortexLattice(kernels="jax"), fl, Loads.zeros(m.structure)).q[-1, 2]
    return _refused(lambda: jax.grad(tip)(float("nan")))


@probe("10")
def unused_nan_control_deflection_under_jit():
    """A check whose checked value the result does not use (no panel has the control)."""
    import jax

    return _refused(lambda: jax.jit(_rect_cl(alpha=0.05, control_deflections=None))(float("nan")), leading=False)


# ---------------------------------------------------- item 11: the persistent program cache

@probe("11", seconds=900)
def program_cache_serves_second_run():
    """programs/ held only .unsupported markers; a second design took as long."""
    with tempfile.TemporaryDirectory() as tmp:
        wing = _small_wing(tmp)
        cache = Path(tmp) / "cache"
        args = ("design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability", "--quiet")
        times = []
        for _ in range(2):
            cat, msg, dt, p = _cli(*args, timeout=400, env={"JAXWING_CACHE_DIR": str(cache)})
            if p is None or p.returncode != 0:
                return cat, msg
            times.append(dt)
        files = [f.name for f in (cache / "programs").glob("*")] if (cache / "programs").exists() else []
        markers = [f for f in files if f.endswith(".unsupported")]
        stored = len(files) - len(markers)
    what = f"programs/: {stored} programs, {len(markers)} .unsupported markers; runs {times[0]:.0f} s, {times[1]:.0f} s"
    return ("ok" if stored and not markers else "silent nonsense"), what


# ---------------------------------------------------------- item 12: the finer OAS mesh

@probe("12", seconds=900)
def oas_num_y_121():
    """Stopped with "the aeroelastic iteration did not converge within max_steps"."""
    try:
        import openaerostruct  # noqa: F401
    except ImportError:
        return "not rerun", "openaerostruct is not installed"
    t = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_openaerostruct.py"), "--num-y", "121",
                            "--reps", "1", "--solvers", "staggered"], capture_output=True, text=True, timeout=850,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)))
    except subprocess.TimeoutExpired:
        return "hang", "no answer in 850 s"
    tail = (p.stderr.strip() or p.stdout.strip()).splitlines()[-1:]
    if p.returncode == 0:
        return "ok", f"converged ({time.perf_counter() - t:.0f} s)"
    text = p.stderr + p.stdout
    if "did not converge" in text:
        return "status", "jaxwing's staggered solve reports non-convergence where OpenAeroStruct converges: " + \
            (tail[0][:200] if tail else "")
    return "crash", tail[0][:300] if tail else f"status {p.returncode}"


# ----------------------------------------------------------------------- runner

def _run_one(name):
    item, _, fn = PROBES[name]
    try:
        cat, msg = fn()
    except Exception as e:  # noqa: BLE001  (a probe's own traceback is a crash of what it probes)
        cat, msg = "crash", f"{type(e).__name__}: {str(e).splitlines()[0][:300] if str(e) else ''}"
    print(json.dumps({"item": item, "probe": name, "category": cat, "message": msg}))


def main(argv):
    if argv[:1] == ["--one"]:
        _run_one(argv[1])
        return 0
    quick = "--quick" in argv
    # quick compilation, as the test suite (tests/conftest.py): numerics unchanged
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false --xla_backend_optimization_level=0")
    rows, counts = [], {}
    for name, (item, seconds, _) in PROBES.items():
        if quick and name in SLOW:
            continue
        t = time.perf_counter()
        try:
            p = subprocess.run([sys.executable, __file__, "--one", name], capture_output=True, text=True,
                               timeout=seconds)
            line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
            r = json.loads(line[-1]) if line else {"item": item, "probe": name, "category": "crash",
                                                   "message": (p.stderr.strip().splitlines() or ["?"])[-1][:300]}
        except subprocess.TimeoutExpired:
            r = {"item": item, "probe": name, "category": "hang", "message": f"no answer in {seconds} s"}
        r["seconds"] = round(time.perf_counter() - t, 1)
        rows.append(r)
        counts[r["category"]] = counts.get(r["category"], 0) + 1
        print(f"{r['item']:>3}  {r['probe']:<40} {r['category']:<16} {r['message']}", flush=True)
    print()
    print("counts: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
