"""Property-based robustness (issue 31), with hypothesis.

Valid random planforms (one or two partitions; span, chords, sweep, dihedral, twist
and Mach in physical ranges) through the VLM, the lifting line and a trimmed coupled
solve: nothing crashes or returns NaN; the half model with mirror images and the
full-span model of the same symmetric wing carry the same loads; positive incidence
everywhere gives positive lift, below thin-airfoil theory's 2 pi alpha; a flat
trapezoidal wing's lift slope is the DATCOM (Helmbold-Diederich) one; a very stiff
structure trims to the rigid lattice's alpha and loads.

Invalid random inputs through the definition-file reader (`parse_aircraft` on a
mutated document) and the public constructors (`WingboxGeometry`,
`WingboxThicknesses`, `Material`, `beam_model`, `flight_state` into a VLM solve), as
given and under jax.jit, jax.vmap and jax.grad: always a `JaxwingInputError` naming the
input (under an outer jit: XLA's error with jaxwing's message in it, `equinox_message`),
never a number.

Every example of a property has the same array shapes (6 spanwise, 2 chordwise panels;
6 beam elements), so each property compiles once. Profiles (JAXWING_HYPOTHESIS,
default "fast"): "fast", 15 examples per property, derandomised (the same examples in
every run: CI stays reproducible); "thorough", 200 random examples.
"""

import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxwing._checks import JaxwingInputError, equinox_message
from jaxwing.aerodynamics.interface import Reference, flight_state
from jaxwing.aerodynamics.lifting_line import LiftingLine
from jaxwing.aerodynamics.vlm import VortexLattice
from jaxwing.aircraft import parse_aircraft
from jaxwing.coupling.equilibrium import AeroelasticModel, solve_aeroelastic
from jaxwing.geometry import LiftingSurface, Partition, elastic_axis, mesh_beam_map, surface_mesh
from jaxwing.structures.loads import Loads, point_load
from jaxwing.structures.model import beam_model
from jaxwing.structures.material import Material
from jaxwing.structures.section import WingboxGeometry, WingboxThicknesses
from jaxwing.structures.solve import linear_solve
from jaxwing.structures.stiffness import SectionStiffness
from test_aircraft_files import base
from vlm_meshes import rectangle

