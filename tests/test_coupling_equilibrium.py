"""Static aeroelastic equilibrium: limits, trim, solver agreement, the re-assembled
residual, divergence (and its refusal), bad states, gradients.

All cases use one small wing (8 strips x 2 chordwise panels, 8 beam elements) and as
few compiled solves as possible (test time): a plain Newton solve (`throw=True`), a
trimmed one (`throw=False`), the staggered loop and the naive re-assembly; stiffnesses,
densities and targets change as arrays, not shapes.
"""

import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import richardson_fd

from jaxwing._checks import JaxwingInputError, equinox_message
from jaxwing._lapack import BATCHED_LAPACK_CAN_HANG
from jaxwing.aerodynamics.airfoil import LinearAirfoil
from jaxwing.aerodynamics.interface import Reference, flight_state
from jaxwing.aerodynamics.lifting_line import LiftingLine
from jaxwing.aerodynamics.vlm import VortexLattice
from jaxwing.coupling.equilibrium import (
    ABOVE_DIVERGENCE,
    BEYOND_VALIDITY,
    SUCCESSFUL,
    AeroelasticError,
    TRIM_UNREACHABLE,
    AeroelasticModel,
    CoupledNewton,
    Staggered,
    solve_aeroelastic,
)
from jaxwing.coupling.stability import divergence_dynamic_pressure
from jaxwing.geometry.elastic_axis import elastic_axis, mesh_beam_map
from jaxwing.geometry.mesh import surface_mesh
from jaxwing.geometry.planform import LiftingSurface, Partition
from jaxwing.structures.loads import Loads
from jaxwing.structures.model import beam_model
from jaxwing.structures.stiffness import SectionStiffness

SPAN, CHORD = 10.0, 1.0
AERO = VortexLattice()
V, RHO = 50.0, 1.225
FLIGHT = flight_state(V, RHO, alpha=0.05, control_deflections=[0.0])
Q_INF = 0.5 * RHO * V**2
TARGET = Q_INF * 2 * SPAN * CHORD * 0.3  # CL 0.3


def _wing(sweep=0.0, ns=8, front=0.3, rear=0.5):
    surf = LiftingSurface("wing", [0, 0, 0], [Partition(SPAN, CHORD, n_span=ns, sweep=sweep, front_spar=front,
                                                        rear_spar=rear)], n_chord=2)
    return surface_mesh(surf), elastic_axis(surf)


def _model(EI=1e6, GJ=2e5, sweep=0.0):
    mesh, ax = _wing(sweep)
    ne = ax.n_elements
    f = lambda v: jnp.full(ne, v) if jnp.ndim(v) == 0 else jnp.asarray(v)
    sec = SectionStiffness.euler_bernoulli(f(1e9), f(GJ), f(EI), f(50 * EI) if jnp.ndim(EI) == 0 else 50 * f(EI))
    S = beam_model(ax.nodes, sec, ax.up, clamped=(0,))
    ref = Reference(jnp.asarray(2 * SPAN * CHORD), jnp.asarray(CHORD), jnp.asarray(2 * SPAN), jnp.zeros(3))
    return AeroelasticModel(S, (mesh,), (mesh_beam_map(ax),), ref)


def _flight(density=RHO):
    return flight_state(V, density, alpha=0.05, control_deflections=[0.0])


def _solve(model, flight=FLIGHT):  # the plain Newton solve: one compile
    return solve_aeroelastic(model, AERO, flight, Loads.zeros(model.structure))


def _trim(model, target, **kw):  # the trimmed Newton solve: one compile
    return solve_aeroelastic(model, AERO, FLIGHT, Loads.zeros(model.structure), lift_target=target,
                             throw=False, **kw)


@pytest.fixture(scope="module")
def flexible():
    m = _model()
    return m, _solve(m)


@pytest.fixture(scope="module")
def q_divergence():
    return divergence_dynamic_pressure(_model(), AERO, FLIGHT)


def test_stiff_structure_converges_to_rigid_aerodynamics():
    rigid = AERO(_model().meshes, FLIGHT, _model().reference)
    dev = []
    for k in (1e2, 1e4):
        sol = _solve(_model(1e6 * k, 2e5 * k))
        dev.append(float(sol.loads.CL / rigid.CL - 1))
    # Elastic twist, and so the lift change, vanish like 1/stiffness (to first order:
    # the ratio of the deviations is the stiffness ratio within 2 %).
    assert 0 < dev[1] < 3e-5
    np.testing.assert_allclose(dev[0] / dev[1], 100.0, rtol=0.02)


