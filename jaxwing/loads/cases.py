"""Load cases and the generator of the seed's critical design cases.

A `LoadCase` is a steady (quasi-static) flight state for sizing: mass, wing fuel, EAS,
altitude, Mach, load factor, control deflections, sideslip and, for a gust case, the
gust velocity that produced its load factor. Every number is a jnp array (a pytree
leaf: vmappable, differentiable); `name`, `kind` and `symmetric` are static.

`critical_load_cases(aircraft, lift_slope_per_rad)` produces the cases of seed sections
2.5 and 4.2.1 (the names are `CRITICAL_CASE_NAMES`):

======================  ==========  =====================  ===============================
case                    mass        speed, altitude        load factor / input
======================  ==========  =====================  ===============================
cruise_1g               MTOW        v_C at h_design        1
pullup                  MTOW        v_D at h_dive          n_lim(MTOW) = 2.5 (CS 25.337)
pushover                MTOW        v_C at h_design        -1 (CS 25.333(b))
roll_steady             MTOW        v_C at h_design        2/3 n_lim (1.667, seed 2.5.2),
                                                           antisymmetric controls at max,
                                                           the steady roll rate p solved
                                                           (CS 25.349(a): zero total
                                                           rolling moment)
roll_acceleration       MTOW        v_C at h_design        2/3 n_lim, controls at max, zero
                                                           rate, the rolling moment reacted
                                                           by the roll inertia of all masses
                                                           (CS 25.349(a)(1))
roll_root               MTOW        v_C at h_design        2/3 n_lim, controls at max, zero
                                                           rate, the whole rolling moment
                                                           reacted at the wing root (the
                                                           conservative manner)
gust_up/down_vc         MZFW        v_C at h_gust          1 +- dn, U_ref F_g
gust_up/down_vd         MZFW        v_D at h_gust          1 +- dn, U_ref F_g / 2
lateral_gust_vc         MZFW        v_C at h_gust          1, sideslip atan(U / V)
======================  ==========  =====================  ===============================

`roll` in a list of cases stands for the roll cases of the file's
`[critical_cases] roll_reaction`: "rational" (default) gives roll_steady and
roll_acceleration, "root" gives roll_root. The seed's roll case (2.5.2) is full aileron
at v_C and 2/3 of the limit load factor; how its rolling moment was reacted is not
stated. CS 25.349(a) asks for "a rational or conservative manner, considering the
principal masses furnishing the reacting inertia forces": the steady roll (the rate at
which aileron and roll damping balance; the fuselage reacts nothing) and, "for
aeroplanes with engines or other weight concentrations outboard of the fuselage", the
maximum angular acceleration at zero rate, where every mass m at (y, z) carries the
d'Alembert force -m p_dot (y e_z - z e_y) and p_dot = L / I_xx (`roll_acceleration_loads`
below; the roll inertia of what the wing model does not hold is
`rest_roll_inertia_kg_m2`). Both use the seed's speed and deflection: full aileron at
v_C, which asks more than CS 25.349(a)(3) (at v_C the deflection for the roll rate of
the full deflection at V_A).

Gust model: the seed's eq. 90 is the un-alleviated sharp-edged gust
(`gust_model="sharp_edge"`, what the built-in fleet files select to reproduce the
thesis); the library default is the Pratt-Walker alleviated form ("pratt"), see
`jaxwing.loads.gust`.

h_design is where v_C (EAS) meets M_C, h_dive where v_D meets M_D (both give the
envelope's maximum dynamic pressure at its highest Mach number); gusts at MZFW after
Torenbeek (seed 2.5.3). The seed's aileron angle is not stated in the thesis (its
successor dAEDalusNXT takes it as an argument): the roll case uses each antisymmetric
control's `max_deflection_deg` from the definition file. The lateral gust is generated
only where the configuration has a fin or winglet (seed 4.2.1: "lateral gusts are not
considered ... since the wing does not feature any winglets"); the aerodynamic solver
turns its sideslip into side loads. Users add their own cases in the file
(`[[load_cases]]`); they are appended after the critical ones.

Wing fuel at MTOW: at least MTOW - MZFW of fuel is on board, and wing tanks fill first
(A320 FCOM: the centre tank is used only above about 12,250 kg), so the default is
min(wing fuel capacity, MTOW - MZFW); pass `wing_fuel_at_mtow_kg=0.0` for the
conservative no-relief assumption. Gust cases at MZFW carry no fuel by definition.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from jaxwing._checks import JaxwingInputError
from jaxwing.loads import atmosphere as isa
from jaxwing.loads import gust as gl
from jaxwing.loads import speeds as sp

CRITICAL_CASE_NAMES = (
    "cruise_1g", "pullup", "pushover", "roll", "roll_steady", "roll_acceleration", "roll_root",
    "gust_up_vc", "gust_down_vc", "gust_up_vd", "gust_down_vd", "lateral_gust_vc",
)  # fmt: skip
#: How a roll case's rolling moment may be reacted (a definition's `[critical_cases] roll_reaction`).
ROLL_REACTIONS = ("rational", "root")


class LoadCase(eqx.Module):
    """One steady flight state for structural sizing (SI units, radians).

    Attributes:
        mass_kg: aircraft mass, kg.
        wing_fuel_mass_kg: fuel in the wing tanks (both sides), kg.
        eas_m_s: equivalent airspeed, m/s.
        altitude_m: ISA geopotential altitude, m.
        mach: Mach number (consistent with eas_m_s and altitude_m).
        load_factor: n = L / (m g) the trimmed state must reach.
        control_deflections_rad: (n_controls,) deflections, rad, trailing edge down
            positive, in `Aircraft.controls` order; an antisymmetric control's value
            is its right-side deflection (the left side gets the opposite).
        sideslip_rad: sideslip angle, rad (positive: wind from the right).
        gust_velocity_eas_m_s: gust velocity used for this case, m/s EAS (0 if none);
            positive up (vertical) or from the right (lateral).
        name: case name.  kind: "cruise", "manoeuvre", "roll_steady",
            "roll_acceleration", "roll_root", "gust_vertical", "gust_lateral" or "user"
            (`ROLL_KINDS`: the roll cases).  symmetric: True when a half model suffices.
    """

    mass_kg: Float[Array, "..."]
    wing_fuel_mass_kg: Float[Array, "..."]
    eas_m_s: Float[Array, "..."]
    altitude_m: Float[Array, "..."]
    mach: Float[Array, "..."]
    load_factor: Float[Array, "..."]
    control_deflections_rad: Float[Array, "... n_controls"]
    sideslip_rad: Float[Array, "..."]
    gust_velocity_eas_m_s: Float[Array, "..."]
    name: str = eqx.field(static=True, default="case")
    kind: str = eqx.field(static=True, default="user")
    symmetric: bool = eqx.field(static=True, default=True)

    @property
    def tas_m_s(self) -> Array:
        """True airspeed, m/s."""
        return sp.tas_from_eas(self.eas_m_s, self.altitude_m)

    @property
    def density_kg_m3(self) -> Array:
        """ISA density at the case altitude, kg/m^3."""
        return isa.density(self.altitude_m)

    @property
    def dynamic_pressure_pa(self) -> Array:
        """q = rho0 EAS^2 / 2, Pa."""
        return sp.dynamic_pressure_from_eas(self.eas_m_s)

    @property
    def weight_n(self) -> Array:
        """m g, N."""
        return self.mass_kg * isa.G0


def make_load_case(
    name: str,
    *,
    mass_kg: ArrayLike,
    eas_m_s: ArrayLike,
    altitude_m: ArrayLike,
    load_factor: ArrayLike,
    n_controls: int = 0,
    control_deflections_rad: ArrayLike | None = None,
    wing_fuel_mass_kg: ArrayLike = 0.0,
    sideslip_rad: ArrayLike = 0.0,
    gust_velocity_eas_m_s: ArrayLike = 0.0,
    kind: str = "user",
    symmetric: bool = True,
) -> LoadCase:
    """Build a `LoadCase`; the Mach number follows from EAS and altitude (ISA)."""
    f = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    defl = jnp.zeros(n_controls) if control_deflections_rad is None else f(control_deflections_rad)
    return LoadCase(
        mass_kg=f(mass_kg),
        wing_fuel_mass_kg=f(wing_fuel_mass_kg),
        eas_m_s=f(eas_m_s),
        altitude_m=f(altitude_m),
        mach=sp.mach_from_eas(eas_m_s, altitude_m),
        load_factor=f(load_factor),
        control_deflections_rad=defl,
        sideslip_rad=f(sideslip_rad),
        gust_velocity_eas_m_s=f(gust_velocity_eas_m_s),
        name=name,
        kind=kind,
        symmetric=symmetric,
    )


def stack_load_cases(cases: Sequence[LoadCase]) -> LoadCase:
    """Stack cases along a leading axis (for `jax.vmap`); static fields are merged:
    name "stack", kind "stack", symmetric only if every case is."""
    import jax

    if not cases:
        raise JaxwingInputError("cases: need at least one load case to stack")
    fields = (
        "mass_kg", "wing_fuel_mass_kg", "eas_m_s", "altitude_m", "mach", "load_factor",
        "control_deflections_rad", "sideslip_rad", "gust_velocity_eas_m_s",
    )  # fmt: skip
    # Static fields (name, kind, symmetric) differ between cases: stack the arrays only.
    arrays = {f: jnp.stack([getattr(c, f) for c in cases]) for f in fields}
    return LoadCase(**arrays, name="stack", kind="stack", symmetric=all(c.symmetric for c in cases))


def _lift_slope(lift_slope_per_rad, mach):
    return lift_slope_per_rad(mach) if callable(lift_slope_per_rad) else jnp.asarray(lift_slope_per_rad, dtype=float)


def _user_case(aircraft, u) -> LoadCase:
    """The `LoadCase` of a definition's `[[load_cases]]` entry `u` (`jaxwing.io.aircraft.UserLoadCase`)."""
    names = aircraft.control_names
    defl = jnp.asarray([u.control_deflections_rad.get(n, 0.0) for n in names], dtype=float)
    eas = u.eas_m_s if u.eas_m_s is not None else sp.eas_from_mach(u.mach, u.altitude_m)
    return make_load_case(
        u.name,
        mass_kg=u.mass_kg,
        eas_m_s=eas,
        altitude_m=u.altitude_m,
        load_factor=u.load_factor,
        n_controls=len(names),
        control_deflections_rad=defl,
        wing_fuel_mass_kg=u.wing_fuel_mass_kg,
        sideslip_rad=u.sideslip_rad,
        kind="user",
        symmetric=u.symmetric and u.sideslip_rad == 0.0 and not any(
            c.antisymmetric and u.control_deflections_rad.get(c.name, 0.0) != 0.0 for c in aircraft.controls
        ),
    )


