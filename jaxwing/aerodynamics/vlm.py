"""Vortex lattice method (VLM): horseshoe vortices on panel quarter-chord lines.

One horseshoe per panel (TORNADO-style "sling"): the bound segment lies on the panel's
quarter-chord line, its two trailing legs run along the panel side edges (through the
quarter-chord points of the panels behind it) to the trailing edge and from there to
infinity along the wake direction (the freestream, or body x). On a flat mesh with
streamwise edges and a body-x wake this is the classical horseshoe of Bertin & Smith or
Katz & Plotkin; on a cambered, deflected or deformed mesh the legs stay on the surface.
The normal-wash boundary condition is enforced at the three-quarter-chord collocation
points; forces follow from the Kutta-Joukowski law on the bound segments, and the
induced drag from the Trefftz plane.

Conventions (`jaxwing.aerodynamics.interface`): body axes x aft, y right, z up; SI
units; angles in radians. Panel normals point "up" (the side from which positive
circulation along +spanwise lifts). The local normal is the geometric panel normal
rotated about the panel's spanwise (bound-vortex) axis by

    theta = control_gain * control_deflections[control_index] - camber_slope,

so a positive deflection (trailing edge down) and a negative camber slope (a surface
that falls toward the trailing edge) both raise the local incidence.

Compressibility: Prandtl-Glauert-Goethert. Influence velocities are computed on the
geometry stretched by 1/beta in x (beta = sqrt(1 - M^2)), and the x-component of the
induced velocity is divided by beta, which is the exact solution of the linearised
compressible potential equation for a given circulation. Valid for subsonic flow
without shocks: M >= 1 is refused always, M > `max_mach` (default 0.85) is refused
because the linear theory is no longer trustworthy (transonic flow); the dAEDalus
thesis (section 2.3.1) quotes good accuracy up to M = 0.7.

Angle of attack: the lattice is linear potential flow with no stall model (its lift
grows as sin alpha for ever: CL 5.8 at 80 deg on an AR-10 wing, where a real wing has
stalled near 15 deg). |alpha| above `max_alpha` (default 45 deg, the limit beyond
which the coupled trim counts a target as out of reach) is beyond the method's
validity: `solve` and `__call__` refuse it (`throw=True`, the default) or report it
as `VLMSolution.result` = `Status.beyond_validity` (`throw=False`; the coupled solve
reports it in its own status). Below it the lift is still the linear theory's: the
lifting line's airfoil model carries stall (`jaxwing.aerodynamics.lifting_line`).

Mirror images (`SurfaceMesh.symmetric`): the velocity of the mirror image of a vortex
system at a point P is R v(R P), R = diag(1, -1, 1), for a symmetric flow. The half
model therefore only represents symmetric flight states (no sideslip, no roll or yaw
rate, symmetric control deflections); asymmetric ones are refused.

Cost: the influence matrix is assembled over all panels of all surfaces at once,
in chunks of evaluation points (`lax.map` over chunks, each chunk rematerialised in the
backward pass so that memory stays at chunk size); the system is solved with one LU
factorisation (`jnp.linalg.solve`, whose JVP and VJP reuse the factors, transposed for
the adjoint).

Frozen influence (`VortexLattice.influence` -> `Influence`, then `solve(...,
influence=...)`): the linear-aeroelastic shortcut (NASTRAN SOL 144 style) for Newton
loops on deformed meshes. The horseshoe velocities are assembled once on a reference
(jig) geometry; each solve on a deformed mesh then forms A_ij = V_ij . n_i with the
deformed normals, solves with one LU and takes the Kutta-Joukowski forces with the
frozen midpoint velocities and the deformed dl, midpoints and strip points: no
assembly, and a forward-mode tangent costs O(N^2) (no tangent of the influence). On
its own mesh it reproduces the full solve to rounding. Accuracy on a deformed planar
jig (`tests/test_vlm_influence.py`): with the linear Kutta-Joukowski forces
(`near_field_induced=False`) and a body-axis wake the error is second order in the
out-of-plane deformation and the first derivatives at the jig are exact; with the
near-field forces (the default) the frozen midpoint velocities miss a first-order
term, and the derivatives at the jig differ by ~6e-4 relative (strip forces of a
bent and twisted AR-10 wing), the loads at a 1 m tip deflection of a 30 m span wing by
~1e-3.
"""

from __future__ import annotations

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import (
    JaxwingInputError, check_finite, check_positive, check_range, check_shape, leading_message, run_time_check,
    tied_checks,
)
from jaxwing._lapack import BATCHED_LAPACK_CAN_HANG, one_at_a_time
from jaxwing._status import BEYOND_VALIDITY, SUCCESSFUL
from jaxwing.aerodynamics import native, vlm_kernels
from jaxwing.aerodynamics.interface import (
    AeroLoads,
    FlightState,
    Reference,
    SurfaceMesh,
    freestream_velocity,
)

_MIRROR = np.array([1.0, -1.0, 1.0])
_TINY = 1e-12


def _unit(v):
    return v / jnp.sqrt(jnp.sum(v * v, axis=-1, keepdims=True) + _TINY**2)


# --------------------------------------------------------------------------- geometry


class PanelGeometry(eqx.Module):
    """Derived panel geometry of one surface, in physical (unstretched) coordinates, m.

    Attributes:
        edge_points: (nc+1, ns+1, 3) points of the vortex legs on the side edges: the
            quarter-chord point of panel row i on edge j for i < nc, and the trailing-edge
            vertex for i = nc.
        bound_a, bound_b: (nc, ns, 3) bound-vortex end points (edge j and edge j+1).
        midpoints: (nc, ns, 3) bound-vortex midpoints (Kutta-Joukowski force points).
        collocation: (nc, ns, 3) three-quarter-chord points, at mid-span of each panel
            or where `SurfaceMesh.collocation_span` puts them.
        normals: (nc, ns, 3) unit normals, tilted by camber and control deflection.
        areas: (nc, ns) panel areas, m^2.
    """

    edge_points: Float[Array, "nc1 ns1 3"]
    bound_a: Float[Array, "nc ns 3"]
    bound_b: Float[Array, "nc ns 3"]
    midpoints: Float[Array, "nc ns 3"]
    collocation: Float[Array, "nc ns 3"]
    normals: Float[Array, "nc ns 3"]
    areas: Float[Array, "nc ns"]


def panel_areas(vertices: Float[Array, "nc1 ns1 3"]) -> Float[Array, "nc ns"]:
    """Areas (m^2) of the quadrilateral panels: half the norm of the diagonals' cross product."""
    d1 = vertices[1:, 1:] - vertices[:-1, :-1]
    d2 = vertices[:-1, 1:] - vertices[1:, :-1]
    c = jnp.cross(d1, d2)
    return 0.5 * jnp.sqrt(jnp.sum(c * c, axis=-1))


def _panel_areas_np(P):
    c = np.cross(P[1:, 1:] - P[:-1, :-1], P[:-1, 1:] - P[1:, :-1])
    return 0.5 * np.sqrt(np.sum(c * c, axis=-1))


def panel_geometry(mesh: SurfaceMesh, deflections: Float[Array, " n_controls"]) -> PanelGeometry:
    """Quarter-chord vortex lines, collocation points and tilted normals of one surface."""
    P = mesh.vertices
    front, back = P[:-1], P[1:]
    qc = front + 0.25 * (back - front)  # (nc, ns+1, 3) on the side edges
    tc = front + 0.75 * (back - front)
    edge_points = jnp.concatenate([qc, P[-1:]], axis=0)
    a, b = qc[:, :-1], qc[:, 1:]
    mid = 0.5 * (a + b)
    if mesh.collocation_span is None:
        coll = 0.5 * (tc[:, :-1] + tc[:, 1:])
    else:  # at the spacing parameter's midpoints (`SurfaceMesh.collocation_span`)
        s = jnp.asarray(mesh.collocation_span)[None, :, None]
        coll = tc[:, :-1] + s * (tc[:, 1:] - tc[:, :-1])
    d1 = P[1:, 1:] - P[:-1, :-1]
    d2 = P[:-1, 1:] - P[1:, :-1]
    c = jnp.cross(d1, d2)
    areas = 0.5 * jnp.sqrt(jnp.sum(c * c, axis=-1))
    n = _unit(c)
    # Rotation axis: the spanwise (bound) direction made orthogonal to the normal.
    t = b - a
    t = _unit(t - jnp.sum(t * n, axis=-1, keepdims=True) * n)
    idx = mesh.control_index
    delta = jnp.where(idx >= 0, deflections[jnp.clip(idx, 0, deflections.shape[0] - 1)], 0.0)
    theta = mesh.control_gain * delta - mesh.camber_slope
    n = n * jnp.cos(theta)[..., None] + jnp.cross(t, n) * jnp.sin(theta)[..., None]
    return PanelGeometry(edge_points, a, b, mid, coll, n, areas)


# ------------------------------------------------------------------- induced velocity


def _split(x):
    return x[..., 0], x[..., 1], x[..., 2]


def _surface_field(X, W, g: PanelGeometry, stretch, wake_dir, core):
    """W . v, (C, nc*ns): the velocity induced at points X (C, 3) (stretched
    coordinates) by each unit horseshoe of one surface (no mirror image), projected on
    the directions W (C, 3) (applied to the stretched velocity components).

    The horseshoes share their filaments: the bound segments, the side-edge segments
    between lattice nodes and the semi-infinite wake legs are each evaluated once, and a
    trailing leg is the sum of the edge segments behind its node plus the wake leg.
    For points off the bound lines (collocation points); see `_surface_velocity` for
    the bound midpoints.
    """
    q = _split(g.edge_points * stretch)  # (nc+1, ns+1): the lattice nodes
    nc, ns = q[0].shape[0] - 1, q[0].shape[1] - 1
    P = tuple(x[:, None, None] for x in _split(X))  # (C, 1, 1)
    Wp = tuple(x[:, None, None] for x in _split(W))
    bound = vlm_kernels.segment_dot(P, tuple(x[None, :-1, :-1] for x in q), tuple(x[None, :-1, 1:] for x in q),
                                    Wp, core)  # (C, nc, ns)
    edges = vlm_kernels.segment_dot(P, tuple(x[None, :-1] for x in q), tuple(x[None, 1:] for x in q),
                                    Wp, core)  # (C, nc, ns+1): node (i, j) -> (i+1, j)
    leg = vlm_kernels.semi_infinite_dot(tuple(x[:, 0] for x in P), tuple(x[None, -1] for x in q),
                                        _split(wake_dir), tuple(x[:, 0] for x in Wp), core)  # (C, ns+1)
    legs = _trailing_legs(edges, leg)
    return (bound + legs[:, :, 1:] - legs[:, :, :-1]).reshape(X.shape[0], nc * ns)


