"""Vortex lattice method with a frozen influence (`VortexLattice.influence`): the
horseshoe geometry frozen on the jig mesh, the deformation entering through the normals,
the onset flow at the collocation points and the Kutta-Joukowski force vectors.

What is compared with what: the frozen path against the full re-assembly of the same
code path (`influence=None`, validated elsewhere against theory); the order of the
freezing error against the exact second-order behaviour that the linear-aeroelastic
(NASTRAN SOL 144-style) reasoning predicts; gradients against central finite
differences."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import central_fd, rel_err
from jaxwing._checks import JaxwingInputError
from jaxwing.aerodynamics.interface import SurfaceMesh, flight_state
from jaxwing.aerodynamics.vlm import Influence, VortexLattice

from vlm_meshes import reference, wing

HALF_SPAN = 5.0
CHORD = dict(chord_fn=lambda e: 1.2 - 0.6 * e, xle_fn=lambda e: 0.3 * e)
REF = reference(9.0, 0.9, 10.0, point=(0.25, 0.0, 0.0))
FLIGHT = flight_state(40.0, 1.1, alpha=np.deg2rad(4.0), mach=0.3)


def half_wing(nc=3, ns=8, flap=None):
    return wing(2 * HALF_SPAN, nc=nc, ns=ns, half=True, flap=flap, **CHORD)


def bend_twist(P0, eps):
    """Vertices of the jig mesh `P0` bent (tip deflection 0.5 eps m, quadratic) and
    twisted nose-down about the 40 %-chord axis by 0.3 eps rad at the tip (linear), an
    exact rotation (so second-order terms in eps are present)."""
    x, y = P0[..., 0], P0[..., 1]
    eta = y / HALF_SPAN
    x_axis = 0.3 * eta + 0.4 * (1.2 - 0.6 * eta)
    th = 0.3 * eps * eta
    r = x - x_axis
    dx = r * (jnp.cos(th) - 1.0)
    dz = -r * jnp.sin(th) + 0.5 * eps * eta**2
    return P0 + jnp.stack([dx, 0.0 * dx, dz], axis=-1)


def flat(loads):
    """CL, Cm and the strip forces of the first surface as one vector."""
    return jnp.concatenate([loads.CL[None], loads.Cm[None], loads.strip_forces[0].ravel()])


def with_vertices(mesh, V):
    return eqx.tree_at(lambda m: m.vertices, mesh, V)


def test_frozen_influence_on_its_own_mesh_equals_the_full_solve():
    """Built on the very meshes it is used with, the frozen path is the same
    computation (only the order of operations in A = V . n differs): every load, the
    circulation and the induced velocities agree to 1e-12 (relative per array), for two
    surfaces with a deflected flap, camber, a pitch rate and chunked assembly (linear
    forces here, to save compile time; the near-field forces are compared at the jig in
    `test_freezing_error_is_first_order_with_near_field_forces`)."""
    w = half_wing(flap=(0.6, 0.4, 0.9))
    w = eqx.tree_at(lambda m: m.camber_slope, w, -0.05 * jnp.ones((3, 8)))
    tail = wing(4.0, lambda e: 0.8 - 0.3 * e, lambda e: 6.0 + 0.2 * e, 2, 4, half=True)
    tail = eqx.tree_at(lambda m: m.vertices, tail, tail.vertices + jnp.array([0.0, 0.0, 0.5]))
    f = flight_state(40.0, 1.1, alpha=np.deg2rad(4.0), mach=0.5, rates=(0.0, 0.05, 0.0),
                     control_deflections=(np.deg2rad(5.0),))
    method = VortexLattice(chunk_size=10, near_field_induced=False)  # 32 panels: 4 chunks, padded
    infl = method.influence((w, tail), f)
    assert isinstance(infl, Influence) and infl.collocation_velocity.shape == (3, 32, 32)
    full = method.solve((w, tail), f, REF)
    frozen = method.solve((w, tail), f, REF, influence=infl)
    for a, b in zip(jax.tree_util.tree_leaves(full), jax.tree_util.tree_leaves(frozen)):
        assert rel_err(b, a) < 1e-12 or np.max(np.abs(np.asarray(a))) < 1e-14
    assert float(frozen.residual) < 1e-12


@pytest.fixture(scope="module")
def deformation_study():
    """Loads (CL, Cm, strip forces) of the bent and twisted wing at eps = 0.04 and 0.02,
    and their eps-derivatives at the jig, by the full and the frozen path, for the linear
    (onset-flow) and the near-field Kutta-Joukowski forces."""
    mesh = half_wing()
    P0 = mesh.vertices
    out = {}
    for near_field in (False, True):
        method = VortexLattice(wake="body", near_field_induced=near_field)
        infl = method.influence((mesh,), FLIGHT)

        def loads(eps):
            m = with_vertices(mesh, bend_twist(P0, eps))
            return jnp.stack([flat(method((m,), FLIGHT, REF)), flat(method((m,), FLIGHT, REF, influence=infl))])

        # One compiled program: the loads at eps and their eps-derivative there.
        run = jax.jit(lambda e: jax.jvp(loads, (e,), (1.0,)))
        diffs = [rel_err(*np.asarray(run(e)[0])[::-1]) for e in (0.04, 0.02)]
        (full0, frozen0), (t_full, t_frozen) = (np.asarray(x) for x in run(0.0))
        assert rel_err(frozen0, full0) < 1e-12  # same mesh: same loads
        out[near_field] = diffs, t_full, t_frozen
    return out


def test_freezing_error_is_second_order_with_linear_forces(deformation_study):
    """Linear Kutta-Joukowski forces (onset flow only), planar jig, body-axis wake: the
    frozen path differs from the full one by O(eps^2) (the error ratio at eps and eps/2
    is 4 within 5 %; measured 4.10, error 2.4e-5 at eps = 0.04), and the first
    derivatives at the jig agree to rounding (asserted 1e-10, measured 2e-16). Why exactly: for a planar lattice, an
    out-of-plane displacement changes the normal wash V_ij . n_i only at second order
    (mirror symmetry z -> -z makes it even in the displacement), and the onset-flow
    forces need no influence at all."""
    (d1, d2), t_full, t_frozen = deformation_study[False]
    assert 3.8 < d1 / d2 < 4.2, (d1, d2)
    assert d1 < 1e-4
    assert rel_err(t_frozen, t_full) < 1e-10
    assert abs(t_frozen[0] - t_full[0]) < 1e-10 * abs(t_full[0])  # CL


def test_freezing_error_is_first_order_with_near_field_forces(deformation_study):
    """With the induced velocity in the Kutta-Joukowski forces (the default) the claim
    'first derivatives agree' does NOT hold: the frozen midpoint velocities miss the
    first-order change of the induced velocity at the bound vortices (the streamwise
    component u, odd in the out-of-plane displacement, times the circulation). Measured
    on this wing: error ratio at eps and eps/2 2.23 (first order), relative
    difference of the eps-derivatives (CL, Cm, strip forces together) 5.1e-4, of
    dCL/deps 8.5e-5, of dCm/deps 3.3e-3. Asserted: first order (ratio within 1.7..2.5) and small (derivative
    difference below 3e-3 relative)."""
    (d1, d2), t_full, t_frozen = deformation_study[True]
    assert 1.7 < d1 / d2 < 2.5, (d1, d2)
    e = rel_err(t_frozen, t_full)
    assert 1e-6 < e < 3e-3, e
    assert abs(t_frozen[0] - t_full[0]) < 3e-3 * abs(t_full[0])


def test_influence_with_circulation_differentiates_the_full_vlm_exactly():
    """Built with `reference=` the influence also holds the circulation of its meshes,
    and a solve linearised there adds the first-order change of the horseshoe geometry
    (zero in value): its tangent along a random displacement of every vertex of two
    surfaces (a bent and twisted symmetric wing with a deflected flap, a full-span tail
    above it), with the near-field forces, M 0.5, a pitch rate, is the full
    re-assembled VLM's to rounding (asserted 1e-10, measured 3e-15), where the plain
    frozen tangent is 11 % off. The two surfaces are bent, twisted and perturbed so that
    the lattice is general (no symmetry helps either path)."""
    rng = np.random.default_rng(0)
    w = half_wing(flap=(0.6, 0.4, 0.9))
    w = with_vertices(w, bend_twist(w.vertices, 0.3) + 0.02 * rng.normal(size=w.vertices.shape))
    tail = wing(4.0, lambda e: 0.8 - 0.3 * e, lambda e: 6.0 + 0.2 * e, 2, 4, half=False)
    tail = with_vertices(tail, tail.vertices + jnp.array([0.0, 0.0, 0.5]) + 0.02 * rng.normal(size=tail.vertices.shape))
    f = flight_state(40.0, 1.1, alpha=np.deg2rad(4.0), mach=0.5, rates=(0.0, 0.05, 0.0),
                     control_deflections=(np.deg2rad(5.0),))
    method = VortexLattice()
    infl = method.influence((w, tail), f, reference=REF)
    assert infl.circulation.shape == (32,)
    dirs = [jnp.asarray(rng.normal(size=m.vertices.shape)) for m in (w, tail)]

    def loads(t, influence):
        ms = tuple(with_vertices(m, m.vertices + t * d) for m, d in zip((w, tail), dirs))
        out = method(ms, f, REF, influence=influence)
        return jnp.concatenate([flat(out), out.strip_forces[1].ravel(), out.strip_moments[0].ravel()])

    tangent = jax.jit(lambda i: jax.jvp(lambda t: loads(t, i), (0.0,), (1.0,)))
    full, t_full = tangent(None)
    lin, t_lin = tangent(infl)
    _, t_frozen = tangent(eqx.tree_at(lambda i: i.circulation, infl, None))
    assert rel_err(lin, full) < 1e-12
    assert rel_err(t_lin, t_full) < 1e-10
    assert rel_err(t_frozen, t_full) > 1e-2
    # and against central differences of the full re-assembled solve (h = 1e-5 m on
    # standard-normal vertex directions; measured 1.2e-8, asserted 1e-6)
    value = jax.jit(lambda t: loads(t, None))
    fd = (value(1e-5) - value(-1e-5)) / 2e-5
    assert rel_err(t_lin, fd) < 1e-6


def test_influence_is_jit_able_inside_a_traced_function():
    """`influence` can be built inside a jitted function of the vertices (e.g. of a
    jig design variable); the frozen solve with it is then the full solve (1e-12)."""
    mesh = half_wing(nc=1, ns=3)
    method = VortexLattice(near_field_induced=False)

    @jax.jit
    def both(V):
        m = with_vertices(mesh, V)
        return flat(method((m,), FLIGHT, REF, influence=method.influence((m,), FLIGHT))), flat(method((m,), FLIGHT, REF))

    frozen, full = both(bend_twist(mesh.vertices, 0.3))
    assert rel_err(frozen, full) < 1e-12


def test_frozen_gradients_against_central_differences():
    """Gradient of CL (frozen influence, near-field forces, on a deformed mesh) with
    respect to every vertex coordinate and alpha: reverse mode against central
    differences (step 1e-6 m and 1e-6 rad, truncation ~1e-10), relative error < 1e-6.
    """
    mesh = half_wing(nc=2, ns=3)
    method = VortexLattice()
    infl = method.influence((mesh,), FLIGHT)
    V1 = bend_twist(mesh.vertices, 0.2)

    @jax.jit
    def cl(V, alpha):
        f = eqx.tree_at(lambda s: s.alpha, FLIGHT, alpha)
        return method((with_vertices(mesh, V),), f, REF, influence=infl).CL

    gV, ga = jax.grad(cl, argnums=(0, 1))(V1, FLIGHT.alpha)
    assert rel_err(gV, central_fd(lambda V: cl(V, FLIGHT.alpha), V1, 1e-6)) < 1e-6
    assert rel_err(ga, central_fd(lambda a: cl(V1, a), FLIGHT.alpha, 1e-6)) < 1e-6


def _primitives(jaxpr, seen):
    for eqn in jaxpr.eqns:
        seen.add(eqn.primitive.name)
        for v in eqn.params.values():
            for sub in v if isinstance(v, (list, tuple)) else (v,):
                if isinstance(sub, jax.extend.core.ClosedJaxpr):
                    _primitives(sub.jaxpr, seen)
                elif isinstance(sub, jax.extend.core.Jaxpr):
                    _primitives(sub, seen)
    return seen


def test_frozen_jacobian_does_not_touch_the_assembly():
    """jacfwd of the frozen loads w.r.t. the vertices contains no influence assembly:
    with chunked assembly (chunk 8 < 24 panels) the full path's Jacobian has the
    `lax.map` (scan) of the chunks, the frozen path's has no scan and no dense LU
    tangent: only the `custom_linear_solve` of the precomputed factors."""
    mesh = half_wing()
    method = VortexLattice(chunk_size=8)
    infl = method.influence((mesh,), FLIGHT)

    def jac(frozen):
        f = lambda V: flat(method((with_vertices(mesh, V),), FLIGHT, REF,
                                  influence=infl if frozen else None))
        return _primitives(jax.make_jaxpr(jax.jacfwd(f))(mesh.vertices).jaxpr, set())

    full, frozen = jac(False), jac(True)
    assert "scan" in full
    assert "scan" not in frozen and "custom_linear_solve" in frozen


def test_mismatched_influence_is_refused():
    """An influence for other meshes, flags, Mach number, wake model or force model is
    refused with an error naming the mismatch."""
    mesh = half_wing()
    method = VortexLattice()
    infl = method.influence((mesh,), FLIGHT)
    cases = [
        ((half_wing(ns=9),), FLIGHT, method, "panels"),
        ((SurfaceMesh(mesh.vertices, mesh.camber_slope, mesh.control_index, mesh.control_gain, symmetric=False),),
         FLIGHT, method, "symmetric"),
        ((mesh,), flight_state(40.0, 1.1, alpha=0.07, mach=0.5), method, "mach"),
        ((mesh,), FLIGHT, VortexLattice(wake="body"), "wake"),
        ((mesh,), FLIGHT, VortexLattice(core_radius=1e-4), "core"),
    ]
    for meshes, f, m, match in cases:
        with pytest.raises(JaxwingInputError, match=match):
            m(meshes, f, REF, influence=infl)
    linear = VortexLattice(near_field_induced=False).influence((mesh,), FLIGHT)
    assert linear.midpoint_velocity is None
    with pytest.raises(JaxwingInputError, match="near_field_induced"):
        method((mesh,), FLIGHT, REF, influence=linear)
    with pytest.raises(JaxwingInputError, match="Influence"):
        method((mesh,), FLIGHT, REF, influence=infl.collocation_velocity)
    # Under jit the Mach check is a run-time error.
    other = flight_state(40.0, 1.1, alpha=0.07, mach=0.5)
    with pytest.raises(Exception, match="Mach"):
        jax.jit(lambda f: method((mesh,), f, REF, influence=infl).CL)(other)


@pytest.mark.parametrize("kernels", ["jax", "native"])
def test_linearisation_on_its_own_mesh_is_the_full_solve_and_its_circulation_tangent_the_frozen_one(kernels):
    """`vlm.linearisation` (the coupled Newton's Jacobian on the native kernels): on its
    own meshes the solve equals the full one (1e-12 per array, measured 1e-15); its
    circulation solves the same linearised normal-wash equation as the frozen
    influence's, so their tangents w.r.t. a bend-twist deformation agree (1e-10); with
    the linear Kutta-Joukowski forces (no near-field velocity, the term it holds
    fixed) so do the strip-force tangents. The JAX and native builds agree."""
    from jaxwing.aerodynamics.vlm import Linearisation, linearisation

    if kernels == "native":
        from jaxwing.aerodynamics import native

        if not native.available():
            pytest.skip("native kernels not available")
    mesh = half_wing()
    for near in (True, False):
        method = VortexLattice(kernels=kernels, near_field_induced=near)
        lin = linearisation(method, (mesh,), FLIGHT, REF)
        assert isinstance(lin, Linearisation)
        full = method.solve((mesh,), FLIGHT, REF)
        same = method.solve((mesh,), FLIGHT, REF, influence=lin)
        assert rel_err(same.gamma[0], full.gamma[0]) < 1e-12
        assert rel_err(flat(same.loads), flat(full.loads)) < 1e-12
        assert rel_err(same.loads.CD_induced, full.loads.CD_induced) < 1e-12

        infl = method.influence((mesh,), FLIGHT)
        P0 = mesh.vertices
        deformed = lambda e: (with_vertices(mesh, bend_twist(P0, e)),)  # noqa: E731
        one = jnp.asarray(1.0)
        g_lin, dg_lin = jax.jvp(lambda e: method.solve(deformed(e), FLIGHT, REF, influence=lin).gamma[0],
                                (jnp.asarray(0.0),), (one,))
        g_inf, dg_inf = jax.jvp(lambda e: method.solve(deformed(e), FLIGHT, REF, influence=infl).gamma[0],
                                (jnp.asarray(0.0),), (one,))
        assert rel_err(dg_lin, dg_inf) < 1e-10
        if not near:
            _, df_lin = jax.jvp(lambda e: flat(method(deformed(e), FLIGHT, REF, influence=lin)), (jnp.asarray(0.0),),
                                (one,))
            _, df_inf = jax.jvp(lambda e: flat(method(deformed(e), FLIGHT, REF, influence=infl)), (jnp.asarray(0.0),),
                                (one,))
            assert rel_err(df_lin, df_inf) < 1e-10


def test_mismatched_linearisation_is_refused():
    from jaxwing.aerodynamics.vlm import linearisation

    method = VortexLattice()
    lin = linearisation(method, (half_wing(),), FLIGHT, REF)
    with pytest.raises(JaxwingInputError, match="Linearisation of surfaces"):
        method.solve((half_wing(ns=6),), FLIGHT, REF, influence=lin)
    with pytest.raises(JaxwingInputError, match="Mach number the linearisation"):
        method.solve((half_wing(),), eqx.tree_at(lambda f: f.mach, FLIGHT, jnp.asarray(0.5)), REF, influence=lin)


def test_lu_factor_and_solve_against_numpy_and_under_vmap():
    """`vlm.lu_factor` / `lu_solve` (the influence matrix's LU, factored as that of A^T):
    A x = b and A^T x = b equal numpy's solves (1e-13 relative); the solve's forward and
    reverse derivatives w.r.t. b are A^-1 and A^-T (1e-13); under `vmap` over matrices
    the program holds no batched LAPACK call (`jaxwing._lapack`: jaxlib's batched kernels
    deadlocked XLA's pool on two cores) and gives the single solves; over right-hand sides
    alone it stays one multi-column triangular solve."""
    import re

    from jaxwing._lapack import BATCHED_LAPACK_CAN_HANG
    from jaxwing.aerodynamics.vlm import lu_factor, lu_solve

    rng = np.random.default_rng(3)
    A = rng.standard_normal((7, 7)) + 4 * np.eye(7)
    b = rng.standard_normal(7)
    F = lu_factor(jnp.asarray(A))
    np.testing.assert_allclose(lu_solve(F, jnp.asarray(b)), np.linalg.solve(A, b), rtol=1e-13)
    np.testing.assert_allclose(lu_solve(F, jnp.asarray(b), trans=True), np.linalg.solve(A.T, b), rtol=1e-13)
    Ainv = np.linalg.inv(A)
    np.testing.assert_allclose(jax.jacfwd(lambda v: lu_solve(F, v))(jnp.asarray(b)), Ainv, atol=1e-13)
    np.testing.assert_allclose(jax.jacrev(lambda v: lu_solve(F, v, trans=True))(jnp.asarray(b)), Ainv.T, atol=1e-13)

    As = jnp.asarray(np.stack([A, A + np.eye(7), 2 * A]))
    bs = jnp.asarray(np.stack([b, -b, 2 * b]))
    batched = jax.jit(jax.vmap(lambda M, v: lu_solve(lu_factor(M), v)))
    calls = re.findall(r"custom_call @(lapack_\w+).*?num_batch_dims = \"(\d+)\"", batched.lower(As, bs).as_text())
    assert calls
    if BATCHED_LAPACK_CAN_HANG:  # this jaxlib: jaxwing._lapack maps the batch
        assert all(n == "0" for _, n in calls)
    np.testing.assert_allclose(batched(As, bs), np.linalg.solve(np.asarray(As), np.asarray(bs)[..., None])[..., 0],
                               rtol=1e-13)
    rhs_only = jax.jit(jax.vmap(lambda v: lu_solve(F, v))).lower(bs).as_text()
    assert len(re.findall(r"custom_call @lapack_dtrsm_ffi", rhs_only)) == 2  # one forward, one back substitution
    np.testing.assert_allclose(jax.vmap(lambda v: lu_solve(F, v))(bs), np.linalg.solve(A, np.asarray(bs).T).T,
                               rtol=1e-13)
