"""Vortex lattice method: exact properties (symmetry, Prandtl-Glauert-Goethert,
zero lift), gradients against central finite differences, and input errors."""

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import rel_err
from jaxwing._checks import JaxwingInputError
from jaxwing.aerodynamics.interface import SurfaceMesh, flight_state
from jaxwing.aerodynamics.vlm import VortexLattice, aero_derivatives

from vlm_meshes import rectangle, reference, wing

REF = reference(10.0, 1.0, 10.0, point=(0.25, 0.0, 0.0))


# ------------------------------------------------------------------- (e) symmetry


def test_half_model_equals_full_model_at_zero_sideslip():
    """A symmetric half model (mirror image) and the full-span lattice with the same
    panels on the right wing give the same CL, CDi, Cm and the same right-wing strip
    loads, to rounding (1e-10); the full model's roll and yaw moments vanish."""
    flight = flight_state(40.0, 1.1, alpha=np.deg2rad(4.0), mach=0.3)
    taper = dict(chord_fn=lambda e: 1.2 - 0.6 * e, xle_fn=lambda e: 0.3 * e)
    half = wing(10.0, nc=4, ns=20, half=True, **taper)
    full = wing(10.0, nc=4, ns=40, half=False, **taper)
    method = VortexLattice()
    h, f = method((half,), flight, REF), method((full,), flight, REF)
    for name in ("CL", "CD_induced", "Cm"):
        assert abs(float(getattr(h, name)) / float(getattr(f, name)) - 1) < 1e-10, name
    for name in ("strip_forces", "strip_moments", "strip_points", "strip_cl"):
        a, b = np.asarray(getattr(h, name)[0]), np.asarray(getattr(f, name)[0])[20:]
        assert rel_err(a, b) < 1e-10, name
    np.testing.assert_allclose(np.asarray(h.total_force), np.asarray(f.total_force), rtol=1e-10, atol=1e-9)
    assert abs(float(f.Cl)) < 1e-12 and abs(float(f.Cn)) < 1e-12


# --------------------------------------------------------- (f) Prandtl-Glauert-Goethert


def test_prandtl_glauert_goethert_rule():
    """Goethert's rule: the compressible wing at Mach M has the lift of the
    incompressible wing stretched by 1/beta in x (beta = sqrt(1 - M^2)), i.e.
    CL_alpha(M) = CL_alpha,inc(stretched wing, on its own area) / beta. With legs along
    body x and the linear (onset-flow) Kutta-Joukowski force this holds exactly for the
    lattice (1e-10). For a high-aspect-ratio wing (AR 12) the lift slope then scales
    nearly like 1/beta: between Helmbold's lifting-surface scaling
    (2 + sqrt(AR^2 + 4)) / (2 + sqrt(AR^2 beta^2 + 4)) (within 1 %) and 1/beta."""
    M = 0.6
    beta = np.sqrt(1 - M**2)
    method = VortexLattice(wake="body", near_field_induced=False)
    mesh = rectangle(12.0, 1.0, 4, 20, half=True)
    ref = reference(12.0, 1.0, 12.0)
    a = np.deg2rad(2.0)
    comp = method((mesh,), flight_state(50.0, 1.2, alpha=a, mach=M), ref)
    stretched = eqx.tree_at(lambda m: m.vertices, mesh, mesh.vertices * jnp.array([1 / beta, 1.0, 1.0]))
    inc_stretched = method((stretched,), flight_state(50.0, 1.2, alpha=a), reference(12.0 / beta, 1 / beta, 12.0))
    inc = method((mesh,), flight_state(50.0, 1.2, alpha=a), ref)
    assert abs(float(comp.CL) / (float(inc_stretched.CL) / beta) - 1) < 1e-10
    ratio = float(comp.CL) / float(inc.CL)
    AR = 12.0
    helmbold = (2 + np.sqrt(AR**2 + 4)) / (2 + np.sqrt(AR**2 * beta**2 + 4))
    assert ratio < 1 / beta
    assert abs(ratio / helmbold - 1) < 0.01


# ------------------------------------------------------------------ (h) zero lift


def test_flat_wing_at_zero_incidence_carries_no_load():
    """A flat, uncambered wing at alpha = beta = 0 with no rates and no deflection."""
    loads = VortexLattice()((rectangle(10.0, 1.0, 4, 20, half=True),), flight_state(50.0, 1.2), REF)
    assert float(jnp.max(jnp.abs(loads.total_force))) < 1e-10
    assert float(jnp.max(jnp.abs(loads.strip_forces[0]))) < 1e-10
    assert abs(float(loads.CD_induced)) < 1e-15