@jax.custom_jvp
def _trailing_legs(edges, wake):
    """(C, nc, ns+1): the trailing leg from lattice node (i, j) to infinity, the
    side-edge segments behind the node, edges (C, nc, ns+1), plus the wake leg from the
    trailing edge, wake (C, ns+1).

    The value is a running sum of slices (XLA fuses it into one loop; `jnp.cumsum`
    lowers to a reduce-window that XLA's CPU backend runs slowly), the tangent the same
    sum as a product with an (nc, nc) triangular matrix of ones, because the reverse
    pass of a sum of slices is nc full-size pads. Measured on the 1000-panel A320 (25
    chordwise rows), velocity matrices / JVP / VJP of the coupled residual: cumsum
    253 / 1374 / 1122 ms, slices 198 / 1540 / 2502 ms, the product 218 / 1072 / 1053
    ms; on the 4 x 16-panel design mesh the product made the sizing step 15 % slower."""
    legs, leg = [None] * edges.shape[1], wake
    for i in reversed(range(edges.shape[1])):
        leg = leg + edges[:, i]
        legs[i] = leg
    return jnp.stack(legs, axis=1)


@_trailing_legs.defjvp
def _trailing_legs_jvp(primals, tangents):
    (edges, wake), (d_edges, d_wake) = primals, tangents
    nc = edges.shape[1]
    return _trailing_legs(edges, wake), jnp.einsum("ij,cjk->cik", np.triu(np.ones((nc, nc))), d_edges) + d_wake[:, None]


def _field(X, W, geoms, symmetric, stretch, wake_dir, core):
    """W . v, (C, N): the (physical) velocity at physical points X (C, 3) induced by each
    unit horseshoe of all surfaces, mirror images included, projected on W (C, 3) (the
    normal wash of the influence matrix with W the normals)."""
    Xs = X * stretch
    Ws = W * stretch  # u' / beta: the compressible velocity is (v_x / beta, v_y, v_z)
    mirror = jnp.asarray(_MIRROR)
    c = X.shape[0]
    out = []
    for g, sym in zip(geoms, symmetric):
        if sym:  # one kernel call on the points and their mirror images: W . R v(R X)
            v = _surface_field(jnp.concatenate([Xs, Xs * mirror]), jnp.concatenate([Ws, Ws * mirror]),
                               g, stretch, wake_dir, core)
            v = v[:c] + v[c:]
        else:
            v = _surface_field(Xs, Ws, g, stretch, wake_dir, core)
        out.append(v)
    return jnp.concatenate(out, axis=1)


def _surface_velocity(X, g: PanelGeometry, stretch, wake_dir, core, self_index=None, offset=0):
    """Velocity components, each (C, nc*ns), induced at points X (C, 3) (stretched
    coordinates) by the unit horseshoes of one surface (no mirror image; stretched
    velocity components).

    `self_index` (C,) int: global panel index of each point's own panel (or -1); the own
    bound segment's contribution (exactly zero on its own line) is masked, and the point
    fed to the kernel is replaced by a safe one so that the gradient stays finite.
    """
    q = _split(g.edge_points * stretch)
    a, b = _split(g.bound_a * stretch), _split(g.bound_b * stretch)
    nc, ns = a[0].shape
    P3 = tuple(x[:, None, None] for x in _split(X))  # (C, 1, 1)
    Pb = P3
    if self_index is not None:
        pidx = offset + jnp.arange(nc * ns).reshape(nc, ns)
        mask = self_index[:, None, None] == pidx[None]
        safe = _split(g.collocation * stretch)  # off the bound line: finite kernel
        Pb = tuple(jnp.where(mask, s[None], p) for s, p in zip(safe, P3))
    vb = vlm_kernels.segment(Pb, tuple(x[None] for x in a), tuple(x[None] for x in b), core)
    if self_index is not None:
        vb = tuple(jnp.where(mask, 0.0, v) for v in vb)
    vs = vlm_kernels.segment(P3, tuple(x[None, :-1] for x in q), tuple(x[None, 1:] for x in q), core)
    P2 = tuple(x[:, None] for x in _split(X))
    vw = vlm_kernels.semi_infinite(P2, tuple(x[None, -1] for x in q), _split(wake_dir), core)
    out = []
    for b_k, s_k, w_k in zip(vb, vs, vw):
        legs = _trailing_legs(s_k, w_k)
        out.append((b_k + legs[:, :, 1:] - legs[:, :, :-1]).reshape(X.shape[0], nc * ns))
    return out


def _velocity_components(X, geoms, symmetric, stretch, wake_dir, core, self_index=None):
    """Velocity components (3 arrays (C, N), physical) at physical points X (C, 3)
    induced by all unit horseshoes of all surfaces, mirror images included."""
    Xs = X * stretch
    mirror = jnp.asarray(_MIRROR)
    c = X.shape[0]
    comps, offset = [[], [], []], 0
    for g, sym in zip(geoms, symmetric):
        if sym:  # one kernel call on the points and their mirror images
            idx = None if self_index is None else jnp.concatenate([self_index, -jnp.ones_like(self_index)])
            v = _surface_velocity(jnp.concatenate([Xs, Xs * mirror]), g, stretch, wake_dir, core, idx, offset)
            v = [vk[:c] + mk * vk[c:] for vk, mk in zip(v, (1.0, -1.0, 1.0))]
        else:
            v = _surface_velocity(Xs, g, stretch, wake_dir, core, self_index, offset)
        for k in range(3):
            comps[k].append(v[k])
        offset += g.areas.size
    # u' / beta: the compressible velocity (stretch = (1/beta, 1, 1)).
    return [jnp.concatenate(ck, axis=1) * stretch[k] for k, ck in enumerate(comps)]


def _surface_filaments(G):
    """The filaments of one surface's horseshoes with circulations G (nc, ns), in
    flattened edge-point indices (numpy, static): segments ia -> ib (the bound segments
    first, then the side-edge segments (i, j) -> (i+1, j)) with strengths s, and wake
    legs from il with strengths s_l. A side-edge segment carries the circulation
    difference of its two neighbouring horseshoes summed over the rows ahead of it, a
    wake leg that of the whole column."""
    nc, ns = G.shape
    node = np.arange((nc + 1) * (ns + 1)).reshape(nc + 1, ns + 1)
    ia = np.concatenate([node[:-1, :-1].ravel(), node[:-1].ravel()])
    ib = np.concatenate([node[:-1, 1:].ravel(), node[1:].ravel()])
    Gp = jnp.pad(G, ((0, 0), (1, 1)))
    E = jnp.cumsum(Gp[:, :-1] - Gp[:, 1:], axis=0)  # (nc, ns+1)
    return ia, ib, node[-1], jnp.concatenate([G.reshape(-1), E.reshape(-1)]), E[-1]


def _pair_wash(X, W, A, B, L, s, s_l, safe, own, sym, stretch, wake_dir, core):
    """sum_i sum_f s_f W_i . v(X_i; filament f): physical points X and directions W
    (C, 3), per-pair copies of the filament end points A, B (C, F, 3) and wake-leg
    origins L (C, F_l, 3) (physical), mirror image with `sym`; pairs `own` (C, F) (a
    bound midpoint and its own segment) masked, evaluated at `safe` (C, F, 3) so that
    their (zero) derivatives stay finite."""
    def one(Xs, Ws, own):
        P = tuple(x[:, None] for x in _split(Xs))
        Wp = tuple(x[:, None] for x in _split(Ws))
        Pb, sb = P, s
        if own is not None:
            Pb = tuple(jnp.where(own, sf, p) for sf, p in zip(_split(safe * stretch), P))
            sb = jnp.where(own, 0.0, s)
        seg = vlm_kernels.segment_dot(Pb, _split(A * stretch), _split(B * stretch), Wp, core)
        leg = vlm_kernels.semi_infinite_dot(P, _split(L * stretch), _split(wake_dir), Wp, core)
        return jnp.sum(seg * sb) + jnp.sum(leg * s_l)

    out = one(X * stretch, W * stretch, own)
    if sym:  # W . R v(R X) = (R W) . v(R X)
        mirror = jnp.asarray(_MIRROR)
        out = out + one(X * stretch * mirror, W * stretch * mirror, None)
    return out


def _chunked(fn, arrays, chunk):
    """Apply `fn` to row-chunks of `arrays` (each (M, ...)) with `lax.map`, rematerialising
    each chunk in the backward pass; returns the rows concatenated, (M, ...) (each leaf
    when `fn` returns a pytree)."""
    m = arrays[0].shape[0]
    if m <= chunk:
        return fn(*arrays)
    n_chunks = -(-m // chunk)
    pad = n_chunks * chunk - m

    def prep(x):
        x = jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)], axis=0) if pad else x
        return x.reshape((n_chunks, chunk) + x.shape[1:])

    out = jax.lax.map(jax.checkpoint(lambda xs: fn(*xs)), tuple(prep(x) for x in arrays))
    return jax.tree.map(lambda o: o.reshape((n_chunks * chunk,) + o.shape[2:])[:m], out)


# -------------------------------------------------------------------------- the method


class VLMSolution(eqx.Module):
    """Full result of a VLM solve: the loads plus the solution itself.

    Attributes:
        loads: `AeroLoads`.
        gamma: tuple of (nc, ns) circulations per surface, m^2/s.
        geometry: tuple of `PanelGeometry` per surface.
        induced_velocity: tuple of (nc, ns, 3) velocities induced at the bound midpoints,
            m/s (the self-induction of each bound segment excluded).
        residual: max |A gamma - rhs| / max |rhs| of the linear solve (a check on the LU).
        result: int status (`jaxwing._status.Status`): 0, or 7 (`BEYOND_VALIDITY`) where
            |flight.alpha| > `VortexLattice.max_alpha` (the loads are then the linear
            theory's extrapolation, see the module docstring).
    """

    loads: AeroLoads
    gamma: tuple
    geometry: tuple
    induced_velocity: tuple
    residual: Float[Array, ""]
    result: Int[Array, ""] = eqx.field(default_factory=lambda: jnp.asarray(SUCCESSFUL))


