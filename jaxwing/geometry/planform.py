"""Wing planform: partitions, control surfaces, lifting surfaces and their summaries.

Axes: jaxwing body axes, x aft (downstream), y toward the right wing tip, z up. SI units
(m) and radians throughout; the aircraft files' `_deg` keys are converted by the loader.

Construction of a surface (all differentiable in the partition parameters):

* A partition k has a spanwise axis s_k = (0, cos G, sin G), G = `dihedral` (a rotation
  in the y-z plane about x; G = 90 deg: a vertical fin growing up, G = 180 deg: a
  surface pointing inboard, upside down). Its upper side is n_k = x x s_k (+z for
  G = 0). The quarter-chord line runs straight from the root quarter-chord point Q_k
  to Q_{k+1} = Q_k + span (tan(sweep) x + s_k): `span` is the length in the y-z plane
  (before sweep), `sweep` the quarter-chord sweep.
* Partition k + 1 starts at the tip section of partition k: the same quarter-chord
  point, chord and twist (its `root_chord` and `root_twist` must equal the tip values
  of partition k; they are checked, and the inboard tip values are the ones used), so
  the quarter-chord line is continuous with a kink at the joint.
* Sections are streamwise: untwisted, the chord runs along +x from the leading edge
  (Q - c/4 x) to the trailing edge (Q + 3c/4 x). Twist turns a section about its
  quarter-chord point, about the section's spanwise axis a, nose toward the upper side
  n (nose up for |dihedral| < 90 deg): chord direction d = cos(t) x - sin(t) (x x a).
  The convention is continuous in the dihedral (no flip at 90 deg, where a fin's twist
  is a toe angle), so a partition with |dihedral| > 90 deg (pointing inboard: the rear
  wing of a box-wing, the upper wing of a C-wing) is upside down: its upper side n, its
  positive twist and its positive camber face down, and a physical nose-up twist is
  negative there. The mesh normal cross(i, j) is n on every partition, which is what the
  VLM's camber and control signs refer to.
  The axis a is s_k at a surface's tip, the mitre (bisector) direction
  (s_{k-1} + s_k)/|...| at a joint between partitions, and y at the root of a symmetric
  surface (its root section lies in the plane of symmetry, so the mirror image closes
  exactly); at the root of a non-symmetric surface it is s_0.
* Inside a partition the surface is ruled: leading and trailing edges are straight
  lines between the partition's end sections; chord and twist vary (almost exactly)
  linearly. Thickness ratio and spar positions vary linearly from the partition's
  `root_*` to its `tip_*` values and may jump at a joint.
* `root_leading_edge` is the leading edge of the root section before twist (twist turns
  it about the quarter chord), unless `root_trailing_edge` is given: then the root
  section is exactly that segment. `attach_to_tip` uses this to start a surface at the
  tip section of another, so that joined meshes (box-wing, C-wing, winglets) share
  their edge vertices bit for bit.
* Spanwise fractions eta (controls) are fractions of the surface's total length in the
  y-z plane, sum(span_k), from its root.
"""

from __future__ import annotations

from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxwing._checks import JaxwingInputError, check_finite, check_positive, check_range, check_shape, run_time_check

_f = lambda x: jnp.asarray(x, dtype=float)
#: Spacings of the mesh stations (`jaxwing.geometry.mesh.spacing`): "uniform";
#: "cosine", dense at both ends of every partition (AVL's Sspace 1); "sine", dense at
#: a partition's tip end (AVL's Sspace -2). Non-uniform ones put the collocation
#: points at the spacing parameter's midpoints (`SurfaceMesh.collocation_span`).
SPACINGS = ("uniform", "cosine", "sine")


def _concrete(*xs) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))


