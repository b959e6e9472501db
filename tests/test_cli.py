"""`jaxwing analyse` and `jaxwing design --plots/--quiet/--json`, driven in-process
(`jaxwing.cli.main`) on the small wing of `tests/test_analysis.py` (same shapes: the
trimmed solve compiles once per process). Full A320 runs belong in CI's
`jaxwing design` step, not here.
"""

import json
import re

import jax.numpy as jnp
import pytest

from jaxwing.cli import main
from test_analysis import WING_TOML

PNG = b"\x89PNG\r\n\x1a\n"
FLIGHT = ["--mach", "0.5", "--altitude-m", "3000", "--weight-kg", "55000"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    wing = d / "wing.toml"
    wing.write_text(WING_TOML)
    t = d / "t.json"
    t.write_text(json.dumps({"upper_skin_m": 6e-3, "lower_skin_m": 6e-3, "front_spar_m": 4e-3, "rear_spar_m": 4e-3}))
    return d, wing, t


def _png_ok(path):
    data = path.read_bytes()
    return data[:8] == PNG and len(data) > 5000


def test_analyse_prints_the_flight_shape_and_writes_json_and_plots(files, capsys, monkeypatch):
    from jaxwing.design import analysis

    # The divergence eigenproblem is `jaxwing.coupling.stability`'s (tested there); a
    # stand-in keeps its compilation out of this file's budget, and checks what is
    # passed: the flight shape of the analysed wing.
    seen = []

    def divergence(model, aero, flight, q_nodes):
        seen.append((float(flight.mach), float(jnp.max(jnp.abs(q_nodes[:, 2])))))
        return 54321.0

    monkeypatch.setattr(analysis, "divergence_dynamic_pressure", divergence)
    d, wing, t = files
    out, plots = d / "a.json", d / "plots_a"
    rc = main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.45", "--thicknesses", str(t),
               "--json", str(out), "--plots", str(plots)])
    text = capsys.readouterr().out
    assert rc == 0
    for s in ("trimmed alpha", "tip deflection", "tip twist", "root bending moment", "divergence", "z flight m"):
        assert s in text
    r = json.loads(out.read_text())
    assert r["CL"] == pytest.approx(0.45, rel=1e-7)
    assert r["flight_state"]["mach"] == pytest.approx(0.5, rel=1e-12)
    assert r["flight_state"]["mass_kg"] == 55000.0 and r["wingbox"] == str(t)
    # a swept-back wing: bending washes the tip out
    assert r["tip_deflection_m"] > 0 and r["tip_twist_rad"] < 0
    assert r["divergence_dynamic_pressure_pa"] == 54321.0 and "divergence dynamic pressure 5.432e+04 Pa" in text
    assert seen == [(pytest.approx(0.5), pytest.approx(r["tip_deflection_m"], rel=1e-9))]
    names = {p.split("/")[-1] for p in r["plots"]}
    assert names == {"planform.png", "lift_distribution.png", "deflected_shape.png", "vn_diagram.png"}
    assert all(_png_ok(plots / n) for n in names)


