"""The native (C++) lattice kernels give the JAX kernels' VLM: values, forward- and
reverse-mode derivatives, batching; and they refuse what they do not implement.

Reference: `VortexLattice(kernels="jax")`, itself checked against published results
and finite differences in the other VLM tests. Meshes are perturbed randomly (1 cm on
a 4 m chord) so that the comparisons cover general, non-planar lattices; the straight
lattice, whose bound midpoints lie on their neighbours' bound lines, is checked against
finite differences for both kernels in test_vlm_properties.
Tolerances: values 1e-12 relative (the same formulas, other summation order);
derivatives 1e-10 (tangent coefficients summed in another order)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing.aerodynamics import native, vlm
from jaxwing.aerodynamics.interface import Reference, SurfaceMesh, flight_state
from jaxwing.aerodynamics.vlm import VortexLattice

from vlm_meshes import wing

pytestmark = pytest.mark.skipif(not native.available(), reason="native lattice kernels not available here")


def _perturbed(mesh: SurfaceMesh, seed: int, scale=0.01) -> SurfaceMesh:
    noise = np.random.default_rng(seed).standard_normal(mesh.vertices.shape) * scale
    return eqx.tree_at(lambda m: m.vertices, mesh, mesh.vertices + jnp.asarray(noise))


def _swept(nc, ns, half=True, span=20.0, z=0.0, x0=0.0):
    m = wing(span, lambda e: 3.0 - 1.5 * e, lambda e: x0 + 2.0 * e, nc, ns, half=half)
    return eqx.tree_at(lambda m: m.vertices, m, m.vertices.at[..., 2].add(z))


REF = Reference(jnp.asarray(45.0), jnp.asarray(2.3), jnp.asarray(20.0), jnp.zeros(3))
FLIGHT = flight_state(150.0, 0.5, alpha=np.deg2rad(4.0), mach=0.6)


def _rel(a, b):
    return float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(b)))


@pytest.mark.parametrize("half", [True, False])
def test_native_solve_equals_jax_solve(half):
    """One surface (a half wing with its mirror image, or a full span): CL, strip
    forces and moments, induced drag and the induced velocity at the bound midpoints."""
    meshes = (_perturbed(_swept(3, 12, half=half), 1),)
    ref = VortexLattice(kernels="jax").solve(meshes, FLIGHT, REF)
    nat = VortexLattice(kernels="native").solve(meshes, FLIGHT, REF)
    for a, b in [(nat.loads.CL, ref.loads.CL), (nat.loads.CD_induced, ref.loads.CD_induced),
                 (nat.loads.strip_forces[0], ref.loads.strip_forces[0]),
                 (nat.loads.strip_moments[0], ref.loads.strip_moments[0]),
                 (nat.induced_velocity[0], ref.induced_velocity[0]), (nat.gamma[0], ref.gamma[0])]:
        assert _rel(a, b) < 1e-12


def _two_surfaces():
    """A wing and a tail plane above and behind it: each surface's midpoints see the
    other's lattice (no own segment there) and their own (own bound segment skipped)."""
    return (_perturbed(_swept(3, 10), 2), _perturbed(_swept(2, 6, span=8.0, z=1.0, x0=12.0), 3))


def _functional(method, meshes_fn):
    def f(vertices, alpha):
        meshes = meshes_fn(vertices)
        loads = method(meshes, eqx.tree_at(lambda fl: fl.alpha, FLIGHT, alpha), REF)
        return sum(jnp.sum(sf[:, 2] ** 2) for sf in loads.strip_forces) + 1e6 * loads.CD_induced
    return f