class Partition(eqx.Module):
    """One trapezoidal partition of a lifting surface (all scalars are 0-d float arrays).

    Attributes:
        span: length between root and tip sections in the y-z plane (before sweep), m.
        root_chord, tip_chord: streamwise chords, m.
        sweep: quarter-chord sweep, rad (positive: tip aft).
        dihedral: rotation of the partition in the y-z plane about x, rad.
        root_twist, tip_twist: section incidence, rad, nose toward the upper side
            (nose up for |dihedral| < 90 deg) positive, about the quarter chord.
        root_thickness_ratio, tip_thickness_ratio: t/c.
        root_front_spar, tip_front_spar, root_rear_spar, tip_rear_spar: spar positions,
            chord fractions from the leading edge.
        n_span: static, number of spanwise panels.
    """

    span: Float[Array, ""]
    root_chord: Float[Array, ""]
    tip_chord: Float[Array, ""]
    sweep: Float[Array, ""]
    dihedral: Float[Array, ""]
    root_twist: Float[Array, ""]
    tip_twist: Float[Array, ""]
    root_thickness_ratio: Float[Array, ""]
    tip_thickness_ratio: Float[Array, ""]
    root_front_spar: Float[Array, ""]
    tip_front_spar: Float[Array, ""]
    root_rear_spar: Float[Array, ""]
    tip_rear_spar: Float[Array, ""]
    n_span: int = eqx.field(static=True)

    def __init__(self, span, root_chord, tip_chord=None, sweep=0.0, dihedral=0.0,
                 root_twist=0.0, tip_twist=None, root_thickness_ratio=0.12,
                 tip_thickness_ratio=None, front_spar=0.15, rear_spar=0.65,
                 tip_front_spar=None, tip_rear_spar=None, n_span=8):
        """Keyword defaults: tip_* = root_* values; `front_spar`/`rear_spar` are the root
        spar positions (and the tip ones unless `tip_front_spar`/`tip_rear_spar`)."""
        pick = lambda tip, root: root if tip is None else tip
        self.span = _f(span)
        self.root_chord = _f(root_chord)
        self.tip_chord = _f(pick(tip_chord, root_chord))
        self.sweep = _f(sweep)
        self.dihedral = _f(dihedral)
        self.root_twist = _f(root_twist)
        self.tip_twist = _f(pick(tip_twist, root_twist))
        self.root_thickness_ratio = _f(root_thickness_ratio)
        self.tip_thickness_ratio = _f(pick(tip_thickness_ratio, root_thickness_ratio))
        self.root_front_spar = _f(front_spar)
        self.tip_front_spar = _f(pick(tip_front_spar, front_spar))
        self.root_rear_spar = _f(rear_spar)
        self.tip_rear_spar = _f(pick(tip_rear_spar, rear_spar))
        if not isinstance(n_span, (int, np.integer)) or isinstance(n_span, bool):
            raise JaxwingInputError(f"n_span: must be an int, got {n_span!r}")
        self.n_span = int(n_span)

    @property
    def axis(self) -> Float[Array, " 3"]:
        """Unit spanwise axis (0, cos dihedral, sin dihedral) in the y-z plane."""
        return jnp.stack([jnp.zeros_like(self.dihedral), jnp.cos(self.dihedral), jnp.sin(self.dihedral)])


class ControlSurface(eqx.Module):
    """A trailing-edge control surface (flap, aileron, elevator, rudder).

    Attributes:
        name: static label.
        eta_start, eta_end: spanwise extent as fractions of the surface's total span
            (length in the y-z plane from the root), 0 <= eta_start < eta_end <= 1.
        hinge: hinge line position, chord fraction in (0, 1); the panels behind it move.
        antisymmetric: static; on a full-span mesh the mirrored (left) side gets gain -1
            (ailerons); otherwise +1 (flaps, elevators).
        index: static, index into `FlightState.control_deflections`.
    """

    name: str = eqx.field(static=True)
    eta_start: Float[Array, ""]
    eta_end: Float[Array, ""]
    hinge: Float[Array, ""]
    antisymmetric: bool = eqx.field(static=True)
    index: int = eqx.field(static=True)

    def __init__(self, name, eta_start, eta_end, hinge=0.75, antisymmetric=False, index=0):
        self.name = str(name)
        self.eta_start = _f(eta_start)
        self.eta_end = _f(eta_end)
        self.hinge = _f(hinge)
        self.antisymmetric = bool(antisymmetric)
        self.index = int(index)


