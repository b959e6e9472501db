"""Aircraft definition files: reading and validating them into plain dataclasses.

A definition is a TOML file (read with the standard library's `tomllib`; `tomli`, the same
parser, on Python 3.10). Built-in
definitions live in `jaxwing/data/aircraft/*.toml` (`builtin_aircraft()` lists them;
`load_aircraft("a320_200")` loads one by name). Every number is SI in the file, with
the unit in the key name (`_m`, `_kg`, `_pa`, `_m_s`, ...); angles are degrees in the
file (`_deg`) and radians in Python (`_rad`). The parsed `Aircraft` is a tree of
frozen dataclasses of Python floats: geometry construction (meshes, beams) is not done
here but in `jaxwing.geometry`, from these objects.

Layout of a file (see the built-in ones for complete, commented examples)::

    [aircraft]          name, description
    [aero_reference]    area_m2, span_m, chord_m, moment_point_m = [x, y, z]
    [masses]            mtow_kg, mzfw_kg, mlw_kg, oew_kg, secondary_structure_fraction,
                        secondary_structure_mass_kg (optional: a fixed secondary mass)
    [speeds]            mach_c and one of vc_eas_m_s / design_altitude_m;
                        vd_eas_m_s, mach_d, max_operating_altitude_m (optional)
    [material]          name (built-in) and/or youngs_modulus_pa, shear_modulus_pa,
                        density_kg_m3, allowable_stress_pa (or yield_strength_pa and
                        factor_of_safety), allowable_shear_pa (or shear_yield_ratio)
    [[surfaces]]        name, root_leading_edge_m, symmetric, n_chord, spacing, chord_spacing
      [[surfaces.partitions]]  span_m, root_chord_m, tip_chord_m, sweep_deg,
                        dihedral_deg, root_twist_deg, tip_twist_deg,
                        root_thickness_ratio, tip_thickness_ratio, front_spar,
                        rear_spar, n_span
      [[surfaces.controls]]    name, eta_start, eta_end, hinge, antisymmetric,
                        max_deflection_deg
    [[engines]]         name, surface, mass_kg, spanwise_position_m or eta,
                        cg_offset_m, thrust_n, symmetric
    [[landing_gear]]    name, surface, mass_kg, spanwise_position_m or eta, cg_offset_m
    [fuel]              surface, fuelled_span = [eta_start, eta_end], mass_kg,
                        density_kg_m3
    [[joints]]          surfaces = [a, b], etas = [1.0, 0.52], kind ("rigid"/"ball")
    [fuselage]          width_m, roll_inertia_kg_m2 (optional; the roll inertia of
                        everything the wing model does not hold)
    [critical_cases]    include = [...], gust_model, gust_altitudes_m, roll_reaction
    [[load_cases]]      user cases: name, mass_kg or mass ("mtow"/"mzfw"/"mlw"),
                        wing_fuel_mass_kg, eas_m_s or mach, altitude_m, load_factor,
                        symmetric, sideslip_deg, [load_cases.control_deflections_deg]
    [reference]         published masses etc. for validation reports (numbers)

Geometry conventions (as dAEDalus, class_wingsegment): a partition's `span_m` is its
length in the y-z plane between its root and tip sections (before sweep), `dihedral_deg`
tilts it out of the x-y plane, and its quarter-chord line moves aft by
span_m * tan(sweep). `eta` is the fraction of a surface's total span (sum of its
partition spans) from its root. `front_spar`/`rear_spar` are chord fractions, one number
(constant) or [root, tip]; `hinge` is the chord fraction of the control hinge line.
`spacing` is the spanwise panel spacing law within each partition (`chord_spacing` the
chordwise one); "uniform" or "cosine". Consecutive partitions share their joint section:
a partition's root chord and root twist must equal the previous tip values (as
`jaxwing.geometry.planform` requires).

Every user error raises `JaxwingInputError` naming the file, the key path and the reason
(unknown keys get a "did you mean" suggestion; implausible magnitudes hint at a unit
slip such as millimetres or feet). Across tables (`_plausibility`, before any model is
built): the component masses against MTOW and OEW, MZFW and MLW against MTOW, the wing
loading, the reference area and span against the planform, control surfaces behind the
wingbox, and the file's mesh against this machine's memory (`check_mesh_memory`).
"""

from __future__ import annotations

import difflib
import math
import os
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from jaxwing._checks import JaxwingInputError
from jaxwing.loads.cases import CRITICAL_CASE_NAMES, ROLL_REACTIONS

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: tomli is the package tomllib was taken from (a dependency there)
    import tomli as tomllib

FOOT = 0.3048

# ---------------------------------------------------------------------------------------
# Parsed objects
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Partition:
    """One trapezoidal partition of a lifting surface (SI, radians)."""

    span_m: float
    root_chord_m: float
    tip_chord_m: float
    sweep_rad: float  # quarter-chord sweep
    dihedral_rad: float
    root_twist_rad: float
    tip_twist_rad: float
    root_thickness_ratio: float
    tip_thickness_ratio: float
    front_spar: tuple[float, float]  # chord fraction at (root, tip)
    rear_spar: tuple[float, float]
    n_span: int


@dataclass(frozen=True)
class Control:
    """A trailing-edge control surface spanning [eta_start, eta_end] of its surface."""

    name: str
    eta_start: float
    eta_end: float
    hinge: float  # chord fraction of the hinge line
    antisymmetric: bool  # deflected +/- on the right/left (aileron)
    max_deflection_rad: float


@dataclass(frozen=True)
class Surface:
    """A lifting surface: a chain of partitions from its root leading edge."""

    name: str
    root_leading_edge_m: tuple[float, float, float]
    symmetric: bool
    n_chord: int
    spacing: str  # spanwise panel spacing within each partition
    partitions: tuple[Partition, ...]
    controls: tuple[Control, ...] = ()
    chord_spacing: str = "uniform"

    @property
    def span_m(self) -> float:
        """Total length of the partitions in the y-z plane (one side), m."""
        return sum(p.span_m for p in self.partitions)

    def quarter_chord_points(self) -> list[tuple[float, float, float]]:
        """Quarter-chord points (x, y, z), m, at the root and every partition tip.

        Jig shape without twist: x_c/4 advances by span tan(sweep), (y, z) by
        span (cos, sin)(dihedral).
        """
        x, y, z = self.root_leading_edge_m
        x += 0.25 * self.partitions[0].root_chord_m
        pts = [(x, y, z)]
        for p in self.partitions:
            x += p.span_m * math.tan(p.sweep_rad)
            y += p.span_m * math.cos(p.dihedral_rad)
            z += p.span_m * math.sin(p.dihedral_rad)
            pts.append((x, y, z))
        return pts

    @property
    def projected_area_m2(self) -> float:
        """Planform area projected on the x-y plane, m^2 (both sides if symmetric)."""
        a = sum(p.span_m * abs(math.cos(p.dihedral_rad)) * 0.5 * (p.root_chord_m + p.tip_chord_m) for p in self.partitions)
        return 2.0 * a if self.symmetric else a

    @property
    def y_range_m(self) -> tuple[float, float]:
        """(min, max) y of the quarter-chord line, m (right-hand side)."""
        ys = [pt[1] for pt in self.quarter_chord_points()]
        return min(ys), max(ys)

    @property
    def has_vertical_part(self) -> bool:
        """True when a partition is closer to vertical than horizontal (fin, winglet)."""
        return any(45.0 < abs(math.degrees(p.dihedral_rad)) < 135.0 for p in self.partitions)

    def eta_at_y(self, y_m: float) -> float | None:
        """Span fraction of the first point of the quarter-chord line at y (m), or None."""
        pts = self.quarter_chord_points()
        s0 = 0.0
        for p, a, b in zip(self.partitions, pts[:-1], pts[1:]):
            lo, hi = sorted((a[1], b[1]))
            if lo - 1e-9 <= y_m <= hi + 1e-9:
                dy = b[1] - a[1]
                f = 0.0 if abs(dy) < 1e-12 else (y_m - a[1]) / dy
                return (s0 + f * p.span_m) / self.span_m
            s0 += p.span_m
        return None