class Influence(eqx.Module):
    """Influence matrices frozen on a reference geometry (e.g. the undeformed jig mesh),
    for `VortexLattice.solve(..., influence=...)`: the linear-aeroelastic (NASTRAN SOL
    144-style) evaluation of deformed meshes without re-assembly.

    Frozen (from the reference meshes, the Mach number and the wake direction of the
    flight state given to `VortexLattice.influence`): the horseshoe geometry, i.e. the
    velocity each unit horseshoe induces at each collocation point and at each bound
    midpoint. Taken from the meshes passed to `solve` (the deformed ones): the panel
    normals (so the normal-wash matrix is A_ij = V_ij . n_i with the deformed, cambered
    and deflected normals), the collocation points in the onset flow with body rates,
    the bound-segment vectors dl and midpoints of the Kutta-Joukowski forces, the strip
    points of the strip moments, and the trailing-edge geometry of the Trefftz drag
    (which is O(ns^2) and cheap, so it is not frozen; it uses the current wake direction
    of the flight state, as the standard path does). With `wake="freestream"` the wake
    direction of the influence stays that of the build state when alpha or beta change.

    Attributes:
        collocation_velocity: (3, N, N) velocity components (m/s per unit
            circulation, m^2/s) at collocation point i of unit horseshoe j (mirror images of symmetric surfaces
            included, Prandtl-Glauert corrected); N panels of all surfaces in order,
            row-major (chordwise, spanwise) within a surface.
        midpoint_velocity: (3, N, N) the same at the bound midpoints, the own bound
            segment excluded; None when built with `near_field_induced=False`.
        circulation: (N,) circulation (m^2/s) of the reference meshes in the build
            flight state, or None. When present (`VortexLattice.influence(...,
            reference=)`), the frozen solve adds the first-order change of the
            horseshoe geometry with the deformation, matrix-free at this circulation
            (zero in value): the derivatives of a solve at the reference meshes are then
            those of the fully re-assembled VLM w.r.t. the mesh geometry (the wake
            direction's change with alpha stays frozen). The coefficients cost one
            O(N^2) pass over the point-filament pairs per solve, a tangent one
            contraction over the lattice nodes (`jaxwing.coupling.stability` uses it
            for the exact aerodynamic stiffness).
        mach: the Mach number it was built for (solve refuses another one).
        wake_direction: (3,) unit wake direction it was built with (body axes).
        core_radius: vortex core radius it was built with, m.
        shapes: static tuple of (nc, ns) per surface.
        symmetric: static tuple of the surfaces' symmetric flags.
        wake: static wake model ("freestream" or "body").
    """

    collocation_velocity: Float[Array, "3 N N"]
    midpoint_velocity: Float[Array, "3 N N"] | None
    mach: Float[Array, ""]
    wake_direction: Float[Array, " 3"]
    core_radius: Float[Array, ""]
    shapes: tuple = eqx.field(static=True)
    symmetric: tuple = eqx.field(static=True)
    wake: str = eqx.field(static=True)
    circulation: Float[Array, " N"] | None = None


class Linearisation(eqx.Module):
    """The VLM solved on reference meshes, held for a solve of nearby meshes that is
    first order in the change of the panel normals and of the onset flow
    (`VortexLattice.solve(..., influence=linearisation)`): the circulation

        Gamma = Gamma_0 + A_0^-1 (rhs - n . w_0)

    with A_0 the reference influence matrix (its LU), w_0 the induced velocity of
    Gamma_0 at the collocation points (so n . w_0 = A(n) Gamma_0), and the near-field
    induced velocity at the bound midpoints held at that of Gamma_0. On the reference
    meshes it is the full VLM to rounding. Its derivatives miss the change of the
    horseshoe geometry and of the near-field velocity (a few per cent of the
    aerodynamic stiffness), but cost one triangular solve per direction and no
    (3, N, N) matrices: the coupled Newton's Jacobian on the native kernels (1000
    panels), which needs no exact Jacobian (the implicit rule refines).

    Attributes:
        circulation: (N,) Gamma_0, m^2/s.
        collocation_velocity: (N, 3) w_0, m/s (physical components, compressible).
        midpoint_velocity: (N, 3) the induced velocity of Gamma_0 at the bound midpoints
            (each skipping its own segment), m/s; zeros with `near_field_induced=False`.
        lu, permutation: `lu_factor(A_0)` (solve with `vlm.lu_solve`).
        residual: relative residual of the reference solve.
        mach, core_radius, shapes, symmetric, wake: as in `Influence`.
    """

    circulation: Float[Array, " N"]
    collocation_velocity: Float[Array, "N 3"]
    midpoint_velocity: Float[Array, "N 3"]
    lu: Float[Array, "N N"]
    permutation: Int[Array, " N"]
    residual: Float[Array, ""]
    mach: Float[Array, ""]
    core_radius: Float[Array, ""]
    shapes: tuple = eqx.field(static=True)
    symmetric: tuple = eqx.field(static=True)
    wake: str = eqx.field(static=True)


class Assembled(eqx.Module):
    """The VLM already assembled and solved on the very meshes being solved:
    `VortexLattice.solve(meshes, ..., influence=Assembled(linearisation(method, meshes,
    ...)))` returns the full (assembled) solve, its values and its derivatives, with the
    influence matrix's LU, the circulation and the near-field velocity taken from the
    linearisation instead of computed again (on the native kernels the matrix, its LU and
    the velocity pass: about 40 of the 50 ms of a 1000-panel solve; the tangent and
    adjoint passes are the assembled solve's). For callers that hold the linearisation
    of a converged state (the coupled Newton's last iterate). Only valid for the meshes
    and flight state the linearisation was built on: at other meshes the LU is the
    wrong matrix's. On the JAX kernels nothing is reused (the plain assembled solve).

    Attributes:
        linearisation: `Linearisation` of these meshes in this flight state.
    """

    linearisation: Linearisation


class VortexLattice(eqx.Module):
    """Vortex lattice method; call as `method(meshes, flight, reference) -> AeroLoads`, or
    `method(meshes, flight, reference, influence=method.influence(jig_meshes, flight))`
    for the frozen-influence path (see `Influence`).

    Attributes:
        core_radius: regularisation radius of the vortex kernels, m (a jnp array so that
            changing it does not recompile). Far below panel size; it only keeps
            coincident points (a wing's wake through a tail's collocation point) finite.
        wake: "freestream" (trailing legs behind the trailing edge along the freestream)
            or "body" (along body x). Static.
        chunk_size: number of evaluation points per chunk of the influence assembly;
            meshes with at most this many panels are assembled in one vectorised call.
        near_field_induced: include the induced velocity in the Kutta-Joukowski forces
            (the near-field drag and a second-order lift correction). With False only the
            onset flow is used (the linear theory; half the cost).
        max_mach: Mach numbers above this are refused (the linear compressible theory
            fails in transonic flow). Static.
        kernels: the Biot-Savart kernels of the assembled solve (`solve` without an
            `Influence`). "native": the C++ kernels of `jaxwing.aerodynamics.native`
            (CPU; same values to rounding, a gradient several times cheaper; first
            derivatives only, none w.r.t. `core_radius`); "jax": the JAX kernels (any
            backend, any order); "auto" (default): native on a CPU where they are
            available and the lattice has at least `native.AUTO_MIN_PAIRS`
            point-filament pairs and its derivative coefficients fit in
            `native.AUTO_MAX_BYTES` (about 5000 panels), else jax. Static.
        max_alpha: |flight.alpha| above this (rad; default 45 deg) is beyond the
            method's validity (no stall model: see the module docstring). Static.
    """

    core_radius: Float[Array, ""] = eqx.field(default=1e-6, converter=lambda x: jnp.asarray(x, float))
    wake: str = eqx.field(static=True, default="freestream")
    chunk_size: int = eqx.field(static=True, default=128)
    near_field_induced: bool = eqx.field(static=True, default=True)
    max_mach: float = eqx.field(static=True, default=0.85)
    kernels: str = eqx.field(static=True, default="auto")
    max_alpha: float = eqx.field(static=True, default=float(np.deg2rad(45.0)))

    def __check_init__(self):
        if self.wake not in ("freestream", "body"):
            raise JaxwingInputError(f"wake: must be 'freestream' or 'body', got {self.wake!r}")
        if not (isinstance(self.chunk_size, int) and self.chunk_size > 0):
            raise JaxwingInputError(f"chunk_size: must be a positive int, got {self.chunk_size!r}")
        if not 0.0 < self.max_mach < 1.0:
            raise JaxwingInputError(f"max_mach: must lie in (0, 1), got {self.max_mach!r}")
        if not (isinstance(self.max_alpha, (int, float)) and 0.0 < self.max_alpha <= np.pi / 2):
            raise JaxwingInputError(f"max_alpha: must lie in (0, pi/2] rad, got {self.max_alpha!r}")
        if self.kernels not in ("auto", "native", "jax"):
            raise JaxwingInputError(f"kernels: must be 'auto', 'native' or 'jax', got {self.kernels!r}")
        if self.kernels == "native" and not native.available():
            raise JaxwingInputError("kernels='native': the native lattice kernels are not available here "
                                    "(CPU backend and a C++ compiler needed; see jaxwing.aerodynamics.native)")

    def __call__(self, meshes, flight: FlightState, reference: Reference,
                 influence: Influence | None = None, *, validate: bool = True, throw: bool = True) -> AeroLoads:
        return self.solve(meshes, flight, reference, influence, validate=validate, throw=throw).loads

    @leading_message()
    def solve(self, meshes, flight: FlightState, reference: Reference,
              influence: Influence | None = None, *, validate: bool = True, throw: bool = True) -> VLMSolution:
        """Validate the inputs and solve; see `VLMSolution`.

        `throw` (with `validate`): refuse |flight.alpha| > `max_alpha`, beyond the
        method's validity (a `JaxwingInputError`, or under a JAX transformation a run-time
        error); with `throw=False` the solution is returned with `result` =
        `BEYOND_VALIDITY` (7) instead. `result` is set either way.

        With `influence=None` the influence matrices are assembled on `meshes`. With an
        `Influence` (from `VortexLattice.influence` on a reference geometry, e.g. the jig
        mesh) nothing is assembled: see `Influence` for what stays frozen and what is
        taken from `meshes`.

        `validate=False` skips every input check and the singular-matrix check: for
        callers that checked the inputs themselves (`check_inputs`) and report a
        non-finite result in their own status (the coupled solver). Under jit the
        checks are host callbacks, and a program with a callback is never written to
        the persistent compilation cache.
        """
        meshes = tuple(meshes) if isinstance(meshes, (tuple, list)) else (meshes,)
        if validate:
            meshes, flight, reference = _validate(self, meshes, flight, reference)
            if throw:
                flight = _check_alpha(self, flight)
        if influence is None:
            sol = _solve(self, meshes, flight, reference)
        elif isinstance(influence, Assembled):
            lin = influence.linearisation
            if validate:
                lin = _check_linearisation(self, lin, meshes, flight)
            sol = _solve(self, meshes, flight, reference, jax.lax.stop_gradient(lin))
        elif isinstance(influence, Linearisation):
            if validate:
                influence = _check_linearisation(self, influence, meshes, flight)
            sol = _solve_linearised(self, meshes, flight, reference, influence)
        else:
            if validate:
                influence = _check_influence(self, influence, meshes, flight)
            sol = _solve_frozen(self, meshes, flight, reference, influence)
        sol = eqx.tree_at(lambda s: s.result, sol, validity_status(self, flight))
        return _check_solution(sol) if validate else sol

    def influence(self, meshes, flight: FlightState, *, reference: Reference | None = None,
                  validate: bool = True) -> Influence:
        """Influence matrices of the horseshoes of `meshes` (the reference geometry) at
        the Mach number and wake direction of `flight`; pass the result to `solve` or
        `__call__` to evaluate deformed meshes without re-assembly. Cost: the assembly of
        a standard solve (twice with `near_field_induced`), memory 2 * 3 N^2 float64.

        With `reference` (whose point the body rates refer to) it also holds the
        circulation of `meshes` in `flight` (`Influence.circulation`), so that solves
        linearised at `meshes` (jvp, jacfwd, grad there) differentiate the re-assembled
        VLM exactly. `validate`: as in `solve`."""
        meshes = tuple(meshes) if isinstance(meshes, (tuple, list)) else (meshes,)
        if validate:
            meshes, flight = _validate_meshes_flight(self, meshes, flight)
            if reference is not None:
                meshes, flight, reference = _validate(self, meshes, flight, reference)
        influence = _influence(self, meshes, flight)
        if reference is not None:
            influence = _with_circulation(self, meshes, flight, reference, influence)
        return influence

    @leading_message()
    def check_inputs(self, meshes, flight: FlightState):
        """The checks of `solve` on meshes and flight state (shapes, finite values,
        positive panel areas, Mach range, symmetric-flight restrictions): returns
        (meshes, flight), with the run-time checks threaded into them under a JAX
        transformation; raises `JaxwingInputError` on concrete bad input."""
        meshes = tuple(meshes) if isinstance(meshes, (tuple, list)) else (meshes,)
        return _validate_meshes_flight(self, meshes, flight)