class LiftingSurface(eqx.Module):
    """A lifting surface: a chain of partitions from a root section.

    Attributes:
        name: static label (used in error messages).
        root_leading_edge: (3,) m, body axes; the leading edge of the untwisted root
            section (or, with `root_trailing_edge`, of the root section as given).
        partitions: tuple of `Partition`, root to tip (see the module docstring for
            how they join).
        controls: tuple of `ControlSurface`.
        camber, camber_position: NACA 4-digit mean line, maximum camber and its position
            (chord fractions); camber 0 (default) is a flat plate.
        root_trailing_edge: (3,) m or None; if given, the root section is the segment
            root_leading_edge -> root_trailing_edge (see `attach_to_tip`).
        n_chord: static, chordwise panels.
        span_spacing, chord_spacing: static, one of `SPACINGS` (spanwise: per partition;
            chordwise: "cosine" clusters at the leading and trailing edges).
        symmetric: static; the surface is mirrored about y = 0 (its half is modelled).
    """

    name: str = eqx.field(static=True)
    root_leading_edge: Float[Array, " 3"]
    partitions: tuple
    controls: tuple
    camber: Float[Array, ""]
    camber_position: Float[Array, ""]
    root_trailing_edge: Optional[Float[Array, " 3"]]
    n_chord: int = eqx.field(static=True)
    span_spacing: str = eqx.field(static=True)
    chord_spacing: str = eqx.field(static=True)
    symmetric: bool = eqx.field(static=True)

    def __init__(self, name, root_leading_edge, partitions, controls=(), n_chord=4,
                 span_spacing="uniform", chord_spacing="uniform", symmetric=True,
                 camber=0.0, camber_position=0.4, root_trailing_edge=None):
        self.name = str(name)
        self.root_leading_edge = _f(root_leading_edge)
        self.partitions = tuple(partitions)
        self.controls = tuple(controls)
        self.camber = _f(camber)
        self.camber_position = _f(camber_position)
        self.root_trailing_edge = None if root_trailing_edge is None else _f(root_trailing_edge)
        self.n_chord = n_chord
        self.span_spacing = span_spacing
        self.chord_spacing = chord_spacing
        self.symmetric = bool(symmetric)

    def __check_init__(self):
        _validate(self)

    @property
    def n_span(self) -> int:
        """Total spanwise panels of the (half) surface."""
        return sum(p.n_span for p in self.partitions)


# ---------------------------------------------------------------------------- checks