def test_newton_and_staggered_find_the_same_equilibrium(flexible):
    m, a = flexible
    b = solve_aeroelastic(m, AERO, FLIGHT, Loads.zeros(m.structure), solver=Staggered(), throw=False)
    assert b.converged
    # This wing is very flexible (tip deflection 6.7 % of the span, 5 deg elastic
    # twist); Newton's passes on the re-frozen influence stay few.
    assert int(a.num_steps) <= 12
    assert int(b.num_steps) > int(a.num_steps)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9 * float(jnp.max(jnp.abs(a.q))) + 1e-12)
    # Both check divergence with the influence assembled at the state reached and
    # frozen: the same q_D at the same equilibrium (to the states' 1e-9 agreement).
    np.testing.assert_allclose(float(b.divergence_pressure), float(a.divergence_pressure), rtol=1e-6)
    # An elastic straight wing with the elastic axis behind the quarter chord twists
    # nose up and lifts more than the rigid one (below divergence).
    rigid = AERO(m.meshes, FLIGHT, m.reference)
    assert a.loads.CL > rigid.CL and a.q[-1, 4] > 0


def test_staggered_derivative_matches_finite_differences(flexible):
    # The staggered loop forms no Jacobian; its implicit rule forms the exact one of
    # the re-assembled residual it solves (the default refreeze=True loop). Forward
    # mode w.r.t. the density (the dynamic pressure) against central differences of
    # the same solve, the values taken from the same compiled jvp (one compilation;
    # linear beam, no divergence check: neither is what is tested here).
    m, _ = flexible
    solver = Staggered(nonlinear=False, check_divergence=False)

    def tip(rho):
        return solve_aeroelastic(m, AERO, _flight(rho), Loads.zeros(m.structure), solver=solver).q[-1, 2]

    value_and_tangent = jax.jit(lambda rho: jax.jvp(tip, (rho,), (jnp.ones_like(rho),)))
    d = float(value_and_tangent(jnp.asarray(RHO))[1])
    h = 1e-4 * RHO
    fd = (float(value_and_tangent(jnp.asarray(RHO + h))[0])
          - float(value_and_tangent(jnp.asarray(RHO - h))[0])) / (2 * h)
    # central differences: truncation ~(h/rho)^2 ~ 1e-8 and round-off ~1e-9 / 1e-4
    # relative; the loop converges to rtol 1e-9
    assert abs(d - fd) <= 1e-6 * abs(fd)


@pytest.mark.parametrize("trim", [False, True])
def test_rule_jacobian_is_the_reassembled_residuals(flexible, trim):
    # The implicit rule (staggered loop, and the Newton on the JAX kernels) forms its
    # Jacobian from the influence frozen at the solution with its circulation (the
    # lattice's geometry change) plus one JVP through the assembly for the alpha column,
    # instead of forward-mode AD over every DOF through the assembly: the same matrix to
    # rounding, at the deformed equilibrium of the flexible wing, trimmed (alpha a
    # state) or not.
    from jaxwing.coupling import equilibrium as eq

    m, sol = flexible
    S = m.structure
    x = jnp.reshape(sol.q, -1)[S.rep]
    if trim:
        x = jnp.concatenate([x, jnp.asarray(FLIGHT.alpha)[None]])
    params = (m, AERO, FLIGHT, Loads.zeros(S), jnp.asarray(TARGET), None)
    static = (trim, True)
    J_rule = jax.jit(lambda x, p: eq._internal_jacobian(x, p, static) + jax.jacfwd(lambda y: eq._linearised(y, p, fn=eq._external, static=static))(x))(x, params)
    J_ad = jax.jit(lambda x, p: eq._residual_and_jacobian(x, p, static)[1][0])(x, params)
    # compared on the aerodynamic part (J - K, the structural tangent K is common and
    # its axial terms are 1e5 times larger)
    K = eq._internal_jacobian(x, params, static)
    aero_rule, aero_ad = J_rule - K, J_ad - K
    scale = float(jnp.max(jnp.abs(aero_ad)))
    assert scale > 0
    # measured 2.6e-11 (fixed alpha) and 1.1e-11 (trimmed) of the largest entry: the
    # rounding of the near-collinear bound-segment pairs' derivatives; without the exact
    # alpha column the trimmed case is 1.5e-3 off
    np.testing.assert_allclose(aero_rule, aero_ad, rtol=0, atol=1e-9 * scale)


