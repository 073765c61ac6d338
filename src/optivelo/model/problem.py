"""A problem to solve: course, rider, resistance, wind, boundary conditions, objective.

:class:`Problem` is the paper's data set; :func:`optivelo.solve` turns it into a
:class:`~optivelo.ride.plan.Plan`. It also evaluates the model on arrays (the forces of
eqs. 5-8 along the course), which every engine and the verification share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.bounds import ENERGY_J, SPEED_MPS, START_SPEED_MPS, TIME_S, Bound
from optivelo.errors import InputError
from optivelo.model import dynamics
from optivelo.model.course import Course
from optivelo.model.fields import Field
from optivelo.model.resistance import Resistance
from optivelo.model.rider import Rider
from optivelo.model.wind import Wind

__all__ = [
    "DEFAULT_MIN_SPEED_MPS",
    "STANDARD_GRAVITY_MPS2",
    "Boundary",
    "CourseInputs",
    "Objective",
    "Problem",
    "check_gravity",
]

ObjectiveKind = Literal["min-energy", "min-time"]

DEFAULT_MIN_SPEED_MPS = 5.0 / 3.6
"""The paper's floor of the admissible domain, 5 km/h [m/s]."""

STANDARD_GRAVITY_MPS2 = 9.81
"""Gravitational acceleration ``g`` unless given [m/s^2]."""

def check_gravity(gravity_mps2: float) -> None:
    """Raise :class:`~optivelo.errors.InputError` unless ``g`` [m/s^2] lies between 9.7 and 9.9 (anywhere on Earth)."""
    if not np.isfinite(gravity_mps2) or not 9.7 <= gravity_mps2 <= 9.9:
        raise InputError("resistance.gravity_mps2", f"must lie between 9.7 and 9.9 m/s^2, got {gravity_mps2!r}")


@dataclass(frozen=True)
class Boundary:
    """Speeds at the start and the finish (eq. 9) and the floor of the admissible domain.

    Parameters
    ----------
    start_speed_mps : float
        ``v_A`` [m/s], positive, or 0 for a standing start (a time trial): the
        rider then sets off at full power and rises through the floor.
    end_speed_mps : float
        ``v_B`` [m/s], positive.
    min_speed_mps : float, optional
        Floor ``v_min`` [m/s]; by default the paper's 5 km/h, or the lower of
        ``v_A`` (unless 0) and ``v_B`` if that is lower.
    """

    start_speed_mps: float
    end_speed_mps: float
    min_speed_mps: float | None = None

    def __post_init__(self) -> None:
        START_SPEED_MPS.check("boundary.start_speed_mps", self.start_speed_mps)
        SPEED_MPS.check("boundary.end_speed_mps", self.end_speed_mps)
        lowest = self.end_speed_mps if self.standing_start else min(self.start_speed_mps, self.end_speed_mps)
        if self.min_speed_mps is None:
            object.__setattr__(self, "min_speed_mps", min(DEFAULT_MIN_SPEED_MPS, lowest))
        elif not np.isfinite(self.min_speed_mps) or not 0.0 < self.min_speed_mps <= lowest:
            ends = "the end speed" if self.standing_start else "the start and end speeds"
            raise InputError(
                "boundary.min_speed_mps",
                f"must be positive and at most {ends} ({lowest:g} m/s), got {self.min_speed_mps!r}",
            )

    @property
    def standing_start(self) -> bool:
        """Whether the ride starts from standing (``v_A = 0``)."""
        return self.start_speed_mps == 0.0

    @property
    def floor_mps(self) -> float:
        """The floor ``v_min`` [m/s] (always set after construction)."""
        assert self.min_speed_mps is not None
        return self.min_speed_mps

    def with_start(self, start_speed_mps: float) -> Boundary:
        """The boundary starting at ``start_speed_mps`` [m/s] (positive), the floor lowered to it if it lies below.

        A rolling start handed over where a ride crossed the floor (the launch from
        standing) may lie a rounding below it.
        """
        return Boundary(start_speed_mps, self.end_speed_mps, min(self.floor_mps, start_speed_mps))

    def with_finish(self, end_speed_mps: float) -> Boundary:
        """The boundary finishing at ``end_speed_mps`` [m/s] (positive), the floor lowered to it if it lies below.

        A plan's own finishing speed, checked in place of ``v_B`` (a free finish),
        may end at the floor and round a hair below it.
        """
        return Boundary(self.start_speed_mps, end_speed_mps, min(self.floor_mps, end_speed_mps))


