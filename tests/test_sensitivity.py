"""Exact sensitivities of the fully-stressed self-design against finite differences of
the re-converged design (the self-design tests' small wing, 6 elements, cases pullup
at v_D and gust_up_vc from the critical-case generator)."""

import jax.numpy as jnp
import numpy as np
import pytest
from test_design import SMALL

from jaxwing.aircraft import loads_aircraft
from jaxwing.design.build import build_design_model
from jaxwing.design.sizing import merged_design
from jaxwing.loads.cases import critical_load_cases
from jaxwing.optimisation.sensitivity import PARAMETER_NAMES, SizingMap

# End-to-end study of the whole self-design: run with `pytest -m slow` (README).
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sizing():
    ac = loads_aircraft(SMALL, "small.toml")
    dm = build_design_model(ac)
    sm = SizingMap(ac, dm, case_names=("pullup", "gust_up_vc"))
    t, it, change, jac = sm.fixed_point(jnp.full((4, dm.n_nodes), 0.01), rtol=1e-9)
    return sm, t, jac


def test_fixed_point_is_the_self_design(sizing):
    # the same fixed point as engineer B's merged design on the same cases
    sm, t, _ = sizing
    cases = critical_load_cases(sm.aircraft, sm.slope, include=sm.case_names)
    md = merged_design(sm.half, cases, sm.aero, rtol=1e-8, refinement_passes=40)
    tb = np.stack([np.asarray(getattr(md.thicknesses, w)) for w in ("upper_skin", "lower_skin", "front_spar", "rear_spar")])
    np.testing.assert_allclose(np.asarray(t), tb, rtol=1e-6)


def test_exact_sensitivities_match_finite_differences_of_the_full_design(sizing):
    sm, t, jac = sizing
    sens = sm.sensitivities(t, jacobians=jac)
    assert sens["contraction"] < 1.0  # the fixed-point iteration is a contraction there
    base = sm.base.as_array()
    for k, name in enumerate(PARAMETER_NAMES):
        p0 = float(base[k])
        h = 1e-3 * p0
        m = []
        for sgn in (1, -1):
            ts = sm.fixed_point(t, sm.perturbed(name, p0 + sgn * h), rtol=1e-9)[0]
            m.append(float(sm.mass(ts, base.at[k].set(p0 + sgn * h))))
        fd = (m[0] - m[1]) / (2 * h)
        exact = float(sens["dmass_dp"][k])
        assert abs(exact - fd) <= 0.01 * abs(fd), (name, exact, fd)
    # signs as the seed's Tables 4 and 5: a stronger material and more secondary mass
    # (inertial relief) lighten the wingbox. (The sign of d/dq depends on the wing: on
    # this small swept wing, sized by the pull-up at v_D, more q means more aeroelastic
    # wash-out and a lighter box; the seed's A320 gets heavier.)
    d = sens["dmass_dp"]
    assert d[0] < 0 and d[1] < 0