# ---------------------------------------------------------------- (i) gradients


NC, NS = 2, 6


def _base_mesh():
    """Full-span tapered, swept wing with dihedral, camber and ailerons (gain +-1)."""
    m = wing(6.0, lambda e: 1.0 - 0.4 * e, lambda e: 0.4 * e, NC, NS, half=False, flap=(0.5, 0.3, 1.0))
    y = m.vertices[..., 1]
    V = m.vertices.at[..., 2].set(0.08 * jnp.abs(y))  # dihedral
    return eqx.tree_at(lambda s: (s.vertices, s.camber_slope), m, (V, jnp.full((NC, NS), -0.02)))


def _params_to_inputs(x):
    """x = [alpha, twist (ns+1), chord scale (ns+1), vertex displacements (nc+1)(ns+1)3]."""
    m = _base_mesh()
    n = NS + 1
    alpha, twist, scale = x[0], x[1:1 + n], 1.0 + x[1 + n:1 + 2 * n]
    dV = x[1 + 2 * n:].reshape(NC + 1, NS + 1, 3)
    V = m.vertices
    le = V[0]
    rel = (V - le[None]) * scale[None, :, None]  # chord change about the leading edge
    # Twist: rotation about the spanwise axis through each station's quarter chord
    # (positive nose up: about +y, x aft, z up).
    q = 0.25 * rel[-1]
    r = rel - q[None]
    ct, st = jnp.cos(twist)[None], jnp.sin(twist)[None]
    rx = r[..., 0] * ct + r[..., 2] * st
    rz = -r[..., 0] * st + r[..., 2] * ct
    V = le[None] + q[None] + jnp.stack([rx, r[..., 1], rz], axis=-1) + dV
    mesh = eqx.tree_at(lambda s: s.vertices, m, V)
    flight = flight_state(45.0, 1.1, alpha=0.0, beta=np.deg2rad(2.0), mach=0.4,
                          rates=(-0.3, 0.05, 0.02), control_deflections=(np.deg2rad(3.0),))
    flight = eqx.tree_at(lambda f: f.alpha, flight, alpha)
    return mesh, flight


def _outputs(x):
    """CL, a weighted strip-lift functional (N) and CDi."""
    mesh, flight = _params_to_inputs(x)
    loads = VortexLattice(chunk_size=5)((mesh,), flight, reference(4.2, 0.7, 6.0, (0.3, 0.0, 0.0)))
    w = jnp.linspace(0.5, 1.5, NS)
    return jnp.stack([loads.CL, jnp.sum(w * loads.strip_forces[0][:, 2]), loads.CD_induced])


def test_gradients_match_central_differences():
    """Gradients (reverse mode through the chunked assembly, the LU solve and the
    Kutta-Joukowski and Trefftz forces) of CL, strip lift and CDi with respect to alpha,
    twist, chord and every vertex coordinate, against central differences (float64,
    h = 1e-6, truncation error ~1e-12): relative error < 1e-6. The mesh has sweep,
    taper, dihedral, camber, an aileron, sideslip, body rates and M = 0.4; chunk_size=5
    makes the assembly run through the chunked `lax.map` path."""
    rng = np.random.default_rng(0)
    n = NS + 1
    x0 = np.concatenate([[np.deg2rad(3.0)], rng.normal(0, 0.02, n), rng.normal(0, 0.05, n),
                         rng.normal(0, 0.01, 3 * (NC + 1) * n)])
    f = jax.jit(_outputs)
    J = np.asarray(jax.jit(jax.jacrev(_outputs))(jnp.asarray(x0)))
    h = 1e-6
    fd = np.zeros_like(J)
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = h
        fd[:, i] = (np.asarray(f(jnp.asarray(x0 + e))) - np.asarray(f(jnp.asarray(x0 - e)))) / (2 * h)
    groups = {"alpha": slice(0, 1), "twist": slice(1, 1 + n), "chord": slice(1 + n, 1 + 2 * n),
              "vertices": slice(1 + 2 * n, None)}
    for k, name in enumerate(["CL", "strip lift", "CDi"]):
        for g, sl in groups.items():
            assert rel_err(J[k, sl], fd[k, sl]) < 1e-6, (name, g, rel_err(J[k, sl], fd[k, sl]))



