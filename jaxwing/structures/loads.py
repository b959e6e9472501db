"""External loads on a `BeamModel`.

`Loads` holds three kinds, all in global axes:
    nodal: (n_nodes, 6) dead (non-follower) forces (N) and moments (N m) at nodes;
    follower: (n_nodes, 6) forces and moments that rotate with their node: the applied
        load is exp(psi) @ f0 for force and moment, f0 given in the undeformed state;
    distributed: (n_elem, 3) dead force per unit reference length (N/m) on each
        element, turned into consistent nodal loads (w L/2 and +-w L^2/12 moments).
Gravity on the structure (`section.mass_per_length`) and on point masses (engines,
gear: mass and offset from a node) times a load factor are dead loads
(`gravity_loads`). Loads add with `+`.

State-dependent loads from other disciplines (aerodynamics) enter the nonlinear
solver as a callback `f_ext(q, args) -> (n_nodes, 6)`, `q` the (n_nodes, 6) node
DOFs; see `jaxwing.structures.solve.nonlinear_solve`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from jaxwing._checks import JaxwingInputError, _is_concrete, check_finite, check_positive, check_shape, finite_conditions, leading_message, run_time_checks
from jaxwing.structures.model import BeamModel
from jaxwing.structures.rotations import apply, exp_so3

STANDARD_GRAVITY = 9.80665  # m/s^2


class Loads(eqx.Module):
    """External loads on a model (see module docstring)."""

    nodal: Float[Array, "n 6"]
    follower: Float[Array, "n 6"]
    distributed: Float[Array, "e 3"]
    # static: False lets the solver skip the follower tangent; the public solves set it
    # when `follower` is non-zero (build follower loads with `point_load(follower=True)`)
    has_follower: bool = eqx.field(static=True, default=False)

    @classmethod
    def zeros(cls, model: BeamModel) -> "Loads":
        return cls(
            jnp.zeros((model.n_nodes, 6)), jnp.zeros((model.n_nodes, 6)), jnp.zeros((model.n_elements, 3))
        )

    def __add__(self, other: "Loads") -> "Loads":
        out = Loads(self.nodal + other.nodal, self.follower + other.follower, self.distributed + other.distributed,
                    self.has_follower or other.has_follower)
        return out

    def scale(self, factor) -> "Loads":
        return Loads(factor * self.nodal, factor * self.follower, factor * self.distributed, self.has_follower)

    def check(self) -> "Loads":
        """Return these loads checked: raise `JaxwingInputError` if any is NaN or inf.
        Traced loads get a run-time check tied to the returned `Loads`: use it (a
        discarded result drops the check)."""
        names = ("nodal", "follower", "distributed")
        conditions = []
        for n in names:
            a = getattr(self, n)
            if _is_concrete(a):
                check_finite(f"loads.{n}", a)
            else:
                conditions += finite_conditions(f"loads.{n}", a)
        if not conditions:
            return self
        checked = run_time_checks(tuple(getattr(self, n) for n in names), conditions)
        return Loads(*checked, self.has_follower)


def check_node_indices(name: str, node, n_nodes: int):
    """`node`, an integer node index or array of them, refused unless every one lies in
    [-n_nodes, n_nodes) (numpy's indexing): JAX drops a load scattered beyond the model's
    nodes and clamps a gather there, so an index beyond them would give a number.
    Traced indices pass unchecked."""
    if not _is_concrete(node):
        return node
    a = np.asarray(node)
    if a.dtype.kind not in "iu":
        raise JaxwingInputError(f"{name}: must be an integer node index, got {a!r}")
    bad = (a < -n_nodes) | (a >= n_nodes)
    if np.any(bad):
        shown = np.atleast_1d(a)[np.atleast_1d(bad)][:8].tolist()
        raise JaxwingInputError(f"{name}: node index {shown[0] if a.ndim == 0 else shown} outside the model's "
                                f"{n_nodes} nodes (0 .. {n_nodes - 1})")
    return node


class PointMasses(eqx.Module):
    """Concentrated masses attached rigidly to nodes (engines, landing gear).

    Attributes:
        node: (k,) node indices.
        mass: (k,) kg.
        offset: (k, 3) position of the centre of gravity relative to the node, m.
    """

    node: Int[Array, " k"]
    mass: Float[Array, " k"]
    offset: Float[Array, "k 3"]

    def __init__(self, node, mass, offset=None):
        if _is_concrete(node) and np.any(np.asarray(node) != np.round(np.asarray(node, float))):
            raise JaxwingInputError(f"point_masses.node: must be integer node indices, got {np.asarray(node)!r}")
        self.node = jnp.atleast_1d(jnp.asarray(node, dtype=jnp.int32))
        self.mass = check_positive("point_masses.mass", jnp.atleast_1d(jnp.asarray(mass, float)), allow_zero=True)
        k = self.node.shape[0]
        off = jnp.zeros((k, 3)) if offset is None else jnp.asarray(offset, float).reshape(k, 3)
        self.offset = check_finite("point_masses.offset", off)


@leading_message()
def point_load(model: BeamModel, node: int, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0), *, follower=False) -> Loads:
    """Force (3,) N and moment (3,) N m at one node, global axes (in the undeformed
    orientation for a follower load)."""
    node = check_node_indices("node", node, model.n_nodes)
    f = jnp.concatenate([jnp.asarray(force, float), jnp.asarray(moment, float)])
    f = check_finite("force/moment", f)
    z = Loads.zeros(model)
    if follower:
        return Loads(z.nodal, z.follower.at[node].set(f), z.distributed, True)
    return eqx.tree_at(lambda l: l.nodal, z, z.nodal.at[node].set(f))


@leading_message()
def distributed_load(model: BeamModel, w) -> Loads:
    """Dead load per unit reference length, w (3,) or (n_elem, 3) N/m, global axes."""
    w = check_finite("w", jnp.broadcast_to(jnp.asarray(w, float), (model.n_elements, 3)))
    z = Loads.zeros(model)
    return eqx.tree_at(lambda l: l.distributed, z, w)


@leading_message()
def gravity_loads(
    model: BeamModel,
    load_factor=1.0,
    point_masses: PointMasses | None = None,
    *,
    g=STANDARD_GRAVITY,
    direction=(0.0, 0.0, -1.0),
) -> Loads:
    """Weight of the structure (`section.mass_per_length`) and of point masses, times
    the load factor `load_factor` (n_z), along `direction` (global, default -z)."""
    load_factor = check_finite("load_factor", jnp.asarray(load_factor, float))
    dirn = jnp.asarray(direction, float)
    dirn = dirn / jnp.linalg.norm(dirn)
    acc = load_factor * g * dirn  # m/s^2
    loads = distributed_load(model, model.section.mass_per_length[:, None] * acc[None, :])
    if point_masses is not None:
        check_node_indices("point_masses.node", point_masses.node, model.n_nodes)
        F = point_masses.mass[:, None] * acc[None, :]
        M = jnp.cross(point_masses.offset, F)
        nodal = jnp.zeros((model.n_nodes, 6)).at[point_masses.node].add(jnp.concatenate([F, M], axis=1))
        loads = loads + eqx.tree_at(lambda l: l.nodal, Loads.zeros(model), nodal)
    return loads


def point_mass_total(point_masses: PointMasses | None) -> Float[Array, ""]:
    """Total mass of the point masses, kg."""
    return jnp.asarray(0.0) if point_masses is None else jnp.sum(point_masses.mass)


def consistent_nodal_loads(model: BeamModel, w: Float[Array, "e 3"]) -> Float[Array, "n 6"]:
    """Consistent nodal loads (n_nodes, 6) of uniform element loads w (n_elem, 3) N/m:
    w L / 2 at each node and moments +-(L^2/12) e1 x w (exact for cubic elements)."""
    X = model.nodes[model.elements]
    d = X[:, 1] - X[:, 0]
    L = jnp.linalg.norm(d, axis=-1)
    e1 = d / L[:, None]
    F = 0.5 * L[:, None] * w
    M = (L**2 / 12.0)[:, None] * jnp.cross(e1, w)
    out = jnp.zeros((model.n_nodes, 6), w.dtype)
    out = out.at[model.elements[:, 0]].add(jnp.concatenate([F, M], axis=1))
    out = out.at[model.elements[:, 1]].add(jnp.concatenate([F, -M], axis=1))
    return out


def dead_loads(model: BeamModel, loads: Loads) -> Float[Array, "n 6"]:
    """State-independent part of the loads, (n_nodes, 6)."""
    return loads.nodal + consistent_nodal_loads(model, loads.distributed)


def follower_loads(loads: Loads, q_nodes: Float[Array, "n 6"]) -> Float[Array, "n 6"]:
    """Follower loads at node DOFs q_nodes (n_nodes, 6): rotated by exp(psi)."""

    R = jax.vmap(exp_so3)(q_nodes[:, 3:])
    return jnp.concatenate([apply(R, loads.follower[:, :3]), apply(R, loads.follower[:, 3:])], axis=1)


def follower_tangent(loads: Loads, q_nodes: Float[Array, "n 6"]) -> Float[Array, "n 6 6"]:
    """d(follower load)/d(node DOFs): (n_nodes, 6, 6) per-node blocks (nonsymmetric)."""
    if not loads.has_follower:
        return jnp.zeros(loads.follower.shape + (6,), loads.follower.dtype)

    def one(f0, qn):
        R = exp_so3(qn[3:])
        return jnp.concatenate([R @ f0[:3], R @ f0[3:]])

    return jax.vmap(jax.jacfwd(one, argnums=1))(loads.follower, q_nodes)
