"""OpenAeroStruct's tube wing at a fine mesh, built without OpenAeroStruct (issue 31
item 12): both coupled solvers converge where the peer does.

The wing of benchmarks/bench_openaerostruct.py (OAS's aerostructural tube problem:
rectangular, AR 10, linear tube beam, VLM re-assembled on the deformed mesh) at
num_y = 121: 60 elements and 2 x 60 panels per half wing, the mesh, radii and wall
thicknesses OAS itself builds (`tube_wing_inputs`, checked equal to OAS's in
tests/test_openaerostruct.py). The staggered loop once stopped there at max_steps: its
scaled residual stalls at the round-off of the axial forces, ~1e-8 at this mesh
(growing as the square of the number of elements), above its fixed rtol 1e-9; the
solvers' tolerance now has that floor.

Reference: OpenAeroStruct 2.12 (`run_model` of the same problem at num_y 121, Aitken
Gauss-Seidel to atol 1e-7): tip deflection 1.24812 m. jaxwing's load transfer and
induced-velocity model differ from OAS's in second-order terms (see the benchmark's
docstring): at num_y 61 the two agree to 0.21 %, at 121 to 0.31 %; 1 % is asserted.
"""

import sys
import warnings
from pathlib import Path

import jax.numpy as jnp
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_openaerostruct as boas  # noqa: E402  (imports OpenAeroStruct only when run against it)

from jaxwing.aerodynamics.interface import flight_state  # noqa: E402
from jaxwing.coupling.equilibrium import solve_aeroelastic  # noqa: E402
from jaxwing.structures.loads import Loads  # noqa: E402

OAS_TIP_DEFLECTION_121 = 1.24812


@pytest.fixture(scope="module")
def solutions():
    out = {}
    for key in ("staggered", "newton"):
        wing, (twist, thickness, alpha) = boas.tube_wing(121, boas.SOLVERS[key])
        model = wing.model(twist, thickness)
        flight = flight_state(boas.FLIGHT["v"], boas.FLIGHT["rho"], alpha=alpha, mach=0.0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # nothing to warn about at 5 deg, Mach 0
            out[key] = solve_aeroelastic(model, wing.aero, flight, Loads.zeros(model.structure), solver=wing.solver,
                                         throw=False)
    return out


@pytest.mark.parametrize("key", ["staggered", "newton"])
def test_tube_wing_at_num_y_121_converges_with_either_solver(solutions, key):
    sol = solutions[key]
    assert int(sol.result) == 0, (int(sol.result), int(sol.num_steps), float(sol.residual))
    assert int(sol.num_steps) <= 20  # 7 staggered passes, 2 Newton iterations (linear beam)
    tip = float(sol.q[-1, 2])
    assert abs(tip / OAS_TIP_DEFLECTION_121 - 1.0) < 0.01


def test_tube_wing_solvers_agree_at_num_y_121(solutions):
    """The two solvers solve one residual: their equilibria agree to the tolerance
    (its round-off floor here, a few 1e-8 of the scaled residual)."""
    a, b = solutions["staggered"], solutions["newton"]
    assert float(jnp.max(jnp.abs(a.q - b.q)) / jnp.max(jnp.abs(b.q))) < 1e-6


def test_tube_wing_inputs_refuse_an_even_num_y():
    with pytest.raises(ValueError, match="odd num_y"):
        boas.tube_wing_inputs(60)
