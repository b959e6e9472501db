"""CS-25 manoeuvre and gust load factors, and the critical load-case generator.

References (not jaxwing's numbers):
* CS-25 / FAR 25.337(b): n = 2.1 + 24000 / (W + 10000), W in lb, 2.5 <= n <= 3.8.
* CS 25.341(a)(5): U_ref = 17.07 m/s EAS at sea level, 13.41 m/s at 4572 m, 6.36 m/s at
  18288 m (in FAR 25.341 units: 56, 44 and 20.86 ft/s at 0, 15,000 and 60,000 ft); half at
  V_D. CS 25.341(a)(6): flight profile alleviation factor F_g.
* Pratt-Walker gust formula in the old FAR 25.341 (imperial) form,
  dn = K_g U_de V a / (498 W/S) with U_de ft/s, V knots EAS, W/S lb/ft^2, and
  K_g = 0.88 mu / (5.3 + mu), mu = 2 (W/S) / (rho c a g) in slug/ft^3, ft, ft/s^2: an
  independent unit system for the SI implementation (the constant 498 is rounded, so the
  tolerance is 0.3 %).
* Seed thesis 2.5.2 / 4.2.1: 2.5g pull-up at v_D and MTOW, roll at 1.667g at v_C, gusts
  at MZFW at v_C.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing._checks import JaxwingInputError
from jaxwing.aircraft import load_aircraft
from jaxwing.loads import gust as gl
from jaxwing.loads import speeds as sp
from jaxwing.loads.cases import LoadCase, critical_load_cases, make_load_case, stack_load_cases
from conftest import central_fd, rel_err

LB = 0.45359237  # kg
FT = 0.3048  # m
KT = 1852.0 / 3600.0  # m/s


@pytest.mark.parametrize(
    "w_lb, n",
    [(50000.0, 2.5), (160000.0, 2.5), (20000.0, 2.9), (30000.0, 2.7), (4000.0, 3.8)],
)
def test_limit_manoeuvre_load_factor_cs25_337(w_lb, n):
    assert float(gl.limit_manoeuvre_load_factor(w_lb * LB)) == pytest.approx(n, rel=1e-12)


def test_negative_limit_and_v_n_envelope():
    assert float(gl.negative_manoeuvre_load_factor(150.0, 181.0, 208.15)) == -1.0
    assert float(gl.negative_manoeuvre_load_factor(208.15, 181.0, 208.15)) == pytest.approx(0.0, abs=1e-12)
    n_max, n_min = gl.manoeuvre_envelope(jnp.array([60.0, 208.15]), 73500.0, 122.4, 1.5, -1.0, 181.0, 208.15)
    # 60 m/s EAS: stall line n = rho0 V^2 S CLmax / (2 m g)
    # (rel 1e-7: jaxwing's rho0 = p0 / (R T0) = 1.2250000181 kg/m^3)
    assert float(n_max[0]) == pytest.approx(1.225 * 60.0**2 * 122.4 * 1.5 / (2 * 73500.0 * 9.80665), rel=1e-7)
    assert float(n_max[1]) == 2.5
    assert float(n_min[1]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    "h_m, u",
    [(0.0, 17.07), (4572.0, 13.41), (18288.0, 6.36), (2286.0, 15.24), (10000.0, 13.41 - (10000 - 4572) / 13716 * 7.05)],
)
def test_reference_gust_velocity_cs25_341(h_m, u):
    assert float(gl.reference_gust_velocity(h_m)) == pytest.approx(u, rel=1e-12)


def test_reference_gust_velocity_in_far_units():
    ft_s = [float(gl.reference_gust_velocity(h * FT)) / FT for h in (0.0, 15000.0, 60000.0)]
    np.testing.assert_allclose(ft_s, [56.0, 44.0, 20.86], atol=0.02)  # FAR 25.341(a)(5), ft/s EAS


def test_gust_speed_factor_halves_at_vd():
    k = gl.gust_speed_factor(jnp.array([150.0, 181.0, 194.575, 208.15, 230.0]), 181.0, 208.15)
    np.testing.assert_allclose(k, [1.0, 1.0, 0.75, 0.5, 0.5], rtol=1e-12)


def test_flight_profile_alleviation_factor_by_hand():
    """CS 25.341(a)(6) with the A320 masses 73.5 / 64.5 / 61.0 t, Z_mo = 12131 m."""
    r1, r2 = 64500.0 / 73500.0, 61000.0 / 73500.0
    fg0 = 0.5 * ((1 - 12131.0 / 76200.0) + np.sqrt(r2 * np.tan(np.pi * r1 / 4)))
    assert float(gl.flight_profile_alleviation(0.0, 73500.0, 64500.0, 61000.0, 12131.0)) == pytest.approx(fg0, rel=1e-12)
    half = gl.flight_profile_alleviation(6065.5, 73500.0, 64500.0, 61000.0, 12131.0)
    assert float(half) == pytest.approx(0.5 * (fg0 + 1.0), rel=1e-12)
    assert float(gl.flight_profile_alleviation(13000.0, 73500.0, 64500.0, 61000.0, 12131.0)) == 1.0


def test_gust_load_factor_against_the_imperial_pratt_formula():
    m, s, cbar, a, v, u, rho = 61000.0, 122.4, 3.589, 5.0, 181.0, 12.0, 0.36392  # rho: ISA 11 km
    w_s_psf = (m / LB) / (s / FT**2)
    rho_slug = rho * 0.00194032 / 1.0  # 1 kg/m^3 = 0.00194032 slug/ft^3
    mu = 2 * w_s_psf / (rho_slug * (cbar / FT) * a * 32.17405)
    kg = 0.88 * mu / (5.3 + mu)
    dn_far = kg * (u / FT) * (v / KT) * a / (498.0 * w_s_psf)
    dn = gl.gust_load_factor_increment(v, u, m, s, a, altitude_m=11000.0, mean_chord_m=cbar)
    assert float(gl.gust_mass_ratio(m, s, rho, cbar, a)) == pytest.approx(mu, rel=1e-5)
    assert float(dn) == pytest.approx(dn_far, rel=3e-3)
    # seed eq. 90 (no alleviation): dn = rho0 V a U S / (2 m g) in EAS
    sharp = gl.gust_load_factor_increment(v, u, m, s, a, gust_model="sharp_edge")
    assert float(sharp) == pytest.approx(1.225 * v * a * u * s / (2 * m * 9.80665), rel=1e-7)
    assert float(dn / sharp) == pytest.approx(kg, rel=1e-5)


def test_gust_load_factor_gradients():
    x0 = np.array([181.0, 12.0, 61000.0, 122.4, 5.0, 9000.0, 3.589])

    @jax.jit  # one compilation instead of eager dispatch for 15 evaluations
    def f(x):
        return gl.gust_load_factor_increment(x[0], x[1], x[2], x[3], x[4], altitude_m=x[5], mean_chord_m=x[6])

    h = 1e-6 * np.abs(x0)
    assert rel_err(jax.grad(f)(jnp.asarray(x0)), central_fd(f, x0, h)) < 1e-6

    y0 = np.array([6000.0, 73500.0, 64500.0, 61000.0, 12131.0])

    @jax.jit
    def g(y):
        return gl.design_gust_velocity(y[0], 181.0, 181.0, 208.15, gl.flight_profile_alleviation(*y))

    assert rel_err(jax.grad(g)(jnp.asarray(y0)), central_fd(g, y0, 1e-6 * np.abs(y0))) < 1e-6


# ---- critical cases --------------------------------------------------------------------


@pytest.fixture(scope="module")
def a320():
    return load_aircraft("a320_200")


def test_a320_critical_cases_are_the_seeds_four(a320):
    cases = critical_load_cases(a320, 5.0)
    # "roll" stands for the two rational roll cases of CS 25.349(a) (the file's
    # roll_reaction = "rational"), "root" for the seed-mode root reaction
    assert [c.name for c in cases] == ["pullup", "roll_steady", "roll_acceleration", "gust_up_vc", "gust_down_vc"]
    pull, roll, roll_acc, up, down = cases
    assert roll.kind == "roll_steady" and roll_acc.kind == "roll_acceleration"
    for c in (roll, roll_acc):
        assert float(c.load_factor) == pytest.approx(2.5 * 2 / 3) and not c.symmetric
    (root,) = critical_load_cases(a320, 5.0, include=["roll"], roll_reaction="root")
    assert root.name == root.kind == "roll_root" and not root.symmetric
    np.testing.assert_allclose(root.control_deflections_rad, roll.control_deflections_rad)
    with pytest.raises(JaxwingInputError, match="roll_reaction"):
        critical_load_cases(a320, 5.0, include=["roll"], roll_reaction="fuselage")
    # 2.5g pull-up at v_D and MTOW, at the seed's design dynamic pressure (Table 6)
    assert float(pull.load_factor) == 2.5 and float(pull.mass_kg) == 73500.0
    assert float(pull.eas_m_s) == pytest.approx(208.15)
    assert float(pull.dynamic_pressure_pa) == pytest.approx(26537.0, abs=0.5)
    assert float(pull.mach) == pytest.approx(1.07 * 0.82, rel=1e-9)  # at the M_D crossover
    # roll at v_C, 2/3 of 2.5 (seed: 1.667g), full aileron, not symmetric
    assert float(roll.load_factor) == pytest.approx(2.5 * 2 / 3) and not roll.symmetric
    assert float(roll.eas_m_s) == pytest.approx(181.0)
    np.testing.assert_allclose(roll.control_deflections_rad, [np.radians(25.0)])
    # gusts at MZFW without fuel, symmetric about 1g
    for c in (up, down):
        assert float(c.mass_kg) == 61000.0 and float(c.wing_fuel_mass_kg) == 0.0
    assert float(up.load_factor + down.load_factor) == pytest.approx(2.0)
    assert float(up.gust_velocity_eas_m_s) == -float(down.gust_velocity_eas_m_s) > 0


def test_gust_case_load_factor_is_the_hand_formula(a320):
    (up,) = critical_load_cases(a320, 5.0, include=["gust_up_vc"], gust_model="sharp_edge", flight_profile_alleviation=False)
    h = float(up.altitude_m)
    u_ref = 13.41 - (h - 4572.0) / 13716.0 * 7.05  # CS 25.341 between 15,000 and 60,000 ft
    assert float(up.gust_velocity_eas_m_s) == pytest.approx(u_ref, rel=1e-12)
    dn = 1.225 * 181.0 * 5.0 * u_ref * 122.4 / (2 * 61000.0 * 9.80665)  # seed eq. 90
    assert float(up.load_factor) == pytest.approx(1.0 + dn, rel=1e-7)


def test_vd_gusts_use_half_the_reference_velocity(a320):
    vc, vd = critical_load_cases(a320, 5.0, include=["gust_up_vc", "gust_up_vd"], flight_profile_alleviation=False)
    h = float(vc.altitude_m)
    assert float(vd.altitude_m) == h  # both at the design altitude (the default candidate)
    # at the design altitude v_D is on its M_D segment (placard): EAS of M_D = 1.07 * 0.82
    assert float(vd.eas_m_s) == pytest.approx(float(sp.eas_from_mach(1.07 * 0.82, h)), rel=1e-12)
    assert float(vd.eas_m_s) < 208.15
    ratio = float(vd.gust_velocity_eas_m_s / vc.gust_velocity_eas_m_s)
    assert ratio == pytest.approx(0.5, rel=1e-12)


def test_gust_altitude_search_picks_the_worst(a320):
    alts = [0.0, 3000.0, 6000.0]
    (up,) = critical_load_cases(a320, 5.0, include=["gust_up_vc"], gust_altitudes_m=alts)
    each = [float(critical_load_cases(a320, 5.0, include=["gust_up_vc"], gust_altitudes_m=[h])[0].load_factor) for h in alts]
    assert float(up.load_factor) == pytest.approx(max(each), rel=1e-12)


def test_lift_slope_may_be_a_function_of_mach(a320):
    pg = lambda mach: 5.0 / jnp.sqrt(1 - mach**2)  # noqa: E731  (Prandtl-Glauert)
    (a,) = critical_load_cases(a320, pg, include=["gust_up_vc"])
    (b,) = critical_load_cases(a320, 5.0 / np.sqrt(1 - 0.82**2), include=["gust_up_vc"])
    assert float(a.load_factor) == pytest.approx(float(b.load_factor), rel=1e-9)


def test_gust_cases_without_lift_slope_say_so(a320):
    with pytest.raises(JaxwingInputError, match="lift_slope_per_rad"):
        critical_load_cases(a320)
    assert [c.name for c in critical_load_cases(a320, include=["pullup", "pushover", "cruise_1g"])] == [
        "pullup", "pushover", "cruise_1g"]


def test_lateral_gust_only_for_configurations_with_fins(a320):
    with pytest.raises(JaxwingInputError, match="fin or winglet"):
        critical_load_cases(a320, 5.0, include=["lateral_gust_vc"])
    ge = load_aircraft("global_express")  # winglets
    (lat,) = critical_load_cases(ge, 5.0, include=["lateral_gust_vc"])
    assert not lat.symmetric and float(lat.load_factor) == 1.0
    assert float(lat.sideslip_rad) == pytest.approx(np.arctan(float(lat.gust_velocity_eas_m_s) / float(lat.eas_m_s)))


def test_box_wing_cases_are_the_theses_1g_and_2p5g():
    cases = critical_load_cases(load_aircraft("box_wing"))
    assert [c.name for c in cases] == ["cruise_1g", "pullup"]
    assert float(cases[1].eas_m_s) == 200.0 and float(cases[0].eas_m_s) == pytest.approx(180.0)
    assert float(cases[1].load_factor) == 2.5 and float(cases[1].mass_kg) == 167000.0


def test_pullup_dynamic_pressure_is_differentiable_in_vd(a320):
    def q(vd):
        ds = sp.design_speeds_from_eas(181.0, 0.82, v_d_eas=vd[0])
        (c,) = critical_load_cases(a320, include=["pullup"], design_speeds=ds)
        return c.dynamic_pressure_pa

    g = jax.grad(q)(jnp.array([208.15]))
    assert float(g[0]) == pytest.approx(1.225 * 208.15, rel=1e-7)


def test_cases_stack_for_vmap(a320):
    cases = critical_load_cases(a320, 5.0)
    s = stack_load_cases(cases)
    assert s.load_factor.shape == (5,) and s.control_deflections_rad.shape == (5, 1)
    assert not s.symmetric
    q = jax.vmap(lambda c: c.dynamic_pressure_pa)(s)
    np.testing.assert_allclose(q, [c.dynamic_pressure_pa for c in cases])


def test_make_load_case_fills_mach_from_eas():
    c = make_load_case("check", mass_kg=70000.0, eas_m_s=150.0, altitude_m=10000.0, load_factor=1.0, n_controls=2)
    assert isinstance(c, LoadCase) and c.control_deflections_rad.shape == (2,)
    assert float(c.mach) == pytest.approx(float(sp.mach_from_eas(150.0, 10000.0)))
    assert float(c.tas_m_s * jnp.sqrt(c.density_kg_m3 / 1.225)) == pytest.approx(150.0)


def test_remaining_public_functions_have_finite_difference_gradients():
    """One Jacobian for the conversions and envelope pieces not checked above."""
    x0 = np.array([150.0, 7000.0, 9000.0, 185.0, 60.0, 20000.0 * LB])  # EAS, h, h_gust, V, V_low, mass

    @jax.jit
    def f(x):
        eas, h, hg, v, vlow, mass = x
        n_max, n_min = gl.manoeuvre_envelope(vlow, mass, 122.4, 1.5, -1.0, 181.0, 208.15)
        return jnp.stack([
            sp.tas_from_eas(eas, h),
            sp.mach_from_cas(eas, h),
            sp.eas_from_cas(eas, h),
            sp.cas_from_eas(eas, h),
            gl.reference_gust_velocity(hg),
            gl.gust_speed_factor(v, 181.0, 208.15),
            gl.negative_manoeuvre_load_factor(v, 181.0, 208.15),
            n_max,
            n_min,
            gl.limit_manoeuvre_load_factor(mass),  # 20,000 lb: unclipped branch
        ])

    jac = np.asarray(jax.jacfwd(f)(jnp.asarray(x0)))
    steps = 1e-6 * np.abs(x0)
    fd = np.stack([(np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * e[i])
                   for i, e in enumerate(np.diag(steps))], axis=1)
    for r in range(jac.shape[0]):
        assert rel_err(jac[r], fd[r]) < 1e-6, r


# ---- roll: which control deflects, and how much of the mesh it covers ------------------


def test_b747_roll_at_vc_deflects_the_inboard_high_speed_aileron_only():
    # The 747's outboard (low-speed) ailerons are locked out with the flaps up; at v_C
    # only the inboard aileron behind the inboard nacelle (eta 0.408) acts (sources in
    # the definition file).
    ac = load_aircraft("b747_100")
    (roll,) = critical_load_cases(ac, include=["roll_steady"])
    assert [c.name for c in ac.controls] == ["inboard_aileron"]
    (ail,) = ac.surfaces[0].controls
    assert ail.antisymmetric and ail.eta_start < 0.408 + 0.05 and ail.eta_end < 0.5
    np.testing.assert_allclose(roll.control_deflections_rad, [np.radians(20.0)])
    assert float(roll.load_factor) == pytest.approx(2.5 * 2 / 3) and not roll.symmetric


@pytest.mark.parametrize("n_span, spacing", [(5, "cosine"), (13, "uniform")])
def test_a_partly_covered_strip_carries_the_deflection_in_proportion(n_span, spacing):
    # The aileron's effective span, sum over strips of gain x strip width in eta, is the
    # requested eta_end - eta_start = 0.31 on every mesh (the old snapping to whole
    # strips moved each end by up to half a strip, so the roll case changed with the mesh).
    from jaxwing.geometry import ControlSurface, LiftingSurface, Partition, surface_mesh
    from jaxwing.geometry.mesh import station_eta

    ail = ControlSurface("aileron", 0.62, 0.93, hinge=0.72, antisymmetric=True, index=0)
    w = LiftingSurface("wing", [0, 0, 0], [Partition(6.0, 5.0, 3.5, n_span=max(1, n_span // 3)),
                                           Partition(9.0, 3.5, 1.5, n_span=n_span)],
                       controls=(ail,), n_chord=8, span_spacing=spacing)
    eta = np.asarray(station_eta(w))
    half, full = surface_mesh(w), surface_mesh(w, full_span=True)
    gain = np.asarray(half.control_gain)
    # chordwise the hinge still snaps: 8 uniform panels, hinge 0.72 -> the last two rows
    assert np.all(gain[:6] == 0.0)
    np.testing.assert_array_equal(gain[6], gain[7])
    assert np.all((gain >= 0.0) & (gain <= 1.0))
    assert float(np.sum(gain[7] * np.diff(eta))) == pytest.approx(0.31, abs=1e-12)
    # full span: the left half is the mirror image with the opposite sign (antisymmetric)
    ns = gain.shape[1]
    np.testing.assert_array_equal(np.asarray(full.control_gain)[:, :ns], -gain[:, ::-1])
    np.testing.assert_array_equal(np.asarray(full.control_gain)[:, ns:], gain)


def test_roll_acceleration_of_a_rigid_wing_balances_the_aileron_couple_exactly():
    # Hand calculation (CS 25.349(a)(1), initial roll at zero rate): a straight wing
    # y in [-s, s], z = 0, uniform m' = 300 kg/m in n = 4 elements per side, and an
    # engine of 2000 kg on each side at node y = +-s/2 with its centre 2 m ahead and 1 m
    # below. By hand, midpoint rule: sum_k h ((k - 1/2) h)^2 = s^3/3 (1 - 1/(4 n^2)) per
    # side, so I = 2 m' s^3/3 (1 - 1/(4 n^2)) + 2 * 2000 ((s/2)^2 + 1^2).
    from jaxwing.loads.cases import roll_acceleration, roll_acceleration_loads, roll_inertia_kg_m2
    from jaxwing.structures import PointMasses, SectionStiffness, beam_model
    from jaxwing.structures.loads import consistent_nodal_loads

    s, n, mp = 12.0, 4, 300.0
    y = np.linspace(-s, s, 2 * n + 1)
    nodes = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    sec = SectionStiffness.euler_bernoulli(np.full(2 * n, 1e9), np.full(2 * n, 1e8), np.full(2 * n, 1e9), np.full(2 * n, 1e10))
    beam = beam_model(nodes, sec, clamped=(n,))
    pm = PointMasses([n - n // 2, n + n // 2], [2000.0, 2000.0], [[-2.0, 0.0, -1.0], [-2.0, 0.0, -1.0]])
    m_line = jnp.full(2 * n, mp)
    inertia = roll_inertia_kg_m2(beam, m_line, pm)
    by_hand = 2 * mp * s**3 / 3 * (1 - 1 / (4 * n**2)) + 2 * 2000.0 * ((s / 2) ** 2 + 1.0)
    assert float(inertia) == pytest.approx(by_hand, rel=1e-13)

    # The aileron couple: +F up at y = +0.8 s, -F at -0.8 s.
    F, ya = 5.0e4, 0.8 * s
    rolling_moment = 2 * F * ya  # about +x (x aft, y right, z up): lifts the right wing
    pdot = roll_acceleration(rolling_moment, inertia)
    assert float(pdot) == pytest.approx(rolling_moment / by_hand, rel=1e-13)
    loads = roll_acceleration_loads(beam, m_line, pm, pdot)
    f = np.asarray(consistent_nodal_loads(beam, loads.distributed) + loads.nodal)
    # the vertical inertial forces are antisymmetric (no net lift); the engines below the
    # roll axis (z = -1 m) are accelerated sideways: F_y = m p_dot z per engine
    assert abs(f[:, 2].sum()) < 1e-9 * F and abs(f[:, 0].sum()) == 0.0
    assert f[:, 1].sum() == pytest.approx(2 * 2000.0 * float(pdot) * -1.0, rel=1e-12)
    mx = np.sum(nodes[:, 1] * f[:, 2] - nodes[:, 2] * f[:, 1]) + f[:, 3].sum()
    assert mx == pytest.approx(-rolling_moment, rel=1e-12)
    # the inertia resists the roll: the right tip, pushed up by the couple, is loaded down
    assert float(loads.distributed[-1, 2]) < 0.0 < float(loads.distributed[0, 2])
    # with fuselage and tail inertia I_rest the root reacts the share I_rest / I_total
    pdot_rest = roll_acceleration(rolling_moment, inertia, other_inertia_kg_m2=inertia)
    assert float(pdot_rest) == pytest.approx(0.5 * float(pdot), rel=1e-13)


def test_roll_cases_need_an_aileron():
    # the test wing without its aileron: every roll case is refused by name
    from jaxwing.aircraft import parse_aircraft, tomllib  # tomli on Python 3.10
    from test_aircraft_files import BASE

    d = tomllib.loads(BASE)
    for s in d["surfaces"]:
        s.pop("controls", None)
    ac = parse_aircraft(d, "no_aileron.toml")
    assert not ac.controls
    for name in ("roll", "roll_steady", "roll_acceleration", "roll_root"):
        with pytest.raises(JaxwingInputError, match=f"{name if name != 'roll' else 'roll_steady'}: the aircraft has no "
                                                    "antisymmetric control"):
            critical_load_cases(ac, 5.0, include=[name])