def test_rule_tangents_of_the_lattice_parameters_match_finite_differences(flexible):
    # The implicit rule differentiates the re-assembled residual w.r.t. the parameters
    # through the influence frozen at the solution with its circulation (exact for the
    # geometry), plus a column through the assembly for alpha and Mach, which move the
    # lattice itself (wake direction, Prandtl-Glauert stretch): against central
    # differences of the solve, for alpha, Mach and a jig twist mode (outputs: tip
    # deflection, tip twist, CL). Values and tangents from one compiled linearisation.
    m, _ = flexible
    mesh = m.meshes[0]
    V0 = mesh.vertices

    def outputs(p):
        da, dm, tw = p[0], p[1], p[2]
        fl = eqx.tree_at(lambda f: (f.alpha, f.mach), FLIGHT, (FLIGHT.alpha + da, 0.4 + dm))
        ang = tw * V0[..., 1] / SPAN  # nose-up twist growing linearly to the tip
        x, z = V0[..., 0], V0[..., 2]
        V = jnp.stack([x * jnp.cos(ang) + z * jnp.sin(ang), V0[..., 1], z * jnp.cos(ang) - x * jnp.sin(ang)], -1)
        mm = eqx.tree_at(lambda a: a.meshes, m, (eqx.tree_at(lambda s: s.vertices, mesh, V),))
        sol = solve_aeroelastic(mm, AERO, fl, Loads.zeros(m.structure), solver=CoupledNewton(check_divergence=False))
        return jnp.stack([sol.q[-1, 2], sol.q[-1, 4], sol.loads.CL])

    p0 = jnp.zeros(3)
    value = lambda p: jax.linearize(outputs, p)[0]
    _, tangent = jax.linearize(outputs, p0)
    for i, h in enumerate((1e-5, 1e-4, 1e-5)):
        e = jnp.eye(3)[i] * h
        fd = (value(p0 + e) - value(p0 - e)) / (2 * h)
        d = tangent(jnp.eye(3)[i])
        # central differences: truncation ~h^2 and the solve's rtol 1e-9 / h relative
        np.testing.assert_allclose(d, fd, rtol=1e-6, atol=1e-6 * float(jnp.max(jnp.abs(fd))))


@pytest.mark.parametrize("kernels", ["jax", "native"])
def test_coloured_jacobian_with_a_linearisation_is_forward_mode_ad(flexible, kernels):
    # The Newton's Jacobian with a `vlm.Linearisation` (the native-kernel path) comes
    # from 36 coloured directions in the station states, decompressed by the static
    # station pattern, plus a VJP for the trim row and a JVP for alpha: it must equal
    # forward-mode AD over every DOF of the same residual, at the flexible wing's
    # equilibrium, for the wing alone and with a second surface on the same beam (a
    # tandem wing 3 m aft and 0.5 m up: the circulations couple the two), trimmed and
    # not. Measured 2e-16 of the largest entry.
    from jaxwing.coupling import equilibrium as eq

    if kernels == "native":
        from jaxwing.aerodynamics import native

        if not native.available():
            pytest.skip("native kernels not available")
    aero = VortexLattice(kernels=kernels)
    m, sol = flexible
    mesh, bmap = m.meshes[0], m.maps[0]
    aft = eqx.tree_at(lambda s: s.vertices, mesh, mesh.vertices + jnp.array([3.0, 0.0, 0.5]))
    tandem = AeroelasticModel(m.structure, (mesh, aft), (bmap, bmap), m.reference)
    S = m.structure
    for model in (m, tandem):
        for trim in (False, True):
            x = jnp.reshape(sol.q, -1)[S.rep]
            x = jnp.concatenate([x, jnp.asarray(0.06)[None]]) if trim else x
            params = (model, aero, FLIGHT, Loads.zeros(S), jnp.asarray(TARGET), None)
            static = (trim, True)
            p = eq._with_influence(params, eq._linearisation_at(x, params, static))
            r_col, J_col = jax.jit(lambda x, p: eq._coloured_external(x, p, static))(x, p)
            J_ad, r_ad = jax.jit(lambda x, p: jax.jacfwd(lambda y: (eq._external(y, p, static),) * 2,
                                                         has_aux=True)(x))(x, p)
            np.testing.assert_allclose(J_col, J_ad, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(J_ad))))
            np.testing.assert_allclose(r_col, r_ad, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(r_ad))))


