"""Wingbox self-design: the fully-stressed loop, the merged design, mass items, CLI errors.

One small swept wing (6 beam elements, 6 x 2 VLM panels) for every test, so that the
trimmed aeroelastic solve compiles once (module-scoped fixtures); the load cases are
Mach 0.5 user cases (no transonic warning, no gust slope needed).
"""

import json

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing.aircraft import load_aircraft, loads_aircraft
from jaxwing.cli import main
from jaxwing.coupling.transfer import nodal_loads
from jaxwing._checks import JaxwingInputError
from jaxwing.design.build import build_design_model, dead_loads, fold_half, unfold_half
from jaxwing.design.mass import wing_mass
from jaxwing.design.response import nonstructural_mass_per_length
from jaxwing.design.sizing import analyse_case, merge, merged_design
from jaxwing.loads.atmosphere import G0
from jaxwing.loads.cases import make_load_case
from jaxwing.structures import loads as sl
from jaxwing.structures.model import structural_mass
from jaxwing.structures.section import SEED_K_E, SEED_T_MIN, WingboxThicknesses
from test_aircraft_files import BASE

# The test wing of the definition-file tests (one TOML for both files): 15 m half span,
# 25 deg sweep, an engine, wing fuel over 70 % of the span, an aileron.
SMALL = BASE


@pytest.fixture(scope="module")
def wing():
    ac = loads_aircraft(SMALL, "small.toml")
    return ac, build_design_model(ac)


def _case(name, n, mass=60000.0, fuel=8000.0, eas=150.0):
    return make_load_case(name, mass_kg=mass, eas_m_s=eas, altitude_m=5000.0, load_factor=n,
                          wing_fuel_mass_kg=fuel, kind="manoeuvre")


@pytest.fixture(scope="module")
def design(wing):
    ac, dm = wing
    cases = [_case("pullup", 2.5), _case("light_pullup", 2.0, mass=50000.0, fuel=0.0)]
    return merged_design(dm, cases, rtol=1e-4)


def test_sizing_loop_converges_to_a_fully_stressed_design(wing, design):
    ac, dm = wing
    r = design.case_results[0]
    assert r.converged and r.iterations < 30
    assert r.history[-1] < 1e-4 and r.history[0] > 1e-2  # it did iterate from the 10 mm start
    # Re-analyse the sized structure: the internal forces it carries put every nodal
    # skin and spar not at minimum gauge exactly at the allowable at the more loaded of
    # the element ends meeting there, computed here directly from eqs. 11-15 (skin:
    # |M2| / (k_e h w t); spar: 3|V3|/(4h) + |T|/(2hw) over t) with each end's box, the
    # bending moment at the end and the shear and torque at the node interpolated
    # between element midpoints (mean at an inner node, linear extrapolation at the
    # root and the tip).
    a = analyse_case(dm, _case("pullup", 2.5), r.thicknesses)
    f, g, t = a.forces, dm.geometry, r.thicknesses
    h, w = np.asarray(g.height), np.asarray(g.width)  # (e, 2)
    ne = dm.n_elements
    m2 = np.abs(np.asarray(f.M2))
    v, tq = np.abs(np.asarray(f.V3)), np.abs(np.asarray(f.T))

    def at_nodes(x):  # element-midpoint values -> element ends (e, 2)
        node = np.r_[1.5 * x[0] - 0.5 * x[1], 0.5 * (x[1:] + x[:-1]), max(1.5 * x[-1] - 0.5 * x[-2], 0.0)]
        return np.stack([node[:-1], node[1:]], axis=1)

    skin_need = m2 / (SEED_K_E * h * w * float(dm.material.allowable_stress()))
    spar_need = (3 * at_nodes(v) / (4 * h) + at_nodes(tq) / (2 * h * w)) / float(dm.material.allowable_shear_stress())
    node_max = lambda e2: np.maximum(np.r_[e2[:, 0], 0.0], np.r_[0.0, e2[:, 1]])  # noqa: E731
    u_skin = node_max(skin_need) / np.asarray(t.upper_skin)
    u_spar = node_max(spar_need) / np.asarray(t.front_spar)
    assert u_skin.shape == (ne + 1,)
    free_skin = np.asarray(t.upper_skin) > SEED_T_MIN * (1 + 1e-9)
    free_spar = np.asarray(t.front_spar) > SEED_T_MIN * (1 + 1e-9)
    assert free_skin.sum() >= 3  # the inboard skins are load-sized
    # (tolerance: the loop stops at a relative thickness change < 1e-4)
    np.testing.assert_allclose(u_skin[free_skin], 1.0, atol=2e-4)
    np.testing.assert_allclose(u_spar[free_spar], 1.0, atol=2e-4)
    assert np.all(u_skin[~free_skin] <= 1.0 + 2e-4) and np.all(u_spar[~free_spar] <= 1.0 + 2e-4)
    # Allowables follow the file (250 MPa includes the FoS), tau from the file as well.
    assert float(dm.material.allowable_stress()) == pytest.approx(ac.material.allowable_stress_pa)


