"""Vortex lattice method against numbers it did not produce: an independent VLM code
(AVL), textbook hand calculations, exact lifting-surface theory, lifting-line theory,
thin-airfoil theory and wind-tunnel data. Each test states its source and why its
tolerance is what it is."""

import numpy as np
import jax.numpy as jnp
import pytest

from jaxwing.aerodynamics.interface import flight_state
from jaxwing.aerodynamics.vlm import VortexLattice, aero_derivatives

from vlm_meshes import ellipse, rectangle, reference, wing

ALPHA = np.deg2rad(1.0)


def lift_slope(method, mesh, ref, mach=0.0):
    loads = method((mesh,), flight_state(30.0, 1.2, alpha=ALPHA, mach=mach), ref)
    return float(loads.CL) / ALPHA, loads


def glauert_lifting_line(span, chord, alpha, a0=2 * np.pi, n=101):
    """Prandtl lifting line by Glauert's Fourier method (all harmonics, so antisymmetric
    loads too), collocation at theta_k = k pi/(n+1), y = -(b/2) cos(theta).
    Returns CL and the rolling moment coefficient Cl (right wing down positive: for
    Gamma = 2 b V sum A_n sin(n theta), Cl = pi AR A_2 / 4)."""
    th = np.arange(1, n + 1) * np.pi / (n + 1)
    y = -0.5 * span * np.cos(th)
    mu = a0 * chord(y) / (4 * span)
    k = np.arange(1, n + 1)
    M = np.sin(np.outer(th, k)) * (np.sin(th)[:, None] + mu[:, None] * k[None])
    A = np.linalg.solve(M, mu * alpha(y) * np.sin(th))
    ys = np.linspace(-span / 2, span / 2, 4001)
    AR = span**2 / np.trapezoid(chord(ys), ys)
    return np.pi * AR * A[0], np.pi * AR * A[1] / 4


# ------------------------------------------------------------------ (b) AVL, AR 10


def test_rectangular_ar10_matches_avl_at_the_same_mesh():
    """AVL 3.37 (Drela & Youngren), run by the OpenVSP V&V suite on a rectangular
    AR-10 wing, chord 1 m, half span 5 m, 30 cosine-spaced chordwise x 20 equal spanwise
    panels, alpha = 1 deg (OpenVSP repository, examples/airfoil/Hershey_AR10_AVL.dat):
    CL = 0.08567, CDi = 0.00024 (on the surface area), strip cl printed to 4 digits.
    The same lattice must reproduce AVL to its printed digits (+-0.5 in the last one).
    The file does not state the Mach number; our M = 0 run matches all printed digits
    while M = 0.1 would be 0.4 % higher, so it is an incompressible result."""
    mesh = rectangle(10.0, 1.0, 30, 20, half=True, chord_spacing="cosine")
    ref = reference(10.0, 1.0, 10.0)
    cla, loads = lift_slope(VortexLattice(wake="body"), mesh, ref)
    avl_cl = np.array([0.0967, 0.0966, 0.0965, 0.0962, 0.0959, 0.0955, 0.0950, 0.0944, 0.0936,
                       0.0927, 0.0915, 0.0901, 0.0883, 0.0861, 0.0833, 0.0796, 0.0746, 0.0678,
                       0.0577, 0.0411])
    assert abs(float(loads.CL) - 0.08567) <= 0.5e-5
    assert abs(float(loads.CD_induced) - 0.00024) <= 0.5e-5
    np.testing.assert_allclose(np.asarray(loads.strip_cl[0]), avl_cl, atol=0.5e-4 + 1e-7)


AR10_LATTICES = [(4, 20), (8, 40), (16, 80)]


def richardson(a):
    """Observed order p = log2(d1/d2) and extrapolated limit a3 - d2/(2^p - 1) of three
    values on lattices refined by 2 in both directions."""
    d1, d2 = a[0] - a[1], a[1] - a[2]
    p = np.log2(d1 / d2)
    return p, a[2] - d2 / (2**p - 1)