_SINGULAR = "VortexLattice: singular influence matrix (degenerate or overlapping panels?)"


def validity_status(method: VortexLattice, flight: FlightState) -> Int[Array, ""]:
    """`BEYOND_VALIDITY` where |flight.alpha| > `method.max_alpha`, else `SUCCESSFUL`."""
    return jnp.where(jnp.abs(flight.alpha) > method.max_alpha, BEYOND_VALIDITY, SUCCESSFUL)


def _beyond_alpha_message(method: VortexLattice) -> str:
    return (f"flight.alpha: |alpha| above max_alpha = {np.rad2deg(method.max_alpha):g} deg is beyond the "
            "validity of the vortex lattice (linear potential flow, no stall model; pass throw=False for the "
            "solution with result = BEYOND_VALIDITY, or use the lifting line with a stall model)")


def _check_alpha(method: VortexLattice, flight: FlightState) -> FlightState:
    """flight, refused where |alpha| > `method.max_alpha` (see the module docstring)."""
    alpha = flight.alpha
    if isinstance(alpha, jax.core.Tracer):
        return eqx.tree_at(lambda f: f.alpha, flight,
                           run_time_check(alpha, jnp.abs(alpha) > method.max_alpha, _beyond_alpha_message(method)))
    if abs(float(alpha)) > method.max_alpha:
        raise JaxwingInputError(f"{_beyond_alpha_message(method)}, got {np.rad2deg(float(alpha)):g} deg")
    return flight


def _check_solution(sol: VLMSolution) -> VLMSolution:
    """Refuse a non-finite circulation: on the host after the jitted solve (no callback
    in the compiled program), or by `equinox.error_if` under a JAX transformation."""
    gam = sol.gamma
    if any(isinstance(g, jax.core.Tracer) for g in gam):
        ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(g)) for g in gam]))
        return eqx.tree_at(lambda s: s.gamma, sol, run_time_check(gam, ~ok, _SINGULAR))
    if not all(np.all(np.isfinite(np.asarray(g))) for g in gam):
        raise JaxwingInputError(_SINGULAR)
    return sol


def _validate(method: VortexLattice, meshes, flight: FlightState, reference: Reference):
    """Check every input; return (meshes, flight, reference) with the checked arrays, so
    that under a JAX transformation the `equinox.error_if` checks stay in the graph."""
    meshes, flight = _validate_meshes_flight(method, meshes, flight)
    check_shape("reference.point", reference.point, (3,))
    # tied to alpha too: a result that uses no reference length (CL) drops a check of them alone
    alpha, checked_ref = tied_checks(flight.alpha, [
        ("reference.area", reference.area, "positive"), ("reference.chord", reference.chord, "positive"),
        ("reference.span", reference.span, "positive"), ("reference.point", reference.point, "finite")])
    flight = eqx.tree_at(lambda f: f.alpha, flight, alpha)
    reference = eqx.tree_at(lambda r: (r.area, r.chord, r.span, r.point), reference, checked_ref)
    return meshes, flight, reference


def _validate_meshes_flight(method: VortexLattice, meshes, flight: FlightState):
    """The mesh and flight-state part of `_validate`; returns (meshes, flight)."""
    if len(meshes) == 0:
        raise JaxwingInputError("meshes: need at least one SurfaceMesh")
    if jnp.ndim(flight.control_deflections) != 1:
        raise JaxwingInputError("flight.control_deflections: must be a 1-d array")
    n_controls = jnp.shape(flight.control_deflections)[0]
    checked = []
    for k, m in enumerate(meshes):
        name = f"meshes[{k}]"
        if not isinstance(m, SurfaceMesh):
            raise JaxwingInputError(f"{name}: must be a SurfaceMesh, got {type(m).__name__}")
        s = jnp.shape(m.vertices)
        if len(s) != 3 or s[2] != 3 or s[0] < 2 or s[1] < 2:
            raise JaxwingInputError(f"{name}.vertices: expected shape (nc+1, ns+1, 3) with nc, ns >= 1, got {s}")
        nc, ns = s[0] - 1, s[1] - 1
        check_shape(f"{name}.camber_slope", m.camber_slope, (nc, ns))
        check_shape(f"{name}.control_index", m.control_index, (nc, ns))
        check_shape(f"{name}.control_gain", m.control_gain, (nc, ns))
        V = check_finite(f"{name}.vertices", m.vertices)
        area_name = f"{name} panel areas (from vertices; zero-area panel?)"
        if isinstance(V, jax.core.Tracer):
            V = run_time_check(V, jnp.any(panel_areas(V) <= 0), f"{area_name}: must be positive")
        else:
            check_positive(area_name, _panel_areas_np(np.asarray(V)))
        checked.append(eqx.tree_at(
            lambda x: (x.vertices, x.camber_slope, x.control_gain, x.control_index), m,
            (V, check_finite(f"{name}.camber_slope", m.camber_slope),
             check_finite(f"{name}.control_gain", m.control_gain),
             check_range(f"{name}.control_index", m.control_index, -1, n_controls - 1))))
    check_shape("flight.rates", flight.rates, (3,))
    mach = _check_subsonic(flight.mach, method.max_mach)
    if not isinstance(mach, jax.core.Tracer) and float(mach) > 0.7:
        warnings.warn(f"flight.mach = {float(mach):.3f} > 0.7: Prandtl-Glauert loses accuracy "
                      "as shocks appear (dAEDalus thesis, section 2.3.1)", stacklevel=3)
    beta, rates = check_finite("flight.beta", flight.beta), check_finite("flight.rates", flight.rates)
    if any(m.symmetric for m in meshes):
        why = "must be 0 with a symmetric (half) model, which represents symmetric flight only"
        beta = _check_zero("flight.beta", beta, why)
        rates = _check_zero("flight.rates[0] (roll) and rates[2] (yaw)", rates * jnp.array([1.0, 0.0, 1.0]), why) + \
            rates * jnp.array([0.0, 1.0, 0.0])
    # the deflections' check tied to alpha too: a control that no panel carries drops
    # out of the compiled program, and a check of its deflection alone with it
    alpha, (deflections,) = tied_checks(check_finite("flight.alpha", flight.alpha),
                                        [("flight.control_deflections", flight.control_deflections, "finite")])
    flight = eqx.tree_at(
        lambda f: (f.airspeed, f.density, f.alpha, f.beta, f.mach, f.rates, f.control_deflections), flight,
        (check_positive("flight.airspeed", flight.airspeed), check_positive("flight.density", flight.density),
         alpha, beta, mach, rates, deflections))
    return tuple(checked), flight


def _check_subsonic(mach, max_mach):
    mach = check_range("flight.mach", mach, 0.0, np.inf)
    msg1 = "flight.mach: must be < 1 (the Prandtl-Glauert factor sqrt(1 - M^2) vanishes at M = 1; supersonic flow is not modelled)"
    msg2 = (f"flight.mach: must be <= max_mach = {max_mach} (linear compressible theory is not "
            "valid in transonic flow)")
    if isinstance(mach, jax.core.Tracer):
        mach = run_time_check(mach, mach >= 1.0, msg1)
        return run_time_check(mach, mach > max_mach, msg2)
    if float(mach) >= 1.0:
        raise JaxwingInputError(msg1 + f", got {float(mach)!r}")
    if float(mach) > max_mach:
        raise JaxwingInputError(msg2 + f", got {float(mach)!r}")
    return mach


def _check_zero(name, x, why):
    if isinstance(x, jax.core.Tracer):
        return run_time_check(x, jnp.any(x != 0), f"{name}: {why}")
    if np.any(np.asarray(x) != 0.0):
        raise JaxwingInputError(f"{name}: {why}, got {np.asarray(x)!r}")
    return x


def _prandtl_glauert_stretch(mach):
    beta = jnp.sqrt(1.0 - mach**2)
    return jnp.stack([1.0 / beta, jnp.ones_like(beta), jnp.ones_like(beta)])


class _Frame(eqx.Module):
    """What every path derives from (meshes, flight): the panel geometry of the meshes
    given, the Prandtl-Glauert stretch and the wake direction (physical and stretched)."""

    geoms: tuple
    symmetric: tuple = eqx.field(static=True)
    stretch: Float[Array, " 3"]
    v_inf: Float[Array, " 3"]
    wake_dir: Float[Array, " 3"]
    wake_dir_stretched: Float[Array, " 3"]


