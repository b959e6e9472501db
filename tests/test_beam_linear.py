"""Linear statics: the seed's Tables 1 and 2 against the analytic answers, coupled
beams and a statically indeterminate frame against hand solutions, section forces,
implicit gradients against finite differences, and the errors bad input raises."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import central_fd, rel_err
from jaxwing._checks import JaxwingInputError
from jaxwing.structures.loads import Loads, PointMasses, distributed_load, gravity_loads, point_load
from jaxwing.structures.model import Beam, Joint, beam_model, coupled_beams, structural_mass
from jaxwing.structures.solve import element_forces, linear_solve
from jaxwing.structures.stiffness import SectionStiffness
from jaxwing.structures.validation import beam_validation, validation_case


def _sec(n, EA=1e9, GJ=5e5, EI=1e6, EIc=None, m=0.0):
    return SectionStiffness.euler_bernoulli(
        np.full(n, EA), np.full(n, GJ), np.full(n, EI), np.full(n, EI if EIc is None else EIc), np.full(n, m)
    )


def test_seed_tables_1_and_2_linear_match_analytic():
    """Cubic beam elements are nodally exact for point loads: 0.1 % is generous."""
    res = beam_validation(n_elements=(8, 16), nonlinear=False)
    assert res["analytic"]["case1"] == pytest.approx(100.0)
    assert res["analytic"]["case2"] == pytest.approx(1.5625)
    for n in (8, 16):
        assert res["case1"][n]["linear"] == pytest.approx(100.0, rel=1e-3)
        assert res["case2"][n]["linear"] == pytest.approx(1.5625, rel=1e-3)


def test_section_forces_of_cantilever_tip_load():
    model, loads, tip = validation_case(1, 8)
    sol = linear_solve(model, loads)
    f = element_forces(model, sol.value, nonlinear=False)
    F, L = 6000.0, 100.0
    x = np.linspace(0, L, 9)
    np.testing.assert_allclose(f.V3, F, rtol=1e-9)  # shear on the +e1 face equals the tip load
    # bending moment about e2 (y): M2(x) = -F (L - x) (right-handed, +e1 face)
    np.testing.assert_allclose(f.M2[:, 0], -F * (L - x[:-1]), rtol=1e-9)
    np.testing.assert_allclose(f.M2[:, 1], -F * (L - x[1:]), atol=1e-6 * F * L)
    np.testing.assert_allclose(f.N, 0.0, atol=1e-6 * F)
    np.testing.assert_allclose(f.T, 0.0, atol=1e-6 * F * L)


def test_distributed_load_and_gravity_on_cantilever():
    """Uniform load w: tip deflection w L^4 / (8 EI) (consistent loads are nodally exact);
    gravity of mass_per_length m and a point mass M with offset d at the tip."""
    n, L, EI = 8, 10.0, 2e6
    x = np.linspace(0, L, n + 1)
    model = beam_model(np.stack([x, 0 * x, 0 * x], 1), _sec(n, EI=EI, m=30.0))
    w = -500.0
    sol = linear_solve(model, distributed_load(model, (0.0, 0.0, w)))
    assert sol.displacements[-1, 2] == pytest.approx(w * L**4 / (8 * EI), rel=1e-10)
    pm = PointMasses(node=[n], mass=[200.0], offset=[[0.5, 0.0, 0.0]])
    g, nz = 9.80665, 2.5
    sol = linear_solve(model, gravity_loads(model, nz, pm))
    q = -30.0 * g * nz
    P = -200.0 * g * nz
    Mtip = -P * 0.5  # moment about y of the offset weight: d x F = (0.5 x) x (P z) = -0.5 P y
    ref = q * L**4 / (8 * EI) + P * L**3 / (3 * EI) - Mtip * L**2 / (2 * EI)
    assert sol.displacements[-1, 2] == pytest.approx(ref, rel=1e-10)
    assert float(structural_mass(model)) == pytest.approx(300.0, rel=1e-14)


def test_coupled_beams_at_right_angle_hand_solution():
    """L-frame: beam 1 along x (length a, clamped), beam 2 along y (length b) welded at
    the corner, tip load P along z: w = P a^3/(3EI) + P b^3/(3EI) + P b^2 a/(GJ)."""
    a, b, EI, GJ, P = 3.0, 2.0, 1e6, 4e5, 1e3
    n = 4
    xa = np.linspace(0, a, n + 1)
    yb = np.linspace(0, b, n + 1)
    beam1 = Beam(np.stack([xa, 0 * xa, 0 * xa], 1), _sec(n, EI=EI, GJ=GJ))
    beam2 = Beam(np.stack([a + 0 * yb, yb, 0 * yb], 1), _sec(n, EI=EI, GJ=GJ))
    model = coupled_beams([beam1, beam2], [Joint(0, -1, 1, 0)], clamped=[(0, 0)])
    assert not model.chain
    tip = model.node_index(1, -1)
    sol = linear_solve(model, point_load(model, tip, force=(0, 0, P)))
    ref = P * a**3 / (3 * EI) + P * b**3 / (3 * EI) + P * b**2 * a / GJ
    assert float(sol.displacements[tip, 2]) == pytest.approx(ref, rel=1e-9)
    # the joint moves as one node
    j1, j2 = model.node_index(0, -1), model.node_index(1, 0)
    np.testing.assert_allclose(sol.value[j1], sol.value[j2], atol=1e-15)


def _portal(EIc, EIb, h, span, n=4, ea=1e6):
    z = np.linspace(0, h, n + 1)
    x = np.linspace(0, span, n + 1)
    up = (0.0, 1.0, 0.0)  # frame in the x-z plane: in-plane bending about e3 = y
    left = Beam(np.stack([0 * z, 0 * z, z], 1), _sec(n, EA=ea * EIc / h**2, EI=EIc), up)
    top = Beam(np.stack([x, 0 * x, h + 0 * x], 1), _sec(n, EA=ea * EIb / span**2, EI=EIb), up)
    right = Beam(np.stack([span + 0 * z, 0 * z, h - z], 1), _sec(n, EA=ea * EIc / h**2, EI=EIc), up)
    joints = [Joint(0, -1, 1, 0), Joint(1, -1, 2, 0)]
    return coupled_beams([left, top, right], joints, clamped=[(0, 0), (2, -1)])


def test_portal_frame_sway_statically_indeterminate():
    """Fixed-base portal frame, horizontal load H at the top: by slope-deflection
    (axially rigid members), sway = H h^3 (2 + 3k) / (12 EI_c (1 + 6k)), k = (EI_b/b)/(EI_c/h).
    Members get EA = 1e6 EI/l^2, so axial strain changes the sway by ~1e-6."""
    EIc, EIb, h, span, H = 2e6, 5e6, 4.0, 6.0, 1e4
    model = _portal(EIc, EIb, h, span)
    k = (EIb / span) / (EIc / h)
    ref = H * h**3 * (2 + 3 * k) / (12 * EIc * (1 + 6 * k))
    corner = model.node_index(0, -1)
    sol = linear_solve(model, point_load(model, corner, force=(H, 0, 0)))
    assert float(sol.displacements[corner, 0]) == pytest.approx(ref, rel=1e-5)
    far = model.node_index(2, 0)
    assert float(sol.displacements[far, 0]) == pytest.approx(ref, rel=1e-5)


def test_linear_gradients_match_finite_differences():
    """d(tip deflection)/d(EI per element, EA, tip load, node coordinates) and
    d(mass)/d(mass_per_length, node coordinates): chain (block-tridiagonal) path."""
    model, loads, tip = validation_case(1, 8)
    EI0 = model.section.EI_flap

    def tip_w(EI, F=6000.0, nodes=model.nodes):
        m = eqx.tree_at(lambda m: (m.section.EI_flap, m.nodes), model, (EI, nodes))
        return linear_solve(m, point_load(m, tip, force=(0.0, F * 0.6, F))).displacements[tip, 2]

    vg = jax.jit(jax.value_and_grad(tip_w, argnums=(0, 1, 2)))
    f = lambda *a: vg(*a)[0]  # one compiled function for values and gradients
    F0 = jnp.asarray(6000.0)
    _, (g, gF, gX) = vg(EI0, F0, model.nodes)
    assert rel_err(g, central_fd(lambda x: f(x, F0, model.nodes), EI0, 1e-5 * EI0)) < 1e-6
    assert gF == pytest.approx(100.0 / 6000.0, rel=1e-10)  # linear in F
    fd = central_fd(lambda X: f(EI0, F0, X), model.nodes, 1e-3)  # 1e-5 L: round-off vs truncation
    assert rel_err(gX, fd) < 1e-6

    def mass(mpl, nodes):
        m = eqx.tree_at(lambda m: (m.section.mass_per_length, m.nodes), model, (mpl, nodes))
        return structural_mass(m)

    mpl = jnp.linspace(1.0, 2.0, 8)
    gm = jax.grad(mass, argnums=(0, 1))(mpl, model.nodes + 0.1 * jnp.arange(9.0)[:, None] * jnp.array([0, 1.0, 0]))
    X1 = model.nodes + 0.1 * jnp.arange(9.0)[:, None] * jnp.array([0, 1.0, 0])
    assert rel_err(gm[0], central_fd(lambda p: mass(p, X1), mpl, 1e-6)) < 1e-6
    assert rel_err(gm[1], central_fd(lambda X: mass(mpl, X), X1, 1e-6)) < 1e-6


def test_linear_gradient_dense_path_matches_finite_differences():
    """Portal sway w.r.t. every element's EI (dense path, coupled beams). Moderate EA:
    the axially near-rigid frame above is too ill-conditioned for 1e-6 differences."""
    model = _portal(2e6, 5e6, 4.0, 6.0, ea=1e2)
    corner = model.node_index(0, -1)
    loads = point_load(model, corner, force=(1e4, 0, 0))
    EI0 = model.section.EI_chord

    def sway(EI):
        m = eqx.tree_at(lambda m: m.section.EI_chord, model, EI)
        return linear_solve(m, loads).displacements[corner, 0]

    assert rel_err(jax.grad(sway)(EI0), central_fd(sway, EI0, 1e-5 * EI0)) < 1e-6


# ---------------------------------------------------------------- bad input


def _line(n=4):
    x = np.linspace(0, 1, n + 1)
    return np.stack([x, 0 * x, 0 * x], 1)


def test_error_non_positive_stiffness_and_length():
    with pytest.raises(JaxwingInputError, match="section.EI_flap"):
        beam_model(_line(), _sec(4, EI=-1.0))
    with pytest.raises(JaxwingInputError, match="section.EA"):
        beam_model(_line(), _sec(4, EA=0.0))
    nodes = _line()
    nodes[2] = nodes[1]
    with pytest.raises(JaxwingInputError, match="zero length"):
        beam_model(nodes, _sec(4))
    with pytest.raises(JaxwingInputError, match="up"):
        beam_model(_line(), _sec(4), up=(1.0, 0.0, 0.0))


def test_error_mechanism_and_disconnected_beams():
    with pytest.raises(JaxwingInputError, match="mechanism"):
        beam_model(_line(), _sec(4), clamped=())
    with pytest.raises(JaxwingInputError, match="mechanism"):
        beam_model(_line(), _sec(4), clamped=(), pinned=(0,))  # free to spin about node 0
    b1 = Beam(_line(), _sec(4))
    b2 = Beam(_line() + np.array([0, 1.0, 0]), _sec(4))
    with pytest.raises(JaxwingInputError, match="disconnected"):
        coupled_beams([b1, b2], [], clamped=[(0, 0), (1, 0)])
    with pytest.raises(JaxwingInputError, match="coincide"):
        coupled_beams([b1, b2], [Joint(0, -1, 1, 0)], clamped=[(0, 0)])
    # a hinge (translations only) on the free end of beam 2: rotation mechanism about
    # the hinge, only visible in the assembled stiffness: the solve reports it
    b2 = Beam(np.stack([np.ones(5), np.linspace(0, 1, 5), np.zeros(5)], 1), _sec(4))
    model = coupled_beams([b1, b2], [Joint(0, -1, 1, 0, "hinge")], clamped=[(0, 0)])
    loads = point_load(model, model.node_index(1, -1), force=(0, 0, 1.0))
    with pytest.raises(Exception, match="singular"):
        linear_solve(model, loads).value.block_until_ready()
    assert int(linear_solve(model, loads, throw=False).result) == 3


def test_a_node_index_beyond_the_model_is_refused():
    """JAX drops a load scattered beyond the nodes and clamps a gather there: a point load
    or point mass at node 99 of a 5-node beam gave a zero (or another node's) response
    (issue 31, silent nonsense). Negative indices count from the end, as numpy's."""
    from jaxwing.loads.cases import roll_acceleration_loads, roll_inertia_kg_m2

    model = beam_model(_line(), _sec(4))
    for node in (5, 99, -6):
        with pytest.raises(JaxwingInputError, match=rf"^node: node index {node} outside the model's 5 nodes \(0 .. 4\)"):
            point_load(model, node, force=(0, 0, 1.0))
    with pytest.raises(JaxwingInputError, match="^node: must be an integer node index"):
        point_load(model, 2.5, force=(0, 0, 1.0))
    assert float(point_load(model, -1, force=(0, 0, 1.0)).nodal[4, 2]) == 1.0
    pm = PointMasses([1, 99], [10.0, 10.0])
    mpl = jnp.zeros(4)
    for f in (lambda: gravity_loads(model, 1.0, pm), lambda: roll_inertia_kg_m2(model, mpl, pm),
              lambda: roll_acceleration_loads(model, mpl, pm, 1.0)):
        with pytest.raises(JaxwingInputError, match=r"^point_masses.node: node index \[99\] outside the model's 5"):
            f()
    with pytest.raises(JaxwingInputError, match="^point_masses.node: must be integer node indices"):
        PointMasses([1.5], [10.0])


def test_error_nan_loads():
    model = beam_model(_line(), _sec(4))
    with pytest.raises(JaxwingInputError, match="finite"):
        point_load(model, 4, force=(0, 0, np.nan))
    bad = eqx.tree_at(lambda l: l.nodal, Loads.zeros(model), jnp.full((5, 6), jnp.nan))
    with pytest.raises(JaxwingInputError, match="loads.nodal"):
        linear_solve(model, bad)