def test_warm_started_step_finds_the_same_equilibrium(wing, design):
    """The sizing loop starts each step's Newton from the previous equilibrium
    (alpha0, q0): started at a structure's own equilibrium it returns that equilibrium
    and the same resized walls (to the Newton tolerance, rtol 1e-7 on the residual)."""
    _, dm = wing
    t = design.case_results[0].thicknesses
    cold = analyse_case(dm, _case("pullup", 2.5), t)
    warm = analyse_case(dm, _case("pullup", 2.5), t, alpha0=cold.alpha_rad, q0=cold.q_nodes)
    np.testing.assert_allclose(np.asarray(warm.q_nodes), np.asarray(cold.q_nodes), rtol=0, atol=1e-7 * cold.tip_deflection_m)
    assert warm.alpha_rad == pytest.approx(cold.alpha_rad, rel=1e-7)
    np.testing.assert_allclose(np.asarray(warm.thicknesses.upper_skin), np.asarray(cold.thicknesses.upper_skin), rtol=1e-6)


def test_a_warm_start_outside_the_basin_is_retried_from_rest(wing, design):
    """A start the Newton diverges from (here every node displaced 50 m upward and
    alpha 40 deg: the start of a far-off structure's equilibrium stands for it) is
    retried from the jig shape and gives the equilibrium from rest, not an error; the
    batched analysis does the same."""
    from jaxwing.design.sizing import analyse_cases

    _, dm = wing
    t = design.case_results[0].thicknesses
    cold = analyse_case(dm, _case("pullup", 2.5), t)
    q_bad = np.zeros_like(np.asarray(cold.q_nodes))
    q_bad[:, 2] = 50.0
    warm = analyse_case(dm, _case("pullup", 2.5), t, alpha0=0.7, q0=q_bad)
    assert warm.alpha_rad == pytest.approx(cold.alpha_rad, rel=1e-7)
    np.testing.assert_allclose(np.asarray(warm.q_nodes), np.asarray(cold.q_nodes), rtol=0,
                               atol=1e-7 * cold.tip_deflection_m)
    both = analyse_cases(dm, [_case("pullup", 2.5), _case("light_pullup", 2.0, mass=50000.0, fuel=0.0)], [t, t],
                         alpha0=[0.7, cold.alpha_rad], q0=[q_bad, cold.q_nodes])
    assert both[0].alpha_rad == pytest.approx(cold.alpha_rad, rel=1e-7)


