"""Mesh coupling: beam displacements move the aerodynamic mesh, aerodynamic loads go
back to the beam (seed section 2.4.1, eqs. 82-84, generalised to large rotations).

Each spanwise vertex station j of a surface mesh (the chordwise line of vertices
`mesh.vertices[:, j]`) is a rigid section carried by the beam: it follows the
displacement u_j and rotation R_j = exp(psi_j) of its elastic-axis point, both linearly
interpolated between two beam nodes (`MeshBeamMap`). A vertex v of the undeformed
mesh moves to

    v' = x_j + u_j + R_j (v - x_j),           x_j: elastic-axis point of station j.

Loads go back by the transpose of the same map, so the transfer is conservative by
construction: the virtual work of the nodal loads equals that of the aerodynamic
loads for every virtual displacement. An `AeroLoads` strip load (force F and moment M
about the midpoint of the strip's quarter-chord line) is split statically exactly
into halves at the quarter-chord points c_j, c_{j+1} of its two edge stations (the
strip point is their midpoint); the nodal generalised forces are then the vector-
Jacobian product of the station kinematics (c_j(q), R_j(q)) with (F, M), which also
produces the eccentricity moment (c - x) x F of seed eq. 84 and, for psi != 0, the
rotation-vector conjugate T(psi)^T M that the beam's energy formulation needs.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxwing.aerodynamics.interface import SurfaceMesh
from jaxwing.geometry.elastic_axis import MeshBeamMap
from jaxwing.structures.rotations import apply, exp_so3, skew


def station_states(q: Float[Array, "n_nodes 6"], bmap: MeshBeamMap) -> Float[Array, "ns1 6"]:
    """[u (m), psi (rad)] of every vertex station, linearly interpolated between its two
    beam nodes (linear in q)."""
    w = bmap.weight[:, None]
    return (1.0 - w) * q[bmap.node_a] + w * q[bmap.node_b]


def _station_motion(s: Float[Array, "ns1 6"]):
    """Station displacements (ns+1, 3) and rotation matrices (ns+1, 3, 3)."""
    return s[:, :3], jax.vmap(exp_so3)(s[:, 3:])


def deform_mesh(mesh: SurfaceMesh, q: Float[Array, "n_nodes 6"], bmap: MeshBeamMap) -> SurfaceMesh:
    """The mesh displaced and rotated with the beam state q = [u, psi] per node (m, rad)."""
    return deform_stations(mesh, station_states(q, bmap), bmap)


def deform_stations(mesh: SurfaceMesh, s: Float[Array, "ns1 6"], bmap: MeshBeamMap) -> SurfaceMesh:
    """The mesh with every vertex station j moved rigidly by its state s_j = [u, psi]."""
    u, R = _station_motion(s)
    x = bmap.axis_points
    rel = mesh.vertices - x[None]  # (nc+1, ns+1, 3)
    moved = x[None] + u[None] + apply(R[None], rel)
    return eqx.tree_at(lambda m: m.vertices, mesh, moved)


def quarter_chord_points(vertices: Float[Array, "nc1 ns1 3"]) -> Float[Array, "ns1 3"]:
    """Quarter-chord point of each vertex station: LE + (TE - LE) / 4, m."""
    return 0.75 * vertices[0] + 0.25 * vertices[-1]


def _station_loads(strip_forces, strip_moments):
    """Split strip loads (ns, 3) into station loads (ns+1, 3): half to each edge."""
    pad = jnp.zeros((1, 3), strip_forces.dtype)
    half_f = 0.5 * strip_forces
    half_m = 0.5 * strip_moments
    F = jnp.concatenate([half_f, pad]) + jnp.concatenate([pad, half_f])
    M = jnp.concatenate([half_m, pad]) + jnp.concatenate([pad, half_m])
    return F, M


def station_loads(
    mesh: SurfaceMesh,
    s: Float[Array, "ns1 6"],
    bmap: MeshBeamMap,
    strip_forces: Float[Array, "ns 3"],
    strip_moments: Float[Array, "ns 3"],
) -> Float[Array, "ns1 6"]:
    """Generalised loads conjugate to the station states s (see `nodal_loads`); station
    j's depend on s_j and the loads of the strips either side of it only."""
    c0 = quarter_chord_points(mesh.vertices)

    def kinematics(s):
        u, R = _station_motion(s)
        x = bmap.axis_points
        c = x + u + apply(R, c0 - x)
        return c, R

    (c, R), vjp = jax.vjp(kinematics, s)
    F, M = _station_loads(strip_forces, strip_moments)
    # <1/2 skew(M) R, dR>_F = M . dtheta for dR = skew(dtheta) R.
    R_cot = 0.5 * jnp.sum(jax.vmap(skew)(M)[:, :, :, None] * R[:, None], axis=2)  # skew(M) @ R, see `apply`
    (g,) = vjp((F, R_cot))
    return g


def nodal_loads(
    mesh: SurfaceMesh,
    q: Float[Array, "n_nodes 6"],
    bmap: MeshBeamMap,
    strip_forces: Float[Array, "ns 3"],
    strip_moments: Float[Array, "ns 3"],
) -> Float[Array, "n_nodes 6"]:
    """Generalised nodal loads (conjugate to q = [u, psi]: N and N m) equivalent to the
    strip loads of one surface acting on the mesh deformed by q.

    `mesh` is the undeformed mesh; the strip loads are those computed on
    `deform_mesh(mesh, q, bmap)`, with moments about the strip quarter-chord midpoints.
    The station loads go to the nodes by the transpose of the interpolation.
    """
    s, vjp = jax.vjp(lambda q: station_states(q, bmap), q)
    (f,) = vjp(station_loads(mesh, s, bmap, strip_forces, strip_moments))
    return f


def twist_sections(mesh: SurfaceMesh, bmap: MeshBeamMap, twist: Float[Array, " ns1"]) -> SurfaceMesh:
    """The mesh with every vertex station j rotated rigidly by `twist[j]` (rad) about
    the local tangent of the station line (`bmap.axis_points`, in the direction of
    increasing station index) through its elastic-axis point: an added jig twist,
    nose-up positive for stations running toward +y (a right wing, or a full span from
    the left tip). A design variable of the aerodynamic shape only: the beam and its
    section frames stay as they are."""
    x = bmap.axis_points
    d = jnp.concatenate([x[1:2] - x[0:1], 0.5 * (x[2:] - x[:-2]), x[-1:] - x[-2:-1]])
    t = d / jnp.linalg.norm(d, axis=-1, keepdims=True)
    R = jax.vmap(exp_so3)(twist[:, None] * t)
    moved = x[None] + apply(R[None], mesh.vertices - x[None])
    return eqx.tree_at(lambda m: m.vertices, mesh, moved)