_COMMON = dict(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("fast", max_examples=15, derandomize=True, **_COMMON)
settings.register_profile("thorough", max_examples=200, **_COMMON)
settings.load_profile(os.environ.get("JAXWING_HYPOTHESIS", "fast"))
#: the reader's properties cost no compilation: more examples for the same time
CHEAP = settings(max_examples=4 * settings.default.max_examples)

VLM = VortexLattice(kernels="jax")  # the same numerical path on every machine
LL = LiftingLine()
N_SPAN, N_CHORD = 6, 2
V, RHO = 50.0, 1.2
Q = 0.5 * RHO * V**2


# ------------------------------------------------------------------ valid planforms

@st.composite
def planforms(draw):
    """(surface, reference, alpha, mach, flat): a wing of one or two partitions (3 + 3
    or 6 spanwise panels), aspect ratio 3..20, its twist never below -alpha (every
    section at positive incidence); `flat`: one partition, no dihedral, no twist."""
    b = draw(st.floats(2.0, 30.0))  # semi-span, m
    aspect = draw(st.floats(3.0, 20.0))
    taper = draw(st.floats(0.2, 1.0))
    sweep = math.radians(draw(st.floats(-30.0, 45.0)))
    alpha = math.radians(draw(st.floats(0.5, 10.0)))
    mach = draw(st.floats(0.0, 0.6))
    two = draw(st.booleans())
    flat = not two and draw(st.booleans())
    dihedral = 0.0 if flat else math.radians(draw(st.floats(-10.0, 10.0)))
    tip_twist = 0.0 if flat else draw(st.floats(-1.0, 0.5)) * alpha
    cbar = 2.0 * b / aspect
    cr = 2.0 * cbar / (1.0 + taper)
    ct = taper * cr
    if two:
        f = draw(st.floats(0.2, 0.8))
        ck = cr + f * (ct - cr)
        parts = [Partition(f * b, cr, ck, sweep=sweep, dihedral=dihedral, tip_twist=f * tip_twist, n_span=3),
                 Partition((1 - f) * b, ck, ct, sweep=draw(st.floats(0.0, 1.0)) * sweep, dihedral=dihedral,
                           root_twist=f * tip_twist, tip_twist=tip_twist, n_span=3)]
    else:
        parts = [Partition(b, cr, ct, sweep=sweep, dihedral=dihedral, tip_twist=tip_twist, n_span=N_SPAN)]
    surface = LiftingSurface("wing", [0.0, 0.0, 0.0], parts, n_chord=N_CHORD)
    area = 2.0 * b * math.cos(dihedral) * cbar  # projected, both sides
    ref = Reference(jnp.asarray(area), jnp.asarray(cbar), jnp.asarray(2 * b * math.cos(dihedral)), jnp.zeros(3))
    return surface, ref, alpha, mach, flat


def _datcom_slope(surface, mach):
    """Lift-curve slope, 1/rad, of a flat trapezoidal wing: DATCOM's (Helmbold-Diederich)
    C_L,alpha = 2 pi A / (2 + sqrt(4 + A^2 beta^2 (1 + tan^2 L_c/2 / beta^2)))."""
    (p,) = surface.partitions
    b, cr, ct = float(p.span), float(p.root_chord), float(p.tip_chord)
    aspect, taper = 4.0 * b / (cr + ct), ct / cr
    tan_half = math.tan(float(p.sweep)) - (4.0 / aspect) * 0.25 * (1.0 - taper) / (1.0 + taper)
    beta = math.sqrt(1.0 - mach**2)
    return 2 * math.pi * aspect / (2 + math.sqrt(4 + aspect**2 * beta**2 * (1 + tan_half**2 / beta**2)))


def _mirrored(full, half):
    """The half model's strip forces (root to tip) against the full-span model's (left
    tip to right tip): the right half equal, the left half its mirror image."""
    right, left = full[N_SPAN:], full[:N_SPAN][::-1]
    scale = float(jnp.max(jnp.abs(half)))
    np.testing.assert_allclose(right, half, atol=1e-9 * scale)
    np.testing.assert_allclose(left, half * jnp.asarray([1.0, -1.0, 1.0]), atol=1e-9 * scale)


@given(planforms())
def test_random_planforms_vlm_and_lifting_line(case):
    surface, ref, alpha, mach, flat = case
    half, full = surface_mesh(surface), surface_mesh(surface, full_span=True)
    fl = flight_state(V, RHO, alpha=alpha, mach=mach)
    for method in (VLM, LL):
        h, f = method(half, fl, ref), method(full, fl, ref)
        for loads in (h, f):
            leaves = jax.tree.leaves(loads)
            assert all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)
        assert float(f.CL) == pytest.approx(float(h.CL), rel=1e-9)
        _mirrored(f.strip_forces[0], h.strip_forces[0])
        # positive incidence everywhere: positive lift, below the 2-D thin-airfoil lift
        # 2 pi / beta of the largest section incidence (a finite wing loses lift to its
        # trailing vortices)
        top = alpha + max(0.0, max(float(p.tip_twist) for p in surface.partitions))
        assert 0.0 < float(h.CL) < 2 * math.pi * top / math.sqrt(1 - mach**2)
    if flat:
        # linear in alpha on a flat wing (CL(0) = 0): the DATCOM slope, which this
        # lattice meets to 2 % over these planforms; its alpha is sin(alpha)
        slope = float(VLM(half, fl, ref).CL) / math.sin(alpha)
        assert slope == pytest.approx(_datcom_slope(surface, mach), rel=0.04)


def _coupled_model(surface, ref, stiffness_scale):
    """The wing on a beam along its elastic axis, stiff enough for a tip deflection of
    about 5 % of the semi-span under a CL 0.4 lift spread evenly (w b^4 / (8 EI)),
    times `stiffness_scale`; EA = EI / r^2 with a wingbox's radius of gyration r of
    about 5 % of the chord, GJ = EI / 2, in-plane EI 20 times the flapwise one."""
    ax = elastic_axis(surface)
    b = float(sum(p.span for p in surface.partitions))
    w = 0.4 * Q * float(ref.area) / (2 * b)  # N/m
    EI = w * b**3 / (8 * 0.05) * stiffness_scale
    ne = ax.n_elements
    f = lambda v: jnp.full(ne, v)  # noqa: E731
    sec = SectionStiffness.euler_bernoulli(f(EI / (0.05 * float(ref.chord)) ** 2), f(0.5 * EI), f(EI), f(20 * EI))
    S = beam_model(ax.nodes, sec, ax.up, clamped=(0,))
    return AeroelasticModel(S, (surface_mesh(surface),), (mesh_beam_map(ax),), ref)


