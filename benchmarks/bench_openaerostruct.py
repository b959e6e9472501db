"""jaxwing side by side with OpenAeroStruct (OAS) on the same wing.

Needs the optional extra `openaerostruct` (`pip install openaerostruct`); without it
the script prints that it is skipped and exits 0 (and `run()` raises
ModuleNotFoundError, which `run_all.py` reports as a skip).

The wing (OAS's own aerostructural tube problem, on its `rect` mesh):
    rectangular, span 30 m, chord 3 m (AR 10), num_y = 61, num_x = 3: 2 x 30 VLM panels
    and 30 tube elements per half wing (symmetry), uniform spacing; a circular tube
    spar at 35 % chord (`fem_origin`), radius t/c * mean chord / 2 with t/c = 0.15,
    wall thickness a B-spline of thickness_cp = (0.02, 0.03, 0.04) m (tip to root);
    aluminium E = 70 GPa, G = 30 GPa, 3000 kg/m^3, yield 500 MPa / 2.5 (OAS's numbers);
    V = 248.136 m/s, rho = 0.38 kg/m^3, alpha = 5 deg (Mach 0.84 enters only the range
    equation: OAS's VLM is incompressible by default, so jaxwing runs at Mach 0).
    Objective and constraints as in OAS's example: fuel burn (Breguet range, W0 =
    120 t, R = 11 165 km, CT = 17e-6 g /s, a = 295.4 m/s), KS-aggregated von Mises
    failure, thickness_intersects (t - r), L_equals_W.
jaxwing reads OAS's own jig mesh, node line, radii and element thicknesses, so both
codes see the same mesh points and the same sections. It solves the coupled system by
the staggered (Gauss-Seidel) loop as OAS does, with the linear beam (OAS's beam is
linear) and the VLM re-assembled on the deformed mesh (as OAS); `--solvers` adds the
coupled Newton and the frozen-influence VLM. All total derivatives come from the
implicit function theorem at the solution (`jax.jacrev` through `solve_aeroelastic`:
the coupled Jacobian formed and factorised once, one transposed solve per output).

Printed side by side: CL, CDi, tip deflection, structural mass, fuel burn, failure;
the rigid VLM CL and CDi on the identical mesh; the median time of one aerostructural
analysis and of the total derivatives of objective and constraints (OAS:
`run_model` and `compute_totals`, after a warm-up; jaxwing: the jitted solve and the
jitted value + Jacobian, compile time printed separately).

Modelling differences that explain differing numbers:
    * VLM: both use vortex rings with the bound vortex on the panel quarter chord and a
      freestream-aligned wake. OAS computes induced drag from the near-field panel
      forces; jaxwing's CD_induced is its own (wind-axis) drag of the Kutta-Joukowski
      forces. Rigid CL agree to < 1 % (tested in tests/test_openaerostruct.py).
    * Load transfer: OAS moves panel forces to the FEM nodes with rigid arms; jaxwing
      transfers strip forces and moments by the transpose of the mesh motion (virtual
      work), and carries the mesh with interpolated rotations. For a linear beam both
      are consistent; they differ in how the chordwise moment arm enters (second order).
    * Beam: both linear 6-DOF Euler-Bernoulli frames with the same A, I, J. OAS's
      element stiffness and jaxwing's come from the same beam theory.
    * Stress: the same tube formula (axial + bending strain from end rotations and
      torsion, von Mises, KS with rho = 100) written in jaxwing for this comparison.
    * Twist design variables: OAS rotates mesh sections about the quarter chord with a
      B-spline of 5 control points; jaxwing differentiates w.r.t. the twist of every
      mesh station (31) and every element thickness (30): more inputs, same cost in
      reverse mode.
    * OAS iterates the coupling with Aitken-accelerated Gauss-Seidel (atol 1e-7) and
      computes total derivatives with a direct linear solve of the assembled coupled
      Jacobian; jaxwing converges its loop to a scaled residual of 1e-9 (or the
      residual's round-off floor, which grows with the mesh), and forms its
      exact coupled Jacobian for the implicit derivatives through the VLM influence
      frozen at the solution with its circulation (`equilibrium._linearised`; 15 ms
      here, against 301 ms by forward-mode AD through the assembly).

Usage: python benchmarks/bench_openaerostruct.py [--reps R] [--num-y 61] [--solvers staggered newton-frozen ...]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import Timing, print_table, time_call  # noqa: E402

import jaxwing  # noqa: E402,F401  (float64)
from jaxwing import design_jit  # noqa: E402
from jaxwing.aerodynamics.interface import Reference, SurfaceMesh, flight_state  # noqa: E402
from jaxwing.aerodynamics.vlm import VortexLattice  # noqa: E402
from jaxwing.coupling.equilibrium import AeroelasticModel, CoupledNewton, Staggered, solve_aeroelastic  # noqa: E402
from jaxwing.coupling.transfer import MeshBeamMap  # noqa: E402
from jaxwing.structures.loads import Loads  # noqa: E402
from jaxwing.structures.model import beam_model, structural_mass  # noqa: E402
from jaxwing.structures.stiffness import SectionStiffness  # noqa: E402

G0 = 9.80665
WING = dict(span=30.0, root_chord=3.0, num_x=3, t_over_c=0.15, thickness_cp=(0.02, 0.03, 0.04),
            E=70.0e9, G=30.0e9, yield_=500.0e6 / 2.5, mrho=3.0e3, fem_origin=0.35)
FLIGHT = dict(v=248.136, rho=0.38, alpha_deg=5.0, mach=0.84, CT=G0 * 17.0e-6, R=11.165e6, W0=0.4 * 3e5,
              a=295.4, re=1.0e6)
KS_RHO = 100.0
#: jaxwing solvers to compare with (linear beam as OAS). "staggered": Gauss-Seidel like
#: OAS's (aerodynamics, then the structure), VLM re-assembled on the deformed mesh as in
#: OAS; "newton": the default coupled Newton (its Jacobian has the aerodynamic stiffness
#: by forward-mode AD over every structural DOF); "*-frozen": influence frozen on the jig.
SOLVERS = {
    "staggered": Staggered(nonlinear=False, frozen_influence=False),
    "staggered-frozen": Staggered(nonlinear=False, frozen_influence=True),
    "newton": CoupledNewton(nonlinear=False, frozen_influence=False),
    "newton-frozen": CoupledNewton(nonlinear=False, frozen_influence=True),
}


# ----------------------------------------------------------------------------------
# OpenAeroStruct side


def oas_surface(num_y: int) -> dict:
    from openaerostruct.meshing.mesh_generator import generate_mesh

    mesh = generate_mesh({"num_y": num_y, "num_x": WING["num_x"], "wing_type": "rect", "symmetry": True,
                          "span": WING["span"], "root_chord": WING["root_chord"]})
    return {
        "name": "wing", "symmetry": True, "S_ref_type": "projected", "fem_model_type": "tube",
        "mesh": mesh, "twist_cp": np.zeros(5), "thickness_cp": np.array(WING["thickness_cp"]),
        "CL0": 0.0, "CD0": 0.0, "k_lam": 0.05, "t_over_c_cp": np.array([WING["t_over_c"]]), "c_max_t": 0.303,
        "with_viscous": False, "with_wave": False,
        "E": WING["E"], "G": WING["G"], "yield": WING["yield_"], "mrho": WING["mrho"],
        "fem_origin": WING["fem_origin"], "wing_weight_ratio": 1.0, "struct_weight_relief": False,
        "distributed_fuel_weight": False, "exact_failure_constraint": False,
    }


def _flight_vars(om):
    ivc = om.IndepVarComp()
    ivc.add_output("v", val=FLIGHT["v"], units="m/s")
    ivc.add_output("alpha", val=FLIGHT["alpha_deg"], units="deg")
    ivc.add_output("Mach_number", val=FLIGHT["mach"])
    ivc.add_output("re", val=FLIGHT["re"], units="1/m")
    ivc.add_output("rho", val=FLIGHT["rho"], units="kg/m**3")
    ivc.add_output("CT", val=FLIGHT["CT"], units="1/s")
    ivc.add_output("R", val=FLIGHT["R"], units="m")
    ivc.add_output("W0", val=FLIGHT["W0"], units="kg")
    ivc.add_output("speed_of_sound", val=FLIGHT["a"], units="m/s")
    ivc.add_output("load_factor", val=1.0)
    ivc.add_output("empty_cg", val=np.zeros(3), units="m")
    return ivc


def oas_aerostruct(num_y: int):
    """The OAS aerostructural tube problem, set up, with design variables, objective
    and constraints as in OAS's example (so `compute_totals` computes what its
    optimiser would ask for)."""
    import openmdao.api as om
    from openaerostruct.integration.aerostruct_groups import AerostructGeometry, AerostructPoint

    surface = oas_surface(num_y)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("prob_vars", _flight_vars(om), promotes=["*"])
    prob.model.add_subsystem("wing", AerostructGeometry(surface=surface))
    point = AerostructPoint(surfaces=[surface])
    prob.model.add_subsystem("AS_point_0", point, promotes_inputs=[
        "v", "alpha", "Mach_number", "re", "rho", "CT", "R", "W0", "speed_of_sound", "empty_cg", "load_factor"])
    p, perf = "AS_point_0", "AS_point_0.wing_perf"
    for a, b in (("wing.local_stiff_transformed", f"{p}.coupled.wing.local_stiff_transformed"),
                 ("wing.nodes", f"{p}.coupled.wing.nodes"), ("wing.mesh", f"{p}.coupled.wing.mesh"),
                 ("wing.radius", f"{perf}.radius"), ("wing.thickness", f"{perf}.thickness"),
                 ("wing.nodes", f"{perf}.nodes"), ("wing.cg_location", f"{p}.total_perf.wing_cg_location"),
                 ("wing.structural_mass", f"{p}.total_perf.wing_structural_mass"),
                 ("wing.t_over_c", f"{perf}.t_over_c")):
        prob.model.connect(a, b)
    prob.model.add_design_var("wing.twist_cp", lower=-10.0, upper=15.0)
    prob.model.add_design_var("wing.thickness_cp", lower=0.01, upper=0.5, scaler=1e2)
    prob.model.add_design_var("alpha", lower=-10.0, upper=10.0)
    prob.model.add_objective(f"{p}.fuelburn", scaler=1e-5)
    prob.model.add_constraint(f"{perf}.failure", upper=0.0)
    prob.model.add_constraint(f"{perf}.thickness_intersects", upper=0.0)
    prob.model.add_constraint(f"{p}.L_equals_W", equals=0.0)
    prob.setup(check=False)
    prob.model.AS_point_0.coupled.nonlinear_solver.options["iprint"] = -1
    return prob


def oas_rigid(num_y: int):
    """OAS aerodynamics only (rigid VLM) on the same mesh: (CL, CDi, its jig mesh)."""
    import openmdao.api as om
    from openaerostruct.aerodynamics.aero_groups import AeroPoint
    from openaerostruct.geometry.geometry_group import Geometry

    surface = oas_surface(num_y)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("prob_vars", _flight_vars(om), promotes=["*"])
    prob.model.add_subsystem("wing", Geometry(surface=surface))
    prob.model.add_subsystem("aero", AeroPoint(surfaces=[surface]),
                             promotes_inputs=["v", "alpha", "Mach_number", "re", "rho", "cg"])
    prob.model.connect("wing.mesh", "aero.wing.def_mesh")
    prob.model.connect("wing.mesh", "aero.aero_states.wing_def_mesh")
    prob.model.connect("wing.t_over_c", "aero.wing_perf.t_over_c")
    prob.setup(check=False)
    prob.set_val("cg", np.zeros(3), units="m")
    prob.run_model()
    return float(prob["aero.wing_perf.CL"][0]), float(prob["aero.wing_perf.CDi"][0]), np.array(prob["wing.mesh"])


def oas_results(prob) -> dict:
    perf = "AS_point_0.wing_perf"
    return {
        "CL": float(prob[f"{perf}.CL"][0]), "CDi": float(prob[f"{perf}.CDi"][0]),
        "tip deflection m": float(prob["AS_point_0.coupled.wing.disp"][0, 2]),
        "structural mass kg": float(prob["wing.structural_mass"][0]),
        "fuel burn kg": float(prob["AS_point_0.fuelburn"][0]), "failure": float(prob[f"{perf}.failure"][0]),
        "L_equals_W": float(prob["AS_point_0.L_equals_W"][0]),
    }


# ----------------------------------------------------------------------------------
# jaxwing side, on OAS's mesh and sections


def jaxwing_mesh(oas_mesh) -> SurfaceMesh:
    """OAS's left half mesh (tip at y = -b/2 first) as a jaxwing right half wing
    (root first, y toward the right tip), symmetric."""
    V = np.array(oas_mesh, float)[:, ::-1].copy()
    V[..., 1] *= -1.0
    nc, ns = V.shape[0] - 1, V.shape[1] - 1
    return SurfaceMesh(jnp.asarray(V), jnp.zeros((nc, ns)), -jnp.ones((nc, ns), int), jnp.zeros((nc, ns)),
                       symmetric=True)


def tube_section(radius, thickness):
    """(EA, GJ, EI, mass per length) of thin... exactly: hollow circular tubes, SI."""
    ro4, ri = radius**4, radius - thickness
    A = jnp.pi * (radius**2 - ri**2)
    Iy = jnp.pi / 4 * (ro4 - ri**4)
    return SectionStiffness.euler_bernoulli(WING["E"] * A, WING["G"] * 2 * Iy, WING["E"] * Iy, WING["E"] * Iy,
                                            WING["mrho"] * A)


def twisted(mesh: SurfaceMesh, twist) -> SurfaceMesh:
    """Each vertex station rotated nose up by twist[j] (rad) about its quarter chord."""
    V = mesh.vertices
    c = 0.75 * V[0] + 0.25 * V[-1]
    d = V - c[None]
    ct, st = jnp.cos(twist)[None], jnp.sin(twist)[None]
    x = c[None, :, 0] + ct * d[..., 0] + st * d[..., 2]
    z = c[None, :, 2] - st * d[..., 0] + ct * d[..., 2]
    return SurfaceMesh(jnp.stack([x, V[..., 1], z], -1), mesh.camber_slope, mesh.control_index,
                       mesh.control_gain, symmetric=True)


def tube_wing_inputs(num_y: int):
    """(jig mesh, radius, thickness) of OAS's tube wing at `num_y`, built without OAS
    in OAS's layout (what `oas_aerostruct(num_y)` gives as `wing.mesh`, `wing.radius`
    and `wing.thickness`; tests/test_openaerostruct.py checks that they are equal):
    the `rect` half mesh (num_x, (num_y + 1) / 2, 3), x from the leading edge (0) to
    the chord, y from the left tip (-b/2) to the root (0), uniform spacing, z = 0;
    per element from the tip, the tube radius t/c * chord / 2 and the wall thickness,
    OAS's B-spline of `thickness_cp` (tip to root) at the element centres, which for
    these collinear control points is their straight line."""
    if num_y < 3 or num_y % 2 == 0:
        raise ValueError(f"num_y: OAS's symmetric mesh needs an odd num_y >= 3, got {num_y}")
    ny = (num_y + 1) // 2
    x = np.linspace(0.0, WING["root_chord"], WING["num_x"])
    y = np.linspace(-0.5 * WING["span"], 0.0, ny)
    mesh = np.stack(np.broadcast_arrays(x[:, None], y[None, :], 0.0), -1)
    cp = np.asarray(WING["thickness_cp"], float)
    u = np.linspace(0.0, 1.0, cp.size)
    if np.ptp(np.diff(cp) / np.diff(u)) > 1e-12:
        raise NotImplementedError("thickness_cp: only collinear control points (the B-spline is then their line)")
    centres = (np.arange(ny - 1) + 0.5) / (ny - 1)
    thickness = np.interp(centres, u, cp)
    radius = np.full(ny - 1, 0.5 * WING["t_over_c"] * WING["root_chord"])
    return mesh, radius, thickness


def tube_wing(num_y: int, solver=None):
    """(`JaxwingTube`, theta at OAS's starting point: no twist, OAS's thicknesses root
    to tip, alpha 5 deg) of OAS's tube wing at `num_y`, built without OAS."""
    mesh, radius, thickness = tube_wing_inputs(num_y)
    wing = JaxwingTube(mesh, radius, solver)
    theta = (jnp.zeros(wing.mesh.shape[1] + 1), jnp.asarray(thickness[::-1]), jnp.deg2rad(FLIGHT["alpha_deg"]))
    return wing, theta