def _validate(s: LiftingSurface):
    """Raise `JaxwingInputError` naming the surface, partition and field. Values that
    are traced (surface built inside jit) cannot be inspected and are skipped."""
    who = f"surface {s.name!r}"
    if not s.partitions:
        raise JaxwingInputError(f"{who}: partitions: at least one partition is needed")
    if not all(isinstance(p, Partition) for p in s.partitions):
        raise JaxwingInputError(f"{who}: partitions: must be Partition objects")
    if not all(isinstance(c, ControlSurface) for c in s.controls):
        raise JaxwingInputError(f"{who}: controls: must be ControlSurface objects")
    if not isinstance(s.n_chord, (int, np.integer)) or isinstance(s.n_chord, bool) or s.n_chord < 1:
        raise JaxwingInputError(f"{who}: n_chord: must be an int >= 1, got {s.n_chord!r}")
    for field in ("span_spacing", "chord_spacing"):
        if getattr(s, field) not in SPACINGS:
            raise JaxwingInputError(f"{who}: {field}: must be one of {SPACINGS}, got {getattr(s, field)!r}")
    check_shape(f"{who}: root_leading_edge", s.root_leading_edge, (3,))
    if s.root_trailing_edge is not None:
        check_shape(f"{who}: root_trailing_edge", s.root_trailing_edge, (3,))
    for k, p in enumerate(s.partitions):
        pw = f"{who} partition {k}"
        if p.n_span < 1:
            raise JaxwingInputError(f"{pw}: n_span: must be >= 1, got {p.n_span}")
        for field in ("span", "root_chord", "tip_chord", "sweep", "dihedral", "root_twist",
                      "tip_twist", "root_thickness_ratio", "tip_thickness_ratio", "root_front_spar",
                      "tip_front_spar", "root_rear_spar", "tip_rear_spar"):
            check_shape(f"{pw}: {field}", getattr(p, field), ())
    if not _concrete(s):
        return
    check_finite(f"{who}: root_leading_edge", s.root_leading_edge)
    for k, p in enumerate(s.partitions):
        pw = f"{who} partition {k}"
        for field in ("span", "root_chord", "tip_chord"):
            check_positive(f"{pw}: {field}", getattr(p, field))
        for field in ("sweep", "root_twist", "tip_twist"):
            check_range(f"{pw}: {field}", getattr(p, field), -np.pi / 2, np.pi / 2, inclusive=False)
        check_finite(f"{pw}: dihedral", p.dihedral)
        for end in ("root", "tip"):
            check_range(f"{pw}: {end}_thickness_ratio", getattr(p, f"{end}_thickness_ratio"), 0.0, 0.4)
            if float(getattr(p, f"{end}_thickness_ratio")) == 0.0:
                raise JaxwingInputError(f"{pw}: {end}_thickness_ratio: must lie in (0, 0.4], got 0.0")
            fs, rs = getattr(p, f"{end}_front_spar"), getattr(p, f"{end}_rear_spar")
            check_range(f"{pw}: {end}_front_spar", fs, 0.0, 1.0)
            check_range(f"{pw}: {end}_rear_spar", rs, 0.0, 1.0)
            if not float(fs) < float(rs):
                raise JaxwingInputError(
                    f"{pw}: {end}_front_spar: must lie ahead of {end}_rear_spar, got {float(fs)} >= {float(rs)}")
        if k > 0:
            q = s.partitions[k - 1]
            if abs(float(p.root_chord) - float(q.tip_chord)) > 1e-9 * float(q.tip_chord):
                raise JaxwingInputError(
                    f"{pw}: root_chord: must equal the tip_chord of partition {k - 1} (the partitions "
                    f"share that section), got {float(p.root_chord)} != {float(q.tip_chord)}")
            if abs(float(p.root_twist) - float(q.tip_twist)) > 1e-12:
                raise JaxwingInputError(
                    f"{pw}: root_twist: must equal the tip_twist of partition {k - 1} (shared section), "
                    f"got {float(p.root_twist)} != {float(q.tip_twist)}")
            if abs(np.cos(float(p.dihedral) - float(q.dihedral)) + 1.0) < 1e-9:
                raise JaxwingInputError(f"{pw}: dihedral: folds back onto partition {k - 1} (180 deg kink)")
    if s.root_trailing_edge is not None:
        check_finite(f"{who}: root_trailing_edge", s.root_trailing_edge)
        c = float(jnp.linalg.norm(s.root_trailing_edge - s.root_leading_edge))
        c0 = float(s.partitions[0].root_chord)
        if abs(c - c0) > 1e-9 * c0:
            raise JaxwingInputError(
                f"{who}: partition 0: root_chord: must equal the length of the given root section "
                f"|root_trailing_edge - root_leading_edge| = {c}, got {c0}")
    check_range(f"{who}: camber", s.camber, -0.2, 0.2)
    check_range(f"{who}: camber_position", s.camber_position, 0.0, 1.0, inclusive=False)
    spans = []
    for c in s.controls:
        cw = f"{who} control {c.name!r}"
        check_range(f"{cw}: eta_start", c.eta_start, 0.0, 1.0)
        check_range(f"{cw}: eta_end", c.eta_end, 0.0, 1.0)
        if not float(c.eta_start) < float(c.eta_end):
            raise JaxwingInputError(f"{cw}: eta_start: must be < eta_end, got {float(c.eta_start)} >= {float(c.eta_end)}")
        check_range(f"{cw}: hinge", c.hinge, 0.0, 1.0, inclusive=False)
        if c.index < 0:
            raise JaxwingInputError(f"{cw}: index: must be >= 0, got {c.index}")
        for other, a, b in spans:
            if float(c.eta_start) < b and a < float(c.eta_end):
                raise JaxwingInputError(f"{cw}: eta_start/eta_end: overlaps control {other!r}")
        spans.append((c.name, float(c.eta_start), float(c.eta_end)))