@dataclass(frozen=True)
class PointMass:
    """An engine or a landing gear attached to a surface.

    `spanwise_position_m` is the body-axis y of its attachment station (right side; a
    symmetric item is mirrored to -y), `eta` the same station as a fraction of the
    surface span; `cg_offset_m` the (x, y, z) offset of its centre of gravity from the
    surface's elastic axis at that station, m; `thrust_n` 0 for a landing gear.
    """

    name: str
    surface: str
    mass_kg: float
    eta: float
    spanwise_position_m: float
    cg_offset_m: tuple[float, float, float]
    thrust_n: float
    symmetric: bool


@dataclass(frozen=True)
class Fuel:
    """Wing fuel: `mass_kg` (both sides for a symmetric surface) in the fuelled span."""

    surface: str
    fuelled_span: tuple[float, float]  # eta start, end
    mass_kg: float
    density_kg_m3: float


@dataclass(frozen=True)
class Masses:
    """Design masses, kg, and the secondary wing structure.

    `secondary_structure_mass_kg` (both sides), when given, is the seed's input: a
    fixed secondary mass (thesis 3.2.2, 4.2.1: 2644 kg for the A320, its Table 7 wing
    minus wingbox for every aircraft), spread uniformly as inertial relief. Without it
    the secondary mass is `secondary_structure_fraction` of the computed wing mass."""

    mtow_kg: float
    mzfw_kg: float
    mlw_kg: float
    oew_kg: float | None
    secondary_structure_fraction: float
    secondary_structure_mass_kg: float | None = None


@dataclass(frozen=True)
class Speeds:
    """Design speed inputs (see `jaxwing.loads.speeds`); None where not given."""

    mach_c: float
    vc_eas_m_s: float | None
    design_altitude_m: float | None
    vd_eas_m_s: float | None
    mach_d: float | None
    max_operating_altitude_m: float | None

    def design_speeds(self):
        """The `jaxwing.loads.speeds.DesignSpeeds` of these inputs."""
        from jaxwing.loads import speeds as sp

        if self.vc_eas_m_s is not None:
            return sp.design_speeds_from_eas(self.vc_eas_m_s, self.mach_c, self.vd_eas_m_s, self.mach_d)
        ds = sp.design_speeds_from_mach(self.mach_c, self.design_altitude_m)
        return sp.design_speeds_from_eas(ds.v_c_eas, self.mach_c, self.vd_eas_m_s, self.mach_d)


@dataclass(frozen=True)
class Material:
    """Wingbox material. `allowable_stress_pa` / `allowable_shear_pa` are the allowables
    at limit load (the factor of safety included: yield / FoS, seed eqs. 9-10); when the
    file gives `yield_strength_pa` and `factor_of_safety`, they are kept as well."""

    name: str
    youngs_modulus_pa: float
    shear_modulus_pa: float
    density_kg_m3: float
    allowable_stress_pa: float
    allowable_shear_pa: float
    yield_strength_pa: float | None
    factor_of_safety: float | None


@dataclass(frozen=True)
class AeroReference:
    """Aerodynamic reference area m^2, span m, chord m and moment point (x, y, z) m."""

    area_m2: float
    span_m: float
    chord_m: float
    moment_point_m: tuple[float, float, float]

    @property
    def mean_geometric_chord_m(self) -> float:
        """S / b, m (the chord of the gust mass ratio)."""
        return self.area_m2 / self.span_m


@dataclass(frozen=True)
class Joint:
    """A structural connection between the ends of two surfaces (box-wing, C-wing)."""

    surfaces: tuple[str, str]
    etas: tuple[float, float]  # span fraction of the connection point on each surface
    kind: str  # "rigid" (all six DOF) or "ball" (translations only)


@dataclass(frozen=True)
class UserLoadCase:
    """A load case written in the definition file (SI, radians)."""

    name: str
    mass_kg: float
    wing_fuel_mass_kg: float
    eas_m_s: float | None
    mach: float | None
    altitude_m: float
    load_factor: float
    symmetric: bool
    sideslip_rad: float
    control_deflections_rad: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class CriticalCaseOptions:
    """Which built-in critical cases to generate and how (see `jaxwing.loads.cases`).

    `roll_reaction`: how the rolling moment of the roll cases is reacted: "rational"
    (CS 25.349(a): the steady roll, and the maximum roll acceleration at zero rate
    reacted by the roll inertia of the aircraft's masses) or "root" (the conservative
    manner: the whole rolling moment reacted at the clamped wing root)."""

    include: tuple[str, ...] | None
    gust_model: str
    gust_altitudes_m: tuple[float, ...] | None
    roll_reaction: str = "rational"


@dataclass(frozen=True)
class Fuselage:
    """What the one-wing model needs of the fuselage: its width, m (the roll inertia
    estimate of `jaxwing.loads.cases.rest_roll_inertia_kg_m2`), and optionally the roll
    inertia of everything outside the wing model (fuselage, payload, tail), kg m^2,
    which then replaces that estimate."""

    width_m: float | None
    roll_inertia_kg_m2: float | None = None


@dataclass(frozen=True)
class Aircraft:
    """A parsed, validated aircraft definition."""

    name: str
    description: str
    source: str
    aero_reference: AeroReference
    masses: Masses
    speeds: Speeds
    material: Material
    surfaces: tuple[Surface, ...]
    engines: tuple[PointMass, ...]
    landing_gear: tuple[PointMass, ...]
    fuel: Fuel | None
    joints: tuple[Joint, ...]
    critical_cases: CriticalCaseOptions
    load_cases: tuple[UserLoadCase, ...]
    reference: dict[str, Any]
    fuselage: Fuselage | None = None

    def surface(self, name: str) -> Surface:
        """The surface called `name`."""
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def controls(self) -> tuple[Control, ...]:
        """All control surfaces, in file order (the order of control deflection vectors)."""
        return tuple(c for s in self.surfaces for c in s.controls)

    @property
    def control_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controls)

    @property
    def has_vertical_surfaces(self) -> bool:
        """True when any surface has a fin or winglet part (lateral gusts matter)."""
        return any(s.has_vertical_part for s in self.surfaces)


# ---------------------------------------------------------------------------------------
# Built-in materials
# ---------------------------------------------------------------------------------------

BUILTIN_MATERIALS: dict[str, dict[str, float]] = {
    # dAEDalus 'aluminum' (dAEDalusNXT structures/class_material.m, (C) 2011 K. Seywald,
    # the seed's author): E, G, rho and sigma = 250 MPa, read as the tensile *yield*
    # strength with FoS 1.5 (seed eq. 9 and 2.5: "the allowable yield stress ... includes
    # a factor of safety ... FoS = 1.5, equivalent to a layout for the ultimate load with
    # the yield tensile strength"; the successor's sizing rule multiplies the loads by
    # its safety_factor = 1.5 against 250 MPa), so sigma_alw = 166.7 MPa; shear by eq. 10,
    # tau_alw = 0.55 sigma_yield / FoS = 91.7 MPa.
    "daedalus_aluminium": {
        "youngs_modulus_pa": 68.9e9,
        "shear_modulus_pa": 26.0e9,
        "density_kg_m3": 2800.0,
        "yield_strength_pa": 250.0e6,
        "factor_of_safety": 1.5,
        "shear_yield_ratio": 0.55,
    },
    # ASM Aerospace Specification Metals data sheets (typical values), with FoS 1.5.
    "aluminium_2024_t3": {
        "youngs_modulus_pa": 73.1e9,
        "shear_modulus_pa": 28.0e9,
        "density_kg_m3": 2780.0,
        "yield_strength_pa": 345.0e6,
        "factor_of_safety": 1.5,
    },
    "aluminium_7075_t6": {
        "youngs_modulus_pa": 71.7e9,
        "shear_modulus_pa": 26.9e9,
        "density_kg_m3": 2810.0,
        "yield_strength_pa": 503.0e6,
        "factor_of_safety": 1.5,
    },
}