@pytest.fixture(scope="module")
def ar10_lift_slopes():
    """Our lift slope (/rad) of the AR-10 rectangular half wing on AR10_LATTICES
    (chordwise x spanwise, uniform chordwise), for uniform and tip-clustered (cosine)
    spanwise spacing."""
    ref = reference(10.0, 1.0, 10.0)
    method = VortexLattice(wake="body")
    return {spacing: np.array([lift_slope(method, rectangle(10.0, 1.0, nc, ns, half=True, span_spacing=spacing), ref)[0]
                               for nc, ns in AR10_LATTICES])
            for spacing in ("uniform", "cosine")}


def test_mesh_convergence_has_an_observed_order(ar10_lift_slopes):
    """(d) AR-10 rectangular half wing, lattices refined by 2 in both directions
    (4 x 20, 8 x 40, 16 x 80), with uniform and with tip-clustered (cosine) spanwise
    spacing. Successive differences shrink geometrically with an observed order
    p = log2(d1/d2) near 1 (the square-root loading singularity at the tip limits a
    horseshoe lattice to first order). The two Richardson extrapolations
    a3 - d2/(2^p - 1), from different discretisations, must agree to 0.1 %: that is the
    converged lift slope (4.837 /rad; AVL's 20-strip value above is 1.5 % higher, our
    own 20-strip value too; AVL's own converged value is the next test's)."""
    limits = []
    for a in ar10_lift_slopes.values():
        assert a[0] > a[1] > a[2]
        p, limit = richardson(a)
        assert 0.8 < p < 1.2
        limits.append(limit)
    assert abs(limits[0] / limits[1] - 1) < 1e-3


def test_rectangular_ar10_converged_lift_slope_matches_avl_converged(ar10_lift_slopes, tmp_path):
    """AVL itself at a converged mesh: the same AR-10 wing in AVL 3.x (the OptVL build,
    tests/avl_reference.py, run in a subprocess) on three lattices refined by 2 in both
    directions, 6 x 30, 12 x 60, 24 x 120 (cosine chordwise, equal spanwise: the
    published file's spacings), Richardson-extrapolated with AVL's own observed order.

    * The build first reproduces the published AVL run on the 30 x 20 lattice
      (CL = 0.08567 at 1 deg, test above) to its printed digits, so it is that code.
    * AVL's observed order is near 1, like ours, and its limit is 4.838 /rad.
    * Our limits from our own lattices (uniform and cosine spanwise, uniform chordwise:
      different discretisations from AVL's) must agree with AVL's to 0.1 %. The two
      codes share the continuum model (a flat lifting surface with a flat wake), so
      their converged slopes differ only by extrapolation error: our two spacings'
      limits are 0.01 % apart, AVL's with tip (sine) spacing 0.03 % from its equal-spacing
      one.
    * The issue's criterion, 1 % at a converged mesh, holds already for our finest
      lattice without extrapolation (16 x 80, 1280 panels: 0.4 % above AVL's limit).
    """
    pytest.importorskip("optvl", reason="AVL (pip install optvl, in the test extra) is not installed")
    import json
    import subprocess
    import sys
    from pathlib import Path

    specs = ["30:20:1:-3", "6:30:1:-3", "12:60:1:-3", "24:120:1:-3"]
    out = tmp_path / "avl.json"
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("avl_reference.py")), str(out), *specs],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    cl = np.array([r["CL"] for r in json.loads(out.read_text())])
    assert abs(cl[0] - 0.08567) <= 0.5e-5
    avl = cl[1:] / ALPHA
    assert avl[0] > avl[1] > avl[2]
    p, avl_limit = richardson(avl)
    assert 0.8 < p < 1.2
    for a in ar10_lift_slopes.values():
        assert abs(richardson(a)[1] / avl_limit - 1) < 1e-3
        assert abs(a[-1] / avl_limit - 1) < 1e-2


# AVL's roll damping: the same lattices in both codes (cosine chordwise, equal spanwise,
# the full span), chordwise x spanwise vortices per half wing
ROLL_LATTICES = [(4, 20), (8, 40), (16, 80)]
# planforms of tests/avl_reference.py (WINGS): chord and leading edge x (m) of eta = |y| / 5 m, area
ROLL_WINGS = {
    "hershey": (lambda e: 1.0 + 0 * e, lambda e: 0 * e, 10.0),
    "swept": (lambda e: 5 / 3 * (1 - 0.5 * e), lambda e: 5 * np.tan(np.deg2rad(30.0)) * e, 12.5),
}