def checked_on_host(surface: LiftingSurface) -> bool:
    """True for a concrete `surface`, after checking it on the host (`_validate`, so a
    surface changed since construction, e.g. by `eqx.tree_at`, is checked too); False
    for a traced one.

    The jitted geometry programs (`surface_mesh`, `elastic_axis`) take this as a static
    flag and trace a host-checked surface under `trusted_inputs()`: with their run-time
    guards (host callbacks) they were recompiled in every run, because JAX never writes
    a program with a host callback to the persistent cache. A traced surface keeps its
    guards (a separate compilation, keyed by the flag)."""
    if not _concrete(surface):
        return False
    _validate(surface)
    return True


# -------------------------------------------------------------------------- sections


class Sections(eqx.Module):
    """The end sections of a surface's partitions (P + 1 of them, root first).

    Attributes:
        leading_edge, trailing_edge: (P+1, 3) m, twisted sections.
        quarter_chord: (P+1, 3) m, quarter-chord points (the kinks of the c/4 line).
        chord: (P+1,) m.
    """

    leading_edge: Float[Array, "p1 3"]
    trailing_edge: Float[Array, "p1 3"]
    quarter_chord: Float[Array, "p1 3"]
    chord: Float[Array, " p1"]


def _unit(v):
    return v / jnp.linalg.norm(v)


@eqx.filter_jit
def sections(surface: LiftingSurface) -> Sections:
    """End sections of every partition, built as described in the module docstring."""
    parts = surface.partitions
    ex = jnp.array([1.0, 0.0, 0.0])
    ey = jnp.array([0.0, 1.0, 0.0])
    axes = [p.axis for p in parts]
    P = len(parts)
    twist_axis = [ey if surface.symmetric else axes[0]]
    twist_axis += [_unit(axes[k - 1] + axes[k]) for k in range(1, P)]
    twist_axis += [axes[-1]]
    chords = [parts[0].root_chord] + [p.tip_chord for p in parts]
    twists = [parts[0].root_twist] + [p.tip_twist for p in parts]

    def direction(twist, a):  # x turned by `twist` about a (a is orthogonal to x)
        return jnp.cos(twist) * ex - jnp.sin(twist) * jnp.cross(ex, a)

    if surface.root_trailing_edge is None:
        q = surface.root_leading_edge + 0.25 * chords[0] * ex
        d = direction(twists[0], twist_axis[0])
        le, te = [q - 0.25 * chords[0] * d], [q + 0.75 * chords[0] * d]
    else:
        le, te = [surface.root_leading_edge], [surface.root_trailing_edge]
        q = 0.75 * le[0] + 0.25 * te[0]
    qs = [q]
    for k, p in enumerate(parts):
        q = q + p.span * (jnp.tan(p.sweep) * ex + axes[k])
        d = direction(twists[k + 1], twist_axis[k + 1])
        qs.append(q)
        le.append(q - 0.25 * chords[k + 1] * d)
        te.append(q + 0.75 * chords[k + 1] * d)
    if surface.root_trailing_edge is not None:
        chords[0] = jnp.linalg.norm(te[0] - le[0])
    le = jnp.stack(le)
    # Guards for values that the construction checks could not see (a surface changed
    # under jit/grad, e.g. by an optimiser through `eqx.tree_at`): raised at run time.
    spans = jnp.stack([p.span for p in parts])
    sweeps = jnp.stack([p.sweep for p in parts])
    bad = jnp.any(jnp.stack(chords) <= 0) | jnp.any(spans <= 0) | jnp.any(jnp.abs(sweeps) >= jnp.pi / 2)
    le = run_time_check(le, bad, f"surface {surface.name!r}: a partition span or chord is not positive, or a "
                               f"sweep is not inside (-90, 90) deg")
    return Sections(le, jnp.stack(te), jnp.stack(qs), jnp.stack(chords))