@settings(max_examples=max(3, settings.default.max_examples // 3))
@given(planforms())
def test_random_planforms_trimmed_coupled_solve_and_its_rigid_limit(case):
    surface, ref, alpha, mach, flat = case
    fl = flight_state(V, RHO, alpha=alpha, mach=mach)
    target = 0.4 * Q * float(ref.area)  # N
    sols = {}
    for scale in (1.0, STIFF):
        model = _coupled_model(surface, ref, scale)
        sol = solve_aeroelastic(model, VLM, fl, Loads.zeros(model.structure), lift_target=target, throw=False)
        assert bool(sol.converged), (scale, int(sol.result), float(sol.residual))
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in (sol.q, sol.alpha, sol.loads.CL))
        # the trim row's error is within the scaled residual the solve reports
        assert abs(float(sol.loads.CL) / 0.4 - 1) <= 1.01 * float(sol.residual) + 1e-12
        sols[scale] = (model, sol)
    model, flex = sols[1.0]
    assert float(flex.loads.CL) == pytest.approx(0.4, rel=1e-6)
    b = float(sum(p.span for p in surface.partitions))
    # upward lift bends the tip up, by the order of the even-load estimate (5 % of b)
    assert 0.005 * b < float(flex.q[-1, 2]) < 0.15 * b
    # rigid limit: at the stiff wing's trimmed alpha the rigid lattice on the jig gives
    # the target lift and the stiff wing's strip loads; the elastic change is ~1/STIFF
    # of the flexible wing's (a quarter of the lift at most here): within 1e-4
    model, stiff = sols[STIFF]
    rigid = VLM(model.meshes, flight_state(V, RHO, alpha=float(stiff.alpha), mach=mach), ref)
    assert float(rigid.CL) == pytest.approx(0.4, rel=1e-4)
    np.testing.assert_allclose(stiff.loads.strip_forces[0], rigid.strip_forces[0],
                               atol=1e-4 * float(jnp.max(jnp.abs(rigid.strip_forces[0]))))


#: the stiffness factor of the rigid limit. Larger factors meet the coupled Newton's
#: round-off floor (`equilibrium._tolerance_floor`: 64 eps EA / l0 max|x|, with alpha in
#: x), which then accepts trim errors above its rtol (reported in `residual`).
STIFF = 1e4


# ------------------------------------------------- invalid definition-file documents

def _leaves(node, path=""):
    """(key path, value) of every leaf of a TOML document, paths as the reader names
    them (`surfaces[0].partitions[0].span_m`, `root_leading_edge_m[1]`)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, node


def _set(doc, path, value):
    keys = [k for part in path.replace("]", "").split(".") for k in part.split("[")]
    node = doc
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    node[int(last) if isinstance(node, list) else last] = value
    return doc


LEAVES = list(_leaves(base()))
#: values of the wrong type for any leaf (TOML has no null); NaN and inf are floats
WRONG_TYPE = [math.nan, math.inf, -math.inf, "7", [1.0], {"a": 1.0}]


@CHEAP
@given(st.sampled_from(LEAVES), st.sampled_from(WRONG_TYPE), st.booleans())
def test_a_wrong_value_in_a_definition_is_refused_naming_its_key(leaf, bad, as_bool):
    path, good = leaf
    if as_bool and not isinstance(good, bool):
        bad = True  # a boolean where a number or a string belongs
    if isinstance(good, str) and isinstance(bad, str):
        bad = 7.0
    with pytest.raises(JaxwingInputError) as e:
        parse_aircraft(_set(base(), path, bad), "test.toml")
    msg = str(e.value)
    # the key itself, or the list it is an entry of (e.g. critical_cases.include)
    owner = path.rsplit("[", 1)[0] if path.endswith("]") else path
    assert msg.startswith(f"test.toml: {owner}"), msg


@CHEAP
@given(st.sampled_from([(p, v) for p, v in LEAVES if isinstance(v, float) and not isinstance(v, bool)]),
       st.sampled_from([-1.0, 0.0, 1e-6, 1e3, 1e30, -1e30]), st.booleans())
def test_an_out_of_range_number_in_a_definition_is_refused_or_stays_consistent(leaf, factor, absolute):
    """Scaled or replaced numbers: either refused with a key path and a reason, or a
    definition whose numbers are all finite and whose masses still nest."""
    path, good = leaf
    value = factor if absolute else good * factor
    try:
        ac = parse_aircraft(_set(base(), path, value), "test.toml")
    except JaxwingInputError as e:
        assert str(e).startswith("test.toml: ") and str(e).count(": ") >= 2, str(e)
        return
    m = ac.masses
    assert m.oew_kg is None or m.oew_kg < m.mzfw_kg
    assert m.mzfw_kg <= m.mtow_kg and m.mlw_kg <= m.mtow_kg
    assert all(math.isfinite(x) for x in _numbers(ac))
    assert 1.0 <= m.mtow_kg / ac.aero_reference.area_m2 <= 1500.0


def _numbers(obj):
    """Every float in a parsed definition (its frozen dataclasses, tuples and dicts)."""
    import dataclasses

    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _numbers(getattr(obj, f.name))
    elif isinstance(obj, (tuple, list)):
        for v in obj:
            yield from _numbers(v)
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, float):
        yield obj


# ---------------------------------------------- invalid inputs to public constructors

def _good_box():
    return np.array([2.0, 0.12, 0.15, 0.6, 1.0])  # chord, t/c, front, rear spar, k_h


def _box(x):
    g = WingboxGeometry(x[0], x[1], x[2], x[3], x[4])
    return jnp.sum(g.width * g.height)


BAD_BOX = [(0, [0.0, -1.0, math.nan, math.inf]), (1, [0.0, 1.0, -0.1, math.nan]), (2, [-0.1, 0.7, math.nan]),
           (3, [1.2, 0.1, math.nan]), (4, [0.0, 1.5, math.nan])]


def _walls(x):
    t = WingboxThicknesses(x[0], x[1], x[2], x[3])
    return t.upper_skin + t.lower_skin + t.front_spar + t.rear_spar


N_BEAM = 4
BEAM_NODES = np.stack([np.linspace(0.0, 10.0, N_BEAM + 1), np.zeros(N_BEAM + 1), np.zeros(N_BEAM + 1)], 1)


def _beam(x):
    """Tip deflection of a cantilever of stiffnesses x = (EA, GJ, EI_flap, EI_chord)."""
    f = lambda v: jnp.full(N_BEAM, 1.0) * v  # noqa: E731
    model = beam_model(BEAM_NODES, SectionStiffness.euler_bernoulli(f(x[0]), f(x[1]), f(x[2]), f(x[3])))
    return linear_solve(model, point_load(model, N_BEAM, force=(0.0, 0.0, 1e3))).displacements[N_BEAM, 2]


MESH = rectangle(8.0, 1.0, 2, 4, half=False, flap=(0.5, 0.5, 1.0))  # an aileron: the deflection counts
REF = Reference(jnp.asarray(8.0), jnp.asarray(1.0), jnp.asarray(8.0), jnp.zeros(3))


def _flight(x):
    """CL of the VLM in the flight state x = (airspeed, density, alpha, beta, mach, deflection)."""
    fl = flight_state(x[0], x[1], alpha=x[2], beta=x[3], mach=x[4], control_deflections=[x[5]])
    return VLM(MESH, fl, REF).CL


@pytest.mark.parametrize("method", ["vlm", "lifting line"])
@pytest.mark.parametrize("what, message", [
    ("deflection", "flight.control_deflections: must be finite (NaN or inf found)"),
    ("chord", "reference.chord: must be finite (NaN or inf found)"),
    ("span", "reference.span: must be finite (NaN or inf found)")])
def test_a_nan_input_the_result_does_not_use_is_refused_under_jit(method, what, message):
    """Under jax.jit XLA drops an input the result does not use, and a check tied to it
    alone: the deflection of a control no panel carries, the reference chord and span
    of CL. Their checks are tied to alpha too, which every result uses."""
    mesh = rectangle(8.0, 1.0, 1, 4, half=False)  # no control panels
    aero = VLM if method == "vlm" else LL

    def cl(x):
        d = x if what == "deflection" else 0.0
        ref = Reference(REF.area, x if what == "chord" else REF.chord, x if what == "span" else REF.span, REF.point)
        return aero(mesh, flight_state(50.0, 1.2, alpha=0.05, control_deflections=[d]), ref).CL

    f = jax.jit(cl)
    assert math.isfinite(float(f(0.0 if what == "deflection" else 1.0)))
    with pytest.raises(Exception) as e:
        jax.block_until_ready(f(math.nan))
    assert equinox_message(e.value) == message


BAD_FLIGHT = [(0, [0.0, -50.0, math.nan, math.inf]), (1, [0.0, -1.2, math.nan]), (2, [math.nan, math.inf]),
              (3, [math.nan]), (4, [-0.3, 1.0, 1.5, math.nan]), (5, [math.nan, -math.inf])]

def _material(x):
    m = Material(x[0], x[1], x[2], x[3], x[4], x[5])
    return m.E + m.G + m.rho + m.sigma_yield + m.safety_factor + m.shear_yield_ratio


TARGETS = {
    "WingboxGeometry": (_box, _good_box(), BAD_BOX),
    "Material": (_material, np.array([7e10, 2.7e10, 2800.0, 3.5e8, 1.5, 0.6]),
                 [(i, [0.0, -1.0, math.nan]) for i in range(6)] + [(5, [1.5])]),
    "WingboxThicknesses": (_walls, np.array([4e-3, 4e-3, 3e-3, 3e-3]),
                           [(i, [0.0, -1e-3, math.nan, math.inf]) for i in range(4)]),
    "beam_model": (_beam, np.array([1e9, 2e5, 2e5, 4e5]), [(i, [0.0, -2e5, math.nan, math.inf]) for i in range(4)]),
    "flight_state into a VLM solve": (_flight, np.array([50.0, 1.2, 0.05, 0.0, 0.3, 0.0]), BAD_FLIGHT),
}
#: the words every message of a target leads with (the input it names)
NAMES = {"WingboxGeometry": ("WingboxGeometry",), "WingboxThicknesses": ("WingboxThicknesses",), "Material": ("Material",),
         "beam_model": ("section.",), "flight_state into a VLM solve": ("flight.", "flight ")}
_COMPILED = {}


def _transform(kind, target):
    f = TARGETS[target][0]
    key = (kind, target)
    if key not in _COMPILED:
        if kind == "jit":
            _COMPILED[key] = jax.jit(f)
        elif kind == "grad":
            _COMPILED[key] = jax.grad(f)
        elif kind == "vmap":
            good = TARGETS[target][1]
            _COMPILED[key] = lambda x: jax.vmap(f)(jnp.stack([jnp.asarray(good), jnp.asarray(x)]))
        else:
            _COMPILED[key] = f
    return _COMPILED[key]


@pytest.mark.parametrize("kind", ["as given", "jit", "vmap", "grad"])
@pytest.mark.parametrize("target", list(TARGETS))
def test_invalid_inputs_to_public_constructors_never_give_a_number(target, kind):
    f, good, bad = TARGETS[target]
    g = _transform(kind, target)
    assert bool(jnp.all(jnp.isfinite(jax.block_until_ready(g(jnp.asarray(good))))))  # the good input works

    @settings(max_examples=max(4, settings.default.max_examples // 2))
    @given(st.sampled_from([(i, v) for i, vs in bad for v in vs]))
    def check(entry):
        i, value = entry
        x = np.array(good, dtype=float)
        x[i] = value
        try:
            out = jax.block_until_ready(g(jnp.asarray(x)))
        except JaxwingInputError as e:
            msg = str(e)
        except Exception as e:  # under the user's jit: XLA's error, jaxwing's message inside
            assert kind == "jit", f"{kind}: {type(e).__name__} does not lead with jaxwing's message: {str(e)[:200]}"
            msg = equinox_message(e)
            assert msg is not None, f"{type(e).__name__}: {e}"
        else:
            pytest.fail(f"{target} {kind} input {i} = {value}: returned {out}")
        assert msg.startswith(NAMES[target]), msg

    check()
