"""The structural line of a lifting surface: beam nodes on the elastic axis, element
frames and wingbox section data, and how the aerodynamic mesh rides on the beam.

Elastic axis. The wingbox is the rectangle between the front and rear spar, symmetric
about the chord line (seed Fig. 7, with the mesh's flat chord line as mid-height), so
its shear centre lies midway between the spars at mid box height: at every spanwise
station the axis point is LE + e (TE - LE), e = (front_spar + rear_spar) / 2, on the
(twisted) chord of the mesh station. Spar positions vary linearly inside a partition;
where they jump at a joint, the joint node takes the mean of both sides.

Discretisation (a choice, `strips_per_element`, default 1): beam nodes sit on every
k-th spanwise station of the aerodynamic mesh inside each partition and always on the
partition joints (so a kinked axis is never cut; the last element of a partition may
cover fewer strips). The default is one element per aero strip: the nodes then sit
exactly on the mesh stations, so the displacement transfer needs no interpolation and
the load transfer no smearing, and a beam chain of ns elements (block-tridiagonal
solve) costs far less than the VLM on the same ns strips, so coarsening rarely pays.
Stations between nodes are interpolated linearly in the station parameter t (the
`MeshBeamMap` below, used by `jaxwing.coupling.transfer`); their axis points lie on the straight
element, so a rigid beam motion moves the mesh rigidly.

Element frames follow `jaxwing.structures.stiffness`: e1 along the element, e3 "up" =
the wing-plane normal unit(d x e1), d the twisted chord direction at the element
mid-station (so it carries sweep, dihedral and twist), e2 = e3 x e1 (toward the
leading edge). Section data (chord, t/c, spar positions) are taken at the element's
two end stations, on the element's own side of a partition joint, shape (n_elem, 2):
every quantity varies linearly along an element (exactly so inside a partition, whose
planform is linear), and a jump at a joint stays a jump between two elements.
"""

from __future__ import annotations

import contextlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import JaxwingInputError, leading_message, run_time_check, trusted_inputs
from jaxwing.geometry.mesh import _MIRROR, span_stations, station_edges
from jaxwing.geometry.planform import LiftingSurface, checked_on_host, sections


class ElasticAxis(eqx.Module):
    """Beam line of one surface (half, or left tip to right tip with `full_span`).

    Attributes:
        nodes: (n_nodes, 3) m, on the elastic axis, root to tip (left tip to right tip).
        up: (n_elem, 3) unit wing-plane normals, orthogonal to their element (local e3).
        chord: (n_elem, 2) m, chord at the element's first and second end station.
        thickness_ratio: (n_elem, 2) t/c at the two end stations.
        front_spar, rear_spar: (n_elem, 2) chord fractions at the two end stations.
        station_node_a, station_node_b: (ns+1,) int, beam nodes each mesh station is
            interpolated between (equal where the station sits on a node).
        station_weight: (ns+1,) weight of `station_node_b`, in [0, 1].
        station_axis_points: (ns+1, 3) m, the station's point on the beam line.
        strip_element: (ns,) int, the element each aero strip lies on (a strip never
            straddles two elements).
        strip_node_a, strip_node_b, strip_weight: (ns,) the strip's mid-station on
            that element: nodes and weight of `strip_node_b` (for methods that move
            strip loads straight to the beam; `jaxwing.coupling.transfer` goes through
            the stations instead).
        root_node: static, index of the root node (clamp it): 0, or the middle node of
            a full-span axis.
    """

    nodes: Float[Array, "n 3"]
    up: Float[Array, "e 3"]
    chord: Float[Array, "e 2"]
    thickness_ratio: Float[Array, "e 2"]
    front_spar: Float[Array, "e 2"]
    rear_spar: Float[Array, "e 2"]
    station_node_a: Int[Array, " ns1"]
    station_node_b: Int[Array, " ns1"]
    station_weight: Float[Array, " ns1"]
    station_axis_points: Float[Array, "ns1 3"]
    strip_element: Int[Array, " ns"]
    strip_node_a: Int[Array, " ns"]
    strip_node_b: Int[Array, " ns"]
    strip_weight: Float[Array, " ns"]
    root_node: int = eqx.field(static=True)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[0] - 1

    @property
    def element_lengths(self) -> Float[Array, " e"]:
        """(n_elem,) m."""
        return jnp.linalg.norm(self.nodes[1:] - self.nodes[:-1], axis=-1)

    @property
    def box_height(self) -> Float[Array, "e 2"]:
        """(n_elem, 2) m, wingbox height t/c * chord at both element ends (the thickness
        at the spars is not reduced: the seed's rectangular box)."""
        return self.thickness_ratio * self.chord

    @property
    def box_width(self) -> Float[Array, "e 2"]:
        """(n_elem, 2) m, distance between the spars, (rear - front) * chord."""
        return (self.rear_spar - self.front_spar) * self.chord


