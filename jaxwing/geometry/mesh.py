"""Aerodynamic panel meshes of lifting surfaces (`SurfaceMesh`).

Vertex (i, j) of a surface lies on the straight chord of spanwise station j, at chord
fraction xi_i from its leading edge (i = 0) to its trailing edge (i = nc):
v = (1 - xi) LE_j + xi TE_j; stations j run from the root (0) to the tip (ns), and the
stations of partition k are LE_j = (1 - t) LE_k + t LE_{k+1} (likewise TE) with t
uniform or cosine-spaced in [0, 1] (see `jaxwing.geometry.planform` for the sections).
The mesh stays flat (a ruled surface through the chord lines); camber only tilts the
panel normals through `SurfaceMesh.camber_slope`, as in TORNADO and dAEDalus.

Orientation: i runs aft and j along the surface, so cross(i, j) is the surface's upper
side (+z for a flat right wing) on every mesh, mirrored halves included: the VLM's
normal convention and camber sign (`jaxwing.aerodynamics.vlm`) hold everywhere.

Control surfaces: a strip carries a control's deflection in proportion to the part of
its span that lies inside [eta_start, eta_end] (gain = covered fraction of the strip,
so the control's total effect does not depend on where the strip edges fall; for small
angles a half-covered strip deflected by delta carries the lift and moment increments
of half its span deflected by delta). A panel of such a strip moves when its chordwise
mid-point lies behind the hinge (the hinge moves to the nearest chordwise panel
boundary). Where two controls share a strip it goes to the one covering more of it. A
control that ends up with no panel is an error.
"""

from __future__ import annotations

import contextlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import JaxwingInputError, leading_message, run_time_check, trusted_inputs
from jaxwing.geometry.planform import SPACINGS, LiftingSurface, _concrete, checked_on_host, sections

_MIRROR = np.array([1.0, -1.0, 1.0])


class SurfaceMesh(eqx.Module):
    """Panel mesh of one lifting surface (a wing half, a full wing, a fin, ...).

    Attributes:
        vertices: (nc+1, ns+1, 3) panel corner points, m. Index i runs chordwise from
            the leading edge (0) to the trailing edge (nc); index j runs spanwise along
            the surface (from root to tip for a half wing; from left tip to right tip
            for a full-span wing).
        camber_slope: (nc, ns) local camber-line slope, rad: the panel normal is tilted
            by this angle about the panel's spanwise axis (0 for a flat plate).
        control_index: (nc, ns) int, index into `FlightState.control_deflections` of the
            control surface a panel belongs to, -1 for none.
        control_gain: (nc, ns) multiplier of that deflection (e.g. +1 on the right and -1
            on the left aileron, so one deflection gives an antisymmetric roll input).
            Positive deflection is trailing edge down.
        symmetric: static flag; the surface is mirrored about the y = 0 plane (half model
            of a symmetric flight state).
        collocation_span: static, None (collocation points at mid-span of every panel)
            or ns fractions in (0, 1): where along each panel's span, from edge j to
            edge j+1, its collocation point lies. A non-uniform spanwise spacing
            x(u) puts them at the midpoints in the spacing parameter u (as AVL does;
            `jaxwing.geometry.mesh.spacing`): with the geometric midpoints a cosine
            lattice converges at first order only, like a uniform one.
    """

    vertices: Float[Array, "nc1 ns1 3"]
    camber_slope: Float[Array, "nc ns"]
    control_index: Int[Array, "nc ns"]
    control_gain: Float[Array, "nc ns"]
    symmetric: bool = eqx.field(static=True, default=False)
    collocation_span: tuple | None = eqx.field(static=True, default=None)

    @property
    def shape(self) -> tuple[int, int]:
        """(nc, ns): chordwise and spanwise panel counts."""
        nc1, ns1, _ = self.vertices.shape
        return nc1 - 1, ns1 - 1


def _spacing_function(kind: str):
    if kind == "uniform":
        return lambda u: u
    if kind == "cosine":
        return lambda u: 0.5 * (1.0 - np.cos(np.pi * u))
    if kind == "sine":
        return lambda u: np.sin(0.5 * np.pi * u)
    raise JaxwingInputError(f"spacing: must be one of {SPACINGS}, got {kind!r}")


def spacing(n: int, kind: str) -> np.ndarray:
    """(n+1,) static fractions t = x(u) in [0, 1] at u = k / n, exactly 0 and 1 at the
    ends."""
    t = _spacing_function(kind)(np.arange(n + 1) / n)
    t[0], t[-1] = 0.0, 1.0
    return t


def collocation_fractions(n: int, kind: str) -> np.ndarray:
    """(n,) where along each of the n intervals of `spacing(n, kind)` its midpoint in
    the spacing parameter u lies, as a fraction of the interval: AVL's placement of
    the collocation points (0.5 for "uniform"). With the geometric midpoints instead, a
    cosine lattice's lift converges at first order in 1/n only."""
    t = spacing(n, kind)
    mid = _spacing_function(kind)((np.arange(n) + 0.5) / n)
    return (mid - t[:-1]) / (t[1:] - t[:-1])