@pytest.mark.parametrize("kernels", ["jax", "native"])
def test_vertex_gradients_of_a_straight_wing_match_central_differences(kernels):
    """On an unperturbed straight (tapered, swept) half wing every bound midpoint lies on
    the lines of its neighbours' bound segments, where the velocity gradient is finite
    but the vortex core sits close by: CL, a weighted strip lift and a weighted strip
    x-force (near-field induced velocity, M = 0.6) w.r.t. every vertex coordinate,
    reverse mode against central differences (h = 1e-6 m on a 20 m wing), max-norm
    error < 1e-6 of the largest entry (measured 1-3e-10; it was 1e-3 for CL and 2e-2
    for the x-force with a core added to |r1 x r2|^2)."""
    from jaxwing.aerodynamics import native

    if kernels == "native" and not native.available():
        pytest.skip("native kernels not available")
    mesh = wing(20.0, lambda e: 3.0 - 1.5 * e, lambda e: 2.0 * e, 3, 8, half=True)
    ref = reference(45.0, 2.3, 20.0)
    flight = flight_state(150.0, 0.5, alpha=np.deg2rad(4.0), mach=0.6)
    method = VortexLattice(kernels=kernels)
    w = jnp.linspace(0.5, 1.5, 8)

    def f(V):
        loads = method((eqx.tree_at(lambda m: m.vertices, mesh, V),), flight, ref)
        F = loads.strip_forces[0]
        return jnp.stack([loads.CL, jnp.sum(w * F[:, 2]), jnp.sum(w * F[:, 0])])

    V0 = np.asarray(mesh.vertices)
    J = np.asarray(jax.jit(jax.jacrev(f))(jnp.asarray(V0))).reshape(3, -1)
    fj, h = jax.jit(f), 1e-6
    fd = np.zeros_like(J)
    for i in range(V0.size):
        e = np.zeros(V0.size)
        e[i] = h
        fd[:, i] = (np.asarray(fj(jnp.asarray(V0 + e.reshape(V0.shape))))
                    - np.asarray(fj(jnp.asarray(V0 - e.reshape(V0.shape))))) / (2 * h)
    for k, name in enumerate(["CL", "strip lift", "strip x-force"]):
        err = np.max(np.abs(J[k] - fd[k])) / np.max(np.abs(fd[k]))
        assert err < 1e-6, (name, err)

def test_aero_derivatives_are_the_forward_mode_derivatives():
    """`aero_derivatives` (jvp) against central differences of the coefficients."""
    mesh, flight = _params_to_inputs(jnp.zeros(1 + 2 * (NS + 1) + 3 * (NC + 1) * (NS + 1)))
    flight = eqx.tree_at(lambda f: (f.beta, f.rates), flight, (jnp.asarray(0.0), jnp.zeros(3)))
    ref = reference(4.2, 0.7, 6.0, (0.3, 0.0, 0.0))
    method = VortexLattice()
    d = aero_derivatives(method, (mesh,), flight, ref)
    h = 1e-6

    def coeffs(alpha=0.0, delta=0.0, p_hat=0.0):
        f = eqx.tree_at(lambda s: (s.alpha, s.control_deflections, s.rates), flight,
                        (flight.alpha + alpha, flight.control_deflections + delta,
                         jnp.array([-p_hat * 2 * 45.0 / 6.0, 0.0, 0.0])))
        loads = method((mesh,), f, ref)
        return np.array([float(loads.CL), float(loads.Cm), float(loads.Cl)])

    fd = lambda **kw: (coeffs(**{k: v for k, v in kw.items()}) - coeffs(**{k: -v for k, v in kw.items()})) / (2 * h)
    a, dl, p = fd(alpha=h), fd(delta=h), fd(p_hat=h)
    assert rel_err(float(d.CL_alpha), a[0]) < 1e-6
    assert rel_err(float(d.Cm_alpha), a[1]) < 1e-6
    assert rel_err(float(d.Cl_delta[0]), dl[2]) < 1e-6
    assert rel_err(float(d.Cl_p), p[2]) < 1e-6


# ---------------------------------------------------------------- (j) bad input


def _mesh(**changes):
    m = rectangle(10.0, 1.0, 2, 4, half=True)
    return eqx.tree_at(lambda s: tuple(getattr(s, k) for k in changes), m, tuple(changes.values()))


FLIGHT = flight_state(50.0, 1.2, alpha=0.05)


