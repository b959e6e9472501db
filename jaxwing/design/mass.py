"""Wing mass prediction from the sized wingbox (seed sections 2.2.2, 3.2.2, Table 8).

    skins, spars   the integral of rho A_wall along the beam, with the nodal thicknesses
                   and the box varying linearly along each element (two-point Gauss
                   per element, exact for the area; the hollow-rectangle area split
                   into the two skin strips and the spar webs), times 2 for a half
                   model: the mass of the distribution the beam's stiffness carries
    ribs           eq. 16 after Torenbeek (1992, Delft report LR-693) as EMWET uses it
                   (Elham, La Rocca & van Tooren 2013, Aerosp. Sci. Technol. 29):
                   W_rib = k_r rho S (1 m + (l_root + l_tip)/2), S the planform area
                   (both sides), l_root and l_tip (`DesignModel.rib_root_m`,
                   `rib_tip_m`; `jaxwing.structures.section.rib_mass`) the maximum
                   airfoil thicknesses at root and tip in Torenbeek's form (a rib's
                   area scales with chord x thickness, the rib count with span /
                   pitch, so rib mass per planform area with thickness; the default),
                   or the root and tip chords, as the seed's text writes eq. 16
                   (`--sizing seed`; 820 kg instead of 264 kg on the A320, 7.2 t
                   instead of 1.5 t on the B747-100; docs/validation.md compares both
                   readings with the seed's Table 7)
    primary        skins + spars + ribs: the seed's "wingbox mass" (thesis 4.2.1:
                   wing 8811 kg = wingbox 6167 kg + secondary 2644 kg, so its wingbox
                   is everything but the secondary structure)
    secondary      the seed's input, a fixed mass (`DesignModel.secondary_mass_kg`;
                   thesis Table 3: wing = wingbox + 2644 kg in every case, and
                   Table 7: predicted wing - predicted wingbox = actual wing - actual
                   wingbox for every aircraft); where no mass is given, the fraction f
                   of the total wing mass: wing = primary / (1 - f)
    E1 = wing / MTOW (-), E2 = wing / S (kg/m^2), S the planform area (seed Table 8).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxwing.structures.section import WingboxThicknesses, rib_mass, tapered_wall_areas


class WingMass(eqx.Module):
    """Mass items of the whole wing (both sides), kg."""

    skins_kg: Float[Array, ""]
    spars_kg: Float[Array, ""]
    ribs_kg: Float[Array, ""]
    secondary_kg: Float[Array, ""]

    @property
    def wingbox_kg(self):
        """Skins + spars + ribs, kg (the seed's wingbox mass)."""
        return self.skins_kg + self.spars_kg + self.ribs_kg

    @property
    def skins_spars_kg(self):
        return self.skins_kg + self.spars_kg

    @property
    def wing_kg(self):
        """Wingbox + secondary structure, kg."""
        return self.wingbox_kg + self.secondary_kg

    def as_dict(self, mtow_kg=None, area_m2=None) -> dict:
        d = {k: float(getattr(self, k)) for k in
             ("skins_kg", "spars_kg", "skins_spars_kg", "ribs_kg", "wingbox_kg", "secondary_kg", "wing_kg")}
        if mtow_kg:
            d["E1_pct"] = 100.0 * d["wing_kg"] / mtow_kg
        if area_m2:
            d["E2_kg_m2"] = d["wing_kg"] / area_m2
        return d


def wall_masses(dm, t: WingboxThicknesses):
    """(skins, spars) mass, kg, whole wing, of nodal thicknesses `t` (`DesignModel.at_ends`,
    `jaxwing.structures.section.tapered_wall_areas`)."""
    a_skin, a_spar = tapered_wall_areas(dm.geometry, dm.at_ends(t))
    L = dm.element_lengths
    rho = dm.material.rho
    return dm.mirror * rho * jnp.sum(a_skin * L), dm.mirror * rho * jnp.sum(a_spar * L)


def wing_mass(dm, t: WingboxThicknesses) -> WingMass:
    """`WingMass` of the design model `dm` (a `jaxwing.design.build.DesignModel`) with
    nodal thicknesses `t` ((n_nodes,) arrays, m)."""
    skins, spars = wall_masses(dm, t)
    ribs = rib_mass(dm.wing_area_m2, dm.material.rho, dm.rib_root_m, dm.rib_tip_m)
    f = dm.secondary_fraction
    primary = skins + spars + ribs
    fixed = dm.secondary_mass_kg
    secondary = jnp.where(fixed > 0, fixed, f / (1.0 - f) * primary)
    return WingMass(skins, spars, ribs, secondary)


def mass_ratios(m: WingMass, mtow_kg, area_m2):
    """(E1 = wing / MTOW, -; E2 = wing / S, kg/m^2)."""
    return m.wing_kg / mtow_kg, m.wing_kg / area_m2
