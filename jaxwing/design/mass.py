"""Wing mass prediction from the sized wingbox (seed sections 2.2.2, 3.2.2, Table 8).

    skins, spars   sum over elements of rho t_wall l_wall L (thin-wall areas from the
                   exact hollow-rectangle area split by wall), times 2 for a half model
    ribs           eq. 16, W_rib = k_r rho S (1 m + (c_root + c_tip)/2) with the wing
                   planform area S (both sides) and, as the seed's text defines them,
                   the root and tip *chords* (`DesignModel.rib_root_m`, `rib_tip_m`;
                   `jaxwing.structures.section.rib_mass`). Torenbeek/EMWET's form has
                   airfoil thicknesses there, about 0.15 of the chords: for the A320
                   264 kg instead of 820 kg. We follow the seed's text, since we
                   reproduce its masses.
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

from jaxwing.structures.section import WingboxThicknesses, material_area, rib_mass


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
    """(skins, spars) mass, kg, whole wing: the section area split into the two skin
    strips (full width) and the two spar webs between them."""
    g = dm.geometry
    L = dm.element_lengths
    rho = dm.material.rho
    a_total = material_area(g, t)
    a_skin = g.width * (t.upper_skin + t.lower_skin)
    a_spar = a_total - a_skin
    return dm.mirror * rho * jnp.sum(a_skin * L), dm.mirror * rho * jnp.sum(a_spar * L)


def wing_mass(dm, t: WingboxThicknesses) -> WingMass:
    """`WingMass` of the design model `dm` (a `jaxwing.design.build.DesignModel`) with
    element thicknesses `t` (m)."""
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