#: Kinds of the roll cases (`LoadCase.kind`), see the module docstring.
ROLL_KINDS = ("roll_steady", "roll_acceleration", "roll_root")


def default_case_names(aircraft) -> tuple[str, ...]:
    """The critical cases that apply to `aircraft` (a parsed definition,
    `jaxwing.io.aircraft.Aircraft`) when the file does not choose."""
    names = ["cruise_1g", "pullup", "pushover"]
    if any(c.antisymmetric for c in aircraft.controls):
        names.append("roll")
    names += ["gust_up_vc", "gust_down_vc", "gust_up_vd", "gust_down_vd"]
    if aircraft.has_vertical_surfaces:
        names.append("lateral_gust_vc")
    return tuple(names)


def critical_load_cases(
    aircraft,
    lift_slope_per_rad: ArrayLike | Callable[[Array], Array] | None = None,
    *,
    include: Sequence[str] | None = None,
    gust_model: str | None = None,
    gust_altitudes_m: Sequence[float] | ArrayLike | None = None,
    design_speeds: sp.DesignSpeeds | None = None,
    wing_fuel_at_mtow_kg: ArrayLike | None = None,
    flight_profile_alleviation: bool = True,
    user_cases: bool = True,
    roll_reaction: str | None = None,
) -> tuple[LoadCase, ...]:
    """The seed's critical design cases for `aircraft` (see the module docstring).

    Args:
        aircraft: a parsed definition (`jaxwing.io.aircraft.load_aircraft`).
        lift_slope_per_rad: whole-aircraft (wing) lift-curve slope dC_L/dalpha per rad,
            on `aircraft.aero_reference.area_m2`: a number or a function of Mach (the
            aerodynamic module supplies it). Needed only by gust cases.
        include: case names to generate; default: the file's `[critical_cases] include`,
            else `default_case_names(aircraft)`.
        gust_model: "pratt" (Pratt-Walker K_g) or "sharp_edge" (seed eq. 90, K_g = 1);
            default from the file (itself defaulting to "pratt").
        gust_altitudes_m: candidate gust altitudes, m; each gust case takes the one
            with the largest |dn|. Default: the file's list, else the design altitude.
        design_speeds: override of the file's design speeds (e.g. traced, for a
            sensitivity with respect to v_D).
        wing_fuel_at_mtow_kg: wing fuel in the MTOW cases; default
            min(fuel capacity, MTOW - MZFW).
        flight_profile_alleviation: apply F_g of CS 25.341(a)(6) when the file gives
            `max_operating_altitude_m` (otherwise F_g = 1, conservative).
        user_cases: append the file's `[[load_cases]]`.
        roll_reaction: what `roll` stands for ("rational" or "root"); default the
            file's `[critical_cases] roll_reaction`.

    Returns:
        Tuple of `LoadCase`, in the order of `include`, then the user cases.
    """
    opts = aircraft.critical_cases
    if include is not None:
        names = tuple(include)
    else:
        names = opts.include if opts.include is not None else default_case_names(aircraft)
    for n in names:
        if n not in CRITICAL_CASE_NAMES:
            raise JaxwingInputError(f"include: unknown critical case {n!r}; known: {list(CRITICAL_CASE_NAMES)}")
    reaction = roll_reaction or opts.roll_reaction
    if reaction not in ROLL_REACTIONS:
        raise JaxwingInputError(f"roll_reaction: {reaction!r}; choose one of {list(ROLL_REACTIONS)}")
    roll = ("roll_root",) if reaction == "root" else ("roll_steady", "roll_acceleration")
    names = tuple(dict.fromkeys(x for n in names for x in (roll if n == "roll" else (n,))))
    model = gust_model or opts.gust_model
    ds = design_speeds if design_speeds is not None else aircraft.speeds.design_speeds()
    m = aircraft.masses
    ref = aircraft.aero_reference
    n_ctrl = len(aircraft.controls)
    h_design = ds.design_altitude_m
    h_dive = ds.dive_crossover_altitude_m
    n_lim = gl.limit_manoeuvre_load_factor(m.mtow_kg)

    if wing_fuel_at_mtow_kg is None:
        cap = aircraft.fuel.mass_kg if aircraft.fuel is not None else 0.0
        wing_fuel_at_mtow_kg = min(cap, m.mtow_kg - m.mzfw_kg)

    common = dict(n_controls=n_ctrl)
    cases: list[LoadCase] = []
    gust_cache: dict[str, tuple] = {}

    def gust_state(at: str):
        """(altitude, EAS, U, dn) of the most severe candidate altitude at v_C or v_D."""
        if at in gust_cache:
            return gust_cache[at]
        if lift_slope_per_rad is None:
            raise JaxwingInputError(
                "lift_slope_per_rad: gust cases need the aircraft lift-curve slope (1/rad); "
                "pass it (or a function of Mach), or leave the gust cases out of `include`"
            )
        alts = gust_altitudes_m if gust_altitudes_m is not None else opts.gust_altitudes_m
        h = jnp.atleast_1d(jnp.asarray(h_design if alts is None else alts, dtype=float))
        pl = sp.placard(ds, h)
        v = pl.v_c_eas if at == "vc" else pl.v_d_eas
        if flight_profile_alleviation and aircraft.speeds.max_operating_altitude_m is not None:
            fg = gl.flight_profile_alleviation(h, m.mtow_kg, m.mlw_kg, m.mzfw_kg, aircraft.speeds.max_operating_altitude_m)
        else:
            fg = jnp.ones_like(h)
        # CS 25.341(a)(5): full U_ref at the local V_C(h), half at the local V_D(h)
        u = gl.design_gust_velocity(h, v, pl.v_c_eas, pl.v_d_eas, fg)
        a = _lift_slope(lift_slope_per_rad, sp.mach_from_eas(v, h))
        dn = gl.gust_load_factor_increment(
            v, u, m.mzfw_kg, ref.area_m2, a,
            altitude_m=h, mean_chord_m=ref.mean_geometric_chord_m, gust_model=model,
        )  # fmt: skip
        i = jnp.argmax(dn)
        gust_cache[at] = (h[i], v[i], u[i], dn[i])
        return gust_cache[at]

    vc_design = sp.placard(ds, h_design).v_c_eas
    vd_dive = sp.placard(ds, h_dive).v_d_eas
    for name in names:
        if name == "cruise_1g":
            cases.append(make_load_case(name, mass_kg=m.mtow_kg, eas_m_s=vc_design, altitude_m=h_design,
                                        load_factor=1.0, wing_fuel_mass_kg=wing_fuel_at_mtow_kg, kind="cruise", **common))  # fmt: skip
        elif name == "pullup":
            cases.append(make_load_case(name, mass_kg=m.mtow_kg, eas_m_s=vd_dive, altitude_m=h_dive,
                                        load_factor=n_lim, wing_fuel_mass_kg=wing_fuel_at_mtow_kg, kind="manoeuvre", **common))  # fmt: skip
        elif name == "pushover":
            cases.append(make_load_case(name, mass_kg=m.mtow_kg, eas_m_s=vc_design, altitude_m=h_design,
                                        load_factor=-1.0, wing_fuel_mass_kg=wing_fuel_at_mtow_kg, kind="manoeuvre", **common))  # fmt: skip
        elif name in ROLL_KINDS:
            defl = jnp.asarray([c.max_deflection_rad if c.antisymmetric else 0.0 for c in aircraft.controls])
            if not any(c.antisymmetric for c in aircraft.controls):
                raise JaxwingInputError(f"{name}: the aircraft has no antisymmetric control (aileron) to deflect")
            cases.append(make_load_case(name, mass_kg=m.mtow_kg, eas_m_s=vc_design, altitude_m=h_design,
                                        load_factor=2.0 / 3.0 * n_lim, control_deflections_rad=defl,
                                        wing_fuel_mass_kg=wing_fuel_at_mtow_kg, kind=name, symmetric=False, **common))  # fmt: skip
        elif name.startswith("gust_"):
            up = "_up_" in name
            h, v, u, dn = gust_state(name[-2:])
            cases.append(make_load_case(name, mass_kg=m.mzfw_kg, eas_m_s=v, altitude_m=h,
                                        load_factor=1.0 + dn if up else 1.0 - dn,
                                        gust_velocity_eas_m_s=u if up else -u, kind="gust_vertical", **common))  # fmt: skip
        elif name == "lateral_gust_vc":
            if not aircraft.has_vertical_surfaces:
                raise JaxwingInputError("lateral_gust_vc: the configuration has no fin or winglet")
            if lift_slope_per_rad is None:
                h, v = h_design, vc_design
                fg = 1.0
                if flight_profile_alleviation and aircraft.speeds.max_operating_altitude_m is not None:
                    fg = gl.flight_profile_alleviation(h, m.mtow_kg, m.mlw_kg, m.mzfw_kg, aircraft.speeds.max_operating_altitude_m)
                u = gl.design_gust_velocity(h, v, v, sp.placard(ds, h).v_d_eas, fg)
            else:
                h, v, u, _ = gust_state("vc")
            cases.append(make_load_case(name, mass_kg=m.mzfw_kg, eas_m_s=v, altitude_m=h, load_factor=1.0,
                                        sideslip_rad=jnp.arctan2(u, v), gust_velocity_eas_m_s=u,
                                        kind="gust_lateral", symmetric=False, **common))  # fmt: skip
    if user_cases:
        cases += [_user_case(aircraft, u) for u in aircraft.load_cases]
    return tuple(cases)