# ---------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------

_MISSING = object()


class _Table:
    """A TOML table with a fixed set of allowed keys; typed, bounded getters."""

    def __init__(self, data: Any, path: str, allowed: tuple[str, ...], source: str):
        self.path = path
        self.source = source
        if not isinstance(data, dict):
            self.fail(None, f"must be a table, got {type(data).__name__}")
        self.data = data
        self.allowed = allowed
        for key in data:
            if key not in allowed:
                near = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f"; did you mean '{near[0]}'?" if near else f"; allowed keys: {', '.join(allowed)}"
                self.fail(key, f"unknown key{hint}")

    def where(self, key: str | None) -> str:
        p = self.path if key is None else (f"{self.path}.{key}" if self.path else key)
        return f"{self.source}: {p}"

    def fail(self, key: str | None, reason: str):
        raise JaxwingInputError(f"{self.where(key)}: {reason}")

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default):
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            near = difflib.get_close_matches(key, list(self.data), n=1, cutoff=0.6)
            self.fail(key, "missing required key" + (f" (found '{near[0]}')" if near else ""))
        return default

    def number(self, key, default=_MISSING, *, lo=None, hi=None, strict_lo=False, unit_hints=()):
        if key not in self.data and default is not _MISSING:
            return default
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(key, f"must be a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v}")
        self._bounds(key, v, lo, hi, strict_lo, unit_hints)
        return v

    def _bounds(self, key, v, lo, hi, strict_lo, unit_hints):
        bad_lo = lo is not None and (v <= lo if strict_lo else v < lo)
        bad_hi = hi is not None and v > hi
        if bad_lo or bad_hi:
            hint = ""
            for factor, unit in unit_hints:
                w = v * factor
                if (lo is None or w >= lo) and (hi is None or w <= hi):
                    hint = f" (is it in {unit}?)"
                    break
            rng = f"[{'' if lo is None else lo}, {'' if hi is None else hi}]"
            what = "negative" if (v < 0 and lo is not None and lo >= 0) else "implausible"
            self.fail(key, f"{what} value {v:g}, expected {'>' if strict_lo else ''}{rng}{hint}")

    def integer(self, key, default=_MISSING, *, lo=None, hi=None):
        if key not in self.data and default is not _MISSING:
            return default
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"must be an integer, got {type(v).__name__} {v!r}")
        self._bounds(key, v, lo, hi, False, ())
        return v

    def boolean(self, key, default=_MISSING):
        v = self._get(key, default)
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {v!r}")
        return v

    def string(self, key, default=_MISSING, *, choices=None):
        if key not in self.data and default is not _MISSING:
            return default
        v = self._get(key, default)
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            near = difflib.get_close_matches(v, choices, n=1, cutoff=0.5)
            self.fail(key, f"must be one of {list(choices)}, got {v!r}" + (f"; did you mean '{near[0]}'?" if near else ""))
        return v

    def numbers(self, key, n=None, default=_MISSING, *, lo=None, hi=None, unit_hints=()):
        if key not in self.data and default is not _MISSING:
            return default
        v = self._get(key, default)
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(key, f"must be a list of {n if n else 'some'} numbers, got {v!r}")
        out = []
        for i, e in enumerate(v):
            if isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e):
                self.fail(f"{key}[{i}]", f"must be a finite number, got {e!r}")
            self._bounds(f"{key}[{i}]", float(e), lo, hi, False, unit_hints)
            out.append(float(e))
        return tuple(out)

    def pair(self, key, default=_MISSING, *, lo=None, hi=None):
        """A number (constant) or [root, tip]."""
        v = self._get(key, default)
        if isinstance(v, list):
            return self.numbers(key, 2, lo=lo, hi=hi)
        x = self.number(key, default, lo=lo, hi=hi)
        return (x, x)

    def table(self, key, default=_MISSING):
        v = self._get(key, default)
        if v is not None and not isinstance(v, dict):
            self.fail(key, f"must be a table, got {type(v).__name__}")
        return v

    def tables(self, key):
        v = self.data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
            self.fail(key, "must be an array of tables ([[...]])")
        return v


_LEN_HINTS = ((1e-3, "millimetres"), (1e-2, "centimetres"), (FOOT, "feet"))
_ALT_HINTS = ((FOOT, "feet"),)
_MASS_HINTS = ((1e3, "tonnes"), (0.45359237, "pounds"))
_PA_HINTS = ((1e6, "MPa"), (1e9, "GPa"))

# ---------------------------------------------------------------------------------------
# Parsers per table
# ---------------------------------------------------------------------------------------

_PARTITION_KEYS = (
    "span_m", "root_chord_m", "tip_chord_m", "sweep_deg", "dihedral_deg", "root_twist_deg",
    "tip_twist_deg", "root_thickness_ratio", "tip_thickness_ratio", "front_spar",
    "rear_spar", "n_span",
)  # fmt: skip


def _partition(d, path, src) -> Partition:
    t = _Table(d, path, _PARTITION_KEYS, src)
    fs = t.pair("front_spar", lo=0.0, hi=1.0)
    rs = t.pair("rear_spar", lo=0.0, hi=1.0)
    for i, end in enumerate(("root", "tip")):
        if not fs[i] < rs[i]:
            t.fail("rear_spar", f"rear spar ({rs[i]:g}) must lie aft of the front spar ({fs[i]:g}) at the {end}")
    return Partition(
        span_m=t.number("span_m", lo=0.0, hi=100.0, strict_lo=True, unit_hints=_LEN_HINTS),
        root_chord_m=t.number("root_chord_m", lo=0.02, hi=30.0, unit_hints=_LEN_HINTS),
        tip_chord_m=t.number("tip_chord_m", lo=0.02, hi=30.0, unit_hints=_LEN_HINTS),
        sweep_rad=math.radians(t.number("sweep_deg", lo=-75.0, hi=75.0)),
        dihedral_rad=math.radians(t.number("dihedral_deg", lo=-180.0, hi=180.0)),
        root_twist_rad=math.radians(t.number("root_twist_deg", lo=-30.0, hi=30.0)),
        tip_twist_rad=math.radians(t.number("tip_twist_deg", lo=-30.0, hi=30.0)),
        root_thickness_ratio=t.number("root_thickness_ratio", lo=0.01, hi=0.4, unit_hints=((0.01, "percent"),)),
        tip_thickness_ratio=t.number("tip_thickness_ratio", lo=0.01, hi=0.4, unit_hints=((0.01, "percent"),)),
        front_spar=fs,
        rear_spar=rs,
        n_span=t.integer("n_span", lo=1, hi=500),
    )


_CONTROL_KEYS = ("name", "eta_start", "eta_end", "hinge", "antisymmetric", "max_deflection_deg")


def _control(d, path, src) -> Control:
    t = _Table(d, path, _CONTROL_KEYS, src)
    c = Control(
        name=t.string("name"),
        eta_start=t.number("eta_start", lo=0.0, hi=1.0),
        eta_end=t.number("eta_end", lo=0.0, hi=1.0),
        hinge=t.number("hinge", lo=0.0, hi=1.0, strict_lo=True),
        antisymmetric=t.boolean("antisymmetric"),
        max_deflection_rad=math.radians(t.number("max_deflection_deg", lo=0.0, hi=60.0, strict_lo=True)),
    )
    if not c.eta_start < c.eta_end:
        t.fail("eta_end", f"must be larger than eta_start ({c.eta_start:g}), got {c.eta_end:g}")
    if c.hinge >= 1.0:
        t.fail("hinge", "the hinge line must lie ahead of the trailing edge (< 1)")
    return c


