"""From an `Aircraft` to the aeroelastic model and the dead loads of a load case.

`DesignModel` holds everything of one aircraft that does not change while the wingbox
is sized: the aeroelastic model (jig meshes, beam line, reference), the wingbox outer
geometry at both ends of every element, the material, the point masses (engines,
gear), the fuel distribution and the secondary-structure fraction. Only the
thicknesses (arrays of a fixed shape) change between sizing iterations, so every
jitted solve compiles once per aircraft (`with_thicknesses` swaps the section
stiffness with `eqx.tree_at`).

Thicknesses live at the beam nodes (`WingboxThicknesses` of (n_nodes,) arrays) and
vary linearly along each element, as the box geometry does: the walls follow the
internal forces, which are sized where they are known (at the nodes), and the mass
and the stiffness of every element are integrated over that linear distribution
(`jaxwing.structures.section.tapered_section_stiffness`). A wall sized per element
for the larger moment of its two ends would carry an O(h) excess that no design has.

Scope:
    * one symmetric lifting surface carrying the whole aircraft's lift (the seed's
      wing-only model, 4.2.1), modelled as a half wing clamped at the root (y = 0);
      by default the file's first symmetric surface. A box-wing or C-wing is one such
      surface folded into a chain (front wing, tip fin, rear wing); where the file
      joins it to another surface (`[[joints]]`, the box-wing's rear wing on the fin)
      that node is clamped, the other surface taken as rigid (`_joint_supports`);
      other surfaces (vertical tails) are not modelled;
      symmetric load cases. Antisymmetric cases (roll) run on the full-span model
      (`full_span=True`: left tip to right tip, clamped at the centre node); the
      sized design stays symmetric (`fold_half`).
    * material: the file's allowables at limit load (`allowable_stress_pa`,
      `allowable_shear_pa`, the factor of safety included), i.e. a `Material` with
      sigma_yield = allowable and safety_factor = 1. The built-in fleet gives the
      seed's 250 MPa as the tensile *yield* with FoS 1.5 (seed eq. 9 and 2.5: limit
      loads against yield / 1.5, "equivalent to a layout for the ultimate load with the
      yield tensile strength"; the successor dAEDalusNXT multiplies the loads by its
      safety_factor 1.5 against 250 MPa), so sigma_alw = 166.7 MPa, and the shear
      allowable by eq. 10, 0.55 yield / FoS = 91.7 MPa. Read as the allowable itself
      (the first version), the A320 wingbox came out at 3020 kg instead of 5637 kg
      and its root skin at 7.8 mm instead of the thesis's 11.5 mm.
    * engine thrust is not applied (a small chordwise load; the seed's sizing cases
      do not list it).

Dead loads of a case (`dead_loads`), all in global axes along -z (the body normal;
the seed applies the load factor along the wing's vertical axis) and multiplied by the
load factor n (inertial relief):
    wingbox weight          rho A per element (the section's `mass_per_length`);
    secondary structure     `secondary_mass_kg` (one side) spread uniformly per unit
                            beam length over the whole half span (seed 3.2.2, 4.2.1);
    ribs                    the eq. 16 rib mass, spread the same way (the seed counts
                            ribs in the wingbox mass; they are inertial relief too);
    wing fuel               half the case's wing fuel on this side, over the fuelled
                            span [eta_start, eta_end], per element proportional to
                            its box volume h w L inside that span;
    engines, gear           point masses at their station, shared by the two nodes of
                            the element it lies on in proportion to the distance
                            (linear interpolation), each part with the offset from
                            its node to the true c.g., so force and moment about any
                            point are those of the mass itself; a point mass at the
                            nearest node would move the inboard bending moment by up
                            to half an element times its weight.
Eta is the fraction of the surface span measured along the beam line in the y-z
plane (the file's convention: partition spans in the y-z plane).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxwing._checks import JaxwingInputError
from jaxwing.aerodynamics.interface import FlightState, Reference, flight_state
from jaxwing.coupling.equilibrium import AeroelasticModel, RollInertia
from jaxwing.geometry.elastic_axis import ElasticAxis, elastic_axis, mesh_beam_map
from jaxwing.geometry.mesh import surface_mesh
from jaxwing.geometry.planform import lifting_surfaces
from jaxwing.loads.atmosphere import G0
from jaxwing.loads.cases import LoadCase, roll_acceleration_loads, roll_inertia_kg_m2
from jaxwing.structures.end_forces import ChainEnds, chain_ends
from jaxwing.structures.loads import Loads, PointMasses, distributed_load, gravity_loads, point_mass_total
from jaxwing.structures.material import Material
from jaxwing.structures.model import beam_model
from jaxwing.structures.section import (
    WingboxGeometry, WingboxThicknesses, element_mean, tapered_section_stiffness,
)


class DesignModel(eqx.Module):
    """One aircraft's half-wing sizing model (see the module docstring).

    Attributes:
        aero: `AeroelasticModel` with the current section stiffness.
        axis: the `ElasticAxis` of the half wing (root node 0, clamped).
        geometry: `WingboxGeometry` at both ends of every element, (n_elem, 2)
            arrays (outer box h, w).
        ends: `ChainEnds` of the beam (how shear and torque reach the nodes,
            `jaxwing.structures.end_forces`).
        material: `Material` (allowables of the file, FoS included).
        point_masses: engines and gear on this side (`PointMasses`), or None.
        fuel_fraction: (n_elem,) share of the modelled part's wing fuel on each
            element (sums to 1, or all 0 without fuel).
        node_eta: (n_nodes,) eta of every node (from the root, on either side).
        secondary_fraction: secondary structure / total wing mass, -.
        wing_area_m2: planform area of the whole wing (both sides), m^2.
        root_thickness_m, tip_thickness_m: maximum airfoil thickness at root and tip, m.
        secondary_mass_kg: fixed secondary structure mass of the whole wing, kg (the
            seed's input, 3.2.2 and 4.2.1); 0 means `secondary_fraction` of the
            computed wing mass instead.
        rib_root_m, rib_tip_m: the root and tip lengths in the bracket of the rib
            formula (seed eq. 16, `jaxwing.design.mass`), m: the airfoil thicknesses
            (Torenbeek's form, as EMWET uses it; the default) or the chords, as the
            seed's text writes it (`--sizing seed`, `with_rib_chords`).
        fuselage_radius_m: half the fuselage width, m (NaN where the file gives none).
        rest_roll_inertia_kg_m2: the file's roll inertia of everything the wing model
            does not hold (fuselage, payload, tail), kg m^2, or NaN: estimated per
            case (`roll_inertia_loads`).
        mirror: 2.0 for the half model of a symmetric wing (masses count both sides),
            1.0 for the full-span model.
        names: static, names of the point masses.
    """

    aero: AeroelasticModel
    axis: ElasticAxis
    geometry: WingboxGeometry
    ends: ChainEnds
    material: Material
    point_masses: PointMasses | None
    fuel_fraction: Float[Array, " e"]
    node_eta: Float[Array, " n"]
    secondary_fraction: Float[Array, ""]
    wing_area_m2: Float[Array, ""]
    root_thickness_m: Float[Array, ""]
    tip_thickness_m: Float[Array, ""]
    secondary_mass_kg: Float[Array, ""]
    rib_root_m: Float[Array, ""]
    rib_tip_m: Float[Array, ""]
    fuselage_radius_m: Float[Array, ""]
    rest_roll_inertia_kg_m2: Float[Array, ""]
    mirror: float = eqx.field(static=True, default=2.0)
    names: tuple = eqx.field(static=True, default=())

    @property
    def n_elements(self) -> int:
        return self.axis.n_elements

    @property
    def n_nodes(self) -> int:
        return self.axis.nodes.shape[0]

    @property
    def n_half_nodes(self) -> int:
        """Nodes of the half wing, root to tip (the design's thickness arrays)."""
        return self.axis.nodes.shape[0] - self.axis.root_node

    @property
    def full_span(self) -> bool:
        return self.axis.root_node > 0

    @property
    def element_lengths(self) -> Float[Array, " e"]:
        return self.aero.structure.element_lengths()

    def at_ends(self, t: WingboxThicknesses) -> WingboxThicknesses:
        """Nodal thicknesses (n_nodes,) -> their values at both ends of every element,
        (n_elem, 2)."""
        el = self.aero.structure.elements
        return jax.tree.map(lambda a: a[el], t)

    def with_thicknesses(self, t: WingboxThicknesses) -> "DesignModel":
        """The same model with the section stiffness of nodal thicknesses `t`
        ((n_nodes,) arrays, m), linear along each element."""
        sec = tapered_section_stiffness(self.geometry, self.at_ends(t), self.material)
        return eqx.tree_at(lambda d: d.aero.structure.section, self, sec)


def with_rib_chords(dm: DesignModel, aircraft) -> DesignModel:
    """`dm` with the rib formula's bracket read as the seed's text writes eq. 16: the
    root and tip chords of the designed surface instead of the airfoil thicknesses."""
    parts = [s for s in aircraft.surfaces if s.symmetric][0].partitions
    return eqx.tree_at(lambda d: (d.rib_root_m, d.rib_tip_m), dm,
                       (jnp.asarray(parts[0].root_chord_m, float), jnp.asarray(parts[-1].tip_chord_m, float)))


def design_material(aircraft) -> Material:
    """The `Material` of the file with its allowables as given (FoS included):
    sigma_alw = `allowable_stress_pa`, tau_alw = `allowable_shear_pa`."""
    m = aircraft.material
    ratio = min(1.0, m.allowable_shear_pa / m.allowable_stress_pa)
    return Material(E=m.youngs_modulus_pa, G=m.shear_modulus_pa, rho=m.density_kg_m3,
                    sigma_yield=m.allowable_stress_pa, safety_factor=1.0, shear_yield_ratio=ratio)


def _node_eta(nodes: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(nodes[:, 1:], axis=0), axis=1)  # y-z plane lengths
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return s / s[-1]


def _station(nodes: np.ndarray, eta_nodes: np.ndarray, eta: float):
    """((node a, weight of a), (node b, weight of b), point on the beam line at eta):
    the two nodes of the element that holds eta (increasing `eta_nodes`) and the
    linear interpolation weights of the station between them."""
    p = np.array([np.interp(eta, eta_nodes, nodes[:, k]) for k in range(3)])
    b = int(np.clip(np.searchsorted(eta_nodes, eta, side="right"), 1, len(eta_nodes) - 1))
    a = b - 1
    w = float(np.clip((eta - eta_nodes[a]) / (eta_nodes[b] - eta_nodes[a]), 0.0, 1.0))
    return (a, 1.0 - w), (b, w), p


def _overlap(a0, a1, b0, b1):
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


#: The spanwise spacing of a model's mesh where `n_span` sets it (`with_mesh`): cosine
#: within every partition, the partitions split at the control edges (`split_at_controls`),
#: collocation points at the spacing parameter's midpoints (AVL's Sspace 1 with
#: sections at the aileron ends, `jaxwing.geometry.mesh.collocation_fractions`). A
#: uniform lattice's loads converge at first order only (the tip's square-root
#: loading): the B747's mass changed by -2.0 % and -1.4 % from 16 to 32 to 64 elements.
DEFAULT_SPAN_SPACING = "cosine"


def with_mesh(aircraft, n_span: int | None = None, n_chord: int | None = None, span_spacing: str | None = None):
    """A copy of `aircraft` whose surfaces have `n_span` spanwise panels (= beam
    elements) in total, spread over the partitions (split at the control edges first,
    `split_at_controls`) by `panel_counts`, `n_chord` chordwise panels, and the
    spanwise spacing `span_spacing` (one of `jaxwing.geometry.planform.SPACINGS`;
    None: `DEFAULT_SPAN_SPACING` where `n_span` is given, else the file's). Equal
    numbers give models of equal array shapes across aircraft (one compilation)."""
    import dataclasses as dc

    surfaces = []
    for s in aircraft.surfaces:
        parts = s.partitions if n_span is None else split_at_controls(s)
        if n_span is not None:
            if n_span < len(parts):
                raise JaxwingInputError(f"n_span: {n_span} panels for surface {s.name!r} of {len(parts)} partitions; "
                                        "need at least one per partition")
            k = panel_counts([p.span_m for p in parts], n_span)
            parts = tuple(dc.replace(p, n_span=int(n)) for p, n in zip(parts, k))
        surfaces.append(dc.replace(s, partitions=parts, n_chord=s.n_chord if n_chord is None else int(n_chord),
                                   spacing=span_spacing or (s.spacing if n_span is None else DEFAULT_SPAN_SPACING)))
    return dc.replace(aircraft, surfaces=tuple(surfaces))


#: the coarsest panel count whose proportions finer meshes keep (`panel_counts`)
BASE_PANELS = 16


def panel_counts(spans_m, n: int) -> np.ndarray:
    """(p,) panels per partition, `n` in all.

    A mesh of 2n panels halves every panel of the mesh of n (per partition, in the
    spacing parameter), so a refinement study refines every partition alike and the
    error falls at the method's rate: for even n with n / 2 >= max(`BASE_PANELS`, p)
    the counts are twice those of n / 2. Otherwise they are in proportion to the spans,
    largest remainders first, at least one each (taken back from the partitions most
    above their share). Counts rounded afresh on every mesh change the relative
    resolution of short partitions (the slivers next to an aileron edge stay at one
    panel from 16 to 48 panels), which leaves the aileron's rolling moment
    non-monotone in n, in AVL as in jaxwing (docs/validation.md)."""
    spans = np.asarray(spans_m, float)
    if n < len(spans):
        raise JaxwingInputError(f"n_span: {n} panels for {len(spans)} partitions; need at least one per partition")
    if n % 2 == 0 and n // 2 >= max(BASE_PANELS, len(spans)):
        return 2 * panel_counts(spans, n // 2)
    share = n * spans / spans.sum()
    k = np.maximum(np.floor(share).astype(int), 1)
    while k.sum() > n:
        k[np.argmax(np.where(k > 1, k - share, -np.inf))] -= 1
    for i in np.argsort(-(share - k), kind="stable")[: n - k.sum()]:
        k[i] += 1
    return k


def split_at_controls(surface) -> tuple:
    """The partitions of a `jaxwing.aircraft.Surface` split where a control surface's
    span ends inside one (the same planform: every quantity of a partition is linear
    along it), so that mesh stations and beam nodes lie on the control edges, as AVL
    places its sections there: a control covering part of a strip is otherwise one
    more first-order error in the roll cases' aileron moment."""
    import dataclasses as dc

    parts = list(surface.partitions)
    total = sum(p.span_m for p in parts)
    cuts = sorted({c for ctl in surface.controls for c in (ctl.eta_start, ctl.eta_end)})
    out, start = [], 0.0
    for p in parts:
        lo, hi = start / total, (start + p.span_m) / total
        inner = [(c - lo) / (hi - lo) for c in cuts if lo + 1e-6 < c < hi - 1e-6]
        lin = lambda a, b, f: a + f * (b - a)  # noqa: E731

        def section(f):  # chord and twist of the ruled surface's section at f: the
            # chord vector is the linear blend of the end sections' chord vectors
            x = lin(p.root_chord_m * math.cos(p.root_twist_rad), p.tip_chord_m * math.cos(p.tip_twist_rad), f)
            z = lin(p.root_chord_m * math.sin(p.root_twist_rad), p.tip_chord_m * math.sin(p.tip_twist_rad), f)
            return math.hypot(x, z), math.atan2(z, x)

        for f0, f1 in zip([0.0] + inner, inner + [1.0]):
            (c0, tw0), (c1, tw1) = section(f0), section(f1)
            out.append(dc.replace(
                p, span_m=(f1 - f0) * p.span_m, root_chord_m=c0, tip_chord_m=c1, root_twist_rad=tw0, tip_twist_rad=tw1,
                root_thickness_ratio=lin(p.root_thickness_ratio, p.tip_thickness_ratio, f0),
                tip_thickness_ratio=lin(p.root_thickness_ratio, p.tip_thickness_ratio, f1),
                front_spar=(lin(*p.front_spar, f0), lin(*p.front_spar, f1)),
                rear_spar=(lin(*p.rear_spar, f0), lin(*p.rear_spar, f1))))
        start += p.span_m
    return tuple(out)


def build_design_model(aircraft, thicknesses: WingboxThicknesses | None = None, *,
                       surface: str | None = None, full_span: bool = False,
                       n_span: int | None = None, n_chord: int | None = None,
                       n_point_masses: int | None = None, span_spacing: str | None = None) -> DesignModel:
    """The half-wing `DesignModel` of `aircraft` (a parsed `jaxwing.aircraft.Aircraft`).

    Args:
        thicknesses: initial nodal thicknesses ((n_nodes,) arrays), m; default 10 mm skins and
            spars (any start converges; the sizing loop replaces them).
        surface: name of the sized surface; default the first one. It must be
            symmetric (a wing) and the only surface (multi-surface configurations are
            not built here yet).
        full_span: build the whole wing, left tip to right tip, clamped at the
            centre node (for antisymmetric cases: roll); masses are not mirrored.
            Thicknesses stay per element of the full beam; see `fold_half` /
            `unfold_half` for the symmetric design's half parametrisation.
        n_span, n_chord, span_spacing: mesh override (`with_mesh`): total spanwise
            panels (= beam elements of the half wing), chordwise panels and the
            spanwise spacing; default the file's mesh, and with `n_span` the design
            mesh (`DEFAULT_SPAN_SPACING`, partitions split at the control edges).
        n_point_masses: pad the engines and gear of the model (both sides of a
            full-span one) to this many items (zero-mass entries at the root node;
            each item is shared by two nodes, two entries), so that aircraft with
            different numbers of engines give models of the same shapes.
    """
    if n_span is not None or n_chord is not None or span_spacing is not None:
        aircraft = with_mesh(aircraft, n_span, n_chord, span_spacing)
    surfs = lifting_surfaces(aircraft)
    names = [s.name for s in aircraft.surfaces]
    if surface is None:  # the wing: the first symmetric surface
        sym = [s.name for s in aircraft.surfaces if s.symmetric]
        if not sym:
            raise JaxwingInputError(f"{aircraft.name}: no symmetric lifting surface (wing) to design")
        surface = sym[0]
    name = surface
    if name not in names:
        raise JaxwingInputError(f"surface: no surface named {name!r}; have {names}")
    idx = names.index(name)
    sdef, surf = aircraft.surfaces[idx], surfs[idx]
    if not sdef.symmetric:
        raise JaxwingInputError(f"surface {name!r}: the design pipeline needs a symmetric wing")

    mesh = surface_mesh(surf, full_span=full_span)
    axis = elastic_axis(surf, full_span=full_span)
    geometry = WingboxGeometry.from_axis(axis)
    material = design_material(aircraft)
    ne = axis.n_elements
    if thicknesses is None:
        thicknesses = WingboxThicknesses.uniform(jnp.full(ne + 1, 0.01), jnp.full(ne + 1, 0.01))
    el = np.stack([np.arange(ne), np.arange(1, ne + 1)], axis=1)
    sec = tapered_section_stiffness(geometry, jax.tree.map(lambda a: a[el], thicknesses), material)
    clamped, pinned = [axis.root_node], []
    for node, kind in _joint_supports(aircraft, name, axis):
        (clamped if kind == "rigid" else pinned).append(node)
    ends = chain_ends(el, clamped + pinned)
    structure = beam_model(axis.nodes, sec, axis.up, clamped=tuple(clamped), pinned=tuple(pinned))
    ar = aircraft.aero_reference
    ref = Reference(jnp.asarray(ar.area_m2), jnp.asarray(ar.chord_m), jnp.asarray(ar.span_m),
                    jnp.asarray(ar.moment_point_m, float))
    aero = AeroelasticModel(structure, (mesh,), (mesh_beam_map(axis),), ref)

    nodes = np.asarray(axis.nodes)
    r = axis.root_node
    eta = np.zeros(len(nodes))
    eta[r:] = _node_eta(nodes[r:])
    if r > 0:  # left half, eta measured from the root to the left tip
        eta[: r + 1] = _node_eta(nodes[: r + 1][::-1])[::-1]

    # Engines and gear on this surface: right-side station, mirrored by symmetry.
    pm_node, pm_mass, pm_off, pm_names = [], [], [], []
    for item in tuple(aircraft.engines) + tuple(aircraft.landing_gear):
        if item.surface != name:
            continue
        sides = [(slice(r, None), 1.0)] + ([(slice(0, r + 1), -1.0)] if r > 0 else [])
        for sl, sgn in sides:
            nd, et = nodes[sl], eta[sl]
            order = np.argsort(et)
            *shares, p = _station(nd[order], et[order], item.eta)
            off = np.asarray(item.cg_offset_m) * np.array([1.0, sgn, 1.0])
            for k, (local, share) in enumerate(shares):
                node = int(np.arange(len(nodes))[sl][order][local])
                pm_node.append(node)
                pm_mass.append(item.mass_kg * share)
                pm_off.append(p - nodes[node] + off)  # from this node to the item's c.g.
                pm_names.append(item.name + ("" if sgn > 0 else "_left") + ("", "_b")[k])
    if n_point_masses is not None:
        if len(pm_node) > 2 * n_point_masses:
            raise JaxwingInputError(f"n_point_masses: {n_point_masses} is fewer than the model's "
                                    f"{len(pm_node) // 2} engines and gear legs")
        pad = 2 * n_point_masses - len(pm_node)
        pm_node += [r] * pad
        pm_mass += [0.0] * pad
        pm_off += [np.zeros(3)] * pad
    pms = PointMasses(pm_node, pm_mass, np.asarray(pm_off).reshape(-1, 3)) if pm_node else None

    # Fuel share per element: box volume inside the fuelled span.
    fuel = np.zeros(ne)
    f = aircraft.fuel
    if f is not None and f.surface == name and f.mass_kg > 0:
        hw = np.asarray(element_mean(lambda g: g.height * g.width, geometry))  # mean box section, m^2
        L = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        lo, hi = np.minimum(eta[:-1], eta[1:]), np.maximum(eta[:-1], eta[1:])
        inside = _overlap(lo, hi, f.fuelled_span[0], f.fuelled_span[1]) / (hi - lo)
        vol = hw * L * inside
        if vol.sum() <= 0:
            raise JaxwingInputError(f"fuel.fuelled_span: {f.fuelled_span} covers no part of surface {name!r}")
        fuel = vol / vol.sum()

    masses = aircraft.masses
    sec_fixed = masses.secondary_structure_mass_kg or 0.0
    fus, nan = aircraft.fuselage, float("nan")
    p0, p1 = sdef.partitions[0], sdef.partitions[-1]
    f = jnp.asarray
    return DesignModel(
        aero=aero, axis=axis, geometry=geometry, ends=ends, material=material, point_masses=pms,
        fuel_fraction=f(fuel), node_eta=f(eta),
        secondary_fraction=f(float(masses.secondary_structure_fraction)),
        wing_area_m2=f(sdef.projected_area_m2),
        root_thickness_m=f(p0.root_chord_m * p0.root_thickness_ratio),
        tip_thickness_m=f(p1.tip_chord_m * p1.tip_thickness_ratio),
        secondary_mass_kg=f(float(sec_fixed)),
        rib_root_m=f(p0.root_chord_m * p0.root_thickness_ratio), rib_tip_m=f(p1.tip_chord_m * p1.tip_thickness_ratio),
        fuselage_radius_m=f(nan if fus is None or fus.width_m is None else 0.5 * fus.width_m),
        rest_roll_inertia_kg_m2=f(nan if fus is None or fus.roll_inertia_kg_m2 is None else fus.roll_inertia_kg_m2),
        mirror=1.0 if full_span else 2.0, names=tuple(pm_names))


def _joint_supports(aircraft, name: str, axis: ElasticAxis):
    """(node, "rigid") supports where the file joins surface `name` to another surface
    (box-wing: the rear-wing end on the fin, [[joints]]), on both sides of a full-span
    model. The other surface is not modelled: the node is clamped, the seed's box-wing
    idealisation, "double clamped and statically overdetermined" (4.3.1), whatever the
    file's joint kind. (The file's ball joint, from dAEDalusNXT, pinned instead: the
    box-wing's 1 g cruise from the 10 mm start did not converge, NONFINITE after 98
    Newton steps; clamped it designs: wing 36.8 t against the thesis's 27.7 t.)"""
    nodes = np.asarray(axis.nodes)
    r = axis.root_node
    out = []
    for j in getattr(aircraft, "joints", ()):
        if name not in j.surfaces:
            continue
        k = j.surfaces.index(name)
        other = j.surfaces[1 - k]
        if other == name:
            continue
        eta = j.etas[k]
        sides = [nodes[r:]] + ([nodes[: r + 1][::-1]] if r > 0 else [])
        offsets = [r] + ([0] if r > 0 else [])
        for side, off, flip in zip(sides, offsets, (False, True)):
            e = _node_eta(side)
            i = int(np.argmin(np.abs(e - eta)))
            node = (r - i) if flip else (off + i)
            if node != r:
                out.append((node, "rigid"))
    return out


def check_case_model(case: LoadCase, full_span: bool) -> None:
    """Raise `JaxwingInputError` when `case` cannot run on the model: an antisymmetric
    case (roll, lateral gust) on a half model. The check of `case_flight`, without
    building the flight state (a few ms of eager atmosphere arithmetic per call)."""
    if not case.symmetric and not full_span:
        raise JaxwingInputError(
            f"load case {case.name!r}: antisymmetric (roll / lateral gust) cases need the full-span "
            "model, which the design pipeline does not build yet")


def case_flight(case: LoadCase, full_span: bool = False) -> FlightState:
    """The `FlightState` of a load case at alpha = 0 (the trim finds alpha), no
    rotation rates: a roll case is the initial (maximum acceleration) roll with full
    aileron, its rolling moment reacted at the clamped wing root."""
    check_case_model(case, full_span)
    defl = case.control_deflections_rad
    if defl.shape[-1] == 0:  # no controls: the VLM indexes a one-entry array (unused)
        defl = jnp.zeros(1)
    return flight_state(case.tas_m_s, case.density_kg_m3, alpha=0.0, beta=case.sideslip_rad,
                        mach=case.mach, control_deflections=defl)


def dead_loads(dm: DesignModel, case: LoadCase, distributed_mass_kg_m: Float[Array, " e"]) -> Loads:
    """Weight of everything the wing carries times the case's load factor (see the
    module docstring). `distributed_mass_kg_m`: (n_elem,) non-structural mass per
    unit length on this side other than fuel (secondary structure + ribs), kg/m; the
    wingbox's own weight comes from the section's `mass_per_length`."""
    S = dm.aero.structure
    n = case.load_factor
    extra = (carried_mass_per_length(dm, case, distributed_mass_kg_m) - S.section.mass_per_length) * n * G0
    w = jnp.zeros((S.n_elements, 3)).at[:, 2].set(-extra)
    return gravity_loads(S, n, dm.point_masses) + distributed_load(S, w)


def carried_mass_per_length(dm: DesignModel, case: LoadCase, distributed_mass_kg_m) -> Float[Array, " e"]:
    """(n_elem,) everything spread along the beam on the model, kg/m: the structure of
    the model's current section (`mass_per_length`), the non-structural mass
    `distributed_mass_kg_m` (secondary structure + ribs) and the case's wing fuel."""
    fuel_per_m = case.wing_fuel_mass_kg / dm.mirror * dm.fuel_fraction / dm.element_lengths
    return dm.aero.structure.section.mass_per_length + distributed_mass_kg_m + fuel_per_m


def rest_roll_inertia(dm: DesignModel, case: LoadCase, modelled_mass_kg) -> Float[Array, ""]:
    """Roll inertia of everything the wing model does not hold, kg m^2: the file's
    `fuselage.roll_inertia_kg_m2`, or else the rest of the case's mass, m - (wing,
    wing fuel, engines, gear), as a homogeneous circular cylinder of the fuselage's
    radius r about its axis, (m - m_wing) r^2 / 2 (the component build-up of airplane
    inertias, Kirschbaum, NACA TN 575, 1936, with the fuselage group as one solid
    cylinder: its shell alone would be m r^2, its payload and floor nearer the axis;
    the tail's share, a few per cent of the fuselage's, is neglected). About the body
    x axis through the wing root (the centre of gravity taken there, as for the wing's
    own masses). NaN where the file gives neither (`check_roll_inertia`)."""
    estimate = jnp.maximum(case.mass_kg - modelled_mass_kg, 0.0) * dm.fuselage_radius_m**2 / 2.0
    return jnp.where(jnp.isnan(dm.rest_roll_inertia_kg_m2), estimate, dm.rest_roll_inertia_kg_m2)


def check_roll_inertia(dm: DesignModel, case: LoadCase) -> None:
    """Raise `JaxwingInputError` when a roll-acceleration case cannot find the roll
    inertia of the rest of the aircraft (no `[fuselage] width_m` nor
    `roll_inertia_kg_m2` in the file)."""
    if case.kind == "roll_acceleration" and bool(jnp.isnan(dm.rest_roll_inertia_kg_m2)) \
            and bool(jnp.isnan(dm.fuselage_radius_m)):
        raise JaxwingInputError(
            f"load case {case.name!r}: the roll acceleration is reacted by the roll inertia of the whole aircraft; "
            "give [fuselage] width_m (the estimate of jaxwing.design.build.rest_roll_inertia) or "
            "[fuselage] roll_inertia_kg_m2 (fuselage, payload and tail about the body x axis)")


def roll_inertia_loads(dm: DesignModel, case: LoadCase, distributed_mass_kg_m):
    """The `RollInertia` of `case` on the full-span model: the d'Alembert loads of a
    unit roll acceleration, 1 rad/s^2 right wing down (about -x), on every mass the
    model carries (`jaxwing.loads.cases.roll_acceleration_loads`: structure, secondary
    structure and ribs, fuel, engines and gear), whose rolling moment is I_model right
    wing up, and the whole aircraft's roll inertia, I_model plus the rest of it
    (`rest_roll_inertia`)."""
    S = dm.aero.structure
    m_per_l = carried_mass_per_length(dm, case, distributed_mass_kg_m)
    unit = roll_acceleration_loads(S, m_per_l, dm.point_masses, -1.0)
    i_model = roll_inertia_kg_m2(S, m_per_l, dm.point_masses)
    m_model = jnp.sum(m_per_l * dm.element_lengths) + point_mass_total(dm.point_masses)
    return RollInertia(unit, i_model + rest_roll_inertia(dm, case, m_model))


def lift_target(case: LoadCase):
    """n m g, N: the lift of the whole aircraft in the case."""
    return case.load_factor * case.weight_n


def unfold_half(dm: DesignModel, t: WingboxThicknesses) -> WingboxThicknesses:
    """Half-wing nodal thicknesses (root to tip, (n_half_nodes,)) -> the model's nodes
    (mirrored on the left half of a full-span model; unchanged for a half model)."""
    if not dm.full_span:
        return t
    return jax.tree.map(lambda a: jnp.concatenate([a[:0:-1], a]), t)


def fold_half(dm: DesignModel, t: WingboxThicknesses) -> WingboxThicknesses:
    """The model's nodal thicknesses -> half-wing ones (root to tip); for a full-span
    model the larger of each right node and its mirror image on the left."""
    if not dm.full_span:
        return t
    r = dm.axis.root_node
    return jax.tree.map(lambda a: jnp.maximum(a[r:], a[: r + 1][::-1]), t)