def test_internal_forces_balance_lift_and_inertial_relief(wing, design):
    # Global equilibrium, independent of the section rules. (1) The dead loads are n g
    # times everything the half wing carries (wingbox, secondary + ribs, half the
    # fuel, the engine). (2) The aerodynamic loads on the half wing give half the
    # trimmed lift n W. (3) The force resultant in the root element equals the sum
    # of all external loads outboard of the clamped node (the root node's own share
    # goes straight into the clamp).
    ac, dm = wing
    c = _case("pullup", 2.5)
    t = design.case_results[0].thicknesses
    a = analyse_case(dm, c, t)
    dmt = dm.with_thicknesses(t)
    dl = dead_loads(dmt, c, nonstructural_mass_per_length(dm, t))
    S = dmt.aero.structure
    carried = (float(structural_mass(S)) + float(jnp.sum(nonstructural_mass_per_length(dm, t) * S.element_lengths()))
               + 0.5 * 8000.0 + 3000.0)
    F_dead = sl.dead_loads(S, dl)
    assert float(jnp.sum(F_dead[:, 2])) == pytest.approx(-2.5 * G0 * carried, rel=1e-9)
    m = dmt.aero
    F_aero = nodal_loads(m.meshes[0], a.q_nodes, m.maps[0], a.aero_loads.strip_forces[0], a.aero_loads.strip_moments[0])
    e_lift = np.array([-np.sin(a.alpha_rad), 0.0, np.cos(a.alpha_rad)])
    assert float(jnp.sum(F_aero[:, :3], 0) @ e_lift) == pytest.approx(0.5 * 2.5 * 60000.0 * G0, rel=1e-7)
    outboard = jnp.sum((F_aero + F_dead)[1:, :3], 0)
    f = a.forces
    resultant = np.sqrt(float(f.N[0]) ** 2 + float(f.V2[0]) ** 2 + float(f.V3[0]) ** 2)
    # (rel 1e-3: measured 3.3e-4 on this wing at 1.3 m tip deflection; the section
    # forces of `element_forces` are recovered in the corotated element frame, the
    # nodal sum in global axes, and the two agree only to that order here; not
    # further analysed. Global lift and dead load above agree to round-off.)
    assert resultant == pytest.approx(float(jnp.linalg.norm(outboard)), rel=1e-3)


def test_merged_design_is_the_elementwise_maximum(design):
    per_case = [r.thicknesses for r in design.case_results]
    t, skin, spar = merge(per_case, ["pullup", "light_pullup"])
    a = np.stack([np.asarray(p.upper_skin) for p in per_case])
    np.testing.assert_array_equal(np.asarray(t.upper_skin), a.max(0))
    np.testing.assert_array_equal(np.asarray(t.front_spar), np.max([np.asarray(p.front_spar) for p in per_case], 0))
    assert skin == [["pullup", "light_pullup"][i] for i in a.argmax(0)]
    # The heavier, harder case sizes the load-carrying skins.
    assert skin[0] == "pullup"
    # Refinement keeps the merged structure at least as thick as what every case asks
    # for on it (within the refinement tolerance).
    final = np.asarray(design.thicknesses.upper_skin)
    for r in design.refined_results:
        assert np.all(np.asarray(r.thicknesses.upper_skin) <= final * (1 + 1e-3))


def test_a_refinement_short_of_its_tolerance_is_reported(wing, design):
    # the fixture's refinement converges (one pass changes the walls by 1.5e-7); held
    # to 1e-9 with one pass allowed, the same design says it did not
    _, dm = wing
    assert design.refinement_converged and design.refinement_change < 1e-4
    cases = [_case("pullup", 2.5), _case("light_pullup", 2.0, mass=50000.0, fuel=0.0)]
    md = merged_design(dm, cases, rtol=1e-9, refinement_passes=1)
    assert md.refinement_passes == 1 and md.refinement_change > 1e-9 and not md.refinement_converged


def test_mass_items_add_up(wing, design):
    ac, dm = wing
    t = design.thicknesses
    m = wing_mass(dm, t)
    S = dm.with_thicknesses(t).aero.structure
    # skins + spars: both sides of the section's rho A L
    assert float(m.skins_kg + m.spars_kg) == pytest.approx(2 * float(structural_mass(S)), rel=1e-12)
    # ribs, eq. 16 in Torenbeek's / EMWET's reading (`jaxwing.design.mass`), by hand:
    # k_r rho S (1 m + (t_root + t_tip)/2), t the airfoil thicknesses 0.14 x 5 m, 0.10 x 1.7 m
    ribs = 0.5e-3 * 2800.0 * ac.surfaces[0].projected_area_m2 * (1.0 + (0.14 * 5.0 + 0.10 * 1.7) / 2)
    assert float(m.ribs_kg) == pytest.approx(ribs, rel=1e-12)
    # the seed's text reads the bracket with the root and tip chords (--sizing seed)
    from jaxwing.design.build import with_rib_chords
    chords = 0.5e-3 * 2800.0 * ac.surfaces[0].projected_area_m2 * (1.0 + (5.0 + 1.7) / 2)
    assert float(wing_mass(with_rib_chords(dm, ac), t).ribs_kg) == pytest.approx(chords, rel=1e-12)
    assert float(m.wingbox_kg) == pytest.approx(float(m.skins_kg + m.spars_kg + m.ribs_kg), rel=1e-14)
    assert float(m.secondary_kg / m.wing_kg) == pytest.approx(0.3, rel=1e-12)  # no fixed mass in the file
    # a fixed secondary mass (the seed's input, `secondary_structure_mass_kg`) is taken as given
    fixed = wing_mass(eqx.tree_at(lambda d: d.secondary_mass_kg, dm, jnp.asarray(2644.0)), t)
    assert float(fixed.secondary_kg) == 2644.0 and float(fixed.wingbox_kg) == float(m.wingbox_kg)
    d = m.as_dict(ac.masses.mtow_kg, 100.0)
    assert d["E1_pct"] == pytest.approx(100 * d["wing_kg"] / 60000.0)
    assert d["E2_kg_m2"] == pytest.approx(d["wing_kg"] / 100.0)


