"""Fully-stressed wingbox self-design (seed Figs. 21 and 27).

Per load case (`size_for_case`):
    1. trimmed static aeroelastic equilibrium of the current structure, and its
       internal forces at both ends of every element
       (`jaxwing.design.response.case_response`);
    2. new nodal thicknesses by the seed's rules (`required_thicknesses`,
       `jaxwing.structures.section.size_wingbox`): skins from the flapwise bending
       moment, spars from the flapwise shear V3 and the torsion T, at every element
       end with that end's box, the larger of the two ends meeting at a node;
       minimum gauge. The walls vary linearly between the nodes, so the wall
       follows the forces and the wingbox mass converges with the mesh at second
       order (`docs/validation.md`: the fleet at 8 to 64 elements);
    3. eigenmass update: the new structure's mass, the ribs and the secondary
       structure (a fraction of the new wing mass) enter the dead loads;
repeated until max |t_new - t_old| / t_old < `rtol`. The next iterate mixes the last
two (a secant step, `_next_iterate`), which removes the loop's one dominant linear
rate; the converged design is the same fixed point.

Antisymmetric cases (roll) run on the full-span model (`full_model`); their sized
thicknesses are folded onto the half wing (the larger of each node and its mirror
image), so the design stays symmetric.

Merged design (`merged_design`): node-wise maximum of every wall thickness over the
sized cases, recording the case that sizes each node (skins and spars separately;
"min_gauge" where no case needs more), then `refinement_passes` passes on the merged
structure: every case is solved again on it (its stiffness and mass), each node
resized, and the maximum taken again, until the merged thicknesses change less than
`rtol`.

The outer loops are Python; every equilibrium is the same jitted solve (fixed shapes,
only arrays change), so it compiles once per aircraft.

Batched design (`merged_design(..., batched=True)`): the cases are
stacked (`jaxwing.loads.cases.stack_load_cases`) and every sizing iteration is ONE
call of `_analyse_batch`, the jitted sizing step vmapped over the cases. With a
full-span model given, the symmetric cases run on it too (a symmetric case on the
full span equals the half model to round-off), so one aircraft needs one compilation
in total, and models of equal shapes (`build_design_model(..., n_span=, n_chord=,
n_point_masses=)`) share it across aircraft. A case that has converged keeps its
thicknesses while the others iterate (`CaseResult.iterations` counts its own).
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxwing._checks import JaxwingInputError
from jaxwing._compile import design_jit
from jaxwing.aerodynamics.vlm import VortexLattice
from jaxwing.coupling.equilibrium import CoupledNewton
from jaxwing.design.build import DesignModel, check_case_model, fold_half, unfold_half
from jaxwing.design.mass import WingMass, wing_mass
from jaxwing.design.response import (
    ROLL_TRIM_KINDS, WALLS_DO_NOT_FIT, case_response, program_case, required_thicknesses,
)
from jaxwing.loads.cases import ROLL_KINDS, LoadCase, stack_load_cases
from jaxwing.structures.section import SEED_K_E, SEED_T_MIN, WingboxThicknesses

#: The sizing cases reach the dive Mach number (A320: M_D = 0.877; B747-100:
#: M_D = 1.07 x 0.90 = 0.963), and the VLM's Prandtl-Glauert-Goethert correction is used
#: up to M 0.97 at each case's own Mach number, far beyond the M 0.7 to which the seed
#: (2.3.1) trusts it. What the seed's TORNADO runs used is not stated; its successor
#: dAEDalusNXT (seyk86/dAEDalusNXT, criticaldesign/critical_g_maneuver_state.m and
#: critical_ref_state.m) sets the pull-up's speed to v_D but keeps the Mach number of
#: the reference state (the input cruise Mach), and a later fork sets it to M_D. Every
#: sizing case is trimmed to its lift n m g, so the correction only reshapes the
#: spanwise distribution of a fixed total lift, and the choice hardly matters: the
#: B747-100's pull-up alone needs 26.0 t at M_D 0.963, 26.0 t at M_C 0.90 and 25.8 t at
#: M 0.70 (8 elements, measured).
DESIGN_MAX_MACH = 0.97


#: The coupled Newton of the sizing step. Its tolerance (max-norm of the residual
#: scaled by the target lift) is 1e-7 instead of the solver's default 1e-9: the sizing
#: loop stops at a relative thickness change of 1e-3, and the C-wing's 2.5 g pull-up
#: stalls at a round-off floor of 9e-9 (27 iterations) above the default.
DESIGN_SOLVER = CoupledNewton(rtol=1e-7)


def default_aero() -> VortexLattice:
    return VortexLattice(max_mach=DESIGN_MAX_MACH)


@dataclass
class CaseResult:
    """Result of one equilibrium on a given structure (SI units).

    thicknesses: the thicknesses the case asks for (sized from these forces), m.
    forces: `ElementForces` at equilibrium. alpha_rad: trimmed angle of attack.
    tip_deflection_m: vertical (z) displacement of the tip node.
    q_nodes: (n_nodes, 6) beam DOFs at equilibrium (m, rad).
    aero_loads: the solver's `AeroLoads` at equilibrium (on the deformed meshes).
    divergence_pressure_pa: the solver's divergence dynamic pressure q_D of the
        system linearised at this equilibrium (alpha and Mach fixed), Pa; inf when
        there is no positive real root (`AeroelasticSolution.divergence_pressure`).
    dynamic_pressure_pa: the case's flight dynamic pressure q, Pa.
    roll_rate_rad_s: the steady roll rate p of a "roll_steady" case (right wing down),
        rad/s; 0 otherwise.
    roll_acceleration_rad_s2: the roll acceleration of a "roll_acceleration" case
        (right wing down), rad/s^2; 0 otherwise.
    root_bending_moment_nm: |M2| at the root end of the first element.
    iterations: sizing iterations (0 for a single analysis). converged: sizing loop.
    """

    name: str
    thicknesses: WingboxThicknesses
    forces: object
    alpha_rad: float
    tip_deflection_m: float
    root_bending_moment_nm: float
    mass: WingMass | None = None
    iterations: int = 0
    converged: bool = True
    change: float = 0.0
    history: list = field(default_factory=list)
    seconds: float = 0.0
    q_nodes: object = None
    aero_loads: object = None
    divergence_pressure_pa: float = float("nan")
    dynamic_pressure_pa: float = float("nan")
    roll_rate_rad_s: float = 0.0
    roll_acceleration_rad_s2: float = 0.0

    @property
    def roll_unknown(self) -> float:
        """The roll rate or roll acceleration the case solved (its Newton's start)."""
        return self.roll_rate_rad_s + self.roll_acceleration_rad_s2

    @property
    def divergence_margin(self) -> float:
        """q_D / q - 1 (`AeroelasticSolution.divergence_margin`): positive below
        divergence, inf without a divergence root."""
        return self.divergence_pressure_pa / self.dynamic_pressure_pa - 1.0


def _as_np(t: WingboxThicknesses):
    return np.stack([np.asarray(t.upper_skin), np.asarray(t.lower_skin),
                     np.asarray(t.front_spar), np.asarray(t.rear_spar)])


def _from_np(a) -> WingboxThicknesses:
    return WingboxThicknesses(*(jnp.asarray(x) for x in a))


def _analyse_step(dm: DesignModel, case: LoadCase, t: WingboxThicknesses, aero, k_e, t_min, alpha0, q0, roll0):
    """One jitted step: `case_response` of nodal thicknesses `t` and the walls its
    forces ask for (`required_thicknesses`; one compile per aircraft: only arrays
    change). The Newton starts from (q0 (n_nodes, 6), alpha0, roll0): zeros, or the
    previous sizing iteration's equilibrium, whose structure differs only by the last
    resizing.
    What can fail is in the status (the equilibrium's, or `WALLS_DO_NOT_FIT`), so the
    compiled step has no host callback and is kept in the persistent cache."""
    r = case_response(dm, case, t, aero, DESIGN_SOLVER, q0=q0, alpha0=alpha0, roll0=roll0)
    t_new = required_thicknesses(dm, r, k_e, t_min)
    sol = r.solution
    stats = (r.status, sol.num_steps, sol.residual, sol.divergence_pressure, sol.dynamic_pressure,
             sol.roll_rate, sol.roll_acceleration)
    return t_new, r.forces, sol.alpha, sol.q, sol.loads, stats


_analyse_core = design_jit(_analyse_step, small_dots=True)


def _static_free(dm: DesignModel) -> DesignModel:
    """`dm` without its point-mass names (static, so they would key the compilation)."""
    return dataclasses.replace(dm, names=())


@design_jit(small_dots=True)
def _analyse_batch(dm: DesignModel, cases: LoadCase, t: WingboxThicknesses, aero, k_e, t_min, alpha0, q0):
    """`_analyse_core` vmapped over stacked cases (leading axis of `cases`, `t` with
    full-model element arrays (c, n_elem), `alpha0` (c,), `q0` (c, n_nodes, 6)); one
    compile per model shape."""
    core = lambda c, tt, a0, q: _analyse_step(dm, c, tt, aero, k_e, t_min, a0, q, None)  # noqa: E731
    return jax.vmap(core)(cases, t, alpha0, q0)


def _stack_t(ts):
    return WingboxThicknesses(*(jnp.stack([getattr(t, f) for t in ts]) for f in _T_FIELDS))


def _index_t(t, i):
    return WingboxThicknesses(*(getattr(t, f)[i] for f in _T_FIELDS))


_T_FIELDS = ("upper_skin", "lower_skin", "front_spar", "rear_spar")


def analyse_cases(dm: DesignModel, cases, ts, aero=None, *, k_e=SEED_K_E, t_min=SEED_T_MIN,
                  alpha0=None, q0=None) -> list[CaseResult]:
    """`analyse_case` for several cases in one batched call: case i on half-wing
    thicknesses `ts[i]`. Every case must be runnable on `dm` (antisymmetric ones need
    the full-span model). A warm start that fails is retried from the jig shape;
    raises `JaxwingInputError` naming the first case whose equilibrium does not
    converge from there."""
    aero = aero or default_aero()
    cases = list(cases)
    for c in cases:
        check_case_model(c, dm.full_span)
        if c.kind in ROLL_TRIM_KINDS:
            raise JaxwingInputError(f"load case {c.name!r}: a {c.kind} case solves a roll unknown, another program "
                                    "than the batch's; design it case by case (batched=False)")
    stacked = stack_load_cases(cases)
    tt = _stack_t([unfold_half(dm, t) for t in ts])
    a0 = jnp.asarray([0.0] * len(cases) if alpha0 is None else alpha0, float)
    z = jnp.zeros((dm.aero.structure.n_nodes, 6))
    q_start = jnp.stack([z if q is None else jnp.asarray(q, float) for q in (q0 or [None] * len(cases))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Prandtl-Glauert above M 0.7: stated in the docs
        t_new, ef, alpha, q, loads, (status, steps, res, q_div, q_inf, _, _) = _analyse_batch(
            _static_free(dm), stacked, tt, aero, jnp.asarray(k_e, float), jnp.asarray(t_min, float), a0, q_start)
    status, steps, res = np.asarray(status), np.asarray(steps), np.asarray(res)
    warm = alpha0 is not None or q0 is not None
    retry = [i for i in range(len(cases)) if int(status[i]) != 0] if warm else []
    # a failed warm start is retried from the jig shape, as in `analyse_case`
    cold = dict(zip(retry, analyse_cases(dm, [cases[i] for i in retry], [ts[i] for i in retry], aero, k_e=k_e,
                                         t_min=t_min))) if retry else {}
    for i, c in enumerate(cases):
        if int(status[i]) != 0 and i not in cold:
            raise JaxwingInputError(
                f"load case {c.name!r}: the trimmed aeroelastic equilibrium did not converge "
                f"(status {int(status[i])}, {int(steps[i])} steps, residual {float(res[i]):.3g}); "
                "the wing cannot trim this case (stall, divergence) or the structure is too weak"
            f" (status {WALLS_DO_NOT_FIT} means walls thicker than the box)")
    out = []
    for i, c in enumerate(cases):
        efi = jax.tree.map(lambda a: a[i], ef)
        if dm.full_span:
            r = dm.n_elements // 2
            root_m = max(float(jnp.abs(efi.M2[r, 0])), float(jnp.abs(efi.M2[r - 1, 1])))
        else:
            root_m = float(jnp.abs(efi.M2[0, 0]))
        qi = q[i]
        out.append(CaseResult(c.name, fold_half(dm, _index_t(t_new, i)), efi, float(alpha[i]), float(qi[-1, 2]),
                              root_m, q_nodes=qi, aero_loads=jax.tree.map(lambda a: a[i], loads),
                              divergence_pressure_pa=float(q_div[i]), dynamic_pressure_pa=float(q_inf[i])))
    return [cold.get(i, r) for i, r in enumerate(out)]


def _next_iterate(t, g, previous, t_min):
    """The next thicknesses of the fully-stressed fixed point t -> g(t) (`g`: what the
    forces on structure `t` ask for), with `previous` the (t, g) pair of the last
    iteration or None: Anderson mixing of depth one (the secant step of type II, in
    log thickness; Walker and Ni 2011), then the minimum gauge. The sizing map
    converges linearly with one dominant ratio (measured on the A320: the relative
    change falls about 5x per iteration, the stiffness and mass feedback of the whole
    wing), which the secant step removes; elsewhere it is a plain step. Returns
    (4, e) numpy thicknesses, m. The converged design does not depend on it: the loop
    still stops when g(t) differs from t by less than rtol and returns g(t)."""
    t, g = _as_np(t), _as_np(g)
    if previous is None:
        return g
    t0, g0 = (_as_np(a) for a in previous)
    f, df = np.log(g / t), np.log(g / t) - np.log(g0 / t0)
    den = float(np.sum(df * df))
    if not np.isfinite(den) or den <= 0.0:
        return g
    gamma = float(np.sum(df * f)) / den
    x = np.log(g) - gamma * (np.log(g) - np.log(g0))
    # a bounded step (at most a factor of two from g): the secant can overshoot where
    # the minimum gauge or a change of the critical end makes the map non-smooth
    x = np.clip(x, np.log(g) - np.log(2.0), np.log(g) + np.log(2.0))
    return np.maximum(np.exp(x), float(t_min)) if np.all(np.isfinite(x)) else g


def size_cases(dm: DesignModel, cases, t0=None, aero=None, *, rtol=1e-3, max_iterations=30,
               k_e=SEED_K_E, t_min=SEED_T_MIN) -> list[CaseResult]:
    """`size_for_case` for several cases at once (one batched equilibrium per sizing
    iteration); a converged case keeps its thicknesses while the others iterate."""
    cases = list(cases)
    nn = dm.n_half_nodes
    start = time.perf_counter()
    t_init = t0 if t0 is not None else WingboxThicknesses.uniform(jnp.full(nn, 0.01), jnp.full(nn, 0.01))
    ts = [t_init] * len(cases)
    alpha0 = [0.0] * len(cases)
    q0 = [None] * len(cases)
    done = [False] * len(cases)
    prev = [None] * len(cases)
    hist = [[] for _ in cases]
    last = [None] * len(cases)
    for _ in range(max_iterations):
        res = analyse_cases(dm, cases, ts, aero, k_e=k_e, t_min=t_min, alpha0=alpha0, q0=q0)
        for i, r in enumerate(res):
            if done[i]:
                continue
            change = float(np.max(np.abs(_as_np(r.thicknesses) - _as_np(ts[i])) / _as_np(ts[i])))
            hist[i].append(change)
            done[i] = change < rtol
            nxt = r.thicknesses if done[i] else _from_np(_next_iterate(ts[i], r.thicknesses, prev[i], t_min))
            prev[i] = (ts[i], r.thicknesses)
            ts[i], alpha0[i], q0[i], last[i] = nxt, r.alpha_rad, r.q_nodes, r
        if all(done):
            break
    seconds = time.perf_counter() - start
    for i, r in enumerate(last):
        r.iterations, r.converged, r.change, r.history = len(hist[i]), hist[i][-1] < rtol, hist[i][-1], hist[i]
        r.mass = wing_mass(dm, unfold_half(dm, r.thicknesses))
        r.seconds = seconds  # one batched loop for all cases
    return last


def analyse_case(dm: DesignModel, case: LoadCase, t: WingboxThicknesses, aero=None, *,
                 k_e=SEED_K_E, t_min=SEED_T_MIN, alpha0=None, q0=None, roll0=None) -> CaseResult:
    """Trimmed equilibrium of structure `t` in `case`; thicknesses the forces ask for.
    `alpha0` (rad), `q0` ((n_nodes, 6) node DOFs of `dm`) and, for a roll case, `roll0`
    (its roll rate or acceleration): the Newton's start.

    A warm start that does not converge is retried from the jig shape (zero
    displacements, alpha and roll unknown): the start of another structure's
    equilibrium can lie outside the Newton's basin (the C-wing's 1 g cruise on the
    merged structure, 64 elements, diverged from its own design's equilibrium and
    converges from rest). Raises `JaxwingInputError` naming the case when the
    equilibrium from rest does not converge either."""
    aero = aero or default_aero()
    check_case_model(case, dm.full_span)
    t = unfold_half(dm, t)
    roll = case.kind in ROLL_TRIM_KINDS

    def solve(alpha0, q0, roll0):
        a0 = jnp.asarray(0.0 if alpha0 is None else alpha0, float)
        q_start = jnp.zeros((dm.aero.structure.n_nodes, 6)) if q0 is None else jnp.asarray(q0, float)
        r0 = jnp.asarray(0.0 if roll0 is None else roll0, float) if roll else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Prandtl-Glauert above M 0.7: stated in the docs
            return _analyse_core(_static_free(dm), program_case(case), t, aero, jnp.asarray(k_e, float),
                                 jnp.asarray(t_min, float), a0, q_start, r0)

    t_new, ef, alpha, q, loads, (status, steps, res, q_div, q_inf, p, p_dot) = solve(alpha0, q0, roll0)
    if int(status) != 0 and not (alpha0 is None and q0 is None and roll0 is None):
        t_new, ef, alpha, q, loads, (status, steps, res, q_div, q_inf, p, p_dot) = solve(None, None, None)
    if int(status) != 0:
        raise JaxwingInputError(
            f"load case {case.name!r}: the trimmed aeroelastic equilibrium did not converge "
            f"(status {int(status)}, {int(steps)} steps, residual {float(res):.3g}); "
            "the wing cannot trim this case (stall, divergence) or the structure is too weak"
            f" (status {WALLS_DO_NOT_FIT} means walls thicker than the box)")
    if dm.full_span:
        r = dm.n_elements // 2  # first element of the right half; r - 1 its mirror image
        root_m = max(float(jnp.abs(ef.M2[r, 0])), float(jnp.abs(ef.M2[r - 1, 1])))
    else:
        root_m = float(jnp.abs(ef.M2[0, 0]))
    return CaseResult(case.name, fold_half(dm, t_new), ef, float(alpha), float(q[-1, 2]), root_m, q_nodes=q,
                      aero_loads=loads, divergence_pressure_pa=float(q_div), dynamic_pressure_pa=float(q_inf),
                      roll_rate_rad_s=float(p), roll_acceleration_rad_s2=float(p_dot))


def size_for_case(dm: DesignModel, case: LoadCase, t0: WingboxThicknesses | None = None, aero=None, *,
                  rtol=1e-3, max_iterations=30, k_e=SEED_K_E, t_min=SEED_T_MIN,
                  accelerate: bool = True) -> CaseResult:
    """The fully-stressed design of one load case (see the module docstring);
    `accelerate=False`: the plain fixed-point iteration t <- g(t) (for comparison).

    Returns the `CaseResult` of the last equilibrium, with `thicknesses` the sized
    (converged) ones, `iterations`, `converged` and the relative `change` history."""
    nn = dm.n_half_nodes
    t = t0 if t0 is not None else WingboxThicknesses.uniform(jnp.full(nn, 0.01), jnp.full(nn, 0.01))
    start = time.perf_counter()
    hist = []
    res = previous = None
    alpha0 = q0 = roll0 = None
    for it in range(1, max_iterations + 1):
        res = analyse_case(dm, case, t, aero, k_e=k_e, t_min=t_min, alpha0=alpha0, q0=q0, roll0=roll0)
        alpha0, q0, roll0 = res.alpha_rad, res.q_nodes, res.roll_unknown
        a, b = _as_np(t), _as_np(res.thicknesses)
        change = float(np.max(np.abs(b - a) / a))
        hist.append(change)
        if change < rtol:
            t = res.thicknesses
            break
        t, previous = _from_np(_next_iterate(t, res.thicknesses, previous if accelerate else None, t_min)), \
            (t, res.thicknesses)
    res.iterations = it
    res.converged = hist[-1] < rtol
    res.change = hist[-1]
    res.history = hist
    res.mass = wing_mass(dm, unfold_half(dm, res.thicknesses))
    res.seconds = time.perf_counter() - start
    return res


@dataclass
class MergedDesign:
    """Node-wise maximum over cases, with the critical case per node.

    thicknesses: merged (and refined) nodal `WingboxThicknesses` of the half wing,
        (n_nodes,) root to tip, m.
    critical_skin, critical_spar: (n_nodes,) case names sizing each node's skins and
        spars (after refinement: on the refined structure).
    case_results: per-case `CaseResult` of the individual self-designs.
    refined_results: per-case `CaseResult` of the analyses on the final structure.
    refinement_passes, refinement_change: passes run and the last one's largest
        relative thickness change; refinement_converged: that change is below the
        sizing tolerance (False also after no pass at all).
    """

    thicknesses: WingboxThicknesses
    critical_skin: list
    critical_spar: list
    mass: WingMass
    case_results: list
    refined_results: list
    refinement_passes: int
    refinement_change: float
    seconds: float = 0.0
    refinement_converged: bool = True

    def element_critical_cases(self) -> dict:
        """Per half-wing element (root to tip) the case that sizes its thicker end,
        skins and spars: {"critical_case_skin": [...], "critical_case_spar": [...]}."""
        t = self.thicknesses

        def per_element(wall, crit):
            w = np.asarray(wall)
            return [crit[e + 1] if w[e + 1] > w[e] else crit[e] for e in range(len(w) - 1)]

        return {"critical_case_skin": per_element(t.upper_skin, self.critical_skin),
                "critical_case_spar": per_element(t.front_spar, self.critical_spar)}


def merge(thicknesses: list[WingboxThicknesses], names: list[str], t_min=None):
    """Node-wise maximum of the thicknesses; (merged, critical skin, critical spar).

    The critical case of a node is the case with the largest thickness; where every
    case gives the minimum gauge `t_min` (m, if given) it is "min_gauge"."""
    if not thicknesses:
        raise JaxwingInputError("merge: no load case results to merge")
    arr = np.stack([_as_np(t) for t in thicknesses])  # (cases, 4, e)
    merged = arr.max(axis=0)

    def critical(k):
        out = [names[i] for i in np.argmax(arr[:, k], axis=0)]
        if t_min is not None:
            out = ["min_gauge" if m <= t_min * (1 + 1e-12) else n for n, m in zip(out, merged[k])]
        return out

    return _from_np(merged), critical(0), critical(2)


def _default_workers() -> int:
    return 2 if (os.cpu_count() or 1) > 1 else 1


def _map_cases(fn, items, workers: int, progress=None) -> list:
    """[fn(item) for item in items] on `workers` threads (JAX dispatch and XLA's CPU
    execution release the GIL), results in the order of `items`; `progress(result)`
    is called in this thread, in that order. An exception of any item is raised here
    (after the running items finish)."""
    items = list(items)
    if workers == 1 or len(items) < 2:
        out = []
        for it in items:
            out.append(fn(it))
            if progress:
                progress(out[-1])
        return out
    # Prandtl-Glauert warnings are silenced inside each step; `catch_warnings` is not
    # thread-safe, so the filter is also held here around all threads.
    with warnings.catch_warnings(), ThreadPoolExecutor(max_workers=min(workers, len(items))) as pool:
        warnings.simplefilter("ignore")
        futures = [pool.submit(fn, it) for it in items]
        out = []
        for f in futures:
            out.append(f.result())
            if progress:
                progress(out[-1])
    return out


#: the most refinement passes of `merged_design` on the merged structure: the
#: fleet's designs need 3 to 8 (the C-wing's stiffness and mass feedback is the slowest)
REFINEMENT_PASSES = 10


def merged_design(dm: DesignModel, cases, aero=None, *, rtol=1e-3, max_iterations=30,
                  refinement_passes=REFINEMENT_PASSES, k_e=SEED_K_E, t_min=SEED_T_MIN, progress=None,
                  full_model: DesignModel | None = None, batched: bool = False,
                  workers: int | None = None) -> MergedDesign:
    """Self-design every case, merge (element-wise max), refine on the merged structure.

    `dm` is the half model; antisymmetric cases (roll) run on `full_model` (the
    full-span `DesignModel` of the same wing), their thicknesses folded onto the half
    wing (the design stays symmetric). `batched=False` (default): case by case,
    symmetric ones on `dm` (the single-case step `_analyse_core`, shared with
    `analyse_case`); `batched=True`: all cases in one vmapped call per iteration, on
    `full_model` when given (one compilation per model and number of cases; see the
    module docstring and `benchmarks/bench_design.py` for when it pays).

    `workers` (case by case only; default: 2, or 1 on a one-core machine): the cases
    run in that many threads. One case's solves are small (a few hundred DOFs), and
    XLA runs each on the calling thread, so a second thread puts the second core to
    work: the full-span roll case then runs beside the symmetric ones (A320, warm:
    4.7-5.5 s against 6.2 s on one thread; the first, compiling run did not gain).
    Results, critical cases and progress calls keep the order of `cases`; the results
    are the same as with `workers=1`."""
    start = time.perf_counter()
    workers = _default_workers() if workers is None else int(workers)
    if workers < 1:
        raise JaxwingInputError(f"workers: must be at least 1, got {workers}")
    opts = dict(k_e=k_e, t_min=t_min)

    def model_for(c):
        if full_model is not None and (batched or not c.symmetric):
            return full_model
        if c.symmetric:
            return dm
        raise JaxwingInputError(f"load case {c.name!r}: antisymmetric; pass full_model (the full-span "
                                "DesignModel) to run it")

    if batched:
        models = {id(model_for(c)): model_for(c) for c in cases}  # antisymmetric without a full model: error
        model = next(iter(models.values())) if models else dm
        results = size_cases(model, cases, None, aero, rtol=rtol, max_iterations=max_iterations, **opts)

        def analyse_all(t, previous):
            return analyse_cases(model, cases, [t] * len(cases), aero, alpha0=[r.alpha_rad for r in previous],
                                 q0=[r.q_nodes for r in previous], **opts)
        if progress:
            for r in results:
                progress(r)
    else:
        results = _map_cases(lambda c: size_for_case(model_for(c), c, None, aero, rtol=rtol,
                                                     max_iterations=max_iterations, **opts),
                             cases, workers, progress)

        def analyse_all(t, previous):
            return _map_cases(lambda cr: analyse_case(model_for(cr[0]), cr[0], t, aero, alpha0=cr[1].alpha_rad,
                                                      q0=cr[1].q_nodes, roll0=cr[1].roll_unknown, **opts),
                              list(zip(cases, previous)), workers)
    names = [c.name for c in cases]
    t, skin, spar = merge([r.thicknesses for r in results], names, t_min)
    refined, change, k = [], float("nan"), 0
    for k in range(1, refinement_passes + 1):
        refined = analyse_all(t, refined or results)
        t_new, skin, spar = merge([r.thicknesses for r in refined], names, t_min)
        change = float(np.max(np.abs(_as_np(t_new) - _as_np(t)) / _as_np(t)))
        t = t_new
        if change < rtol:
            break
    return MergedDesign(t, skin, spar, wing_mass(dm, t), results, refined, k, change,
                        time.perf_counter() - start, bool(change < rtol))


def lift_slope_function(dm: DesignModel, aero=None):
    """dC_L/dalpha (1/rad) of the rigid jig wing as a function of Mach, for the gust
    cases (`jaxwing.loads.cases.critical_load_cases`); central difference at alpha
    +-0.01 rad (the VLM is linear in alpha up to the small-angle wake: exact to
    round-off). Accepts a scalar or an array of Mach numbers."""
    from jaxwing.aerodynamics.interface import flight_state

    aero = aero or default_aero()
    m = dm.aero
    n_ctrl = max(1, int(np.max(np.asarray(m.meshes[0].control_index))) + 1)

    def one(mach):
        def cl(a):
            f = flight_state(100.0, 1.225, alpha=a, mach=mach, control_deflections=jnp.zeros(n_ctrl))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return float(aero(m.meshes, f, m.reference).CL)
        return (cl(0.01) - cl(-0.01)) / 0.02

    def slope(mach):
        arr = np.asarray(mach, dtype=float)
        vals = np.array([one(x) for x in arr.ravel()]).reshape(arr.shape)
        return jnp.asarray(vals)

    return slope


#: Sizing modes of `design_aircraft` (`jaxwing design --sizing`):
#:   "rational" (default)  the file's gust model and roll reaction (by default the
#:                         rational roll cases of CS 25.349(a), `jaxwing.loads.cases`);
#:   "seed"                what the seed specifies: the sharp-edged gust of eq. 90, the
#:                         roll case reacted at the wing root (its one-wing model is
#:                         clamped there; how its rolling moment was reacted is not
#:                         stated) and the rib formula eq. 16 as its text writes it,
#:                         with the root and tip chords (`build.with_rib_chords`);
#:                         the default reads Torenbeek's airfoil thicknesses there.
#: Both with the file's allowables (eqs. 9-15), on the converged mesh, with the nodal
#: sizing of this module.
SIZING_MODES = ("rational", "seed")

#: The default spanwise mesh of a design, beam elements (= VLM strips) per half wing:
#: the wingbox masses change by 0.2-0.9 % from it to twice as many elements where the
#: finer designs run (`benchmarks/validation_table.py --convergence`, docs/validation.md).
DEFAULT_N_SPAN = 32



@dataclass
class AircraftDesign:
    """`design_aircraft`'s result: the models, the cases run and the merged design.
    `mesh`: {"n_span", "n_chord"} of the models; `sizing`: the mode."""

    aircraft: object
    half: DesignModel
    full: DesignModel | None
    cases: list
    skipped: list
    design: MergedDesign
    seconds_setup: float = 0.0
    mesh: dict = field(default_factory=dict)
    sizing: str = "rational"


@dataclass
class DesignSetup:
    """Everything `design_aircraft` builds before sizing (`prepare_design`): the half
    and full-span models, the aerodynamic method, the gust lift slope, the cases run
    and those skipped, the mesh and the sizing mode."""

    aircraft: object
    half: DesignModel
    full: DesignModel | None
    aero: object
    slope: object
    cases: list
    skipped: list
    mesh: dict
    sizing: str
    seconds: float


def check_mesh(n_span, n_chord=None) -> None:
    """Raise `JaxwingInputError` for a mesh that cannot be built."""
    for name, v, lo in (("n_span", n_span, 1), ("n_chord", n_chord, 1)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise JaxwingInputError(f"{name}: must be an integer, got {v!r}")
        if v < lo:
            raise JaxwingInputError(f"{name}: must be at least {lo} (panels per half wing), got {v}")


def prepare_design(aircraft, *, include=None, n_span=DEFAULT_N_SPAN, n_chord=None, n_point_masses=None, aero=None,
                   design_speeds=None, material=None, secondary_mass_kg=None, sizing="rational",
                   symmetric_only=False) -> DesignSetup:
    """The models and critical cases of a design (see `design_aircraft`), without sizing.
    `n_span=None`: the file's own mesh. `symmetric_only`: leave the roll cases out."""
    from jaxwing.design.build import build_design_model, check_roll_inertia, with_rib_chords
    from jaxwing.loads.cases import critical_load_cases

    start = time.perf_counter()
    if sizing not in SIZING_MODES:
        raise JaxwingInputError(f"sizing: {sizing!r} is not a sizing mode; choose one of {list(SIZING_MODES)}")
    check_mesh(n_span, n_chord)
    kw = dict(n_span=n_span, n_chord=n_chord, n_point_masses=n_point_masses)
    half = build_design_model(aircraft, **kw)
    aero = aero or default_aero()
    seed = sizing == "seed"
    slope = lift_slope_function(half, aero)
    cases = critical_load_cases(aircraft, slope, include=include, design_speeds=design_speeds,
                                gust_model="sharp_edge" if seed else None, roll_reaction="root" if seed else None)
    # lateral gusts need side loads on a fin/winglet: not in the one-wing model yet
    run = [c for c in cases if c.symmetric or (c.kind in ROLL_KINDS and not symmetric_only)]
    skipped = [c.name for c in cases if c not in run]
    if not run:
        raise JaxwingInputError(f"cases: none of {[c.name for c in cases]} can be run by the one-wing model")
    full = build_design_model(aircraft, full_span=True, **kw) if any(not c.symmetric for c in run) else None

    def patch(dm):
        if dm is None:
            return None
        if material is not None:
            dm = eqx.tree_at(lambda d: d.material, dm, material)
        if secondary_mass_kg is not None:
            dm = eqx.tree_at(lambda d: d.secondary_mass_kg, dm, jnp.asarray(float(secondary_mass_kg)))
        return dm

    half, full = patch(half), patch(full)
    if seed:
        half, full = with_rib_chords(half, aircraft), None if full is None else with_rib_chords(full, aircraft)
    for c in run:
        if not c.symmetric:
            check_roll_inertia(full, c)
    mesh = {"n_span": half.n_elements, "n_chord": int(half.aero.meshes[0].shape[0])}
    return DesignSetup(aircraft, half, full, aero, slope, run, skipped, mesh, sizing, time.perf_counter() - start)


def design_aircraft(aircraft, *, include=None, n_span=DEFAULT_N_SPAN, n_chord=None, n_point_masses=None,
                    aero=None, design_speeds=None, material=None, secondary_mass_kg=None, sizing="rational",
                    **merged_kw) -> AircraftDesign:
    """The critical-case self-design of a parsed `Aircraft` (what `jaxwing design` runs).

    Builds the half-wing model (and the full-span one when an antisymmetric case is
    run), the gust lift slope of the rigid wing, the critical cases of the file
    (`include` overrides its list; lateral gusts are skipped: they need side loads on
    a fin in the one-wing model), then `merged_design`.

    Args:
        n_span: beam elements (= VLM strips) per half wing, default `DEFAULT_N_SPAN`
            (the converged mesh), spaced `build.DEFAULT_SPAN_SPACING`; None: the file's
            mesh and spacing. n_chord: chordwise panels
            (default the file's). n_point_masses: see `build_design_model`.
        sizing: a mode of `SIZING_MODES`.
        design_speeds, material (a `jaxwing.structures.material.Material`),
        secondary_mass_kg (fixed, whole wing): replace the file's values, for
            sensitivity studies.
        merged_kw: `merged_design`'s options."""
    setup = prepare_design(aircraft, include=include, n_span=n_span, n_chord=n_chord, n_point_masses=n_point_masses,
                           aero=aero, design_speeds=design_speeds, material=material,
                           secondary_mass_kg=secondary_mass_kg, sizing=sizing)
    md = merged_design(setup.half, setup.cases, setup.aero, full_model=setup.full, **merged_kw)
    return AircraftDesign(aircraft, setup.half, setup.full, setup.cases, setup.skipped, md, setup.seconds,
                          setup.mesh, sizing)


def mesh_check(aircraft, n_span: int, wingbox_kg: float, *, order: float = 1.0, **design_kw) -> dict:
    """The discretisation check of a design on `n_span` elements: the same design on
    half as many (`design_aircraft` with `design_kw`), the relative change of the
    wingbox mass between the two, and the Richardson estimate of the error left on the
    finer mesh, (M_h - M_2h) / (2^p - 1) relative to M_h, for an assumed order p
    (`order`, default 1: the VLM's spanwise convergence, the slowest part; the walls
    themselves converge at second order). JSON-ready."""
    coarse = max(n_span // 2, len(aircraft.surfaces[0].partitions))
    m2 = float(design_aircraft(aircraft, n_span=coarse, **design_kw).design.mass.wingbox_kg)
    change = wingbox_kg / m2 - 1.0
    return {"coarse_n_span": coarse, "coarse_wingbox_kg": m2, "relative_change": change,
            "assumed_order": order,
            "estimated_relative_error": change / (2.0 ** (order * np.log2(n_span / coarse)) - 1.0)}