def test_warm_start_at_the_equilibrium_needs_no_iteration(flexible):
    # Started at its own solution the Newton converges at its first evaluation (the same
    # compiled solve: the start is an array with or without a warm start).
    m, a = flexible
    b = solve_aeroelastic(m, AERO, FLIGHT, Loads.zeros(m.structure), q0=a.q)
    assert int(b.num_steps) == 0 < int(a.num_steps)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(a.q))))
    with pytest.raises(JaxwingInputError, match="q0"):
        solve_aeroelastic(m, AERO, FLIGHT, Loads.zeros(m.structure), q0=a.q[:-1])


def test_solved_residual_is_the_fully_reassembled_one():
    # The default re-freezes the influence on the deformed shape in outer passes: its
    # equilibrium is the one with the VLM re-assembled in every residual evaluation
    # (the naive reference), to the residual tolerance.
    m = _model()
    a = _trim(m, TARGET)
    b = _trim(m, TARGET, solver=CoupledNewton(frozen_influence=False))
    assert a.converged and b.converged
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(b.q))))
    np.testing.assert_allclose(float(a.alpha), float(b.alpha), rtol=1e-8)


def test_structural_steps_reach_the_plain_newton_equilibrium_in_fewer_evaluations():
    # With structural steps each Newton step solves the structure nonlinearly under the
    # aerodynamic loads linearised at the iterate (the default where the lattice runs on
    # the native kernels); CoupledNewton(structural_steps=0) is the plain coupled Newton
    # (the default here, 16 panels). On this very flexible wing (tip deflection ~10 % of
    # the span) both reach the same trimmed equilibrium (to the residual tolerance), the
    # structural steps with fewer aerodynamic evaluations (measured: 4 against 12).
    m = _model()
    a = _trim(m, TARGET, solver=CoupledNewton(structural_steps=20))
    b = _trim(m, TARGET)
    assert a.converged and b.converged
    assert float(jnp.max(jnp.abs(b.q[:, 2]))) > 0.05 * SPAN
    assert int(a.num_steps) < int(b.num_steps)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(b.q))))
    np.testing.assert_allclose(float(a.alpha), float(b.alpha), rtol=1e-8)


def test_reusing_the_jacobian_near_the_solution_reaches_the_same_equilibrium():
    # CoupledNewton(jacobian_reuse_rtol=r): an iterate whose predecessor's scaled residual
    # is below r gets its residual only (the aerodynamics solved there) and keeps the
    # predecessor's Jacobian (the default where the lattice runs on the native kernels,
    # with r = 1e-3 and the structural steps; off here). r = 1e-2 on this flexible wing:
    # the last two of four evaluations reuse the second one's Jacobian. The Newton's
    # convergence is linear anyway (its Jacobian lacks the influence derivative): the
    # same equilibrium to the residual tolerance (measured 5e-12), in as many iterations.
    # The divergence check linearises with the reused Jacobian, of a state one step
    # before the solution: measured 8e-4 of q_D off, 2e-3 asserted (and nonzero: the
    # option took effect).
    m = _model()
    a = _trim(m, TARGET, solver=CoupledNewton(jacobian_reuse_rtol=1e-2, structural_steps=20))
    b = _trim(m, TARGET, solver=CoupledNewton(structural_steps=20))
    assert a.converged and b.converged
    assert int(a.num_steps) <= int(b.num_steps)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(b.q))))
    np.testing.assert_allclose(float(a.alpha), float(b.alpha), rtol=1e-8)
    assert 0 < abs(float(a.divergence_pressure) / float(b.divergence_pressure) - 1) < 2e-3


def test_trim_reaches_target_and_matches_rigid_aerodynamics():
    stiff = _model(1e12, 1e12)
    sol = _trim(stiff, TARGET)
    assert sol.converged
    lift = sol.loads.total_force[2] * jnp.cos(sol.alpha) - sol.loads.total_force[0] * jnp.sin(sol.alpha)
    assert abs(float(lift) / TARGET - 1) < 1e-9
    # A (practically) rigid wing trims where the rigid VLM alone gives the target
    # CL; what is left is the elastic twist of a 1e6 times stiffer wing (~0.25e-6).
    rigid = AERO(stiff.meshes, flight_state(V, RHO, alpha=sol.alpha, control_deflections=[0.0]), stiff.reference)
    np.testing.assert_allclose(float(rigid.CL), 0.3, rtol=1e-6)