def test_thicker_walls_weigh_more(wing):
    ac, dm = wing
    nn = dm.n_nodes
    a = wing_mass(dm, WingboxThicknesses.uniform(jnp.full(nn, 1e-3), jnp.full(nn, 1e-3)))
    b = wing_mass(dm, WingboxThicknesses.uniform(jnp.full(nn, 2e-3), jnp.full(nn, 1e-3)))
    assert float(b.skins_kg) > 1.99 * float(a.skins_kg) and float(b.spars_kg) < float(a.spars_kg) * 1.0001


def test_cli_bad_aircraft_name_exits_2_with_a_message(capsys):
    assert main(["design", "a32O_200"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxwing: error:") and "a32O_200" in err and "Traceback" not in err
    assert err.count("\n") == 1


def test_cli_refuses_a_bad_worker_count_before_building_anything(capsys):
    for bad, why in (("0", "must be at least 1, got 0"), ("two", "must be an integer")):
        assert main(["design", "--workers", bad]) == 2
        err = capsys.readouterr().err
        assert "--workers" in err and why in err and "Traceback" not in err


def test_cli_missing_file_and_bad_key(tmp_path, capsys):
    assert main(["design", str(tmp_path / "nope.toml"), "--n-span", "6", "--no-mesh-check"]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("mtow_kg", "mtow_kgg"))
    assert main(["design", str(bad), "--n-span", "6", "--no-mesh-check", "--json", str(tmp_path / "out.json")]) == 2
    assert "mtow" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()  # no partial results


def test_cli_design_writes_json(tmp_path, capsys):
    f = tmp_path / "small.toml"
    f.write_text(SMALL + '\n[critical_cases]\ninclude = ["pullup"]\n')
    out = tmp_path / "r.json"
    # (--no-stability: the eigenproblems' compilation stays out of the default suite;
    # `tests/test_cli.py` covers them)
    assert main(["design", str(f), "--n-span", "6", "--no-mesh-check", "--json", str(out), "--refinement-passes", "1", "--no-stability"]) == 0
    text = capsys.readouterr().out
    assert "pullup" in text and "wingbox" in text
    r = json.loads(out.read_text())
    assert r["cases_run"] == ["pullup"]
    nn = len(r["nodes"]["upper_skin_m"])
    crit = r["nodes"]["critical_case_skin"]
    assert nn == 7 and crit[0] == "pullup" and set(crit) <= {"pullup", "min_gauge"}
    t = np.asarray(r["nodes"]["upper_skin_m"])
    assert all((c == "min_gauge") == (x <= 0.5e-3 * (1 + 1e-12)) for c, x in zip(crit, t))
    # per element: the case of its thicker end
    assert len(r["elements"]["critical_case_skin"]) == 6 and r["elements"]["critical_case_skin"][0] == "pullup"
    assert r["masses"]["wing_kg"] == pytest.approx(r["masses"]["wingbox_kg"] + r["masses"]["secondary_kg"])


def test_full_span_model_mirrors_masses_and_folds_thicknesses(wing):
    ac, half = wing
    full = build_design_model(ac, full_span=True)
    ne = half.n_elements
    assert full.full_span and full.n_elements == 2 * ne and full.mirror == 1.0
    np.testing.assert_allclose(np.asarray(full.node_eta), np.concatenate([np.asarray(half.node_eta)[::-1],
                                                                          np.asarray(half.node_eta)[1:]]), atol=1e-12)
    # the engine on both sides, each shared by the two nodes of its element, at
    # mirrored nodes; fuel shared equally
    nodes = np.asarray(full.point_masses.node)
    assert len(nodes) == 4 and nodes[0] + nodes[2] == 2 * full.axis.root_node and nodes[1] + nodes[3] == 2 * full.axis.root_node
    ff = np.asarray(full.fuel_fraction)
    np.testing.assert_allclose(ff[:ne][::-1], ff[ne:], rtol=1e-12)
    np.testing.assert_allclose(2 * ff[ne:], np.asarray(half.fuel_fraction), rtol=1e-12)
    # the symmetric design: half -> full mirrors, full -> half takes the larger side
    t = WingboxThicknesses.uniform(jnp.linspace(5e-3, 1e-3, ne + 1), jnp.linspace(3e-3, 1e-3, ne + 1))
    tf = unfold_half(full, t)
    np.testing.assert_array_equal(np.asarray(tf.upper_skin), np.concatenate([np.asarray(t.upper_skin)[:0:-1],
                                                                             np.asarray(t.upper_skin)]))
    bumped = WingboxThicknesses(tf.upper_skin.at[0].set(9e-3), tf.lower_skin, tf.front_spar, tf.rear_spar)
    back = fold_half(full, bumped)
    assert float(back.upper_skin[-1]) == 9e-3  # left tip node -> the tip of the half wing
    np.testing.assert_array_equal(np.asarray(back.upper_skin)[:-1], np.asarray(t.upper_skin)[:-1])
    # the same structure weighs the same in both models
    assert float(wing_mass(full, tf).wing_kg) == pytest.approx(float(wing_mass(half, t).wing_kg), rel=1e-12)


def test_antisymmetric_case_on_a_half_model_is_refused(wing):
    ac, dm = wing
    roll = make_load_case("roll", mass_kg=60000.0, eas_m_s=150.0, altitude_m=5000.0, load_factor=1.67,
                          n_controls=1, control_deflections_rad=[0.3], kind="roll", symmetric=False)
    with pytest.raises(JaxwingInputError, match="roll.*full-span"):
        analyse_case(dm, roll, WingboxThicknesses.uniform(jnp.full(7, 1e-2), jnp.full(7, 1e-2)))


def test_box_wing_and_c_wing_build_their_wing_chains():
    """Multi-surface files: the wing chain is designed (the first symmetric surface);
    the box-wing's rear-wing end, joined to the fin in the file, is clamped (the seed's
    "double clamped" box-wing, 4.3.1), the C-wing's upper tip surface stays free."""
    from jaxwing.aircraft import load_aircraft

    box = build_design_model(load_aircraft("box_wing"))
    S = box.aero.structure
    fixed = np.asarray(S.fixed).reshape(S.n_nodes, 6) > 0
    end = np.asarray(box.axis.nodes)[-1]
    assert end[1] == pytest.approx(0.362, abs=2e-3) and end[2] > 6.0  # the rear wing returns to the fin top
    assert fixed[0].all() and fixed[-1].all()
    assert not fixed[1:-1].any()
    cw = build_design_model(load_aircraft("c_wing"))
    assert cw.axis.nodes.shape[0] == cw.n_elements + 1 and float(np.asarray(cw.axis.nodes)[-1, 2]) > 5.0


def test_every_case_result_carries_its_divergence_check(design):
    # The coupled solve's divergence check travels with each result: the case's
    # dynamic pressure rho0 EAS^2 / 2 (EAS 150 m/s, rho0 = 1.225 kg/m^3) and a q_D above
    # it (a state at or beyond q_D is refused by the solver, never returned).
    for r in design.case_results + design.refined_results:
        assert r.dynamic_pressure_pa == pytest.approx(0.5 * 1.225 * 150.0**2, rel=1e-5)
        assert r.divergence_pressure_pa > r.dynamic_pressure_pa  # inf (no root) passes too
        assert r.divergence_margin == pytest.approx(r.divergence_pressure_pa / r.dynamic_pressure_pa - 1, rel=1e-12)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "measured: the solver's check linearises with the VLM influence frozen on the deformed shape (its Newton "
    "Jacobian) and leaves out the lattice's change with the deformation; on this design's 2.5 g pull-up "
    "3.11e6 Pa against 2.23e7 Pa differentiated through the re-assembled VLM (6/4 mm walls: 1.56e6 against "
    "2.64e6 Pa); on the A320 pull-up 2.46e6 against 3.30e8 Pa (jaxwing/coupling/equilibrium.py, _divergence_at)"))