# ---- roll: inertial reaction of the rolling moment (CS 25.349(a)) ----------------------
#
# CS 25.349: "Unbalanced aerodynamic moments about the centre of gravity must be reacted
# in a rational or conservative manner, considering the principal masses furnishing the
# reacting inertia forces"; (a)(1): the maximum angular acceleration condition, "zero
# rolling velocity may be assumed". The design pipeline's roll case is the conservative
# manner (the whole rolling moment reacted at the clamped root, i.e. a fuselage of
# infinite roll inertia). The rational one: the aircraft accelerates in roll at
# p_dot = L / I_xx, and every mass m at (y, z) carries the d'Alembert force
# -m p_dot (y e_z - z e_y); the root then reacts only the share of the fuselage and
# tail, I_rest / I_xx. The functions below give those loads, pure functions of the mass
# model and the roll acceleration, about the body x axis through the origin (the root
# chord's leading edge on the centreline; the centre of gravity is taken there).
# Not yet applied by the design pipeline (`jaxwing.design.build.dead_loads` would add
# `roll_acceleration_loads` to an antisymmetric case, p_dot from the case's aerodynamic
# rolling moment); measured with it, p_dot from the rigid jig VLM moment and I_rest = 0,
# the A320's roll case alone needs 4292 kg instead of 6405 kg (8 elements; seed Table 3:
# 4887 kg) and the roll case sizes only the outboard three of eight elements of the
# A320, Do-728 and Global Express (gust or pull-up inboard), as in the seed's Fig. 30;
# combined wingboxes 4941, 2203, 2816 kg (seed 5688, 2371, 3030 kg).