@pytest.mark.parametrize("argv, message", [
    (["--weight-kg", "55"], "mass_kg"),                       # tonnes given as kg
    (["--altitude-m", "35000"], "altitude_m"),                # feet given as metres
    (["--fuel", "2"], "fuel_fraction"),
    (["--aileron-deg", "45"], "max_deflection_deg"),
    (["--control", "flap=5"], "flap"),
])
def test_analyse_user_errors_exit_2_without_traceback_or_json(files, capsys, argv, message):
    d, wing, t = files
    out = d / "bad.json"
    base = dict(zip(FLIGHT[::2], FLIGHT[1::2]))
    for k, v in zip(argv[::2], argv[1::2]):
        base[k] = v
    flat = [x for kv in base.items() for x in kv]
    assert main(["analyse", str(wing), "--n-span", "6", *flat, "--load-factor", "1", "--thicknesses", str(t),
                 "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxwing: error:") and message in err and "Traceback" not in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_analyse_option_conflicts_and_bad_thickness_files(files, tmp_path, capsys):
    d, wing, t = files
    # --cl and --load-factor are exclusive; a speed is required
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.4", "--load-factor", "1"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    assert main(["analyse", str(wing), "--n-span", "6", "--altitude-m", "3000", "--cl", "0.4"]) == 2
    assert "--mach" in capsys.readouterr().err
    mm = tmp_path / "mm.json"
    mm.write_text(json.dumps({"upper_skin_m": 6.0, "lower_skin_m": 6.0, "front_spar_m": 4.0, "rear_spar_m": 4.0}))
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.4", "--thicknesses", str(mm)]) == 2
    assert "millimetres" in capsys.readouterr().err
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.4", "--thicknesses", str(tmp_path / "none.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    # a directory exists: it is named as one, not as missing
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.4", "--thicknesses", str(tmp_path)]) == 2
    assert "is a directory, not a JSON file" in capsys.readouterr().err
    # the JSON goes whole or not at all: an unwritable target is a user error too
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "0.4", "--thicknesses", str(t), "--no-divergence",
                 "--json", str(tmp_path / "no_dir" / "x.json")]) == 2
    assert "--json" in capsys.readouterr().err


@pytest.fixture
def fake_design(files, monkeypatch):
    """`merged_design` replaced by one equilibrium of the 6/4 mm wingbox in the design
    case (the sizing loop itself is `tests/test_design.py`'s; here only what the CLI
    does with its results is under test, without a second compilation)."""
    import jax.numpy as jnp

    from jaxwing.aircraft import loads_aircraft
    from jaxwing.design import sizing
    from jaxwing.design.build import build_design_model
    from jaxwing.structures.section import WingboxThicknesses

    ac = loads_aircraft(WING_TOML, "wing.toml")
    dm = build_design_model(ac)
    ne = dm.n_nodes  # walls at the nodes
    t = WingboxThicknesses.uniform(jnp.full(ne, 6e-3), jnp.full(ne, 4e-3))
    calls = []

    def merged_design(dm_, cases, aero=None, *, progress=None, **kw):
        rs = [sizing.analyse_case(dm_, c, t, aero) for c in cases]
        for r in rs:
            r.mass, r.iterations, r.seconds = sizing.wing_mass(dm_, t), 1, 0.5
            if progress:
                progress(r)
        calls.append([c.name for c in cases])
        skin = ["pullup"] * (ne - 1) + ["min_gauge"]
        return sizing.MergedDesign(t, skin, ["pullup"] * ne, sizing.wing_mass(dm_, t), rs, rs, 1, 0.0, 0.5)

    monkeypatch.setattr(sizing, "merged_design", merged_design)
    return calls


def test_a_refinement_short_of_its_tolerance_is_warned_about_and_in_the_json(files, fake_design, monkeypatch,
                                                                               capsys):
    import dataclasses

    from jaxwing.design import sizing

    d, wing, _ = files
    inner = sizing.merged_design
    monkeypatch.setattr(sizing, "merged_design", lambda *a, **kw: dataclasses.replace(
        inner(*a, **kw), refinement_passes=10, refinement_change=2e-3, refinement_converged=False))
    out = d / "short.json"
    assert main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability", "--json", str(out)]) == 0
    assert "refinement did not converge in 10 pass(es)" in capsys.readouterr().out
    r = json.loads(out.read_text())
    assert r["refinement_converged"] is False and r["refinement_change"] == 2e-3


