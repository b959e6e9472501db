"""Nonlinear lifting line (Phillips & Snyder 2000, "Modern adaptation of Prandtl's
classic lifting-line theory", J. Aircraft 37(4); the method of PAWAT in the seed thesis,
section 2.3.2).

One horseshoe vortex per spanwise strip of every `SurfaceMesh`: the bound segment is the
strip's quarter-chord line (quarter-chord points of its two edges, from the mesh
vertices), the trailing legs run from its ends to infinity along the freestream
direction; symmetric meshes get mirror-image horseshoes (about y = 0) with the same
circulation. The control point of each strip is the midpoint of its bound segment, where
the own bound segment induces nothing (it is masked out). For each strip i the
three-dimensional vortex lifting law equals the section lift:

    rho |V_i x dl_i| Gamma_i = 1/2 rho |V_i|^2 c_i ds_i c_l,i(alpha_i) / beta_PG,

    V_i     = V_inf - omega x (r_i - r_ref) + sum_j w_ij Gamma_j  (local velocity, m/s)
    alpha_i = atan2(V_i . n_i, V_i . a_i)                        (local angle of attack)

with a_i the strip's chord direction (leading to trailing edge, so twist and deformation
come from the vertices), n_i = a_i x dl_i / |a_i x dl_i| its normal (the suction side for
a mesh whose spanwise index runs left to right, or root to tip on the right wing),
ds_i = |a_i x dl_i| its span normal to the chord, c_i its mean chord (mean of its two
edge chords), beta_PG = sqrt(1 - M^2) the Prandtl-Glauert factor applied to the section
coefficients (the induced velocities are incompressible).

Section model c_l,i(alpha) = airfoil.lift_coefficient(alpha - dalpha_0,i): the mesh's
camber slope and control deflections shift the zero-lift angle by thin-airfoil theory,
integrating the piecewise-constant slope dz/dx of the strip's chordwise panels
(x aft along the chord, z along n; camber_slope is dz/dx, a deflection delta of gain g
adds dz/dx = -g delta on its panels: trailing edge down):

    dalpha_0 = -(1/pi) sum_k s_k [(sin th - th)]_{th_k}^{th_k+1},
    dc_m     = (pi/4)(A_2 - A_1),  A_n = (2/pi) sum_k s_k [sin(n th) / n]_{th_k}^{th_k+1},

with x/c = (1 - cos th)/2 at the panel edges. For a plain flap of chord fraction E this
is the classical flap effectiveness tau = 1 - (th_h - sin th_h)/pi, th_h = arccos(2E-1)
(e.g. tau = 0.61 for E = 0.25; thin-airfoil theory, larger than measured for large
deflections). Set `mesh_camber=False` when the airfoil model already contains the camber.

Unknowns: x_i = Gamma_i / (V_inf c_i / 2) (the strip lift coefficient of classical
theory, O(1)), residuals divided by q_inf c_i ds_i (also O(1)). Newton's method with
the assembled Jacobian (element-level AD of the section law, the influence tensor w_ij
reused) and a backtracking line search; derivatives by the implicit function theorem at
the converged circulation (a `jax.custom_jvp`: one solve with the Jacobian per tangent,
which JAX transposes for reverse mode into one adjoint solve with the transposed
Jacobian and one VJP of the residual; no differentiation through the iterations), so
that forward mode (the coupled solvers' `jax.jacfwd`) and reverse mode both work.

Loads: Kutta-Joukowski F_i = rho Gamma_i V_i x dl_i at the quarter chord (the strip
point, so the force has no moment arm there) plus the section moment
q_i c_i^2 ds_i c_m,i about the strip's pitch axis n_i x a_i; c_m,i = (airfoil c_m +
dc_m,i) / beta_PG. CD_induced from the Trefftz plane (the trailing legs projected on the
plane normal to the freestream). Valid for aspect ratios above ~4 (no chordwise
discretisation) and attached flow; beyond the section c_l maximum the solution may be
non-unique (reported as `n_post_stall`).

Accuracy (tests/test_lifting_line.py): with control points at the bound-segment
midpoints the discrete lifting line converges like 1/n (n strips per semi-span, the tip
strips carry the error): AR 8, cosine spacing, n = 40: elliptic wing CL_alpha +0.28 %,
CDi -1.5 % against Prandtl; rectangular wing CL_alpha +0.44 %, CDi -1.2 % against
Glauert's series; the Richardson extrapolation 2 f(40) - f(20) agrees to < 0.05 %. Against the VLM
(`jaxwing.aerodynamics.vlm`, 6 x 30 panels) on a tapered AR 8 half wing at 4 deg:
CL +5 % unswept (the lifting line has no chordwise lifting-surface effect), +10 % at
30 deg quarter-chord sweep, where the straight-segment lifting line also overloads the
tips and gives a ~65 % higher Trefftz CDi: use the VLM for strongly swept wings.

Symmetric (half) meshes represent symmetric flight only: sideslip and roll/yaw rates
are refused (the mirror image carries the same circulation, so control deflections on
a half model are symmetric too).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import JaxwingInputError, check_finite, check_positive, check_range, leading_message, tied_checks
from jaxwing._status import MAX_STEPS_REACHED as MAX_ITERATIONS
from jaxwing._status import NONFINITE, POST_STALL
from jaxwing._status import SUCCESSFUL as SUCCESS
from jaxwing.aerodynamics.airfoil import AbstractAirfoil, LinearAirfoil
from jaxwing.aerodynamics.biot_savart import horseshoe_velocity, segment_velocity
from jaxwing.aerodynamics.interface import (AeroLoads, FlightState, Reference, SurfaceMesh,
                                            freestream_velocity)

_MIRROR = jnp.array([1.0, -1.0, 1.0])  # reflection y -> -y of a position or force
_MIRROR_PSEUDO = jnp.array([-1.0, 1.0, -1.0])  # reflection of a moment (pseudo-vector)

# Status codes of `LiftingLineSolution.result` (SUCCESS, MAX_ITERATIONS, NONFINITE,
# POST_STALL, imported above): jaxwing's one enumeration (`jaxwing._status.Status`).
_MESSAGES = tuple(
    {
        SUCCESS: "",
        MAX_ITERATIONS: "lifting line: Newton did not converge within max_iterations (see LiftingLine.solve for "
                        "the residual; try more iterations or a continuation start)",
        NONFINITE: "lifting line: non-finite circulation or residual (bad input or diverged Newton)",
        POST_STALL: "lifting line: converged with strips beyond the section c_l maximum (post-stall, the "
                    "solution is not unique); set allow_post_stall=True to accept it",
    }.get(k, f"lifting line: status {k} (not set by the lifting line)") for k in range(POST_STALL + 1))


def _unit(v):
    return v / jnp.linalg.norm(v, axis=-1, keepdims=True)


class StripGeometry(eqx.Module):
    """Lifting-line data of the spanwise strips of one surface (n = ns strips), m, rad.

    Attributes:
        a, b: (n, 3) quarter-chord points of the strip's two edges (bound segment a -> b).
        point: (n, 3) control / reference point, the midpoint of a and b.
        chord: (n,) mean chord, m.
        span: (n,) strip span normal to the chord, |a_hat x (b - a)|, m.
        chord_dir, normal, pitch_axis: (n, 3) unit vectors a_hat (leading to trailing
            edge), n = a_hat x (b - a) normalised, and n x a_hat (nose-up axis).
        alpha0_shift: (n,) zero-lift-angle shift from camber and controls, rad.
        cm_shift: (n,) c_m,c/4 increment from camber and controls.
    """

    a: Float[Array, "n 3"]
    b: Float[Array, "n 3"]
    point: Float[Array, "n 3"]
    chord: Float[Array, " n"]
    span: Float[Array, " n"]
    chord_dir: Float[Array, "n 3"]
    normal: Float[Array, "n 3"]
    pitch_axis: Float[Array, "n 3"]
    alpha0_shift: Float[Array, " n"]
    cm_shift: Float[Array, " n"]


def strip_geometry(mesh: SurfaceMesh, control_deflections: Float[Array, " k"],
                   mesh_camber: bool = True) -> StripGeometry:
    """Quarter-chord lines, chords, orientation and thin-airfoil camber/control shifts of
    the strips of `mesh` (see the module docstring)."""
    v = mesh.vertices
    le, te = v[0], v[-1]
    qc = le + 0.25 * (te - le)
    a, b = qc[:-1], qc[1:]
    dl = b - a
    edge_chord = jnp.linalg.norm(te - le, axis=-1)
    chord = 0.5 * (edge_chord[:-1] + edge_chord[1:])
    cvec = 0.5 * ((te - le)[:-1] + (te - le)[1:])
    chord_dir = _unit(cvec)
    nvec = jnp.cross(chord_dir, dl)
    span = jnp.linalg.norm(nvec, axis=-1)
    normal = nvec / span[:, None]
    pitch_axis = jnp.cross(normal, chord_dir)

    # Chord fractions of the chordwise vertex rows on the strip's mid line; ends are 0, 1.
    mid = 0.5 * (v[:, :-1] + v[:, 1:])  # (nc+1, ns, 3)
    xi = jnp.sum((mid[1:-1] - mid[0]) * cvec, axis=-1) / jnp.sum(cvec * cvec, axis=-1)
    xi = jnp.clip(xi, 1e-9, 1 - 1e-9)
    ns = chord.shape[0]
    theta = jnp.concatenate([jnp.zeros((1, ns)), jnp.arccos(1 - 2 * xi), jnp.full((1, ns), jnp.pi)])
    idx = mesh.control_index
    deflection = jnp.where(idx >= 0, control_deflections[jnp.clip(idx, 0)], 0.0)
    slope = -mesh.control_gain * deflection  # trailing edge down: dz/dx < 0 on the flap
    if mesh_camber:
        slope = slope + mesh.camber_slope
    t0, t1 = theta[:-1], theta[1:]
    alpha0_shift = -jnp.sum(slope * ((jnp.sin(t1) - t1) - (jnp.sin(t0) - t0)), axis=0) / jnp.pi
    a1 = 2 / jnp.pi * jnp.sum(slope * (jnp.sin(t1) - jnp.sin(t0)), axis=0)
    a2 = 1 / jnp.pi * jnp.sum(slope * (jnp.sin(2 * t1) - jnp.sin(2 * t0)), axis=0)
    cm_shift = jnp.pi / 4 * (a2 - a1)
    return StripGeometry(a, b, 0.5 * (a + b), chord, span, chord_dir, normal, pitch_axis,
                         alpha0_shift, cm_shift)


class LiftingLineSolution(eqx.Module):
    """Everything a lifting-line solve produced.

    Attributes:
        loads: the `AeroLoads` (valid only where `result == SUCCESS`).
        circulation: tuple of (ns,) bound circulation per surface, m^2/s.
        alpha_local: tuple of (ns,) local angle of attack at the control points, rad.
        result: int status (`jaxwing._status.Status`), SUCCESS (0), MAX_ITERATIONS (1),
            NONFINITE (2), POST_STALL (8).
        iterations: Newton iterations taken.
        residual: max |scaled residual| at the returned circulation (lift-coefficient
            units).
        n_post_stall: strips where dc_l/dalpha < 0 (beyond the section maximum).
        n_out_of_range: strips outside the airfoil's data range (tabulated: extrapolated).
        CD_induced_nearfield: induced drag coefficient from the Kutta-Joukowski forces at
            the lifting line (a check on the Trefftz value in `loads`).
    """

    loads: AeroLoads
    circulation: tuple
    alpha_local: tuple
    result: Int[Array, ""]
    iterations: Int[Array, ""]
    residual: Float[Array, ""]
    n_post_stall: Int[Array, ""]
    n_out_of_range: Int[Array, ""]
    CD_induced_nearfield: Float[Array, ""]

    @property
    def converged(self):
        return self.result == SUCCESS


def _validate(meshes, flight, reference, n_controls_needed):
    """Checked copies of the inputs. Concrete inputs raise `JaxwingInputError` here; under
    an outer jit/grad the checks are `equinox.error_if`s threaded into the returned
    arrays (so they are not dead code)."""
    f = flight
    mach = check_range("flight.mach (Prandtl-Glauert needs 0 <= M < 1)", f.mach, -1.0, 1.0,
                       inclusive=False)
    # the checks of inputs a result may not use (the deflection of a control no strip
    # carries, the reference lengths of CL) tied to alpha too, which every result uses
    r = reference
    alpha, (deflections, *ref) = tied_checks(check_finite("flight.alpha", f.alpha), [
        ("flight.control_deflections", f.control_deflections, "finite"), ("reference.area", r.area, "positive"),
        ("reference.chord", r.chord, "positive"), ("reference.span", r.span, "positive"),
        ("reference.point", r.point, "finite")])
    flight = FlightState(
        check_positive("flight.airspeed", f.airspeed), check_positive("flight.density", f.density),
        alpha, check_finite("flight.beta", f.beta),
        check_positive("flight.mach", mach, allow_zero=True), check_finite("flight.rates", f.rates), deflections)
    reference = Reference(*ref)
    checked = []
    for k, m in enumerate(meshes):
        nc, ns = m.shape
        if nc < 1 or ns < 1:
            raise JaxwingInputError(f"meshes[{k}].vertices: need at least one panel, got shape {m.vertices.shape}")
        v = check_finite(f"meshes[{k}].vertices", m.vertices)
        edge_chord = jnp.linalg.norm(v[-1] - v[0], axis=-1)
        chord = check_positive(f"meshes[{k}] strip chord (mean of the edge chords, m)",
                               0.5 * (edge_chord[:-1] + edge_chord[1:]))
        qc = v[0] + 0.25 * (v[-1] - v[0])
        span = check_positive(f"meshes[{k}] strip span (quarter-chord segment length, m)",
                              jnp.linalg.norm(jnp.diff(qc, axis=0), axis=-1))
        if isinstance(chord, jax.core.Tracer) or isinstance(span, jax.core.Tracer):
            # Thread the derived checks into the vertices.
            v = v + 0.0 * (jnp.sum(chord) + jnp.sum(span))
        idx = m.control_index
        if not isinstance(idx, jax.core.Tracer) and np.any(np.asarray(idx) >= n_controls_needed):
            raise JaxwingInputError(
                f"meshes[{k}].control_index: refers to control {int(np.max(idx))} but "
                f"flight.control_deflections has {n_controls_needed} entries")
        checked.append(SurfaceMesh(v, check_finite(f"meshes[{k}].camber_slope", m.camber_slope), idx,
                                   check_finite(f"meshes[{k}].control_gain", m.control_gain), m.symmetric,
                                   m.collocation_span))
    return tuple(checked), flight, reference


class LiftingLine(eqx.Module):
    """Nonlinear lifting-line method: `method(meshes, flight, reference) -> AeroLoads`.

    Attributes:
        airfoil: one `AbstractAirfoil` for all strips (parameters scalar, or arrays over
            all strips of all meshes concatenated), or a tuple with one airfoil per mesh
            (parameters scalar or (ns,) for that mesh).
        tolerance: Newton stops when max |scaled residual| <= tolerance (c_l units).
        max_iterations: Newton iteration limit.
        mesh_camber: add the mesh's camber slope to the airfoil's zero-lift angle and c_m
            (static; controls are always added).
        allow_post_stall: accept solutions with strips beyond the section c_l maximum
            (static; otherwise they are reported as POST_STALL and raise in `__call__`).
        core_radius: vortex core radius of the Biot-Savart kernel, m.
    """

    airfoil: AbstractAirfoil | tuple = eqx.field(default_factory=LinearAirfoil)
    # Arrays, not static: changing them does not recompile.
    tolerance: Float[Array, ""] = eqx.field(default=1e-12, converter=lambda t: jnp.asarray(t, float))
    max_iterations: Int[Array, ""] = eqx.field(default=50, converter=lambda k: jnp.asarray(k, int))
    mesh_camber: bool = eqx.field(static=True, default=True)
    allow_post_stall: bool = eqx.field(static=True, default=False)
    core_radius: float = eqx.field(static=True, default=1e-8)

    @leading_message(RuntimeError, _MESSAGES)
    def __call__(self, meshes, flight: FlightState, reference: Reference) -> AeroLoads:
        """Loads of the converged lifting line; raises if the solve failed (status in
        the message; `solve` returns the status instead)."""
        sol = self.solve(meshes, flight, reference)
        return _raise_if_failed(sol).loads

    @leading_message(RuntimeError, _MESSAGES)
    def solve(self, meshes, flight: FlightState, reference: Reference,
              initial_circulation=None) -> LiftingLineSolution:
        """Solve and return the full `LiftingLineSolution` (status, iterations, residual,
        circulation). `initial_circulation`: optional tuple of (ns,) start values, m^2/s
        (continuation, e.g. the previous solution of an angle-of-attack sweep)."""
        meshes = (meshes,) if isinstance(meshes, SurfaceMesh) else tuple(meshes)
        if not meshes:
            raise JaxwingInputError("meshes: need at least one SurfaceMesh")
        meshes, flight, reference = _validate(meshes, flight, reference,
                                              flight.control_deflections.shape[0])
        if isinstance(self.airfoil, tuple) and len(self.airfoil) != len(meshes):
            raise JaxwingInputError(
                f"airfoil: {len(self.airfoil)} airfoils given for {len(meshes)} meshes")
        if initial_circulation is None:  # zero start (one compiled program either way)
            initial_circulation = tuple(jnp.zeros(m.shape[1]) for m in meshes)
        initial_circulation = tuple(jnp.asarray(g, dtype=float) for g in initial_circulation)
        if len(initial_circulation) != len(meshes):
            raise JaxwingInputError(f"initial_circulation: need one array per mesh ({len(meshes)})")
        for k, (g, m) in enumerate(zip(initial_circulation, meshes)):
            if g.shape != (m.shape[1],):
                raise JaxwingInputError(f"initial_circulation[{k}]: expected shape {(m.shape[1],)}, got {g.shape}")
        return _solve(self, meshes, flight, reference, initial_circulation)


@eqx.filter_jit
def _raise_if_failed(sol: LiftingLineSolution) -> LiftingLineSolution:
    return eqx.branched_error_if(sol, sol.result != SUCCESS, sol.result, _MESSAGES)


def _section_cl(airfoil, alpha_eff, sizes):
    """Airfoil lift and moment coefficients and in-range flags of all strips
    (concatenated); `airfoil` is one model or a tuple with one per mesh."""
    if isinstance(airfoil, tuple):
        parts = np.split(np.arange(sum(sizes)), np.cumsum(sizes)[:-1])
        cl = jnp.concatenate([af.lift_coefficient(alpha_eff[p]) for af, p in zip(airfoil, parts)])
        cm = jnp.concatenate([af.moment_coefficient(alpha_eff[p]) for af, p in zip(airfoil, parts)])
        ok = jnp.concatenate([af.in_range(alpha_eff[p]) for af, p in zip(airfoil, parts)])
        return cl, cm, ok
    return airfoil.lift_coefficient(alpha_eff), airfoil.moment_coefficient(alpha_eff), airfoil.in_range(alpha_eff)


class _Problem(eqx.Module):
    """Everything the Phillips-Snyder residual depends on (the differentiable inputs of
    the implicit solve). Shapes: n strips of all meshes."""

    W: Float[Array, "n n 3"]  # induced velocity at control point i per unit Gamma_j
    V0: Float[Array, "n 3"]  # freestream + rotation velocity at the control points
    dl: Float[Array, "n 3"]
    span: Float[Array, " n"]
    chord_dir: Float[Array, "n 3"]
    normal: Float[Array, "n 3"]
    shift: Float[Array, " n"]
    g: Float[Array, " n"]  # Gamma = g x
    vinf: Float[Array, ""]
    beta_pg: Float[Array, ""]
    airfoil: AbstractAirfoil | tuple


def _velocity(x, p: _Problem):
    return p.V0 + jnp.einsum("ijk,j->ik", p.W, p.g * x)


def _local_alpha(V, p: _Problem):
    return jnp.arctan2(jnp.sum(V * p.normal, -1), jnp.sum(V * p.chord_dir, -1))


def _local_residual(V, x, p: _Problem, sizes):
    """Scaled residual of every strip from its local velocity V (n, 3) and x (n,)."""
    cl, _, _ = _section_cl(p.airfoil, _local_alpha(V, p) - p.shift, sizes)
    kj = jnp.linalg.norm(jnp.cross(V, p.dl), axis=-1) / (p.vinf * p.span)
    return kj * x - jnp.sum(V * V, -1) / p.vinf**2 * cl / p.beta_pg


def _residual(x, p: _Problem, sizes):
    return _local_residual(_velocity(x, p), x, p, sizes)


def _jacobian(x, p: _Problem, sizes):
    """dR/dx (n, n) assembled from strip-level derivatives: dR_i/dx_i and dR_i/dV_i
    (elementwise AD, cheap) and the influence tensor (no n JVPs of the global residual)."""
    V = _velocity(x, p)
    diag = jax.jvp(lambda x_: _local_residual(V, x_, p, sizes), (x,), (jnp.ones_like(x),))[1]
    dv = jax.vmap(lambda e: jax.jvp(lambda V_: _local_residual(V_, x, p, sizes), (V,),
                                    (jnp.broadcast_to(e, V.shape),))[1], out_axes=1)(jnp.eye(3))
    return jnp.diag(diag) + jnp.einsum("ik,ijk->ij", dv, p.W) * p.g[None, :]


_STEPS = 0.5 ** np.arange(8.0)  # backtracking line-search step lengths


def _newton(x0, p: _Problem, settings, sizes):
    """Newton with an Armijo backtracking line search; returns x and (iterations,
    max |residual|)."""
    tolerance, max_iterations = settings
    steps = jnp.asarray(_STEPS)

    def cond(state):
        x, r, k = state
        rn = jnp.max(jnp.abs(r))
        return (k < max_iterations) & (rn > tolerance) & jnp.isfinite(rn)

    def body(state):
        x, r, k = state
        dx = jax.scipy.linalg.lu_solve(jax.scipy.linalg.lu_factor(_jacobian(x, p, sizes)), -r)
        trial = jax.vmap(lambda t: _residual(x + t * dx, p, sizes))(steps)  # (8, n)
        norms = jnp.linalg.norm(trial, axis=1)
        norms = jnp.where(jnp.isfinite(norms), norms, jnp.inf)
        ok = norms <= (1 - 1e-4 * steps) * jnp.linalg.norm(r)
        i = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmin(norms))
        return x + steps[i] * dx, trial[i], k + 1

    x, r, k = jax.lax.while_loop(cond, body, (x0, _residual(x0, p, sizes), jnp.array(0)))
    return x, (k, jnp.max(jnp.abs(r)))


def _zero_tangent(a):
    """The zero tangent of `a` (float0 for integers)."""
    if jnp.issubdtype(jnp.result_type(a), jnp.inexact):
        return jnp.zeros_like(a)
    return np.zeros(jnp.shape(a), jax.dtypes.float0)


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def _implicit_solve(x0, p: _Problem, settings, sizes):
    return _newton(x0, p, settings, sizes)


@_implicit_solve.defjvp
def _implicit_jvp(sizes, primals, tangents):
    """Implicit function theorem at the root R(x*, p) = 0: J dx = -(dR/dp) dp, one
    solve with the assembled Jacobian J = dR/dx. The tangent is linear in dp, so JAX
    transposes it for reverse mode (one adjoint solve J^T lam = x_bar and one VJP of
    the residual), and forward mode (`jax.jvp`, `jax.jacfwd`: the coupled Newton's
    Jacobian) gets it directly; the start x0 carries no derivative. The primal comes
    from `_implicit_solve` itself, so that higher derivatives use this rule again."""
    x0, p, settings = primals
    _, dp, _ = tangents
    x, aux = _implicit_solve(x0, p, settings, sizes)
    _, r_dot = jax.jvp(lambda p_: _residual(x, p_, sizes), (p,), (dp,))
    dx = jax.scipy.linalg.lu_solve(jax.scipy.linalg.lu_factor(_jacobian(x, p, sizes)), -r_dot)
    return (x, aux), (dx, jax.tree.map(_zero_tangent, aux))


@eqx.filter_jit
def _solve(method: LiftingLine, meshes, flight, reference, initial_circulation):
    sizes = [m.shape[1] for m in meshes]
    strips = [strip_geometry(m, flight.control_deflections, method.mesh_camber) for m in meshes]
    cat = lambda name: jnp.concatenate([getattr(s, name) for s in strips])
    A, B, P = cat("a"), cat("b"), cat("point")
    chord, span, adir, ndir = cat("chord"), cat("span"), cat("chord_dir"), cat("normal")
    shift, cm_shift, pitch = cat("alpha0_shift"), cat("cm_shift"), cat("pitch_axis")
    n = A.shape[0]
    sym = np.concatenate([np.full(s, m.symmetric) for s, m in zip(sizes, meshes)])
    mirror_src = np.nonzero(sym)[0]

    vinf_vec = freestream_velocity(flight)
    vinf = flight.airspeed
    d = vinf_vec / vinf  # wake direction
    sym_flight_ok = (jnp.abs(flight.beta) < 1e-12) & (jnp.abs(flight.rates[0]) < 1e-12) & (
        jnp.abs(flight.rates[2]) < 1e-12)
    if mirror_src.size:
        # A mirrored half model is a symmetric flight state; antisymmetric inputs
        # (sideslip, roll or yaw rate) would be silently mirrored.
        vinf_vec = eqx.error_if(vinf_vec, ~sym_flight_ok,
                                "symmetric mesh: flight.beta and the roll/yaw rates must be 0")
    beta_pg = jnp.sqrt(1.0 - flight.mach**2)

    # Influence tensor w_ij (n, n, 3): velocity at control point i per unit Gamma_j. The
    # mirror images (reversed: same lift sense) are appended to the real horseshoes so
    # that one kernel call covers both, then added onto the columns of their sources.
    rc = method.core_radius
    dm = d * _MIRROR
    n_all = n + mirror_src.size
    A_all = jnp.concatenate([A, B[mirror_src] * _MIRROR])
    B_all = jnp.concatenate([B, A[mirror_src] * _MIRROR])
    D_all = jnp.concatenate([jnp.broadcast_to(d, (n, 3)), jnp.broadcast_to(dm, (mirror_src.size, 3))])
    self_pair = (jnp.arange(n)[:, None] == jnp.arange(n_all)[None, :])[..., None]
    # Own bound segment: zero on its own line; substitute a far point (double where).
    far = P[:, None] + jnp.where(self_pair, 1e3 * (1.0 + jnp.abs(B - A).sum()), 0.0)
    W_all = horseshoe_velocity(P[:, None], A_all[None], B_all[None], D_all[None], rc,
                               include_bound=False)
    W_all = W_all + jnp.where(self_pair, 0.0, segment_velocity(far, A_all[None], B_all[None], rc))
    W = W_all[:, :n].at[:, mirror_src].add(W_all[:, n:])

    omega = flight.rates
    V0 = vinf_vec[None, :] - jnp.cross(omega[None, :], P - reference.point[None, :])
    dl = B - A
    g = 0.5 * vinf * chord  # Gamma = g x

    problem = _Problem(W, V0, dl, span, adir, ndir, shift, g, vinf, beta_pg, method.airfoil)
    x0 = jnp.concatenate(initial_circulation) / g
    settings = (method.tolerance, method.max_iterations)
    x, (iterations, res) = _implicit_solve(x0, problem, settings, tuple(sizes))

    # Loads at the converged circulation.
    gamma = g * x
    V = _velocity(x, problem)
    alpha = _local_alpha(V, problem)
    alpha_eff = alpha - shift
    _, cm, in_range = _section_cl(method.airfoil, alpha_eff, sizes)
    slope = jax.jvp(lambda a_: _section_cl(method.airfoil, a_, sizes)[0], (alpha_eff,), (jnp.ones(n),))[1]
    rho = flight.density
    F = rho * gamma[:, None] * jnp.cross(V, dl)
    qloc = 0.5 * rho * jnp.sum(V * V, -1)
    M = (qloc * chord**2 * span * (cm + cm_shift) / beta_pg)[:, None] * pitch

    w = jnp.asarray(1.0 + sym)  # each symmetric strip counts twice in the totals
    r = P - reference.point
    total_force = jnp.sum(F, 0) + jnp.sum((F * _MIRROR)[mirror_src], 0)
    total_moment = jnp.sum(jnp.cross(r, F) + M, 0) + jnp.sum(
        (jnp.cross(P * _MIRROR - reference.point, F * _MIRROR) + M * _MIRROR_PSEUDO)[mirror_src], 0)

    # Trefftz plane: trailing legs projected on the plane normal to d, velocities of the
    # doubly infinite 2D vortices (twice the semi-infinite legs) at the projected midpoints.
    proj = lambda p: p - jnp.sum(p * d, -1, keepdims=True) * d
    At, Bt = proj(A), proj(B)
    Mt = 0.5 * (At + Bt)
    Wt = 2 * horseshoe_velocity(Mt[:, None], proj(A_all)[None], proj(B_all)[None], D_all[None], rc,
                                include_bound=False)
    Wt = Wt[:, :n].at[:, mirror_src].add(Wt[:, n:])
    vt = jnp.einsum("ijk,j->ik", Wt, gamma)
    drag_t = 0.5 * rho * jnp.sum(w * gamma * jnp.sum(vt * jnp.cross(Bt - At, d), -1))

    q = flight.dynamic_pressure
    S, cref, bref = reference.area, reference.chord, reference.span
    ca, sa = jnp.cos(flight.alpha), jnp.sin(flight.alpha)
    lift_dir = jnp.stack([-sa, 0.0 * sa, ca])
    strip_lift_dir = _unit(jnp.cross(d, dl))
    strip_cl = jnp.sum(F * strip_lift_dir, -1) / (q * chord * span)
    split = lambda arr: tuple(jnp.split(arr, np.cumsum(sizes)[:-1]))
    loads = AeroLoads(
        strip_forces=split(F), strip_moments=split(M), strip_points=split(P), strip_cl=split(strip_cl),
        total_force=total_force, total_moment=total_moment,
        CL=jnp.dot(total_force, lift_dir) / (q * S),
        CD_induced=drag_t / (q * S),
        CY=total_force[1] / (q * S),  # body y (right), as the VLM
        Cl=-total_moment[0] / (q * S * bref),
        Cm=total_moment[1] / (q * S * cref),
        Cn=-total_moment[2] / (q * S * bref),
    )
    n_post = jnp.sum(slope < 0)
    finite = jnp.isfinite(res) & jnp.all(jnp.isfinite(x))
    result = jnp.where(~finite, NONFINITE, jnp.where(res > method.tolerance, MAX_ITERATIONS,
                       jnp.where((n_post > 0) & (not method.allow_post_stall), POST_STALL, SUCCESS)))
    return LiftingLineSolution(
        loads=loads, circulation=split(gamma), alpha_local=split(alpha), result=result,
        iterations=iterations, residual=res, n_post_stall=n_post,
        n_out_of_range=jnp.sum(~in_range),
        CD_induced_nearfield=jnp.dot(total_force, d) / (q * S))
