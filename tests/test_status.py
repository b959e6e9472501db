"""One status enumeration across the solvers (issue 32; issue 31 item 8): every
solver's integer codes are those of `jaxwing._status.Status`, so a code means one
thing whichever solver set it (3 was SINGULAR in the beam and coupled solves but
POST_STALL in the lifting line)."""

from jaxwing import _status
from jaxwing._status import Status, code
from jaxwing.aerodynamics import lifting_line
from jaxwing.coupling import equilibrium
from jaxwing.design import response
from jaxwing.structures import solve as beam


def test_codes_are_the_enumeration_in_its_order():
    names = ["successful", "max_steps_reached", "nonfinite", "singular", "above_divergence", "trim_unreachable",
             "walls_do_not_fit", "beyond_validity", "post_stall"]
    assert [code(getattr(Status, n)) for n in names] == list(range(len(names)))
    assert [getattr(_status, n.upper()) for n in names] == list(range(len(names)))


def test_every_solver_uses_the_enumeration():
    for mod in (equilibrium, beam):
        assert (mod.SUCCESSFUL, mod.MAX_STEPS_REACHED, mod.NONFINITE, mod.SINGULAR) == (0, 1, 2, 3)
    assert (equilibrium.ABOVE_DIVERGENCE, equilibrium.TRIM_UNREACHABLE, equilibrium.BEYOND_VALIDITY) == (
        code(Status.above_divergence), code(Status.trim_unreachable), code(Status.beyond_validity))
    ll = lifting_line
    assert (ll.SUCCESS, ll.MAX_ITERATIONS, ll.NONFINITE, ll.POST_STALL) == (
        code(Status.successful), code(Status.max_steps_reached), code(Status.nonfinite), code(Status.post_stall))
    assert ll.POST_STALL != beam.SINGULAR
    # the design pipeline's own status keeps its code
    assert response.WALLS_DO_NOT_FIT == code(Status.walls_do_not_fit) == 6


def test_each_solver_has_a_message_for_every_code():
    n = len(Status._index_to_message)
    assert len(equilibrium.RESULT_MESSAGES) == n and len(lifting_line._MESSAGES) == n
    assert "beyond the aerodynamic method's validity" in equilibrium.RESULT_MESSAGES[equilibrium.BEYOND_VALIDITY]
    assert "post-stall" in lifting_line._MESSAGES[lifting_line.POST_STALL]