def _structure(surface: LiftingSurface, k: int):
    """Static index structure: node stations, and per station (element, node_a/b, t_a, t_b)."""
    part, t = span_stations(surface)
    node_st = [0]
    offset = 0
    for p in surface.partitions:
        local = list(range(k, p.n_span, k)) + [p.n_span]
        node_st += [offset + m for m in local]
        offset += p.n_span
    node_st = np.asarray(node_st)
    ns = len(part) - 1
    # element e spans stations node_st[e] .. node_st[e+1] (inside one partition)
    elem_of_station = np.searchsorted(node_st, np.arange(ns + 1), side="right") - 1
    elem_of_station = np.clip(elem_of_station, 0, len(node_st) - 2)
    return part, t, node_st, elem_of_station


@leading_message()
def elastic_axis(surface: LiftingSurface, strips_per_element: int = 1, full_span: bool = False) -> ElasticAxis:
    """The beam line of a surface (see the module docstring).

    Args:
        surface: the lifting surface.
        strips_per_element: static, aero strips per beam element (>= 1).
        full_span: static; for a symmetric surface, the axis from the left tip to the
            right tip matching `surface_mesh(surface, full_span=True)` (mirror image of
            the half axis, sharing the root node `root_node`).
    """
    k = strips_per_element
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise JaxwingInputError(f"strips_per_element: must be an int >= 1, got {k!r}")
    return _elastic_axis(surface, int(k), bool(full_span), checked_on_host(surface))


@eqx.filter_jit
def _elastic_axis(surface: LiftingSurface, k: int, full_span: bool, trusted: bool) -> ElasticAxis:
    """`trusted` (static): the surface was checked on the host (`checked_on_host`) and
    is traced under `trusted_inputs()`; it keys the compilation apart from a traced
    surface's, which keeps its run-time guards."""
    with trusted_inputs() if trusted else contextlib.nullcontext():
        return _axis(surface, k, full_span)