_SURFACE_KEYS = (
    "name", "root_leading_edge_m", "symmetric", "n_chord", "spacing", "chord_spacing", "partitions", "controls",
)  # fmt: skip
SPACINGS = ("uniform", "cosine", "sine")  # = jaxwing.geometry.planform.SPACINGS (tests/test_aircraft_files)


def _surface(d, path, src) -> Surface:
    t = _Table(d, path, _SURFACE_KEYS, src)
    name = t.string("name")
    parts = t.tables("partitions")
    if not parts:
        t.fail("partitions", "a surface needs at least one [[surfaces.partitions]] table")
    partitions = tuple(_partition(p, f"{path}.partitions[{i}]", src) for i, p in enumerate(parts))
    # Consecutive partitions share a section (jaxwing.geometry.planform): same chord and
    # twist, and no 180-degree fold.
    for k in range(1, len(partitions)):
        p, q = partitions[k], partitions[k - 1]
        pk = f"{path}.partitions[{k}]"
        if abs(p.root_chord_m - q.tip_chord_m) > 1e-9 * q.tip_chord_m:
            raise JaxwingInputError(
                f"{src}: {pk}.root_chord_m: must equal the tip_chord_m of partitions[{k - 1}] "
                f"(they share that section), got {p.root_chord_m:g} != {q.tip_chord_m:g}"
            )
        if abs(p.root_twist_rad - q.tip_twist_rad) > 1e-12:
            raise JaxwingInputError(
                f"{src}: {pk}.root_twist_deg: must equal the tip_twist_deg of partitions[{k - 1}] "
                f"(shared section), got {math.degrees(p.root_twist_rad):g} != {math.degrees(q.tip_twist_rad):g}"
            )
        if abs(math.cos(p.dihedral_rad - q.dihedral_rad) + 1.0) < 1e-9:
            raise JaxwingInputError(f"{src}: {pk}.dihedral_deg: folds back onto partitions[{k - 1}] (180 deg kink)")
    controls = tuple(_control(c, f"{path}.controls[{i}]", src) for i, c in enumerate(t.tables("controls")))
    seen = set()
    for i, c in enumerate(controls):
        if c.name in seen:
            raise JaxwingInputError(f"{src}: {path}.controls[{i}].name: duplicate control name {c.name!r}")
        seen.add(c.name)
    return Surface(
        name=name,
        root_leading_edge_m=t.numbers("root_leading_edge_m", 3, lo=-300.0, hi=300.0, unit_hints=_LEN_HINTS),
        symmetric=t.boolean("symmetric"),
        n_chord=t.integer("n_chord", lo=1, hi=100),
        spacing=t.string("spacing", "uniform", choices=SPACINGS),
        partitions=partitions,
        controls=controls,
        chord_spacing=t.string("chord_spacing", "uniform", choices=SPACINGS),
    )


_POINT_KEYS = ("name", "surface", "mass_kg", "spanwise_position_m", "eta", "cg_offset_m", "thrust_n", "symmetric")


def _point_mass(d, path, src, surfaces: dict[str, Surface], *, engine: bool) -> PointMass:
    keys = _POINT_KEYS if engine else tuple(k for k in _POINT_KEYS if k != "thrust_n")
    t = _Table(d, path, keys, src)
    sname = t.string("surface")
    if sname not in surfaces:
        near = difflib.get_close_matches(sname, list(surfaces), n=1, cutoff=0.5)
        t.fail("surface", f"no surface called {sname!r}" + (f"; did you mean '{near[0]}'?" if near else f"; surfaces: {list(surfaces)}"))
    s = surfaces[sname]
    if t.has("eta") == t.has("spanwise_position_m"):
        t.fail("spanwise_position_m", "give exactly one of 'spanwise_position_m' (body y, m) and 'eta' (span fraction)")
    y_lo, y_hi = s.y_range_m
    if t.has("eta"):
        eta = t.number("eta", lo=0.0, hi=1.0)
        # y of the station from the quarter-chord line
        pts = s.quarter_chord_points()
        target = eta * s.span_m
        acc = 0.0
        y = pts[-1][1]
        for p, a, b in zip(s.partitions, pts[:-1], pts[1:]):
            if target <= acc + p.span_m + 1e-12:
                f = (target - acc) / p.span_m
                y = a[1] + f * (b[1] - a[1])
                break
            acc += p.span_m
    else:
        y = t.number("spanwise_position_m", lo=-300.0, hi=300.0, unit_hints=_LEN_HINTS)
        if s.symmetric and y < 0:
            t.fail("spanwise_position_m", f"give the right-hand (positive y) station of a mirrored item, got {y:g}")
        eta = s.eta_at_y(y)
        if eta is None:
            t.fail("spanwise_position_m", f"{y:g} m lies off surface {sname!r}, which spans y = {y_lo:.3f} .. {y_hi:.3f} m")
    return PointMass(
        name=t.string("name"),
        surface=sname,
        mass_kg=t.number("mass_kg", lo=0.0, hi=1e5, strict_lo=True, unit_hints=_MASS_HINTS),
        eta=eta,
        spanwise_position_m=y,
        cg_offset_m=t.numbers("cg_offset_m", 3, (0.0, 0.0, 0.0), lo=-50.0, hi=50.0, unit_hints=_LEN_HINTS),
        thrust_n=t.number("thrust_n", 0.0, lo=0.0, hi=2e6) if engine else 0.0,
        symmetric=t.boolean("symmetric", s.symmetric),
    )


def _box_volume_m3(s: Surface, eta0: float, eta1: float, n: int = 40) -> float:
    """Idealised rectangular wingbox volume of one side between two span fractions, m^3.

    Width (rear - front spar) c, height t/c c; an upper bound of the tank volume (real
    tanks lose ~20-30 % to ribs, stringers, the profile's curvature and the expansion
    space), used only as a plausibility check of the fuel mass.
    """
    vol, s0 = 0.0, 0.0
    for p in s.partitions:
        for k in range(n):
            f = (k + 0.5) / n
            eta = (s0 + f * p.span_m) / s.span_m
            if eta0 <= eta <= eta1:
                c = p.root_chord_m + f * (p.tip_chord_m - p.root_chord_m)
                tc = p.root_thickness_ratio + f * (p.tip_thickness_ratio - p.root_thickness_ratio)
                w = (p.rear_spar[0] - p.front_spar[0]) + f * (
                    (p.rear_spar[1] - p.front_spar[1]) - (p.rear_spar[0] - p.front_spar[0])
                )
                vol += w * c * tc * c * p.span_m / n
        s0 += p.span_m
    return vol


def _fuel(d, src, surfaces: dict[str, Surface]) -> Fuel:
    t = _Table(d, "fuel", ("surface", "fuelled_span", "mass_kg", "density_kg_m3"), src)
    sname = t.string("surface")
    if sname not in surfaces:
        t.fail("surface", f"no surface called {sname!r}; surfaces: {list(surfaces)}")
    span = t.numbers("fuelled_span", 2)
    if not (0.0 <= span[0] < span[1] <= 1.0):
        t.fail("fuelled_span", f"must be [eta_start, eta_end] with 0 <= start < end <= 1 (inside the wing), got {list(span)}")
    f = Fuel(
        surface=sname,
        fuelled_span=span,
        mass_kg=t.number("mass_kg", lo=0.0, hi=5e5, unit_hints=_MASS_HINTS),
        density_kg_m3=t.number("density_kg_m3", lo=500.0, hi=1100.0),
    )
    s = surfaces[sname]
    sides = 2.0 if s.symmetric else 1.0
    need = f.mass_kg / f.density_kg_m3 / sides
    have = _box_volume_m3(s, *span)
    if need > have:
        t.fail("mass_kg", f"{f.mass_kg:g} kg needs {need:.2f} m^3 per side, more than the fuelled wingbox holds ({have:.2f} m^3)")
    return f


