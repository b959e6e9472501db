"""Aircraft definition files: the built-in fleet loads and is plausible; user errors are
reported with the key path and the reason.

Independent numbers used: the seed thesis Appendix A.1 / sections 4.2-4.3 / Tables 7-8
(transcribed below with their places), Jane's A320 area 122.4 m^2 and span 34.10 m, the
747-100's 510.97 m^2 and 59.64 m (Wikipedia); when shared/reference/thesis_results.json
is present (development machines) the files' [reference] tables are checked against it.
"""

import copy
import json
import math
import sys
from pathlib import Path

import pytest

from jaxwing._checks import JaxwingInputError
from jaxwing.aircraft import Aircraft, builtin_aircraft, load_aircraft, loads_aircraft, parse_aircraft
from jaxwing.loads.cases import critical_load_cases

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the tomli dependency, as in jaxwing.aircraft
    import tomli as tomllib

FLEET = ["a320_200", "b747_100", "box_wing", "c_wing", "do728", "global_express"]

# Seed thesis inputs: Appendix A.1 (Do-728, B747-100, Global Express), 4.2.1 (A320),
# 4.3.1-4.3.2 (box-wing, C-wing). Masses kg, speeds m/s EAS, altitudes ft.
THESIS = {
    "do728": dict(mtow=37990, mzfw=31450, mlw=35250, mach_c=0.82, alt_ft=26000),
    "b747_100": dict(mtow=322050, mzfw=238815, mlw=265350, mach_c=0.90, alt_ft=30000),
    "global_express": dict(mtow=44452, mzfw=25401, mlw=35652, mach_c=0.82, alt_ft=26000),
    "a320_200": dict(mach_c=0.82, vc=181.0, vd=208.15),
    "box_wing": dict(mtow=167000, vc=180.0, vd=200.0),
    "c_wing": dict(mtow=100000, vc=180.0, vd=200.0),
}


def test_the_fleet_is_built_in():
    assert set(FLEET) <= set(builtin_aircraft())


@pytest.mark.parametrize("name", FLEET)
def test_builtin_definition_loads_and_is_plausible(name):
    a = load_aircraft(name)
    assert isinstance(a, Aircraft)
    m = a.masses
    assert m.mzfw_kg <= m.mlw_kg <= m.mtow_kg  # true for every aircraft of the thesis
    assert m.secondary_structure_fraction == 0.3  # thesis 4.2.1
    # thesis 4.2.1 / A.1: 250 MPa tensile yield, FoS 1.5 (eq. 9), shear 0.55 of it (eq. 10)
    mat = a.material
    assert (mat.yield_strength_pa, mat.factor_of_safety) == (250e6, 1.5)
    assert mat.allowable_stress_pa == pytest.approx(250e6 / 1.5, rel=1e-15)
    assert mat.allowable_shear_pa == pytest.approx(0.55 * 250e6 / 1.5, rel=1e-15)
    ds = a.speeds.design_speeds()
    assert float(ds.mach_d) < 1.0 and float(ds.v_d_eas) > float(ds.v_c_eas)
    assert 15e3 < float(ds.design_dynamic_pressure) < 35e3  # Pa, transport design dives
    assert 0.0 <= float(ds.dive_crossover_altitude_m) <= float(ds.design_altitude_m) <= 12000.0
    wing = a.surfaces[0]
    # the planform matches the file's reference span to 5 % (winglets, fences, C-tips aside)
    assert 2 * wing.y_range_m[1] == pytest.approx(a.aero_reference.span_m, rel=0.05)
    # and its projected area the reference area to 25 % (box- and C-wings add rear surfaces)
    assert wing.projected_area_m2 == pytest.approx(a.aero_reference.area_m2, rel=0.25)
    for e in a.engines + a.landing_gear:
        assert 0.0 < e.eta < 1.0 and e.mass_kg > 0
    if a.fuel is not None and m.oew_kg is not None:
        assert a.fuel.mass_kg <= m.mtow_kg - m.oew_kg  # cannot take off with more fuel
    assert all(v > 0 for k, v in a.reference.items() if isinstance(v, float) and "deviation" not in k)
    # every critical case can be generated (lift slope 5.5 / rad as a typical swept wing)
    cases = critical_load_cases(a, 5.5)
    assert cases and all(0.0 < float(c.mach) < 1.0 for c in cases)