@pytest.mark.parametrize("name", ["hershey", "swept"])
def test_roll_damping_matches_avl(name, tmp_path):
    """Roll damping C_lp = d Cl / d(p b / 2V) of a flat full-span wing at alpha = 0, M = 0,
    against AVL's dCl'/dp' (stability axes, the same normalisation: at alpha 0 they are
    the body axes, Bref = the span 10 m, Sref the area, moments about the root leading
    edge; tests/avl_reference.py, run in a subprocess), on the lattices ROLL_LATTICES
    (4 x 20, 8 x 40, 16 x 80 vortices per half, cosine chordwise and equal spanwise in
    both codes: AVL's YDUPLICATE mirror image is our full-span lattice), our wake along
    body x like AVL's. Measured (ours / AVL):

    * hershey (the AR-10 rectangular wing of the lift tests): -0.598321 / -0.598770,
      -0.587196 / -0.587317, -0.581317 / -0.581348 (7.5e-4, 2.1e-4, 5.3e-5 apart);
      Richardson limits -0.57473 / -0.57485 (observed orders 0.92 / 0.94; 2.1e-4
      apart).
    * swept (AR 8, taper 0.5, 30 deg leading-edge sweep): -0.475968 / -0.476235,
      -0.468138 / -0.468207, -0.463964 / -0.463982 (5.6e-4, 1.5e-4, 3.8e-5 apart);
      limits -0.45920 / -0.45928 (orders 0.91 / 0.93; 1.9e-4 apart).

    The two codes discretise alike, so on the same lattice they agree to well within
    1e-3 and closer as it refines; both converge at first order (the tip's square-root
    loading, as for the lift slope), and our finest value is 1.1 % (1.0 %) from AVL's
    converged one: the 2 % criterion, at a mesh where each code is within about 1 % of
    its own limit."""
    pytest.importorskip("optvl", reason="AVL (pip install optvl, in the test extra) is not installed")
    import json
    import subprocess
    import sys
    from pathlib import Path

    chord, x_le, area = ROLL_WINGS[name]
    ref = reference(area, 1.0, 10.0)
    ours = np.array([float(aero_derivatives(VortexLattice(wake="body"),
                                            (wing(10.0, chord, x_le, nc, 2 * ns, half=False, chord_spacing="cosine"),),
                                            flight_state(30.0, 1.2, alpha=0.0), ref).Cl_p)
                     for nc, ns in ROLL_LATTICES])
    out = tmp_path / "avl.json"
    specs = [f"{nc}:{ns}:1:0" for nc, ns in ROLL_LATTICES]
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("avl_reference.py")), str(out),
                          "--roll-damping", name, *specs], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    avl = np.array([r["Clp"] for r in json.loads(out.read_text())])
    assert np.all(ours < 0) and np.all(avl < 0)  # damping: the roll's own moment opposes it
    ratio = np.abs(ours / avl - 1)
    assert np.all(ratio < 1e-3) and ratio[0] > ratio[1] > ratio[2]
    (p_ours, limit_ours), (p_avl, limit_avl) = richardson(ours), richardson(avl)
    assert 0.8 < p_ours < 1.2 and 0.8 < p_avl < 1.2
    assert abs(limit_ours / limit_avl - 1) < 1e-3
    assert abs(ours[-1] / limit_avl - 1) < 0.02


# ---------------------------------------------------------------- (c) Bertin & Smith


def _bertin_wing(nc, ns):
    """Bertin & Smith, Aerodynamics for Engineers, Example 7.2: 45-deg swept wing,
    AR 5, taper 1 (span 1 m, chord 0.2 m), half model."""
    return wing(1.0, lambda e: 0.2 + 0 * e, lambda e: 0.5 * e, nc, ns, half=True)


def test_bertin_smith_four_horseshoes():
    """Bertin's hand calculation with four horseshoes on the half span gives
    CL = 0.0601 alpha(deg), i.e. 3.443 /rad (as plotted in FLOWVLM's validation script,
    examples/validation.jl). The same four-panel lattice must agree to the 3 digits of
    the published coefficient (0.06005 .. 0.06015 per deg: 0.1 %)."""
    cla, _ = lift_slope(VortexLattice(wake="body"), _bertin_wing(1, 4), reference(0.2, 0.2, 1.0))
    assert abs(cla * np.pi / 180 - 0.0601) <= 0.00005 + 1e-9