def _masses(d, src) -> Masses:
    t = _Table(d, "masses", ("mtow_kg", "mzfw_kg", "mlw_kg", "oew_kg", "secondary_structure_fraction",
                             "secondary_structure_mass_kg"), src)
    m = Masses(
        mtow_kg=t.number("mtow_kg", lo=10.0, hi=1.5e6, strict_lo=True, unit_hints=_MASS_HINTS),
        mzfw_kg=t.number("mzfw_kg", lo=10.0, hi=1.5e6, strict_lo=True, unit_hints=_MASS_HINTS),
        mlw_kg=t.number("mlw_kg", lo=10.0, hi=1.5e6, strict_lo=True, unit_hints=_MASS_HINTS),
        oew_kg=t.number("oew_kg", None, lo=10.0, hi=1.5e6, unit_hints=_MASS_HINTS),
        secondary_structure_fraction=t.number("secondary_structure_fraction", 0.3, lo=0.0, hi=0.9),
        secondary_structure_mass_kg=t.number("secondary_structure_mass_kg", None, lo=0.0, hi=5e5,
                                             unit_hints=_MASS_HINTS),
    )
    if m.mzfw_kg > m.mtow_kg:
        t.fail("mzfw_kg", f"MZFW ({m.mzfw_kg:g} kg) exceeds MTOW ({m.mtow_kg:g} kg)")
    if m.mlw_kg > m.mtow_kg:
        t.fail("mlw_kg", f"MLW ({m.mlw_kg:g} kg) exceeds MTOW ({m.mtow_kg:g} kg)")
    if m.oew_kg is not None and m.oew_kg >= m.mzfw_kg:
        t.fail("oew_kg", f"OEW ({m.oew_kg:g} kg) is not below MZFW ({m.mzfw_kg:g} kg): MZFW is OEW plus the "
               "maximum payload")
    return m


def _speeds(d, src) -> Speeds:
    t = _Table(
        d, "speeds",
        ("mach_c", "vc_eas_m_s", "design_altitude_m", "vd_eas_m_s", "mach_d", "max_operating_altitude_m"),
        src,
    )  # fmt: skip
    s = Speeds(
        mach_c=t.number("mach_c", lo=0.05, hi=0.99),
        vc_eas_m_s=t.number("vc_eas_m_s", None, lo=20.0, hi=400.0, unit_hints=((0.514444, "knots"),)),
        design_altitude_m=t.number("design_altitude_m", None, lo=0.0, hi=20000.0, unit_hints=_ALT_HINTS),
        vd_eas_m_s=t.number("vd_eas_m_s", None, lo=20.0, hi=450.0, unit_hints=((0.514444, "knots"),)),
        mach_d=t.number("mach_d", None, lo=0.05, hi=0.99),
        max_operating_altitude_m=t.number("max_operating_altitude_m", None, lo=1000.0, hi=20000.0, unit_hints=_ALT_HINTS),
    )
    if (s.vc_eas_m_s is None) == (s.design_altitude_m is None):
        t.fail("vc_eas_m_s", "give exactly one of 'vc_eas_m_s' and 'design_altitude_m' (the other follows from mach_c)")
    try:
        ds = s.design_speeds()
        _ = float(ds.design_altitude_m), float(ds.dive_crossover_altitude_m)
    except JaxwingInputError as e:
        t.fail(None, f"inconsistent design speeds: {e}")
    if s.vd_eas_m_s is not None and s.vc_eas_m_s is not None and s.vd_eas_m_s <= s.vc_eas_m_s:
        t.fail("vd_eas_m_s", f"v_D ({s.vd_eas_m_s:g}) must exceed v_C ({s.vc_eas_m_s:g})")
    if s.mach_d is not None and s.mach_d <= s.mach_c:
        t.fail("mach_d", f"M_D ({s.mach_d:g}) must exceed M_C ({s.mach_c:g})")
    if s.mach_d is None and 1.07 * s.mach_c >= 1.0:
        t.fail("mach_c", f"M_D = 1.07 M_C = {1.07 * s.mach_c:.3f} is not subsonic; give mach_d")
    return s


_MATERIAL_KEYS = (
    "name", "youngs_modulus_pa", "shear_modulus_pa", "density_kg_m3", "allowable_stress_pa",
    "allowable_shear_pa", "yield_strength_pa", "factor_of_safety", "shear_yield_ratio",
)  # fmt: skip


def _material(d, src) -> Material:
    t = _Table(d, "material", _MATERIAL_KEYS, src)
    name = t.string("name", "user")
    base: dict[str, float] = {}
    if t.has("name") and name != "user":
        if name not in BUILTIN_MATERIALS:
            t.string("name", choices=tuple(BUILTIN_MATERIALS))
        base = dict(BUILTIN_MATERIALS[name])
    merged = {**base, **{k: v for k, v in d.items() if k != "name"}}
    m = _Table(merged, "material", _MATERIAL_KEYS[1:], src)
    e = m.number("youngs_modulus_pa", lo=1e8, hi=1.5e12, unit_hints=_PA_HINTS)
    g = m.number("shear_modulus_pa", lo=1e7, hi=1e12, unit_hints=_PA_HINTS)
    ys = m.number("yield_strength_pa", None, lo=1e6, hi=1e10, unit_hints=_PA_HINTS)
    fos = m.number("factor_of_safety", None, lo=1.0, hi=5.0)
    ratio = m.number("shear_yield_ratio", None, lo=0.1, hi=1.0)
    if m.has("allowable_stress_pa") and "allowable_stress_pa" in d:
        allow = m.number("allowable_stress_pa", lo=1e6, hi=1e10, unit_hints=_PA_HINTS)
    elif ys is not None and fos is not None:  # the file's own allowable wins over these
        allow = ys / fos
    elif m.has("allowable_stress_pa"):
        allow = m.number("allowable_stress_pa", lo=1e6, hi=1e10, unit_hints=_PA_HINTS)
    else:
        t.fail("allowable_stress_pa", "give 'allowable_stress_pa', or 'yield_strength_pa' and 'factor_of_safety'")
    shear = m.number("allowable_shear_pa", None, lo=1e6, hi=1e10, unit_hints=_PA_HINTS)
    if shear is None and ratio is not None:
        shear = ratio * allow  # seed eq. 10: tau_alw = 0.55 sigma_yield / FoS
    if g >= e:
        t.fail("shear_modulus_pa", f"shear modulus ({g:g} Pa) should be below Young's modulus ({e:g} Pa)")
    return Material(
        name=name,
        youngs_modulus_pa=e,
        shear_modulus_pa=g,
        density_kg_m3=m.number("density_kg_m3", lo=100.0, hi=25000.0),
        allowable_stress_pa=allow,
        # von Mises: tau_allow = sigma_allow / sqrt(3) when not given
        allowable_shear_pa=shear if shear is not None else allow / math.sqrt(3.0),
        yield_strength_pa=ys,
        factor_of_safety=fos,
    )