class JaxwingTube:
    """The OAS tube wing in jaxwing: `analysis(theta)` and `functionals(theta)` of
    theta = (twist per mesh station (rad), thickness per element (m), alpha (rad))."""

    def __init__(self, oas_mesh, radius_tip_to_root, solver=None):
        self.mesh = jaxwing_mesh(oas_mesh)
        V = np.asarray(self.mesh.vertices)
        nodes = (1 - WING["fem_origin"]) * V[0] + WING["fem_origin"] * V[-1]
        self.nodes = jnp.asarray(nodes)
        n = nodes.shape[0]
        self.radius = jnp.asarray(np.asarray(radius_tip_to_root)[::-1])
        self.map = MeshBeamMap(jnp.arange(n), jnp.arange(n), jnp.zeros(n), self.nodes)
        area = float(np.sum(0.5 * ((V[-1, 1:, 0] - V[0, 1:, 0]) + (V[-1, :-1, 0] - V[0, :-1, 0]))
                            * np.diff(V[0, :, 1]))) * 2
        self.ref = Reference(jnp.asarray(area), jnp.asarray(WING["root_chord"]), jnp.asarray(WING["span"]),
                             jnp.zeros(3))
        self.aero = VortexLattice()
        self.solver = solver or SOLVERS["staggered"]

    def model(self, twist, thickness):
        S = beam_model(self.nodes, tube_section(self.radius, thickness), (0.0, 0.0, 1.0), clamped=(0,))
        return AeroelasticModel(S, (twisted(self.mesh, twist),), (self.map,), self.ref)

    def analysis(self, theta):
        twist, thickness, alpha = theta
        m = self.model(twist, thickness)
        fl = flight_state(FLIGHT["v"], FLIGHT["rho"], alpha=alpha, mach=0.0)
        return m, solve_aeroelastic(m, self.aero, fl, Loads.zeros(m.structure), solver=self.solver)

    def von_mises(self, q):
        """(n_elem, 2) OAS's tube stress from the end displacements and rotations, Pa."""
        e1 = self.nodes[1:] - self.nodes[:-1]
        L = jnp.linalg.norm(e1, axis=1)
        e1 = e1 / L[:, None]
        e2 = jnp.cross(e1, jnp.array([1.0, 0.0, 0.0]))
        e2 = e2 / jnp.linalg.norm(e2, axis=1, keepdims=True)
        e3 = jnp.cross(e1, e2)
        T = jnp.stack([e1, e2, e3], 1)
        loc = lambda v: jnp.einsum("eab,eb->ea", T, v)  # noqa: E731
        du = loc(q[1:, :3]) - loc(q[:-1, :3])
        dr = loc(q[1:, 3:]) - loc(q[:-1, 3:])
        r = self.radius
        bend = WING["E"] * r / L * jnp.sqrt(dr[:, 1] ** 2 + dr[:, 2] ** 2)
        axial = WING["E"] * du[:, 0] / L
        tau = WING["G"] * r * dr[:, 0] / L
        return jnp.stack([jnp.sqrt((axial + bend) ** 2 + 3 * tau**2), jnp.sqrt((bend - axial) ** 2 + 3 * tau**2)], 1)

    def functionals(self, theta):
        """OAS's objective and constraints: [fuel burn kg, failure, L_equals_W] and
        thickness_intersects (n_elem,), m; plus CL, CDi, tip deflection, mass."""
        twist, thickness, alpha = theta
        m, sol = self.analysis(theta)
        S = m.structure
        mass = 2.0 * structural_mass(S)  # both halves
        CL, CD = sol.loads.CL, sol.loads.CD_induced
        f = FLIGHT
        fuel = (f["W0"] + mass) * (jnp.exp(f["R"] * f["CT"] / f["a"] / f["mach"] * CD / CL) - 1.0)
        s = self.von_mises(sol.q) / WING["yield_"] - 1.0
        smax = jax.lax.stop_gradient(jnp.max(s))
        failure = smax + jnp.log(jnp.sum(jnp.exp(KS_RHO * (s - smax)))) / KS_RHO
        q_inf = 0.5 * f["rho"] * f["v"] ** 2
        lw = 1.0 - q_inf * self.ref.area * CL / ((mass + fuel + f["W0"]) * G0)
        return {"fuel burn kg": fuel, "failure": failure, "L_equals_W": lw, "thickness_intersects": thickness - self.radius,
                "CL": CL, "CDi": CD, "tip deflection m": sol.q[-1, 2], "structural mass kg": mass}