def test_solver_divergence_check_agrees_with_the_full_linearisation(wing, design):
    import warnings

    from jaxwing.coupling.stability import divergence_dynamic_pressure
    from jaxwing.design.build import case_flight
    from jaxwing.design.sizing import default_aero

    ac, dm = wing
    r = design.refined_results[0]
    c = _case("pullup", 2.5)
    fl = eqx.tree_at(lambda f: f.alpha, case_flight(c), jnp.asarray(r.alpha_rad))
    t = design.thicknesses
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q_d = divergence_dynamic_pressure(dm.with_thicknesses(t).aero, default_aero(), fl, r.q_nodes)
    # 10 %: the two are linearisations of the same residual at the same state
    assert r.divergence_pressure_pa == pytest.approx(q_d, rel=0.1)


def test_secant_step_solves_a_log_linear_sizing_map_in_one_mix():
    # g(t) = t* (t / t*)^lam in every wall: a linear map in log thickness with one
    # ratio, which the plain iteration approaches like lam^k and the secant step of
    # `_next_iterate` lands on exactly (to rounding) from any two iterates.
    from jaxwing.design.sizing import _from_np, _next_iterate
    rng = np.random.default_rng(0)
    t_star = rng.uniform(0.004, 0.03, (4, 5))
    g = lambda t: t_star * (t / t_star) ** 0.3  # noqa: E731
    t0 = np.full((4, 5), 0.01)
    t1 = g(t0)  # the plain step
    np.testing.assert_array_equal(_next_iterate(_from_np(t0), _from_np(t1), None, 0.0), t1)
    t2 = _next_iterate(_from_np(t1), _from_np(g(t1)), (_from_np(t0), _from_np(t1)), 0.0)
    np.testing.assert_allclose(t2, t_star, rtol=1e-12)
    # the minimum gauge still holds after the mix
    t2 = _next_iterate(_from_np(t1), _from_np(g(t1)), (_from_np(t0), _from_np(t1)), 0.02)
    assert np.all(t2 >= 0.02) and np.allclose(t2[t_star > 0.02], t_star[t_star > 0.02], rtol=1e-12)