def test_native_gradient_and_jvp_equal_jax_two_surfaces():
    """Reverse mode (grad w.r.t. every vertex of both surfaces and alpha) and forward
    mode (a random direction) of a functional of the strip lifts and induced drag."""
    base = _two_surfaces()
    V0 = tuple(m.vertices for m in base)

    def meshes_fn(V):
        return tuple(eqx.tree_at(lambda m: m.vertices, m, v) for m, v in zip(base, V))

    alpha = jnp.asarray(FLIGHT.alpha)
    f_jax = _functional(VortexLattice(kernels="jax"), meshes_fn)
    f_nat = _functional(VortexLattice(kernels="native"), meshes_fn)
    g_jax = jax.jit(jax.grad(f_jax, argnums=(0, 1)))(V0, alpha)
    g_nat = jax.jit(jax.grad(f_nat, argnums=(0, 1)))(V0, alpha)
    for a, b in zip(jax.tree.leaves(g_nat), jax.tree.leaves(g_jax)):
        assert _rel(a, b) < 1e-10
    rng = np.random.default_rng(4)
    D = tuple(jnp.asarray(rng.standard_normal(v.shape)) for v in V0)
    t_jax = jax.jvp(f_jax, (V0, alpha), (D, jnp.asarray(0.01)))[1]
    t_nat = jax.jit(lambda V, a, D: jax.jvp(f_nat, (V, a), (D, jnp.asarray(0.01))))(V0, alpha, D)[1]
    assert abs(float(t_nat - t_jax)) < 1e-10 * abs(float(t_jax))
    # and the native reverse and forward modes agree with each other
    g_dot = sum(jnp.sum(g * d) for g, d in zip(g_nat[0], D)) + 0.01 * g_nat[1]
    assert abs(float(g_dot - t_nat)) < 1e-10 * abs(float(t_nat))


def test_assembled_solve_reuses_the_linearisation_and_equals_the_full_solve():
    """`influence=vlm.Assembled(linearisation(...))` of the very meshes: the full solve's
    loads (1e-13), gradient w.r.t. every vertex and alpha, and forward-mode tangent
    (1e-12), with no influence-matrix assembly and no LU in the value's program (they
    come from the linearisation) and none in the gradient's either (the adjoint reuses
    the linearisation's LU). Two surfaces, each seeing the other's lattice."""
    base = _two_surfaces()
    V0 = tuple(m.vertices for m in base)
    method = VortexLattice(kernels="native")

    def meshes_fn(V):
        return tuple(eqx.tree_at(lambda m: m.vertices, m, v) for m, v in zip(base, V))

    def lin_at(V, alpha):
        return vlm.linearisation(method, meshes_fn(V), eqx.tree_at(lambda fl: fl.alpha, FLIGHT, alpha), REF)

    def f(V, alpha, lin=None):
        fl = eqx.tree_at(lambda f: f.alpha, FLIGHT, alpha)
        loads = method(meshes_fn(V), fl, REF, influence=None if lin is None else vlm.Assembled(lin))
        return sum(jnp.sum(sf[:, 2] ** 2) for sf in loads.strip_forces) + 1e6 * loads.CD_induced

    alpha = jnp.asarray(FLIGHT.alpha)
    lin = jax.jit(lin_at)(V0, alpha)
    assert abs(float(f(V0, alpha, lin) - f(V0, alpha))) < 1e-13 * abs(float(f(V0, alpha)))
    g_full = jax.jit(jax.grad(f, argnums=(0, 1)))(V0, alpha)
    g_asm = jax.jit(jax.grad(f, argnums=(0, 1)))(V0, alpha, lin)
    for a, b in zip(jax.tree.leaves(g_asm), jax.tree.leaves(g_full)):
        assert _rel(a, b) < 1e-12
    D = tuple(jnp.asarray(np.random.default_rng(5).standard_normal(v.shape)) for v in V0)
    t_full = jax.jvp(lambda V: f(V, alpha), (V0,), (D,))[1]
    t_asm = jax.jvp(lambda V: f(V, alpha, lin), (V0,), (D,))[1]
    assert abs(float(t_asm - t_full)) < 1e-12 * abs(float(t_full))
    # and against central differences of the functional, each perturbed point solved
    # with its own linearisation (Assembled is valid only at the meshes it was built on):
    # 1e-6 asserted, 6e-9 measured (h = 1e-5 along a unit-normal direction per vertex)
    h = 1e-5
    value = jax.jit(lambda V: f(V, alpha, lin_at(V, alpha)))
    shifted = lambda s: tuple(v + s * d for v, d in zip(V0, D))  # noqa: E731
    fd = (value(shifted(h)) - value(shifted(-h))) / (2 * h)
    assert abs(float(t_asm - fd)) < 1e-6 * abs(float(fd))

    for fn in (lambda V, a, l: f(V, a, l), jax.grad(lambda V, a, l: f(V, a, l), argnums=(0, 1))):
        names = _all_primitive_names(jax.make_jaxpr(fn)(V0, alpha, lin).jaxpr)
        assert "lu" not in names
    assert "lu" in _all_primitive_names(jax.make_jaxpr(f)(V0, alpha).jaxpr)  # the check sees LUs
    # without w_0 (`collocation_velocity=False`, the coupled Newton's residual-only
    # evaluations) the linearisation still serves Assembled: the same loads to rounding
    # (both reuse the same LU, circulation and near-field velocity), and w_0 is NaN, not
    # a plausible wrong velocity
    lin_nw = jax.jit(lambda V, a: vlm.linearisation(method, meshes_fn(V), eqx.tree_at(
        lambda fl: fl.alpha, FLIGHT, a), REF, collocation_velocity=False))(V0, alpha)
    assert bool(jnp.all(jnp.isnan(lin_nw.collocation_velocity)))
    np.testing.assert_array_equal(lin_nw.lu, lin.lu)
    assert abs(float(f(V0, alpha, lin_nw) - f(V0, alpha, lin))) < 1e-14 * abs(float(f(V0, alpha)))


