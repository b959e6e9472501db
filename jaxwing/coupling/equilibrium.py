"""Static aeroelastic equilibrium, trimmed or at a given angle of attack, with
implicit differentiation (seed sections 2.4 and 3.4.3).

Unknowns x = [q_red, alpha, p]: the beam's reduced DOFs (see `jaxwing.structures.model`),
when trimming the angle of attack (rad), and when also trimming in roll
(`roll_trim=True`) the steady roll rate p (rad/s, right wing down positive). The
residual is

    r_s(x) = f_int(q) - P^T (F_aero(q, alpha, p) + F_dead + F_follower(q))    (free DOFs)
    r_s(x) = q - q_prescribed                                                 (fixed DOFs)
    r_t(x) = (L(q, alpha, p) - L_target) / L_target                           (trim)
    r_p(x) = L_roll(q, alpha, p) / (|L_target| b_ref)                          (roll trim)

where F_aero are the aerodynamic strip loads computed on the deformed meshes and
moved to the beam by `jaxwing.coupling.transfer` (follower loads: they act on the
deformed geometry), F_dead gravity, fuel, engines and any other non-follower load,
L the lift of the whole aircraft (mirror images included) normal to the
freestream, and L_roll its aerodynamic rolling moment (N m, right wing down
positive: -M_x) about the body x axis through `Reference.point`. The roll row is the
steady roll of CS 25.349(a): the roll rate at which the aerodynamic damping balances
the control's rolling moment, the deformed aircraft in equilibrium with no roll
acceleration; the aerodynamics see `rates = flight.rates + (-p, 0, 0)`. It is
divided by |L_target| b_ref (b_ref the reference span) so that it is O(1) like the
trim row: the largest rolling moment a lift L can make, all of it on one half of the
span, is about L b / 4, so r_p = Cl / |C_L| is the rolling moment as a fraction of
that, and the Newton's one tolerance means for it what it means for the trim row
(relative to the lift) and the structural moment rows (relative to a share of the lift
times the span). Rolling needs both halves: a model with a symmetric (half) mesh is
refused.

With `roll_inertia` (a `RollInertia`) the roll unknown is instead the roll
acceleration p_dot (rad/s^2, right wing down positive) at zero roll rate, CS
25.349(a)(1): the dead loads gain p_dot times the d'Alembert loads of a unit roll
acceleration on the model's masses (`RollInertia.unit_loads`), and the roll row
balances the aerodynamic rolling moment against the roll inertia of the whole
aircraft, r_p = (L_roll(q, alpha) - I_xx p_dot) / (|L_target| b_ref)
(`RollInertia.inertia_kg_m2`); the clamped root then reacts only the share of what
the model does not hold (the fuselage), not the whole moment.

Aerodynamics in the residual (`CoupledNewton` / `Staggered` settings):
    refreeze (default)  F_aero is the aerodynamic method as given (VLM with its
                     near-field forces) on the deformed meshes, fully re-assembled: the
                     residual of the seed's loop, solved to `rtol`. Every Newton
                     iteration assembles the VLM influence on the trial shape (and its
                     alpha) and freezes it for that iteration's Jacobian, so the
                     residual is exact (a frozen influence on its own mesh is the full
                     VLM to rounding) and the Jacobian misses only the influence
                     derivative (~1e-3 of it on the A320: linear convergence at that
                     rate once the structure's nonlinearity is resolved), at one
                     assembly plus one O(N^2)-per-direction aerodynamic stiffness per
                     iteration. Measured on the A320 2.5 g pull-up (16 elements, 64
                     panels): 6 iterations; the equilibrium equals the naive full
                     re-assembly at every evaluation (`frozen_influence=False`) to the
                     residual tolerance (tests/test_coupling_equilibrium.py). On a
                     large lattice (`vlm.large_lattice`: 1000 panels, whichever
                     kernels it runs on) the iteration holds a `vlm.Linearisation` instead (the solve at the
                     trial shape, its LU and induced velocities: no (3, N, N)
                     matrices), whose Jacobian also misses the change of the
                     near-field velocity, and forms its Jacobian by graph colouring
                     (`_coloured_external`): on the A320 at 40 elements and 1000
                     panels one iteration more, each well under half the cost.
    refreeze=False   influence frozen once on the jig meshes at the initial alpha, with
                     the linear Kutta-Joukowski forces (onset flow only; the near-field
                     forces of a frozen lattice miss a first-order term): the
                     linear-aeroelastic (NASTRAN SOL 144-style) residual. It is solved
                     exactly, but it is another residual: on the same A320 case it
                     differs from the re-assembled linear-force equilibrium by 2.5e-3 in
                     alpha and 1.2e-3 in tip deflection, and from the default
                     (near-field) one by 1.1e-2 and 6e-3 (the jig has dihedral and
                     twist, and M 0.88 stretches the lattice by 1/beta = 2.1, so the
                     freezing error is first order). Cheapest: one assembly per solve.
    frozen_influence=False  re-assembly inside every residual evaluation (the naive
                     reference; its Jacobian differentiates the assembly, O(N^2) per
                     direction with a large constant).

Forward schemes (selectable, same equilibrium):
    `CoupledNewton`  Newton on the coupled system; its Jacobian is the assembled
                     structural tangent (element-level AD) minus the aerodynamic
                     stiffness d(P^T F_aero)/dx by forward-mode AD, evaluated together
                     with the residual; full steps, halved only on NaN; adaptive load
                     steps (one by default, halved on failure). On a large lattice
                     each step solves the structure
                     nonlinearly under the aerodynamic loads linearised at the iterate
                     (`_structural_step`: a few cheap structural Newton steps per
                     expensive aerodynamic evaluation; the plain step where they do not
                     converge): on the A320 at 40 elements and 1000 panels 5 instead of
                     8 iterations (the plain Newton's first steps from the jig spent
                     three evaluations on the axial strains a linear step leaves).
                     Near the solution (`jacobian_reuse_rtol`) an iteration keeps the
                     last Jacobian and evaluates only the residual.
    `Staggered`      the seed's Dirichlet-Neumann loop: aerodynamics on the current
                     shape (with alpha re-trimmed by a scalar Newton step; alpha and p
                     together by a 2 x 2 Newton step with `roll_trim`), then a
                     structural solve with those loads frozen, under-relaxed.

Derivatives: whatever the forward scheme, the converged x* is differentiated by the
implicit function theorem of the residual that was solved: dx = -J^{-1} (dr/dtheta)
dtheta through `jax.lax.custom_linear_solve`, so reverse mode costs one transposed
solve (the adjoint) and forward mode one solve; the iterations are never
differentiated. With the VLM re-assembled on a small lattice (the design meshes), J,
the parameter tangent dr/dtheta and the loads at x* are all differentiated through the
lattice frozen at x* with its circulation (`_linearised`: exact, at O(N^2) matrix
products per direction instead of a pass over the point-filament pairs), J formed and
factorised once. On a large lattice (1000 panels) J is the Newton's last one, which
lacks the influence derivative, and the solve is refined (`adjoint_refinements` times,
y <- y + J^-1 (b - J_full y)) with exact products of the re-assembled residual (a JVP,
or in reverse mode a VJP, through the assembly); every such product, and the loads
at the solution, evaluate the VLM at x*, which the Newton's last iteration solved: its
linearisation is reused there (`vlm.Assembled`: the LU, circulation and near-field
velocity; no assembly, 2 LUs and 4 kernel passes fewer in the A320 gradient). With an
influence frozen on the jig the Newton's J is exact for its residual; the staggered loop
forms none of its own.

Checks reported with every solve (`AeroelasticSolution`): the divergence dynamic
pressure of the system linearised at the state reached (both solvers: the VLM
influence assembled there and frozen, unless `lattice_derivative`; with
`jacobian_reuse_rtol` at the last iterate that formed a Jacobian), and the status: a
state whose dynamic pressure is at or above it is refused (`ABOVE_DIVERGENCE`: beyond
divergence the Newton finds the unstable, spurious equilibrium or runs away; a stable
equilibrium on a branch past the jig's divergence, which the nonlinear beam can have, is
judged at the jig), a trim that does
not converge with the lift curve falling or |alpha| > 45 deg is `TRIM_UNREACHABLE`,
non-convergence `MAX_STEPS_REACHED`, and a converged state of the VLM at |alpha| above
its `max_alpha` (45 deg by default: linear potential flow, no stall model)
`BEYOND_VALIDITY`, each with the iterations, residual, alpha and state reached. The
codes are jaxwing's one status enumeration (`jaxwing._status.Status`).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import JaxwingInputError, check_finite, check_positive, leading_message, tied_checks
from jaxwing._lapack import one_at_a_time
from jaxwing._status import (  # noqa: F401  (re-exported: the coupled solve's status codes)
    ABOVE_DIVERGENCE,
    BEYOND_VALIDITY,
    MAX_STEPS_REACHED,
    NONFINITE,
    POST_STALL,
    SINGULAR,
    SUCCESSFUL,
    TRIM_UNREACHABLE,
    WALLS_DO_NOT_FIT,
)
from jaxwing.aerodynamics.interface import AeroLoads, FlightState, Reference, SurfaceMesh
from jaxwing.aerodynamics.vlm import (
    Assembled,
    Linearisation,
    VortexLattice,
    influence_values,
    large_lattice,
    linearisation,
    linearised_solution,
    linearised_wash_residual,
    lu_factor,
    lu_solve,
    validity_status,
)
from jaxwing.coupling.transfer import MeshBeamMap, deform_mesh, deform_stations, nodal_loads, station_loads, station_states
from jaxwing.structures.loads import Loads, dead_loads, follower_loads
from jaxwing.structures.model import BeamModel, check_section
from jaxwing.structures.solve import _element_tangents, internal_forces

# The status codes: jaxwing's one enumeration (`jaxwing._status.Status`); 6 is the
# design's WALLS_DO_NOT_FIT, 8 the lifting line's POST_STALL.
RESULT_MESSAGES = (
    "",
    "jaxwing.coupling: the aeroelastic iteration did not converge within max_steps "
    "(call with throw=False to inspect residual, num_steps, alpha and the state reached)",
    "jaxwing.coupling: the aeroelastic state became NaN or inf (diverged)",
    "jaxwing.coupling: the coupled Jacobian is singular (at or beyond divergence, or a "
    "mechanism)",
    "jaxwing.coupling: the flight dynamic pressure is above the divergence dynamic pressure "
    "of the system linearised at the state reached (at the start, the jig or the warm start, "
    "where the solve failed or ended on a branch past the start's divergence): no stable static "
    "equilibrium (call with throw=False to inspect divergence_pressure, residual and the state "
    "reached)",
    "jaxwing.coupling: the trim target is out of reach: the lift curve of the deformed wing "
    "does not reach it (dL/dalpha <= 0 or |alpha| > 45 deg at the state reached; call with "
    "throw=False to inspect alpha and loads)",
    "jaxwing.design: the walls are thicker than the wingbox (not set by the coupled solve)",
    "jaxwing.coupling: converged, but beyond the aerodynamic method's validity: |alpha| above the "
    "VortexLattice's max_alpha (linear potential flow, no stall model; call with throw=False to "
    "inspect alpha and the state, or use the lifting line with a stall model)",
    "lifting line: converged with strips beyond the section c_l maximum (not set by the coupled solve)",
)
assert len(RESULT_MESSAGES) == POST_STALL + 1


class AeroelasticError(RuntimeError):
    """A coupled solve called with `throw=True` did not succeed (the message says why
    and what was reached; `throw=False` returns the state with its status instead)."""


class AeroelasticModel(eqx.Module):
    """A beam structure with the lifting surfaces it carries.

    Attributes:
        structure: `BeamModel` of the wingbox (all beams of all surfaces).
        meshes: tuple of undeformed (jig-shape) `SurfaceMesh`, one per surface.
        maps: tuple of `MeshBeamMap`, how each mesh rides on `structure`.
        reference: `Reference` values for coefficients.
    """

    structure: BeamModel
    meshes: tuple
    maps: tuple
    reference: Reference

    def __check_init__(self):
        if len(self.meshes) != len(self.maps) or len(self.meshes) == 0:
            raise JaxwingInputError("AeroelasticModel: need one MeshBeamMap per SurfaceMesh (and at least one)")


class CoupledNewton(eqx.Module):
    """Newton settings. `rtol`: max-norm of the scaled residual (forces over the
    characteristic aerodynamic force, moments over it times the span, trim as a fraction
    of the target lift, the rolling moment of `roll_trim` over the target lift times the
    reference span), or the round-off floor of the displacements reached where that is
    larger (the element forces' round-off, `_tolerance_floor`: it grows as the square of
    the number of elements: 1e-7 on OpenAeroStruct's tube wing at 60 elements per half
    wing). `max_steps`: per load step. `n_load_steps`: the first load step applies 1/n_load_steps of the loads (dead loads and the target lift, or the
    dynamic pressure without trim); later steps adapt (doubled after a success, halved
    after a failure, at most `max_cuts` halvings). `nonlinear`: corotational (True) or
    linear beam (False). `frozen_influence`: VLM influence matrices frozen on the jig
    mesh (see the module docstring for the residual this solves). `refreeze`: with
    the frozen influence, re-assemble it on the trial shape of every iteration, so the
    solved residual is the fully re-assembled one; its derivatives are those of that
    residual (on a small lattice through the lattice frozen at the solution, exact; on a
    large one, `vlm.large_lattice`, the Newton's last Jacobian refined
    `adjoint_refinements` times with exact products of the re-assembled residual).
    `lattice_derivative`: with `refreeze`, the Jacobian of every iteration also carries
    the change of the lattice geometry with the deformation (the influence with its
    circulation, `VortexLattice.influence(..., reference=)`), which makes its
    structural block the exact Jacobian of the re-assembled residual (the alpha
    column still misses the frozen wake direction's change), so the divergence check
    linearises the full VLM; it costs one reverse pass over the point-filament pairs
    per iteration and about a dozen floats per pair (on the design meshes the same
    iterations at nearly twice the time per solve).
    `structural_steps`: at most this many structural Newton steps per iteration with
    the aerodynamic loads linearised at the iterate (`_structural_step`); 0: the plain
    coupled Newton step. None (default): 20 on a large lattice (`vlm.large_lattice`:
    a structural step costs a few per cent of a VLM evaluation there, and resolving
    the beam's geometric nonlinearity without new evaluations saves iterations), else
    0 (on the design meshes an evaluation costs about what a structural step does, and
    the plain step compiles faster).
    `jacobian_reuse_rtol`: an iterate whose predecessor's scaled residual is at or below
    this keeps the predecessor's Jacobian: only its residual is evaluated (the
    aerodynamics still solved there, without the collocation velocities, which only the
    Jacobian needs). The Newton converges linearly anyway (its Jacobian lacks the
    influence derivative), and near the solution the Jacobian changes less than it
    misses. 0: a new Jacobian at every iterate. None (default): 1e-3 on a large
    lattice, else 0. The divergence check and the implicit rule's refinement then use
    the last Jacobian formed (of an iterate within that residual of the solution; the
    refinement makes the derivatives exact regardless; a larger value such as 1e-2
    saves one more Jacobian but the refinement then converges more slowly from the
    older one). Under `jax.vmap` the choice between the two evaluations is a select
    that runs both (each batch member decides on its own residual), so a vmapped batch
    of large-lattice solves pays for both: pass 0 there (the design meshes' default).

    The defaults depend on the problem's shapes only, never on the kernels the lattice
    runs on (`VortexLattice.kernels`, and whether the native ones could be built): the
    same inputs take the same numerical path, whose results differ between the kernels
    by round-off only."""

    rtol: float = eqx.field(static=True, default=1e-9)
    max_steps: int = eqx.field(static=True, default=20)
    line_search_steps: int = eqx.field(static=True, default=8)
    nonlinear: bool = eqx.field(static=True, default=True)
    frozen_influence: bool = eqx.field(static=True, default=True)
    n_load_steps: int = eqx.field(static=True, default=1)
    max_cuts: int = eqx.field(static=True, default=6)
    refreeze: bool = eqx.field(static=True, default=True)
    check_divergence: bool = eqx.field(static=True, default=True)
    adjoint_refinements: int = eqx.field(static=True, default=3)
    lattice_derivative: bool = eqx.field(static=True, default=False)
    structural_steps: int | None = eqx.field(static=True, default=None)
    jacobian_reuse_rtol: float | None = eqx.field(static=True, default=None)


class Staggered(eqx.Module):
    """Fixed-point (Dirichlet-Neumann) settings, for comparison with `CoupledNewton`.
    `relaxation`: under-relaxation factor of the structural update. With `refreeze`
    (default) the aerodynamics of every pass is assembled on the current shape (the
    seed's loop, the same residual as `CoupledNewton(refreeze=True)`); else as
    `CoupledNewton(refreeze=False)`. `rtol` and the round-off floor as in
    `CoupledNewton`. `max_steps`: passes; the loop contracts by about q / q_D per pass
    (the dynamic pressure over the divergence one), which the mesh does not change
    (OpenAeroStruct's tube wing: 7 passes at num_y 61, 121 and 241)."""

    rtol: float = eqx.field(static=True, default=1e-9)
    max_steps: int = eqx.field(static=True, default=200)
    relaxation: float = eqx.field(static=True, default=1.0)
    nonlinear: bool = eqx.field(static=True, default=True)
    frozen_influence: bool = eqx.field(static=True, default=True)
    refreeze: bool = eqx.field(static=True, default=True)
    check_divergence: bool = eqx.field(static=True, default=True)


class AeroelasticSolution(eqx.Module):
    """Result of `solve_aeroelastic`.

    Attributes:
        q: (n_nodes, 6) beam node DOFs [u (m), psi (rad)] at equilibrium.
        alpha: angle of attack, rad (the trimmed one when trimming).
        roll_rate: the steady roll rate p, rad/s, right wing down positive (the
            flight-mechanics sign: the aerodynamics saw `rates = flight.rates + (-p, 0,
            0)`), solved with `roll_trim=True`; 0 otherwise.
        roll_acceleration: the roll acceleration p_dot, rad/s^2, right wing down
            positive, solved with `roll_inertia`; 0 otherwise.
        loads: `AeroLoads` on the deformed meshes at equilibrium (at the solved p).
        meshes: tuple of deformed `SurfaceMesh`.
        result: int status (`jaxwing._status.Status`, messages `RESULT_MESSAGES`): 0
            success, 1 not converged, 2 NaN, 3 singular Jacobian, 4 above divergence, 5
            trim target out of reach, 7 converged beyond the aerodynamic method's
            validity (the VLM at |alpha| > `VortexLattice.max_alpha`).
        num_steps: Newton (or staggered) iterations taken, all load steps.
        residual: max-norm of the scaled residual at the returned state.
        divergence_pressure: divergence dynamic pressure q_D of the system linearised
            at the equilibrium (fixed alpha: det(K_T - (q_D / q) dF/dq) = 0), Pa, or at
            the jig (the start) when the solve failed or converged on a branch past the
            jig's divergence; inf when there is no positive real root; nan
            when not checked (`check_divergence=False`). Not differentiated.
        dynamic_pressure: the flight's dynamic pressure q, Pa.
    """

    q: Float[Array, "n 6"]
    alpha: Float[Array, ""]
    roll_rate: Float[Array, ""]
    roll_acceleration: Float[Array, ""]
    loads: AeroLoads
    meshes: tuple
    result: Int[Array, ""]
    num_steps: Int[Array, ""]
    residual: Float[Array, ""]
    divergence_pressure: Float[Array, ""]
    dynamic_pressure: Float[Array, ""]

    @property
    def converged(self):
        return self.result == SUCCESSFUL

    @property
    def divergence_margin(self):
        """q_D / q - 1: positive below divergence."""
        return self.divergence_pressure / self.dynamic_pressure - 1.0


# ----------------------------------------------------------------------------------
# Residual


def _flight_at(flight: FlightState, alpha, roll_rate=None) -> FlightState:
    """flight at angle of attack alpha (rad) and, given, rolling at roll_rate p (rad/s,
    right wing down positive) on top of its own rates: rates + (-p, 0, 0)."""
    if roll_rate is None:
        return eqx.tree_at(lambda f: f.alpha, flight, alpha)
    return eqx.tree_at(lambda f: (f.alpha, f.rates), flight, (alpha, flight.rates.at[0].add(-roll_rate)))


def lift(loads: AeroLoads, alpha) -> Float[Array, ""]:
    """Lift of the whole aircraft, N: total force along (-sin a, 0, cos a)."""
    e_lift = jnp.stack([-jnp.sin(alpha), jnp.zeros_like(alpha), jnp.cos(alpha)])
    return jnp.dot(loads.total_force, e_lift)


def deformed_meshes(model: AeroelasticModel, q_nodes: Float[Array, "n 6"]) -> tuple:
    return tuple(deform_mesh(m, q_nodes, b) for m, b in zip(model.meshes, model.maps))


def aero_nodal_loads(model: AeroelasticModel, aero, flight: FlightState, q_nodes, influence=None):
    """Aerodynamic loads on the deformed shape: (nodal loads (n_nodes, 6), AeroLoads).
    With `influence` (a VLM `Influence` frozen on the jig meshes) nothing is re-assembled."""
    meshes = deformed_meshes(model, q_nodes)
    if _is_vlm(aero):  # inputs checked at the entry (`_validate`); NaN is the status's job
        loads = aero.solve(meshes, flight, model.reference, influence, validate=False).loads
    else:
        loads = aero(meshes, flight, model.reference)
    f = sum(
        nodal_loads(m, q_nodes, b, sf, sm)
        for m, b, sf, sm in zip(model.meshes, model.maps, loads.strip_forces, loads.strip_moments)
    )
    return f, loads


class RollInertia(eqx.Module):
    """The roll inertia that reacts a roll acceleration (`solve_aeroelastic(roll_inertia=)`).

    unit_loads: `Loads` of a unit roll acceleration (1 rad/s^2, right wing down) on the
        model's masses, their d'Alembert forces -m p_dot x r (non-follower), N and N m.
    inertia_kg_m2: roll inertia of the whole aircraft about the body x axis through
        `Reference.point`, kg m^2 (the model's masses, whose share `unit_loads` carries,
        and everything the model does not hold).
    """

    unit_loads: Loads
    inertia_kg_m2: Float[Array, ""]


def _roll_mode(static):
    """None, "rate" (`roll_trim`: the steady roll rate p) or "acceleration" (with
    `roll_inertia`: p_dot at zero rate), the third entry of static when present."""
    return static[2] if len(static) > 2 else None


def _n_trim(static) -> int:
    """How many trim unknowns follow the structural DOFs in x: static = (trim,
    nonlinear) gives 1 (alpha) when trimming, else 0; (trim, nonlinear, mode) (with
    `roll_trim`, only then a third entry: the programs without it are unchanged) 2,
    alpha and the roll unknown (p, or p_dot with a roll inertia)."""
    return int(static[0]) + int(_roll_mode(static) is not None)


def _dead_parts(dead):
    """(the dead `Loads`, the `RollInertia` or None): with a roll acceleration the
    params' dead-load slot holds both."""
    return dead if isinstance(dead, tuple) else (dead, None)


def _dead_nodal(S: BeamModel, dead, x, static) -> Float[Array, "n 6"]:
    """The non-follower dead loads at x, (n_nodes, 6): `dead_loads`, plus p_dot times
    the unit roll-acceleration loads in that mode."""
    loads, roll = _dead_parts(dead)
    F = dead_loads(S, loads)
    if roll is not None:
        F = F + _split(x, static)[1][-1] * dead_loads(S, roll.unit_loads)
    return F


def _with_trim(q, trims):
    """x from the structural DOFs q and the trim unknowns, a tuple of scalars."""
    return jnp.concatenate([q, *(t[None] for t in trims)]) if trims else q


def _split(x, static):
    """(q_red, (alpha,) or (alpha, p) or ()): x's structural block and its trim unknowns."""
    k = _n_trim(static)
    if k == 0:
        return x, ()
    return x[:-k], tuple(x[i] for i in range(-k, 0))


def _aero_state(x, static, flight: FlightState):
    """(q_red, the flight state the aerodynamics see at x): flight, at x's alpha when
    trimming, rolling at x's p with `roll_trim` (not with a roll acceleration: its
    rate is zero)."""
    q, trims = _split(x, static)
    if _roll_mode(static) == "acceleration":
        trims = trims[:1]
    return q, _flight_at(flight, *trims) if trims else flight


def _pad_trim(r, static):
    """r (structural rows) with zero trim rows."""
    k = _n_trim(static)
    return jnp.concatenate([r, jnp.zeros(k)]) if k else r


def _external(x, params, static):
    """-(P^T F_ext) on free rows (0 on fixed) and the trim rows; state-dependent part."""
    model, aero, flight, dead, lift_target, influence = params
    trim, nonlinear = static[:2]
    q, fl = _aero_state(x, static, flight)
    S = model.structure
    qn = S.to_full(q)
    f_aero, loads = aero_nodal_loads(model, aero, fl, qn, influence)
    r = -(1.0 - S.fixed) * S.to_reduced_loads(f_aero)
    if trim:
        r = jnp.concatenate([r, ((lift(loads, fl.alpha) - lift_target) / lift_target)[None]])
    mode = _roll_mode(static)
    if mode is not None:  # the rolling moment (right wing down) over |L_target| b_ref
        moment = -loads.total_moment[0]
        if mode == "acceleration":  # less the inertia of the whole aircraft times p_dot
            moment = moment - _dead_parts(dead)[1].inertia_kg_m2 * x[-1]
        r = jnp.concatenate([r, (moment / (jnp.abs(lift_target) * model.reference.span))[None]])
    return r + _dead_external(x, params, static)


def _dead_external(x, params, static):
    """The non-aerodynamic part of `_external`: -(P^T F) of the dead and follower
    loads on free rows (0 on fixed rows and the trim rows)."""
    model, dead = params[0], params[3]
    nonlinear = static[1]
    S = model.structure
    q, _ = _split(x, static)
    F = _dead_nodal(S, dead, x, static)
    if nonlinear:
        F = F + follower_loads(_dead_parts(dead)[0], S.to_full(q))
    r = -(1.0 - S.fixed) * S.to_reduced_loads(F)
    return _pad_trim(r, static)


def _internal(x, params, static):
    model = params[0]
    nonlinear = static[1]
    S = model.structure
    q, _ = _split(x, static)
    r = (1.0 - S.fixed) * internal_forces(S, q, nonlinear) + S.fixed * (q - S.prescribed)
    return _pad_trim(r, static)


def _residual(x, params, static):
    return _internal(x, params, static) + _external(x, params, static)


def _internal_jacobian(x, params, static):
    """Assembled structural tangent (element-level AD), fixed rows/cols -> identity."""
    model = params[0]
    nonlinear = static[1]
    S = model.structure
    q, _ = _split(x, static)
    Ke = _element_tangents(S, q, nonlinear)
    idx = S.element_dofs()
    K = jnp.zeros((S.n_dof, S.n_dof), Ke.dtype).at[idx[:, :, None], idx[:, None, :]].add(Ke)
    free = 1.0 - S.fixed
    K = free[:, None] * K * free[None, :] + jnp.diag(S.fixed)
    k = _n_trim(static)
    if k:
        K = jnp.pad(K, ((0, k), (0, k)))
    return K


def _jacobian(x, params, static):
    return _internal_jacobian(x, params, static) + jax.jacfwd(_external)(x, params, static)


# Vertex stations j and j' of a surface are perturbed together when j = j' mod 3: the
# station loads of station i depend on stations i-1 .. i+1 only (the strips either
# side), and panel circulations on the stations of their strip.
_COLOURS = 3


def _coloured_external(x, params, static):
    """(_external(x), d_external/dx) with params' influence a `vlm.Linearisation`: the
    aerodynamic part by graph colouring instead of one forward-mode direction per DOF.

    In the station states sigma (`transfer.station_states`, linear in the nodes) the
    station loads are Phi(sigma, Gamma), local in sigma, and Gamma = Gamma_0 +
    A_0^-1 rho(sigma), rho panel-local; so dPhi/dsigma = Phi_sigma + Phi_Gamma A_0^-1
    rho_sigma, where Phi_sigma and rho_sigma come from 6 x 3 coloured JVPs and Phi_Gamma
    from 18 coloured VJPs (decompressed by the static station pattern), and the dense
    coupling is one triangular solve with n_sigma right-hand sides. The nodal loads are
    the transpose of the interpolation times Phi. Each trim row (the lift, and with
    `roll_trim` the rolling moment: sums over all strips, not local) is one VJP, and
    each trim column (alpha, p) one JVP, through the linearised VLM. At 1000 panels
    and 247 DOFs (the A320 of `benchmarks/bench_aeroelastic.py`) residual and Jacobian take 34 ms instead of
    113 ms by forward-mode AD over every DOF (mostly its O(N) geometry work per
    direction)."""
    model, aero, flight, dead, lift_target, lin = params
    trim, nonlinear = static[:2]
    S = model.structure
    q, fl = _aero_state(x, static, flight)
    qn = S.to_full(q)
    ns1 = [m.shape[1] + 1 for m in model.meshes]
    nsig = [6 * n for n in ns1]
    cuts = np.cumsum(nsig)[:-1]

    def stations(qn):
        return jnp.concatenate([station_states(qn, b).reshape(-1) for b in model.maps])

    def meshes_of(sig):
        return tuple(deform_stations(m, sk.reshape(-1, 6), b)
                     for m, sk, b in zip(model.meshes, jnp.split(sig, cuts), model.maps))

    def wash(sig):
        return linearised_wash_residual(aero, meshes_of(sig), fl, model.reference, lin)

    def station_forces(sig, gamma):
        meshes = meshes_of(sig)
        loads = linearised_solution(aero, meshes, fl, model.reference, lin, gamma).loads
        return jnp.concatenate([
            station_loads(m, sk.reshape(-1, 6), b, sf, sm).reshape(-1)
            for m, sk, b, sf, sm in zip(model.meshes, jnp.split(sig, cuts), model.maps, loads.strip_forces,
                                        loads.strip_moments)])

    sig0 = stations(qn)
    lu = (lin.lu, lin.permutation)
    gamma0 = lin.circulation + lu_solve(lu, wash(sig0))

    # static pattern: per sigma entry its surface, station and component; per panel its
    # surface and strip (panels row-major (chordwise, spanwise) within a surface)
    surf = np.concatenate([np.full(n, k) for k, n in enumerate(nsig)])
    station = np.concatenate([np.repeat(np.arange(n), 6) for n in ns1])
    seed = (station % _COLOURS) * 6 + np.concatenate([np.tile(np.arange(6), n) for n in ns1])
    p_surf = np.concatenate([np.full(m.shape[0] * m.shape[1], k) for k, m in enumerate(model.meshes)])
    p_strip = np.concatenate([np.tile(np.arange(m.shape[1]), m.shape[0]) for m in model.meshes])
    seeds = jnp.asarray(np.eye(6 * _COLOURS)[seed].T)  # (18, n_sigma)
    near = (surf[:, None] == surf[None]) & (np.abs(station[:, None] - station[None]) <= 1)
    on_strip = (p_surf[:, None] == surf[None]) & ((p_strip[:, None] == station[None])
                                                   | (p_strip[:, None] + 1 == station[None]))  # (N, n_sigma)

    phi_sig = jax.vmap(lambda t: jax.jvp(lambda v: station_forces(v, gamma0), (sig0,), (t,))[1])(seeds)
    rho_sig = jax.vmap(lambda t: jax.jvp(wash, (sig0,), (t,))[1])(seeds)
    _, vjp_gamma = jax.vjp(lambda g: station_forces(sig0, g), gamma0)
    phi_gam = jax.vmap(lambda c: vjp_gamma(c)[0])(seeds)
    Phi_sig = jnp.where(near, phi_sig.T[:, seed], 0.0)  # [r, c] = d Phi_r / d sigma_c
    Rho_sig = jnp.where(on_strip, rho_sig.T[:, seed], 0.0)  # (N, n_sigma)
    Phi_gam = jnp.where(on_strip.T, phi_gam[seed], 0.0)  # (n_sigma, N)
    D = Phi_sig + Phi_gam @ lu_solve(lu, Rho_sig)
    I = jax.jacfwd(lambda v: stations(v.reshape(qn.shape)))(qn.reshape(-1))  # (n_sigma, 6 n_nodes), constant
    K_aero = I.T @ D @ I
    f_aero0, _ = aero_nodal_loads(model, aero, fl, qn, lin)

    def surrogate(y):  # _external with the aerodynamic loads linearised at x
        qy, _ = _split(y, static)
        qny = S.to_full(qy)
        F = f_aero0 + (K_aero @ (qny - qn).reshape(-1)).reshape(qn.shape) + _dead_nodal(S, dead, y, static)
        if nonlinear:
            F = F + follower_loads(_dead_parts(dead)[0], qny)
        r = -(1.0 - S.fixed) * S.to_reduced_loads(F)
        return _pad_trim(r, static)

    jac = jax.jacfwd(surrogate)(x)
    if not trim:
        return _external(x, params, static), jac
    ext = lambda y: _external(y, params, static)  # noqa: E731
    for i in range(-_n_trim(static), 0):  # the trim columns and rows
        e = jnp.zeros_like(x).at[i].set(1.0)
        r, col = jax.jvp(ext, (x,), (e,))
        _, vjp_row = jax.vjp(lambda y: ext(y)[i], x)  # noqa: B023
        jac = jac.at[:, i].set(col).at[i].set(vjp_row(jnp.ones(()))[0])
    return r, jac


def _scale(params, static, n):
    """Per-equation scale: characteristic force (the target lift, or the dead-load
    magnitude, over the number of nodes) on force rows and force x span on moment rows."""
    model, aero, flight, dead, lift_target, _ = jax.lax.stop_gradient(params)
    S = model.structure
    span = jnp.linalg.norm(S.nodes.max(0) - S.nodes.min(0))
    dead = _dead_parts(dead)[0]
    F_dead = jnp.max(jnp.abs(dead_loads(S, dead)[:, :3])) + jnp.max(jnp.abs(dead.follower[:, :3]))
    qS = flight.dynamic_pressure * model.reference.area
    Fref = jnp.maximum(jnp.maximum(jnp.abs(lift_target), qS * 0.1) / S.n_nodes, F_dead)
    per = jnp.concatenate([jnp.full(3, 1.0), jnp.full(3, span)]) * Fref
    s = jnp.tile(per, S.n_nodes)[S.rep]
    s = jnp.where(S.fixed > 0, 1.0, s)
    k = _n_trim(static)
    return jnp.concatenate([s, jnp.ones(k)]) if k else s


# ----------------------------------------------------------------------------------
# Forward schemes


def _load_fraction(params, static, lam):
    """The problem at load fraction lam: dead loads and the target lift (trim; the roll
    row is relative to it) or the dynamic pressure (fixed alpha) scaled by lam."""
    model, aero, flight, dead, lift_target, influence = params
    trim = static[0]
    dead = jax.tree.map(lambda a: lam * a, dead)
    if trim:
        return (model, aero, flight, dead, lam * lift_target, influence)
    flight = eqx.tree_at(lambda f: f.density, flight, lam * flight.density)
    return (model, aero, flight, dead, lift_target, influence)


def _tolerance_floor(params, scale):
    """Round-off factors of the scaled residual: an element's forces carry an error
    ~eps |u| k, k = EA / l0 for the axial force (as in `jaxwing.structures.solve`) and
    12 EI / l0^3 for the bending shear, which dominates on the short elements of a
    cosine-spaced mesh (a B747 at 64 elements stopped at 4.8e-7 without it). Returns
    (2,): the factors that multiply max|x| and max|q| (the floor is
    64 eps max|.| k / min(scale))."""
    S = jax.lax.stop_gradient(params[0].structure)
    l0 = S.element_lengths()
    k_ax = jnp.max(S.section.EA / l0)
    k_b = jnp.max(12.0 * jnp.maximum(S.section.EI_flap, S.section.EI_chord) / l0**3)
    s_min = jnp.min(jnp.where(S.fixed > 0, jnp.inf, scale[: S.n_dof]))  # force rows, not the unit ones
    return 64.0 * jnp.finfo(scale.dtype).eps * jnp.stack([k_ax, k_b]) / s_min


def _tolerance(rtol, floor, x, static):
    """The scaled-residual tolerance at x: rtol, or the round-off floor of x's
    displacements where that is larger (`_tolerance_floor`: it grows as the square of
    the number of elements, so a fine mesh cannot reach a fixed rtol). With roll trim
    x's last entry, p in rad/s, is left out: its size says nothing about the axial
    round-off."""
    axial = floor[0] * jnp.max(jnp.abs(x if _n_trim(static) < 2 else x[:-1]))
    bending = floor[1] * jnp.max(jnp.abs(_split(x, static)[0]))  # the displacements alone
    return jnp.maximum(rtol, jnp.maximum(axial, bending))


def _residual_and_jacobian(x, p, static):
    """(r(x), (J(x), K(x))) in one pass: the aerodynamic part by forward-mode AD (its
    primal comes with it; with a `vlm.Linearisation` in p by `_coloured_external`), the
    structural tangent K assembled from element-level AD (kept apart for the divergence
    check: J - K is the load stiffness)."""
    if isinstance(p[5], Linearisation):
        r_ext, jac_ext = _coloured_external(x, p, static)
    else:
        jac_ext, r_ext = jax.jacfwd(lambda y: (_external(y, p, static),) * 2, has_aux=True)(x)
    K = _internal_jacobian(x, p, static)
    return _internal(x, p, static) + r_ext, (K + jac_ext, K)


def _residual_reusing(x, p, static, JK, fresh):
    """`_residual_and_jacobian`, or where `fresh` (traced bool) is False r(x) with the
    Jacobians JK of an earlier iterate (JK None: always fresh)."""
    if JK is None:
        return _residual_and_jacobian(x, p, static)
    return jax.lax.cond(fresh, lambda: _residual_and_jacobian(x, p, static),
                        lambda: (_residual(x, p, static), JK))


def _evaluator(static, refrozen, lattice_derivative=False):
    """(x, params, JK=None, fresh=True) -> (r(x), (J, K), lin): `_residual_and_jacobian`
    at x, or with JK given and `fresh` False r(x) and JK (a Jacobian reused: the
    aerodynamics still solved at x, its Jacobian not formed). `refrozen`: the
    VLM influence is assembled on the meshes deformed by x itself (at x's alpha) and
    frozen for J, so r is the fully re-assembled residual and J its Jacobian without the
    influence derivative (the aerodynamic stiffness of the lattice at that shape, ~1e-3
    relative to J). The Newton is never differentiated (the implicit rule is), so that
    influence is assembled as constants: on a large lattice (`vlm.large_lattice`,
    whichever kernels), as a `vlm.Linearisation` at x, returned as `lin` (the VLM solved at x: the
    implicit rule and the loads at the solution reuse the last one, `vlm.Assembled`);
    else lin is None."""
    if refrozen:
        def evaluate(x, p, JK=None, fresh=True):
            if _large_vlm(p) and not lattice_derivative:
                def full():
                    lin = _linearisation_at(x, p, static)
                    return *_residual_and_jacobian(x, _with_influence(p, lin), static), lin

                def reused():  # r(x) only: the VLM solved at x, without w_0 (no Jacobian)
                    lin = _linearisation_at(x, p, static, collocation_velocity=False)
                    return _residual(x, _with_influence(p, Assembled(lin)), static), JK, lin

                return full() if JK is None else jax.lax.cond(fresh, full, reused)
            influence = _influence_at(x, p, static, lattice_derivative, constant=True)
            return *_residual_reusing(x, _with_influence(p, influence), static, JK, fresh), None

        return evaluate
    return lambda x, p, JK=None, fresh=True: (*_residual_reusing(x, p, static, JK, fresh), None)


def _linearisation_at(x, params, static, collocation_velocity=True):
    """`vlm.linearisation` of the meshes deformed by x, at x's alpha and roll rate
    (constants)."""
    model, aero, flight = params[:3]
    q, fl = _aero_state(x, static, flight)
    meshes = deformed_meshes(model, model.structure.to_full(q))
    return linearisation(aero, meshes, fl, model.reference, collocation_velocity=collocation_velocity)


def _newton(x0, params, static, solver: CoupledNewton, evaluate=None):
    """Newton on the coupled residual with adaptive load stepping.

    Each iteration evaluates the residual and the coupled Jacobian together (one
    forward-mode pass through the aerodynamics, which holds the one LU factorisation
    of the VLM matrix of that state), so a converged solve of k iterations costs k + 1
    such evaluations. Load stepping: the first step tries `1 / n_load_steps` of the
    load (dead loads and target lift, or the dynamic pressure); a step whose Newton
    fails (NaN, a residual 1e6 times its start, or `max_steps`) is retried at half the
    increment (at most `max_cuts` times in all), a step that succeeds doubles the next
    increment. `evaluate` (default: `_residual_and_jacobian` on `params`): see
    `_evaluator`. Returns x, (status, iterations, residual, load fraction, first load
    fraction), ((J, K) at x, (J, K) at the first evaluation: x0 and the first load
    fraction), and the evaluator's lin at x."""
    evaluate = _evaluator(static, False) if evaluate is None else evaluate
    rtol_final = solver.rtol
    scale = _scale(params, static, x0.shape[0])
    floor = _tolerance_floor(params, scale)
    rnorm = lambda r: jnp.max(jnp.abs(r / scale))
    n = x0.shape[0]
    structural_steps = solver.structural_steps
    if structural_steps is None:
        structural_steps = 20 if _large_vlm(params) else 0
    reuse_rtol = solver.jacobian_reuse_rtol
    if reuse_rtol is None:
        reuse_rtol = 1e-3 if _large_vlm(params) else 0.0

    lin_like = jax.tree.map(jnp.zeros_like, jax.eval_shape(evaluate, x0, params)[2])

    def newton_at(x, lin, lam, J0, n_eval):
        p = _load_fraction(params, static, lam)
        # intermediate load steps need no tight convergence, only a good start
        rtol = jnp.where(lam < 1.0, jnp.maximum(rtol_final, 1e-4), rtol_final)
        tol = lambda x: _tolerance(rtol, floor, x, static)  # noqa: E731

        # One loop, one evaluation site (compile time): each pass evaluates (r, J) at
        # the trial point x + a dx. A finite trial is accepted and, unless converged,
        # gives the next full Newton step (a = 1); a NaN/inf trial halves a. (A
        # residual-norm line search would reject good steps here: the stiff axial
        # modes of slender beams dominate any force norm after a step from a straight
        # shape, and the next step removes that.)
        def cond(st):
            x, lin, dx, a, r, J, rn, rn0, it, k, status, done, J0, n_eval = st
            return (status == SUCCESSFUL) & ~done

        def body(st):
            x, lin, dx, a, r, J, rn, rn0, it, k, status, done, J0, n_eval = st
            xt = x + a * dx
            if reuse_rtol > 0.0:  # near the solution (rn: x's residual) J(x) serves xt
                rt, Jt, lint = evaluate(xt, p, J, ~(rn <= reuse_rtol))
            else:
                rt, Jt, lint = evaluate(xt, p)
            # the linearisation at the start (divergence check)
            J0 = jax.tree.map(lambda u, v: jnp.where(n_eval == 0, u, v), Jt, J0)
            n_eval = n_eval + 1
            rnt = rnorm(rt)
            finite = jnp.isfinite(rnt)
            x, lin, r, J, rn = jax.tree.map(lambda u, v: jnp.where(finite, u, v), (xt, lint, rt, Jt, rnt),
                                            (x, lin, r, J, rn))
            rn0 = jnp.where(it == 0, rn, rn0)
            converged = finite & (rn <= tol(x))
            new_dx = _structural_step(x, r, J, p, static, rnorm, jnp.maximum(0.1 * tol(x), 1e-3 * rn),
                                      structural_steps)
            singular = finite & ~converged & ~jnp.all(jnp.isfinite(new_dx))
            step = finite & ~converged & ~singular & (it < solver.max_steps)
            dx = jnp.where(step, new_dx, dx)
            a = jnp.where(finite, 1.0, 0.5 * a)
            k = jnp.where(finite, 0, k + 1)
            status = jnp.where(singular, SINGULAR, status)
            status = jnp.where(k > solver.line_search_steps, NONFINITE, status)
            status = jnp.where((status == SUCCESSFUL) & (rn > 1e6 * jnp.maximum(rn0, 1.0)), NONFINITE, status)
            status = jnp.where((status == SUCCESSFUL) & finite & ~converged & ~step, MAX_STEPS_REACHED, status)
            return x, lin, dx, a, r, J, rn, rn0, it + step.astype(it.dtype), k, status, converged, J0, n_eval

        z = jnp.zeros_like(x)
        init = (x, lin, z, jnp.asarray(1.0), z, J0, jnp.asarray(jnp.inf), jnp.asarray(jnp.inf),
                jnp.asarray(0), jnp.asarray(0), jnp.asarray(SUCCESSFUL), jnp.asarray(False), J0, n_eval)
        x, lin, _, _, r, J, rn, _, it, _, status, _, J0, n_eval = jax.lax.while_loop(cond, body, init)
        return x, lin, J, rn, it, status, J0, n_eval

    def step_cond(c):
        x, lin, J, lam, dlam, total, cuts, rn, status, J0, lam0, n_eval = c
        return (lam < 1.0) & (status == SUCCESSFUL)

    def step_body(c):
        x, lin, J, lam, dlam, total, cuts, rn, status, J0, lam0, n_eval = c
        lam_t = jnp.minimum(lam + dlam, 1.0)
        lam0 = jnp.where(n_eval == 0, lam_t, lam0)
        xn, linn, Jn, rnn, it, st, J0, n_eval = newton_at(x, lin, lam_t, J0, n_eval)
        good = st == SUCCESSFUL
        can_cut = cuts < solver.max_cuts
        # a failed step is retried from the last good state; when no cut is left the
        # failed state is returned (what was reached), with its J and load fraction
        take = good | ~can_cut
        x = jnp.where(take, xn, x)
        lin, J = jax.tree.map(lambda u, v: jnp.where(take, u, v), (linn, Jn), (lin, J))
        lam = jnp.where(take, lam_t, lam)
        dlam = jnp.where(good, 2.0 * dlam, 0.5 * dlam)
        cuts = cuts + jnp.where(good, 0, 1)
        status = jnp.where(good | can_cut, SUCCESSFUL, st)
        return (x, lin, J, lam, dlam, total + it, cuts, jnp.where(good | ~can_cut, rnn, rn), status, J0, lam0,
                n_eval)

    zJ = (jnp.zeros((n, n)), jnp.zeros((n, n)))
    init = (x0, lin_like, zJ, jnp.asarray(0.0), jnp.asarray(1.0 / solver.n_load_steps), jnp.asarray(0),
            jnp.asarray(0), jnp.asarray(jnp.inf), jnp.asarray(SUCCESSFUL), zJ, jnp.asarray(1.0),
            jnp.asarray(0))
    x, lin, J, lam, _, total, _, rn, status, J0, lam0, _ = jax.lax.while_loop(step_cond, step_body, init)
    return x, (status, total, rn, lam, lam0), (J, J0), lin


def _structural_step(x, r, J, params, static, rnorm, tol, max_steps):
    """The coupled Newton step from x, with the structure solved nonlinearly.

    r, J = (J, K): the residual and its Jacobian at x. The residual splits into the
    structure's own part (internal forces, dead and follower loads: cheap, evaluated
    exactly) and the aerodynamic part (expensive), which is taken linear about x:

        R(y) = r_s(y) + r_a(x) + J_a(x) (y - x),   J_a = J - dr_s/dx (x)

    and R(y) = 0 is solved by Newton from x (its first iterate is the plain coupled
    Newton step). The geometric nonlinearity of a slender beam after a large step (the
    axial strains a linear step leaves) is thus resolved without new aerodynamic
    evaluations; the outer residual is then that of the aerodynamic nonlinearity only.
    Returns the step: to R's scaled norm `tol` in at most `max_steps` steps, else (a
    very flexible wing, whose structural Newton from the jig wanders) the plain step."""
    Jx, Kx = J
    struct = lambda y: _internal(y, params, static) + _dead_external(y, params, static)  # noqa: E731
    dead_jac = jax.jacfwd(lambda z: _dead_external(z, params, static))  # follower loads
    struct_jac = lambda y: _internal_jacobian(y, params, static) + dead_jac(y)  # noqa: E731
    r_a = r - struct(x)
    J_a = Jx - Kx - dead_jac(x)
    R = lambda y: struct(y) + r_a + J_a @ (y - x)  # noqa: E731
    dx0 = lu_solve(lu_factor(Jx), -r)
    if max_steps == 0 or not static[1]:  # linear structure: the plain step solves R = 0
        return dx0

    def cond(c):
        y, ry, k = c
        return (k < max_steps) & (rnorm(ry) > tol) & jnp.all(jnp.isfinite(ry))

    def body(c):
        y, ry, k = c
        y = y - lu_solve(lu_factor(struct_jac(y) + J_a), ry)
        return y, R(y), k + 1

    y0 = x + dx0
    y, ry, _ = jax.lax.while_loop(cond, body, (y0, R(y0), jnp.asarray(0)))
    ok = jnp.all(jnp.isfinite(y)) & (rnorm(ry) <= tol)
    return jnp.where(ok, y - x, dx0)


def _influence_at(x, params, static, lattice_derivative=False, constant=False):
    """VLM influence assembled on the meshes deformed by x, at x's alpha; with
    `lattice_derivative` also with their circulation (at x's alpha and roll rate), so
    that derivatives at x include the change of the lattice geometry
    (`VortexLattice.influence(..., reference=)`); `constant` (and no
    `lattice_derivative`): values only (`vlm.influence_values`)."""
    model, aero, flight = params[:3]
    q, fl = _aero_state(x, static, flight)
    meshes = deformed_meshes(model, model.structure.to_full(q))
    if constant and not lattice_derivative:
        return influence_values(aero, meshes, fl)
    return aero.influence(meshes, fl, reference=model.reference if lattice_derivative else None, validate=False)


def _lattice_rule(params) -> bool:
    """Whether derivatives at the solution go through `_linearised`: the VLM
    re-assembled (params carry no influence) on the JAX kernels (the design meshes)."""
    return params[5] is None and _is_vlm(params[1]) and not _large_vlm(params)


# the flight-state leaves the lattice geometry depends on: the wake direction (alpha,
# beta) and the Prandtl-Glauert stretch (Mach); a frozen influence holds them fixed
_LATTICE_FLIGHT = ("alpha", "beta", "mach")


@eqx.filter_custom_jvp
def _linearised(x, params, *, fn, static):
    """fn(x, params, static) (the residual, or the loads at x, with the VLM re-assembled:
    params carry no influence), differentiated through the influence frozen at x with its
    circulation.

    Forward-mode AD through the assembly costs O(N^2) kernel work per direction (301
    of the 466 ms of the OpenAeroStruct tube wing's total derivatives: 186 DOFs, 60
    panels), and every cotangent of reverse mode the same. The influence frozen at x
    with its circulation carries the change of the lattice geometry with the deformation
    and the jig geometry to first order (`VortexLattice.influence(..., reference=)`: one
    pass over the point-filament pairs), so the tangents of its frozen evaluation are
    those of the re-assembled VLM w.r.t. every structural DOF, geometry, structure, load
    and onset-flow parameter (the body rates, and so the trimmed roll rate p, among
    them), at O(N^2) matrix products per direction. Only alpha (the
    trimmed unknown, or the flight's), beta and Mach move the lattice itself (wake
    direction, Prandtl-Glauert stretch): their columns come from one forward JVP each
    through the assembly, times their tangents (so the rule stays linear and cheap to
    transpose). A tangent of the aerodynamic method itself (e.g. its core radius) is
    differentiated through the assembly."""
    return fn(x, params, static)


def _add_scaled(t, column, scale):
    return jax.tree.map(lambda a, c: a + c * scale if eqx.is_inexact_array(a) else a, t, column)


@_linearised.def_jvp
def _linearised_jvp(primals, tangents, *, fn, static):
    x, params = primals
    t_x, t_params = tangents
    diff, nondiff = eqx.partition(params, eqx.is_inexact_array)
    if t_params is None:
        t_params = jax.tree.map(lambda _: None, diff)
    is_none = lambda v: v is None  # noqa: E731
    moving = jax.tree.map(lambda p, t: p is not None and t is not None, diff, t_params, is_leaf=is_none)
    dyn, const = eqx.partition(diff, moving)
    t_dyn = eqx.filter(t_params, moving, is_leaf=is_none)
    full = lambda y, d: fn(y, eqx.combine(d, const, nondiff), static)  # noqa: E731
    if any(t is not None for t in jax.tree.leaves(t_dyn[1], is_leaf=is_none)):
        tx = jnp.zeros_like(x) if t_x is None else t_x
        return jax.jvp(full, (x, dyn), (tx, t_dyn))
    t_flight = t_dyn[2]
    names = [k for k in _LATTICE_FLIGHT if t_flight is not None and getattr(t_flight, k) is not None]
    if names:  # constants in the frozen evaluation's tangent; columns below
        get, none = (lambda t: tuple(getattr(t[2], k) for k in names)), (None,) * len(names)
        const = eqx.tree_at(get, const, replace=get(dyn), is_leaf=is_none)
        dyn = eqx.tree_at(get, dyn, replace=none, is_leaf=is_none)
        t_dyn = eqx.tree_at(get, t_dyn, replace=none, is_leaf=is_none)
    trim = static[0]
    a = -_n_trim(static)  # alpha's index in x (p, after it, moves no lattice: frozen)
    influence = jax.lax.stop_gradient(_influence_at(x, params, static, lattice_derivative=True))
    frozen = lambda y, d: fn(y, _with_influence(eqx.combine(d, const, nondiff), influence), static)  # noqa: E731
    tx = None if t_x is None else (t_x.at[a].set(0.0) if trim else t_x)
    if tx is None:
        out, t_out = jax.jvp(lambda d: frozen(x, d), (dyn,), (t_dyn,))
    elif all(t is None for t in jax.tree.leaves(t_dyn, is_leaf=is_none)):
        out, t_out = jax.jvp(lambda y: frozen(y, dyn), (x,), (tx,))
    else:
        out, t_out = jax.jvp(frozen, (x, dyn), (tx, t_dyn))
    if trim and t_x is not None:
        e = jnp.zeros_like(x).at[a].set(1.0)
        t_out = _add_scaled(t_out, jax.jvp(lambda y: fn(y, params, static), (x,), (e,))[1], t_x[a])
    for k in names:
        value = getattr(params[2], k)
        with_k = lambda v: params[:2] + (eqx.tree_at(lambda f: getattr(f, k), params[2], v),) + params[3:]  # noqa: E731,B023
        column = jax.jvp(lambda v: fn(x, with_k(v), static), (value,), (jnp.ones_like(value),))[1]  # noqa: B023
        t_out = _add_scaled(t_out, column, getattr(t_flight, k))
    return out, t_out


def _solution_loads(x, params, static):
    """AeroLoads at x (the re-assembled VLM, or with the influence in params)."""
    model, aero, flight = params[:3]
    q, fl = _aero_state(x, static, flight)
    return aero_nodal_loads(model, aero, fl, model.structure.to_full(q), params[5])[1]


def _with_influence(params, influence):
    return params[:5] + (influence,)


def _trim_step(q, t, params, static):
    """(alpha, p) after one Newton step of the trim rows (lift, rolling moment) on them,
    the shape q held: the 2 x 2 system solved by Cramer's rule (no LAPACK call, which a
    vmapped batch would make a batched one, see jaxwing/_lapack.py)."""
    rt = lambda a: _external(_with_trim(q, (a[0], a[1])), params, static)[-2:]  # noqa: E731
    (J, val) = jax.jacfwd(lambda a: (rt(a),) * 2, has_aux=True)(jnp.stack(t))
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    return (t[0] - (J[1, 1] * val[0] - J[0, 1] * val[1]) / det,
            t[1] - (J[0, 0] * val[1] - J[1, 0] * val[0]) / det)


def _staggered(x0, params, static, solver: Staggered):
    """Aerodynamics on the current shape, then the structure under those frozen loads."""
    model, aero, flight, dead, lift_target, _ = params
    nonlinear = static[1]
    scale = _scale(params, static, x0.shape[0])
    floor = _tolerance_floor(params, scale)
    rnorm = lambda r: jnp.max(jnp.abs(r / scale))
    S = model.structure

    def body(st):
        x, rn, it, status, e_x = st
        q, t = _split(x, static)
        if len(t) == 1:  # re-trim alpha on the current shape: one scalar Newton step on r_t
            alpha, = t
            rt = lambda a: _external(jnp.concatenate([q, a[None]]), params, static)[-1]
            val, slope = jax.jvp(rt, (alpha,), (jnp.ones_like(alpha),))
            t = (alpha - val / slope,)
        elif t:  # re-trim alpha and p together: one Newton step on (r_t, r_p)
            t = _trim_step(q, t, params, static)
        if t:
            xa = _with_trim(q, t)
            e_x = _external(xa, params, static)
        # (without trim the loads at x are the previous pass's: one VLM solve per pass)
        # Structure under the frozen external loads: Newton on the structural rows.
        f_ext = -e_x[: S.n_dof]

        def s_body(k, qq):
            xq = _with_trim(qq, t)
            r = _internal(xq, params, static)[: S.n_dof] - f_ext
            K = _internal_jacobian(xq, params, static)[: S.n_dof, : S.n_dof]
            return qq - jnp.linalg.solve(K, r)

        # the linear beam's structural problem is linear: one Newton step solves it
        q_new = jax.lax.fori_loop(0, 6 if nonlinear else 1, s_body, q)
        q_new = q + solver.relaxation * (q_new - q)
        xn = _with_trim(q_new, t)
        e_n = _external(xn, params, static)
        rnn = rnorm(_internal(xn, params, static) + e_n)
        status = jnp.where(jnp.isfinite(rnn), status, NONFINITE)
        return xn, rnn, it + 1, status, e_n

    def cond(st):
        x, rn, it, status, _ = st
        return (status == SUCCESSFUL) & (it < solver.max_steps) & (rn > _tolerance(solver.rtol, floor, x, static))

    e0 = _external(x0, params, static)
    init = (x0, rnorm(_internal(x0, params, static) + e0), jnp.asarray(0), jnp.asarray(SUCCESSFUL), e0)
    x, rn, it, status, _ = jax.lax.while_loop(cond, body, init)
    status = jnp.where((status == SUCCESSFUL) & (rn > _tolerance(solver.rtol, floor, x, static)), MAX_STEPS_REACHED,
                       status)
    # The divergence check linearises at the state reached, as the Newton's does: with
    # the VLM influence assembled there and frozen (the exact Jacobian through the
    # assembly cost 0.41 of a 0.45 s analysis of OpenAeroStruct's tube wing). The loop
    # forms no Jacobian of its own; the implicit rule forms the exact one.
    evaluate = _evaluator(static, params[5] is None and hasattr(aero, "influence"))
    _, JK, lin = evaluate(x, params)
    return x, (status, it, rn, jnp.asarray(1.0), jnp.asarray(1.0)), (JK, JK), lin


# ----------------------------------------------------------------------------------
# Implicit differentiation


@eqx.filter_custom_jvp
def _equilibrium(params, x0, *, static, solver, refrozen):
    """x*, (status, iterations, residual, load fraction, first load fraction), the
    coupled Jacobians (J(x*), J at the start) and the VLM linearisation at x* (None
    unless the lattice is a large one; see `_evaluator`), not
    differentiated: they serve the implicit rule and the stability checks (with
    `refrozen`, J without the influence derivative)."""
    x0 = jax.lax.stop_gradient(x0)
    if isinstance(solver, CoupledNewton):
        x, stats, Js, lin = _newton(x0, params, static, solver,
                                    _evaluator(static, refrozen, refrozen and solver.lattice_derivative))
    else:  # the staggered loop re-frozen: influence=None, assembled at every pass
        x, stats, Js, lin = _staggered(x0, params, static, solver)
    return x, stats, jax.lax.stop_gradient(Js), jax.lax.stop_gradient(lin)


@_equilibrium.def_jvp
def _equilibrium_jvp(primals, tangents, *, static, solver, refrozen):
    params, x0 = primals
    t_params, _ = tangents
    x, stats, Js, lin = _equilibrium(params, x0, static=static, solver=solver, refrozen=refrozen)
    staggered = isinstance(solver, Staggered)
    lattice = _lattice_rule(params)
    if lattice:
        # the re-assembled VLM on the JAX kernels: the exact Jacobian at x*, formed once
        # through the lattice frozen there (no refinement, no pass through the
        # assembly per direction or cotangent)
        J = _internal_jacobian(x, params, static) + jax.jacfwd(
            lambda y: _linearised(y, params, fn=_external, static=static))(x)
    elif staggered:
        # its J is the divergence check's (influence frozen): the exact Jacobian of the
        # residual the loop solved
        J = _residual_and_jacobian(x, params, static)[1][0]
    else:
        J = Js[0][0]
    # the Newton's refrozen J lacks the influence derivative: refined with exact products
    # on a large lattice (there a tangent or an adjoint through the assembly is cheaper
    # than the exact Jacobian)
    refine = refrozen and not staggered and not lattice
    if lattice:
        res = lambda y, p, st: _linearised(y, p, fn=_residual, static=st)  # noqa: E731
    elif lin is not None:
        # the VLM at x* is the Newton's last linearisation: its LU, circulation and
        # velocities serve the products below (every evaluation here is at x*)
        res = lambda y, p, st: _residual(y, _with_influence(p, Assembled(lin)), st)  # noqa: E731
    else:
        res = _residual
    diff, nondiff = eqx.partition(params, eqx.is_inexact_array)
    # Differentiate w.r.t. the leaves that carry a tangent only: the others are
    # constants here (no work for them, and no tangent reaches a parameter whose
    # derivative a kernel does not implement, e.g. the native VLM's core radius).
    if t_params is None:
        t_params = jax.tree.map(lambda _: None, diff)
    moving = jax.tree.map(lambda p, t: p is not None and t is not None, diff, t_params,
                          is_leaf=lambda v: v is None)
    dyn, const = eqx.partition(diff, moving)
    t_dyn = eqx.filter(t_params, moving, is_leaf=lambda v: v is None)
    _, b = jax.jvp(lambda d: res(x, eqx.combine(d, const, nondiff), static), (dyn,), (t_dyn,))
    # J(x*) comes from the Newton's last evaluation (the staggered loop's is formed
    # above): one LU of the small
    # (structural DOFs + trim) system serves the tangent and, transposed, the adjoint.
    lu = lu_factor(J)
    if refine:
        # J is the frozen-influence Jacobian; the re-assembled residual's Jacobian
        # differs by the (small) influence derivative. Refine with its exact products
        # (one JVP, or in reverse mode one VJP, through the assembly each):
        # y <- y + J^-1 (rhs - J_full y), a contraction of ratio ~|J^-1 (J_full - J)|.
        m = solver.adjoint_refinements
        matvec = lambda v: jax.jvp(lambda y: res(y, params, static), (x,), (v,))[1]

        def refine(op, rhs, trans):
            y = lu_solve(lu, rhs, trans=trans)
            # a loop, not unrolled: one traced copy of the product (compile time)
            return jax.lax.fori_loop(
                0, m, lambda _, y: y + lu_solve(lu, rhs - op(y), trans=trans), y)

        dx = jax.lax.custom_linear_solve(matvec, -b, solve=lambda mv, rhs: refine(mv, rhs, False),
                                         transpose_solve=lambda vm, rhs: refine(vm, rhs, True))
    else:
        dx = jax.lax.custom_linear_solve(
            lambda v: J @ v,
            -b,
            solve=lambda _, rhs: lu_solve(lu, rhs),
            transpose_solve=lambda _, rhs: lu_solve(lu, rhs, trans=True),
        )
    # Status and counts are integers; the residual norm, the load fractions and the
    # Jacobians are not differentiated.
    zeros = (None, None) + tuple(jnp.zeros_like(v) for v in stats[2:])
    return (x, stats, Js, lin), (dx, zeros, jax.tree.map(jnp.zeros_like, Js),
                                  jax.tree.map(lambda v: jnp.zeros_like(v) if eqx.is_inexact_array(v) else None, lin))


# ----------------------------------------------------------------------------------
# Entry point


def _large_vlm(params) -> bool:
    """Whether the aerodynamics of params is a VLM on a large lattice
    (`vlm.large_lattice`: from the meshes' shapes, whichever kernels it runs on), which
    chooses the Newton's numerical path (see `CoupledNewton`, `_evaluator`)."""
    model, aero = params[:2]
    if not isinstance(aero, VortexLattice):
        return False
    return large_lattice([m.shape for m in model.meshes], [m.symmetric for m in model.meshes])


def _is_vlm(aero) -> bool:
    return hasattr(aero, "influence") and hasattr(aero, "check_inputs")


def checked_structure(model: AeroelasticModel) -> AeroelasticModel:
    """`model` with its structure's nodes and section checked again (as the beam solves
    do), and its reference: a model's arrays may have been replaced since `beam_model`
    checked them (`eqx.tree_at`, a traced design variable), and the reference reaches
    the coefficients only (the VLM in the coupled solve runs unchecked), so its check is
    tied to the nodes, which every result uses. Under a transformation the run-time
    checks are tied to the returned model, which the caller must use."""
    S, r = model.structure, model.reference
    nodes, reference = tied_checks(check_finite("model.structure.nodes", S.nodes), [
        ("model.reference.area", r.area, "positive"), ("model.reference.chord", r.chord, "positive"),
        ("model.reference.span", r.span, "positive"), ("model.reference.point", r.point, "finite")])
    return eqx.tree_at(lambda m: (m.structure.nodes, m.structure.section, m.reference.area, m.reference.chord,
                                  m.reference.span, m.reference.point), model,
                       (nodes, check_section(S.section, S.n_elements), *reference))


def _validate(model, flight, dead, lift_target):
    """(model, flight, dead, lift_target) checked (under a transformation, with the
    run-time checks attached: the checked values must be the ones used)."""
    if not isinstance(model, AeroelasticModel):
        raise JaxwingInputError(f"model: expected an AeroelasticModel, got {type(model).__name__}")
    if not isinstance(dead, Loads):
        raise JaxwingInputError(f"dead_loads: expected a jaxwing.structures.loads.Loads, got {type(dead).__name__}")
    model = checked_structure(model)
    dead = dead.check()
    flight = eqx.tree_at(lambda f: (f.airspeed, f.density), flight,
                         (check_positive("flight.airspeed", flight.airspeed),
                          check_positive("flight.density", flight.density)))
    if lift_target is not None:
        lift_target = check_finite("lift_target", lift_target)
        if not isinstance(lift_target, jax.core.Tracer) and float(lift_target) == 0.0:
            raise JaxwingInputError("lift_target: must be non-zero (the trim residual is relative to it)")
    return model, flight, dead, lift_target


def _influence(model, aero, flight, solver):
    """The VLM influence matrices frozen on the jig meshes (at the flight's Mach number
    and initial wake direction), or None (lifting line, or `frozen_influence=False`:
    the influence is then re-assembled on the deformed meshes at every evaluation).

    Frozen, the deformation still enters exactly through the panel normals, the
    collocation and force points and the bound vectors; only the induced-velocity
    geometry of the wake and the lattice stays that of the jig shape (second order in
    the deflection; the NASTRAN SOL 144 assumption). It makes the aerodynamic stiffness
    O(N^2) per column instead of a re-assembly."""
    if solver.frozen_influence and hasattr(aero, "influence"):
        return aero.influence(model.meshes, flight, validate=False)
    return None


def _refrozen_mode(aero, solver) -> bool:
    return bool(getattr(solver, "refreeze", False)) and solver.frozen_influence and hasattr(aero, "influence")


def _coupled_method(aero, solver):
    """The aerodynamic method the coupled residual uses: with the frozen influence, the
    linear Kutta-Joukowski forces (`near_field_induced=False`, see the module docstring:
    the near-field forces of a frozen lattice miss a first-order term), else `aero`."""
    if solver.frozen_influence and not _refrozen_mode(aero, solver) and getattr(aero, "near_field_induced", False):
        return dataclasses.replace(aero, near_field_induced=False)
    return aero


@eqx.filter_jit
def _solve_jit(model, aero, flight, dead, lift_target, alpha0, q0, solver, throw, roll_rate0=None,
               roll_inertia=None):
    trim = lift_target is not None
    # roll trim: p (or p_dot with a roll inertia) the last unknown (static gets a third entry)
    roll = roll_rate0 is not None
    mode = None if not roll else ("acceleration" if roll_inertia is not None else "rate")
    static = (trim, solver.nonlinear) + ((mode,) if roll else ())
    if mode == "acceleration":
        dead = (dead, roll_inertia)
    lt = jnp.asarray(1.0) if lift_target is None else lift_target
    refrozen = _refrozen_mode(aero, solver)
    aero = _coupled_method(aero, solver)
    influence = None if refrozen else _influence(model, aero, flight, solver)
    params = (model, aero, flight, dead, lt, influence)
    S = model.structure
    xq = jnp.where(S.fixed > 0, S.prescribed, jnp.reshape(q0, -1)[S.rep])
    x0 = jnp.concatenate([xq, jnp.reshape(alpha0, (1,))]) if trim else xq
    if roll:
        x0 = jnp.concatenate([x0, jnp.reshape(roll_rate0, (1,))])
    x, (status, it, rn, lam, lam0), (JK, JK0), lin = _equilibrium(params, x0, static=static, solver=solver,
                                                                 refrozen=refrozen)
    status, it, rn = jax.lax.stop_gradient((status, it, rn))
    q_inf = flight.dynamic_pressure
    if solver.check_divergence:
        # One eigenproblem per solve (the full-span A320's takes 43 ms, a fifth of its
        # sizing step). A converged state is judged by its own linearisation: the
        # equilibrium on the unstable branch, which the Newton finds beyond q_D, has
        # q >= q_D there. A failed solve is judged where it started (the jig, or the
        # warm start; the Newton's first Jacobian): beyond that q_D the Newton runs
        # away, and the runaway state's linearisation means nothing. J is at the load
        # fraction lam (lam0 for J0): the dynamic pressure's without trim, so q_D
        # scales with it. A converged state on a branch past the start's divergence
        # (the nonlinear beam can find a stable one beyond q_D, bent far beyond any
        # design: 5.8 m tip deflection on a 10 m wing at 1.2 q_D) is judged at the
        # start too: det(J_s) / det(K) there is prod(1 - mu) over the real eigenvalues
        # mu of -K^-1 E (q_D = q / mu), negative past an odd number of divergence roots.
        ok = status == SUCCESSFUL
        n = S.n_dof
        K0 = JK0[1][:n, :n]
        J0q = K0 + (JK0[0][:n, :n] - K0) / (1.0 if trim else lam0)  # at the flight's q
        past = _det_sign(J0q) * _det_sign(K0) < 0
        at_eq = ok & ~past
        J_at, K_at = (jnp.where(at_eq, a, b) for a, b in zip(JK, JK0))
        q_div = _divergence_at(J_at, K_at, q_inf, n) * (1.0 if trim else jnp.where(at_eq, lam, lam0))
        status = jnp.where(q_inf >= q_div, ABOVE_DIVERGENCE, status)
    else:
        q_div = jnp.asarray(jnp.nan)
    if trim:
        # not converged with the lift curve falling or alpha beyond 45 deg: out of reach
        a = -_n_trim(static)  # alpha's row and column (the trim row's; p's follow)
        slope = JK[0][a, a] * jnp.sign(lt)
        lost = (status != SUCCESSFUL) & (status != ABOVE_DIVERGENCE) & ((slope <= 0) | (jnp.abs(x[a]) > jnp.pi / 4))
        status = jnp.where(lost, TRIM_UNREACHABLE, status)
    if _is_vlm(aero):  # a converged state beyond the lattice's validity (|alpha| > max_alpha)
        beyond = validity_status(aero, _aero_state(x, static, flight)[1]) == BEYOND_VALIDITY
        status = jnp.where((status == SUCCESSFUL) & beyond, BEYOND_VALIDITY, status)
    if throw:
        x = eqx.branched_error_if(x, status != SUCCESSFUL, status, RESULT_MESSAGES)
    q, fl = _aero_state(x, static, flight)
    qn = S.to_full(q)
    # loads at the solution: the re-assembled VLM with its derivatives through the
    # lattice frozen there (a small lattice), or as the residual had them (a large
    # lattice, whose tangents through the assembly are the cheaper ones; or the
    # influence frozen on the jig)
    if _lattice_rule(params):
        loads = _linearised(x, params, fn=_solution_loads, static=static)
    else:  # a large lattice at x*: the last linearisation's LU, circulation and velocities
        _, loads = aero_nodal_loads(model, aero, fl, qn, influence if lin is None else Assembled(lin))
    # roll_rate / roll_acceleration None where not solved (no output added to the
    # program: `solve_aeroelastic` sets 0)
    return AeroelasticSolution(q=qn, alpha=fl.alpha, roll_rate=x[-1] if mode == "rate" else None,
                               roll_acceleration=x[-1] if mode == "acceleration" else None, loads=loads,
                               meshes=deformed_meshes(model, qn), result=status, num_steps=it, residual=rn,
                               divergence_pressure=q_div, dynamic_pressure=q_inf)


# Values of the Newton's (constant) Jacobians, one matrix at a time under vmap (a
# vmapped batch of solves, `merged_design(batched=True)`): see jaxwing/_lapack.py.
_det_sign = one_at_a_time(lambda A: jnp.linalg.slogdet(A)[0])
_load_eigenvalues = one_at_a_time(lambda K, E: jnp.linalg.eigvals(jnp.linalg.solve(K, -E)))


def _divergence_at(J, K, q, n):
    """Divergence dynamic pressure (Pa) of the fixed-alpha system linearised where J
    (coupled Jacobian) and K (its structural tangent) were evaluated at dynamic
    pressure q; n: the structural DOFs (the leading block; the trim rows/columns follow).
    With E = J_s - K the load part of J's structural block (aerodynamic stiffness,
    proportional to q, and follower loads), q_D = q / mu_max, mu_max the largest
    positive real eigenvalue of -K^-1 E."""
    K = jax.lax.stop_gradient(K)[:n, :n]
    E = jax.lax.stop_gradient(J)[:n, :n] - K
    mu = _load_eigenvalues(K, E)
    tol = 1e-8 * jnp.maximum(jnp.max(jnp.abs(mu)), 1e-300)
    real = (jnp.abs(mu.imag) <= tol) & (mu.real > tol)
    mu_max = jnp.max(jnp.where(real, mu.real, 0.0))
    return jnp.where(mu_max > 0, q / jnp.where(mu_max > 0, mu_max, 1.0), jnp.inf)


@leading_message(AeroelasticError, RESULT_MESSAGES)
def solve_aeroelastic(
    model: AeroelasticModel,
    aero,
    flight: FlightState,
    dead_loads: Loads,
    *,
    lift_target=None,
    alpha0=None,
    solver: CoupledNewton | Staggered = CoupledNewton(),
    throw: bool = True,
    q0=None,
    roll_trim: bool = False,
    roll_rate0=None,
    roll_inertia: RollInertia | None = None,
) -> AeroelasticSolution:
    """Static aeroelastic equilibrium.

    Args:
        model: the `AeroelasticModel` (structure, jig meshes, mesh-beam maps, reference).
        aero: the aerodynamic method, `aero(meshes, flight, reference) -> AeroLoads`
            (`VortexLattice()` or `LiftingLine(...)`).
        flight: the flight state; its `alpha` is used as given when not trimming.
        dead_loads: non-aerodynamic loads on the structure (gravity times load factor,
            engines, fuel; `jaxwing.structures.loads`); follower parts rotate with it.
        lift_target: if given, trim: solve for alpha so that the lift of the deformed
            aircraft equals this (N, e.g. n * m * g; whole aircraft).
        alpha0: initial alpha for trimming (rad); default `flight.alpha`.
        solver: `CoupledNewton()` (default) or `Staggered()`.
        throw: raise when not converged; with False inspect `result` and `residual`.
        q0: optional warm start, (n_nodes, 6) node DOFs [u (m), psi (rad)], e.g. the
            `q` of a previous solution of a nearby problem (default: the jig, zeros).
            Prescribed DOFs are taken from the model. It only moves where the Newton
            starts: it carries no derivative, and the divergence check of a failed
            solve is then linearised there instead of at the jig.
        roll_trim: also solve for the steady roll rate p (rad/s, right wing down
            positive; `AeroelasticSolution.roll_rate`) at which the total aerodynamic
            rolling moment of the deformed aircraft about the body x axis through
            `model.reference.point` vanishes (CS 25.349(a) steady roll: the rolling
            moment of the deflected controls balanced by the roll damping, with the
            aerodynamics at `rates = flight.rates + (-p, 0, 0)`), alpha trimmed to
            `lift_target` together with it (required), on a full-span model (no
            symmetric meshes). Static (a Python bool): False compiles the program
            without it.
        roll_rate0: initial p for `roll_trim` (rad/s); default 0 (with `roll_inertia`
            the initial p_dot, rad/s^2).
        roll_inertia: with `roll_trim`, a `RollInertia`: the roll unknown is then the
            roll acceleration p_dot at zero roll rate (rad/s^2, right wing down
            positive; `AeroelasticSolution.roll_acceleration`, CS 25.349(a)(1)) at which
            the aerodynamic rolling moment equals the whole aircraft's roll inertia
            times p_dot, the model's masses carrying their d'Alembert loads
            p_dot `unit_loads` (see the module docstring).

    Differentiable (forward and reverse mode, implicitly) w.r.t. every float array in
    `model`, `aero`, `flight`, `dead_loads` and `lift_target`.
    """
    model, flight, dead_loads, lift_target = _validate(model, flight, dead_loads, lift_target)
    if not isinstance(roll_trim, bool):
        raise JaxwingInputError(f"roll_trim: expected a bool (static), got {type(roll_trim).__name__}")
    if roll_trim:
        if lift_target is None:
            raise JaxwingInputError("roll_trim: needs lift_target (the roll rate is trimmed together with alpha; "
                                    "its residual is relative to the target lift)")
        half = [i for i, m in enumerate(model.meshes) if m.symmetric]
        if half:
            raise JaxwingInputError(f"roll_trim: needs a full-span model, but model.meshes {half} are symmetric "
                                    "(half) meshes, which represent symmetric flight only")
    elif roll_rate0 is not None:
        raise JaxwingInputError("roll_rate0: a start for roll_trim=True; roll_trim is False")
    if roll_inertia is not None:
        if not roll_trim:
            raise JaxwingInputError("roll_inertia: the roll acceleration is a roll trim unknown; pass roll_trim=True")
        if not isinstance(roll_inertia, RollInertia):
            raise JaxwingInputError(f"roll_inertia: expected a RollInertia, got {type(roll_inertia).__name__}")
        unit = roll_inertia.unit_loads.check()
        inertia = check_finite("roll_inertia.inertia_kg_m2", jnp.asarray(roll_inertia.inertia_kg_m2, float))
        if not isinstance(inertia, jax.core.Tracer) and float(inertia) <= 0.0:
            raise JaxwingInputError(f"roll_inertia.inertia_kg_m2: the aircraft's roll inertia must be positive, "
                                    f"got {float(inertia):g} kg m^2")
        roll_inertia = RollInertia(unit, inertia)
    if _is_vlm(aero):
        # The aerodynamic inputs are checked here, once: inside the solve the VLM runs
        # unchecked (no host callbacks in the compiled program, which can then be
        # cached on disk; a NaN there is reported as NONFINITE).
        meshes, flight = aero.check_inputs(model.meshes, flight)
        model = eqx.tree_at(lambda m: m.meshes, model, meshes)
    lt = None if lift_target is None else jnp.asarray(lift_target, float)
    a0 = flight.alpha if alpha0 is None else jnp.asarray(alpha0, float)
    p0 = None
    if roll_trim:
        p0 = jnp.asarray(0.0 if roll_rate0 is None else roll_rate0, float)
        if p0.shape != ():
            raise JaxwingInputError(f"roll_rate0: expected a scalar (rad/s), got shape {p0.shape}")
        p0 = check_finite("roll_rate0", p0)
    if q0 is None:  # an array either way: one compiled solve with and without a warm start
        q0 = jnp.zeros((model.structure.n_nodes, 6))
    else:
        q0 = jax.lax.stop_gradient(jnp.asarray(q0, float))
        if q0.shape != (model.structure.n_nodes, 6):
            raise JaxwingInputError(f"q0: expected shape {(model.structure.n_nodes, 6)} (n_nodes, 6), "
                                    f"got {q0.shape}")
        q0 = check_finite("q0", q0)
    # Called with concrete arrays, a failure is raised here on the host; under a JAX
    # transformation (grad, vmap, an outer jit) by `equinox.error_if` inside.
    traced = any(isinstance(v, jax.core.Tracer)
                 for v in jax.tree.leaves((model, aero, flight, dead_loads, lt, a0, q0, p0, roll_inertia)))
    roll_kw = {} if p0 is None else {"roll_rate0": jax.lax.stop_gradient(p0)}
    if roll_inertia is not None:
        roll_kw["roll_inertia"] = roll_inertia
    sol = _solve_jit(model, aero, flight, dead_loads, lt, jax.lax.stop_gradient(a0), q0, solver, throw and traced,
                     **roll_kw)
    zero = jnp.zeros(())
    sol = dataclasses.replace(sol, roll_rate=zero if sol.roll_rate is None else sol.roll_rate,
                              roll_acceleration=zero if sol.roll_acceleration is None else sol.roll_acceleration)
    if throw and not traced and int(sol.result) != SUCCESSFUL:
        roll = "" if not roll_trim else (f", roll acceleration {float(sol.roll_acceleration):.6g} rad/s^2"
                                          if roll_inertia is not None else f", roll rate {float(sol.roll_rate):.6g} rad/s")
        raise AeroelasticError(
            f"{RESULT_MESSAGES[int(sol.result)]}: {int(sol.num_steps)} iterations, scaled residual "
            f"{float(sol.residual):.3e}, alpha {float(jnp.degrees(sol.alpha)):.4f} deg{roll}, dynamic pressure "
            f"{float(sol.dynamic_pressure):.6g} Pa, divergence pressure {float(sol.divergence_pressure):.6g} Pa")
    return sol