def test_accelerated_sizing_reaches_the_plain_loops_design(wing):
    # This wing's loop already contracts ~20x per step (no single dominant ratio), so
    # the secant step may save nothing here; it must not cost steps or move the design
    # (on the A320 it saves one iteration of the pull-up and one of the roll).
    from jaxwing.design.sizing import _as_np, size_for_case
    _, dm = wing
    plain = size_for_case(dm, _case("pullup", 2.5), rtol=1e-5, accelerate=False)
    fast = size_for_case(dm, _case("pullup", 2.5), rtol=1e-5)
    assert plain.converged and fast.converged and fast.iterations <= plain.iterations
    # both stop within rtol of the one fixed point: the designs agree to a few rtol
    np.testing.assert_allclose(_as_np(fast.thicknesses), _as_np(plain.thicknesses), rtol=5e-5)
    assert float(fast.mass.wing_kg) == pytest.approx(float(plain.mass.wing_kg), rel=2e-5)


def test_cases_on_two_threads_give_the_one_thread_design_in_case_order(wing, design):
    # `design` ran on the default two worker threads; one thread must give the same
    # design to the last bit (the same programs on the same inputs), and the progress
    # calls come in the order of the cases either way.
    from jaxwing.design.sizing import _as_np
    _, dm = wing
    cases = [_case("pullup", 2.5), _case("light_pullup", 2.0, mass=50000.0, fuel=0.0)]
    seen = []
    one = merged_design(dm, cases, rtol=1e-4, workers=1)
    two = merged_design(dm, cases, rtol=1e-4, workers=2, progress=lambda r: seen.append(r.name))
    assert seen == ["pullup", "light_pullup"]
    np.testing.assert_array_equal(_as_np(one.thicknesses), _as_np(two.thicknesses))
    np.testing.assert_array_equal(_as_np(one.thicknesses), _as_np(design.thicknesses))
    assert one.critical_skin == two.critical_skin and one.critical_spar == two.critical_spar
    with pytest.raises(JaxwingInputError, match="workers"):
        merged_design(dm, cases, workers=0)