def _all_primitive_names(jaxpr) -> set:
    """Every primitive's name in a jaxpr and its sub-jaxprs (jit, custom rules, loops)."""
    names = set()
    for e in jaxpr.eqns:
        names.add(e.primitive.name)
        for v in e.params.values():
            for j in (v if isinstance(v, (tuple, list)) else (v,)):
                inner = getattr(j, "jaxpr", j)
                if hasattr(inner, "eqns"):
                    names |= _all_primitive_names(inner)
    return names


def test_native_gradient_matches_finite_differences():
    """d CL / d alpha and the derivative of the functional along a smooth twist-like
    mode (z displacement growing with x and span), against central differences
    (h = 1e-6 rad and 1e-5 m: truncation ~1e-9 relative)."""
    mesh = _perturbed(_swept(3, 12), 5)
    method = VortexLattice(kernels="native")
    V = mesh.vertices
    mode = jnp.stack([0 * V[..., 0], 0 * V[..., 0], 0.01 * V[..., 0] * V[..., 1]], -1)

    def f(s, alpha):
        m = eqx.tree_at(lambda m: m.vertices, mesh, V + s * mode)
        return method((m,), eqx.tree_at(lambda fl: fl.alpha, FLIGHT, alpha), REF).CL

    f = jax.jit(f)
    a0 = jnp.asarray(FLIGHT.alpha)
    ds, da = jax.jit(jax.grad(f, argnums=(0, 1)))(jnp.asarray(0.0), a0)
    fd_a = (f(0.0, a0 + 1e-6) - f(0.0, a0 - 1e-6)) / 2e-6
    fd_s = (f(1e-5, a0) - f(-1e-5, a0)) / 2e-5
    assert abs(float(da - fd_a)) < 1e-7 * abs(float(fd_a))
    assert abs(float(ds - fd_s)) < 1e-6 * abs(float(fd_s))


def test_native_solve_batches_over_flight_states():
    """vmap over angles of attack (the custom calls run case by case) equals the loop."""
    meshes = (_perturbed(_swept(3, 10), 6),)
    method = VortexLattice(kernels="native")
    alphas = jnp.deg2rad(jnp.array([1.0, 3.0, 6.0]))
    cl = lambda a: method(meshes, eqx.tree_at(lambda fl: fl.alpha, FLIGHT, a), REF).CL  # noqa: E731
    batched = jax.jit(jax.vmap(cl))(alphas)
    looped = jnp.stack([cl(a) for a in alphas])
    assert _rel(batched, looped) < 1e-13
    # and the gradient of the batch
    g = jax.jit(jax.vmap(jax.grad(cl)))(alphas)
    g_ref = jax.vmap(jax.grad(lambda a: VortexLattice(kernels="jax")(
        meshes, eqx.tree_at(lambda fl: fl.alpha, FLIGHT, a), REF).CL))(alphas)
    assert _rel(g, g_ref) < 1e-10
    # forward mode of the batch (the tangent primitive batched over its primals)
    t = jax.jit(jax.vmap(lambda a: jax.jvp(cl, (a,), (jnp.ones_like(a),))[1]))(alphas)
    assert _rel(t, g_ref) < 1e-10


