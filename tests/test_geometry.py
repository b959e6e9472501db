"""Specification of the wing geometry: planform summaries, aerodynamic meshes, joined
surfaces, control masks and the elastic axis. Reference values are closed-form
trapezoid formulas, areas computed by hand, and finite differences."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import central_fd, rel_err
from jaxwing._checks import JaxwingInputError
from jaxwing.coupling.transfer import deform_mesh as _deform_mesh
from jaxwing.geometry.elastic_axis import elastic_axis, element_frames, mesh_beam_map
from jaxwing.geometry.mesh import (
    naca_camber_slope,
    panel_projected_areas,
    station_eta,
    strip_points,
    surface_mesh,
)
from jaxwing.geometry.planform import (
    ControlSurface,
    LiftingSurface,
    Partition,
    attach_to_tip,
    lifting_surfaces,
    planform,
    sections,
    tip_leading_edge,
)


def rotation(psi):
    """Rotation matrix of the rotation vector psi (Rodrigues), an independent check of
    the coupling's exp map."""
    th = np.linalg.norm(psi)
    K = np.array([[0, -psi[2], psi[1]], [psi[2], 0, -psi[0]], [-psi[1], psi[0], 0]]) / th
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K

DEG = np.pi / 180
deform_mesh = jax.jit(_deform_mesh)  # one compile instead of many eager kernels
A = np.asarray  # test arithmetic in numpy: eager jax ops would compile one kernel each


def verts(surface, **kw):
    return A(surface_mesh(surface, **kw).vertices)


def areas(v, normal=(0.0, 0.0, 1.0)):
    return A(panel_projected_areas(jnp.asarray(v), normal))


# The tests share a few mesh layouts (counts, spacings, controls), so that each is compiled once.


def trapezoid(b=10.0, cr=3.0, ct=1.2, sweep=0.0, dihedral=0.0, twist=(0.0, 0.0), root=(0.0, 0.0, 0.0), **kw):
    return LiftingSurface("wing", root, [Partition(b, cr, ct, sweep=sweep, dihedral=dihedral, root_twist=twist[0],
                                                   tip_twist=twist[1], n_span=6)], n_chord=4, **kw)


def cranked(c=(6.0, 3.8, 1.5), sweep=(25 * DEG, 25 * DEG), dihedral=(5 * DEG, 5 * DEG), twist=(0.0, 0.0, 0.0),
            spars=({}, {})):
    """A320-like cranked wing: 6 m inner and 10.5 m outer partition."""
    return LiftingSurface("a320", [0, 0, 0], [
        Partition(6.0, c[0], c[1], sweep=sweep[0], dihedral=dihedral[0], root_twist=twist[0], tip_twist=twist[1],
                  n_span=3, **spars[0]),
        Partition(10.5, c[1], c[2], sweep=sweep[1], dihedral=dihedral[1], root_twist=twist[1], tip_twist=twist[2],
                  n_span=5, **spars[1])], n_chord=4, span_spacing="cosine", chord_spacing="cosine")


def controlled_wing():
    flap = ControlSurface("flap", 0.1, 0.5, hinge=0.7, antisymmetric=False, index=0)
    ail = ControlSurface("aileron", 0.7, 0.95, hinge=0.75, antisymmetric=True, index=1)
    return trapezoid(10.0, 3.0, 1.2, 25 * DEG, 5 * DEG, twist=(2 * DEG, -3 * DEG), controls=(flap, ail),
                     camber=0.02, camber_position=0.4)


def fin(sweep=35 * DEG):
    return LiftingSurface("fin", [20.0, 0.0, 1.0], [Partition(5.0, 4.0, 2.0, sweep=sweep, dihedral=90 * DEG,
                                                             n_span=5)], n_chord=4, symmetric=False)


# ------------------------------------------------------------------------ planform


