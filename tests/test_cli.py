"""`jaxwing analyse` and `jaxwing design --plots/--quiet/--json`, driven in-process
(`jaxwing.cli.main`) on the small wing of `tests/test_analysis.py` (same shapes: the
trimmed solve compiles once per process). Full A320 runs belong in CI's
`jaxwing design` step, not here.
"""

import json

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
    rc = main(["analyse", str(wing), *FLIGHT, "--cl", "0.45", "--thicknesses", str(t),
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
    assert main(["analyse", str(wing), *flat, "--load-factor", "1", "--thicknesses", str(t),
                 "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxwing: error:") and message in err and "Traceback" not in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_analyse_option_conflicts_and_bad_thickness_files(files, tmp_path, capsys):
    d, wing, t = files
    # --cl and --load-factor are exclusive; a speed is required
    assert main(["analyse", str(wing), *FLIGHT, "--cl", "0.4", "--load-factor", "1"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    assert main(["analyse", str(wing), "--altitude-m", "3000", "--cl", "0.4"]) == 2
    assert "--mach" in capsys.readouterr().err
    mm = tmp_path / "mm.json"
    mm.write_text(json.dumps({"upper_skin_m": 6.0, "lower_skin_m": 6.0, "front_spar_m": 4.0, "rear_spar_m": 4.0}))
    assert main(["analyse", str(wing), *FLIGHT, "--cl", "0.4", "--thicknesses", str(mm)]) == 2
    assert "millimetres" in capsys.readouterr().err
    assert main(["analyse", str(wing), *FLIGHT, "--cl", "0.4", "--thicknesses", str(tmp_path / "none.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    # the JSON goes whole or not at all: an unwritable target is a user error too
    assert main(["analyse", str(wing), *FLIGHT, "--cl", "0.4", "--thicknesses", str(t), "--no-divergence",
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
    ne = dm.n_elements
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


def test_design_progress_quiet_json_and_plots(files, fake_design, capsys):
    d, wing, t = files
    out, plots = d / "design.json", d / "plots_d"
    # progress: one line per design case as it finishes, with its time
    assert main(["design", str(wing)]) == 0
    text = capsys.readouterr().out
    progress = [ln for ln in text.splitlines() if ln.strip().startswith("pullup")]
    assert len(progress) == 1 and float(progress[0].split()[-1]) == 0.5
    assert main(["design", str(wing), "--quiet", "--json", str(out), "--plots", str(plots)]) == 0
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
    assert main(["analyse", str(wing), "--speed-eas", repr(c["eas_m_s"]), "--altitude-m", repr(c["altitude_m"]),
                 "--weight-kg", repr(c["mass_kg"]), "--load-factor", repr(c["load_factor"]), "--fuel", "1",
                 "--thicknesses", str(out), "--no-divergence", "--json", str(a)]) == 0
    capsys.readouterr()
    assert json.loads(a.read_text())["tip_deflection_m"] == pytest.approx(c["tip_deflection_m"], rel=1e-9)


def test_analyse_without_thicknesses_designs_first(files, fake_design, capsys):
    d, wing, t = files
    plots = d / "plots_ad"
    assert main(["analyse", str(wing), *FLIGHT, "--load-factor", "1", "--no-divergence", "--quiet",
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
    assert main(["analyse", str(wing), *FLIGHT, "--cl", "1.9", "--thicknesses", str(t), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'flight'" in err and "did not converge" in err and err.count("\n") == 1
    assert not out.exists()