@pytest.mark.parametrize("sym", [False, True])
def test_reverse_mode_kernel_is_the_transpose_of_the_forward_mode(sym):
    """Forward mode contracts the coefficient kernel's arrays with the tangents; reverse
    mode is a separate kernel (one accumulating pass, no coefficient arrays). For the
    wash and the velocity of one lattice w.r.t. every input (points, directions, nodes,
    wake direction, strengths), with and without the mirror image, each point skipping
    its own segment in the velocity: <u, J t> = <J^T u, t> for random t and u (1e-12:
    rounding), and jacrev (vmapped reverse kernel) = jacfwd (batched coefficients)."""
    mesh = _perturbed(_swept(2, 5), 3)
    fr = vlm._frame(VortexLattice(kernels="native"), (mesh,), FLIGHT)
    (E, idx, _, _), = vlm._surface_lattices(fr)
    g = fr.geoms[0]
    X, W, Xm = g.collocation.reshape(-1, 3), g.normals.reshape(-1, 3), g.midpoints.reshape(-1, 3)
    rng = np.random.default_rng(1)
    s, sl = jnp.asarray(rng.normal(size=len(idx[0]))), jnp.asarray(rng.normal(size=len(idx[2])))
    own = np.arange(Xm.shape[0])
    d = fr.wake_dir_stretched

    def wash(X, W, E, d, s, sl):
        return native.lattice_wash(X, W, E, d, s, sl, idx, 1e-8, sym)

    def velocity(X, E, d, s, sl):
        return native.lattice_velocity(X, E, d, s, sl, idx, own, 1e-8, sym)

    for f, args in ((wash, (X, W, E, d, s, sl)), (velocity, (Xm, E, d, s, sl))):
        t = tuple(jnp.asarray(rng.normal(size=a.shape)) for a in args)
        y, jt = jax.jvp(f, args, t)
        u = jnp.asarray(rng.normal(size=y.shape))
        jtu = jax.vjp(f, *args)[1](u)
        lhs = float(jnp.sum(u * jt))
        rhs = sum(float(jnp.sum(a * b)) for a, b in zip(jtu, t))
        assert abs(lhs - rhs) < 1e-12 * (abs(lhs) + float(jnp.linalg.norm(u) * jnp.linalg.norm(jt))), f.__name__
        flat = lambda v: f(v, *args[1:]).ravel()  # noqa: E731  (w.r.t. the points)
        Jr, Jf = jax.jacrev(flat)(args[0]), jax.jacfwd(flat)(args[0])
        assert _rel(Jr, Jf) < 1e-12, f.__name__


def test_kernels_do_not_depend_on_filament_order_or_direction():
    """The kernels read a point's node distances by runs of filaments with consecutive
    end nodes (a surface's rows of bound segments, its side edges, its wake legs). Any
    other order gives the same lattice: shuffled filaments (runs of one), and segments
    reversed with their strength negated (b -> a with -s is the same vortex), leave the
    wash, the velocity (each point skipping its own segment, wherever it now is) and
    their reverse-mode derivatives unchanged to rounding (1e-12); a node index outside
    the lattice is refused."""
    mesh = _perturbed(_swept(3, 6), 5)
    fr = vlm._frame(VortexLattice(kernels="native"), (mesh,), FLIGHT)
    (E, (ia, ib, il), _, _), = vlm._surface_lattices(fr)
    g = fr.geoms[0]
    X, W, Xm = g.collocation.reshape(-1, 3), g.normals.reshape(-1, 3), g.midpoints.reshape(-1, 3)
    rng = np.random.default_rng(7)
    s, sl = rng.normal(size=len(ia)), rng.normal(size=len(il))
    own = np.arange(Xm.shape[0])
    perm, perm_l = rng.permutation(len(ia)), rng.permutation(len(il))
    flip = rng.random(len(ia)) < 0.5
    ia2, ib2 = np.where(flip, ib, ia)[perm], np.where(flip, ia, ib)[perm]
    s2 = np.where(flip, -s, s)[perm]
    own2 = np.argsort(perm)[own]  # where each point's own segment went
    d, u = fr.wake_dir_stretched, jnp.asarray(rng.normal(size=(Xm.shape[0], 3)))

    def both(idx, s, sl, own):
        def wash(X, E):
            return native.lattice_wash(X, W, E, d, jnp.asarray(s), jnp.asarray(sl), idx, 1e-8, True)

        def velocity(X, E):
            return native.lattice_velocity(X, E, d, jnp.asarray(s), jnp.asarray(sl), idx, own, 1e-8, True)

        w, v = wash(X, E), velocity(Xm, E)
        return (w, jax.vjp(wash, X, E)[1](w), v, jax.vjp(velocity, Xm, E)[1](u))

    ref = both((ia, ib, il), s, sl, own)
    out = both((ia2, ib2, il[perm_l]), s2, sl[perm_l], own2)
    for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(out)):
        assert _rel(b, a) < 1e-12
    bad = ib.copy()
    bad[3] = E.shape[0]
    with pytest.raises(Exception, match="outside the lattice nodes"):
        jax.block_until_ready(native.lattice_wash(X, W, E, d, jnp.asarray(s), jnp.asarray(sl), (ia, bad, il), 1e-8, True))