@dataclass(frozen=True)
class Objective:
    """What to optimise: Problem 1 (``min-energy`` for ``time_s``) or Problem 2 (``min-time`` for ``energy_j``).

    For a critical-power rider (``Rider.critical_power_w``, ``Rider.w_prime_j``)
    the balance of W' must also stay non-negative, and ``min-time`` needs no
    ``energy_j``: the fastest ride for that fitness.

    Parameters
    ----------
    kind : {"min-energy", "min-time"}
        Which of the paper's problems.
    time_s : float, optional
        The given time ``t_B`` [s] (Problem 1).
    energy_j : float, optional
        The given external energy ``E_B`` [J] (Problem 2). Left out with
        ``kind = "min-time"``, there is no energy budget: only the rider's W'
        limits the ride, so the rider must have one (checked when solving).
    free_end_speed : bool
        Leave the finishing speed free, as in a time trial: ``Boundary.end_speed_mps``
        is then not imposed (only the collocation engine solves such problems).
    """

    kind: ObjectiveKind
    time_s: float | None = None
    energy_j: float | None = None
    free_end_speed: bool = False

    def __post_init__(self) -> None:
        if self.kind == "min-energy":
            _positive("objective.time_s", self.time_s, TIME_S, 'with kind = "min-energy"')
            if self.energy_j is not None:
                raise InputError("objective.energy_j", 'goes with kind = "min-time", not "min-energy"')
        elif self.kind == "min-time":
            if self.time_s is not None and self.energy_j is None:
                raise InputError(
                    "objective.energy_j",
                    'is required with kind = "min-time" in place of objective.time_s, which goes with "min-energy" '
                    "(for a critical-power rider, give neither)",
                )
            if self.energy_j is not None:
                _positive("objective.energy_j", self.energy_j, ENERGY_J, 'with kind = "min-time"')
            if self.time_s is not None:
                raise InputError("objective.time_s", 'goes with kind = "min-energy", not "min-time"')
        else:
            raise InputError("objective.kind", f'must be "min-energy" or "min-time", got {self.kind!r}')

    @classmethod
    def min_energy(cls, time_s: float, *, free_end_speed: bool = False) -> Objective:
        """Problem 1: least external energy to cover the course in ``time_s`` [s]."""
        return cls("min-energy", time_s=time_s, free_end_speed=free_end_speed)

    @classmethod
    def min_time(cls, energy_j: float | None = None, *, free_end_speed: bool = False) -> Objective:
        """Problem 2: least time for the external energy ``energy_j`` [J], or for the rider's W' alone."""
        return cls("min-time", energy_j=energy_j, free_end_speed=free_end_speed)

    @property
    def target(self) -> float:
        """The given time [s] or energy [J]; ``inf`` for ``min-time`` without an energy budget."""
        if self.kind == "min-energy":
            assert self.time_s is not None
            return self.time_s
        return math.inf if self.energy_j is None else self.energy_j

    def check_rider(self, rider: Rider) -> None:
        """Raise :class:`~optivelo.errors.InputError` for ``min-time`` without ``energy_j`` and a rider without W'."""
        if self.kind == "min-time" and self.energy_j is None and not rider.has_w_prime:
            raise InputError(
                "objective.energy_j",
                'is required with kind = "min-time" unless the rider has a W\' budget '
                "(rider.critical_power_w and rider.w_prime_j)",
            )


def _positive(name: str, value: float | None, bound: Bound, context: str) -> None:
    if value is None:
        raise InputError(name, f"is required {context}")
    bound.check(name, value)


@dataclass(frozen=True)
class CourseInputs:
    """The model's inputs at a set of distances, all arrays of one shape [SI units]."""

    distance_m: FloatArray
    elevation_m: FloatArray
    grade: FloatArray
    drag_coefficient_kg_per_m: FloatArray
    rolling_force_n: FloatArray
    wind_tail_mps: FloatArray
    wind_cross_mps: FloatArray
    rolling_force_speed_slope_n_s_per_m: FloatArray | float = 0.0
    """``F_1 = dF/dv`` [N s/m] (eq. 28); the rolling force is ``rolling_force_n + F_1 v``."""


