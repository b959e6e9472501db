"""Input checks under JAX transformations (issue 31): bad stiffness and loads raise an
error naming the input, not a number, under jax.jit, jax.vmap and jax.grad; the
message leads with jaxwing's text where a public function can catch it; degenerate
elements are refused when the model is built."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwing._checks import JaxwingInputError, equinox_message
from jaxwing.aerodynamics.interface import FlightState, Reference
from jaxwing.aerodynamics.vlm import VortexLattice
from jaxwing.structures.loads import Loads, point_load
from jaxwing.structures.model import beam_model
from jaxwing.structures.solve import linear_solve, nonlinear_solve
from jaxwing.structures.stiffness import SectionStiffness
from vlm_meshes import rectangle

N, L, EI = 4, 10.0, 2e5
NODES = np.stack([np.linspace(0, L, N + 1), np.zeros(N + 1), np.zeros(N + 1)], 1)


def _section(GJ=2e5, EI_flap=EI):
    return SectionStiffness.euler_bernoulli(jnp.full(N, 1e9), jnp.full(N, GJ), jnp.full(N, EI_flap), jnp.full(N, 2 * EI))


def _tip(GJ, F=1e3, solve=linear_solve):
    """Tip deflection (m) of a cantilever whose torsional stiffness is the argument:
    a negative GJ does not touch the bending solve, so only the check can catch it."""
    model = beam_model(NODES, _section(GJ))
    return solve(model, point_load(model, N, force=(0.0, 0.0, F))).displacements[N, 2]


def _transformed(kind, f):
    if kind == "jit":
        return jax.jit(f)
    if kind == "vmap":
        return lambda x: jax.vmap(f)(jnp.stack([jnp.asarray(x) * 0 + 2e5, jnp.asarray(x)]))
    return jax.grad(f)


@pytest.mark.parametrize("kind", ["jit", "vmap", "grad"])
@pytest.mark.parametrize("GJ, message", [(-2e5, "section.GJ: must be positive"),
                                         (np.nan, "section.GJ: must be finite (NaN or inf found)")])
def test_bad_stiffness_raises_under_transformations(kind, GJ, message):
    assert np.isfinite(float(_transformed("jit", _tip)(2e5)))  # the good input solves
    if kind == "jit":
        # inside the user's own jit the check runs in the compiled program, outside
        # every jaxwing frame: XLA's error, whose text holds jaxwing's message
        with pytest.raises(Exception) as info:
            jax.block_until_ready(_transformed(kind, _tip)(GJ))
        assert equinox_message(info.value) == message
    else:
        # under grad and vmap the check runs inside `beam_model`, which raises
        # jaxwing's message alone
        with pytest.raises(JaxwingInputError) as info:
            jax.block_until_ready(_transformed(kind, _tip)(GJ))
        assert str(info.value) == message


def test_negative_torsion_stiffness_under_jit_is_no_longer_a_tip_deflection():
    """The issue's probe: the nonlinear solve of a cantilever with GJ = -2e5 under
    jax.jit returned a tip deflection and no error."""
    f = jax.jit(lambda GJ: _tip(GJ, solve=nonlinear_solve))
    assert float(f(2e5)) > 0
    with pytest.raises(Exception) as info:
        jax.block_until_ready(f(-2e5))
    assert equinox_message(info.value) == "section.GJ: must be positive"


@pytest.mark.parametrize("kind", ["jit", "vmap", "grad"])
def test_bad_loads_raise_under_transformations(kind):
    """A NaN force given to `point_load`, and NaN in loads built directly (checked by
    the solve), raise naming the input."""
    model = beam_model(NODES, _section())

    def from_point_load(F):
        return linear_solve(model, point_load(model, N, force=(0.0, 0.0, F))).displacements[N, 2]

    def from_loads(F):
        nodal = jnp.zeros((N + 1, 6)).at[N, 2].set(F)
        loads = Loads(nodal, jnp.zeros((N + 1, 6)), jnp.zeros((N, 3)))
        return linear_solve(model, loads).displacements[N, 2]

    for f, message in ((from_point_load, "force/moment: must be finite (NaN or inf found)"),
                       (from_loads, "loads.nodal: must be finite (NaN or inf found)")):
        g = _transformed(kind, f)
        with pytest.raises(Exception) as info:
            jax.block_until_ready(g(jnp.nan))
        assert equinox_message(info.value) == message if kind == "jit" else str(info.value) == message
        if kind != "jit":
            assert isinstance(info.value, JaxwingInputError)


def test_section_replaced_in_a_built_model_is_checked_by_the_solve():
    """A traced section put into a model after `beam_model` (eqx.tree_at) is checked
    where the solve starts."""
    model = beam_model(NODES, _section())

    def tip(EI_flap):
        m = eqx.tree_at(lambda m: m.section.EI_flap, model, jnp.full(N, EI_flap))
        return linear_solve(m, point_load(model, N, force=(0.0, 0.0, 1e3))).displacements[N, 2]

    assert float(jax.grad(tip)(EI)) < 0
    with pytest.raises(JaxwingInputError) as info:
        jax.grad(tip)(-EI)
    assert str(info.value) == "section.EI_flap: must be positive"  # (JAX adds a note, not in str)


def test_degenerate_element_is_refused_when_the_model_is_built():
    """A 1e-9 m element used to reach the solve and be reported as a mechanism or a
    buckled structure; it is now refused with its index and length."""
    nodes = NODES.copy()
    nodes[3:, 0] = nodes[3:, 0] - nodes[3, 0] + nodes[2, 0] + 1e-9  # element 2: 1e-9 m
    with pytest.raises(JaxwingInputError, match=r"^nodes: element 2 \(1e-09 m\) is degenerate: of zero length "
                                                r"or shorter than 1e-06 x the longest element \(2.5 m\)"):
        beam_model(nodes, _section())
    nodes[1] = nodes[0]  # and a zero-length one
    with pytest.raises(JaxwingInputError, match=r"^nodes: element 0 \(0 m\), 2 \(1e-09 m\) are degenerate"):
        beam_model(nodes, _section())


def test_negative_mach_raises_under_grad():
    """`flight.mach` < 0 was checked on concrete input only (the traced range check was
    discarded): under grad the VLM now refuses it with jaxwing's message."""
    mesh = rectangle(8.0, 1.0, 1, 4)
    ref = Reference(jnp.asarray(8.0), jnp.asarray(1.0), jnp.asarray(8.0), jnp.zeros(3))

    def cl(mach):
        fl = FlightState(jnp.asarray(50.0), jnp.asarray(1.2), jnp.asarray(0.05), jnp.asarray(0.0), mach,
                         jnp.zeros(3), jnp.zeros(1))
        return VortexLattice(kernels="jax")(mesh, fl, ref).CL

    assert float(jax.grad(cl)(0.3)) > 0
    with pytest.raises(JaxwingInputError) as info:
        jax.grad(cl)(-0.3)
    assert str(info.value) == "flight.mach: must lie in [0.0, inf]"