def test_divergence_of_straight_wing_against_strip_theory(q_divergence):
    # Uniform straight cantilever, torsion only: q_D = (pi/2)^2 GJ / (e c a l^2),
    # e the distance from the quarter chord (aerodynamic centre) to the elastic axis,
    # a the lift slope (Bisplinghoff, Ashley & Halfman 1955, sec. 8-2). Strip theory
    # ignores the tip loss that the VLM resolves, which unloads the outboard wing where
    # the torsion mode sin(pi y / 2 l) is largest, so the VLM value lies above it; with
    # the 3D lift slope of the wing the two agree within 15 %.
    m = _model()
    GJ = 2e5
    e = (0.4 - 0.25) * CHORD
    cl = lambda a: AERO(m.meshes, flight_state(V, RHO, alpha=a, control_deflections=[0.0]), m.reference).CL
    a3d = float((cl(0.01) - cl(-0.01)) / 0.02)
    q_strip = (np.pi / 2) ** 2 * GJ / (e * CHORD * a3d * SPAN**2)
    assert 1.0 <= q_divergence / q_strip < 1.15


def test_sweep_moves_divergence(q_divergence):
    # Forward sweep couples bending into nose-up twist and lowers q_D; aft sweep raises it.
    q = {s: divergence_dynamic_pressure(_model(sweep=s), AERO, FLIGHT) for s in (-0.3, 0.3)}
    assert q[-0.3] < q_divergence < q[0.3]


def test_every_solve_reports_its_divergence_margin(flexible, q_divergence):
    m, sol = flexible
    # q_D of the solve's own Jacobian at the equilibrium (frozen influence of the last
    # pass) against the host eigenproblem on the re-assembled residual linearised at
    # the same state: equal up to the freezing of the last pass (~1e-3). This wing is
    # very flexible, so the deformed state's q_D is 12 % above the jig's.
    assert float(sol.divergence_margin) > 0
    np.testing.assert_allclose(float(sol.divergence_pressure),
                               divergence_dynamic_pressure(m, AERO, FLIGHT, q_nodes=sol.q), rtol=1e-2)
    assert float(sol.divergence_pressure) > q_divergence


def test_lattice_derivative_makes_the_solver_divergence_check_exact(flexible):
    # With the lattice's geometry change in the Jacobian (the influence with its
    # circulation), the Jacobian's structural block is that of the re-assembled
    # residual: the same equilibrium (to the residual tolerance), and the solve's own
    # q_D equals the host eigenproblem on the re-assembled residual at that state
    # (asserted 1e-8, measured 6e-13), where the default's is 5e-3 off here (and a
    # factor 100 low on the swept A320 pull-up, 1.7e6 against 1.6e8 Pa).
    m, a = flexible
    b = solve_aeroelastic(m, AERO, FLIGHT, Loads.zeros(m.structure), solver=CoupledNewton(lattice_derivative=True))
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(a.q))))
    host = divergence_dynamic_pressure(m, AERO, FLIGHT, q_nodes=b.q)
    np.testing.assert_allclose(float(b.divergence_pressure), host, rtol=1e-8)
    assert abs(float(a.divergence_pressure) / host - 1) > 1e-5


def test_state_above_divergence_is_refused(q_divergence):
    # Beyond q_D the linear system still has a solution (the unstable, spurious
    # equilibrium) or the Newton runs away: either way the state is refused.
    m = _model()
    # Called with concrete arrays, throw=True raises on the host with what was reached.
    with pytest.raises(AeroelasticError, match="above the divergence dynamic pressure.*iterations.*alpha"):
        jax.block_until_ready(_solve(m, _flight(1.2 * q_divergence / (0.5 * V**2))))


def test_unreachable_trim_target_is_reported_with_the_state_reached():
    m = _model(1e12, 1e12)
    sol = _trim(m, Q_INF * 2 * SPAN * CHORD * 40.0)  # CL 40: beyond any lift curve
    assert int(sol.result) == TRIM_UNREACHABLE
    assert np.isfinite(float(sol.alpha)) and int(sol.num_steps) > 0 and float(sol.residual) > 1e-9