def tip_leading_edge(surface: LiftingSurface) -> Float[Array, " 3"]:
    """Leading edge of the tip section (twisted), m."""
    return sections(surface).leading_edge[-1]


def tip_trailing_edge(surface: LiftingSurface) -> Float[Array, " 3"]:
    """Trailing edge of the tip section (twisted), m."""
    return sections(surface).trailing_edge[-1]


def attach_to_tip(parent: LiftingSurface, name: str, partitions, controls=(), *,
                  span_spacing=None, camber=None, camber_position=None) -> LiftingSurface:
    """A surface whose root section is the tip section of `parent`.

    The new surface starts exactly at the parent's (twisted) tip section; its mesh
    uses the parent's chordwise count and spacing, so the two meshes share the edge
    vertices exactly (bit for bit), and so do the elastic axes if the spar positions
    agree there. The first partition's `root_chord` and `root_twist` are replaced by
    the parent's tip values (the section is shared; the chord is differentiable through
    the parent). `symmetric` is inherited (a symmetric parent's attached fin is
    mirrored with it). Examples: a winglet or tip fin (dihedral 90 deg), the C-wing's
    upper wing pointing inboard (dihedral 180 deg: upside down, see the module notes),
    a box-wing's rear wing (attached to the tip fin, pointing inboard and down).
    """
    last = parent.partitions[-1]
    partitions = tuple(partitions)
    first = eqx.tree_at(lambda p: (p.root_chord, p.root_twist), partitions[0], (last.tip_chord, last.tip_twist))
    s = sections(parent)
    return LiftingSurface(
        name, s.leading_edge[-1], (first,) + partitions[1:], controls, n_chord=parent.n_chord,
        span_spacing=parent.span_spacing if span_spacing is None else span_spacing,
        chord_spacing=parent.chord_spacing, symmetric=parent.symmetric,
        camber=parent.camber if camber is None else camber,
        camber_position=parent.camber_position if camber_position is None else camber_position,
        root_trailing_edge=s.trailing_edge[-1])


# ------------------------------------------------------------------------- summaries


class Planform(eqx.Module):
    """Planform summary of one surface, mirror image included for a symmetric surface.
    Twist is ignored (the planform is that of the untwisted surface).

    Attributes:
        area: reference area, m^2: true area of the (flat, untwisted) surface, measured
            in the partitions' own planes (the "wetted" reference of OpenAeroStruct, one
            side; a fin counts fully). Both halves for a symmetric surface.
        projected_area: area projected onto the x-y plane, m^2 (0 for a vertical fin).
        span: length of the surface in the y-z plane, m (tip to tip for a symmetric
            surface: 2 sum(span_k)).
        projected_span: extent in y, m (2 sum(span_k |cos dihedral_k|) if symmetric).
        mean_aerodynamic_chord: (1/S) integral c^2 ds, m.
        mac_leading_edge: (3,) m, leading edge of the MAC: the chord-weighted mean of
            the leading-edge line, (1/S) integral c x_le ds (right half of a symmetric
            surface; its y is the spanwise MAC station).
        mac_quarter_chord: (3,) m, mac_leading_edge + MAC/4 x.
        mean_geometric_chord: area / span, m.
        aspect_ratio: span^2 / area.
        taper_ratio: tip chord of the last partition / root chord of the first.
    """

    area: Float[Array, ""]
    projected_area: Float[Array, ""]
    span: Float[Array, ""]
    projected_span: Float[Array, ""]
    mean_aerodynamic_chord: Float[Array, ""]
    mac_leading_edge: Float[Array, " 3"]
    mac_quarter_chord: Float[Array, " 3"]
    mean_geometric_chord: Float[Array, ""]
    aspect_ratio: Float[Array, ""]
    taper_ratio: Float[Array, ""]