@pytest.mark.parametrize("name", FLEET)
def test_builtin_definitions_carry_the_thesis_inputs(name):
    a, t = load_aircraft(name), THESIS[name]
    ds = a.speeds.design_speeds()
    if "mtow" in t:
        assert a.masses.mtow_kg == t["mtow"]
    if "mzfw" in t:
        assert (a.masses.mzfw_kg, a.masses.mlw_kg) == (t["mzfw"], t["mlw"])
    if "mach_c" in t:
        assert a.speeds.mach_c == t["mach_c"]
    if "alt_ft" in t:
        assert float(ds.design_altitude_m) == pytest.approx(t["alt_ft"] * 0.3048, abs=1e-6)
        assert float(ds.v_d_eas) == pytest.approx(1.15 * float(ds.v_c_eas))  # seed eq. 89
    if "vc" in t:
        assert (float(ds.v_c_eas), float(ds.v_d_eas)) == pytest.approx((t["vc"], t["vd"]))


def test_a320_planform_reproduces_janes_area_and_span():
    a = load_aircraft("a320_200")
    w = a.surfaces[0]
    assert w.projected_area_m2 == pytest.approx(122.4, rel=5e-3)  # D150 planform vs Jane's 122.4 m^2
    assert 2 * w.y_range_m[1] == pytest.approx(33.91, rel=1e-3)  # geometric span without fences
    # quarter-chord sweep of the outer panel: Jane's / Obert 25 deg
    assert math.degrees(w.partitions[2].sweep_rad) == pytest.approx(25.0, abs=0.2)
    assert float(a.speeds.design_speeds().design_dynamic_pressure) == pytest.approx(26537.0, abs=0.5)


def test_b747_planform_is_close_to_the_published_area():
    w = load_aircraft("b747_100").surfaces[0]
    assert w.projected_area_m2 == pytest.approx(510.97, rel=0.015)  # Tornado model 514.9 m^2


def test_weight_efficiency_of_the_reference_tables_matches_table_8():
    """Thesis Table 8: E1 = wing mass / MTOW (%) for the aircraft with published wing mass."""
    for name, wing_key in [("a320_200", "actual_wing_kg"), ("do728", "actual_wing_kg"),
                           ("b747_100", "actual_wing_kg"), ("box_wing", "daedalus_wing_kg"),
                           ("c_wing", "daedalus_wing_kg")]:
        a = load_aircraft(name)
        e1 = 100 * a.reference[wing_key] / a.masses.mtow_kg
        assert e1 == pytest.approx(a.reference["E1_pct"], abs=0.01), name


def test_fixed_secondary_masses_are_the_thesis_wing_minus_wingbox():
    """The seed's secondary wing mass is an input (4.2.1: 2644 kg for the A320); its
    Table 7 has predicted wing - predicted wingbox = actual wing - actual wingbox."""
    for name in ("a320_200", "do728", "b747_100"):
        a = load_aircraft(name)
        r = a.reference
        assert a.masses.secondary_structure_mass_kg == pytest.approx(r["actual_wing_kg"] - r["actual_wingbox_kg"], abs=0.05)
    assert load_aircraft("global_express").masses.secondary_structure_mass_kg is None  # no wing mass published


def test_material_allowables_from_yield_or_given_directly():
    d = base()
    a = parse_aircraft(d, "test.toml")  # built-in daedalus_aluminium: 250 MPa yield, FoS 1.5
    assert a.material.allowable_stress_pa == pytest.approx(250e6 / 1.5)
    assert a.material.allowable_shear_pa == pytest.approx(0.55 * 250e6 / 1.5)  # seed eq. 10
    d["material"] |= {"yield_strength_pa": 300e6, "factor_of_safety": 2.0}
    a = parse_aircraft(d, "test.toml")
    assert (a.material.allowable_stress_pa, a.material.allowable_shear_pa) == pytest.approx((150e6, 0.55 * 150e6))
    d["material"] = {"name": "daedalus_aluminium", "allowable_stress_pa": 200e6}  # the file's allowable wins
    assert parse_aircraft(d, "test.toml").material.allowable_stress_pa == 200e6