def test_converged_state_beyond_the_lattice_validity_is_reported():
    """Issue 31 item 8: at a fixed alpha of 80 deg the VLM (no stall) loads the wing
    with CL ~5 and the solve converges; the state is reported as BEYOND_VALIDITY (7),
    not as a success (the same compile as the plain solve: only alpha differs), and
    with throw=True refused with the alpha reached. At 44 deg it is a success."""
    m = _model(1e8, 2e7)
    steep = flight_state(V, RHO, alpha=np.deg2rad(80.0), control_deflections=[0.0])
    sol = solve_aeroelastic(m, AERO, steep, Loads.zeros(m.structure), throw=False)
    assert int(sol.result) == BEYOND_VALIDITY and float(sol.residual) < 1e-6 and float(sol.loads.CL) > 4.0
    with pytest.raises(AeroelasticError, match="beyond the aerodynamic method's validity.*alpha 80.0000 deg"):
        _solve(m, steep)
    below = flight_state(V, RHO, alpha=np.deg2rad(44.0), control_deflections=[0.0])
    assert int(solve_aeroelastic(m, AERO, below, Loads.zeros(m.structure), throw=False).result) == SUCCESSFUL


def test_non_convergence_is_reported_not_returned_as_valid(q_divergence):
    # The staggered loop contracts like q / q_D (its iteration operator is K^-1 times
    # the aerodynamic stiffness): at 0.98 q_D, 200 passes gain about 0.98^200 ~ 0.02,
    # far from the tolerance. A small alpha keeps the 50-fold amplified deformation
    # mild. (The default Staggered: the same compile as the Newton-staggered test.)
    m = _model()
    fl = flight_state(V, 0.98 * q_divergence / (0.5 * V**2), alpha=1e-3, control_deflections=[0.0])
    sol = solve_aeroelastic(m, AERO, fl, Loads.zeros(m.structure), solver=Staggered(), throw=False)
    assert int(sol.result) == 1 and int(sol.num_steps) == Staggered().max_steps and float(sol.residual) > 1e-9
    assert np.all(np.isfinite(np.asarray(sol.q)))  # what was reached, flagged as such


def test_bad_input_is_refused():
    m = _model()
    with pytest.raises(JaxwingInputError, match="lift_target"):
        solve_aeroelastic(m, AERO, FLIGHT, Loads.zeros(m.structure), lift_target=0.0)
    with pytest.raises(JaxwingInputError, match="flight.density"):
        solve_aeroelastic(m, AERO, _flight(-1.0), Loads.zeros(m.structure))


_CHANGED = {"GJ": lambda m: m.structure.section.GJ, "reference.area": lambda m: m.reference.area,
            "reference.chord": lambda m: m.reference.chord}


@pytest.mark.parametrize("where, value, message", [("GJ", -2e5, "section.GJ: must be positive"),
                                                   ("reference.area", np.nan, "model.reference.area: must be finite"),
                                                   ("reference.chord", -1.0, "model.reference.chord: must be positive")])
def test_a_model_changed_after_it_was_built_is_checked_again(where, value, message):
    """Arrays of a model replaced after it was built (eqx.tree_at, as an optimiser does)
    are checked where the coupled solve and the divergence eigenproblem start, as the
    beam solves check them (issue 31 item 1): a negative GJ gave a tip deflection and
    a q_D, a NaN reference area "diverged", a negative reference chord a number."""
    m = _model()
    get = _CHANGED[where]
    changed = eqx.tree_at(get, m, jnp.zeros_like(get(m)) + value)
    with pytest.raises(JaxwingInputError, match="^" + re.escape(message)):
        _solve(changed)
    with pytest.raises(JaxwingInputError, match="^" + re.escape(message)):
        divergence_dynamic_pressure(changed, AERO, FLIGHT)


def test_a_model_changed_under_jit_is_checked_in_the_compiled_solve():
    m = _model()
    get = _CHANGED["GJ"]
    f = jax.jit(lambda gj: _solve(eqx.tree_at(get, m, jnp.zeros_like(get(m)) + gj)).q[-1, 2])
    with pytest.raises(Exception) as info:
        jax.block_until_ready(f(-2e5))
    assert equinox_message(info.value) == "section.GJ: must be positive"