def test_wingbox_mass_converges_with_the_mesh():
    # The small wing's 2.5 g pull-up on 8, 16 and 32 elements on the design mesh
    # (cosine spacing with AVL's collocation, partitions split at the aileron's edges,
    # `build.DEFAULT_SPAN_SPACING`, nested panel counts from 16 on, `build.panel_counts`):
    # measured 3458.8, 3415.3, 3398.8 kg, changes -1.26 % and -0.48 % (3394.5 at 64:
    # -0.13 %, the changes falling 3.8x per halving on the nested meshes). On uniform strips the
    # same design gave 3525.6, 3471.1, 3435.2 kg (-1.5 %, -1.0 %): the tip's
    # square-root loading keeps that lattice at first order (tests/test_vlm_validation.py). The walls themselves
    # converge at second order (tests/test_tapered_elements.py).
    from jaxwing.design.sizing import design_aircraft

    ac = loads_aircraft(SMALL + '\n[critical_cases]\ninclude = ["pullup"]\n', "small.toml")
    m = {n: float(design_aircraft(ac, n_span=n, refinement_passes=1).design.mass.wingbox_kg) for n in (8, 16, 32)}
    d1, d2 = m[16] / m[8] - 1, m[32] / m[16] - 1
    assert abs(d2) < 5e-3 and abs(d2) < 0.5 * abs(d1)


def test_panel_counts_are_nested_proportional_and_refuse_too_few():
    from jaxwing.design.build import BASE_PANELS, panel_counts

    spans = [1.345, 3.179, 2.772, 2.22, 0.55, 3.003, 0.44, 0.32, 1.524]  # the Global Express, split at its aileron
    k16 = panel_counts(spans, 16)
    assert k16.sum() == 16 and k16.min() >= 1
    np.testing.assert_array_equal(k16, [1, 3, 3, 2, 1, 3, 1, 1, 1])  # shares 16 s / sum(s), one each at least
    for m in (2, 4, 8):  # every finer mesh of the family halves every panel
        np.testing.assert_array_equal(panel_counts(spans, 16 * m), m * k16)
    assert BASE_PANELS == 16
    np.testing.assert_array_equal(panel_counts([6.0, 3.0, 1.0], 20), [12, 6, 2])  # exact shares
    np.testing.assert_array_equal(panel_counts([6.0, 3.0, 1.0], 40), [24, 12, 4])
    np.testing.assert_array_equal(panel_counts([5.0, 0.01, 0.01], 4), [2, 1, 1])  # the minimum taken back
    with pytest.raises(JaxwingInputError, match="n_span: 2 panels for 3 partitions"):
        panel_counts([1.0, 1.0, 1.0], 2)


def test_design_refuses_a_bad_mesh_and_sizing_mode():
    from jaxwing.design.sizing import design_aircraft

    ac = loads_aircraft(SMALL, "small.toml")
    for bad, word in ((0, "n_span: must be at least 1"), (2.5, "n_span: must be an integer")):
        with pytest.raises(JaxwingInputError, match=word):
            design_aircraft(ac, n_span=bad)
    with pytest.raises(JaxwingInputError, match="sizing.*'physics'.*rational"):
        design_aircraft(ac, sizing="physics")


