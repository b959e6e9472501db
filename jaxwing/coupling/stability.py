"""Static aeroelastic stability: divergence and aileron effectiveness (seed 2.4.2-2.4.3).

Divergence (seed eqs. 85-86). Linearised about a state q (default the jig shape), the
coupled stiffness is K - q_inf Q, with K the structural tangent and
Q = (1/q_inf) d(P^T F_aero)/dq the aerodynamic stiffness per unit dynamic pressure,
both from the same residual that `jaxwing.coupling.equilibrium` solves (Q by
forward-mode AD through the aerodynamic method on the deformed mesh, for the full
mesh: not only a representative section as the seed had to; for the VLM through the
influence of that mesh with its circulation, `VortexLattice.influence(...,
reference=)`, which differentiates the re-assembled lattice exactly at a tenth of the
cost). Divergence is the
smallest positive real q_D with det(K - q_D Q) = 0, i.e. 1/q_D is the largest
positive real eigenvalue of K^{-1} Q.

Aileron effectiveness (seed eq. 87): eta = C_l,delta(flexible) / C_l,delta(rigid),
the flexible derivative taken at the aeroelastic equilibrium by implicit
differentiation (the total derivative, including the elastic twist the aileron
causes); reversal is where eta crosses zero.

Reversal, linearised (`reversal_dynamic_pressure`). About the jig at the flight's
alpha, with K the structural tangent, Q and Q_d the aerodynamic loads per unit
dynamic pressure and per unit state x / control deflection d (the same residual,
by AD), and c_x, c_d the rolling-moment coefficient's derivatives: the elastic response
to d at dynamic pressure q is (K - q Q) x_d = q Q_d, so

    C_l,d flexible = c_d + q c_x (K - q Q)^-1 Q_d,     eta(q) = C_l,d flexible / c_d.

eta = 0 is the generalised eigenproblem [[K, 0], [c_x, c_d]] v = q [[Q, Q_d], [0, 0]] v
in v = (z, t) (z = q x_d / t): the reversal dynamic pressure q_R is its smallest
positive real eigenvalue with t != 0 (`linear_aileron_effectiveness` evaluates eta(q)).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxwing.aerodynamics.interface import FlightState
import scipy.linalg

from jaxwing._checks import JaxwingInputError, leading_message
from jaxwing._compile import design_jit
from jaxwing.coupling.equilibrium import (
    AeroelasticModel,
    CoupledNewton,
    _external,
    _internal_jacobian,
    _is_vlm,
    _validate,
    aero_nodal_loads,
    deformed_meshes,
    solve_aeroelastic,
)
from jaxwing.structures.loads import Loads


def _linearised_influence(model: AeroelasticModel, aero, flight: FlightState, q_red):
    """The VLM influence of the meshes deformed by q_red, with their circulation
    (`VortexLattice.influence(..., reference=)`): solves linearised there by forward-mode
    AD differentiate the re-assembled VLM exactly, at O(N^2) per direction instead of
    an N x N tangent matrix (A320 half model, 102 DOFs and 64 panels: 270 -> 10 ms for
    the aerodynamic stiffness). None for a method without an influence (lifting line)."""
    if not hasattr(aero, "influence"):
        return None
    meshes = deformed_meshes(model, model.structure.to_full(q_red))
    return aero.influence(meshes, flight, reference=model.reference, validate=False)


@design_jit(small_dots=True)
def _stiffness_matrices(model: AeroelasticModel, aero, flight: FlightState, q_red):
    influence = _linearised_influence(model, aero, flight, q_red)
    params = (model, aero, flight, Loads.zeros(model.structure), jnp.asarray(1.0), influence)
    static = (False, True)
    K = _internal_jacobian(q_red, params, static)
    # _external = -(P^T F); its Jacobian is -dF/dq; Q = dF/dq / q_inf.
    Q = -jax.jacfwd(_external)(q_red, params, static) / flight.dynamic_pressure
    return K, Q


def _host_inputs(who: str, model: AeroelasticModel, aero, flight: FlightState):
    """(model, flight) checked for a host-side eigenproblem: concrete arrays (no JAX
    transformation), the structure and the flight state as `solve_aeroelastic` checks
    them."""
    if any(isinstance(v, jax.core.Tracer) for v in jax.tree.leaves((model, aero, flight))):
        raise JaxwingInputError(f"{who}: an eigenvalue problem on the host, not differentiable and not for "
                                "jax.jit, jax.vmap or jax.grad; call it with concrete arrays")
    model, flight, _, _ = _validate(model, flight, Loads.zeros(model.structure) if isinstance(
        model, AeroelasticModel) else None, None)
    if _is_vlm(aero):
        meshes, flight = aero.check_inputs(model.meshes, flight)
        model = eqx.tree_at(lambda m: m.meshes, model, meshes)
    return model, flight


def _finite_matrices(who: str, mats):
    """The host copies of the linearised system's matrices, refused when NaN or inf."""
    mats = tuple(np.asarray(a) for a in mats)
    if not all(np.all(np.isfinite(a)) for a in mats):
        raise JaxwingInputError(f"{who}: the linearised aeroelastic system holds NaN or inf (the aerodynamic "
                                "method failed at this flight state or shape)")
    return mats