def test_design_progress_quiet_json_and_plots(files, fake_design, capsys):
    d, wing, t = files
    out, plots = d / "design.json", d / "plots_d"
    # progress: one line per design case as it finishes, with its time (--no-stability:
    # the eigenproblems are `test_design_reports_divergence_per_case_and_aileron_effectiveness`'s)
    assert main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability"]) == 0
    text = capsys.readouterr().out
    progress = [ln for ln in text.splitlines() if ln.strip().startswith("pullup")]
    assert len(progress) == 1 and float(progress[0].split()[-1]) == 0.5
    assert main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--quiet", "--no-stability", "--json", str(out), "--plots", str(plots)]) == 0
    text = capsys.readouterr().out
    assert not [ln for ln in text.splitlines() if ln.strip().startswith("pullup")]
    assert fake_design == [["pullup"], ["pullup"]]
    r = json.loads(out.read_text())
    c = r["cases"]["pullup"]
    assert c["tip_deflection_m"] > 0 and c["root_bending_moment_nm"] > 0 and c["load_factor"] == pytest.approx(2.5)
    assert set(r["timings_s"]) >= {"setup", "sizing", "total", "per_case"}
    names = {p.split("/")[-1] for p in r["plots"]}
    assert names == {"planform.png", "lift_distribution.png", "deflected_shape.png", "thicknesses.png",
                     "vn_diagram.png"}
    assert all(_png_ok(plots / n) for n in names)
    # the design's JSON is a valid --thicknesses file: analysing that wingbox in the
    # design case gives the design's tip deflection (the same equilibrium, to round-off)
    a = d / "a2.json"
    assert main(["analyse", str(wing), "--n-span", "6", "--speed-eas", repr(c["eas_m_s"]), "--altitude-m", repr(c["altitude_m"]),
                 "--weight-kg", repr(c["mass_kg"]), "--load-factor", repr(c["load_factor"]), "--fuel", "1",
                 "--thicknesses", str(out), "--no-divergence", "--json", str(a)]) == 0
    capsys.readouterr()
    assert json.loads(a.read_text())["tip_deflection_m"] == pytest.approx(c["tip_deflection_m"], rel=1e-9)


def test_analyse_without_thicknesses_designs_first(files, fake_design, capsys):
    d, wing, t = files
    plots = d / "plots_ad"
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--load-factor", "1", "--no-divergence", "--quiet",
                 "--plots", str(plots)]) == 0
    text = capsys.readouterr().out
    assert fake_design == [["pullup"]] and "self-designed" in text and "tip deflection" in text
    # with a design: its thickness plot too, and the v-n diagram with the gust lines
    assert {p.name for p in plots.iterdir()} == {"planform.png", "lift_distribution.png", "deflected_shape.png",
                                                 "thicknesses.png", "vn_diagram.png"}