def test_bertin_smith_converged_against_weber_brebner():
    """Weber & Brebner (ARC R&M 2882, 1958, Table 4) measured CL = 0.121, 0.238, 0.350 at
    2.1, 4.2, 6.3 deg on this planform (RAE 101, 12 % thick): 3.25 to 3.30 /rad. The
    converged thin-wing VLM (about 3.19 /rad) must lie within 4 % of the measured slope:
    thickness, viscosity and the wind-tunnel corrections are not in the model, and
    published VLMs land at 3.2 to 3.4 /rad for this wing."""
    cla, _ = lift_slope(VortexLattice(wake="body"), _bertin_wing(8, 32), reference(0.2, 0.2, 1.0))
    measured = np.array([0.121, 0.238, 0.350]) / np.deg2rad([2.1, 4.2, 6.3])
    assert abs(cla / measured.mean() - 1) < 0.04
    assert cla < 3.443  # refining the 4-panel lattice lowers the slope


# ------------------------------------------------------------------ (a) elliptic wings


def test_circular_wing_exact_lifting_surface():
    """The circular wing (AR = 4/pi) has an exact lifting-surface solution (Kinner 1937,
    refined by Jordan 1973): CL_alpha = 1.790 /rad, 27 % below lifting-line theory. A
    lattice of 24 x 48 (chordwise and spanwise cosine) converges to it from above with
    first-order error; it must be within 1 %."""
    D = 1.0
    mesh = ellipse(D, D, 24, 48, half=True, span_spacing="cosine", chord_spacing="cosine")
    cla, _ = lift_slope(VortexLattice(wake="body"), mesh, reference(np.pi * D**2 / 4, D, D))
    assert abs(cla / 1.790 - 1) < 0.01


@pytest.mark.parametrize("AR", [6.0, 8.0, 10.0])
def test_elliptic_wing_lift_slope_and_span_efficiency(AR):
    """Elliptic planform, AR 6-10, 4 x 128 uniform half-span lattice.

    * Lifting-line theory (Prandtl): CL_alpha = 2 pi / (1 + 2/AR). A lifting surface has
      less lift than a lifting line (chordwise loading; 27 % less at the circular wing
      above); the deficit shrinks with AR. The VLM must lie between Helmbold's
      lifting-surface formula for elliptic wings, 2 pi AR / (2 + sqrt(AR^2 + 4)), minus
      3 % (Helmbold itself is 2.2 % above the exact circular-wing value), and LLT.
    * Induced drag: CDi = CL^2 / (pi AR) for the elliptic loading (span efficiency e = 1);
      the lattice's e converges to 1 from above like 1/ns (1.021, 1.010, 1.004, 1.001 at
      ns = 16, 32, 64, 128 for AR 8): within 0.5 % at ns = 128.
    """
    b = 1.0
    c0 = 4 * b / (np.pi * AR)
    mesh = ellipse(b, c0, 4, 128, half=True)
    ref = reference(np.pi * b * c0 / 4, c0, b)
    cla, loads = lift_slope(VortexLattice(wake="body"), mesh, ref)
    llt = 2 * np.pi / (1 + 2 / AR)
    helmbold = 2 * np.pi * AR / (2 + np.sqrt(AR**2 + 4))
    assert 0.97 * helmbold < cla < llt
    e = float(loads.CL) ** 2 / (np.pi * AR * float(loads.CD_induced))
    assert abs(e - 1) < 0.005


# --------------------------------------------------------------- (g) aileron and roll


@pytest.fixture(scope="module")
def aileron_wing():
    """Rectangular full wing, AR 8 (8 m x 1 m), 25 %-chord ailerons on the outer half
    span (gain +1 right, -1 left), 8 x 32 lattice."""
    b, c = 8.0, 1.0
    mesh = rectangle(b, c, 8, 32, half=False, flap=(0.75, 0.5, 1.0))
    ref = reference(b * c, c, b)
    d = aero_derivatives(VortexLattice(), (mesh,), flight_state(30.0, 1.2, alpha=0.0), ref)
    chord = lambda y: c + 0 * y
    tau = (np.pi - np.arccos(-0.5) + np.sin(np.arccos(-0.5))) / np.pi  # thin airfoil, 25 % flap
    llt = dict(
        CL_alpha=glauert_lifting_line(b, chord, lambda y: 1.0 + 0 * y)[0],
        Cl_delta=glauert_lifting_line(b, chord, lambda y: tau * np.sign(y) * (np.abs(y) > b / 4))[1],
        Cl_p=glauert_lifting_line(b, chord, lambda y: 2 * y / b)[1],
    )
    return d, llt