@leading_message()
def divergence_dynamic_pressure(model: AeroelasticModel, aero, flight: FlightState, q_nodes=None) -> float:
    """Divergence dynamic pressure q_D (Pa) of the system linearised at `q_nodes`
    ((n_nodes, 6), default the undeformed shape) for the flight state's Mach number,
    angle of attack and controls. `inf` when no positive real root exists (e.g. a
    swept-back wing whose bending relieves the twist).

    Not differentiable (an eigenvalue problem on the host); use it as a check.
    """
    model, flight = _host_inputs("divergence_dynamic_pressure", model, aero, flight)
    S = model.structure
    if q_nodes is not None and np.shape(q_nodes) != (S.n_nodes, 6):
        raise JaxwingInputError(f"q_nodes: expected shape {(S.n_nodes, 6)} (n_nodes, 6), got {np.shape(q_nodes)}")
    q_red = jnp.zeros(S.n_dof) if q_nodes is None else jnp.asarray(q_nodes, float).reshape(-1)[S.rep]
    if not bool(jnp.all(jnp.isfinite(q_red))):
        raise JaxwingInputError("q_nodes: must be finite (NaN or inf found)")
    if flight.control_deflections.shape[0]:
        # K and Q are the first two matrices of the roll system (the same residual and
        # linearisation): with its program, divergence and aileron reversal on one
        # model compile once (the A320 design's report: two compilations, not three)
        mats = _roll_matrices(model, aero, flight, jnp.asarray(0), q_red)[:2]
    else:
        mats = _stiffness_matrices(model, aero, flight, q_red)
    K, Q = _finite_matrices("divergence_dynamic_pressure", mats)
    free = np.asarray(S.fixed) == 0
    K, Q = K[np.ix_(free, free)], Q[np.ix_(free, free)]
    mu = np.linalg.eigvals(np.linalg.solve(K, Q))
    # Real, positive eigenvalues of K^-1 Q are 1/q_D; tolerate round-off imaginary parts.
    tol = 1e-8 * max(np.max(np.abs(mu)), 1e-300)
    real = mu[(np.abs(mu.imag) <= tol) & (mu.real > tol)].real
    return float(1.0 / real.max()) if real.size else float("inf")


def roll_moment_derivative(model, aero, flight: FlightState, dead_loads: Loads, control: int = 0,
                           rigid: bool = False, solver=CoupledNewton()):
    """dC_l/d(delta_control) per rad at the given flight state: rigid (jig mesh) or
    flexible (at aeroelastic equilibrium, by implicit differentiation).

    Forward mode: one input, so one tangent solve with the coupled Jacobian (reverse
    mode would add the adjoint's transposition and compile about 1.4 times longer)."""

    def cl(delta):
        fl = eqx.tree_at(lambda f: f.control_deflections, flight, flight.control_deflections.at[control].set(delta))
        if rigid:
            return aero(model.meshes, fl, model.reference).Cl
        return solve_aeroelastic(model, aero, fl, dead_loads, solver=solver).loads.Cl

    d0 = flight.control_deflections[control]
    return jax.jvp(cl, (d0,), (jnp.ones_like(d0),))[1]


def aileron_effectiveness(model, aero, flight: FlightState, dead_loads: Loads, control: int = 0,
                          solver=CoupledNewton()):
    """eta = C_l,delta flexible / C_l,delta rigid (seed eq. 87), at the flight state."""
    flex = roll_moment_derivative(model, aero, flight, dead_loads, control, rigid=False, solver=solver)
    rig = roll_moment_derivative(model, aero, flight, dead_loads, control, rigid=True)
    return flex / rig


