"""The static aeroelastic stability report of a merged design (what `jaxwing design`
prints and writes under `merged_analysis` and `aileron`): per case the divergence
dynamic pressure linearised at its equilibrium on the merged structure, and the aileron
effectiveness and reversal of the roll case on the full-span model."""

from __future__ import annotations

import math
import warnings

import equinox as eqx
import jax.numpy as jnp

from jaxwing._checks import JaxwingInputError
from jaxwing.coupling import stability
from jaxwing.design.build import case_flight, unfold_half
from jaxwing.loads.cases import ROLL_KINDS
from jaxwing.loads.speeds import eas_from_dynamic_pressure

_NO_DIVERGENCE = "no positive real root of det(K - q Q) at the equilibrium: no divergence at this Mach number"


def _finite_or_none(x: float):
    return x if math.isfinite(x) else None


def design_stability(ac, md, run, aero, half, full, divergence: bool = True, aileron: bool = True) -> dict:
    """Static aeroelastic stability of the merged design `md` (`merged_design`'s
    `MergedDesign` of aircraft `ac` over the cases `run`, with `aero`, on the half model
    `half` and the full-span model `full` or None), JSON-ready (no inf/nan: None with a
    reason); `jaxwing design` prints and writes it.

    divergence: per case, q_D of the system linearised at the case's equilibrium on
        the merged structure (the state of the last refinement pass, the stiffness of
        the final merged thicknesses: they differ by less than the refinement
        tolerance; alpha and Mach fixed), by
        `jaxwing.coupling.stability.divergence_dynamic_pressure` (the aerodynamic
        stiffness differentiated through the re-assembled VLM, as `jaxwing analyse`
        reports it), its ratio to the case's q and the margin q_D / q - 1; next to it
        the coupled solver's own check (`CaseResult.divergence_pressure_pa`: the VLM
        influence frozen on the deformed shape, which leaves out the lattice's change
        with the deformation; measured lower, by 130x on the A320 pull-up).
    aileron: eta = C_l,delta flexible / rigid (seed eq. 87) and the reversal q_R
        (`jaxwing.coupling.stability`), linearised about the jig shape of the merged
        structure on the full-span model at the roll case's Mach, TAS, density,
        trimmed alpha and deflections; eta at the roll case's q."""
    def merged_model(dm):
        return dm.with_thicknesses(unfold_half(dm, md.thicknesses)).aero

    def at_alpha(c, r):
        return eqx.tree_at(lambda f: f.alpha, case_flight(c, not c.symmetric), jnp.asarray(r.alpha_rad))

    per_case = {}
    for c, r in zip(run, md.refined_results):
        q, q_solver = float(r.dynamic_pressure_pa), float(r.divergence_pressure_pa)
        q_d = float("nan")
        if divergence:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Prandtl-Glauert above M 0.7 (documented)
                q_d = stability.divergence_dynamic_pressure(merged_model(half if c.symmetric else full),
                                                            aero, at_alpha(c, r), r.q_nodes)
        reason = None if math.isfinite(q_d) else ("not computed (--no-stability)" if math.isnan(q_d)
                                                  else _NO_DIVERGENCE)
        per_case[r.name] = {
            "dynamic_pressure_pa": q,
            "divergence_pressure_pa": _finite_or_none(q_d),
            "divergence_ratio": _finite_or_none(q_d / q),
            "divergence_margin": _finite_or_none(q_d / q - 1.0),
            "reason": reason,
            "solver_divergence_pressure_pa": _finite_or_none(q_solver),
            "solver_divergence_margin": _finite_or_none(r.divergence_margin),
        }

    ail = [i for i, c in enumerate(ac.controls) if c.antisymmetric]
    roll = [(c, r) for c, r in zip(run, md.refined_results) if c.kind in ROLL_KINDS and not c.symmetric]
    out = {"aileron_effectiveness": None, "reversal_dynamic_pressure_pa": None, "reversal_eas_m_s": None,
           "reversal_ratio": None, "reason": None, "reversal_reason": None}
    if not ail:
        out["reason"] = "the aircraft has no antisymmetric control (aileron)"
    elif not aileron:
        out["reason"] = "not computed (--no-stability)"
    elif not md.refined_results:
        out["reason"] = "not computed: no refinement pass (--refinement-passes 0), no merged-structure analysis"
    elif not roll or full is None:
        out["reason"] = ("not computed: the roll case was not run (--symmetric-only or --cases), so neither "
                         "its flight condition nor the full-span model is there")
    else:
        case, r = roll[0]
        model, flight = merged_model(full), at_alpha(case, r)
        q = float(flight.dynamic_pressure)
        out.update(case=case.name, control=ac.controls[ail[0]].name, mach=float(case.mach),
                   altitude_m=float(case.altitude_m), eas_m_s=float(case.eas_m_s), dynamic_pressure_pa=q,
                   alpha_rad=float(r.alpha_rad),
                   linearised_at="jig shape of the merged structure (full-span model) at the roll case's "
                                 "Mach, trimmed alpha and aileron deflection; reversal at that Mach")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                eta, q_r = stability.aileron_effectiveness_and_reversal(model, aero, flight, q, control=ail[0])
                eta = float(eta)
        except JaxwingInputError as e:  # no rigid rolling moment: eta undefined
            out["reason"] = str(e)
        else:
            out["aileron_effectiveness"] = eta
            if math.isfinite(q_r):
                out.update(reversal_dynamic_pressure_pa=q_r, reversal_ratio=q_r / q,
                           reversal_eas_m_s=float(eas_from_dynamic_pressure(q_r)))
            else:
                out["reversal_reason"] = "eta(q) has no positive real root at this Mach number: no reversal"
    return {"divergence": per_case, "aileron": out}
