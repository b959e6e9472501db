"""jaxwing's VLM against OpenAeroStruct's on identical mesh points (optional extra).

OpenAeroStruct (an independent VLM: vortex rings, freestream-aligned wake, near-field
forces) analyses its own rectangular AR-10 mesh (num_y = 61, num_x = 3: 2 x 30 panels
per half wing) at alpha = 5 deg; jaxwing's `VortexLattice` gets the same points through
`SurfaceMesh`. The issue asks for agreement of the lift coefficients within 1 %.
Skipped when openaerostruct is not installed.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("openaerostruct")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_openaerostruct as boas  # noqa: E402

from jaxwing.aerodynamics.interface import flight_state  # noqa: E402
from jaxwing.aerodynamics.vlm import VortexLattice  # noqa: E402


def test_rigid_lift_coefficient_matches_openaerostruct_on_the_same_mesh():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # OpenMDAO's setup warnings
        cl_oas, cdi_oas, oas_mesh = boas.oas_rigid(61)
    mesh = boas.jaxwing_mesh(oas_mesh)
    wing = boas.JaxwingTube(oas_mesh, np.full(30, 0.225))
    loads = VortexLattice()((mesh,), flight_state(boas.FLIGHT["v"], boas.FLIGHT["rho"],
                                                  alpha=np.deg2rad(boas.FLIGHT["alpha_deg"])), wing.ref)
    # Same points, mirrored and re-ordered root to tip: the reference area must match
    # OAS's projected area of the full wing (30 m x 3 m).
    np.testing.assert_allclose(float(wing.ref.area), 90.0, rtol=1e-12)
    assert abs(float(loads.CL) / cl_oas - 1) < 0.01
    # Induced drag is not part of the 1 % requirement (OAS: near-field panel forces);
    # it is still the same physics, within 5 %.
    assert abs(float(loads.CD_induced) / cdi_oas - 1) < 0.05


@pytest.mark.parametrize("num_y", [61, 121])
def test_tube_wing_built_without_openaerostruct_is_openaerostructs(num_y):
    """`tube_wing_inputs` (what tests/test_tube_wing.py solves without OAS) gives OAS's
    own jig mesh, tube radii and wall thicknesses."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob = boas.oas_aerostruct(num_y)
        prob.run_model()
    mesh, radius, thickness = boas.tube_wing_inputs(num_y)
    np.testing.assert_allclose(mesh, np.array(prob["wing.mesh"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(radius, np.ravel(prob["wing.radius"]), rtol=1e-12)
    np.testing.assert_allclose(thickness, np.ravel(prob["wing.thickness"]), rtol=1e-12)