def _frame(method: VortexLattice, meshes, flight: FlightState) -> _Frame:
    geoms = tuple(panel_geometry(m, flight.control_deflections) for m in meshes)
    stretch = _prandtl_glauert_stretch(flight.mach)
    v_inf = freestream_velocity(flight)
    d = _unit(v_inf) if method.wake == "freestream" else jnp.array([1.0, 0.0, 0.0])
    return _Frame(geoms, tuple(m.symmetric for m in meshes), stretch, v_inf, d, _unit(d * stretch))


def _cat(geoms, name):
    return jnp.concatenate([getattr(g, name).reshape(-1, 3) for g in geoms], axis=0)


def _velocity_matrix(method: VortexLattice, fr: _Frame, points, self_index=None):
    """(3, M, N) velocity components (m/s per unit circulation) at `points` (M, 3) of
    every unit horseshoe of `fr.geoms`, mirror images included; `self_index` as in
    `_field`. Component-major: each component is a contiguous (M, N) matrix, so the
    products with circulations (and the tangents of many directions) are plain
    matrix products, and the assembly writes no interleaved array."""
    def rows(X, *i):
        return tuple(_velocity_components(X, fr.geoms, fr.symmetric, fr.stretch, fr.wake_dir_stretched,
                                          method.core_radius, *i))

    args = (points,) if self_index is None else (points, self_index)
    return jnp.stack(_chunked(rows, args, method.chunk_size))


def _onset(flight, reference, v_inf, points):
    """Air velocity (m/s) relative to the rotating aircraft at `points` (..., 3)."""
    return v_inf - jnp.cross(flight.rates, points - reference.point)


@eqx.filter_jit
def _solve(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
           known: Linearisation | None = None) -> VLMSolution:
    """The assembled solve; `known`: the linearisation of these meshes (`Assembled`),
    whose LU, circulation and near-field velocity the native path reuses."""
    fr = _frame(method, meshes, flight)
    geoms, symmetric, stretch, d_stretched = fr.geoms, fr.symmetric, fr.stretch, fr.wake_dir_stretched
    core = method.core_radius

    # Influence matrix: normal wash at collocation points of unit horseshoes, contracted
    # with the normals chunk by chunk (never the (N, N, 3) velocities).
    coll, normals = _cat(geoms, "collocation"), _cat(geoms, "normals")
    def row(X, n):
        return _field(X, n, geoms, symmetric, stretch, d_stretched, core)

    rhs = -jnp.sum(_onset(flight, reference, fr.v_inf, coll) * normals, axis=-1)
    use_native = _native_kernels(method, fr, coll.shape[0])
    reuse = use_native and known is not None
    if reuse:
        gamma, _ = _native_gamma(method, fr, coll, normals, rhs, (known.lu, known.permutation))
        residual = known.residual
    else:
        if use_native:
            gamma, A = _native_gamma(method, fr, coll, normals, rhs)
        else:
            A = _chunked(row, (coll, normals), method.chunk_size)
            gamma = jnp.linalg.solve(A, rhs)
        residual = jnp.max(jnp.abs(A @ gamma - rhs)) / jnp.maximum(jnp.max(jnp.abs(rhs)), 1e-300)

    mid = _cat(geoms, "midpoints")
    if method.near_field_induced and use_native:
        v_ind = _native_velocity(method, fr, mid, gamma, value=known.midpoint_velocity if reuse else None)
    elif method.near_field_induced:
        idx = jnp.arange(mid.shape[0])
        def vel(X, i):
            return jnp.stack([vk @ gamma for vk in _velocity_components(X, geoms, symmetric, stretch, d_stretched,
                                                                        core, i)], -1)

        v_ind = _chunked(vel, (mid, idx), method.chunk_size)
    else:
        v_ind = jnp.zeros_like(mid)
    return _finish(meshes, fr, flight, reference, gamma, v_ind, residual)


# ------------------------------------------------------------ native-kernel assembly


def _native_kernels(method: VortexLattice, fr: _Frame, n_points: int) -> bool:
    """Whether the assembled solve uses the native kernels (static: from shapes)."""
    return uses_native_kernels(method, [g.areas.shape for g in fr.geoms], fr.symmetric, n_points)


def uses_native_kernels(method: VortexLattice, shapes, symmetric, n_points: int | None = None) -> bool:
    """Whether `method`'s assembled solve of surfaces with (nc, ns) panels `shapes` and
    mirror flags `symmetric` runs on the native kernels, its n_points (default: the
    panels) evaluation points against every filament (see `VortexLattice.kernels`)."""
    if method.kernels == "jax" or (method.kernels == "auto" and not native.available()):
        return False
    if method.kernels == "native":
        return True
    n_points = sum(nc * ns for nc, ns in shapes) if n_points is None else n_points
    n_filaments = sum(nc * ns + nc * (ns + 1) + ns + 1 for nc, ns in shapes)
    # the derivative coefficients of the wash and the velocity, float64: per point and
    # filament 4 numbers, per point and lattice node 12 (the JAX kernels work in chunks)
    nodes = sum((nc + 1) * (ns + 1) for nc, ns in shapes)
    coefficient_bytes = 8 * n_points * (4 * n_filaments + 12 * nodes)
    return large_lattice(shapes, symmetric, n_points) and coefficient_bytes <= native.AUTO_MAX_BYTES


def large_lattice(shapes, symmetric, n_points: int | None = None) -> bool:
    """Whether surfaces with (nc, ns) panels `shapes` and mirror flags `symmetric` make
    a large lattice: at least `native.AUTO_MIN_PAIRS` point-filament pairs (mirror
    images counted) between its n_points (default: the panels) evaluation points and
    its filaments, about a 200-panel half wing. Shapes only, whatever the kernels: the
    coupled solver chooses its numerical path by it (`jaxwing.coupling.equilibrium`),
    so that the same inputs take the same path with the native and the JAX kernels."""
    n_points = sum(nc * ns for nc, ns in shapes) if n_points is None else n_points
    n_filaments = sum(nc * ns + nc * (ns + 1) + ns + 1 for nc, ns in shapes)
    return n_points * n_filaments * (2 if any(symmetric) else 1) >= native.AUTO_MIN_PAIRS


def _surface_lattices(fr: _Frame):
    """Per surface: (nodes (K, 3) stretched, static (ia, ib, il), (nc, ns), symmetric)."""
    out = []
    for g, sym in zip(fr.geoms, fr.symmetric):
        nc, ns = g.areas.shape
        ia, ib, il, _, _ = _surface_filaments(np.zeros((nc, ns)))
        out.append(((g.edge_points * fr.stretch).reshape(-1, 3), (ia, ib, il), (nc, ns), sym))
    return out


def _split_gamma(gamma, lattices):
    sizes = np.cumsum([nc * ns for _, _, (nc, ns), _ in lattices])[:-1]
    return [gk.reshape(shape) for gk, (_, _, shape, _) in zip(jnp.split(gamma, sizes), lattices)]


def _native_matrix(method: VortexLattice, fr: _Frame, coll, normals):
    """(N, N) normal-wash influence matrix from the native kernels (values only): one
    (N, nc ns) block per surface, the horseshoes summed from their filaments in the
    kernel (`native.wash_matrix`)."""
    Xs, Ws = coll * fr.stretch, normals * fr.stretch
    blocks = [native.wash_matrix(Xs, Ws, E, fr.wake_dir_stretched, idx, method.core_radius, sym, shape)
              for E, idx, shape, sym in _surface_lattices(fr)]
    return blocks[0] if len(blocks) == 1 else jnp.concatenate(blocks, axis=1)


def _native_gamma(method: VortexLattice, fr: _Frame, coll, normals, rhs, factors=None):
    """Circulation (N,) and influence matrix (N, N) with the native kernels: the matrix
    from the per-filament wash fields (constants: its LU serves the solve and, transposed,
    the adjoint), the derivatives through `lax.custom_linear_solve` with the matvec
    sum_f s_f(Gamma) w_i . v_f(X_i), whose tangent w.r.t. the geometry is the native
    coefficient kernel's (`native.lattice_wash`). `factors`: `lu_factor` of this very
    matrix, known (nothing assembled; the matrix returned is None)."""
    Xs, Ws, d, core = coll * fr.stretch, normals * fr.stretch, fr.wake_dir_stretched, method.core_radius
    lattices = _surface_lattices(fr)
    A = _native_matrix(method, fr, coll, normals) if factors is None else None
    lu_piv = lu_factor(A) if factors is None else factors

    def matvec(g):
        out = 0.0
        for G, (E, idx, _, sym) in zip(_split_gamma(g, lattices), lattices):
            _, _, _, s, s_l = _surface_filaments(G)
            out = out + native.lattice_wash(Xs, Ws, E, d, s, s_l, idx, core, sym)
        return out

    gamma = jax.lax.custom_linear_solve(
        matvec, rhs,
        solve=lambda _, b: lu_solve(lu_piv, b),
        transpose_solve=lambda _, b: lu_solve(lu_piv, b, trans=True))
    return gamma, A


def _native_velocity(method: VortexLattice, fr: _Frame, mid, gamma, skip_own: bool = True, value=None):
    """(N, 3) induced velocity at the bound midpoints (each skipping its own bound
    segment; with `skip_own=False` any points, skipping none), physical components,
    with the native kernels (`native.lattice_velocity`). `value`: the velocity, known
    (returned, with the kernels' derivatives; no value pass)."""
    if value is not None:
        return _known_value(value, method, fr, mid, gamma, fn=lambda *a: _native_velocity(*a, skip_own=skip_own))
    Xs, d, core = mid * fr.stretch, fr.wake_dir_stretched, method.core_radius
    lattices = _surface_lattices(fr)
    v, offset = 0.0, 0
    for G, (E, idx, (nc, ns), sym) in zip(_split_gamma(gamma, lattices), lattices):
        _, _, _, s, s_l = _surface_filaments(G)
        local = np.arange(Xs.shape[0]) - offset  # the bound segments come first, numbered as the panels
        own = np.where((local >= 0) & (local < nc * ns) & skip_own, local, -1)
        v = v + native.lattice_velocity(Xs, E, d, s, s_l, idx, own, core, sym)
        offset += nc * ns
    return v * fr.stretch  # u' / beta: the compressible velocity


@eqx.filter_custom_jvp
def _known_value(value, *args, fn):
    """fn(*args), whose value is known: `value`, with fn's derivatives (in reverse
    mode fn's value pass is dead code; in forward mode it is computed and dropped)."""
    return value


