"""Resisting forces other than gravity: aerodynamic drag coefficient and rolling resistance."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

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
    """

    drag_coefficient_kg_per_m: Field
    rolling_force_n: Field
    rolling_force_speed_slope_n_s_per_m: Field = field(default_factory=lambda: Field.constant(0.0))

    @cached_property
    def has_speed_dependent_rolling(self) -> bool:
        """Whether ``F`` depends on the speed (``F_1`` not identically zero)."""
        slope = self.rolling_force_speed_slope_n_s_per_m
        return not (slope.is_constant and slope.at(0.0) == 0.0)

    @classmethod
    def constant(cls, drag_coefficient_kg_per_m: float, rolling_force_n: float) -> Resistance:
        """Constant ``d`` [kg/m] and ``F`` [N], as in the paper's examples."""
        if not np.isfinite(drag_coefficient_kg_per_m) or drag_coefficient_kg_per_m <= 0.0:
            raise InputError(
                "resistance.drag_coefficient_kg_per_m",
                f"must be positive (the paper uses 0.189 kg/m), got {drag_coefficient_kg_per_m!r}",
            )
        if not np.isfinite(rolling_force_n) or rolling_force_n < 0.0:
            raise InputError("resistance.rolling_force_n", f"must be >= 0 N, got {rolling_force_n!r}")
        return cls(Field.constant(drag_coefficient_kg_per_m), Field.constant(rolling_force_n))

    @staticmethod
    def drag_coefficient_from_cda(
        cda_m2: float, air_density_kg_per_m3: float = STANDARD_AIR_DENSITY_KG_PER_M3
    ) -> float:
        """``d = rho C_D S / 2`` [kg/m] from the drag area ``C_D S`` [m^2] and the air density [kg/m^3]."""
        if not np.isfinite(cda_m2) or cda_m2 <= 0.0:
            raise InputError(
                "resistance.cda_m2", f"must be a positive area in m^2 (about 0.25 on a road bike), got {cda_m2!r}"
            )
        if not np.isfinite(air_density_kg_per_m3) or not 0.5 <= air_density_kg_per_m3 <= 1.5:
            raise InputError(
                "resistance.air_density_kg_per_m3",
                f"must lie between 0.5 and 1.5 kg/m^3, got {air_density_kg_per_m3!r}",
            )
        return 0.5 * air_density_kg_per_m3 * cda_m2

    @staticmethod
    def rolling_force_from_crr(crr: float, mass_kg: float, gravity_mps2: float) -> float:
        """Rolling resistance ``F = C_rr m g`` [N] from the coefficient [-]."""
        if not np.isfinite(crr) or not 0.0 <= crr < 0.1:
            raise InputError("resistance.crr", f"must lie in [0, 0.1) (about 0.004 on a road tyre), got {crr!r}")
        return crr * mass_kg * gravity_mps2