@pytest.mark.parametrize("build", ["surface_mesh", "elastic_axis", "material_area"])
def test_under_grad_geometry_and_sections_lead_with_jaxwings_message(build):
    """Checks inside jaxwing's own compiled geometry programs (a planform's span) and
    in the section functions (walls thicker than the box) under the user's grad: the
    error is jaxwing's message alone, not equinox's text before it (issue 31 item 10)."""
    from jaxwing.geometry import LiftingSurface, Partition, elastic_axis, surface_mesh
    from jaxwing.structures.section import WingboxGeometry, WingboxThicknesses, material_area

    def f(x):
        if build == "material_area":
            return material_area(WingboxGeometry(2.0, 0.12), WingboxThicknesses(x, x, 1e-3, 1e-3))
        s = LiftingSurface("w", [0, 0, 0], [Partition(x, 1.0, n_span=4)], n_chord=1)
        return surface_mesh(s).vertices.sum() if build == "surface_mesh" else elastic_axis(s).nodes.sum()

    good, bad = (2e-3, 0.2) if build == "material_area" else (3.0, -3.0)
    assert np.isfinite(float(jax.grad(f)(good)))
    with pytest.raises(JaxwingInputError) as info:
        jax.grad(f)(bad)
    assert str(info.value).startswith("wingbox cavity height" if build == "material_area" else "surface 'w': ")