@_known_value.def_jvp
def _known_value_jvp(primals, tangents, *, fn):
    is_none = lambda v: v is None  # noqa: E731
    leaves, tree = jax.tree.flatten(primals[1:], is_leaf=is_none)
    t_leaves = tree.flatten_up_to(tangents[1:])
    moving = [i for i, (a, t) in enumerate(zip(leaves, t_leaves)) if eqx.is_inexact_array(a) and t is not None]

    def f(*d):
        full = list(leaves)
        for i, a in zip(moving, d):
            full[i] = a
        return fn(*jax.tree.unflatten(tree, full))

    if not moving:
        return primals[0], jnp.zeros_like(primals[0])
    _, t_out = jax.jvp(f, [leaves[i] for i in moving], [t_leaves[i] for i in moving])
    return primals[0], t_out


def _native_velocity_matrix(method: VortexLattice, fr: _Frame, points, own=None):
    """As `_velocity_matrix` (3, M, N), values only, from the native per-filament
    velocities; `own` (M,) static numpy global panel indices (each point skips its own
    bound segment) or None."""
    Xs, M = points * fr.stretch, points.shape[0]
    comps, offset = [[], [], []], 0
    for E, idx, (nc, ns), sym in _surface_lattices(fr):
        nb = nc * ns
        local = -np.ones(M, int) if own is None else np.asarray(own) - offset
        V, Vl = native.velocity_fields(Xs, E, fr.wake_dir_stretched, idx, np.where((local >= 0) & (local < nb),
                                       local, -1), method.core_radius, sym)
        for k in range(3):
            legs = _trailing_legs(V[k, :, nb:].reshape(M, nc, ns + 1), Vl[k])
            comps[k].append((V[k, :, :nb].reshape(M, nc, ns) + legs[:, :, 1:] - legs[:, :, :-1]).reshape(M, nb))
        offset += nb
    return jnp.stack([jnp.concatenate(ck, axis=1) * fr.stretch[k] for k, ck in enumerate(comps)])


def influence_values(method: VortexLattice, meshes, flight: FlightState) -> Influence:
    """`method.influence(meshes, flight, validate=False)` as constants (no derivative
    flows through it): with the native kernels where the assembled solve would use them
    (`uses_native_kernels`), else the JAX assembly under `stop_gradient`. For loops that
    freeze the influence at each iterate (the coupled Newton)."""
    meshes = tuple(meshes)
    native_values = uses_native_kernels(method, [m.shape for m in meshes], [m.symmetric for m in meshes])
    return jax.lax.stop_gradient(_influence(method, meshes, flight, native_values=native_values))


def _finish(meshes, fr: _Frame, flight, reference, gamma, v_ind, residual) -> VLMSolution:
    """Everything after the circulation: Kutta-Joukowski forces on the bound segments of
    `fr.geoms` with the induced velocity `v_ind` (N, 3) at their midpoints, strip loads,
    totals, coefficients and the Trefftz drag (trailing edges of `meshes`)."""
    geoms, symmetric = fr.geoms, fr.symmetric
    sizes = [g.areas.size for g in geoms]
    mid = _cat(geoms, "midpoints")
    dl = _cat(geoms, "bound_b") - _cat(geoms, "bound_a")
    F = flight.density * gamma[:, None] * jnp.cross(_onset(flight, reference, fr.v_inf, mid) + v_ind, dl)

    splits = np.cumsum(sizes)[:-1]
    F_s = jnp.split(F, splits)
    gam_s = jnp.split(gamma, splits)
    vind_s = jnp.split(v_ind, splits)
    q = flight.dynamic_pressure
    e_v = _unit(fr.v_inf)
    strip_forces, strip_moments, strip_points, strip_cl = [], [], [], []
    total_force = jnp.zeros(3)
    total_moment = jnp.zeros(3)
    mirror = jnp.asarray(_MIRROR)
    for m, g, Fk, sym in zip(meshes, geoms, F_s, symmetric):
        nc, ns = g.areas.shape
        Fk = Fk.reshape(nc, ns, 3)
        P = m.vertices
        qc_edge = P[0] + 0.25 * (P[-1] - P[0])  # (ns+1, 3) strip quarter-chord line
        sp = 0.5 * (qc_edge[:-1] + qc_edge[1:])
        sf = jnp.sum(Fk, axis=0)
        sm = jnp.sum(jnp.cross(g.midpoints - sp[None], Fk), axis=0)
        lift_dir = _unit(jnp.cross(e_v, _unit(qc_edge[1:] - qc_edge[:-1])))
        scl = jnp.sum(sf * lift_dir, axis=-1) / (q * jnp.sum(g.areas, axis=0))
        arm = g.midpoints - reference.point
        total_force = total_force + jnp.sum(sf, axis=0)
        total_moment = total_moment + jnp.sum(jnp.cross(arm, Fk), axis=(0, 1))
        if sym:
            Fm = Fk * mirror
            total_force = total_force + jnp.sum(Fm, axis=(0, 1))
            total_moment = total_moment + jnp.sum(
                jnp.cross(g.midpoints * mirror - reference.point, Fm), axis=(0, 1))
        strip_forces.append(sf)
        strip_moments.append(sm)
        strip_points.append(sp)
        strip_cl.append(scl)

    D_i = trefftz_drag(meshes, gam_s, fr.wake_dir, flight.density)
    S, c, b = reference.area, reference.chord, reference.span
    e_lift = jnp.stack([-jnp.sin(flight.alpha), 0.0 * flight.alpha, jnp.cos(flight.alpha)])
    loads = AeroLoads(
        strip_forces=tuple(strip_forces),
        strip_moments=tuple(strip_moments),
        strip_points=tuple(strip_points),
        strip_cl=tuple(strip_cl),
        total_force=total_force,
        total_moment=total_moment,
        CL=jnp.dot(total_force, e_lift) / (q * S),
        CD_induced=D_i / (q * S),
        CY=total_force[1] / (q * S),
        Cl=-total_moment[0] / (q * S * b),
        Cm=total_moment[1] / (q * S * c),
        Cn=-total_moment[2] / (q * S * b),
    )
    gam_out = tuple(gk.reshape(g.areas.shape) for gk, g in zip(gam_s, geoms))
    vind_out = tuple(vk.reshape(g.areas.shape + (3,)) for vk, g in zip(vind_s, geoms))
    return VLMSolution(loads, gam_out, geoms, vind_out, residual)


# ------------------------------------------------------------------ frozen influence


@eqx.filter_jit
def _influence(method: VortexLattice, meshes, flight: FlightState, native_values: bool = False) -> Influence:
    """The influence matrices of `meshes`; `native_values`: from the native kernels,
    values only (no derivative flows through them)."""
    fr = _frame(method, meshes, flight)
    if native_values:
        fr = jax.lax.stop_gradient(fr)
        matrix = lambda points, own=None: _native_velocity_matrix(method, fr, points, own)  # noqa: E731
    else:
        matrix = lambda points, own=None: _velocity_matrix(method, fr, points, own)  # noqa: E731
    V_c = matrix(_cat(fr.geoms, "collocation"))
    if method.near_field_induced:
        mid = _cat(fr.geoms, "midpoints")
        V_m = matrix(mid, np.arange(mid.shape[0]))
    else:
        V_m = None
    return Influence(V_c, V_m, jnp.asarray(flight.mach, float), fr.wake_dir, method.core_radius,
                     tuple(m.shape for m in meshes), fr.symmetric, method.wake)


@eqx.filter_jit
def _with_circulation(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                      influence: Influence) -> Influence:
    """`influence` with the circulation of its own meshes in `flight` (its frozen solve
    on them is the full one; no tangent flows into the stored circulation)."""
    gammas = _solve_frozen(method, meshes, flight, reference, influence).gamma
    gamma = jax.lax.stop_gradient(jnp.concatenate([g.reshape(-1) for g in gammas]))
    return eqx.tree_at(lambda i: i.circulation, influence, gamma, is_leaf=lambda x: x is None)


def _check_influence(method: VortexLattice, influence, meshes, flight: FlightState) -> Influence:
    """Refuse an `Influence` built for other meshes, another wake model, Mach number or
    core radius; returns `influence` (with the run-time checks in the graph under jit)."""
    if not isinstance(influence, Influence):
        raise JaxwingInputError(f"influence: must be an Influence (from VortexLattice.influence) or None, "
                                f"got {type(influence).__name__}")
    shapes = tuple(m.shape for m in meshes)
    if shapes != influence.shapes:
        raise JaxwingInputError(f"influence: built for surfaces with (nc, ns) panels {influence.shapes}, "
                                f"the meshes have {shapes}")
    symmetric = tuple(m.symmetric for m in meshes)
    if symmetric != influence.symmetric:
        raise JaxwingInputError(f"influence: built for symmetric flags {influence.symmetric}, "
                                f"the meshes have {symmetric}")
    if influence.wake != method.wake:
        raise JaxwingInputError(f"influence: built with wake={influence.wake!r}, the method has wake={method.wake!r}")
    if method.near_field_induced and influence.midpoint_velocity is None:
        raise JaxwingInputError("influence: built with near_field_induced=False (no midpoint velocities), "
                                "the method has near_field_induced=True")
    n = sum(nc * ns for nc, ns in shapes)
    for name in ("collocation_velocity", "midpoint_velocity"):
        x = getattr(influence, name)
        if x is not None and jnp.shape(x) != (3, n, n):
            raise JaxwingInputError(f"influence.{name}: expected shape {(3, n, n)}, got {jnp.shape(x)}")
    if influence.circulation is not None and jnp.shape(influence.circulation) != (n,):
        raise JaxwingInputError(f"influence.circulation: expected shape {(n,)}, got {jnp.shape(influence.circulation)}")
    msg_m = "flight.mach: differs from the Mach number the influence was built for (rebuild it)"
    msg_c = "method.core_radius: differs from the core radius the influence was built with"
    mach, core = flight.mach, method.core_radius
    if any(isinstance(x, jax.core.Tracer) for x in (mach, influence.mach, core, influence.core_radius)):
        # Checked on the matrix the frozen solve uses, so that the check stays in the graph.
        V = run_time_check(influence.collocation_velocity, jnp.abs(mach - influence.mach) > 1e-12, msg_m)
        V = run_time_check(V, core != influence.core_radius, msg_c)
        return eqx.tree_at(lambda i: i.collocation_velocity, influence, V)
    if abs(float(mach) - float(influence.mach)) > 1e-12:
        raise JaxwingInputError(f"{msg_m}: {float(mach)!r} against {float(influence.mach)!r}")
    if float(core) != float(influence.core_radius):
        raise JaxwingInputError(f"{msg_c}: {float(core)!r} against {float(influence.core_radius)!r}")
    return influence


def _times(V, gamma):
    """(M, 3) velocities of circulations `gamma` (N,) from a (3, M, N) velocity matrix."""
    k, m, n = V.shape
    return (V.reshape(k * m, n) @ gamma).reshape(k, m).T  # one matrix-vector product