THESIS_JSON = Path(__file__).resolve().parents[2] / "shared" / "reference" / "thesis_results.json"


@pytest.mark.skipif(not THESIS_JSON.exists(), reason="shared/reference not on this machine")
def test_reference_tables_match_thesis_results_json():
    ref = json.loads(THESIS_JSON.read_text())
    t7 = ref["table7_wingbox_mass_validation_tornado_kg"]
    for name in ("do728", "a320_200", "b747_100", "global_express"):
        r = load_aircraft(name).reference
        assert r["actual_wingbox_kg"] == t7[name]["actual_wingbox"]
        assert r["daedalus_tornado_wingbox_kg"] == t7[name]["predicted_wingbox"]
    a = load_aircraft("a320_200").reference
    assert a["daedalus_pawat_wingbox_kg"] == ref["a320_200"]["table3_masses_kg"]["pawat"]["combined_wingbox"]
    assert a["q_design_pa"] == ref["a320_200"]["inputs"]["q_design_Pa"]
    assert load_aircraft("box_wing").reference["daedalus_wing_kg"] == ref["unconventional"]["box_wing_claire_liner"]["wing_mass_kg"]
    assert load_aircraft("c_wing").reference["daedalus_wing_kg"] == ref["unconventional"]["c_wing"]["wing_mass_kg"]


# ---- user errors ----------------------------------------------------------------------

BASE = """
[aircraft]
name = "test wing"
[aero_reference]
area_m2 = 100.0
span_m = 30.0
[masses]
mtow_kg = 60000.0
mzfw_kg = 50000.0
mlw_kg = 55000.0
[speeds]
mach_c = 0.8
vc_eas_m_s = 170.0
[material]
name = "daedalus_aluminium"
[[surfaces]]
name = "wing"
root_leading_edge_m = [0.0, 0.0, 0.0]
symmetric = true
n_chord = 4                     # the aileron (hinge 0.75) needs a panel behind its hinge
  [[surfaces.partitions]]
  span_m = 15.0
  root_chord_m = 5.0
  tip_chord_m = 1.7
  sweep_deg = 25.0
  dihedral_deg = 5.0
  root_twist_deg = 2.0
  tip_twist_deg = -1.0
  root_thickness_ratio = 0.14
  tip_thickness_ratio = 0.10
  front_spar = 0.15
  rear_spar = [0.6, 0.65]
  n_span = 6
  [[surfaces.controls]]
  name = "aileron"
  eta_start = 0.7
  eta_end = 0.95
  hinge = 0.75
  antisymmetric = true
  max_deflection_deg = 20.0
[[engines]]
name = "engine"
surface = "wing"
mass_kg = 3000.0
spanwise_position_m = 5.0
thrust_n = 100000.0
[fuel]
surface = "wing"
fuelled_span = [0.0, 0.7]
mass_kg = 8000.0
density_kg_m3 = 785.0
[fuselage]
width_m = 3.0
"""


def base():
    return tomllib.loads(BASE)


def test_the_base_definition_is_valid():
    a = parse_aircraft(base(), "test.toml")
    assert a.engines[0].eta == pytest.approx(5.0 / (15.0 * math.cos(math.radians(5.0))))
    assert a.surfaces[0].partitions[0].rear_spar == (0.6, 0.65)
    assert a.controls[0].max_deflection_rad == pytest.approx(math.radians(20.0))


def _mutate(path, value=None, *, delete=False, rename=None):
    d = base()
    node = d
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if delete:
        del node[last]
    elif rename is not None:
        node[rename] = node.pop(last)
    else:
        node[last] = value
    return d


P0 = ("surfaces", 0, "partitions", 0)