def _totals(wing: JaxwingTube):
    """Jitted value + Jacobian of objective and constraints w.r.t. theta."""
    def obj_con(theta):
        out = wing.functionals(theta)
        return jnp.concatenate([jnp.stack([out["fuel burn kg"], out["failure"], out["L_equals_W"]]),
                                out["thickness_intersects"]])

    def value_and_jac(theta):
        return obj_con(theta), jax.jacrev(obj_con)(theta)

    return design_jit(value_and_jac)


def _time_host(name, fn, reps):
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return Timing(name, 0.0, float(np.median(ts)), float(np.min(ts)), float(np.max(ts)), reps, "openaerostruct",
                  "")


def compare(num_y: int = 61, reps: int = 5, solvers=("staggered",)):
    """(rows, side-by-side dict) for the OAS tube wing at num_y; jaxwing timed with
    each of `solvers` (keys of SOLVERS), the side by side from the first."""
    warnings.simplefilter("ignore")
    import openaerostruct  # noqa: F401  (ModuleNotFoundError when the extra is absent)

    size = f"num_y {num_y}, {2 * (num_y - 1) // 2} el+{(WING['num_x'] - 1) * (num_y - 1) // 2} panels/half"
    prob = oas_aerostruct(num_y)
    prob.run_model()
    oas = oas_results(prob)
    radius = np.ravel(prob["wing.radius"])
    thick = np.ravel(prob["wing.thickness"])
    jig = np.array(prob["wing.mesh"])
    t_oas_a = _time_host("OAS aerostructural analysis (run_model)", prob.run_model, reps)
    t_oas_d = _time_host("OAS total derivatives (compute_totals)", prob.compute_totals, reps)

    for t in (t_oas_a, t_oas_d):
        t.size = size
    rows, jw = [t_oas_a, t_oas_d], None
    kw = dict(repeats=reps, group="openaerostruct", size=size)
    for key in solvers:
        wing = JaxwingTube(jig, radius, SOLVERS[key])
        theta = (jnp.zeros(wing.mesh.shape[1] + 1), jnp.asarray(thick[::-1]), jnp.deg2rad(FLIGHT["alpha_deg"]))
        t_jw_a, out = time_call(f"jaxwing analysis ({key})", design_jit(wing.functionals), theta, **kw)
        t_jw_d, _ = time_call(f"jaxwing value + total derivatives ({key})", _totals(wing), theta, **kw)
        jw = out if jw is None else jw
        speed = (t_oas_a.median_s + t_oas_d.median_s) / (t_jw_a.median_s + t_jw_d.median_s)
        t_jw_d.notes["speed-up (analysis + totals) vs OAS"] = round(speed, 2)
        t_jw_a.notes["speed-up vs OAS analysis"] = round(t_oas_a.median_s / t_jw_a.median_s, 2)
        t_jw_d.notes["speed-up vs OAS totals"] = round(t_oas_d.median_s / t_jw_d.median_s, 2)
        rows += [t_jw_a, t_jw_d]

    cl_oas, cdi_oas, rigid_mesh = oas_rigid(num_y)
    rig = VortexLattice()((jaxwing_mesh(rigid_mesh),), flight_state(FLIGHT["v"], FLIGHT["rho"],
                          alpha=np.deg2rad(FLIGHT["alpha_deg"]), mach=0.0), wing.ref)
    side = {k: (oas[k], float(jw[k])) for k in oas if k in jw}
    side["rigid CL"] = (cl_oas, float(rig.CL))
    side["rigid CDi"] = (cdi_oas, float(rig.CD_induced))
    return rows, side