def test_auto_uses_native_kernels_only_for_large_lattices():
    """Design meshes (64 panels) keep the JAX kernels, 1000 panels use the native ones,
    8 x 700 panels again the JAX ones (their coefficients would need 4.9 GB)."""
    small, large, huge = _swept(4, 16), _swept(4, 250), _swept(8, 700)
    fr = lambda m: vlm._frame(VortexLattice(), (m,), FLIGHT)  # noqa: E731
    assert not vlm._native_kernels(VortexLattice(), fr(small), 64)
    assert vlm._native_kernels(VortexLattice(), fr(large), 1000)
    assert not vlm._native_kernels(VortexLattice(), fr(huge), 5600)
    assert not vlm._native_kernels(VortexLattice(kernels="jax"), fr(large), 1000)
    assert vlm._native_kernels(VortexLattice(kernels="native"), fr(small), 64)


def test_native_kernels_refuse_second_derivatives_and_core_radius_tangents():
    meshes = (_swept(2, 6),)

    def cl(alpha, core=1e-6):
        return VortexLattice(kernels="native", core_radius=core)(
            meshes, eqx.tree_at(lambda fl: fl.alpha, FLIGHT, alpha), REF).CL

    a = jnp.asarray(0.05)
    with pytest.raises(NotImplementedError, match="second derivatives"):
        jax.hessian(cl)(a)
    with pytest.raises(NotImplementedError, match="core radius"):
        jax.grad(lambda c: cl(a, c))(jnp.asarray(1e-6))
    with pytest.raises(Exception, match="kernels"):
        VortexLattice(kernels="fortran")