def _aero_reference(d, src) -> AeroReference:
    t = _Table(d, "aero_reference", ("area_m2", "span_m", "chord_m", "moment_point_m"), src)
    area = t.number("area_m2", lo=0.05, hi=5000.0, unit_hints=((1e-6, "mm^2"),))
    span = t.number("span_m", lo=0.3, hi=150.0, unit_hints=_LEN_HINTS)
    return AeroReference(
        area_m2=area,
        span_m=span,
        chord_m=t.number("chord_m", area / span, lo=0.02, hi=50.0, unit_hints=_LEN_HINTS),
        moment_point_m=t.numbers("moment_point_m", 3, (0.0, 0.0, 0.0), lo=-300.0, hi=300.0),
    )


def _joint(d, path, src, surfaces) -> Joint:
    t = _Table(d, path, ("surfaces", "etas", "kind"), src)
    names = t._get("surfaces", _MISSING)
    if not (isinstance(names, list) and len(names) == 2 and all(isinstance(n, str) for n in names)):
        t.fail("surfaces", f"must be two surface names, got {names!r}")
    for n in names:
        if n not in surfaces:
            t.fail("surfaces", f"no surface called {n!r}; surfaces: {list(surfaces)}")
    if names[0] == names[1]:
        t.fail("surfaces", "a joint connects two different surfaces")
    etas = t.numbers("etas", 2, (1.0, 1.0), lo=0.0, hi=1.0)
    return Joint(tuple(names), etas, t.string("kind", "rigid", choices=("rigid", "ball")))


def _critical(d, src) -> CriticalCaseOptions:
    t = _Table(d or {}, "critical_cases", ("include", "gust_model", "gust_altitudes_m", "roll_reaction"), src)
    inc = t._get("include", None)
    if inc is not None:
        if not isinstance(inc, list) or not all(isinstance(x, str) for x in inc):
            t.fail("include", f"must be a list of case names, got {inc!r}")
        if not inc:
            t.fail("include", "an empty list asks for no critical case; name at least one of "
                   f"{list(CRITICAL_CASE_NAMES)}, or leave the key out for the default set")
        for x in inc:
            if x not in CRITICAL_CASE_NAMES:
                near = difflib.get_close_matches(x, CRITICAL_CASE_NAMES, n=1, cutoff=0.5)
                t.fail("include", f"unknown critical case {x!r}" + (f"; did you mean '{near[0]}'?" if near else f"; known: {list(CRITICAL_CASE_NAMES)}"))
        inc = tuple(inc)
    alts = t.numbers("gust_altitudes_m", None, None, lo=0.0, hi=18288.0, unit_hints=_ALT_HINTS)
    return CriticalCaseOptions(
        include=inc,
        gust_model=t.string("gust_model", "pratt", choices=("pratt", "sharp_edge")),
        gust_altitudes_m=alts,
        roll_reaction=t.string("roll_reaction", "rational", choices=ROLL_REACTIONS),
    )


def _fuselage(d, src) -> Fuselage | None:
    if d is None:
        return None
    t = _Table(d, "fuselage", ("width_m", "roll_inertia_kg_m2"), src)
    return Fuselage(
        width_m=t.number("width_m", None, lo=0.3, hi=12.0, strict_lo=True, unit_hints=((1e-3, "mm"), (0.3048, "ft"))),
        roll_inertia_kg_m2=t.number("roll_inertia_kg_m2", None, lo=0.0, hi=1e9),
    )


_CASE_KEYS = (
    "name", "mass_kg", "mass", "wing_fuel_mass_kg", "eas_m_s", "mach", "altitude_m",
    "load_factor", "symmetric", "sideslip_deg", "control_deflections_deg",
)  # fmt: skip


def _user_case(d, path, src, masses: Masses, controls: dict[str, Control], fuel: Fuel | None = None) -> UserLoadCase:
    t = _Table(d, path, _CASE_KEYS, src)
    if t.has("mass") == t.has("mass_kg"):
        t.fail("mass_kg", "give exactly one of 'mass_kg' and 'mass' ('mtow', 'mzfw' or 'mlw')")
    if t.has("mass"):
        mass = getattr(masses, t.string("mass", choices=("mtow", "mzfw", "mlw")) + "_kg")
    else:
        mass = t.number("mass_kg", lo=10.0, hi=1.5e6, unit_hints=_MASS_HINTS)
    if t.has("eas_m_s") == t.has("mach"):
        t.fail("eas_m_s", "give exactly one of 'eas_m_s' and 'mach'")
    defl = t.table("control_deflections_deg", {})
    cd = _Table(defl, f"{path}.control_deflections_deg", tuple(controls), src)
    deflections = {}
    for k in defl:
        v = cd.number(k, lo=-60.0, hi=60.0)
        lim = math.degrees(controls[k].max_deflection_rad)
        if abs(v) > lim + 1e-9:
            cd.fail(k, f"|{v:g}| deg exceeds the control's max_deflection_deg ({lim:g})")
        deflections[k] = math.radians(v)
    mtow = masses.mtow_kg
    if not 0.1 * mtow <= mass <= 2.0 * mtow:  # the bounds of `jaxwing analyse --weight-kg`
        t.fail("mass_kg", f"{mass:g} kg is not within 10 % .. 200 % of the MTOW ({mtow:g} kg)")
    wing_fuel = t.number("wing_fuel_mass_kg", 0.0, lo=0.0, hi=5e5, unit_hints=_MASS_HINTS)
    cap = fuel.mass_kg if fuel is not None else 0.0
    if wing_fuel > cap:
        t.fail("wing_fuel_mass_kg", f"{wing_fuel:g} kg exceeds the wing fuel capacity ({cap:g} kg, "
               + ("fuel.mass_kg)" if fuel is not None else "no [fuel] table)"))
    if wing_fuel >= mass:
        t.fail("wing_fuel_mass_kg", f"{wing_fuel:g} kg is not below the case's mass ({mass:g} kg)")
    return UserLoadCase(
        name=t.string("name"),
        mass_kg=mass,
        wing_fuel_mass_kg=wing_fuel,
        eas_m_s=t.number("eas_m_s", None, lo=1.0, hi=450.0),
        mach=t.number("mach", None, lo=0.0, hi=0.99, strict_lo=True),
        altitude_m=t.number("altitude_m", lo=-500.0, hi=20000.0, unit_hints=_ALT_HINTS),
        load_factor=t.number("load_factor", lo=-5.0, hi=10.0),
        symmetric=t.boolean("symmetric", True),
        sideslip_rad=math.radians(t.number("sideslip_deg", 0.0, lo=-30.0, hi=30.0)),
        control_deflections_rad=deflections,
    )