def test_aileron_rolling_moment_sign_and_magnitude(aileron_wing):
    """Right aileron trailing edge down (and left up) lifts the right wing: the wing rolls
    left-wing-down, a negative Cl (right-wing-down positive, `AeroLoads`). Magnitude:
    lifting-line theory with the thin-airfoil flap effectiveness tau = 0.609 of a 25 %
    flap gives Cl_delta = -0.404 /rad. A lifting surface carries less than a lifting line
    (4 % less for CL_alpha of this wing, checked below, and more for the antisymmetric
    load, whose effective aspect ratio is half): the VLM must be 0 to 10 % below it.
    The antisymmetric deflection gives no net lift."""
    d, llt = aileron_wing
    assert float(d.Cl_delta[0]) < 0
    ratio = float(d.Cl_delta[0]) / llt["Cl_delta"]
    assert 0.90 < ratio < 1.0
    assert abs(float(d.CL_delta[0])) < 1e-12
    assert 0.93 < float(d.CL_alpha) / llt["CL_alpha"] < 1.0


def test_roll_damping_opposes_the_roll(aileron_wing):
    """A steady right-wing-down roll rate raises the incidence of the right wing, whose
    extra lift opposes the roll: Cl_p < 0 (per p b / 2V). Strip theory gives
    -CL_alpha,2D (1 + 3 lambda) / (12 (1 + lambda)) = -a/6 for a rectangular wing; the
    lifting line with a0 = 2 pi gives -0.591 /rad for AR 8; the lifting surface lies 0 to
    12 % below the lifting line (the antisymmetric load acts like a wing of half the
    aspect ratio, where the lifting-surface deficit is about twice that of CL_alpha)."""
    d, llt = aileron_wing
    assert float(d.Cl_p) < 0
    ratio = float(d.Cl_p) / llt["Cl_p"]
    assert 0.88 < ratio < 1.0


def _aileron_lattice_cl(counts, delta=1e-3):
    """Cl per rad of aileron of tests/avl_reference.py's `--aileron` wing on our
    lattice: the same sections, spanwise vortices per interval, cosine in each (AVL's
    Sspace 1, with its collocation), 4 equal chordwise panels, full span."""
    from jaxwing.aerodynamics.interface import Reference
    from jaxwing.geometry.mesh import surface_mesh
    from jaxwing.geometry.planform import ControlSurface, LiftingSurface, Partition

    stations = (0.0, 6.2, 8.8, 10.0)
    parts = [Partition(b - a, 1.0, 1.0, n_span=int(k)) for a, b, k in zip(stations[:-1], stations[1:], counts)]
    ail = ControlSurface("aileron", 0.62, 0.88, hinge=0.75, antisymmetric=True, index=0)
    mesh = surface_mesh(LiftingSurface("wing", [0, 0, 0], parts, controls=(ail,), n_chord=4, span_spacing="cosine",
                                       symmetric=True), full_span=True)
    ref = Reference(area=20.0, chord=1.0, span=20.0, point=jnp.zeros(3))
    sol = VortexLattice(wake="body").solve((mesh,), flight_state(30.0, 1.2, alpha=0.0, control_deflections=[delta]),
                                           ref)
    return float(sol.loads.Cl) / delta