def test_aeroelastic_gradient_with_native_kernels_equals_jax_and_finite_differences():
    """The coupled solve's implicit derivatives run through the full VLM residual when
    the lattice uses the native kernels (`equilibrium._native_vlm`). The trimmed tip
    deflection + 10 alpha of a small flexible wing (8 beam elements, 2 x 8 panels) and
    its gradient w.r.t. EI, GJ and the lift target: started at the JAX kernels'
    equilibrium, the native Newton stops there at once (it is an equilibrium of the
    native residual), and value, loads and gradient equal the JAX ones (1e-12, 1e-10,
    1e-10); started cold, it takes the JAX Newton's numerical path (the solver's
    defaults depend on the shapes only, not on the kernels), so the same number of
    iterations to the same equilibrium and gradient to round-off (1e-12, 1e-10); the
    gradient matches Richardson-extrapolated central differences (steps 2e-3 and 1e-3
    of each value) to 1e-5: the solve's value carries a noise of a few 1e-10 (the
    Newton converges linearly to its scaled-residual floor), which the differences
    divide by the step: their estimates for steps 1e-3, 2e-3 and 4e-3 spread by 3e-6
    on the GJ component."""
    from conftest import richardson_fd

    from jaxwing.coupling.equilibrium import AeroelasticModel, solve_aeroelastic
    from jaxwing.geometry.elastic_axis import elastic_axis, mesh_beam_map
    from jaxwing.geometry.mesh import surface_mesh
    from jaxwing.geometry.planform import LiftingSurface, Partition
    from jaxwing.structures.loads import Loads
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.stiffness import SectionStiffness

    surf = LiftingSurface("wing", [0, 0, 0], [Partition(10.0, 1.0, n_span=8, front_spar=0.3, rear_spar=0.5)],
                          n_chord=2)
    mesh, ax = surface_mesh(surf), elastic_axis(surf)
    flight = flight_state(50.0, 1.225, alpha=0.05, control_deflections=[0.0])
    reference = Reference(jnp.asarray(20.0), jnp.asarray(1.0), jnp.asarray(20.0), jnp.zeros(3))

    def tip(params, aero, q0=None, alpha0=None):
        EI, GJ, target = params
        n = ax.n_elements
        sec = SectionStiffness.euler_bernoulli(jnp.full(n, 1e9), jnp.full(n, GJ), jnp.full(n, EI),
                                               jnp.full(n, 50 * EI))
        model = AeroelasticModel(beam_model(ax.nodes, sec, ax.up, clamped=(0,)), (mesh,), (mesh_beam_map(ax),),
                                 reference)
        sol = solve_aeroelastic(model, aero, flight, Loads.zeros(model.structure), lift_target=target, q0=q0,
                                alpha0=alpha0)
        return sol.q[-1, 2] + 10.0 * sol.alpha, sol

    p0 = jnp.array([1e6, 2e5, 0.5 * 1.225 * 50.0**2 * 20.0 * 0.3])
    nat, ref = VortexLattice(kernels="native"), VortexLattice(kernels="jax")
    # one compiled program per kernel choice (test time): value, solution and gradient
    (v_ref, s_ref), g_ref = jax.jit(jax.value_and_grad(lambda p: tip(p, ref), has_aux=True))(p0)
    f_nat = jax.jit(jax.value_and_grad(lambda p, q0, a0: tip(p, nat, q0, a0), has_aux=True))
    (v_nat, s_nat), g_nat = f_nat(p0, s_ref.q, s_ref.alpha)
    assert int(s_nat.num_steps) == 0 and int(s_nat.result) == 0
    assert abs(float(v_nat - v_ref)) < 1e-12 * abs(float(v_ref))
    assert _rel(g_nat, g_ref) < 1e-10
    # the loads at the solution (the full VLM with the native kernels, the influence
    # re-assembled on the deformed mesh with the JAX ones)
    assert _rel(s_nat.loads.strip_forces[0], s_ref.loads.strip_forces[0]) < 1e-10
    assert _rel(s_nat.loads.CD_induced, s_ref.loads.CD_induced) < 1e-10

    cold = lambda p: f_nat(p, jnp.zeros_like(s_ref.q), flight.alpha)  # noqa: E731  (the default start)
    (v_cold, s_cold), g_cold = cold(p0)
    assert int(s_cold.result) == 0 and int(s_cold.num_steps) == int(s_ref.num_steps) > 0
    assert abs(float(v_cold - v_ref)) < 1e-12 * abs(float(v_ref))
    assert _rel(g_cold, g_ref) < 1e-10
    for i in range(3):
        e = jnp.eye(3)[i] * float(p0[i])
        fd = richardson_fd(lambda s: float(cold(p0 + s * e)[0][0]), 2e-3) / float(p0[i])  # noqa: B023
        assert abs(float(g_cold[i]) - fd) <= 1e-5 * abs(fd)