def roll_inertia_kg_m2(structure, mass_per_length_kg_m: Float[Array, " e"], point_masses=None) -> Array:
    """Roll moment of inertia I_xx of the modelled masses about the body x axis, kg m^2.

    Args:
        structure: the `BeamModel` (nodes (n, 3) m, elements (e, 2)).
        mass_per_length_kg_m: (e,) all mass spread along each element (wingbox
            `section.mass_per_length` + ribs, secondary structure, fuel), kg/m.
        point_masses: `PointMasses` (engines, gear) at their nodes + offsets, or None.

    Returns:
        sum_e m'_e L_e (y_e^2 + z_e^2) + sum_k m_k (y_k^2 + z_k^2), (y_e, z_e) the element
        midpoint: the inertia that `roll_acceleration_loads` acts on, so the two balance
        exactly (the midpoint rule, exact for a mass concentrated at midpoints).
    """
    X = structure.nodes[structure.elements]
    mid = 0.5 * (X[:, 0] + X[:, 1])
    L = jnp.linalg.norm(X[:, 1] - X[:, 0], axis=-1)
    i = jnp.sum(mass_per_length_kg_m * L * (mid[:, 1] ** 2 + mid[:, 2] ** 2))
    if point_masses is not None:
        from jaxwing.structures.loads import check_node_indices

        check_node_indices("point_masses.node", point_masses.node, structure.n_nodes)
        p = structure.nodes[point_masses.node] + point_masses.offset
        i = i + jnp.sum(point_masses.mass * (p[:, 1] ** 2 + p[:, 2] ** 2))
    return i