def chord_fractions(surface: LiftingSurface) -> np.ndarray:
    """(nc+1,) chordwise vertex fractions xi of the surface's mesh."""
    return spacing(surface.n_chord, surface.chord_spacing)


def span_stations(surface: LiftingSurface) -> tuple[np.ndarray, np.ndarray]:
    """Static description of the ns+1 spanwise stations, root to tip.

    Returns (partition, t): station j lies in partition `partition[j]` at parameter
    `t[j]` in [0, 1]; a joint between partitions k and k+1 is (k, 1.0).
    """
    part, ts = [0], [0.0]
    for k, p in enumerate(surface.partitions):
        t = spacing(p.n_span, surface.span_spacing)[1:]
        part += [k] * p.n_span
        ts += list(t)
    return np.asarray(part), np.asarray(ts)


@eqx.filter_jit
def station_edges(surface: LiftingSurface):
    """Leading and trailing edges (ns+1, 3) m of the spanwise stations (twisted)."""
    sec = sections(surface)
    part, t = span_stations(surface)
    t = jnp.asarray(t)[:, None]
    le = (1.0 - t) * sec.leading_edge[part] + t * sec.leading_edge[part + 1]
    te = (1.0 - t) * sec.trailing_edge[part] + t * sec.trailing_edge[part + 1]
    return le, te


@eqx.filter_jit
def station_eta(surface: LiftingSurface) -> Float[Array, " ns1"]:
    """Spanwise fraction eta (length in the y-z plane from the root over the total)."""
    part, t = span_stations(surface)
    b = jnp.stack([p.span for p in surface.partitions])
    start = jnp.concatenate([jnp.zeros(1), jnp.cumsum(b)])
    return (start[part] + jnp.asarray(t) * b[part]) / start[-1]


def naca_camber_slope(xi, camber, position):
    """Slope dz/dx of the NACA 4-digit mean line at chord fractions xi."""
    p = position
    fore = 2.0 * camber / p**2 * (p - xi)
    aft = 2.0 * camber / (1.0 - p) ** 2 * (p - xi)
    return jnp.where(xi < p, fore, aft)


def _controls(surface: LiftingSurface, xi: np.ndarray):
    """control_index (nc, ns), right-side gain and mirrored-side gain (nc, ns)."""
    nc, ns = surface.n_chord, surface.n_span
    eta = station_eta(surface)
    lo, hi = eta[:-1], eta[1:]
    xi_mid = jnp.asarray(0.5 * (xi[:-1] + xi[1:]))
    index = -jnp.ones((nc, ns), int)
    gain = jnp.zeros((nc, ns))
    gain_left = jnp.zeros((nc, ns))
    covered = []
    for c in surface.controls:
        # fraction of each strip's span inside the control
        frac = jnp.clip(jnp.minimum(hi, c.eta_end) - jnp.maximum(lo, c.eta_start), 0.0) / (hi - lo)
        mask = (xi_mid[:, None] > c.hinge) & (frac > 1e-9)[None, :] & (frac[None, :] > jnp.abs(gain))
        covered.append(jnp.any(mask))
        index = jnp.where(mask, c.index, index)
        gain = jnp.where(mask, frac[None, :], gain)
        gain_left = jnp.where(mask, (-1.0 if c.antisymmetric else 1.0) * frac[None, :], gain_left)
    return index, gain, gain_left, jnp.stack(covered) if covered else jnp.ones(0, bool)


def _half_arrays(surface: LiftingSurface):
    xi = chord_fractions(surface)
    le, te = station_edges(surface)
    x = jnp.asarray(xi)[:, None, None]
    vertices = (1.0 - x) * le[None] + x * te[None]  # (nc+1, ns+1, 3)
    x34 = jnp.asarray(xi[:-1] + 0.75 * (xi[1:] - xi[:-1]))  # collocation points
    slope = jnp.arctan(naca_camber_slope(x34, surface.camber, surface.camber_position))
    camber = jnp.broadcast_to(slope[:, None], (surface.n_chord, surface.n_span))
    index, gain, gain_left, covered = _controls(surface, xi)
    return vertices, camber, index, gain, gain_left, covered


@eqx.filter_jit
def _mesh_arrays(surface: LiftingSurface, mode: str, trusted: bool):
    """(vertices, camber, index, gain), per-control `covered` flags, `off_plane` flag;
    mode "half", "full" (left tip to right tip) or "mirror" (the mirror image alone);
    `trusted` (static): the surface was checked on the host (`checked_on_host`) and is
    traced under `trusted_inputs()`; it keys the compilation apart from a traced one's."""
    with trusted_inputs() if trusted else contextlib.nullcontext():
        vertices, camber, index, gain, gain_left, covered = _half_arrays(surface)
    off_plane = jnp.zeros((), bool)
    if mode == "half":
        return (vertices, camber, index, gain), covered, off_plane
    left = ((vertices * _MIRROR)[:, ::-1], camber[:, ::-1], index[:, ::-1], gain_left[:, ::-1])
    if mode == "mirror":
        return left, covered, off_plane
    scale = jnp.max(jnp.abs(vertices)) + 1.0
    off_plane = jnp.max(jnp.abs(vertices[:, 0, 1])) > 1e-12 * scale
    full = (jnp.concatenate([left[0][:, :-1], vertices], axis=1),
            *(jnp.concatenate([a, b], axis=1) for a, b in zip(left[1:], (camber, index, gain))))
    return full, covered, off_plane