def lu_factor(A: Float[Array, "N N"]):
    """LU factors (lu, permutation) of the influence matrix A, as those of A^T.

    Why A^T: LAPACK takes column-major matrices, and A is assembled row-major (one row
    per collocation point); A^T's column-major layout is A's row-major one, so XLA passes
    it without the transposing copy it makes for A (10 ms of a 1000-panel solve's ~50).
    The row permutation of the pivots comes from one native pass where the native
    kernels are available (`jax.scipy.linalg.lu_solve` rebuilds it per solve with an XLA
    loop of N iterations, 9 ms at N = 1000). Solve with `lu_solve`, which knows.

    Values only: the factors carry no derivative (as in `jnp.linalg.solve`, a solve is
    differentiated through its right-hand side, or through a `lax.custom_linear_solve`'s
    matrix-vector product). Under `vmap` the matrices are factored one after the other
    (`jaxwing._lapack`: jaxlib's batched LAPACK can deadlock XLA's thread pool)."""
    return _lu_factor(A)


@one_at_a_time  # under vmap one matrix at a time: see jaxwing/_lapack.py
def _lu_factor(A):
    lu, pivots, permutation = jax.lax.linalg.lu(A.T)
    if native.available():
        permutation = native.pivots_to_permutation(pivots)
    return lu, permutation


def lu_solve(factors, b, trans: bool = False):
    """x (N,) or (N, k) with A x = b (A^T x = b with `trans`), from `lu_factor(A)`.

    With M = A^T factored as M[p] = L U: A x = M^T x = b is U^T L^T (P x) = b, and
    A^T x = M x = b is L U x = b[p]. Differentiable (and transposable) in b, a
    `lax.custom_linear_solve`; the factors are constants. Under `vmap` over the factors
    one system after the other (`jaxwing._lapack`); over b alone one solve with the
    batch as extra right-hand sides."""
    lu, perm = jax.lax.stop_gradient(tuple(factors))
    B = b[:, None] if b.ndim == 1 else b
    x = jax.lax.custom_linear_solve(
        lambda v: _lu_matvec(lu, perm, v, trans), B,
        solve=lambda _, r: _LU_SOLVE[bool(trans)](lu, perm, r),
        transpose_solve=lambda _, r: _LU_SOLVE[not trans](lu, perm, r))
    return x[:, 0] if b.ndim == 1 else x


def _lu_matvec(lu, perm, x, trans: bool):
    """A x (A^T x with `trans`) from the factors: A = M^T = U^T L^T P."""
    L = jnp.tril(lu, -1) + jnp.eye(lu.shape[0], dtype=lu.dtype)
    U = jnp.triu(lu)
    if trans:
        return jnp.zeros_like(x).at[perm].set(L @ (U @ x), unique_indices=True)  # perm: a permutation
    return U.T @ (L.T @ x[perm])


def _lu_solve_values(lu, perm, B, trans: bool):
    tri = jax.lax.linalg.triangular_solve
    if trans:
        return tri(lu, tri(lu, B[perm], left_side=True, lower=True, unit_diagonal=True), left_side=True, lower=False)
    z = tri(lu, tri(lu, B, left_side=True, lower=False, transpose_a=True), left_side=True, lower=True,
            unit_diagonal=True, transpose_a=True)
    return jnp.zeros_like(z).at[perm].set(z, unique_indices=True)


def _solver(trans: bool):
    """`_lu_solve_values` whose vmap over the factors goes one system at a time (as
    `jaxwing._lapack.one_at_a_time`, where `BATCHED_LAPACK_CAN_HANG`), and over B alone
    folds the batch into columns."""

    @jax.custom_batching.custom_vmap
    def solve(lu, perm, B):
        return _lu_solve_values(lu, perm, B, trans)

    @solve.def_vmap
    def solve_vmap(axis_size, in_batched, lu, perm, B):
        lu_b, perm_b, B_b = in_batched
        if not (lu_b or perm_b):  # the batch as extra right-hand sides of one solve
            n, k = B.shape[1:]
            X = solve(lu, perm, jnp.moveaxis(B, 0, 1).reshape(n, axis_size * k))
            return jnp.moveaxis(X.reshape(n, axis_size, k), 1, 0), True
        full = lambda a, batched: a if batched else jnp.broadcast_to(a, (axis_size,) + a.shape)  # noqa: E731
        args = (full(lu, lu_b), full(perm, perm_b), full(B, B_b))
        if not BATCHED_LAPACK_CAN_HANG:  # this jaxlib's batched kernels are safe
            return jax.vmap(lambda *a: _lu_solve_values(*a, trans))(*args), True
        return jax.lax.map(lambda a: solve(*a), args), True

    return solve


_LU_SOLVE = {False: _solver(False), True: _solver(True)}

def _frozen_gamma(V_c, normals, rhs):
    """Solve (V_c . n) gamma = rhs with one LU factorisation. As in `jnp.linalg.solve`
    (a `lax.custom_linear_solve` on stop-gradient LU factors), but the matrix-vector
    product is n_i . (sum_j V_ij gamma_j), so a tangent of the normals costs O(N)
    (dn_i . (V gamma)_i) instead of forming an N x N tangent matrix."""
    A = jnp.einsum("kij,ik->ij", V_c, normals)
    lu_piv = lu_factor(jax.lax.stop_gradient(A))

    def matvec(x):
        return jnp.sum(normals * _times(V_c, x), axis=-1)

    gamma = jax.lax.custom_linear_solve(
        matvec, rhs,
        solve=lambda _, b: lu_solve(lu_piv, b),
        transpose_solve=lambda _, b: lu_solve(lu_piv, b, trans=True))
    return gamma, jax.lax.stop_gradient(A)


@eqx.filter_jit
def _solve_frozen(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                  influence: Influence) -> VLMSolution:
    fr = _frame(method, meshes, flight)  # geometry of the (deformed) meshes: normals, dl, points
    coll, normals = _cat(fr.geoms, "collocation"), _cat(fr.geoms, "normals")
    rhs = -jnp.sum(_onset(flight, reference, fr.v_inf, coll) * normals, axis=-1)
    geometry_change = _geometry_change(method, fr, influence)
    if geometry_change is not None:  # (A(X) - A(X0)) gamma0, to first order: zero in value
        rhs = rhs - geometry_change(lambda g: _cat(g, "collocation"), jax.lax.stop_gradient(normals))
    gamma, A = _frozen_gamma(influence.collocation_velocity, normals, rhs)
    g0 = jax.lax.stop_gradient(gamma)  # a diagnostic: no tangent
    residual = jnp.max(jnp.abs(A @ g0 - jax.lax.stop_gradient(rhs))) / jnp.maximum(
        jnp.max(jnp.abs(jax.lax.stop_gradient(rhs))), 1e-300)
    if method.near_field_induced:
        v_ind = _times(influence.midpoint_velocity, gamma)
        if geometry_change is not None:  # (V_m(X) - V_m(X0)) gamma0, per component
            mid = lambda g: _cat(g, "midpoints")
            v_ind = v_ind + jnp.stack([geometry_change(mid, jnp.broadcast_to(e, coll.shape), self_index=True)
                                       for e in jnp.eye(3)], axis=-1)
    else:
        v_ind = jnp.zeros_like(coll)
    return _finish(meshes, fr, flight, reference, gamma, v_ind, residual)


def linearisation(method: VortexLattice, meshes, flight: FlightState, reference: Reference, *,
                  collocation_velocity: bool = True) -> Linearisation:
    """The `Linearisation` of `method`'s solve of `meshes` in `flight` (values only: no
    derivative flows through it), with the native kernels where the assembled solve
    would use them, else from the JAX assembly. Inputs are not checked (callers check
    them, as the coupled solver does at its entry). `collocation_velocity=False`: w_0
    is not computed (NaN; on the native kernels one pass over the point-filament pairs
    fewer): such a linearisation serves `Assembled` (the solve of these very meshes),
    not the solve of other meshes."""
    meshes = tuple(meshes)
    return jax.lax.stop_gradient(_linearisation(method, meshes, flight, reference, collocation_velocity))


@eqx.filter_jit
def _linearisation(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                   collocation_velocity: bool = True) -> Linearisation:
    fr = _frame(method, meshes, flight)
    coll, normals, mid = _cat(fr.geoms, "collocation"), _cat(fr.geoms, "normals"), _cat(fr.geoms, "midpoints")
    rhs = -jnp.sum(_onset(flight, reference, fr.v_inf, coll) * normals, axis=-1)
    if _native_kernels(method, fr, coll.shape[0]):
        A = _native_matrix(method, fr, coll, normals)
        lu, perm = lu_factor(A)
        gamma = lu_solve((lu, perm), rhs)
        w = _native_velocity(method, fr, coll, gamma, skip_own=False) if collocation_velocity else None
        v = _native_velocity(method, fr, mid, gamma) if method.near_field_induced else jnp.zeros_like(mid)
    else:
        infl = _influence(method, meshes, flight)
        A = jnp.einsum("kij,ik->ij", infl.collocation_velocity, normals)
        lu, perm = lu_factor(A)
        gamma = lu_solve((lu, perm), rhs)
        w = _times(infl.collocation_velocity, gamma)
        v = _times(infl.midpoint_velocity, gamma) if method.near_field_induced else jnp.zeros_like(mid)
    if w is None or not collocation_velocity:
        w = jnp.full_like(coll, jnp.nan)
    residual = jnp.max(jnp.abs(A @ gamma - rhs)) / jnp.maximum(jnp.max(jnp.abs(rhs)), 1e-300)
    return Linearisation(gamma, w, v, lu, perm, residual, jnp.asarray(flight.mach, float), method.core_radius,
                         tuple(m.shape for m in meshes), fr.symmetric, method.wake)


def _check_linearisation(method: VortexLattice, lin: Linearisation, meshes, flight: FlightState) -> Linearisation:
    """Refuse a `Linearisation` of other meshes, another wake model or Mach number."""
    shapes, symmetric = tuple(m.shape for m in meshes), tuple(m.symmetric for m in meshes)
    if shapes != lin.shapes or symmetric != lin.symmetric:
        raise JaxwingInputError(f"influence: a Linearisation of surfaces {lin.shapes} (symmetric {lin.symmetric}), "
                                f"the meshes have {shapes} (symmetric {symmetric})")
    if lin.wake != method.wake:
        raise JaxwingInputError(f"influence: built with wake={lin.wake!r}, the method has wake={method.wake!r}")
    msg = "flight.mach: differs from the Mach number the linearisation was built for (rebuild it)"
    if isinstance(flight.mach, jax.core.Tracer) or isinstance(lin.mach, jax.core.Tracer):
        # tied to the circulation (what a linearised solve uses) and the LU (what an
        # `Assembled` solve reuses), so that either path keeps the check
        return eqx.tree_at(lambda x: (x.circulation, x.lu), lin,
                           run_time_check((lin.circulation, lin.lu), jnp.abs(flight.mach - lin.mach) > 1e-12, msg))
    if abs(float(flight.mach) - float(lin.mach)) > 1e-12:
        raise JaxwingInputError(f"{msg}: {float(flight.mach)!r} against {float(lin.mach)!r}")
    return lin