BAD = [
    # (mutation, expected key path, expected words)
    (_mutate(P0 + ("span_m",), delete=True), "surfaces[0].partitions[0].span_m", "missing required key"),
    (_mutate(P0 + ("span_m",), rename="spam_m"), "surfaces[0].partitions[0].spam_m", "did you mean 'span_m'"),
    (_mutate(("masses", "mtow_kg"), rename="mtow"), "masses.mtow", "did you mean 'mtow_kg'"),
    (_mutate(P0 + ("n_span",), 6.0), "surfaces[0].partitions[0].n_span", "must be an integer"),
    (_mutate(P0 + ("span_m",), "15"), "surfaces[0].partitions[0].span_m", "must be a number"),
    (_mutate(("surfaces", 0, "symmetric"), 1), "surfaces[0].symmetric", "true or false"),
    (_mutate(("masses", "mtow_kg"), -60000.0), "masses.mtow_kg", "negative"),
    (_mutate(("engines", 0, "mass_kg"), -3000.0), "engines[0].mass_kg", "negative"),
    (_mutate(P0 + ("span_m",), 15000.0), "surfaces[0].partitions[0].span_m", "millimetres"),
    (_mutate(("speeds", "vc_eas_m_s"), delete=True) | {"speeds": {"mach_c": 0.8, "design_altitude_m": 26000.0}},
     "speeds.design_altitude_m", "feet"),
    (_mutate(("fuel", "fuelled_span"), [0.2, 1.2]), "fuel.fuelled_span", "inside the wing"),
    (_mutate(("fuel", "mass_kg"), 80000.0), "fuel.mass_kg", "more than the fuelled wingbox holds"),
    (_mutate(("engines", 0, "spanwise_position_m"), 25.0), "engines[0].spanwise_position_m", "lies off surface 'wing'"),
    (_mutate(("engines", 0, "surface"), "wnig"), "engines[0].surface", "did you mean 'wing'"),
    (_mutate(("masses", "mzfw_kg"), 70000.0), "masses.mzfw_kg", "exceeds MTOW"),
    (_mutate(("speeds", "design_altitude_m"), 9000.0), "speeds.vc_eas_m_s", "exactly one"),
    (_mutate(("material", "name"), "aluminum"), "material.name", "must be one of"),
    (_mutate(("material", "youngs_modulus_pa"), 70.0), "material.youngs_modulus_pa", "GPa"),
    (_mutate(P0 + ("rear_spar",), 0.1), "surfaces[0].partitions[0].rear_spar", "aft of the front spar"),
    (_mutate(("surfaces", 0, "controls", 0, "eta_end"), 0.5), "surfaces[0].controls[0].eta_end", "larger than eta_start"),
    (_mutate(P0 + ("root_thickness_ratio",), 14.0), "surfaces[0].partitions[0].root_thickness_ratio", "percent"),
    (_mutate(("engine",), {}), "engine", "did you mean 'engines'"),
    (_mutate(("critical_cases",), {"include": ["pull_up"]}), "critical_cases.include", "did you mean 'pullup'"),
    # an empty list used to run every case: it asks for none, which the file cannot mean
    (_mutate(("critical_cases",), {"include": []}), "critical_cases.include",
     "an empty list asks for no critical case; name at least one of ['cruise_1g'"),
]


