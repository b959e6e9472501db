"""The one status enumeration of jaxwing's solvers (issue 32: one status enumeration).

Every solver's `result` is an integer array holding one of these values (comparable to
ints, `int(sol.result) != 0`, and usable in `jnp.where`); `Status` is an
`equinox.Enumeration` whose items have these values in this order, so that a code
means one thing whichever solver set it. Each solver keeps its own messages (they name
the solver and what to inspect), indexed by the same codes.

    0 successful
    1 max_steps_reached   the iteration limit (Newton, staggered passes, lifting line)
    2 nonfinite           NaN or inf in the state
    3 singular            a singular Jacobian (divergence, a mechanism)
    4 above_divergence    the coupled solve: q at or above the divergence pressure
    5 trim_unreachable    the coupled solve: the trim target out of the lift curve's reach
    6 walls_do_not_fit    set by jaxwing.design.response (the walls thicker than the box)
    7 beyond_validity     converged, but beyond the aerodynamic method's validity
                          (the VLM: |alpha| above `VortexLattice.max_alpha`)
    8 post_stall          the lifting line: converged with strips beyond the section
                          c_l maximum (its stall model; the solution is not unique)

`jaxwing.structures.solve` uses 0-3 with these meanings.
"""

from __future__ import annotations

import equinox as eqx


class Status(eqx.Enumeration):
    """The statuses of jaxwing's solvers (see the module docstring for the codes)."""

    successful = ""
    max_steps_reached = "did not converge within the iteration limit"
    nonfinite = "the state became NaN or inf"
    singular = "singular Jacobian (at or beyond divergence, or a mechanism)"
    above_divergence = "the dynamic pressure is at or above the divergence dynamic pressure"
    trim_unreachable = "the trim target is out of reach of the lift curve"
    walls_do_not_fit = "the walls are thicker than the wingbox (jaxwing.design.response)"
    beyond_validity = "converged, but beyond the aerodynamic method's validity"
    post_stall = "converged with strips beyond the section lift maximum (post-stall)"


def code(item) -> int:
    """The integer value of a `Status` item (what a solver's `result` holds)."""
    return int(item._value)


SUCCESSFUL = code(Status.successful)
MAX_STEPS_REACHED = code(Status.max_steps_reached)
NONFINITE = code(Status.nonfinite)
SINGULAR = code(Status.singular)
ABOVE_DIVERGENCE = code(Status.above_divergence)
TRIM_UNREACHABLE = code(Status.trim_unreachable)
WALLS_DO_NOT_FIT = code(Status.walls_do_not_fit)
BEYOND_VALIDITY = code(Status.beyond_validity)
POST_STALL = code(Status.post_stall)
