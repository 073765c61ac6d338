"""Resisting forces other than gravity: aerodynamic drag coefficient and rolling resistance."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from optivelo.bounds import CRR, DRAG_AREA_M2, DRAG_COEFFICIENT_KG_PER_M, ROLLING_FORCE_N
from optivelo.errors import InputError
from optivelo.model.fields import Field

__all__ = ["STANDARD_AIR_DENSITY_KG_PER_M3", "Resistance"]

STANDARD_AIR_DENSITY_KG_PER_M3 = 1.225
"""ISA sea-level air density [kg/m^3], the default with ``cda_m2``."""


@dataclass(frozen=True)
class Resistance:
    """Drag coefficient ``d(x)`` and rolling plus bearing resistance ``F(x, v)``.

    The paper's ``F(x)`` (assumption 5) may grow with the speed, as bearing and
    tyre losses do (the paper's Discussion, eq. 28): ``F(x, v) = F_0(x) + F_1(x) v``.

    Parameters
    ----------
    drag_coefficient_kg_per_m : Field
        ``d = rho C_D S / 2`` along the course [kg/m] (eq. 5b).
    rolling_force_n : Field
        ``F_0(x)`` [N], the speed-independent part (the paper's ``F``).
    rolling_force_speed_slope_n_s_per_m : Field
        ``F_1(x) = dF/dv`` [N s/m], at least 0; zero (the paper's model) by default.
    given : dict of str to float
        The numbers the user gave, by their keys of ``[resistance]`` (``cda_m2``,
        ``crr``, ``air_density_kg_per_m3``, ...), for reports; the model uses the fields only.
    """

    drag_coefficient_kg_per_m: Field
    rolling_force_n: Field
    rolling_force_speed_slope_n_s_per_m: Field = field(default_factory=lambda: Field.constant(0.0))
    given: dict[str, float] = field(default_factory=dict)

    @cached_property
    def has_speed_dependent_rolling(self) -> bool:
        """Whether ``F`` depends on the speed (``F_1`` not identically zero)."""
        slope = self.rolling_force_speed_slope_n_s_per_m
        return not (slope.is_constant and slope.at(0.0) == 0.0)

    @classmethod
    def constant(cls, drag_coefficient_kg_per_m: float, rolling_force_n: float) -> Resistance:
        """Constant ``d`` [kg/m] and ``F`` [N], as in the paper's examples."""
        DRAG_COEFFICIENT_KG_PER_M.check("resistance.drag_coefficient_kg_per_m", drag_coefficient_kg_per_m)
        ROLLING_FORCE_N.check("resistance.rolling_force_n", rolling_force_n)
        return cls(Field.constant(drag_coefficient_kg_per_m), Field.constant(rolling_force_n))

    @staticmethod
    def drag_coefficient_from_cda(
        cda_m2: float, air_density_kg_per_m3: float = STANDARD_AIR_DENSITY_KG_PER_M3
    ) -> float:
        """``d = rho C_D S / 2`` [kg/m] from the drag area ``C_D S`` [m^2] and the air density [kg/m^3]."""
        DRAG_AREA_M2.check("resistance.cda_m2", cda_m2)
        if not np.isfinite(air_density_kg_per_m3) or not 0.5 <= air_density_kg_per_m3 <= 1.5:
            raise InputError(
                "resistance.air_density_kg_per_m3",
                f"must lie between 0.5 and 1.5 kg/m^3, got {air_density_kg_per_m3!r}",
            )
        return 0.5 * air_density_kg_per_m3 * cda_m2

    @staticmethod
    def rolling_force_from_crr(crr: float, mass_kg: float, gravity_mps2: float) -> float:
        """Rolling resistance ``F = C_rr m g`` [N] from the coefficient [-]."""
        CRR.check("resistance.crr", crr)
        return crr * mass_kg * gravity_mps2