def test_aileron_moment_converges_on_nested_meshes_like_avl(tmp_path):
    """The rolling moment of an aileron (6.2 to 8.8 m of a 10 m rectangular half wing,
    25 % chord) on the design meshes' panel counts (`design.build.panel_counts`: the
    mesh of 2n halves every panel of the mesh of n), against AVL on the same lattices
    (tests/avl_reference.py --aileron). Measured, Cl per rad at 16 / 32 / 64 panels
    per half wing (10,4,2 / 20,8,4 / 40,16,8 per interval): AVL -0.262236, -0.263998,
    -0.264419; the changes fall 4.2x per halving (second order). Counts rounded afresh
    on every mesh, with one panel per interval first (9,4,3 / 19,9,4 / 39,17,8, the
    rule before `panel_counts`), make AVL's moment non-monotone: -0.267477, -0.263567,
    -0.264358. Ours on the nested lattices: -0.262358, -0.264017, -0.264423 (4.6e-4,
    7e-5, 1.5e-5 from AVL); asserted: within 1e-3 on every lattice, converging alike."""
    pytest.importorskip("optvl", reason="AVL (pip install optvl, in the test extra) is not installed")
    import json
    import subprocess
    import sys
    from pathlib import Path

    from jaxwing.design.build import panel_counts

    nested = [panel_counts([6.2, 2.6, 1.2], n) for n in (16, 32, 64)]
    np.testing.assert_array_equal(nested[1], 2 * nested[0])
    np.testing.assert_array_equal(nested[2], 4 * nested[0])
    fresh = [(9, 4, 3), (19, 9, 4), (39, 17, 8)]
    out = tmp_path / "avl.json"
    specs = [f"4:{','.join(str(int(k)) for k in c)}" for c in (*nested, *fresh)]
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("avl_reference.py")), str(out), "--aileron",
                          *specs], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    avl = np.array([r["Cl_per_rad"] for r in json.loads(out.read_text())])
    ours = np.array([_aileron_lattice_cl(c) for c in nested])
    np.testing.assert_allclose(ours, avl[:3], rtol=1e-3)
    for cl in (ours, avl[:3]):
        d = np.diff(cl)
        assert np.all(cl < 0) and d[0] * d[1] > 0 and abs(d[1]) < abs(d[0]) / 3  # monotone, order > 1.5
    d = np.diff(avl[3:])
    assert d[0] * d[1] < 0  # fresh rounding: not monotone


# ------------------------------------------------------------- camber (sign check)


def test_cambered_wing_zero_lift_angle_matches_thin_airfoil_theory():
    """NACA 2412 mean line (camber 2 % at 40 %), slopes arctan(dz/dx) at the collocation
    points, on an untwisted rectangular wing of AR 20 (8 cosine-spaced chordwise panels):
    thin-airfoil theory gives alpha_L0 = -2.077 deg for the section (Anderson,
    Fundamentals of Aerodynamics, NACA 2412 example), and an untwisted wing of constant
    section has the section's zero-lift angle in lifting-line theory. Within 2 %: the
    finite-aspect-ratio lifting surface and the exact (not linearised) normal rotation
    differ from the 2-D linear theory at the 1 % level. This also fixes the camber sign
    convention shared with jaxwing.geometry (dz/dx > 0 near the leading edge)."""
    import equinox as eqx

    from vlm_meshes import spacing

    nc, ns = 8, 20
    mesh = rectangle(20.0, 1.0, nc, ns, half=True, chord_spacing="cosine")
    xi = spacing(nc, "cosine")
    x = xi[:-1] + 0.75 * np.diff(xi)
    m, p = 0.02, 0.4
    dzdx = np.where(x < p, 2 * m / p**2 * (p - x), 2 * m / (1 - p) ** 2 * (p - x))
    mesh = eqx.tree_at(lambda s: s.camber_slope, mesh,
                       jnp.broadcast_to(jnp.asarray(np.arctan(dzdx))[:, None], (nc, ns)))
    method, ref = VortexLattice(wake="body"), reference(20.0, 1.0, 20.0)
    cl0 = float(method((mesh,), flight_state(30.0, 1.2, alpha=0.0), ref).CL)
    cl1 = float(method((mesh,), flight_state(30.0, 1.2, alpha=ALPHA), ref).CL)
    alpha_l0 = -cl0 / ((cl1 - cl0) / ALPHA)
    assert cl0 > 0
    assert abs(np.rad2deg(alpha_l0) / -2.077 - 1) < 0.02