def _axis(surface: LiftingSurface, k: int, full_span: bool) -> ElasticAxis:
    part, t, node_st, elem_st = _structure(surface, k)
    parts = surface.partitions
    lerp = lambda name_r, name_t, pk, tt: (1.0 - tt) * jnp.stack([getattr(p, name_r) for p in parts])[pk] \
        + tt * jnp.stack([getattr(p, name_t) for p in parts])[pk]
    tj = jnp.asarray(t)

    # Axis fraction at every station; at joints the mean of the two sides.
    def axis_fraction(pk, tt):
        return 0.5 * (lerp("root_front_spar", "tip_front_spar", pk, tt) + lerp("root_rear_spar", "tip_rear_spar", pk, tt))

    e = axis_fraction(part, tj)
    joints = np.nonzero((t == 1.0) & (part < len(parts) - 1))[0]
    if joints.size:
        e_out = axis_fraction(part[joints] + 1, jnp.zeros(joints.size))
        e = e.at[joints].set(0.5 * (e[joints] + e_out))
    le, te = station_edges(surface)
    axis_pts = le + e[:, None] * (te - le)
    nodes = axis_pts[node_st]
    spar = lambda end, which: jnp.stack([getattr(p, f"{end}_{which}_spar") for p in parts])
    bad = jnp.zeros((), bool)
    for end in ("root", "tip"):
        f, r = spar(end, "front"), spar(end, "rear")
        bad = bad | jnp.any(f < 0) | jnp.any(r > 1) | jnp.any(f >= r)
    nodes = run_time_check(nodes, bad, f"surface {surface.name!r}: spar positions must satisfy "
                                     f"0 <= front_spar < rear_spar <= 1")

    # Element ends and mid-station, in the element's partition (t of a joint end is 1).
    ea, eb = node_st[:-1], node_st[1:]
    pe = part[eb]
    ta = np.where(part[ea] == pe, t[ea], 0.0)
    tb = t[eb]
    sec = sections(surface)

    def chord_at(tt):
        tt = jnp.asarray(tt)[:, None]
        le_e = (1.0 - tt) * sec.leading_edge[pe] + tt * sec.leading_edge[pe + 1]
        te_e = (1.0 - tt) * sec.trailing_edge[pe] + tt * sec.trailing_edge[pe + 1]
        return te_e - le_e

    chord_vec = chord_at(0.5 * (ta + tb))  # mid-station: the element's "up" direction
    e1 = nodes[1:] - nodes[:-1]
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    up = jnp.cross(chord_vec / jnp.linalg.norm(chord_vec, axis=-1, keepdims=True), e1)
    up = up / jnp.linalg.norm(up, axis=-1, keepdims=True)
    ends = lambda f: jnp.stack([f(jnp.asarray(ta)), f(jnp.asarray(tb))], axis=-1)  # noqa: E731
    chord = ends(lambda tt: jnp.linalg.norm(chord_at(tt), axis=-1))
    tc = ends(lambda tt: lerp("root_thickness_ratio", "tip_thickness_ratio", pe, tt))
    fs = ends(lambda tt: lerp("root_front_spar", "tip_front_spar", pe, tt))
    rs = ends(lambda tt: lerp("root_rear_spar", "tip_rear_spar", pe, tt))

    # Stations -> nodes.
    ns1 = len(part)
    on_node = np.isin(np.arange(ns1), node_st)
    a = elem_st
    b = elem_st + 1
    t_a = np.where(part[node_st[a]] == part, t[node_st[a]], 0.0)
    t_b = t[node_st[b]]
    w = np.where(on_node, 0.0, (t - t_a) / np.where(on_node, 1.0, t_b - t_a))
    node_of = {s: i for i, s in enumerate(node_st)}
    a = np.where(on_node, [node_of.get(s, -1) for s in range(ns1)], a)
    b = np.where(on_node, a, b)
    wj = jnp.asarray(w)[:, None]
    st_pts = (1.0 - wj) * nodes[a] + wj * nodes[b]

    # Strips -> elements: strip j (stations j, j+1) lies in partition part[j+1].
    se = elem_st[:-1]
    ps = part[1:]
    t_lo = np.where(part[:-1] == ps, t[:-1], 0.0)
    t_e0 = np.where(part[node_st[se]] == ps, t[node_st[se]], 0.0)
    sw = (0.5 * (t_lo + t[1:]) - t_e0) / (t[node_st[se + 1]] - t_e0)
    strips = (se, se, se + 1, sw)

    if not (full_span and surface.symmetric):
        return ElasticAxis(nodes, up, chord, tc, fs, rs, jnp.asarray(a), jnp.asarray(b), jnp.asarray(w), st_pts,
                           *map(jnp.asarray, strips), 0)

    n = nodes.shape[0]  # half-axis nodes; full axis: left n-1 mirrored, then the half
    m = n - 1
    nodes_f = jnp.concatenate([(nodes * _MIRROR)[::-1][:-1], nodes])
    flip = lambda x: jnp.concatenate([x[::-1, ::-1], x])  # left elements run tip to root
    up_f = jnp.concatenate([(up * _MIRROR)[::-1], up])
    # Left station j (0..ns-1) is half station ns - j; half node i is full node m - i (left), m + i (right).
    a_l, b_l = (m - a)[::-1][:-1], (m - b)[::-1][:-1]
    w_l = w[::-1][:-1]
    sa = np.concatenate([a_l, m + a])
    sb = np.concatenate([b_l, m + b])
    sw_f = np.concatenate([w_l, w])
    pts_f = jnp.concatenate([(st_pts * _MIRROR)[::-1][:-1], st_pts])
    # Left strip j is half strip ns-1-j; half element e is full element m-1-e (left), m+e (right).
    strips_f = (np.concatenate([(m - 1 - se)[::-1], m + se]), np.concatenate([(m - se)[::-1], m + se]),
                np.concatenate([(m - se - 1)[::-1], m + se + 1]), np.concatenate([sw[::-1], sw]))
    return ElasticAxis(nodes_f, up_f, flip(chord), flip(tc), flip(fs), flip(rs), jnp.asarray(sa), jnp.asarray(sb),
                       jnp.asarray(sw_f), pts_f, *map(jnp.asarray, strips_f), m)


@jax.jit
def element_frames(axis: ElasticAxis) -> Float[Array, "e 3 3"]:
    """(n_elem, 3, 3) rows e1, e2, e3 of each element's local frame (right-handed)."""
    e1 = axis.nodes[1:] - axis.nodes[:-1]
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    e3 = axis.up - jnp.sum(axis.up * e1, axis=-1, keepdims=True) * e1
    e3 = e3 / jnp.linalg.norm(e3, axis=-1, keepdims=True)
    e2 = jnp.cross(e3, e1)
    return jnp.stack([e1, e2, e3], axis=1)


class MeshBeamMap(eqx.Module):
    """How one surface mesh rides on the beam model.

    Attributes (one entry per spanwise vertex station, shape (ns+1,)):
        node_a, node_b: beam node indices the station is interpolated between.
        weight: interpolation weight of `node_b` in [0, 1].
        axis_points: (ns+1, 3) elastic-axis point of each station on the undeformed
            structure, m.
    """

    node_a: Int[Array, " ns1"]
    node_b: Int[Array, " ns1"]
    weight: Float[Array, " ns1"]
    axis_points: Float[Array, "ns1 3"]


def mesh_beam_map(axis: ElasticAxis, node_offset: int = 0) -> MeshBeamMap:
    """The `MeshBeamMap` of the surface's mesh on this beam; `node_offset`: index of
    the axis's first node in the assembled structural model."""
    return MeshBeamMap(axis.station_node_a + node_offset, axis.station_node_b + node_offset,
                       axis.station_weight, axis.station_axis_points)
