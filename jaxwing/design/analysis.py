"""Flight-state analysis of a given wingbox (the seed's modes 2 and 3).

Any steady flight state (speed or Mach, altitude, mass, wing fuel, load factor or lift
coefficient, control deflections) is a `jaxwing.loads.cases.LoadCase`
(`flight_case` builds one from user inputs); `analyse` solves the trimmed static
aeroelastic equilibrium of the wing with nodal thicknesses `t` in it and returns a
`FlightAnalysis`: the flight shape against the jig shape, twist, the spanwise lift
distribution, internal forces, wall stresses and utilisation, the trimmed angle of
attack and the divergence dynamic pressure linearised at the flight shape.

The equilibrium is the one the self-design solves (`jaxwing.design.sizing.analyse_case`:
the same dead loads, eigenmass of the thicknesses, nonlinear beam, trimmed VLM), so a
design followed by an analysis compiles the solve once. Everything else here is
post-processing of that solution (`postprocess`, also used for the design's plots),
nothing is solved twice.

Conventions (SI units, radians; deg only for printing):
    * lift coefficient input: n = C_L q S / (m g) with q = rho0 EAS^2 / 2 and S the
      file's reference area; with `cl` and no mass given, level flight (n = 1) at the
      mass m = C_L q S / g.
    * wing fuel: `fuel_fraction` of the file's wing fuel capacity; by default
      min(capacity, max(0, m - MZFW)) (wing tanks fill first, as `critical_load_cases`
      assumes at MTOW).
    * twist of a section (mesh vertex station): the nose-up incidence of its chord
      line (leading- to trailing-edge vertex) in the x-z plane,
      atan2(z_LE - z_TE, x_TE - x_LE); jig twist from the jig mesh, flight twist from
      the deformed mesh; elastic twist = flight - jig (the seed's Fig. 32(b) plots
      jig and flight twist).
    * eta: span fraction along the beam line (y-z plane), negative on the left half
      of a full-span model.
    * lift per unit span of a strip: its force along (-sin a, 0, cos a) over the
      strip's width in the y-z plane (quarter-chord line of the jig mesh), N/m.
    * stresses: `jaxwing.structures.section.section_stresses` (beam theory) at each
      element's more loaded end (larger |M2|); utilisation per wall
      max(sigma / sigma_alw, tau / tau_alw) (`utilisation`).

Not differentiable as a whole (it returns host floats for the report and runs the
divergence eigenproblem on the host); for gradients use
`jaxwing.coupling.equilibrium.solve_aeroelastic` directly, which is.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxwing._checks import JaxwingInputError
from jaxwing.coupling.equilibrium import deformed_meshes
from jaxwing.coupling.stability import divergence_dynamic_pressure
from jaxwing.design.build import DesignModel, case_flight, unfold_half
from jaxwing.design.mass import WingMass, wing_mass
from jaxwing.design.sizing import CaseResult, analyse_case, default_aero
from jaxwing.loads import atmosphere as isa
from jaxwing.loads import speeds as sp
from jaxwing.loads.cases import LoadCase, make_load_case
from jaxwing.structures.section import SectionStresses, WingboxThicknesses, section_stresses, utilisation
from jaxwing.structures.solve import ElementForces

#: Walls thicker than this (m) are taken for a unit slip (millimetres given as metres).
MAX_PLAUSIBLE_WALL_M = 0.1

THICKNESS_KEYS = ("upper_skin_m", "lower_skin_m", "front_spar_m", "rear_spar_m")


class FlightAnalysis(eqx.Module):
    """The wing in one steady flight state (SI units, radians). Node arrays run over
    the model's beam nodes (root to tip; left tip to right tip for a full-span
    model), station arrays over the mesh's spanwise vertex stations, strip arrays
    over its spanwise strips, element arrays over the beam elements.

    Attributes:
        case: the `LoadCase` analysed.
        alpha_rad: trimmed angle of attack. CL: lift coefficient reached.
        dynamic_pressure_pa: q of the flight state. lift_n: trimmed lift n m g, N.
        node_eta: (n,) span fraction of each node (negative on the left half).
        nodes_jig_m: (n, 3) elastic-axis nodes of the jig shape.
        displacements_m: (n, 3) node displacements; the flight shape is jig + these.
        rotations_rad: (n, 3) node rotation vectors.
        station_eta: (ns+1,) span fraction of each mesh station.
        twist_jig_rad, twist_flight_rad: (ns+1,) section incidence (module docstring).
        strip_eta: (ns,) span fraction of each strip's centre.
        lift_per_span_n_m: (ns,) lift per unit span, N/m. strip_cl: (ns,) local c_l.
        forces: `ElementForces` (local element axes, N, N m).
        stresses: `SectionStresses` at each element's more loaded end, Pa.
        utilisation: (e, 4) stress / allowable per wall (upper, lower skin, front,
            rear spar), -.
        thicknesses: the model's nodal `WingboxThicknesses`, (n,) m.
        mass: `WingMass` of the structure (both sides), kg.
        root_bending_moment_nm: |M2| at the root.
        divergence_q_pa: divergence dynamic pressure linearised at the flight shape,
            Pa (inf: no divergence; nan: not computed).
        full_span: static, True for a full-span (antisymmetric) analysis.
    """

    case: LoadCase
    alpha_rad: Float[Array, ""]
    CL: Float[Array, ""]
    dynamic_pressure_pa: Float[Array, ""]
    lift_n: Float[Array, ""]
    node_eta: Float[Array, " n"]
    nodes_jig_m: Float[Array, "n 3"]
    displacements_m: Float[Array, "n 3"]
    rotations_rad: Float[Array, "n 3"]
    station_eta: Float[Array, " ns1"]
    twist_jig_rad: Float[Array, " ns1"]
    twist_flight_rad: Float[Array, " ns1"]
    strip_eta: Float[Array, " ns"]
    lift_per_span_n_m: Float[Array, " ns"]
    strip_cl: Float[Array, " ns"]
    forces: ElementForces
    stresses: SectionStresses
    utilisation: Float[Array, "e 4"]
    thicknesses: WingboxThicknesses
    mass: WingMass
    root_bending_moment_nm: Float[Array, ""]
    divergence_q_pa: Float[Array, ""]
    full_span: bool = eqx.field(static=True, default=False)

    @property
    def name(self) -> str:
        return self.case.name

    @property
    def nodes_flight_m(self) -> Array:
        """(n, 3) flight shape of the elastic axis, m."""
        return self.nodes_jig_m + self.displacements_m

    @property
    def twist_elastic_rad(self) -> Array:
        """(ns+1,) flight minus jig twist, rad."""
        return self.twist_flight_rad - self.twist_jig_rad

    @property
    def tip_deflection_m(self) -> float:
        """z displacement of the (right) tip node, m."""
        return float(self.displacements_m[-1, 2])

    @property
    def tip_twist_rad(self) -> float:
        """Elastic twist of the (right) tip section, rad (nose up positive)."""
        return float(self.twist_elastic_rad[-1])

    @property
    def max_utilisation(self) -> float:
        return float(jnp.max(self.utilisation))


# ----------------------------------------------------------------------------- inputs


def _finite(name, v):
    if v is None:
        return None
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise JaxwingInputError(f"{name}: expected a number, got {v!r}") from None
    if not math.isfinite(v):
        raise JaxwingInputError(f"{name}: must be finite, got {v}")
    return v


def flight_case(aircraft, *, altitude_m, mach=None, eas_m_s=None, mass_kg=None, fuel_fraction=None,
                load_factor=None, cl=None, control_deflections_deg: dict | None = None,
                max_mach: float | None = None, name: str = "flight") -> LoadCase:
    """The `LoadCase` of a steady flight state of `aircraft` (see the module docstring).

    Args:
        altitude_m: ISA geopotential altitude, m.
        mach, eas_m_s: exactly one of them (Mach number, or equivalent airspeed m/s).
        mass_kg: aircraft mass, kg; default MTOW (or, with `cl`, level flight).
        fuel_fraction: wing fuel as a fraction [0, 1] of the file's wing tank capacity.
        load_factor, cl: exactly one (n, or the lift coefficient the trim must reach).
        control_deflections_deg: {control name: deflection, deg, trailing edge down};
            an antisymmetric control (aileron) takes its right-side value.
        max_mach: upper limit of the Mach number (the aerodynamic method's), default
            `jaxwing.design.sizing.DESIGN_MAX_MACH`.
    Raises `JaxwingInputError` naming the input for anything out of range.
    """
    from jaxwing.design.sizing import DESIGN_MAX_MACH

    h = _finite("altitude_m", altitude_m)
    if not (isa.H_MIN <= h <= 20000.0):
        raise JaxwingInputError(f"altitude_m: {h:g} m is outside the ISA range used here "
                                f"[{isa.H_MIN:g}, 20000] m (feet given as metres?)")
    if (mach is None) == (eas_m_s is None):
        raise JaxwingInputError("speed: give exactly one of mach or eas_m_s")
    limit = DESIGN_MAX_MACH if max_mach is None else max_mach
    if mach is not None:
        mach = _finite("mach", mach)
        if not (0.0 < mach <= limit):
            raise JaxwingInputError(f"mach: {mach:g} is outside (0, {limit:g}] (the VLM's Prandtl-Glauert range)")
        eas = float(sp.eas_from_mach(mach, h))
    else:
        eas = _finite("eas_m_s", eas_m_s)
        if eas <= 0.0:
            raise JaxwingInputError(f"eas_m_s: must be positive, got {eas:g}")
        m_ = float(sp.mach_from_eas(eas, h))
        if m_ > limit:
            raise JaxwingInputError(f"eas_m_s: {eas:g} m/s EAS at {h:g} m is Mach {m_:.3f}, above {limit:g} "
                                    "(the VLM's Prandtl-Glauert range; knots given as m/s?)")
    if (load_factor is None) == (cl is None):
        raise JaxwingInputError("lift: give exactly one of load_factor or cl")
    q = float(sp.dynamic_pressure_from_eas(eas))
    S = aircraft.aero_reference.area_m2
    mtow = aircraft.masses.mtow_kg
    if mass_kg is not None:
        mass_kg = _finite("mass_kg", mass_kg)
        if not (0.1 * mtow <= mass_kg <= 2.0 * mtow):
            raise JaxwingInputError(f"mass_kg: {mass_kg:g} kg is not within 10 % .. 200 % of the MTOW "
                                    f"{mtow:g} kg (tonnes or pounds given as kg?)")
    if cl is not None:
        cl = _finite("cl", cl)
        if cl == 0.0 or abs(cl) > 2.0:
            raise JaxwingInputError(f"cl: {cl:g} must be non-zero and within [-2, 2] (a wing's lift coefficient)")
        if mass_kg is None:
            mass_kg = abs(cl) * q * S / isa.G0
            if not (0.1 * mtow <= mass_kg <= 2.0 * mtow):
                raise JaxwingInputError(f"cl: C_L {cl:g} at q = {q:.0f} Pa is level flight at {mass_kg:.0f} kg, "
                                        f"not within 10 % .. 200 % of the MTOW {mtow:g} kg; give --weight-kg")
        n = cl * q * S / (mass_kg * isa.G0)
    else:
        n = _finite("load_factor", load_factor)
        if mass_kg is None:
            mass_kg = mtow
    if n == 0.0 or abs(n) > 10.0:
        raise JaxwingInputError(f"load_factor: n = {n:g} must be non-zero and within [-10, 10]")

    cap = aircraft.fuel.mass_kg if aircraft.fuel is not None else 0.0
    if fuel_fraction is None:
        fuel = min(cap, max(0.0, mass_kg - aircraft.masses.mzfw_kg))
    else:
        f = _finite("fuel_fraction", fuel_fraction)
        if not (0.0 <= f <= 1.0):
            raise JaxwingInputError(f"fuel_fraction: {f:g} must be a fraction of the wing tank capacity in [0, 1]")
        if f > 0.0 and cap == 0.0:
            raise JaxwingInputError("fuel_fraction: the definition file has no wing fuel ([fuel] table)")
        fuel = f * cap

    controls = aircraft.controls
    by_name = {c.name: c for c in controls}
    defl = np.zeros(len(controls))
    for k, v in (control_deflections_deg or {}).items():
        if k not in by_name:
            raise JaxwingInputError(f"control {k!r}: no such control; the file has {sorted(by_name) or 'none'}")
        v = _finite(f"control {k!r} deflection (deg)", v)
        lim = math.degrees(by_name[k].max_deflection_rad)
        if abs(v) > lim + 1e-9:
            raise JaxwingInputError(f"control {k!r}: {v:g} deg is beyond its max_deflection_deg {lim:g}")
        defl[list(by_name).index(k)] = math.radians(v)
    symmetric = not any(c.antisymmetric and d != 0.0 for c, d in zip(controls, defl))
    return make_load_case(name, mass_kg=mass_kg, eas_m_s=eas, altitude_m=h, load_factor=n,
                          n_controls=len(controls), control_deflections_rad=defl, wing_fuel_mass_kg=fuel,
                          kind="user", symmetric=symmetric)


def thicknesses_from_dict(data: dict, n_nodes: int, source: str = "thicknesses") -> WingboxThicknesses:
    """Half-wing nodal thicknesses (root to tip, m) from a mapping with the keys
    `THICKNESS_KEYS` (each a list of `n_nodes` numbers or one number for all), at the
    top level or under "nodes" (the layout `jaxwing design --json` writes)."""
    if not isinstance(data, dict):
        raise JaxwingInputError(f"{source}: expected a JSON object with keys {list(THICKNESS_KEYS)}")
    if "nodes" in data and isinstance(data["nodes"], dict) and THICKNESS_KEYS[0] not in data:
        data = data["nodes"]
    out = []
    for k in THICKNESS_KEYS:
        if k not in data:
            raise JaxwingInputError(f"{source}: missing key {k!r} (need {list(THICKNESS_KEYS)}, in m)")
        try:
            a = np.asarray(data[k], dtype=float)
        except (TypeError, ValueError):
            raise JaxwingInputError(f"{source}: {k} must be numbers (m)") from None
        if a.ndim == 0:
            a = np.full(n_nodes, float(a))
        if a.shape != (n_nodes,):
            raise JaxwingInputError(f"{source}: {k} has {a.size} values; the half-wing model has "
                                    f"{n_nodes} nodes (root to tip; walls are given at the nodes)")
        if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
            raise JaxwingInputError(f"{source}: {k} must be positive and finite (m)")
        if np.max(a) > MAX_PLAUSIBLE_WALL_M:
            raise JaxwingInputError(f"{source}: {k} has a {np.max(a):g} m wall; thicknesses are in metres "
                                    "(millimetres given?)")
        out.append(jnp.asarray(a))
    return WingboxThicknesses(*out)


def load_thicknesses(path, n_nodes: int) -> WingboxThicknesses:
    """`thicknesses_from_dict` of a JSON file."""
    p = Path(path)
    if p.is_dir():
        raise JaxwingInputError(f"thicknesses: {str(p)!r} is a directory, not a JSON file of wall thicknesses")
    if not p.is_file():
        raise JaxwingInputError(f"thicknesses: file {str(p)!r} does not exist")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise JaxwingInputError(f"thicknesses: {p} is not valid JSON ({e})") from None
    return thicknesses_from_dict(data, n_nodes, source=str(p))


# ---------------------------------------------------------------------- the analysis


def _signed_eta(dm: DesignModel) -> np.ndarray:
    eta = np.asarray(dm.node_eta)
    if dm.full_span:
        eta = eta.copy()
        eta[: dm.axis.root_node] *= -1.0
    return eta


def _twist(vertices) -> Array:
    """(ns+1,) nose-up incidence of each station's chord line in the x-z plane, rad."""
    c = vertices[-1] - vertices[0]  # LE -> TE per station
    return jnp.arctan2(-c[:, 2], c[:, 0])


def postprocess(dm: DesignModel, case: LoadCase, t: WingboxThicknesses, r: CaseResult, *,
                divergence: bool = False, aero=None) -> FlightAnalysis:
    """The `FlightAnalysis` of an equilibrium already solved (`r` from
    `jaxwing.design.sizing.analyse_case` of `dm`, `case`, half-wing thicknesses `t`).
    Only `divergence=True` solves something more (the eigenproblem on the host)."""
    aero = aero or default_aero()
    tm = unfold_half(dm, t)
    dmt = dm.with_thicknesses(tm)
    model = dmt.aero
    q = jnp.asarray(r.q_nodes)
    loads = r.aero_loads
    mesh = model.meshes[0]
    bmap = model.maps[0]
    flight_mesh = deformed_meshes(model, q)[0]
    eta_n = _signed_eta(dm)
    w = np.asarray(bmap.weight)
    st_eta = (1 - w) * eta_n[np.asarray(bmap.node_a)] + w * eta_n[np.asarray(bmap.node_b)]
    qc = mesh.vertices[0] + 0.25 * (mesh.vertices[-1] - mesh.vertices[0])  # (ns+1, 3)
    width = jnp.linalg.norm(jnp.diff(qc[:, 1:], axis=0), axis=1)
    a = jnp.asarray(r.alpha_rad)
    e_lift = jnp.stack([-jnp.sin(a), 0.0 * a, jnp.cos(a)])
    lift_strip = loads.strip_forces[0] @ e_lift

    ef = r.forces
    g, te = dm.geometry, dm.at_ends(tm)
    end = lambda x, k: jax.tree.map(lambda a: a[:, k], x)  # noqa: E731
    ends = [section_stresses(end(g, k), end(te, k), ef.N, ef.M2[:, k], ef.M3[:, k], ef.V3, ef.V2, ef.T)
            for k in (0, 1)]
    use_b = (jnp.abs(ef.M2[:, 1]) > jnp.abs(ef.M2[:, 0]))[:, None]
    st = SectionStresses(*(jnp.where(use_b, b, a_) for a_, b in zip(
        (ends[0].sigma_corners, ends[0].sigma_wall, ends[0].tau_wall, ends[0].von_mises),
        (ends[1].sigma_corners, ends[1].sigma_wall, ends[1].tau_wall, ends[1].von_mises))))
    u = jnp.maximum(utilisation(ends[0], dm.material), utilisation(ends[1], dm.material))

    flight = eqx.tree_at(lambda f: f.alpha, case_flight(case, dm.full_span), a)
    q_d = float("nan")
    if divergence:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Prandtl-Glauert above M 0.7 (documented)
            q_d = divergence_dynamic_pressure(model, aero, flight, q)
    return FlightAnalysis(
        case=case, alpha_rad=a, CL=jnp.asarray(loads.CL), dynamic_pressure_pa=flight.dynamic_pressure,
        lift_n=case.load_factor * case.weight_n, node_eta=jnp.asarray(eta_n),
        nodes_jig_m=model.structure.nodes, displacements_m=q[:, :3], rotations_rad=q[:, 3:],
        station_eta=jnp.asarray(st_eta), twist_jig_rad=_twist(mesh.vertices),
        twist_flight_rad=_twist(flight_mesh.vertices), strip_eta=jnp.asarray(0.5 * (st_eta[1:] + st_eta[:-1])),
        lift_per_span_n_m=lift_strip / width, strip_cl=loads.strip_cl[0], forces=ef, stresses=st,
        utilisation=u, thicknesses=tm, mass=wing_mass(dm, tm),
        root_bending_moment_nm=jnp.asarray(r.root_bending_moment_nm), divergence_q_pa=jnp.asarray(q_d),
        full_span=dm.full_span)


def analyse(dm: DesignModel, thicknesses: WingboxThicknesses, case: LoadCase, aero=None, *,
            full_model: DesignModel | None = None, divergence: bool = True) -> FlightAnalysis:
    """The wing of half-wing thicknesses `thicknesses` (root to tip, m) in the steady
    flight state `case` (`flight_case`, or any `LoadCase`).

    `dm` is the half model; an antisymmetric case (aileron deflected) runs on
    `full_model` (the full-span `DesignModel` of the same wing, built with
    `build_design_model(aircraft, full_span=True)`), the thicknesses mirrored.
    Raises `JaxwingInputError` naming the case when the wing cannot trim it (stall,
    divergence, a trim target out of reach), and for thicknesses of the wrong size.
    """
    aero = aero or default_aero()
    model = dm
    if not case.symmetric:
        if full_model is None:
            raise JaxwingInputError(f"flight state {case.name!r}: antisymmetric (aileron deflected); pass "
                                    "full_model, the full-span DesignModel of the wing")
        model = full_model
    nn = dm.n_half_nodes
    for k, v in zip(THICKNESS_KEYS, (thicknesses.upper_skin, thicknesses.lower_skin,
                                     thicknesses.front_spar, thicknesses.rear_spar)):
        if jnp.shape(v) != (nn,):
            raise JaxwingInputError(f"thicknesses: {k} has shape {jnp.shape(v)}; the half wing has {nn} nodes")
    r = analyse_case(model, case, thicknesses, aero)
    return postprocess(model, case, thicknesses, r, divergence=divergence, aero=aero)


def analysis_summary(res: FlightAnalysis) -> dict:
    """The JSON-ready dict of a `FlightAnalysis` (SI units; lists per node/station/
    strip/element as described in `FlightAnalysis`)."""
    c = res.case
    f, s = res.forces, res.stresses
    L = lambda x: np.asarray(x).tolist()  # noqa: E731
    q_d = float(res.divergence_q_pa)
    return {
        "flight_state": {
            "mach": float(c.mach), "eas_m_s": float(c.eas_m_s), "tas_m_s": float(c.tas_m_s),
            "altitude_m": float(c.altitude_m), "dynamic_pressure_pa": float(res.dynamic_pressure_pa),
            "mass_kg": float(c.mass_kg), "wing_fuel_kg": float(c.wing_fuel_mass_kg),
            "load_factor": float(c.load_factor), "control_deflections_rad": L(c.control_deflections_rad),
            "full_span_model": res.full_span,
        },
        "alpha_rad": float(res.alpha_rad), "CL": float(res.CL), "lift_n": float(res.lift_n),
        "tip_deflection_m": res.tip_deflection_m, "tip_twist_rad": res.tip_twist_rad,
        "root_bending_moment_nm": float(res.root_bending_moment_nm),
        "max_utilisation": res.max_utilisation,
        "divergence_dynamic_pressure_pa": (None if math.isnan(q_d) else ("inf" if math.isinf(q_d) else q_d)),
        "masses": res.mass.as_dict(),
        "nodes": {"eta": L(res.node_eta), "jig_m": L(res.nodes_jig_m), "flight_m": L(res.nodes_flight_m),
                  "displacement_m": L(res.displacements_m), "rotation_rad": L(res.rotations_rad),
                  "upper_skin_m": L(res.thicknesses.upper_skin), "lower_skin_m": L(res.thicknesses.lower_skin),
                  "front_spar_m": L(res.thicknesses.front_spar), "rear_spar_m": L(res.thicknesses.rear_spar)},
        "stations": {"eta": L(res.station_eta), "twist_jig_rad": L(res.twist_jig_rad),
                     "twist_flight_rad": L(res.twist_flight_rad)},
        "strips": {"eta": L(res.strip_eta), "lift_per_span_n_m": L(res.lift_per_span_n_m), "cl": L(res.strip_cl)},
        "elements": {
            "N_n": L(f.N), "V2_n": L(f.V2), "V3_n": L(f.V3), "T_nm": L(f.T), "M2_nm": L(f.M2), "M3_nm": L(f.M3),
            "sigma_wall_pa": L(s.sigma_wall), "tau_wall_pa": L(s.tau_wall), "von_mises_pa": L(s.von_mises),
            "utilisation": L(res.utilisation),
            "wall_order": ["upper_skin", "lower_skin", "front_spar", "rear_spar"],
        },
    }