@design_jit(small_dots=True)
def _roll_matrices(model: AeroelasticModel, aero, flight: FlightState, control, x0):
    """K, Q, Q_d (per unit dynamic pressure), c_x, c_d linearised at the reduced state
    x0 (the jig: zeros; see module doc). `control`: the deflection's index, an integer
    array (traced, so every control and linearisation point share one compilation)."""
    S = model.structure
    zero = Loads.zeros(S)
    static = (False, True)

    def at(delta):
        fl = eqx.tree_at(lambda f: f.control_deflections, flight,
                         flight.control_deflections.at[control].set(delta))
        return (model, aero, fl, zero, jnp.asarray(1.0), None)

    d0 = flight.control_deflections[control]
    K = _internal_jacobian(x0, at(d0), static)
    # a control deflection turns panel normals only, which the frozen path takes as given
    influence = _linearised_influence(model, aero, flight, x0)
    ext = lambda x, d: _external(x, at(d)[:5] + (influence,), static)
    Qx, Qd = jax.jacfwd(ext, argnums=(0, 1))(x0, d0)
    cl = lambda x, d: aero_nodal_loads(model, aero, at(d)[2], S.to_full(x), influence)[1].Cl
    cx, cd = jax.grad(cl, argnums=(0, 1))(x0, d0)
    q = flight.dynamic_pressure
    return K, -Qx / q, -Qd / q, cx, cd


def _roll_system(model, aero, flight, control, who="reversal_dynamic_pressure"):
    model, flight = _host_inputs(who, model, aero, flight)
    if not 0 <= control < flight.control_deflections.shape[0]:
        raise JaxwingInputError(f"control: index {control} outside the flight's "
                                f"{flight.control_deflections.shape[0]} control deflections")
    K, Q, Qd, cx, cd = _finite_matrices(who, _roll_matrices(model, aero, flight, jnp.asarray(control),
                                                            jnp.zeros(model.structure.n_dof)))
    free = np.asarray(model.structure.fixed) == 0
    K, Q = K[np.ix_(free, free)], Q[np.ix_(free, free)]
    Qd, cx = Qd[free], cx[free]
    if abs(float(cd)) == 0.0:
        raise JaxwingInputError(f"control {control}: the rigid rolling-moment derivative is zero "
                                "(no antisymmetric control on a full-span model?)")
    return K, Q, Qd, cx, float(cd)


@leading_message()
def linear_aileron_effectiveness(model: AeroelasticModel, aero, flight: FlightState, dynamic_pressure,
                                 control: int = 0) -> np.ndarray:
    """eta(q) = C_l,d flexible / C_l,d rigid of the system linearised at the jig (see
    the module docstring), for the dynamic pressures `dynamic_pressure` (Pa, scalar or
    array; the flight state gives Mach, alpha and the other deflections). Host-side."""
    return _eta(_roll_system(model, aero, flight, control, "linear_aileron_effectiveness"), dynamic_pressure)


def _eta(system, dynamic_pressure):
    K, Q, Qd, cx, cd = system
    qs = np.atleast_1d(np.asarray(dynamic_pressure, float))
    eta = np.array([1.0 + q * cx @ np.linalg.solve(K - q * Q, Qd) / cd for q in qs])
    return eta if np.ndim(dynamic_pressure) else eta[0]


@leading_message()
def reversal_dynamic_pressure(model: AeroelasticModel, aero, flight: FlightState, control: int = 0) -> float:
    """Aileron reversal dynamic pressure q_R (Pa): the smallest positive q where the
    linearised aileron effectiveness eta(q) (seed eq. 87) crosses zero, from the
    generalised eigenproblem of the module docstring on the full mesh. `inf` when eta
    has no positive root. Needs a control whose rigid rolling moment is non-zero (an
    antisymmetric aileron on a full-span model). Not differentiable (host eigenproblem).
    """
    return _reversal(_roll_system(model, aero, flight, control))


@leading_message()
def aileron_effectiveness_and_reversal(model: AeroelasticModel, aero, flight: FlightState, dynamic_pressure,
                                       control: int = 0) -> tuple[np.ndarray, float]:
    """(`linear_aileron_effectiveness`, `reversal_dynamic_pressure`) from one
    linearisation (the matrices are formed once)."""
    system = _roll_system(model, aero, flight, control, "aileron_effectiveness_and_reversal")
    return _eta(system, dynamic_pressure), _reversal(system)


def _reversal(system) -> float:
    K, Q, Qd, cx, cd = system
    n = K.shape[0]
    A = np.zeros((n + 1, n + 1))
    B = np.zeros((n + 1, n + 1))
    A[:n, :n], A[n, :n], A[n, n] = K, cx, cd
    B[:n, :n], B[:n, n] = Q, Qd
    w, V = scipy.linalg.eig(A, B)
    with np.errstate(all="ignore"):
        ok = np.isfinite(w) & (np.abs(w.imag) <= 1e-8 * np.abs(w)) & (w.real > 0)
        # eigenvectors with t = 0 are divergence modes that do not roll
        t = np.abs(V[n]) / np.maximum(np.max(np.abs(V), axis=0), 1e-300)
    ok &= t > 1e-8
    return float(w.real[ok].min()) if ok.any() else float("inf")
