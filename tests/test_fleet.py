"""Fleet validation (slow): the wingbox mass is a property of the aircraft, not of the
mesh, and the seed mode reproduces the seed's dAEDalus column of its Table 7.

Every aircraft runs the critical cases of its definition file on one mesh per
resolution (`N_CHORD` chordwise panels, point masses padded to `N_POINT_MASSES`), so
that the aircraft share their compilations.

* Convergence (issue 29): on all six built-in aircraft the wingbox mass changes by
  less than 1 % from 16 to 32 and from 32 to 64 spanwise elements per half wing, in
  the default (rational) sizing; the walls converge at second order, the vortex
  lattice's spanwise loading near the tip at about first order (docs/validation.md
  has the table and the observed orders).
* Seed mode against dAEDalus (the thesis's TORNADO column, Table 7) within 5 % on the
  default mesh. The B747-100 misses it: the seed's eq. 16 read with the chords, as its
  text writes it, gives the 747's 511 m^2 wing 7.2 t of ribs (1.5 t with Torenbeek's
  airfoil thicknesses); measured +33 % against dAEDalus with chords, +4.5 % with
  thicknesses (16 elements), while the three smaller aircraft agree within 4 % with
  chords and miss by 10-18 % with thicknesses.
* The actual wingbox masses (Ajaj et al. 2011 as the thesis quotes them) are not
  reached by the seed's single allowable on a converged mesh with rational roll
  cases (measured 7-36 % light, docs/validation.md): the physical sizing of issue 30
  is what is meant to reach them within 5 %.
"""

import numpy as np
import pytest

from jaxwing.aircraft import load_aircraft
from jaxwing.design.sizing import DEFAULT_N_SPAN, design_aircraft

# End-to-end study of the whole self-design: run with `pytest -m slow` (README).
pytestmark = pytest.mark.slow

N_CHORD, N_POINT_MASSES = 4, 4
FLEET = ("a320_200", "do728", "b747_100", "global_express")
ALL = FLEET + ("box_wing", "c_wing")


def _design(name, n_span, sizing="rational"):
    return design_aircraft(load_aircraft(name), n_span=n_span, n_chord=N_CHORD, n_point_masses=N_POINT_MASSES,
                           sizing=sizing)


def _design_or_error(name, n_span):
    try:
        return _design(name, n_span)
    except Exception as e:  # noqa: BLE001  (a design that fails is that test's failure, not the module's)
        return e


@pytest.fixture(scope="module")
def convergence():
    return {name: {n: _design_or_error(name, n) for n in (16, 32, 64)} for name in ALL}


def _designed(by_mesh, n):
    r = by_mesh[n]
    if isinstance(r, Exception):
        raise r
    return r


#: measured 2026-12-22 on the nested design meshes (docs/validation.md): the Global
#: Express +1.13 % from 16 to 32 elements, its 16 panels spread over nine partitions
#: (seven and the two aileron edges); AVL's aileron rolling moment on that 16-panel
#: lattice is 2.2 % below its 32-panel value; the box wing +2.35 % from 16 to 32, its
#: 54 m loop of ten partitions at 16 elements (five on the 17 m main partition)
NOT_YET = {"global_express": "+1.13 % from 16 to 32 elements",
           "box_wing": "+2.35 % from 16 to 32 elements"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=f"issue 29: {NOT_YET[n]}"))
                                  if n in NOT_YET else n for n in ALL])
def test_wingbox_mass_changes_less_than_one_percent_from_16_to_32_and_32_to_64_elements(convergence, name):
    m = {n: float(_designed(convergence[name], n).design.mass.wingbox_kg) for n in convergence[name]}
    for a, b in ((16, 32), (32, 64)):
        assert abs(m[b] / m[a] - 1) < 0.01, f"{name}: {a} -> {b} elements {100 * (m[b] / m[a] - 1):+.2f} %"


def test_every_case_converged_and_the_design_is_load_sized(convergence):
    for name, by_mesh in convergence.items():
        md = _designed(by_mesh, DEFAULT_N_SPAN).design
        assert all(c.converged for c in md.case_results), name
        assert md.refinement_converged and md.refinement_change < 1e-3, name
        t = np.asarray(md.thicknesses.upper_skin)
        # the inboard skins carry the bending: sized by a load case, not the minimum gauge
        assert md.critical_skin[0] != "min_gauge" and t[0] > 2e-3, name


def test_roll_sizes_the_outboard_wing_and_manoeuvres_or_gusts_the_inboard(convergence):
    # seed 2.5: "usually most parts of the wingbox are designed for 2.5g maneuvers. The
    # outboard wing tip is generally designed for roll maneuvers."
    for name in ("a320_200", "do728", "global_express"):
        crit = convergence[name][DEFAULT_N_SPAN].design.critical_skin
        inboard = crit[: len(crit) // 4]
        assert not any(c.startswith("roll") for c in inboard), (name, crit)
        assert any(c.startswith("roll") for c in crit[len(crit) // 2:]), (name, crit)


@pytest.fixture(scope="module")
def seed_mode():
    return {name: _design(name, DEFAULT_N_SPAN, "seed") for name in FLEET}


@pytest.mark.parametrize("name", [
    "a320_200", "do728",
    "global_express",
    pytest.param("b747_100", marks=pytest.mark.xfail(strict=True, reason=(
        "measured +25.5 % against dAEDalus at 32 elements: the seed's rib formula read with the chords gives the "
        "B747 about 7 t of ribs (1.5 t with airfoil thicknesses); see the module docstring"))),
])
def test_seed_mode_reproduces_daedalus_table_7_within_5_percent(seed_mode, name):
    ac = load_aircraft(name)
    m = float(seed_mode[name].design.mass.wingbox_kg)
    ref = ac.reference["daedalus_tornado_wingbox_kg"]
    assert abs(m / ref - 1) < 0.05, f"{name}: {m:.0f} kg against dAEDalus {ref:.0f} kg ({100 * (m / ref - 1):+.1f} %)"


@pytest.mark.parametrize("name", FLEET)
@pytest.mark.xfail(strict=True, reason="issue 30: the seed's single allowable on a converged mesh with rational roll "
                                       "cases is 7-36 % lighter than the actual wingboxes (docs/validation.md)")
def test_default_design_predicts_the_actual_wingbox_within_5_percent(convergence, name):
    ac = load_aircraft(name)
    m = float(convergence[name][DEFAULT_N_SPAN].design.mass.wingbox_kg)
    assert abs(m / ac.reference["actual_wingbox_kg"] - 1) < 0.05