def test_sizing_derivatives_through_the_roll_unknowns_match_finite_differences(wing):
    # The walls the roll cases ask for, as functions of the wall thicknesses (here one
    # scale s of a tapered design) and the aileron deflection, differentiated through
    # the equilibria with their roll unknowns (implicitly: the steady roll rate, the
    # roll acceleration with the inertia of the structure that s also scales) against
    # Richardson-extrapolated central differences of fresh solves.
    import jax

    from jaxwing.coupling.equilibrium import CoupledNewton
    from jaxwing.design.response import case_response, required_thicknesses
    from jaxwing.design.sizing import default_aero
    from jaxwing.loads.cases import critical_load_cases

    ac, _ = wing
    full = build_design_model(ac, full_span=True)
    nn = full.n_half_nodes
    t0 = WingboxThicknesses.uniform(jnp.linspace(8e-3, 1e-3, nn), jnp.linspace(5e-3, 1e-3, nn))
    solver = CoupledNewton(rtol=1e-11, check_divergence=False)
    for case in critical_load_cases(ac, include=["roll"]):
        assert case.kind in ("roll_steady", "roll_acceleration")

        def walls(theta, case=case):
            s, delta = theta
            c = eqx.tree_at(lambda k: k.control_deflections_rad, case, case.control_deflections_rad * delta)
            t = jax.tree.map(lambda a: s * a, unfold_half(full, t0))
            r = case_response(full, c, t, default_aero(), solver)
            need = required_thicknesses(full, r, SEED_K_E, 1e-6)
            return jnp.stack([jnp.sum(need.upper_skin), jnp.sum(need.front_spar),
                              r.solution.roll_rate + r.solution.roll_acceleration])

        # one program for the values and the tangent (forward mode, implicit)
        jvp = jax.jit(lambda th, e: jax.jvp(walls, (th,), (e,)))  # noqa: B023
        theta0 = jnp.array([1.0, 1.0])
        for j, h in enumerate((1e-3, 1e-3)):
            e = jnp.zeros(2).at[j].set(1.0)
            exact = np.asarray(jvp(theta0, e)[1])
            f = lambda th: np.asarray(jvp(th, e)[0])  # noqa: E731,B023
            fd = (4 * (f(theta0 + 0.5 * h * e) - f(theta0 - 0.5 * h * e)) / h
                  - (f(theta0 + h * e) - f(theta0 - h * e)) / (2 * h)) / 3
            assert np.all(np.isfinite(exact)) and abs(exact[2]) > 0
            np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(fd)), err_msg=f"{case.name} {j}")


def test_design_mesh_puts_nodes_on_the_aileron_edges_without_changing_the_wing():
    """`split_at_controls` cuts the A320's outboard partition at the aileron's ends
    (eta 0.68 and 0.9): the new sections lie on the ruled surface of the file's
    partition (leading and trailing edges to 1e-9 m: the chord vector blends
    linearly, so the twist is chord-weighted, not linear), and a design model's
    nodes then sit on both edges."""
    import dataclasses as dc

    from jaxwing.design.build import split_at_controls
    from jaxwing.geometry.planform import lifting_surfaces, sections

    ac = load_aircraft("a320_200")
    s = ac.surfaces[0]
    parts = split_at_controls(s)
    assert len(parts) == len(s.partitions) + 2
    assert sum(p.span_m for p in parts) == pytest.approx(sum(p.span_m for p in s.partitions), rel=1e-14)
    split = dc.replace(ac, surfaces=(dc.replace(s, partitions=parts),) + tuple(ac.surfaces[1:]))
    S0, S1 = sections(lifting_surfaces(ac)[0]), sections(lifting_surfaces(split)[0])
    spans = np.array([p.span_m for p in s.partitions])
    eta0 = np.concatenate([[0.0], np.cumsum(spans)]) / spans.sum()
    for k, e in ((3, 0.68), (4, 0.9)):  # the new sections, inside the file's last partition
        f = (e - eta0[2]) / (eta0[3] - eta0[2])
        for edge in ("leading_edge", "trailing_edge"):
            a = np.asarray(getattr(S0, edge))
            np.testing.assert_allclose(np.asarray(getattr(S1, edge))[k], (1 - f) * a[2] + f * a[3], atol=1e-9)
    dm = build_design_model(ac, n_span=16, span_spacing="cosine")
    eta = np.asarray(dm.node_eta)  # along the beam line (mid-spar), so within 1e-4 of the file's eta
    assert dm.n_elements == 16 and np.min(np.abs(eta - 0.68)) < 1e-4 and np.min(np.abs(eta - 0.9)) < 1e-4