@pytest.mark.parametrize("cr, ct, sweep", [(2.0, 2.0, 0.0), (3.0, 1.2, 0.0), (3.0, 0.9, 30 * DEG)])
def test_trapezoid_summary_matches_closed_form(cr, ct, sweep):
    b = 10.0  # semispan
    lam = ct / cr
    p = planform(trapezoid(b, cr, ct, sweep))
    S = b * (cr + ct)
    mac = 2.0 / 3.0 * cr * (1 + lam + lam**2) / (1 + lam)
    y_mac = b / 3.0 * (1 + 2 * lam) / (1 + lam)
    tan_le = np.tan(sweep) + (cr - ct) / (4 * b)  # leading-edge sweep from the c/4 sweep
    np.testing.assert_allclose(p.area, S, rtol=1e-14)
    np.testing.assert_allclose(p.projected_area, S, rtol=1e-14)
    np.testing.assert_allclose(p.span, 2 * b, rtol=1e-14)
    np.testing.assert_allclose(p.aspect_ratio, (2 * b) ** 2 / S, rtol=1e-14)
    np.testing.assert_allclose(p.taper_ratio, lam, rtol=1e-14)
    np.testing.assert_allclose(p.mean_aerodynamic_chord, mac, rtol=1e-14)
    np.testing.assert_allclose(p.mac_leading_edge, [y_mac * tan_le, y_mac, 0.0], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(p.mac_quarter_chord[0], y_mac * tan_le + mac / 4, rtol=1e-13)
    np.testing.assert_allclose(p.mean_geometric_chord, S / (2 * b), rtol=1e-14)


def test_cranked_wing_area_by_hand():
    # A320-like: inner 6 m from 6.0 to 3.8 m chord, outer 10.5 m from 3.8 to 1.5 m, 5 deg dihedral.
    p = planform(cranked())
    half = 6.0 * (6.0 + 3.8) / 2 + 10.5 * (3.8 + 1.5) / 2  # 57.225 m^2
    np.testing.assert_allclose(p.area, 2 * half, rtol=1e-14)
    np.testing.assert_allclose(p.projected_area, 2 * half * np.cos(5 * DEG), rtol=1e-14)
    np.testing.assert_allclose(p.span, 33.0, rtol=1e-14)
    np.testing.assert_allclose(p.projected_span, 33.0 * np.cos(5 * DEG), rtol=1e-14)
    # MAC of the two trapezoids combined: integral c^2 / S per partition.
    i2 = 6.0 * (36 + 6 * 3.8 + 3.8**2) / 3 + 10.5 * (3.8**2 + 3.8 * 1.5 + 1.5**2) / 3
    np.testing.assert_allclose(p.mean_aerodynamic_chord, i2 / half, rtol=1e-14)


# ---------------------------------------------------------------------------- mesh


def test_panels_tile_the_planform():
    w = cranked(sweep=(25 * DEG, 28 * DEG), dihedral=(5 * DEG, 7 * DEG))
    v = verts(w)
    half = 6.0 * 9.8 / 2 + 10.5 * 5.3 / 2
    proj = 6.0 * 9.8 / 2 * np.cos(5 * DEG) + 10.5 * 5.3 / 2 * np.cos(7 * DEG)
    np.testing.assert_allclose(areas(v).sum(), proj, rtol=1e-13)
    np.testing.assert_allclose(planform(w).projected_area, 2 * proj, rtol=1e-14)
    # True (in-plane) areas: each partition is planar, project on its own normal.
    n1 = [0, -np.sin(5 * DEG), np.cos(5 * DEG)]
    n2 = [0, -np.sin(7 * DEG), np.cos(7 * DEG)]
    a1 = areas(v[:, :4], n1).sum()
    a2 = areas(v[:, 3:], n2).sum()
    np.testing.assert_allclose(a1 + a2, half, rtol=1e-13)
    assert np.all(areas(v) > 0)  # cross(i, j) is the upper side


def test_quarter_chord_line_has_the_specified_sweep():
    sweep, dih = 32 * DEG, 6 * DEG
    w = trapezoid(12.0, 4.0, 1.0, sweep, dih)
    v = verts(w)
    qc = 0.75 * v[0] + 0.25 * v[-1]
    s = qc - qc[0]
    dist_yz = np.hypot(s[:, 1], s[:, 2])
    np.testing.assert_allclose(s[:, 0], dist_yz * np.tan(sweep), atol=1e-12)
    np.testing.assert_allclose(s[:, 2], s[:, 1] * np.tan(dih), atol=1e-12)
    np.testing.assert_allclose(qc[0], [1.0, 0, 0], atol=1e-15)  # root LE + c/4
    np.testing.assert_allclose(dist_yz[-1], 12.0, rtol=1e-14)


def test_twist_rotates_sections_about_the_quarter_chord():
    c_r, c_t, th_r, th_t = 3.0, 1.5, 3 * DEG, -4 * DEG
    flat = np.asarray(surface_mesh(trapezoid(8.0, c_r, c_t, 20 * DEG, 0.0)).vertices)
    v = np.asarray(surface_mesh(trapezoid(8.0, c_r, c_t, 20 * DEG, 0.0, twist=(th_r, th_t))).vertices)
    qc = lambda x: 0.75 * x[0] + 0.25 * x[-1]
    np.testing.assert_allclose(qc(v)[[0, -1]], qc(flat)[[0, -1]], atol=1e-14)  # quarter chords stay
    for j, c, th in ((0, c_r, th_r), (-1, c_t, th_t)):
        le, te = v[0, j], v[-1, j]
        np.testing.assert_allclose(np.linalg.norm(te - le), c, rtol=1e-14)  # chord preserved
        # nose up positive: the leading edge rises by c/4 sin(theta), the TE drops by 3c/4 sin(theta)
        np.testing.assert_allclose(le - qc(v)[j], 0.25 * c * np.array([-np.cos(th), 0, np.sin(th)]), atol=1e-14)
        np.testing.assert_allclose(te - qc(v)[j], 0.75 * c * np.array([np.cos(th), 0, -np.sin(th)]), atol=1e-14)
    # in between, twist varies monotonically root to tip (ruled surface)
    ang = np.arctan2(-(v[-1, :, 2] - v[0, :, 2]), v[-1, :, 0] - v[0, :, 0])
    assert np.all(np.diff(ang) < 0)


def test_dihedral_90_deg_is_a_vertical_fin():
    v = verts(fin())
    np.testing.assert_allclose(v[..., 1], 0.0, atol=1e-14)
    np.testing.assert_allclose([v[..., 2].min(), v[..., 2].max()], [1.0, 6.0], atol=1e-14)
    p = planform(fin())
    np.testing.assert_allclose([p.area, p.span, p.projected_area], [15.0, 5.0, 0.0], atol=1e-13)
    np.testing.assert_allclose(areas(v, [0.0, -1.0, 0.0]).sum(), 15.0, rtol=1e-13)


def test_full_span_mesh_is_the_exact_mirror_of_the_half_mesh():
    w = controlled_wing()
    half, full = surface_mesh(w), surface_mesh(w, full_span=True)
    assert half.symmetric and not full.symmetric
    half, full = (jax.tree_util.tree_map(A, m) for m in (half, full))
    ns = 6
    assert full.vertices.shape == (5, 2 * ns + 1, 3)
    np.testing.assert_array_equal(full.vertices[:, ns:], half.vertices)
    np.testing.assert_array_equal(full.vertices[:, :ns + 1], (half.vertices * np.array([1, -1, 1]))[:, ::-1])
    np.testing.assert_array_equal(full.camber_slope[:, :ns], half.camber_slope[:, ::-1])
    np.testing.assert_array_equal(full.control_index[:, :ns], half.control_index[:, ::-1])
    right = half.control_gain
    sign = np.where(np.asarray(half.control_index) == 1, -1.0, 1.0)
    np.testing.assert_array_equal(full.control_gain[:, :ns], (right * sign)[:, ::-1])
    assert np.all(areas(full.vertices) > 0)  # orientation kept on the left


def test_full_span_needs_the_root_on_the_symmetry_plane():
    w = trapezoid(root=(0.0, 1.5, 0.0))
    with pytest.raises(JaxwingInputError, match="root_leading_edge"):
        surface_mesh(w, full_span=True)


def box_wing():
    front = LiftingSurface("front", [0, 0, 0], [Partition(15.0, 3.0, 1.5, sweep=30 * DEG, dihedral=3 * DEG,
                                                          root_twist=2 * DEG, tip_twist=-1 * DEG, n_span=6)],
                           n_chord=4, chord_spacing="cosine")
    fin = attach_to_tip(front, "tip fin", [Partition(4.0, 1.5, 1.4, sweep=50 * DEG, dihedral=90 * DEG,
                                                     tip_twist=1 * DEG, n_span=3)])
    rear = attach_to_tip(fin, "rear", [Partition(15.0, 1.4, 2.5, sweep=-20 * DEG, dihedral=180 * DEG - 3 * DEG,
                                                 tip_twist=-2 * DEG, n_span=6)])
    return front, fin, rear


def test_box_wing_meshes_share_their_edges_exactly():
    front, fin, rear = box_wing()
    mf, mv, mr = verts(front), verts(fin), verts(rear)
    np.testing.assert_array_equal(mv[:, 0], mf[:, -1])
    np.testing.assert_array_equal(mr[:, 0], mv[:, -1])
    # the rear wing's quarter chord comes back to the plane of symmetry
    np.testing.assert_allclose(sections(rear).quarter_chord[-1, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(tip_leading_edge(fin), mv[0, -1], atol=0)
    # the fin's root chord is the front wing's tip chord, and follows it in a gradient
    g = jax.jit(jax.grad(lambda c: surface_mesh(attach_to_tip(
        eqx.tree_at(lambda s: s.partitions[0].tip_chord, front, c), "fin", fin.partitions)).vertices[-1, 0, 0]))(1.5)
    assert abs(float(g) - np.cos(-1 * DEG) * 0.75) < 1e-12  # TE of the shared section moves by 3/4 dc


def test_c_wing_and_winglet_meshes_share_their_edges_exactly():
    wing = LiftingSurface("wing", [0, 0, 0], [Partition(5.0, 4.0, 3.0, sweep=20 * DEG, n_span=3),
                                              Partition(10.0, 3.0, 1.5, sweep=30 * DEG, dihedral=4 * DEG,
                                                        tip_twist=-3 * DEG, n_span=5)], n_chord=3)
    fin = attach_to_tip(wing, "fin", [Partition(2.5, 1.5, 1.2, sweep=40 * DEG, dihedral=95 * DEG, n_span=2)])
    top = attach_to_tip(fin, "upper", [Partition(3.0, 1.2, 0.8, sweep=30 * DEG, dihedral=180 * DEG, n_span=3)])
    mw, mf, mt = verts(wing), verts(fin), verts(top)
    np.testing.assert_array_equal(mf[:, 0], mw[:, -1])
    np.testing.assert_array_equal(mt[:, 0], mf[:, -1])
    assert mt[0, -1, 1] < mt[0, 0, 1] - 2.9  # points inboard
    # elastic axes meet too (same spar positions on both sides of the joints)
    for a, b in ((wing, fin), (fin, top)):
        np.testing.assert_array_equal(A(elastic_axis(a).nodes)[-1], A(elastic_axis(b).nodes)[0])


def test_control_masks_cover_the_requested_span_fractions():
    ail = ControlSurface("aileron", 0.62, 0.93, hinge=0.72, antisymmetric=True, index=2)
    w = LiftingSurface("wing", [0, 0, 0], [Partition(6.0, 5.0, 3.5, n_span=5), Partition(9.0, 3.5, 1.5, n_span=10)],
                       controls=(ail,), n_chord=8, span_spacing="cosine")
    m = jax.tree_util.tree_map(A, surface_mesh(w))
    eta = A(station_eta(w))
    on = m.control_index == 2
    width = np.diff(eta)
    # Each strip carries the deflection in proportion to the part of its span inside
    # [eta_start, eta_end] (gain = covered fraction, 0..1), so the covered span is the
    # requested one exactly, whatever the mesh: sum(gain x strip width) = 0.93 - 0.62.
    g = np.max(np.where(on, m.control_gain, 0.0), axis=0)
    covered = np.clip(np.minimum(eta[1:], 0.93) - np.maximum(eta[:-1], 0.62), 0.0, None) / width
    np.testing.assert_allclose(g, covered, atol=1e-12)
    np.testing.assert_allclose(np.sum(g * width), 0.93 - 0.62, rtol=1e-12)
    assert np.all((m.control_gain >= 0.0) & (m.control_gain <= 1.0)) and np.all(m.control_gain[~on] == 0.0)
    # chordwise: the panels behind the hinge (8 uniform panels: hinge 0.72 -> boundary 0.75)
    j0 = int(np.nonzero(g > 0)[0][0])
    np.testing.assert_array_equal(np.nonzero(on[:, j0])[0], [6, 7])
    # a control ahead of every panel's chordwise midpoint covers nothing: refused
    with pytest.raises(JaxwingInputError, match="covers no panel"):
        surface_mesh(eqx.tree_at(lambda s: s.controls, w, (ControlSurface("tab", 0.40, 0.50, 0.99, index=0),)))


def test_camber_slope_is_the_naca_mean_line_slope_at_the_collocation_points():
    w = trapezoid(camber=0.04, camber_position=0.4)  # NACA 44xx
    m, p = 0.04, 0.4
    z = lambda x: np.where(x < p, m / p**2 * (2 * p * x - x**2), m / (1 - p) ** 2 * (1 - 2 * p + 2 * p * x - x**2))
    xc = (np.arange(4) + 0.75) / 4
    h = 1e-6
    np.testing.assert_allclose(A(surface_mesh(w).camber_slope)[:, 0], np.arctan((z(xc + h) - z(xc - h)) / (2 * h)),
                               atol=1e-9)
    np.testing.assert_array_equal(A(surface_mesh(trapezoid()).camber_slope), 0.0)
    assert naca_camber_slope(0.1, 0.04, 0.4) > 0  # rises toward the maximum (VLM sign convention)


# ------------------------------------------------------------------- elastic axis


def test_elastic_axis_lies_midway_between_the_spars():
    spars = (dict(front_spar=0.12, rear_spar=0.62, tip_front_spar=0.16, tip_rear_spar=0.6),
             dict(front_spar=0.16, rear_spar=0.6, tip_front_spar=0.25, tip_rear_spar=0.65))
    w = cranked(twist=(3 * DEG, 0.0, -2 * DEG), spars=spars)
    v = verts(w)
    for k in (1, 4):
        ax = jax.tree_util.tree_map(A, elastic_axis(w, strips_per_element=k))
        le, te = v[0], v[-1]
        # node stations: root, every k-th strip in each partition, the joint, the tip
        expected = {1: 9, 4: 4}[k]
        assert ax.nodes.shape == (expected, 3)
        # every node lies on its station's chord, between the spars, at their mean position
        j = ax.station_node_a[ax.station_weight == 0]
        st = np.nonzero(ax.station_weight == 0)[0]
        frac = np.einsum("jk,jk->j", ax.nodes[j] - le[st], te[st] - le[st]) / np.sum((te[st] - le[st]) ** 2, -1)
        off = ax.nodes[j] - (le[st] + frac[:, None] * (te[st] - le[st]))
        np.testing.assert_allclose(off, 0.0, atol=1e-12)
        eta_fs = np.interp(A(station_eta(w))[st], [0, 6 / 16.5, 1], [0.12, 0.16, 0.25])
        eta_rs = np.interp(A(station_eta(w))[st], [0, 6 / 16.5, 1], [0.62, 0.60, 0.65])
        np.testing.assert_allclose(frac, 0.5 * (eta_fs + eta_rs), rtol=1e-12)
        assert np.all((frac > eta_fs) & (frac < eta_rs))
        assert np.all((ax.front_spar < ax.rear_spar)) and np.allclose(ax.thickness_ratio, 0.12, rtol=1e-15)
    # section data at both element ends: the chords of the end stations, the spars
    # linear along the span
    flat = cranked(spars=spars)
    eta = A(station_eta(w))
    c = np.interp(eta, [0, 6 / 16.5, 1], [6.0, 3.8, 1.5])
    ends = np.stack([c[:-1], c[1:]], axis=1)
    np.testing.assert_allclose(A(elastic_axis(flat).chord), ends, rtol=1e-13)
    cw = np.linalg.norm(v[-1] - v[0], axis=-1)  # twisted: the mesh stations' chords (ruled surface)
    np.testing.assert_allclose(A(elastic_axis(w).chord), np.stack([cw[:-1], cw[1:]], axis=1), rtol=1e-13)
    np.testing.assert_allclose(A(elastic_axis(w).chord), ends, rtol=1e-3)
    fs = np.interp(eta, [0, 6 / 16.5, 1], [0.12, 0.16, 0.25])
    np.testing.assert_allclose(A(elastic_axis(w).front_spar), np.stack([fs[:-1], fs[1:]], axis=1), rtol=1e-12)


def test_element_frames_follow_the_stiffness_convention():
    w = trapezoid(10.0, 3.0, 1.2, 30 * DEG, 6 * DEG, twist=(4 * DEG, -2 * DEG))
    ax = elastic_axis(w)
    F = A(element_frames(ax))
    np.testing.assert_allclose(np.einsum("eij,ekj->eik", F, F), np.broadcast_to(np.eye(3), F.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(F), 1.0, rtol=1e-14)
    np.testing.assert_allclose(F[:, 2], ax.up, atol=1e-15)  # up already orthogonal to the element
    assert np.all(F[:, 1, 0] < -0.8)  # e2 toward the leading edge
    assert np.all(F[:, 2, 2] > 0.9)  # e3 up
    # root element: twist 4 deg nose up tilts the wing normal aft (x) by about 4 deg
    assert 2 * DEG < np.arcsin(F[0, 2, 0]) < 4 * DEG
    np.testing.assert_allclose(A(element_frames(elastic_axis(fin(0.0))))[:, 2], np.tile([0.0, -1.0, 0.0], (5, 1)),
                               atol=1e-15)


def test_rigid_beam_motion_moves_the_mesh_rigidly_through_the_map():
    w = cranked(sweep=(20 * DEG, 30 * DEG), dihedral=(0.0, 5 * DEG))
    mesh = surface_mesh(w)
    ax = elastic_axis(w, strips_per_element=4)
    psi = np.array([0.2, -0.3, 0.1])
    R = rotation(psi)
    t = np.array([0.5, -1.0, 2.0])
    nodes = A(ax.nodes)
    u = nodes @ R.T + t - nodes
    q = np.concatenate([u, np.broadcast_to(psi, u.shape)], axis=1)
    moved = A(deform_mesh(mesh, q, mesh_beam_map(ax)).vertices)
    np.testing.assert_allclose(moved, A(mesh.vertices) @ R.T + t, atol=1e-12)


@pytest.mark.parametrize("k, full_span", [(1, False), (4, False), (2, True)])
def test_strips_map_to_the_element_under_them(k, full_span):
    w = controlled_wing() if full_span else cranked(sweep=(20 * DEG, 30 * DEG), dihedral=(0.0, 5 * DEG))
    ax = jax.tree_util.tree_map(A, elastic_axis(w, k, full_span=full_span))
    # the strip's point on the beam is the mean of its two stations' points (all linear in t)
    x = (1 - ax.strip_weight[:, None]) * ax.nodes[ax.strip_node_a] + ax.strip_weight[:, None] * ax.nodes[ax.strip_node_b]
    np.testing.assert_allclose(x, 0.5 * (ax.station_axis_points[:-1] + ax.station_axis_points[1:]), atol=1e-12)
    e = ax.strip_element
    assert np.all(np.sort([ax.strip_node_a, ax.strip_node_b], axis=0) == [e, e + 1])
    assert np.all((ax.strip_weight > 0) & (ax.strip_weight < 1))
    if k == 1 and not full_span:
        np.testing.assert_array_equal(e, np.arange(8))
        np.testing.assert_allclose(ax.strip_weight, 0.5, rtol=1e-15)


def test_full_span_axis_is_the_mirror_of_the_half_axis():
    w = controlled_wing()
    half, full = elastic_axis(w, 2), elastic_axis(w, 2, full_span=True)
    fmap = mesh_beam_map(full)
    half, full = (jax.tree_util.tree_map(A, a) for a in (half, full))
    m = half.nodes.shape[0] - 1
    assert full.root_node == m
    np.testing.assert_array_equal(full.nodes[m:], half.nodes)
    np.testing.assert_array_equal(full.nodes[:m + 1], (half.nodes * np.array([1, -1, 1]))[::-1])
    np.testing.assert_array_equal(full.up[:m], (half.up * np.array([1, -1, 1]))[::-1])
    F = A(element_frames(jax.tree_util.tree_map(jnp.asarray, full)))
    assert np.all(F[:, 1, 0] < -0.8) and np.all(F[:, 2, 2] > 0.9)  # e2 forward, e3 up on both sides
    # the map and the full-span mesh agree: a rigid motion moves the mesh rigidly
    mesh = surface_mesh(w, full_span=True)
    psi = np.array([0.1, 0.2, -0.3])
    R = rotation(psi)
    u = full.nodes @ R.T - full.nodes
    q = np.concatenate([u, np.broadcast_to(psi, u.shape)], axis=1)
    np.testing.assert_allclose(A(deform_mesh(mesh, q, fmap).vertices), A(mesh.vertices) @ R.T, atol=1e-12)
    np.testing.assert_allclose(A(strip_points(mesh))[6:], A(strip_points(surface_mesh(w))), atol=0)


# --------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize("change, field", [
    (dict(root_chord=0.0), "partition 0: root_chord"),
    (dict(tip_chord=-1.0), "partition 0: tip_chord"),
    (dict(span=0.0), "partition 0: span"),
    (dict(root_thickness_ratio=0.45), "partition 0: root_thickness_ratio"),
    (dict(tip_thickness_ratio=0.0), "partition 0: tip_thickness_ratio"),
    (dict(front_spar=0.7, rear_spar=0.6), "partition 0: root_front_spar"),
    (dict(rear_spar=1.2), "partition 0: root_rear_spar"),
    (dict(front_spar=-0.1), "partition 0: root_front_spar"),
    (dict(tip_front_spar=0.7), "partition 0: tip_front_spar"),
    (dict(n_span=0), "partition 0: n_span"),
    (dict(sweep=np.pi / 2), "partition 0: sweep"),
])
def test_bad_partition_inputs_name_the_surface_partition_and_field(change, field):
    kw = dict(span=10.0, root_chord=3.0, tip_chord=1.0) | change
    with pytest.raises(JaxwingInputError, match=f"surface 'htp' {field}"):
        LiftingSurface("htp", [0, 0, 0], [Partition(**kw)])


def test_bad_surface_inputs():
    p = Partition(10.0, 3.0, 1.0)
    with pytest.raises(JaxwingInputError, match="partition 1: root_chord"):
        LiftingSurface("w", [0, 0, 0], [p, Partition(5.0, 1.5, 1.0)])
    with pytest.raises(JaxwingInputError, match="n_chord"):
        LiftingSurface("w", [0, 0, 0], [p], n_chord=0)
    with pytest.raises(JaxwingInputError, match="span_spacing"):
        LiftingSurface("w", [0, 0, 0], [p], span_spacing="tanh")
    with pytest.raises(JaxwingInputError, match="root_leading_edge"):
        LiftingSurface("w", [0, 0], [p])
    with pytest.raises(JaxwingInputError, match="partitions"):
        LiftingSurface("w", [0, 0, 0], [])
    with pytest.raises(JaxwingInputError, match="control 'ail': eta_start"):
        LiftingSurface("w", [0, 0, 0], [p], controls=[ControlSurface("ail", 0.8, 0.7)])
    with pytest.raises(JaxwingInputError, match="control 'ail': hinge"):
        LiftingSurface("w", [0, 0, 0], [p], controls=[ControlSurface("ail", 0.6, 0.9, hinge=1.0)])
    with pytest.raises(JaxwingInputError, match="overlaps control 'flap'"):
        LiftingSurface("w", [0, 0, 0], [p], controls=[ControlSurface("flap", 0.1, 0.65),
                                                      ControlSurface("ail", 0.6, 0.9, index=1)])
    with pytest.raises(JaxwingInputError, match="camber_position"):
        LiftingSurface("w", [0, 0, 0], [p], camber=0.02, camber_position=0.0)
    with pytest.raises(JaxwingInputError, match="n_span"):
        Partition(10.0, 3.0, n_span=2.5)
    with pytest.raises(JaxwingInputError, match="strips_per_element"):
        elastic_axis(LiftingSurface("w", [0, 0, 0], [p]), strips_per_element=0)


# ---------------------------------------------------------------------- gradients


def _cranked(x):
    """Cranked wing from the design vector x = (root chord, kink chord, tip chord,
    inner sweep, outer sweep, root twist, kink twist, tip twist, outer dihedral)."""
    return cranked(c=x[0:3], sweep=x[3:5], dihedral=(5 * DEG, x[8]), twist=x[5:8])


X0 = np.array([6.0, 3.8, 1.5, 25 * DEG, 28 * DEG, 3 * DEG, 0.5 * DEG, -2 * DEG, 7 * DEG])


@pytest.mark.parametrize("name, fn", [
    ("area", lambda x: planform(_cranked(x)).area),
    ("mac", lambda x: planform(_cranked(x)).mean_aerodynamic_chord),
    ("mac x", lambda x: planform(_cranked(x)).mac_leading_edge[0]),
    ("aspect ratio", lambda x: planform(_cranked(x)).aspect_ratio),
])
def test_planform_gradients_match_finite_differences(name, fn):
    g = A(jax.jit(jax.grad(fn))(jnp.asarray(X0)))
    fd = central_fd(jax.jit(fn), X0, 1e-6)
    assert rel_err(g, fd) < 1e-6, name
    if name == "area":
        np.testing.assert_allclose(g[[0, 1, 2]], [6.0, 16.5, 10.5], rtol=1e-12)  # dS/dc = b_k (both halves)
        np.testing.assert_allclose(g[3:], 0.0, atol=1e-12)  # sweep and twist do not change the area


def test_mesh_and_axis_gradients_match_finite_differences():
    rng = np.random.default_rng(0)
    w_mesh, w_up = rng.normal(size=(5, 9, 3)), rng.normal(size=(8, 3))

    def f(x, which):  # a random functional of the mesh vertices, or of the beam line
        if which == "mesh":
            return jnp.sum(w_mesh * surface_mesh(_cranked(x)).vertices)
        ax = elastic_axis(_cranked(x))
        return jnp.sum(w_up * ax.up) + jnp.sum(ax.nodes[:, 0] * ax.nodes[:, 2]) + jnp.sum(ax.chord**2)

    for which in ("mesh", "axis"):
        fj = jax.jit(lambda x: f(x, which))
        g = A(jax.jit(jax.grad(lambda x: f(x, which)))(jnp.asarray(X0)))
        fd = central_fd(fj, X0, 1e-6)
        assert rel_err(g, fd) < 1e-6, which
        assert np.all(np.abs(g[[0, 3, 5]]) > 1e-3)  # chord, sweep and twist do act


def test_geometry_runs_under_jit_and_vmap():
    mesh_of = jax.jit(lambda x: surface_mesh(_cranked(x), full_span=True).vertices)
    xs = jnp.stack([jnp.asarray(X0), jnp.asarray(X0) * 1.01])
    np.testing.assert_allclose(A(jax.vmap(mesh_of)(xs))[0], verts(_cranked(X0), full_span=True), atol=1e-13)
    # a design that is not valid: caught at construction outside jit, at run time inside
    bad = X0 * np.array([-1] + [1] * 8)
    with pytest.raises(JaxwingInputError, match="partition 0: root_chord"):
        _cranked(bad)
    with pytest.raises(Exception, match="chord is not positive"):
        jax.block_until_ready(mesh_of(jnp.asarray(bad)))
    # eqx.tree_at skips the construction checks: a concrete surface is checked again on
    # the host before the jitted geometry (which then traces without its guards), a
    # traced one by the guards at run time
    swap = lambda v: eqx.tree_at(lambda s: s.partitions[1].tip_rear_spar, _cranked(X0), v)  # noqa: E731
    with pytest.raises(JaxwingInputError, match="partition 1: tip_front_spar: must lie ahead of tip_rear_spar"):
        elastic_axis(swap(jnp.asarray(0.1)))
    with pytest.raises(JaxwingInputError, match="partition 1: tip_front_spar: must lie ahead of tip_rear_spar"):
        surface_mesh(swap(jnp.asarray(0.1)))
    with pytest.raises(Exception, match="front_spar < rear_spar"):
        jax.block_until_ready(jax.jit(lambda v: elastic_axis(swap(v)).nodes)(jnp.asarray(0.1)))
    same = swap(_cranked(X0).partitions[1].tip_rear_spar)  # unchanged: the host check lets it through
    np.testing.assert_allclose(A(elastic_axis(same).nodes), A(elastic_axis(_cranked(X0)).nodes), rtol=1e-15)


# ------------------------------------------------------------------ aircraft files


@pytest.mark.parametrize("name", ["a320_200", "box_wing", "c_wing"])  # planar cranked, box-wing loop + fin, C-wing
def test_fleet_surfaces_match_the_definition_files(name):
    """The aircraft parser computes its own quarter-chord line and projected area
    (plain Python, `jaxwing.aircraft`): the geometry must agree with it."""
    from jaxwing.aircraft import load_aircraft

    ac = load_aircraft(name)
    surfaces = lifting_surfaces(ac)
    assert [c.index for s in surfaces for c in s.controls] == list(range(len(ac.controls)))
    summary = jax.jit(lambda s: (sections(s).quarter_chord, planform(s).projected_area, planform(s).span))
    for s, d in zip(surfaces, ac.surfaces):
        qc, area, span = map(A, summary(s))
        np.testing.assert_allclose(qc, np.array(d.quarter_chord_points()), atol=1e-9)
        np.testing.assert_allclose(area, d.projected_area_m2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(span, (2 if d.symmetric else 1) * d.span_m, rtol=1e-14)


def test_box_wing_file_meshes_as_one_nonplanar_surface():
    from jaxwing.aircraft import load_aircraft

    wing = lifting_surfaces(load_aircraft("box_wing"))[0]
    v = verts(wing)
    # (the file's rear wing ends 0.363 m short of y = 0: reported to the file's owner)
    assert np.all(np.isfinite(v)) and np.all(np.linalg.norm(np.diff(v, axis=1), axis=-1) > 0)
    ax = elastic_axis(wing)
    assert np.all(A(ax.element_lengths) > 0)