def test_under_grad_the_coupled_solve_leads_with_jaxwings_message():
    m = _model()

    def tip(v):
        return _solve(m, flight_state(v, RHO, alpha=0.05, control_deflections=[0.0])).q[-1, 2]

    with pytest.raises(JaxwingInputError) as info:
        jax.grad(tip)(np.nan)
    assert str(info.value) == "flight.airspeed: must be finite (NaN or inf found)"


def test_divergence_refuses_traced_inputs_naming_itself():
    """A host eigenproblem: under vmap (or jit, grad) it raised TracerArrayConversionError."""
    with pytest.raises(JaxwingInputError, match="^divergence_dynamic_pressure: an eigenvalue problem on the host"):
        jax.vmap(lambda gj: divergence_dynamic_pressure(_model(GJ=gj), AERO, FLIGHT))(jnp.array([2e5, 3e5]))


def test_gradients_match_finite_differences_and_forward_mode():
    # Through the re-frozen solve: its derivatives are those of the re-assembled
    # residual (refined adjoint), so they match finite differences of the solve.
    def tip(params, q0=None, alpha0=None):
        EI, GJ, lt = params
        m = _model(EI, GJ)
        sol = _trim(m, lt, q0=q0, alpha0=alpha0)
        return sol.q[-1, 2] + 10.0 * sol.alpha, (sol.q, sol.alpha)

    p0 = jnp.array([1e6, 2e5, TARGET])
    # jax.grad is linearize + transpose; doing the two steps by hand gives forward mode
    # (the linear map) and reverse mode (its transpose, what jax.grad evaluates) from
    # one compiled linearisation, and its primal serves the finite differences (test
    # time: one compile of the differentiated solve instead of three).
    _, forward, start = jax.linearize(tip, p0, has_aux=True)
    g = jax.linear_transpose(forward, p0)(1.0)[0]
    d = jnp.array([0.3, -0.5, 0.8]) * p0  # one forward-mode direction
    np.testing.assert_allclose(forward(d), jnp.dot(g, d), rtol=1e-10)
    # The solves stop below the scaled-residual tolerance (here its floor, 6e-9: the
    # axial round-off of EA = 1e9 N), anywhere from 1e-11 to it: a noise of up to ~1e-9
    # in the value, which central differences divide by the step. The perturbed solves
    # start at the solution at p0 (the same few Newton steps either side: their error
    # varies smoothly with the step and cancels in the difference) and the differences
    # are Richardson-extrapolated (steps 2e-3 and 1e-3 of each value; truncation O(h^4)).
    value = lambda p: jax.linearize(lambda v: tip(v, *start), p, has_aux=True)[0]
    for i in range(3):
        e = jnp.eye(3)[i] * float(p0[i])
        fd = richardson_fd(lambda s: float(value(p0 + s * e)), 2e-3) / float(p0[i])  # noqa: B023
        assert abs(float(g[i]) - fd) <= 1e-6 * abs(fd)


def test_vmapped_solves_equal_single_ones_and_call_no_batched_lapack():
    # A vmapped batch of coupled solves (`merged_design(batched=True)`, the batched load
    # cases) factors its matrices one at a time (`jaxwing._lapack`): jaxlib 0.10's
    # batched LAPACK kernels block XLA pool threads on each other and hung such batches
    # on two cores (0 % CPU, both workers in jax::ParallelBatchMap). The batch's program
    # holds no batched LAPACK call (factorisation, triangular solve, eigenvalues or
    # determinant of the divergence check), and its solutions equal the single solves:
    # the same arithmetic up to XLA's fusion, states to 1e-12, the divergence pressure (an
    # eigenvalue) to 1e-10 (measured 1.5e-12).
    import re

    m = _model()
    targets = jnp.asarray([0.8, 1.2]) * TARGET

    def solve(target):
        sol = _trim(m, target)
        return sol.q, sol.alpha, sol.divergence_pressure, sol.result

    batched = jax.jit(jax.vmap(solve))
    text = batched.lower(targets).as_text()
    calls = re.findall(r"custom_call @(lapack_\w+).*?num_batch_dims = \"(\d+)\"", text)
    assert {name for name, _ in calls} >= {"lapack_dgetrf_ffi", "lapack_dtrsm_ffi", "lapack_dgeev_ffi"}
    if BATCHED_LAPACK_CAN_HANG:  # this jaxlib: jaxwing._lapack maps the batch
        assert all(b == "0" for _, b in calls), sorted(set(calls))
    q, alpha, q_div, result = batched(targets)
    for i, target in enumerate(targets):
        qi, ai, di, ri = solve(target)
        assert int(ri) == int(result[i]) == 0
        np.testing.assert_allclose(q[i], qi, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(qi))))
        np.testing.assert_allclose(float(alpha[i]), float(ai), rtol=1e-12)
        np.testing.assert_allclose(float(q_div[i]), float(di), rtol=1e-10)