@eqx.filter_jit
def planform(surface: LiftingSurface) -> Planform:
    """Closed-form planform summary (exact for the trapezoidal partitions)."""
    ex = jnp.array([1.0, 0.0, 0.0])
    flat = eqx.tree_at(lambda s: [p.tip_twist for p in s.partitions] + [s.partitions[0].root_twist],
                       surface, [jnp.zeros(())] * (len(surface.partitions) + 1))
    sec = sections(flat)
    le = sec.leading_edge
    c = sec.chord
    b = jnp.stack([p.span for p in surface.partitions])
    cr, ct = c[:-1], c[1:]
    area_k = 0.5 * b * (cr + ct)
    area = jnp.sum(area_k)
    proj = jnp.sum(area_k * jnp.abs(jnp.cos(jnp.stack([p.dihedral for p in surface.partitions]))))
    c2 = jnp.sum(b * (cr**2 + cr * ct + ct**2) / 3.0)
    # integral of c(t) x_le(t) dt for two linear functions of t
    cx = jnp.sum(b[:, None] * (cr[:, None] * le[:-1] / 3.0 + (cr[:, None] * le[1:] + ct[:, None] * le[:-1]) / 6.0
                               + ct[:, None] * le[1:] / 3.0), axis=0)
    mac = c2 / area
    mac_le = cx / area
    length = jnp.sum(b)
    yext = jnp.sum(b * jnp.abs(jnp.cos(jnp.stack([p.dihedral for p in surface.partitions]))))
    m = 2.0 if surface.symmetric else 1.0
    span = m * length
    return Planform(
        area=m * area, projected_area=m * proj, span=span, projected_span=m * yext,
        mean_aerodynamic_chord=mac, mac_leading_edge=mac_le, mac_quarter_chord=mac_le + 0.25 * mac * ex,
        mean_geometric_chord=m * area / span, aspect_ratio=span**2 / (m * area),
        taper_ratio=c[-1] / c[0])


# ---------------------------------------------------------------- aircraft files


def lifting_surface(definition, first_control_index: int = 0) -> LiftingSurface:
    """A `LiftingSurface` from a parsed definition (`jaxwing.io.aircraft.Surface`: SI and
    radians). Its controls get consecutive indices from `first_control_index`."""
    parts = tuple(
        Partition(p.span_m, p.root_chord_m, p.tip_chord_m, sweep=p.sweep_rad, dihedral=p.dihedral_rad,
                  root_twist=p.root_twist_rad, tip_twist=p.tip_twist_rad,
                  root_thickness_ratio=p.root_thickness_ratio, tip_thickness_ratio=p.tip_thickness_ratio,
                  front_spar=p.front_spar[0], tip_front_spar=p.front_spar[1], rear_spar=p.rear_spar[0],
                  tip_rear_spar=p.rear_spar[1], n_span=p.n_span)
        for p in definition.partitions)
    controls = tuple(ControlSurface(c.name, c.eta_start, c.eta_end, hinge=c.hinge, antisymmetric=c.antisymmetric,
                                    index=first_control_index + i) for i, c in enumerate(definition.controls))
    return LiftingSurface(definition.name, definition.root_leading_edge_m, parts, controls,
                          n_chord=definition.n_chord, span_spacing=definition.spacing,
                          chord_spacing=definition.chord_spacing, symmetric=definition.symmetric)


def lifting_surfaces(aircraft) -> tuple[LiftingSurface, ...]:
    """All surfaces of a parsed aircraft (`jaxwing.io.aircraft.Aircraft`), with control
    indices in file order (the order of `Aircraft.controls` and of the flight state's
    control deflections)."""
    out, k = [], 0
    for s in aircraft.surfaces:
        out.append(lifting_surface(s, k))
        k += len(s.controls)
    return tuple(out)