def test_an_untrimmable_state_is_a_user_error_naming_it(files, capsys, monkeypatch):
    # The equilibrium's own failure report (`analyse_case`: not converged, the residual)
    # reaches the user as one line, exit 2, no JSON.
    from jaxwing._checks import JaxwingInputError
    from jaxwing.design import analysis

    def no_trim(dm, case, t, aero=None, **kw):
        raise JaxwingInputError(f"load case {case.name!r}: the trimmed aeroelastic equilibrium did not converge")

    monkeypatch.setattr(analysis, "analyse_case", no_trim)
    d, wing, t = files
    out = d / "untrimmed.json"
    assert main(["analyse", str(wing), "--n-span", "6", *FLIGHT, "--cl", "1.9", "--thicknesses", str(t), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'flight'" in err and "did not converge" in err and err.count("\n") == 1
    assert not out.exists()


# ------------------------------------------------------- design: divergence and aileron

ROLL_ALPHA = 0.05  # rad, the stand-in roll result's trimmed alpha


@pytest.fixture
def fake_roll_design(files, monkeypatch):
    """The wing designed for its pull-up and roll: `merged_design` replaced as in
    `fake_design` (one real equilibrium of the 6/4 mm wingbox in the pull-up, from the
    compiled half-wing solve), and the roll result a stand-in (the pull-up's, renamed,
    at the full-span jig shape, trimmed at ROLL_ALPHA, without a divergence root): a
    full-span trimmed solve would compile for a minute, and only what the CLI reports
    from the results is under test here; `test_design_stability_physics` (slow) runs
    the stability eigenproblems for real."""
    import dataclasses

    import jax.numpy as jnp

    from jaxwing.design import sizing
    from jaxwing.structures.section import WingboxThicknesses

    d, wing, t_file = files
    roll_toml = d / "wing_roll.toml"
    roll_toml.write_text(WING_TOML.replace('include = ["pullup"]', 'include = ["pullup", "roll_steady"]'))
    seen = {}

    def merged_design(dm_, cases, aero=None, *, progress=None, full_model=None, **kw):
        ne = dm_.n_nodes  # walls at the nodes
        t = WingboxThicknesses.uniform(jnp.full(ne, 6e-3), jnp.full(ne, 4e-3))
        pull = sizing.analyse_case(dm_, next(c for c in cases if c.symmetric), t, aero)
        rs = []
        for c in cases:
            r = pull if c.symmetric else dataclasses.replace(
                pull, name=c.name, alpha_rad=ROLL_ALPHA, divergence_pressure_pa=float("inf"),
                dynamic_pressure_pa=float(c.dynamic_pressure_pa),
                q_nodes=jnp.zeros((full_model.aero.structure.n_nodes, 6)))
            r.mass, r.iterations, r.seconds = sizing.wing_mass(dm_, t), 1, 0.5
            rs.append(r)
        seen.update(half=dm_, full=full_model, t=t, cases=cases, results=rs)
        return sizing.MergedDesign(t, ["pullup"] * ne, ["pullup"] * ne, sizing.wing_mass(dm_, t), rs, rs, 1, 0.0, 0.5)

    monkeypatch.setattr(sizing, "merged_design", merged_design)
    return roll_toml, seen


def _strict_json(path):
    """The file as JSON, refusing the NaN / Infinity tokens that are not JSON."""
    def refuse(token):
        raise AssertionError(f"{path}: non-JSON token {token}")
    return json.loads(path.read_text(), parse_constant=refuse)


def test_design_reports_divergence_per_case_and_aileron_effectiveness(files, fake_roll_design, capsys,
                                                                      monkeypatch):
    from jaxwing.coupling import stability
    from jaxwing.loads.atmosphere import RHO0
    from jaxwing.structures.model import structural_mass

    roll_toml, seen = fake_roll_design
    calls = []
    q_reversal, q_divergence = 3.0e5, 5.0e6

    # stand-ins for the stability eigenproblems (their physics: `test_coupling_stability`
    # and `test_coupling_equilibrium`, and for this wing `test_design_stability_physics`),
    # recording what they get
    def divergence(model, aero, flight, q_nodes=None):
        calls.append(("divergence", model, flight, q_nodes, None))
        return q_divergence if model.structure.n_elements == seen["half"].n_elements else float("inf")

    def effectiveness(model, aero, flight, dynamic_pressure, control=0):
        calls.append(("eta", model, flight, float(dynamic_pressure), control))
        return 0.625

    def reversal(model, aero, flight, control=0):
        calls.append(("reversal", model, flight, None, control))
        return q_reversal

    def both(model, aero, flight, dynamic_pressure, control=0):
        return effectiveness(model, aero, flight, dynamic_pressure, control), reversal(model, aero, flight, control)

    monkeypatch.setattr(stability, "aileron_effectiveness_and_reversal", both)
    monkeypatch.setattr(stability, "divergence_dynamic_pressure", divergence)
    out = files[0] / "stability.json"
    assert main(["design", str(roll_toml), "--n-span", "6", "--no-mesh-check", "--quiet", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    r = _strict_json(out)

    # divergence per case: q_D linearised at the case's equilibrium on the merged
    # structure (half model, the solution's state and alpha), margin q_D / q - 1 with q
    # the solution's dynamic pressure, the case's rho0 EAS^2 / 2
    pull_case = next(c for c in seen["cases"] if c.name == "pullup")
    pull = seen["results"][0]
    (kd, model, flight, q_nodes, _), (kr, model_r, flight_r, q_nodes_r, _) = calls[:2]
    assert (kd, kr) == ("divergence", "divergence")
    assert model.structure.n_elements == seen["half"].n_elements and model_r.structure.n_elements == \
        seen["full"].n_elements
    assert float(flight.alpha) == pull.alpha_rad and q_nodes is pull.q_nodes and float(flight_r.alpha) == ROLL_ALPHA
    q = 0.5 * RHO0 * float(pull_case.eas_m_s) ** 2
    assert pull.dynamic_pressure_pa == pytest.approx(q, rel=1e-12)
    p = r["merged_analysis"]["pullup"]
    assert p["dynamic_pressure_pa"] == pull.dynamic_pressure_pa
    assert p["divergence_pressure_pa"] == q_divergence
    assert p["divergence_margin"] == pytest.approx(q_divergence / pull.dynamic_pressure_pa - 1, rel=1e-12)
    assert p["divergence_ratio"] == pytest.approx(p["divergence_margin"] + 1, rel=1e-12)
    assert f"divergence dynamic pressure {q_divergence:.4g} Pa at its equilibrium" in text
    # next to it the coupled solver's own check, as the solution reports it (finite here)
    assert 0 < p["solver_divergence_pressure_pa"] == pull.divergence_pressure_pa
    assert p["solver_divergence_margin"] == pytest.approx(pull.divergence_pressure_pa / q - 1, rel=1e-12)
    assert f"[solver {pull.divergence_pressure_pa:.4g} Pa]" in text
    # no root: null with the reason, "none" in the text (never inf / nan)
    roll = r["merged_analysis"]["roll_steady"]
    assert roll["divergence_pressure_pa"] is None and roll["divergence_margin"] is None
    assert roll["solver_divergence_pressure_pa"] is None and "no positive real root" in roll["reason"]
    assert "divergence: none at this Mach number" in text and "[solver: none]" in text
    assert not re.search(r"\b(inf|nan)\b", text, re.IGNORECASE)

    # aileron: on the full-span model of the merged wingbox (both sides), at the roll
    # case's Mach, trimmed alpha and dynamic pressure, for the file's aileron (control 0)
    roll_case = next(c for c in seen["cases"] if c.name == "roll_steady")
    (k1, model, flight, q_eta, c1), (k2, model2, flight2, _, c2) = calls[2:]
    assert (k1, k2, c1, c2) == ("eta", "reversal", 0, 0)
    merged = seen["half"].with_thicknesses(seen["t"]).aero.structure
    assert float(structural_mass(model.structure)) == pytest.approx(2 * float(structural_mass(merged)), rel=1e-12)
    assert model.structure.n_elements == 2 * merged.n_elements
    assert float(flight.mach) == pytest.approx(float(roll_case.mach), rel=1e-12)
    assert float(flight.alpha) == ROLL_ALPHA
    assert q_eta == pytest.approx(float(flight.dynamic_pressure), rel=1e-12)
    assert q_eta == pytest.approx(0.5 * RHO0 * float(roll_case.eas_m_s) ** 2, rel=1e-9)
    a = r["aileron"]
    assert a["aileron_effectiveness"] == 0.625 and a["reversal_dynamic_pressure_pa"] == q_reversal
    # q = rho0 v_EAS^2 / 2 with the sea-level density 1.225 kg/m^3 (ISA: 1.225000 to 6 digits)
    assert a["reversal_eas_m_s"] == pytest.approx((2 * q_reversal / 1.225) ** 0.5, rel=1e-6)
    assert a["reversal_ratio"] == pytest.approx(q_reversal / q_eta, rel=1e-12)
    assert a["reason"] is None and a["control"] == "aileron" and a["mach"] == pytest.approx(float(roll_case.mach))
    assert "aileron effectiveness eta = C_l,delta flexible / rigid (seed eq. 87) 0.6250" in text
    assert f"EAS {a['reversal_eas_m_s']:.1f} m/s" in text and "jig shape" in text

    # without the roll case: no aileron numbers, the reason instead
    calls.clear()
    assert main(["design", str(roll_toml), "--n-span", "6", "--no-mesh-check", "--quiet", "--symmetric-only", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    a = _strict_json(out)["aileron"]
    assert [c[0] for c in calls] == ["divergence"] and a["aileron_effectiveness"] is None
    assert "roll case was not run" in a["reason"]
    assert "aileron effectiveness and reversal: none (not computed: the roll case was not run" in text
    # --no-stability: no eigenproblem at all, said so
    calls.clear()
    assert main(["design", str(roll_toml), "--n-span", "6", "--no-mesh-check", "--quiet", "--no-stability", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    r = _strict_json(out)
    assert calls == [] and r["merged_analysis"]["pullup"]["divergence_pressure_pa"] is None
    assert r["merged_analysis"]["pullup"]["reason"] == r["aileron"]["reason"] == "not computed (--no-stability)"
    assert "divergence: not computed (--no-stability)" in text


@pytest.mark.slow
def test_design_stability_physics(files, fake_roll_design, capsys):
    """The stability numbers `jaxwing design` reports, for real on this wing (the roll
    eigenproblems compile for about a minute on two busy cores: slow)."""
    import warnings

    import equinox as eqx
    import jax.numpy as jnp

    from jaxwing.coupling.stability import divergence_dynamic_pressure, linear_aileron_effectiveness
    from jaxwing.design.build import case_flight, unfold_half
    from jaxwing.design.sizing import default_aero
    from jaxwing.loads.atmosphere import RHO0

    roll_toml, seen = fake_roll_design
    out = files[0] / "stability_physics.json"
    assert main(["design", str(roll_toml), "--n-span", "6", "--no-mesh-check", "--quiet", "--json", str(out)]) == 0
    capsys.readouterr()
    r = _strict_json(out)
    a = r["aileron"]
    full, t, aero = seen["full"], seen["t"], default_aero()
    roll = next(c for c in seen["cases"] if c.name == "roll_steady")
    model = full.with_thicknesses(unfold_half(full, t)).aero
    flight = eqx.tree_at(lambda f: f.alpha, case_flight(roll, True), jnp.asarray(ROLL_ALPHA))
    q = 0.5 * RHO0 * float(roll.eas_m_s) ** 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Prandtl-Glauert at M 0.8
        eta = float(linear_aileron_effectiveness(model, aero, flight, q))
        eta_at_reversal = float(linear_aileron_effectiveness(model, aero, flight, a["reversal_dynamic_pressure_pa"]))
    # the reported eta is the linearised one at the roll case's q, on the merged wingbox
    assert a["aileron_effectiveness"] == pytest.approx(eta, rel=1e-12)
    # a swept-back wing below reversal: the flexible wing rolls less than the rigid one,
    # in the same sense; eta vanishes at the reported reversal q (its root, to round-off)
    assert 0 < eta < 1 and a["reversal_dynamic_pressure_pa"] > q
    assert abs(eta_at_reversal) < 1e-6
    assert a["reversal_eas_m_s"] == pytest.approx((2 * a["reversal_dynamic_pressure_pa"] / 1.225) ** 0.5, rel=1e-6)
    # the per-case divergence: the eigenproblem at the case's equilibrium on the merged
    # wingbox, margin q_D / q - 1 with the case's q
    pull = seen["results"][0]
    case = next(c for c in seen["cases"] if c.name == "pullup")
    fl = eqx.tree_at(lambda f: f.alpha, case_flight(case, False), jnp.asarray(pull.alpha_rad))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q_d = divergence_dynamic_pressure(seen["half"].with_thicknesses(t).aero, aero, fl, pull.q_nodes)
    p = r["merged_analysis"]["pullup"]
    assert p["divergence_pressure_pa"] == pytest.approx(q_d, rel=1e-12)
    assert p["divergence_margin"] == pytest.approx(q_d / (0.5 * RHO0 * float(case.eas_m_s) ** 2) - 1, rel=1e-9)


def test_mesh_and_sizing_options_are_checked_before_any_model(capsys):
    from jaxwing import cli
    from jaxwing.design import sizing

    assert cli.DEFAULT_N_SPAN == sizing.DEFAULT_N_SPAN and cli.SIZING_MODES == sizing.SIZING_MODES
    assert cli.REFINEMENT_PASSES == sizing.REFINEMENT_PASSES
    for argv, word in ((["--n-span", "0"], "--n-span"), (["--n-span", "x"], "--n-span"),
                       (["--sizing", "physics"], "--sizing"), (["--t-min", "-0.01"], "--t-min"),
                       (["--refinement-passes", "-3"], "--refinement-passes")):
        assert main(["design", *argv]) == 2
        err = capsys.readouterr().err
        assert word in err and "Traceback" not in err


# ------------------------------------------------------- the output contract (issue 31)

def _no_model(monkeypatch):
    """Any aircraft loading (the first step to a model or a compilation) fails the test."""
    from jaxwing import cli

    def refuse(args):
        raise AssertionError("a model was built before the destinations were checked")

    monkeypatch.setattr(cli, "_load_aircraft", refuse)
    monkeypatch.setattr(cli, "_enable_compilation_cache", lambda: refuse(None))


def _leftovers(*dirs):
    return [p for d in dirs for p in d.rglob(".jaxwing-*")]


@pytest.mark.parametrize("kind, word", [
    ("json_is_dir", "is a directory; give the name of the file to write"),
    ("json_no_dir", "the directory '{d}/missing' does not exist"),
    ("json_under_file", "(it is a file)"),
    ("plots_is_file", "is an existing file, not a directory"),
    ("plots_under_file", "is a file, so the directory"),
    ("same_path", "the same path as --plots"),
])
@pytest.mark.parametrize("command", ["design", "analyse"])
def test_bad_destinations_are_refused_before_any_model(tmp_path, capsys, monkeypatch, kind, word, command):
    """They failed only after the whole design had run, and nothing was written."""
    _no_model(monkeypatch)
    (tmp_path / "a_file").write_text("x")
    opts = {"json_is_dir": ["--json", str(tmp_path)],
            "json_no_dir": ["--json", str(tmp_path / "missing" / "r.json")],
            "json_under_file": ["--json", str(tmp_path / "a_file" / "r.json")],
            "plots_is_file": ["--plots", str(tmp_path / "a_file")],
            "plots_under_file": ["--plots", str(tmp_path / "a_file" / "sub" / "plots")],
            "same_path": ["--json", str(tmp_path / "out"), "--plots", str(tmp_path / "out")]}[kind]
    extra = FLIGHT + ["--cl", "0.4"] if command == "analyse" else []
    assert main([command, "a320_200", *extra, *opts]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxwing: error: --json: " if "json" in kind or kind == "same_path" else
                          "jaxwing: error: --plots: "), err
    assert word.format(d=tmp_path) in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # nothing made, nothing left


def test_the_json_goes_whole_or_not_at_all_and_leaves_no_temporary_file(tmp_path):
    from jaxwing._checks import JaxwingInputError
    from jaxwing.cli import _write_json

    # a directory in the JSON's place (made after the check): the rename fails, and the
    # temporary file it left behind (`.jaxwing-*.json`) is removed
    (tmp_path / "r.json").mkdir()
    with pytest.raises(JaxwingInputError, match=r"^--json: cannot write '.*r\.json' \(Is a directory\)$"):
        _write_json(tmp_path / "r.json", {"a": 1})
    assert not _leftovers(tmp_path)
    # an ordinary file: the mode of any new file (mkstemp's 0600 is not kept), old content replaced
    ref = tmp_path / "ref.txt"
    ref.write_text("")
    out = tmp_path / "s.json"
    out.write_text("old")
    _write_json(out, {"a": 1})
    assert json.loads(out.read_text()) == {"a": 1} and out.stat().st_mode == ref.stat().st_mode
    assert not _leftovers(tmp_path)


def test_nan_and_inf_never_reach_the_json(tmp_path):
    import numpy as np

    from jaxwing.cli import _write_json, json_ready

    data = {"reference": {"actual_wing_kg": float("nan"), "name": "x"},
            "nodes": {"t_m": [1.0, float("inf"), np.float64("-inf")], "eta": np.array([0.0, 1.0])},
            "q": jnp.asarray(float("nan")), "pairs": [(1.0, float("nan"))], "ok": True}
    r = json_ready(data)
    assert r["reference"] == {"actual_wing_kg": None, "name": "x",
                              "actual_wing_kg_reason": "reference.actual_wing_kg = NaN: not a number JSON can hold, "
                                                       "written as null"}
    assert r["nodes"]["t_m"] == [1.0, None, None] and r["nodes"]["eta"] == [0.0, 1.0]
    assert r["nodes"]["t_m_reason"].startswith("nodes.t_m[1] = +inf, nodes.t_m[2] = -inf: ")
    assert r["q"] is None and r["q_reason"].startswith("q = NaN")
    assert r["pairs"] == [[1.0, None]] and r["pairs_reason"].startswith("pairs[0][1] = NaN")
    assert r["ok"] is True
    _write_json(tmp_path / "r.json", data)
    assert _strict_json(tmp_path / "r.json") == r


def test_design_json_holds_null_and_a_reason_for_a_nan_result(files, fake_design, capsys, monkeypatch, tmp_path):
    from jaxwing.design import sizing

    faked = sizing.merged_design

    def nan_tip(*a, **kw):
        md = faked(*a, **kw)
        for r in md.case_results:
            r.tip_deflection_m = float("nan")
        return md

    monkeypatch.setattr(sizing, "merged_design", nan_tip)
    d, wing, t = files
    out = tmp_path / "d.json"
    assert main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability", "--quiet",
                 "--json", str(out)]) == 0
    capsys.readouterr()
    r = _strict_json(out)
    assert r["cases"]["pullup"]["tip_deflection_m"] is None
    assert r["cases"]["pullup"]["tip_deflection_m_reason"].startswith("cases.pullup.tip_deflection_m = NaN")
    assert r["merged_analysis"]["pullup"]["tip_deflection_m_reason"].startswith("merged_analysis.pullup.")


def test_the_json_is_kept_when_a_plot_fails(files, fake_design, capsys, monkeypatch, tmp_path):
    from jaxwing import plots

    def broken(*a, **kw):
        raise RuntimeError("no room on the canvas")

    monkeypatch.setattr(plots, "plot_thicknesses", broken)
    d, wing, t = files
    out, pdir = tmp_path / "d.json", tmp_path / "plots"
    assert main(["design", str(wing), "--n-span", "6", "--no-mesh-check", "--no-stability", "--quiet",
                 "--json", str(out), "--plots", str(pdir)]) == 1
    err = capsys.readouterr().err
    assert err == (f"jaxwing: error: --plots: thicknesses.png: RuntimeError: no room on the canvas (the results "
                   f"are in {out})\n")
    r = _strict_json(out)
    assert r["masses"]["wingbox_kg"] > 0 and r["plots_reason"] == "thicknesses.png: RuntimeError: no room on the canvas"
    assert {p.split("/")[-1] for p in r["plots"]} == {"planform.png", "lift_distribution.png",
                                                      "deflected_shape.png", "vn_diagram.png"}
    assert sorted(p.name for p in pdir.iterdir()) == sorted(p.split("/")[-1] for p in r["plots"])
    assert not _leftovers(tmp_path)


def test_every_user_error_is_one_line_and_status_2(capsys, monkeypatch, tmp_path):
    from jaxwing import aircraft, cli

    # an OSError on a path (e.g. a file that became unreadable during the run)
    def unreadable(args):
        raise PermissionError(13, "Permission denied", "/data/t.json")

    monkeypatch.setattr(cli, "_design", unreadable)
    assert main(["design"]) == 2
    assert capsys.readouterr().err == "jaxwing: error: /data/t.json: Permission denied\n"
    monkeypatch.undo()
    # a mesh beyond the machine's memory, refused after reading the file, before any model
    monkeypatch.setattr(aircraft, "_machine_memory_bytes", lambda: 16 * 2**30)
    monkeypatch.setattr(cli, "_enable_compilation_cache", lambda: None)
    assert main(["design", "a320_200", "--n-span", "3000"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxwing: error: --n-span 3000: 24000 panels on the full-span lattice need at least "
                          "34.3 GiB") and err.count("\n") == 1
    # a doubt of the reader is one warning line, and the run goes on (here: stopped at the design)
    from jaxwing._checks import JaxwingInputError

    def stop(ac, args, say):
        raise JaxwingInputError("stopped here")

    monkeypatch.setattr(cli, "_run_design", stop)
    assert main(["design", "box_wing", "--n-span", "8"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("jaxwing: warning: box_wing.toml: surfaces[1].controls[0].hinge: control 'rudder'")
    assert lines[1:] == ["jaxwing: error: stopped here"]