@pytest.mark.parametrize(
    "case, match",
    [
        (lambda: ((_mesh(vertices=rectangle(10.0, 1.0, 2, 4).vertices.at[:, 2, 1].set(
            rectangle(10.0, 1.0, 2, 4).vertices[0, 1, 1])),), FLIGHT), "panel areas"),
        (lambda: ((_mesh(vertices=rectangle(10.0, 1.0, 2, 4).vertices.at[1, 1, 2].set(jnp.nan)),), FLIGHT),
         "vertices: (must be finite|contains NaN)"),
        (lambda: ((_mesh(camber_slope=jnp.zeros((2, 3))),), FLIGHT), r"camber_slope: expected shape \(2, 4\)"),
        (lambda: ((_mesh(control_index=jnp.ones((2, 4), int)),), FLIGHT), "control_index"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, mach=1.0)), "must be < 1"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, mach=1.3)), "must be < 1"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, mach=0.9)), "max_mach"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, alpha=jnp.nan)), "alpha: must be finite"),
        (lambda: ((_mesh(),), flight_state(-5.0, 1.2)), "airspeed: must be positive"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, beta=0.1)), "symmetric"),
        (lambda: ((_mesh(),), flight_state(50.0, 1.2, rates=(0.1, 0.0, 0.0))), "symmetric"),
        (lambda: ((), FLIGHT), "at least one"),
    ],
)
def test_bad_input_is_refused_with_a_clear_message(case, match):
    meshes, flight = case()
    with pytest.raises(JaxwingInputError, match=match):
        VortexLattice()(meshes, flight, REF)


def test_bad_settings_are_refused():
    with pytest.raises(JaxwingInputError, match="wake"):
        VortexLattice(wake="fixed")
    with pytest.raises(JaxwingInputError, match="chunk_size"):
        VortexLattice(chunk_size=0)


def test_high_subsonic_mach_warns():
    """Beyond M = 0.7 (the thesis' limit of good accuracy) a warning; the bad reference
    area after it stops the call before any compilation."""
    with pytest.warns(UserWarning, match="Prandtl-Glauert"):
        with pytest.raises(JaxwingInputError, match="reference.area"):
            VortexLattice()((_mesh(),), flight_state(50.0, 1.2, alpha=0.05, mach=0.8), reference(-1.0, 1.0, 1.0))


def test_bad_input_under_jit_raises_at_run_time():
    """Inside jit the same checks become `equinox.error_if`: a NaN vertex still stops
    the computation with the message, instead of returning NaN loads. New flight values
    and a new core radius do not retrace (every physical quantity is an array)."""

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def cl(method, vertices, flight):
        return method((_mesh(vertices=vertices),), flight, REF).CL

    good = rectangle(10.0, 1.0, 2, 4).vertices
    a = float(cl(VortexLattice(), good, FLIGHT))
    b = float(cl(VortexLattice(core_radius=1e-5), good * 1.01, flight_state(60.0, 1.0, alpha=0.1, mach=0.5)))
    assert np.isfinite(a) and np.isfinite(b) and a != b
    with pytest.raises(Exception, match="must be finite"):
        jax.block_until_ready(cl(VortexLattice(), good.at[1, 1, 2].set(jnp.nan), FLIGHT))


def test_alpha_beyond_the_lattice_validity_is_refused_or_reported():
    """Issue 31 item 8: linear potential flow has no stall, so at 80 deg the AR-10
    rectangle still 'lifts' (CL ~5, the linear theory's extrapolation). |alpha| above
    `max_alpha` (45 deg) is refused by default, with the input named, on the host and
    under jit; with `throw=False` the solution carries `result` = BEYOND_VALIDITY (7).
    Within the limit nothing changes (result 0); a smaller limit is a setting."""
    from jaxwing._status import BEYOND_VALIDITY, SUCCESSFUL

    mesh = rectangle(10.0, 1.0, 2, 8)
    steep = flight_state(50.0, 1.2, alpha=np.deg2rad(80.0))
    with pytest.raises(JaxwingInputError, match=r"flight.alpha: \|alpha\| above max_alpha = 45 deg.*got 80 deg"):
        VortexLattice()((mesh,), steep, REF)
    sol = VortexLattice().solve((mesh,), steep, REF, throw=False)
    assert int(sol.result) == BEYOND_VALIDITY and float(sol.loads.CL) > 4.0
    assert int(VortexLattice().solve((mesh,), FLIGHT, REF).result) == SUCCESSFUL
    assert int(VortexLattice(max_alpha=np.deg2rad(15.0)).solve(
        (mesh,), flight_state(50.0, 1.2, alpha=np.deg2rad(-20.0)), REF, throw=False).result) == BEYOND_VALIDITY
    cl = jax.jit(lambda a: VortexLattice()((mesh,), flight_state(50.0, 1.2, alpha=a), REF).CL)
    assert np.isfinite(float(cl(0.1)))
    with pytest.raises(Exception, match="beyond the validity of the vortex lattice"):
        jax.block_until_ready(cl(np.deg2rad(80.0)))
    with pytest.raises(JaxwingInputError, match="max_alpha"):
        VortexLattice(max_alpha=2.0)