def _reference(d, src) -> dict[str, Any]:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise JaxwingInputError(f"{src}: reference: must be a table")
    for k, v in d.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise JaxwingInputError(f"{src}: reference.{k}: must be a number or a string, got {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            # TOML's nan/inf: no published value is one; JSON cannot hold it either
            raise JaxwingInputError(f"{src}: reference.{k}: must be finite, got {v}; leave the key out where "
                                    "no reference value is known")
    return {k: (float(v) if isinstance(v, (int, float)) else v) for k, v in d.items()}


# ---------------------------------------------------------------------------------------
# Plausibility of the definition as a whole
# ---------------------------------------------------------------------------------------


class PlausibilityWarning(UserWarning):
    """An input the reader lets through but doubts (the message names the key path and
    the reason); `jaxwing` prints it as one `jaxwing: warning: ...` line."""


#: Wing loading bounds, MTOW / reference area, kg/m^2. Typical take-off wing loadings
#: (Raymer, Aircraft Design: A Conceptual Approach, Table 5.5) run from 29 kg/m^2
#: (sailplanes) to ~590 kg/m^2 (jet transports); the extremes of flying aircraft are
#: about 3.5 kg/m^2 (the MIT Daedalus human-powered aircraft: 104 kg on 30 m^2) and
#: ~800 kg/m^2 (B747-8: 448 t on 554 m^2). The bounds are wide on purpose: they flag
#: only absurd inputs (masses in tonnes or a scaled MTOW on a full-size wing, an area
#: in mm^2 or cm^2), never an unusual aircraft.
WING_LOADING_BOUNDS_KG_M2 = (1.0, 1500.0)
#: The reference area over the projected area of the sized wing may lie within this
#: factor either way. Reference-area conventions (gross or trapezoidal, with or without
#: the fuselage carry-through; a box wing referenced to one of its wings) differ from
#: the projected area by tens of percent, up to a factor 2; beyond that the file has a
#: unit slip (ft^2 is 10.8 m^2) or a half-wing area on another aircraft's planform.
REFERENCE_AREA_FACTOR = 2.0
#: The reference span over the tip-to-tip y extent of the sized wing's quarter-chord
#: line may lie within this factor either way: span conventions (with or without
#: fences and winglets, along the dihedral or projected) differ by ~10 %; a semi-span
#: given as the span, or a span in feet, is a factor 2 or 3.3 off.
REFERENCE_SPAN_FACTOR = 1.5
#: float64 N x N matrices held at once by one coupled solve on an N-panel lattice:
#: the induced-velocity influence (3 N^2), its near-field twin (3 N^2, `vlm.py`:
#: "memory 2 * 3 N^2 float64"), the system matrix and its LU factors (2 N^2). A lower
#: bound of the real need (the forward-mode tangents and the native kernels' derivative
#: coefficients come on top), so a mesh refused by it cannot run on this machine.
VLM_DENSE_MATRICES = 8


def _machine_memory_bytes() -> int | None:
    """Physical memory of this machine, bytes (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def full_span_panels(surfaces, n_span: int | None = None, n_chord: int | None = None) -> int:
    """Panels N of the full-span lattice of `surfaces` (both sides of a symmetric one),
    with the file's mesh or the mesh override of `jaxwing.design.build.with_mesh`
    (`n_span` spanwise panels per surface side, `n_chord` chordwise)."""
    total = 0
    for s in surfaces:
        ns = sum(p.n_span for p in s.partitions) if n_span is None else max(int(n_span), len(s.partitions))
        total += (2 if s.symmetric else 1) * (s.n_chord if n_chord is None else int(n_chord)) * ns
    return total


def vlm_memory_bytes(n_panels: int) -> int:
    """Estimated memory of the dense VLM matrices of one coupled solve on `n_panels`
    panels, bytes: `VLM_DENSE_MATRICES` N^2 float64 (a lower bound, see there)."""
    return VLM_DENSE_MATRICES * 8 * int(n_panels) ** 2


def check_mesh_memory(aircraft_or_surfaces, n_span: int | None = None, n_chord: int | None = None, *,
                      where: str = "mesh", memory_bytes: int | None = None) -> int:
    """Refuse (`JaxwingInputError`, naming `where`, the panels and the estimate) a mesh
    whose dense VLM matrices (`vlm_memory_bytes` of the full-span lattice) exceed the
    physical memory of this machine (or `memory_bytes`): such a solve swaps and never
    ends. Returns the estimate, bytes. Checked by the file reader on the file's own mesh
    and by `jaxwing design/analyse` on the mesh they build (`--n-span`)."""
    surfaces = getattr(aircraft_or_surfaces, "surfaces", aircraft_or_surfaces)
    n = full_span_panels(surfaces, n_span, n_chord)
    need = vlm_memory_bytes(n)
    have = _machine_memory_bytes() if memory_bytes is None else memory_bytes
    if have is not None and need > have:
        raise JaxwingInputError(
            f"{where}: {n} panels on the full-span lattice need at least {need / 2**30:.1f} GiB for the VLM's "
            f"dense matrices ({VLM_DENSE_MATRICES} x N^2 float64), more than this machine's "
            f"{have / 2**30:.1f} GiB of memory; use fewer spanwise or chordwise panels")
    return need


def _items_kg(items) -> float:
    """Mass of engines or gear, kg, both sides of the mirrored ones."""
    return sum(i.mass_kg * (2 if i.symmetric else 1) for i in items)


def _sized_wing(surfaces) -> Surface:
    """The surface the design sizes (`jaxwing.design.build`): the first symmetric one."""
    return next((s for s in surfaces if s.symmetric), surfaces[0])


def _plausibility(ac: Aircraft, src: str) -> None:
    """Checks across tables that each table's own bounds cannot make, every one named
    by key path and reason (`JaxwingInputError`; `PlausibilityWarning` where noted):

    * masses: each of engines, landing gear, wing fuel capacity and fixed secondary
      structure, both sides, below MTOW; engines + gear + secondary structure (parts of
      the empty aircraft) below OEW (MZFW without OEW); those and the wing fuel
      together below MTOW. Consistency bounds, not statistics: any aircraft meets them.
    * wing loading MTOW / S_ref within `WING_LOADING_BOUNDS_KG_M2`;
    * reference area and span against the sized wing's planform within
      `REFERENCE_AREA_FACTOR` and `REFERENCE_SPAN_FACTOR`;
    * control surfaces behind the wingbox: the hinge line at or aft of the rear spar
      over the control's span (else the deflected part overlaps the box, and its
      effectiveness counts chord the box occupies). An error for a control that design
      or load cases deflect (antisymmetric ones: the roll cases; those named in
      [[load_cases]]), a `PlausibilityWarning` for the others;
    * the file's mesh against memory (`check_mesh_memory`).
    """
    import warnings

    m = ac.masses
    mtow = m.mtow_kg

    def fail(path, reason):
        raise JaxwingInputError(f"{src}: {path}: {reason}")

    def below_mtow(path, what, kg):
        if kg >= mtow:
            fail(path, f"{what} {kg:g} kg is not below MTOW (masses.mtow_kg = {mtow:g} kg): a part cannot "
                       "outweigh the aircraft (a unit slip?)")

    for kind, items in (("engines", ac.engines), ("landing_gear", ac.landing_gear)):
        for i, it in enumerate(items):
            n = 2 if it.symmetric else 1
            below_mtow(f"{kind}[{i}].mass_kg", f"{it.name!r}, {n} x {it.mass_kg:g} kg =", n * it.mass_kg)
        if len(items) > 1:
            below_mtow(kind, f"all {kind.replace('_', ' ')} together,", _items_kg(items))
    if ac.fuel is not None:
        below_mtow("fuel.mass_kg", "the wing fuel capacity", ac.fuel.mass_kg)
    sec = m.secondary_structure_mass_kg or 0.0
    if m.secondary_structure_mass_kg is not None:
        below_mtow("masses.secondary_structure_mass_kg", "the secondary wing structure", sec)
    eng, gear = _items_kg(ac.engines), _items_kg(ac.landing_gear)
    dry = eng + gear + sec
    empty, empty_key = (m.oew_kg, "OEW (masses.oew_kg") if m.oew_kg is not None else (m.mzfw_kg, "MZFW (masses.mzfw_kg")
    parts = f"engines {eng:g} + landing gear {gear:g} + secondary structure {sec:g} = {dry:g} kg"
    if dry >= empty:
        fail("engines, landing_gear, masses.secondary_structure_mass_kg",
             f"{parts} is not below {empty_key} = {empty:g} kg), of which they are a part")
    if ac.fuel is not None and dry + ac.fuel.mass_kg >= mtow:
        fail("fuel.mass_kg", f"{parts} and the wing fuel capacity {ac.fuel.mass_kg:g} kg together are not below "
                             f"MTOW (masses.mtow_kg = {mtow:g} kg)")

    ref = ac.aero_reference
    lo, hi = WING_LOADING_BOUNDS_KG_M2
    w = mtow / ref.area_m2
    if not lo <= w <= hi:
        fail("masses.mtow_kg", f"MTOW {mtow:g} kg on the reference area {ref.area_m2:g} m^2 (aero_reference.area_m2) "
                               f"is a wing loading of {w:.3g} kg/m^2, outside [{lo:g}, {hi:g}] kg/m^2, the range of "
                               "flying aircraft (sailplanes ~30, jet transports ~600): masses and geometry do not "
                               "belong to one aircraft")
    wing = _sized_wing(ac.surfaces)
    area = wing.projected_area_m2
    f = REFERENCE_AREA_FACTOR
    if area > 0 and not area / f <= ref.area_m2 <= area * f:
        fail("aero_reference.area_m2", f"{ref.area_m2:g} m^2 is not within a factor {f:g} of the projected area of "
                                       f"surface {wing.name!r}, {area:.4g} m^2 (a unit slip, or another planform?)")
    y0, y1 = wing.y_range_m
    span = 2.0 * max(abs(y0), abs(y1)) if wing.symmetric else y1 - y0
    f = REFERENCE_SPAN_FACTOR
    if span > 0 and not span / f <= ref.span_m <= span * f:
        fail("aero_reference.span_m", f"{ref.span_m:g} m is not within a factor {f:g} of the tip-to-tip span of "
                                      f"surface {wing.name!r}, {span:.4g} m (a semi-span, or a unit slip?)")

    deflected = {n for c in ac.load_cases for n in c.control_deflections_rad}
    for si, s in enumerate(ac.surfaces):
        for ci, c in enumerate(s.controls):
            rs = _rear_spar_max(s, c.eta_start, c.eta_end)
            if c.hinge < rs - 1e-9:
                why = ("the roll cases deflect it" if c.antisymmetric else
                       "a [[load_cases]] entry deflects it" if c.name in deflected else None)
                msg = (f"{src}: surfaces[{si}].controls[{ci}].hinge: control {c.name!r} is hinged at {c.hinge:g} "
                       f"of the chord, ahead of the rear spar (up to {rs:g} of the chord over eta "
                       f"{c.eta_start:g}..{c.eta_end:g}): a control surface lies behind the wingbox")
                if why is not None:
                    raise JaxwingInputError(f"{msg}, and {why}")
                warnings.warn(f"{msg}; its deflection would be modelled on chord that the box occupies",
                              PlausibilityWarning, stacklevel=3)
    check_mesh_memory(ac.surfaces, where=f"{src}: surfaces (n_span x n_chord)")


def _rear_spar_max(s: Surface, eta0: float, eta1: float) -> float:
    """Largest rear-spar chord fraction of surface `s` between span fractions eta0 and
    eta1 (linear within each partition, so the largest at an end or a partition joint)."""
    best, s0 = -math.inf, 0.0
    for p in s.partitions:
        a, b = s0 / s.span_m, (s0 + p.span_m) / s.span_m
        lo, hi = max(a, eta0), min(b, eta1)
        if lo <= hi:
            for e in (lo, hi):
                f = (e - a) / (b - a)
                best = max(best, p.rear_spar[0] + f * (p.rear_spar[1] - p.rear_spar[0]))
        s0 += p.span_m
    return best


_TOP_KEYS = (
    "aircraft", "aero_reference", "masses", "speeds", "material", "surfaces", "engines",
    "landing_gear", "fuel", "joints", "critical_cases", "load_cases", "reference", "fuselage",
)  # fmt: skip


def parse_aircraft(data: dict, source: str = "<definition>") -> Aircraft:
    """Validate a parsed TOML document (a dict) into an `Aircraft`."""
    top = _Table(data, "", _TOP_KEYS, source)
    head = _Table(top.table("aircraft"), "aircraft", ("name", "description"), source)
    surf_list = top.tables("surfaces")
    if not surf_list:
        top.fail("surfaces", "at least one [[surfaces]] table is needed")
    surfaces = tuple(_surface(s, f"surfaces[{i}]", source) for i, s in enumerate(surf_list))
    by_name: dict[str, Surface] = {}
    for i, s in enumerate(surfaces):
        if s.name in by_name:
            raise JaxwingInputError(f"{source}: surfaces[{i}].name: duplicate surface name {s.name!r}")
        by_name[s.name] = s
    controls = {}
    for s in surfaces:
        for c in s.controls:
            if c.name in controls:
                raise JaxwingInputError(f"{source}: surfaces ({s.name}).controls: control name {c.name!r} used twice")
            controls[c.name] = c
    masses = _masses(top.table("masses"), source)
    engines = tuple(
        _point_mass(e, f"engines[{i}]", source, by_name, engine=True) for i, e in enumerate(top.tables("engines"))
    )
    gear = tuple(
        _point_mass(g, f"landing_gear[{i}]", source, by_name, engine=False)
        for i, g in enumerate(top.tables("landing_gear"))
    )
    fuel_d = top.table("fuel", None)
    fuel = None if fuel_d is None else _fuel(fuel_d, source, by_name)
    ac = Aircraft(
        name=head.string("name"),
        description=head.string("description", ""),
        source=source,
        aero_reference=_aero_reference(top.table("aero_reference"), source),
        masses=masses,
        speeds=_speeds(top.table("speeds"), source),
        material=_material(top.table("material"), source),
        surfaces=surfaces,
        engines=engines,
        landing_gear=gear,
        fuel=fuel,
        joints=tuple(_joint(j, f"joints[{i}]", source, by_name) for i, j in enumerate(top.tables("joints"))),
        critical_cases=_critical(top.table("critical_cases", None), source),
        load_cases=tuple(
            _user_case(c, f"load_cases[{i}]", source, masses, controls, fuel) for i, c in enumerate(top.tables("load_cases"))
        ),
        reference=_reference(top.table("reference", None), source),
        fuselage=_fuselage(top.table("fuselage", None), source),
    )
    _plausibility(ac, source)
    return ac


def loads_aircraft(text: str, source: str = "<string>") -> Aircraft:
    """Parse and validate an aircraft definition from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise JaxwingInputError(f"{source}: not valid TOML: {e}") from None
    return parse_aircraft(data, source)