def print_side_by_side(side: dict) -> None:
    print(f"\n{'quantity':<22s} {'OpenAeroStruct':>16s} {'jaxwing':>16s} {'jaxwing/OAS - 1':>16s}")
    for k, (a, b) in side.items():
        rel = f"{b / a - 1:+.2%}" if a != 0 else "-"
        print(f"{k:<22s} {a:16.6g} {b:16.6g} {rel:>16s}")


def run(quick: bool = False) -> list:
    """Rows of the summary (group "openaerostruct"); raises ModuleNotFoundError
    without openaerostruct (run_all prints the skip)."""
    rows, side = compare(61, 3 if quick else 5, ("staggered",) if quick else ("staggered", "newton-frozen"))
    print_side_by_side(side)
    rows[-1].notes.update({f"{k} OAS/jaxwing": f"{a:.4g}/{b:.4g}" for k, (a, b) in side.items()
                           if k in ("CL", "tip deflection m", "rigid CL")})
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-y", type=int, default=61)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--solvers", nargs="+", default=["staggered", "newton-frozen"], choices=sorted(SOLVERS))
    a = p.parse_args(argv)
    try:
        import openaerostruct  # noqa: F401
    except ModuleNotFoundError:
        print("bench_openaerostruct: skipped, openaerostruct is not installed (pip install openaerostruct)")
        return
    rows, side = compare(a.num_y, a.reps, a.solvers)
    print_side_by_side(side)
    print_table(f"jaxwing and OpenAeroStruct, tube wing, num_y {a.num_y}", rows,
                {f"{r.name}: {k}": v for r in rows for k, v in r.notes.items()})


if __name__ == "__main__":
    main()