@pytest.mark.parametrize("half", [True, False])
def test_native_influence_values_equal_the_jax_assembly(half):
    """`vlm.influence_values` (what the coupled Newton freezes at each iterate) with the
    native kernels: the collocation and midpoint velocity matrices of a wing and a tail
    equal `VortexLattice.influence`'s JAX assembly to 1e-13 (the same direct formulas), and
    so does the normal-wash matrix summed in the kernel (`native.wash_matrix`)."""
    meshes = (_perturbed(_swept(3, 12, half=half), 7), _perturbed(_swept(2, 6, half=half, span=8.0, z=1.0,
                                                                           x0=12.0), 8))
    method = VortexLattice(kernels="native")
    ref = VortexLattice(kernels="jax").influence(meshes, FLIGHT)
    nat = jax.jit(lambda ms: vlm.influence_values(method, ms, FLIGHT))(meshes)
    assert _rel(nat.collocation_velocity, ref.collocation_velocity) < 1e-13
    assert _rel(nat.midpoint_velocity, ref.midpoint_velocity) < 1e-13
    # the normal-wash matrix (the LU's), horseshoes summed from their filaments in the
    # kernel (`native.wash_matrix`), equals n . V of the JAX assembly
    fr = vlm._frame(method, meshes, FLIGHT)
    coll, normals = vlm._cat(fr.geoms, "collocation"), vlm._cat(fr.geoms, "normals")
    A = jax.jit(lambda c, n: vlm._native_matrix(method, fr, c, n))(coll, normals)
    assert _rel(A, jnp.einsum("kij,ik->ij", ref.collocation_velocity, normals)) < 1e-13
    E, idx, (nc, ns), sym = vlm._surface_lattices(fr)[0]
    with pytest.raises(ValueError, match="not the lattice of"):
        native.wash_matrix(coll, normals, E, fr.wake_dir_stretched, idx, 1e-6, sym, (nc + 1, ns))


def test_large_lattice_coupled_solve_takes_the_same_path_on_either_kernels(monkeypatch):
    """Issue 31 item 9: the coupled Newton's numerical path on a large lattice (the VLM
    linearised at each iterate, structural sub-steps, Jacobian reuse near the solution,
    the refined adjoint) is chosen by the shapes (`vlm.large_lattice`), not by the
    kernels: the same trimmed solve with the native and with the JAX kernels takes the
    same iterations to the same equilibrium, alpha and divergence pressure to
    round-off (1e-12; 1e-9 for the divergence pressure, an eigenvalue of a Jacobian
    formed from kernel values that differ in the last digits). The size threshold is
    lowered so that a small wing (7 elements, 3 x 7 panels) counts as large: the path,
    not the lattice size, is what is compared (the real threshold is about 200 panels)."""
    from jaxwing.coupling import equilibrium as eq
    from jaxwing.geometry.elastic_axis import elastic_axis, mesh_beam_map
    from jaxwing.geometry.mesh import surface_mesh
    from jaxwing.geometry.planform import LiftingSurface, Partition
    from jaxwing.structures.loads import Loads
    from jaxwing.structures.model import beam_model
    from jaxwing.structures.stiffness import SectionStiffness

    surf = LiftingSurface("wing", [0, 0, 0], [Partition(10.0, 1.0, n_span=7, front_spar=0.3, rear_spar=0.5)],
                          n_chord=3)
    mesh, ax = surface_mesh(surf), elastic_axis(surf)
    n = ax.n_elements
    sec = SectionStiffness.euler_bernoulli(jnp.full(n, 1e9), jnp.full(n, 2e5), jnp.full(n, 1e6), jnp.full(n, 5e7))
    reference = Reference(jnp.asarray(20.0), jnp.asarray(1.0), jnp.asarray(20.0), jnp.zeros(3))
    model = eq.AeroelasticModel(beam_model(ax.nodes, sec, ax.up, clamped=(0,)), (mesh,), (mesh_beam_map(ax),),
                                reference)
    flight = flight_state(50.0, 1.225, alpha=0.05)
    monkeypatch.setattr(native, "AUTO_MIN_PAIRS", 1)
    assert vlm.large_lattice([mesh.shape], [mesh.symmetric])
    params = (model, VortexLattice(kernels="jax"))
    assert eq._large_vlm(params)
    sols = [eq.solve_aeroelastic(model, VortexLattice(kernels=k), flight, Loads.zeros(model.structure),
                                 lift_target=0.5 * 1.225 * 50.0**2 * 20.0 * 0.3) for k in ("native", "jax")]
    nat, ref = sols
    assert int(nat.result) == int(ref.result) == 0
    assert int(nat.num_steps) == int(ref.num_steps) > 0
    assert _rel(nat.q, ref.q) < 1e-12
    assert abs(float(nat.alpha - ref.alpha)) < 1e-12 * abs(float(ref.alpha))
    assert abs(float(nat.divergence_pressure / ref.divergence_pressure) - 1.0) < 1e-9