# ---------------------------------------------------------------- the lifting line
# The coupled solvers take their Jacobians by forward mode (`jax.jacfwd`), which the
# lifting line's implicit derivative (a custom_vjp) refused. The same wing as above:
# straight, aspect ratio 20, where the lifting line and the lifting surface (the VLM)
# agree closely. Their difference is the lifting surface's chordwise effect, ~5 % of the
# lift slope at aspect ratio 8 (the lifting-line module's measurement) and falling
# like 1/AR (~2 % here), so 3 % bounds the two methods' disagreement, not a mesh error.
LL = LiftingLine(LinearAirfoil(2 * np.pi))


def _trim_ll(model, target=TARGET, **kw):  # the trimmed Newton solve with the lifting line
    return solve_aeroelastic(model, LL, FLIGHT, Loads.zeros(model.structure), lift_target=target, throw=False, **kw)


@pytest.fixture(scope="module")
def trimmed_ll():
    m = _model()
    return m, _trim_ll(m)


def test_lifting_line_coupled_solvers_agree_and_match_the_vlm(trimmed_ll):
    m, a = trimmed_ll
    b = _trim_ll(m, solver=Staggered())
    assert a.converged and b.converged
    lift = a.loads.total_force[2] * jnp.cos(a.alpha) - a.loads.total_force[0] * jnp.sin(a.alpha)
    assert abs(float(lift) / TARGET - 1) < 1e-9
    np.testing.assert_allclose(a.q, b.q, atol=1e-9 * float(jnp.max(jnp.abs(a.q))) + 1e-12)
    np.testing.assert_allclose(float(a.alpha), float(b.alpha), rtol=1e-8)
    vlm = _trim(m, TARGET)
    assert vlm.converged
    for what in (lambda s: s.alpha, lambda s: s.q[-1, 2], lambda s: s.q[-1, 4]):  # alpha, tip deflection, twist
        np.testing.assert_allclose(float(what(a)), float(what(vlm)), rtol=0.03)


def test_lifting_line_divergence_against_strip_theory_and_the_vlm(q_divergence):
    # The strip-theory value of `test_divergence_of_straight_wing_against_strip_theory`
    # with the lifting line's own 3D lift slope, and the VLM's q_D (3 %, as above).
    m = _model()
    q_ll = divergence_dynamic_pressure(m, LL, FLIGHT)
    e = (0.4 - 0.25) * CHORD
    cl = lambda a: LL(m.meshes, flight_state(V, RHO, alpha=a, control_deflections=[0.0]), m.reference).CL
    a3d = float((cl(0.01) - cl(-0.01)) / 0.02)
    q_strip = (np.pi / 2) ** 2 * 2e5 / (e * CHORD * a3d * SPAN**2)
    assert 1.0 <= q_ll / q_strip < 1.15
    np.testing.assert_allclose(q_ll, q_divergence, rtol=0.03)


def test_lifting_line_coupled_gradient_matches_finite_differences(trimmed_ll):
    # Reverse mode through the trimmed solve and the lifting line's implicit rule,
    # against Richardson-extrapolated central differences of the same solve (warm
    # started at the solution, as in the VLM gradient test above).
    m0, a = trimmed_ll

    def tip(GJ, q0=None, alpha0=None):
        sol = _trim_ll(_model(1e6, GJ), q0=q0, alpha0=alpha0)
        return sol.q[-1, 2] + 10.0 * sol.alpha

    GJ0 = 2e5
    g = float(jax.grad(tip)(jnp.asarray(GJ0)))
    fd = richardson_fd(lambda s: float(tip(GJ0 * (1 + s), a.q, a.alpha)), 2e-3) / GJ0
    assert g > 0  # a stiffer wing twists less nose up and trims at a larger alpha
    assert abs(g - fd) <= 1e-6 * abs(fd)
