"""The one interface shared by every aerodynamic method.

Both the vortex lattice method (`jaxwing.aerodynamics.vlm`) and the nonlinear lifting
line (`jaxwing.aerodynamics.lifting_line`) take the same (possibly deformed) surface
meshes and the same flight state, and return the same `AeroLoads`; the aeroelastic
coupling does not know which one it calls. Deformation enters as displaced mesh
vertices (`jaxwing.coupling` moves them with the beam).

Axes (jaxwing body axes): x aft (downstream), y toward the right wing tip, z up.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxwing.geometry.mesh import SurfaceMesh  # noqa: F401  (the panel mesh geometry owns; every method takes it)


class Reference(eqx.Module):
    """Reference values for coefficients: area m^2, chord m, span m, moment point (3,) m."""

    area: Float[Array, ""]
    chord: Float[Array, ""]
    span: Float[Array, ""]
    point: Float[Array, " 3"]


class FlightState(eqx.Module):
    """A steady flight state, SI units and radians.

    Attributes:
        airspeed: true airspeed, m/s.
        density: air density, kg/m^3.
        alpha: angle of attack, rad.
        beta: sideslip angle, rad (positive: wind from the right).
        mach: free-stream Mach number (Prandtl-Glauert correction; must be < 1).
        rates: angular velocity of the aircraft in jaxwing axes (x aft, y right, z up),
            rad/s, about `Reference.point`. A right-wing-down roll rate p of the
            flight-mechanics convention is rates = (-p, 0, 0) here.
        control_deflections: (n_controls,) rad, trailing edge down positive.
    """

    airspeed: Float[Array, ""]
    density: Float[Array, ""]
    alpha: Float[Array, ""]
    beta: Float[Array, ""]
    mach: Float[Array, ""]
    rates: Float[Array, " 3"]
    control_deflections: Float[Array, " n_controls"]

    @property
    def dynamic_pressure(self):
        """q = rho V^2 / 2, Pa."""
        return 0.5 * self.density * self.airspeed**2


def flight_state(airspeed, density, alpha=0.0, beta=0.0, mach=0.0, rates=(0.0, 0.0, 0.0),
                 control_deflections=(0.0,)) -> FlightState:
    """Build a `FlightState` from numbers, converting everything to float64 arrays."""
    f = lambda x: jnp.asarray(x, dtype=float)
    return FlightState(f(airspeed), f(density), f(alpha), f(beta), f(mach), f(rates),
                       jnp.atleast_1d(f(control_deflections)))


def freestream_velocity(flight: FlightState) -> Float[Array, " 3"]:
    """Velocity of the air relative to the aircraft in jaxwing axes, m/s:
    V (cos a cos b, -sin b, sin a cos b)."""
    ca, sa = jnp.cos(flight.alpha), jnp.sin(flight.alpha)
    cb, sb = jnp.cos(flight.beta), jnp.sin(flight.beta)
    return flight.airspeed * jnp.stack([ca * cb, -sb, sa * cb])


class AeroLoads(eqx.Module):
    """Aerodynamic loads, the same structure from every method.

    Strip loads: per surface, per spanwise strip j, the resultant force (N) and the
    moment (N m) about the strip's reference point (the midpoint of its quarter-chord
    line on the mesh it was computed on). Tuples have one entry per surface, in the
    order of the meshes passed in. Mirrored halves of symmetric surfaces are not
    included (their loads are the mirror image).

    Attributes:
        strip_forces: tuple of (ns, 3) arrays, N.
        strip_moments: tuple of (ns, 3) arrays, N m, about `strip_points`.
        strip_points: tuple of (ns, 3) arrays, m.
        strip_cl: tuple of (ns,) local lift coefficients (lift normal to the freestream
            and the strip's spanwise direction, over q * strip area).
        total_force: (3,) N, whole aircraft (mirror images included).
        total_moment: (3,) N m about `Reference.point` (mirror images included).
        CL, CD_induced, CY, Cl, Cm, Cn: coefficients on the `Reference` values
            (wind-axis lift and induced drag; body-axis moments: roll Cl about x, pitch Cm
            about y, yaw Cn about z, with the flight-mechanics signs: Cm nose-up positive,
            Cl right-wing-down positive).
    """

    strip_forces: tuple
    strip_moments: tuple
    strip_points: tuple
    strip_cl: tuple
    total_force: Float[Array, " 3"]
    total_moment: Float[Array, " 3"]
    CL: Float[Array, ""]
    CD_induced: Float[Array, ""]
    CY: Float[Array, ""]
    Cl: Float[Array, ""]
    Cm: Float[Array, ""]
    Cn: Float[Array, ""]