@eqx.filter_jit
def _solve_linearised(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                      lin: Linearisation) -> VLMSolution:
    gamma = lin.circulation + lu_solve(
        (lin.lu, lin.permutation), linearised_wash_residual(method, meshes, flight, reference, lin))
    return linearised_solution(method, meshes, flight, reference, lin, gamma)


def linearised_wash_residual(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                             lin: Linearisation) -> Float[Array, " N"]:
    """rhs - n . w_0 (N,) on `meshes`: the normal-wash residual of the reference
    circulation, whose solve with the reference LU is the circulation change. Panel i's
    depends on panel i's geometry only."""
    fr = _frame(method, meshes, flight)  # the (deformed) meshes: normals, points, bound vectors
    coll, normals = _cat(fr.geoms, "collocation"), _cat(fr.geoms, "normals")
    rhs = -jnp.sum(_onset(flight, reference, fr.v_inf, coll) * normals, axis=-1)
    return rhs - jnp.sum(normals * lin.collocation_velocity, axis=-1)  # A(n) Gamma_0 = n . w_0


def linearised_solution(method: VortexLattice, meshes, flight: FlightState, reference: Reference,
                        lin: Linearisation, gamma: Float[Array, " N"]) -> VLMSolution:
    """The loads of circulation `gamma` on `meshes` with the near-field velocity of the
    linearisation; a strip's loads depend on its own panels' geometry and circulation
    only."""
    return _finish(meshes, _frame(method, meshes, flight), flight, reference, gamma, lin.midpoint_velocity,
                   lin.residual)

def _geometry_change(method: VortexLattice, fr: _Frame, influence: Influence):
    """None without `influence.circulation`; else `change(points, W, self_index=False)`,
    (C,): W . (v(X) - v(X0)) to first order at the points X = `points(geoms)` (C, 3), v
    the velocity of the lattice with the influence's circulation, X0 = X held constant:
    zero in value, its tangent the change of the horseshoe geometry that the frozen
    matrices leave out.

    Linear in the displacements of the points and of the lattice nodes, with the
    coefficients (the derivative of every point-filament pair) from one reverse pass
    over the pairs; a tangent then costs a (C, nodes) contraction, so the forward-mode
    Jacobian w.r.t. many structural DOFs does not repeat the O(N^2) kernel work per
    direction. Memory: about a dozen floats per point-filament pair (the per-pair end
    point copies and their derivatives) plus 3 C x nodes (fine for design meshes; at
    1000 panels some hundred MB). The three midpoint components take one pass each."""
    if influence.circulation is None:
        return None
    sizes = np.cumsum([g.areas.size for g in fr.geoms])[:-1]
    gammas = [gk.reshape(g.areas.shape) for gk, g in zip(jnp.split(influence.circulation, sizes), fr.geoms)]
    sg = jax.lax.stop_gradient

    def change(points, W, self_index=False):
        X = points(fr.geoms)
        X0, W, C = sg(X), sg(W), X.shape[0]
        out, offset = 0.0, 0
        for g, G, sym in zip(fr.geoms, gammas, fr.symmetric):
            ia, ib, il, s, s_l = _surface_filaments(G)
            E = g.edge_points.reshape(-1, 3)
            E0 = sg(E)
            n_b = g.areas.size
            own, safe = None, None
            if self_index:
                f_own = np.where(np.arange(ia.size) < n_b, offset + np.arange(ia.size), -2)
                own = np.arange(C)[:, None] == f_own[None]
                safe = jnp.pad(sg(g.collocation).reshape(-1, 3), ((0, ia.size - n_b), (0, 0)))[None]
            per_pair = lambda idx: jnp.broadcast_to(E0[idx][None], (C, idx.size, 3))
            # constant coefficients (no tangent reaches them: a batched tangent here
            # would batch the whole pass over the pairs)
            dX, dA, dB, dL = jax.grad(_pair_wash, argnums=(0, 2, 3, 4))(
                X0, W, per_pair(ia), per_pair(ib), per_pair(il), sg(s), sg(s_l), safe, own, sym, sg(fr.stretch),
                sg(fr.wake_dir_stretched), sg(method.core_radius))
            dE = jnp.zeros((C,) + E.shape, E.dtype).at[:, ia].add(dA).at[:, ib].add(dB).at[:, il].add(dL)
            # point i moves: its own row only; lattice node k moves: every point
            out = out + jnp.sum(dX * (X - X0), axis=-1) + jnp.einsum("ckj,kj->c", dE, E - E0)
            offset += n_b
        return out

    return change


# ------------------------------------------------------------------------ Trefftz plane


def trefftz_drag(meshes, gammas, wake_dir, density) -> Float[Array, ""]:
    """Induced drag (N) from the Trefftz plane far behind the wing.

    The wake is the set of trailing vortex lines leaving the trailing-edge vertices along
    `wake_dir`; strip j of a surface carries the total circulation G_j = sum_i gamma_ij,
    so edge j sheds G_{j-1} - G_j. With the normal velocity V_n induced by these infinite
    lines (2-D point vortices in the plane normal to `wake_dir`) at the middle of each
    strip's projected trailing edge, D = -(rho/2) sum_j G_j V_n,j l_j (midpoint rule).
    Mirror images of symmetric surfaces are included (and their drag added).
    """
    d = wake_dir
    mirror = jnp.asarray(_MIRROR)

    def project(p):
        return p - jnp.sum(p * d, axis=-1, keepdims=True) * d

    pts, strengths, symm = [], [], []
    for m, gk in zip(meshes, gammas):
        nc, ns = m.shape
        G = jnp.sum(gk.reshape(nc, ns), axis=0)
        shed = jnp.concatenate([G[:1], G[1:] - G[:-1], -G[-1:]])  # G_j - G_{j-1}
        pts.append(project(m.vertices[-1]))
        strengths.append(-shed)  # vorticity along +d shed at edge j: G_{j-1} - G_j
        symm.append(m.symmetric)

    def v2d(x, p0, s):  # (K,3) points, (E,3) vortex points, (E,) strengths along +d
        r = x[:, None, :] - p0[None]
        r2 = jnp.sum(r * r, axis=-1) + _TINY**2
        return jnp.sum((s / (2 * jnp.pi * r2))[..., None] * jnp.cross(d, r), axis=1)

    drag = 0.0
    for k, (m, gk) in enumerate(zip(meshes, gammas)):
        nc, ns = m.shape
        G = jnp.sum(gk.reshape(nc, ns), axis=0)
        te = pts[k]
        x = 0.5 * (te[:-1] + te[1:])
        seg = te[1:] - te[:-1]
        length = jnp.sqrt(jnp.sum(seg * seg, axis=-1))
        n = jnp.cross(d, seg / length[:, None])
        v = jnp.zeros_like(x)
        for p0, s, sym in zip(pts, strengths, symm):
            v = v + v2d(x, p0, s)
            if sym:
                v = v + mirror * v2d(x * mirror, p0, s)
        dk = -0.5 * density * jnp.sum(G * jnp.sum(v * n, axis=-1) * length)
        drag = drag + (2.0 * dk if m.symmetric else dk)
    return drag


# ------------------------------------------------------------------------- derivatives


class AeroDerivatives(eqx.Module):
    """Stability and control derivatives by forward-mode AD (per radian).

    Attributes:
        CL, Cm, Cl: the coefficients at the given state.
        CL_alpha, Cm_alpha: d/d alpha.
        Cl_delta: (n_controls,) d Cl / d control deflection.
        Cl_p: d Cl / d p_hat, p_hat = p b / (2 V), p the right-wing-down roll rate.
        CL_delta: (n_controls,) d CL / d deflection.
        For a model with symmetric (half) surfaces the lateral derivatives (Cl_delta,
        Cl_p) are NaN: a half model cannot represent an antisymmetric perturbation.
    """

    CL: Float[Array, ""]
    Cm: Float[Array, ""]
    Cl: Float[Array, ""]
    CL_alpha: Float[Array, ""]
    Cm_alpha: Float[Array, ""]
    CL_delta: Float[Array, " n_controls"]
    Cl_delta: Float[Array, " n_controls"]
    Cl_p: Float[Array, ""]


def aero_derivatives(method: VortexLattice, meshes, flight: FlightState,
                     reference: Reference) -> AeroDerivatives:
    """CL_alpha, Cm_alpha, CL_delta, Cl_delta and Cl_p by one forward-mode Jacobian (one
    batched jvp per input through the solve, reusing the LU factors), not by finite
    differences."""
    meshes = tuple(meshes) if isinstance(meshes, (tuple, list)) else (meshes,)
    meshes, flight, reference = _validate(method, meshes, flight, reference)
    return _derivatives(method, meshes, flight, reference)


@eqx.filter_jit
def _derivatives(method, meshes, flight, reference):
    half = any(m.symmetric for m in meshes)
    n_ctrl = flight.control_deflections.shape[0]
    to_p = 2.0 * flight.airspeed / reference.span  # p = p_hat 2V/b

    def coeffs(x):
        roll = jnp.array([-1.0, 0.0, 0.0]) * x[-1] * to_p  # right-wing-down p: rates = (-p, 0, 0)
        f = eqx.tree_at(lambda s: (s.alpha, s.control_deflections, s.rates), flight,
                        (x[0], x[1:1 + n_ctrl], flight.rates + roll))
        loads = _solve(method, meshes, f, reference).loads
        return jnp.stack([loads.CL, loads.Cm, loads.Cl])

    x0 = jnp.concatenate([flight.alpha[None], flight.control_deflections, jnp.zeros(1)])
    y0 = coeffs(x0)
    J = jax.jacfwd(coeffs)(x0)
    lateral = jnp.nan if half else 1.0
    return AeroDerivatives(
        CL=y0[0], Cm=y0[1], Cl=y0[2],
        CL_alpha=J[0, 0], Cm_alpha=J[1, 0],
        CL_delta=J[0, 1:1 + n_ctrl],
        Cl_delta=J[2, 1:1 + n_ctrl] * lateral,
        Cl_p=J[2, -1] * lateral,
    )