@leading_message()
def _checked(surface: LiftingSurface, mode: str):
    """Mesh arrays, with a control that covers no panel, or a full-span mesh of a
    surface whose root is off the plane y = 0, raised as an error (at run time under
    an outer jit)."""
    arrays, covered, off_plane = _mesh_arrays(surface, mode, checked_on_host(surface))
    problems = [(~covered[k], f"surface {surface.name!r} control {c.name!r}: covers no panel of the mesh: "
                 f"refine n_span or n_chord") for k, c in enumerate(surface.controls)]
    problems.append((off_plane, f"surface {surface.name!r}: root_leading_edge: a full-span mesh needs the root "
                     f"section in the plane y = 0; use mirrored_surface_mesh for a surface away from it"))
    vertices = arrays[0]
    for bad, msg in problems:
        if _concrete(bad):
            if bool(bad):
                raise JaxwingInputError(msg)
        else:
            vertices = run_time_check(vertices, bad, msg)
    return (vertices,) + tuple(arrays[1:])


def surface_mesh(surface: LiftingSurface, full_span: bool = False) -> SurfaceMesh:
    """The panel mesh of a surface.

    Args:
        surface: the lifting surface.
        full_span: static. False: the modelled half (root to tip), `symmetric` as the
            surface. True, for a symmetric surface: one mesh from the left tip to the
            right tip (2 ns strips, the mirror image of the half mesh about y = 0 then
            the half mesh, sharing the root station), `symmetric=False`, antisymmetric
            controls with gain -1 on the left. Needs the root section in the plane
            y = 0; a surface away from it (a tip fin) is mirrored on its own with
            `mirrored_surface_mesh`. For a non-symmetric surface (a fin) it is ignored.

    Returns:
        `SurfaceMesh` with vertices (nc+1, ns+1, 3) m (ns doubled for full span).
    """
    frac = span_collocation(surface)
    if full_span and surface.symmetric:
        return SurfaceMesh(*_checked(surface, "full"), False, _mirrored(frac, full=True))
    return SurfaceMesh(*_checked(surface, "half"), surface.symmetric, frac)


def span_collocation(surface: LiftingSurface) -> tuple | None:
    """`SurfaceMesh.collocation_span` of the half mesh, root to tip: None for a
    uniform spacing, else the midpoints in the spacing parameter of every partition's
    panels (`collocation_fractions`)."""
    if surface.span_spacing == "uniform":
        return None
    return tuple(float(f) for p in surface.partitions for f in collocation_fractions(p.n_span, surface.span_spacing))


def _mirrored(frac, full: bool):
    if frac is None:
        return None
    left = tuple(1.0 - f for f in frac[::-1])
    return left + frac if full else left


def mirrored_surface_mesh(surface: LiftingSurface) -> SurfaceMesh:
    """The mirror image (about y = 0) of the half mesh as a mesh of its own, stations
    ordered from the mirrored tip to the mirrored root (so that cross(i, j) stays the
    upper side), `symmetric=False`, antisymmetric controls with gain -1. Together with
    `surface_mesh(surface)` (made non-symmetric) it models both sides of a surface that
    does not touch y = 0, such as the tip fins of a box-wing in a roll case."""
    return SurfaceMesh(*_checked(surface, "mirror"), False, _mirrored(span_collocation(surface), full=False))


def strip_points(mesh: SurfaceMesh) -> Float[Array, "ns 3"]:
    """Midpoints of the strips' quarter-chord lines, m: the reference points of the
    strip loads in `AeroLoads` (LE + (TE - LE)/4 at both edge stations, averaged)."""
    q = 0.75 * mesh.vertices[0] + 0.25 * mesh.vertices[-1]
    return 0.5 * (q[:-1] + q[1:])


def panel_projected_areas(vertices: Float[Array, "nc1 ns1 3"], normal=(0.0, 0.0, 1.0)) -> Float[Array, "nc ns"]:
    """Signed area of each quadrilateral panel projected onto the plane normal to
    `normal` (half the cross product of its diagonals), m^2."""
    return _projected_areas(vertices, jnp.asarray(normal, dtype=float))


@jax.jit
def _projected_areas(vertices, normal):
    d1 = vertices[1:, 1:] - vertices[:-1, :-1]
    d2 = vertices[:-1, 1:] - vertices[1:, :-1]
    return 0.5 * jnp.cross(d1, d2) @ normal