def roll_acceleration(rolling_moment_nm, modelled_inertia_kg_m2, other_inertia_kg_m2=0.0) -> Array:
    """p_dot = L / (I_modelled + I_rest), rad/s^2: the initial roll (zero rate, CS
    25.349(a)(1)) of a rigid aircraft under the aerodynamic rolling moment L (N m, about
    +x: right wing up). `other_inertia_kg_m2`: the roll inertia of what the model does
    not hold (fuselage, tail), kg m^2; infinite gives 0 (the root reacts everything)."""
    total = jnp.asarray(modelled_inertia_kg_m2, float) + jnp.asarray(other_inertia_kg_m2, float)
    return jnp.asarray(rolling_moment_nm, float) / total


def roll_acceleration_loads(structure, mass_per_length_kg_m: Float[Array, " e"], point_masses,
                            roll_acceleration_rad_s2):
    """d'Alembert loads of a roll acceleration p_dot on the modelled masses (`Loads`).

    A mass m at r = (x, y, z) accelerates with p_dot e_x x r = p_dot (y e_z - z e_y); its
    inertial force is -m p_dot (y e_z - z e_y). Elements carry it as a uniform line load
    at their midpoint values (consistent nodal loads), point masses at their nodes with
    the moment of their offset. The loads' total moment about x is
    -p_dot `roll_inertia_kg_m2(...)` exactly: with p_dot = L / I_modelled they cancel the
    rolling moment L, and the root reacts nothing (a rigid aircraft with all its roll
    inertia in the model).
    """
    from jaxwing.structures.loads import Loads, check_node_indices, distributed_load

    pd = jnp.asarray(roll_acceleration_rad_s2, float)
    X = structure.nodes[structure.elements]
    mid = 0.5 * (X[:, 0] + X[:, 1])
    w = -(mass_per_length_kg_m * pd)[:, None] * jnp.stack(
        [jnp.zeros_like(mid[:, 0]), -mid[:, 2], mid[:, 1]], axis=1)
    loads = distributed_load(structure, w)
    if point_masses is not None:
        check_node_indices("point_masses.node", point_masses.node, structure.n_nodes)
        p = structure.nodes[point_masses.node] + point_masses.offset
        F = -(point_masses.mass * pd)[:, None] * jnp.stack([jnp.zeros_like(p[:, 0]), -p[:, 2], p[:, 1]], axis=1)
        M = jnp.cross(point_masses.offset, F)
        nodal = jnp.zeros((structure.n_nodes, 6)).at[point_masses.node].add(jnp.concatenate([F, M], axis=1))
        loads = loads + eqx.tree_at(lambda l: l.nodal, Loads.zeros(structure), nodal)
    return loads