def builtin_aircraft() -> list[str]:
    """Names of the built-in definition files (without '.toml')."""
    folder = resources.files("jaxwing.data") / "aircraft"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_aircraft(name_or_path: str | Path) -> Aircraft:
    """Load a definition: a built-in name (e.g. "a320_200") or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and not p.exists():
        names = builtin_aircraft()
        if str(name_or_path) not in names:
            near = difflib.get_close_matches(str(name_or_path), names, n=1, cutoff=0.5)
            raise JaxwingInputError(
                f"aircraft: no built-in aircraft {str(name_or_path)!r}"
                + (f"; did you mean '{near[0]}'?" if near else f"; built-in: {names}")
            )
        text = (resources.files("jaxwing.data") / "aircraft" / f"{name_or_path}.toml").read_text(encoding="utf-8")
        return loads_aircraft(text, f"{name_or_path}.toml")
    if not p.exists():
        raise JaxwingInputError(f"aircraft: file {str(p)!r} does not exist")
    return loads_aircraft(_read_definition(p), str(p))


def _read_definition(p: Path) -> str:
    """The text of definition file `p` (UTF-8, as TOML requires); a path that cannot be
    read as one raises `JaxwingInputError` naming it and the reason."""
    if p.is_dir():
        raise JaxwingInputError(f"aircraft: {str(p)!r} is a directory, not a definition (.toml) file")
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        line = e.object[: e.start].count(b"\n") + 1
        raise JaxwingInputError(
            f"aircraft: {str(p)!r} is not UTF-8 text (TOML files must be): byte 0x{e.object[e.start]:02x} at "
            f"offset {e.start} (line {line}); save the file as UTF-8") from None
    except OSError as e:
        raise JaxwingInputError(f"aircraft: {str(p)!r} cannot be read: {e.strerror or e}") from None