def test_cosine_and_sine_spanwise_lattices_match_avl_and_converge_at_once(tmp_path):
    """The AR-10 rectangular half wing (AVL's "hershey" of tests/avl_reference.py, run
    in a subprocess) through `jaxwing.geometry.surface_mesh` with spanwise spacing
    "cosine" (AVL Sspace 1) and "sine" (dense at the tip, AVL Sspace -2), 4 equal
    chordwise panels, alpha 1 deg, AVL's wake model ("body"). The collocation points
    sit at the midpoints of the spacing parameter, as in AVL
    (`SurfaceMesh.collocation_span`), so both codes solve the same discrete problem:
    CL agrees with AVL to 1e-5 on every lattice (measured: 2.5e-6 at 16 strips). Unlike
    the uniform lattice (first order, 1.3 % between 16 and 64 strips) these have
    converged at 16 strips: CL changes by less than 1e-4 to 64 (measured 4e-5)."""
    pytest.importorskip("optvl", reason="AVL (pip install optvl, in the test extra) is not installed")
    import json
    import subprocess
    import sys
    from pathlib import Path

    from jaxwing.geometry import LiftingSurface, Partition, surface_mesh

    codes = {"cosine": 1, "sine": -2}
    lattices = (16, 32, 64)
    specs = [f"4:{ns}:0:{code}" for code in codes.values() for ns in lattices] + [f"4:{ns}:0:0" for ns in (16, 64)]
    out = tmp_path / "avl.json"
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("avl_reference.py")), str(out), *specs],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    avl = {(r["ns"], r["sspace"]): r["CL"] for r in json.loads(out.read_text())}
    ref = reference(10.0, 1.0, 10.0)
    flight = flight_state(30.0, 1.2, alpha=ALPHA)

    def cl(ns, spacing):
        w = LiftingSurface("w", [0.0, 0.0, 0.0], [Partition(5.0, 1.0, 1.0, n_span=ns)], n_chord=4,
                           span_spacing=spacing)
        return float(VortexLattice(wake="body")((surface_mesh(w),), flight, ref).CL)

    for spacing, code in codes.items():
        ours = [cl(ns, spacing) for ns in lattices]
        for ns, c in zip(lattices, ours):
            assert abs(c / avl[(ns, code)] - 1) < 1e-5, (spacing, ns, c, avl[(ns, code)])
        assert abs(ours[0] / ours[-1] - 1) < 1e-4
    uniform = [cl(ns, "uniform") for ns in (16, 64)]
    for ns, c in zip((16, 64), uniform):
        assert abs(c / avl[(ns, 0)] - 1) < 1e-6
    assert uniform[0] / uniform[1] - 1 > 1e-2  # the uniform lattice: first order, far from converged


@pytest.mark.parametrize("spacing", ["cosine", "sine"])
def test_full_span_and_mirrored_meshes_keep_the_collocation_of_the_half(spacing):
    """A full-span mesh (left tip to right tip) and the mirror image carry the half
    mesh's collocation fractions mirrored (1 - s, reversed), so a symmetric flight
    gives the half model's CL and span loading on a cranked, swept, non-uniformly
    spaced wing (to round-off), and the collocation points of the left half are the
    mirror images of the right half's."""
    from jaxwing.aerodynamics.vlm import panel_geometry
    from jaxwing.geometry import LiftingSurface, Partition, surface_mesh
    from jaxwing.geometry.mesh import mirrored_surface_mesh

    parts = [Partition(3.0, 2.0, 1.4, sweep=0.4, n_span=5), Partition(5.0, 1.4, 0.6, sweep=0.5, n_span=7)]
    w = LiftingSurface("w", [0.0, 0.0, 0.0], parts, n_chord=3, span_spacing=spacing)
    half, full = surface_mesh(w), surface_mesh(w, full_span=True)
    assert half.collocation_span is not None and len(full.collocation_span) == 24
    ref = reference(20.0, 1.5, 16.0)
    flight = flight_state(30.0, 1.2, alpha=ALPHA)
    a, b = VortexLattice()((half,), flight, ref), VortexLattice()((full,), flight, ref)
    assert abs(float(a.total_force[2]) / float(b.total_force[2]) - 1) < 1e-12
    np.testing.assert_allclose(np.asarray(b.strip_forces[0])[12:], np.asarray(a.strip_forces[0]), rtol=1e-10, atol=1e-9)
    zero = jnp.zeros(1)
    right = np.asarray(panel_geometry(half, zero).collocation)
    left = np.asarray(panel_geometry(mirrored_surface_mesh(w), zero).collocation)
    np.testing.assert_allclose(left[:, ::-1] * np.array([1.0, -1.0, 1.0]), right, atol=1e-14)