@pytest.mark.parametrize("data, where, words", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_user_errors_name_the_key_and_the_reason(data, where, words):
    with pytest.raises(JaxwingInputError) as e:
        parse_aircraft(data, "test.toml")
    msg = str(e.value)
    assert msg.startswith(f"test.toml: {where}"), msg
    assert words in msg, msg


def test_partitions_must_share_their_joint_section():
    d = base()
    p1 = copy.deepcopy(d["surfaces"][0]["partitions"][0])
    p1.update(root_chord_m=1.5, tip_chord_m=1.0, root_twist_deg=-1.0)
    d["surfaces"][0]["partitions"].append(p1)
    with pytest.raises(JaxwingInputError, match=r"partitions\[1\]\.root_chord_m: must equal the tip_chord_m"):
        parse_aircraft(d, "test.toml")
    p1["root_chord_m"] = 1.7
    p1["root_twist_deg"] = 0.0
    with pytest.raises(JaxwingInputError, match=r"partitions\[1\]\.root_twist_deg"):
        parse_aircraft(d, "test.toml")


def test_user_load_cases_are_validated_and_generated():
    d = base()
    d["load_cases"] = [
        {"name": "descent", "mass": "mzfw", "mach": 0.6, "altitude_m": 3000.0, "load_factor": 1.3,
         "control_deflections_deg": {"aileron": 10.0}},
    ]
    a = parse_aircraft(d, "test.toml")
    (c,) = critical_load_cases(a, include=[])
    assert c.name == "descent" and float(c.mass_kg) == 50000.0 and not c.symmetric
    assert float(c.mach) == pytest.approx(0.6, rel=1e-12)
    assert float(c.control_deflections_rad[0]) == pytest.approx(math.radians(10.0))
    d["load_cases"][0]["control_deflections_deg"] = {"aileron": 30.0}
    with pytest.raises(JaxwingInputError, match=r"load_cases\[0\]\.control_deflections_deg\.aileron: .*max_deflection"):
        parse_aircraft(d, "test.toml")
    d["load_cases"][0]["control_deflections_deg"] = {"rudder": 3.0}
    with pytest.raises(JaxwingInputError, match=r"control_deflections_deg\.rudder: unknown key"):
        parse_aircraft(d, "test.toml")


def test_bad_toml_and_unknown_builtin_names():
    with pytest.raises(JaxwingInputError, match="not valid TOML"):
        loads_aircraft("[aircraft\nname = 1", "broken.toml")
    with pytest.raises(JaxwingInputError, match="did you mean 'a320_200'"):
        load_aircraft("a320")
    with pytest.raises(JaxwingInputError, match="does not exist"):
        load_aircraft("/nonexistent/plane.toml")


def test_fuselage_and_roll_reaction_keys():
    d = base()
    a = parse_aircraft(d, "test.toml")
    assert a.fuselage.width_m == 3.0 and a.fuselage.roll_inertia_kg_m2 is None
    assert a.critical_cases.roll_reaction == "rational"  # the default: CS 25.349(a)'s rational manner
    d["critical_cases"] = {"roll_reaction": "root"}
    assert parse_aircraft(d, "test.toml").critical_cases.roll_reaction == "root"
    for key, value, word in (("roll_reaction", "fuselage", "roll_reaction"),):
        d["critical_cases"] = {key: value}
        with pytest.raises(JaxwingInputError, match=word):
            parse_aircraft(d, "test.toml")
    d = base()
    d["fuselage"] = {"width_m": 3.0, "roll_inertia_kg_m2": -1.0}
    with pytest.raises(JaxwingInputError, match=r"fuselage\.roll_inertia_kg_m2.*negative"):
        parse_aircraft(d, "test.toml")
    d["fuselage"] = {"width_m": 3950.0}
    with pytest.raises(JaxwingInputError, match=r"fuselage\.width_m.*mm"):
        parse_aircraft(d, "test.toml")


def test_unreadable_definition_files_name_the_path_and_the_reason(tmp_path):
    """A file that is not UTF-8 and a directory given as the file raised a traceback
    (UnicodeDecodeError, IsADirectoryError)."""
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(BASE.replace('"test wing"', '"caf\xe9"').encode("latin-1"))
    with pytest.raises(JaxwingInputError, match=r"^aircraft: '.*latin1\.toml' is not UTF-8 text \(TOML files must "
                                                r"be\): byte 0xe9 at offset 23 \(line 3\); save the file as UTF-8$"):
        load_aircraft(latin1)
    for folder in (tmp_path / "plane.toml", tmp_path / "plane"):
        folder.mkdir()
        with pytest.raises(JaxwingInputError, match=r"^aircraft: '.*plane(\.toml)?' is a directory, not a definition"):
            load_aircraft(folder)
    good = tmp_path / "good.toml"
    good.write_text(BASE, encoding="utf-8")
    assert load_aircraft(good).name == "test wing"


# ------------------------------------------------ plausibility across tables (issue 31)

def _scaled(factor):
    """The base definition with every mass multiplied by `factor` (fractions kept)."""
    d = base()
    for k in ("mtow_kg", "mzfw_kg", "mlw_kg"):
        d["masses"][k] *= factor
    d["engines"][0]["mass_kg"] *= factor
    d["fuel"]["mass_kg"] *= factor
    return d


def _with(*changes):
    """The base definition with several (path, value) changes."""
    d = base()
    for path, value in changes:
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return d


_AILERON = ("surfaces", 0, "controls", 0)
_FLAP = {"name": "flap", "eta_start": 0.1, "eta_end": 0.6, "hinge": 0.62, "antisymmetric": False,
         "max_deflection_deg": 30.0}

IMPLAUSIBLE = [
    # the probes: two 99 t engines on a 60 t aircraft, a 400 t secondary
    # structure, an MTOW of 20 kg with every mass scaled (a wing loading of 0.2 kg/m^2)
    (_mutate(("engines", 0, "mass_kg"), 99000.0), "engines[0].mass_kg",
     "'engine', 2 x 99000 kg = 198000 kg is not below MTOW (masses.mtow_kg = 60000 kg)"),
    (_mutate(("masses", "secondary_structure_mass_kg"), 400000.0), "masses.secondary_structure_mass_kg",
     "the secondary wing structure 400000 kg is not below MTOW"),
    (_scaled(20.0 / 60000.0), "masses.mtow_kg", "is a wing loading of 0.2 kg/m^2, outside [1, 1500]"),
    # the aircraft's masses ten times too large for this wing
    (_with((("masses", "mtow_kg"), 6e5), (("masses", "mzfw_kg"), 5e5), (("masses", "mlw_kg"), 5.5e5)),
     "masses.mtow_kg", "is a wing loading of 6e+03 kg/m^2"),
    # each part below MTOW, but together more than the empty aircraft (here MZFW: no OEW)
    (_mutate(("engines", 0, "mass_kg"), 26000.0), "engines, landing_gear, masses.secondary_structure_mass_kg",
     "engines 52000 + landing gear 0 + secondary structure 0 = 52000 kg is not below MZFW (masses.mzfw_kg = 50000"),
    (_with((("masses", "oew_kg"), 30000.0), (("masses", "secondary_structure_mass_kg"), 25000.0)),
     "engines, landing_gear", "= 31000 kg is not below OEW (masses.oew_kg = 30000 kg)"),
    (_with((("masses", "mzfw_kg"), 59000.0), (("engines", 0, "mass_kg"), 26000.0)), "fuel.mass_kg",
     "and the wing fuel capacity 8000 kg together are not below MTOW"),
    (_mutate(("masses", "mlw_kg"), 61000.0), "masses.mlw_kg", "exceeds MTOW"),
    (_mutate(("masses", "oew_kg"), 50000.0), "masses.oew_kg", "is not below MZFW (50000 kg)"),
    # reference geometry against the planform (100.1 m^2, 29.89 m tip to tip)
    (_mutate(("aero_reference", "area_m2"), 1076.4), "aero_reference.area_m2",
     "1076.4 m^2 is not within a factor 2 of the projected area of surface 'wing', 100.1 m^2"),
    (_mutate(("aero_reference", "span_m"), 15.0), "aero_reference.span_m",
     "15 m is not within a factor 1.5 of the tip-to-tip span of surface 'wing', 29.89 m"),
    # the aileron (eta 0.7..0.95) hinged ahead of the rear spar (0.635..0.6475 there)
    (_mutate(_AILERON + ("hinge",), 0.64), "surfaces[0].controls[0].hinge",
     "control 'aileron' is hinged at 0.64 of the chord, ahead of the rear spar (up to 0.6475"),
    # a flap ahead of the spar that a user load case deflects
    (_with((("surfaces", 0, "controls"), [base()["surfaces"][0]["controls"][0], _FLAP]),
           (("load_cases",), [{"name": "land", "mass": "mlw", "mach": 0.3, "altitude_m": 0.0, "load_factor": 1.0,
                               "control_deflections_deg": {"flap": 20.0}}])),
     "surfaces[0].controls[1].hinge", "and a [[load_cases]] entry deflects it"),
    # user load cases: a mass outside 10 % .. 200 % of MTOW, more wing fuel than the tanks hold
    (_mutate(("load_cases",), [{"name": "x", "mass_kg": 180000.0, "mach": 0.5, "altitude_m": 0.0,
                                "load_factor": 1.0}]), "load_cases[0].mass_kg", "not within 10 % .. 200 % of the MTOW"),
    (_mutate(("load_cases",), [{"name": "x", "mass": "mtow", "mach": 0.5, "altitude_m": 0.0, "load_factor": 1.0,
                                "wing_fuel_mass_kg": 9000.0}]), "load_cases[0].wing_fuel_mass_kg",
     "9000 kg exceeds the wing fuel capacity (8000 kg, fuel.mass_kg)"),
    # NaN in [reference] (TOML's nan) used to reach the JSON as the non-JSON token NaN
    (_mutate(("reference",), {"actual_wing_kg": float("nan")}), "reference.actual_wing_kg", "must be finite, got nan"),
]


@pytest.mark.parametrize("data, where, words", IMPLAUSIBLE, ids=[b[1] + ":" + b[2][:40] for b in IMPLAUSIBLE])
def test_implausible_definitions_name_the_key_and_the_reason(data, where, words):
    test_user_errors_name_the_key_and_the_reason(data, where, words)


def test_plausibility_bounds_leave_ordinary_variations_alone():
    # a heavier but consistent aircraft, a 1.3x larger reference area, 10 % more span,
    # a hinge just aft of the rear spar, and masses scaled to a 300 kg motor glider
    # (a wing loading of 3 kg/m^2 on this 100 m^2 wing: above the bound of 1)
    for d in (_with((("masses", "mtow_kg"), 90000.0), (("masses", "mlw_kg"), 80000.0)),
              _mutate(("aero_reference", "area_m2"), 130.0), _mutate(("aero_reference", "span_m"), 33.0),
              _mutate(_AILERON + ("hinge",), 0.65), _scaled(300.0 / 60000.0)):
        parse_aircraft(d, "test.toml")


def test_a_control_no_case_deflects_is_only_warned_about():
    from jaxwing.aircraft import PlausibilityWarning

    d = _mutate(("surfaces", 0, "controls"), [base()["surfaces"][0]["controls"][0], _FLAP])
    with pytest.warns(PlausibilityWarning, match=r"test\.toml: surfaces\[0\]\.controls\[1\]\.hinge: control 'flap' "
                                                 r"is hinged at 0\.62 of the chord, ahead of the rear spar \(up to "
                                                 r"0\.63 of the chord over eta 0\.1\.\.0\.6\)"):
        parse_aircraft(d, "test.toml")


def test_of_the_builtin_files_only_the_box_wing_rudder_is_doubted():
    # dAEDalusNXT's Boxwing_ST.xml itself puts the fin's rear spar at 0.638 of the chord
    # and its rudder's hinge line at 1 - 0.4: the file transcribes both
    import warnings

    from jaxwing.aircraft import PlausibilityWarning

    seen = {}
    for name in FLEET:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", PlausibilityWarning)
            load_aircraft(name)
        seen[name] = [str(x.message) for x in w if issubclass(x.category, PlausibilityWarning)]
    assert {k: len(v) for k, v in seen.items()} == {n: int(n == "box_wing") for n in FLEET}
    assert "surfaces[1].controls[0].hinge: control 'rudder' is hinged at 0.6" in seen["box_wing"][0]


def test_a_mesh_beyond_the_machines_memory_is_refused_with_the_estimate(monkeypatch):
    """A 500 x 100 mesh was accepted and then hung. Its full-span lattice has
    N = 2 x 500 x 100 = 100,000 panels: 8 N^2 float64 = 596 GiB."""
    from jaxwing import aircraft as acm

    monkeypatch.setattr(acm, "_machine_memory_bytes", lambda: 64 * 2**30)
    d = _with((P0 + ("n_span",), 500), (("surfaces", 0, "n_chord"), 100))
    with pytest.raises(JaxwingInputError, match=r"^test\.toml: surfaces \(n_span x n_chord\): 100000 panels on the "
                                                r"full-span lattice need at least 596\.0 GiB .* more than this "
                                                r"machine's 64\.0 GiB"):
        parse_aircraft(d, "test.toml")
    a = parse_aircraft(base(), "test.toml")  # 2 x 6 x 4 = 48 panels
    assert acm.full_span_panels(a.surfaces) == 48 and acm.check_mesh_memory(a) == 8 * 8 * 48**2
    # the CLI's mesh: --n-span panels per side, the file's chordwise ones
    assert acm.full_span_panels(a.surfaces, n_span=32) == 2 * 32 * 4
    with pytest.raises(JaxwingInputError, match=r"^--n-span 3000: 24000 panels"):
        acm.check_mesh_memory(a, n_span=3000, where="--n-span 3000", memory_bytes=16 * 2**30)