@dataclass(frozen=True)
class Problem:
    """The paper's data set: everything needed to plan a ride.

    Parameters
    ----------
    course : Course
        Route, profile and heading.
    rider : Rider
        Mass and maximal power ``N(v)``.
    resistance : Resistance
        ``d(x)`` and ``F(x)``.
    boundary : Boundary
        ``v_A``, ``v_B`` and the floor.
    objective : Objective
        Problem 1 or Problem 2 and its target.
    wind : Wind
        The wind; still air by default.
    gravity_mps2 : float
        ``g`` [m/s^2].
    """

    course: Course
    rider: Rider
    resistance: Resistance
    boundary: Boundary
    objective: Objective
    wind: Wind = field(default_factory=Wind.still)
    gravity_mps2: float = STANDARD_GRAVITY_MPS2

    def __post_init__(self) -> None:
        check_gravity(self.gravity_mps2)
        self._check_limit_above_boundary_speeds()

    def _check_limit_above_boundary_speeds(self) -> None:
        """Raise :class:`~optivelo.errors.InputError` for a speed limit below the floor, ``v_A`` or ``v_B``."""
        limit_field = self.course.speed_limit_mps
        if limit_field is None:
            return
        x = self.course.distance_m
        limit = limit_field(x)
        boundary = self.boundary
        lowest = int(np.argmin(limit))
        bounds = [
            ("the floor boundary.min_speed_mps", boundary.floor_mps, lowest),
            ("the start speed boundary.start_speed_mps", boundary.start_speed_mps, 0),
        ]
        if not self.objective.free_end_speed:
            bounds.append(("the finish speed boundary.end_speed_mps", boundary.end_speed_mps, x.size - 1))
        for what, least, i in bounds:
            if not np.all(np.isfinite(limit)) or limit[i] < least:
                raise InputError(
                    "course.speed_limit_mps",
                    f"must be finite and at least {what} = {least:g} m/s, got {limit[i]:g} m/s at {x[i]:.0f} m",
                )

    @cached_property
    def wind_fields(self) -> tuple[Field, Field]:
        """Tail and cross wind components along the course [m/s]."""
        return self.wind.components(self.course.heading_deg)

    @cached_property
    def is_uniform(self) -> bool:
        """Whether ``d``, ``F`` and the wind are the same everywhere (corollary 2 applies)."""
        tail, cross = self.wind_fields
        resistance = self.resistance
        fields = (
            resistance.drag_coefficient_kg_per_m,
            resistance.rolling_force_n,
            resistance.rolling_force_speed_slope_n_s_per_m,
            tail,
            cross,
        )
        return all(f.is_constant for f in fields)

    @cached_property
    def column_fields(self) -> dict[str, Field]:
        """The fields of :meth:`inputs`' columns but the profile's and the distance, by column name.

        ``rolling_force_speed_slope_n_s_per_m`` only where the rolling resistance depends on the
        speed (elsewhere its column is 0.0).
        """
        resistance = self.resistance
        tail, cross = self.wind_fields
        fields = {
            "drag_coefficient_kg_per_m": resistance.drag_coefficient_kg_per_m,
            "rolling_force_n": resistance.rolling_force_n,
            "wind_tail_mps": tail,
            "wind_cross_mps": cross,
        }
        if resistance.has_speed_dependent_rolling:
            fields["rolling_force_speed_slope_n_s_per_m"] = resistance.rolling_force_speed_slope_n_s_per_m
        return fields

    def inputs(self, distance_m: ArrayLike) -> CourseInputs:
        """The model's inputs at the given distances [m]."""
        x = np.asarray(distance_m, dtype=float)
        columns: dict[str, Any] = {"rolling_force_speed_slope_n_s_per_m": 0.0}
        columns |= {name: field(x) for name, field in self.column_fields.items()}
        return CourseInputs(distance_m=x, elevation_m=self.course.elevation_m(x), grade=self.course.grade(x), **columns)

    def forces(self, inputs: CourseInputs, speed_mps: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Drag, rolling resistance ``F_0 + F_1 v`` and the along-track weight component [N] (eq. 13 term by term)."""
        v = np.asarray(speed_mps, dtype=float)
        drag = np.asarray(
            dynamics.drag_force_n(inputs.drag_coefficient_kg_per_m, v, inputs.wind_tail_mps, inputs.wind_cross_mps),
            dtype=float,
        )
        weight = dynamics.weight_component_n(self.rider.mass_kg, self.gravity_mps2, inputs.grade)
        rolling = dynamics.rolling_resistance_n(inputs.rolling_force_n, inputs.rolling_force_speed_slope_n_s_per_m, v)
        return drag, rolling * np.ones_like(drag), weight

    def point_forces(self, distance_m: float, speed_mps: float) -> tuple[float, float, float]:
        """Drag, rolling resistance and along-track weight [N] at one point, for the integrators.

        The same formulas as :func:`~optivelo.model.dynamics.drag_force_n`, on plain floats.
        """
        drag, rolling, weight, _ = self.point_resistance(distance_m, speed_mps)
        return drag, rolling, weight

    def point_resistance_speed_derivative(self, distance_m: float, speed_mps: float) -> float:
        r""":math:`\partial R / \partial v` [N s/m] at one point (the formula of ``drag_force_speed_derivative``).

        :meth:`point_resistance`'s last value, without the forces and the grade it does not need.
        """
        d, wind_tail, wind_cross, slope = self._point_drag_inputs(distance_m)
        return dynamics.drag_force_speed_derivative(d, speed_mps, wind_tail, wind_cross) + slope

    def _point_drag_inputs(self, distance_m: float) -> tuple[float, float, float, float]:
        """``d`` [kg/m], the tail and cross wind [m/s] and ``F_1`` [N s/m] at one point, each field looked up once."""
        tail, cross = self.wind_fields
        resistance = self.resistance
        slope = 0.0
        if resistance.has_speed_dependent_rolling:
            slope = resistance.rolling_force_speed_slope_n_s_per_m.at(distance_m)
        return resistance.drag_coefficient_kg_per_m.at(distance_m), tail.at(distance_m), cross.at(distance_m), slope

    def point_resistance(self, distance_m: float, speed_mps: float) -> tuple[float, float, float, float]:
        r"""Drag, rolling resistance, along-track weight [N] and :math:`\partial R / \partial v` [N s/m] at one point.

        Each field is looked up once: what the adjoint's rates need (eq. 13 and its
        speed derivative, with ``F_1`` of eq. 28), by the formulas of :mod:`~optivelo.model.dynamics`.
        """
        d, wind_tail, wind_cross, slope = self._point_drag_inputs(distance_m)
        grade = self.course.elevation_m.derivative_at(distance_m)
        return (
            dynamics.drag_force_n(d, speed_mps, wind_tail, wind_cross),
            dynamics.rolling_resistance_n(self.resistance.rolling_force_n.at(distance_m), slope, speed_mps),
            dynamics.weight_component_n(self.rider.mass_kg, self.gravity_mps2, grade),
            dynamics.drag_force_speed_derivative(d, speed_mps, wind_tail, wind_cross) + slope,
        )

    def resistance_n(self, inputs: CourseInputs, speed_mps: ArrayLike) -> FloatArray:
        """``R(x, v) = D + F + m g h'`` [N] (eq. 13)."""
        drag, rolling, weight = self.forces(inputs, speed_mps)
        return drag + rolling + weight

    def resistance_speed_derivative(self, inputs: CourseInputs, speed_mps: ArrayLike) -> FloatArray:
        r""":math:`\partial R / \partial v` [N s/m]: the drag's plus ``F_1`` (eq. 28); gravity has none."""
        v = np.asarray(speed_mps, dtype=float)
        drag = dynamics.drag_force_speed_derivative(
            inputs.drag_coefficient_kg_per_m, v, inputs.wind_tail_mps, inputs.wind_cross_mps
        )
        return np.asarray(drag + inputs.rolling_force_speed_slope_n_s_per_m, dtype=float)
