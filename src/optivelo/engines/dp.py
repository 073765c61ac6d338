r"""Dynamic programming for the fastest ride of a critical-power rider: a second method for the W' problem.

The collocation engine solves the critical-power rider's fastest ride (Problem 2
with Skiba's balance of W' in place of an energy budget) as a nonlinear program,
which finds *a* local optimum. This engine finds the global optimum of a grid:
Bellman's recursion over the state ``(x, v, W'_bal)``, the distance in stages of
``step_m``, the speed on a grid of ``speed_step_mps`` from the floor to the fastest
speed any ride reaches (full power all the way: the upper border of the admissible
domain), the balance on ``w_prime_points`` levels from 0 to ``W'_0``, and a constant
power setting ``eta`` on each stage chosen from ``power_levels`` values in [0, 1]
(with ``CP / N`` among them). The value of a state, the least time to B, is
interpolated bilinearly in ``(v, W'_bal)``; the finishing speed is free.

On a stage at a constant setting the speed and the time follow eq. (8) and eq. (11),

.. math:: \frac{d(v^2)}{dx} = \frac{2}{m}\left(\frac{\eta N(v)}{v} - R(x, v)\right), \qquad
          \frac{dt}{dx} = \frac{1}{v},

integrated by the classical Runge-Kutta scheme (in ``v^2``, smooth down to low
speeds) on every speed of the grid and every setting at once; the balance follows
Skiba's equation for that constant power (a linear drain above ``CP``, an
exponential recovery below) and must stay non-negative, the speed above the floor
and under any speed limit.

The plan is the programme's settings, one per stage, ridden through eq. (8) by
:func:`~optivelo.ride.simulate.simulate` and checked like every plan, with the
balance of W' from Skiba's equation on the re-simulated times. Halving every
spacing (:meth:`DPOptions.refined`) estimates the grid's error.

References
----------
.. [1] R. Bellman, *Dynamic Programming*, Princeton University Press, 1957.
.. [2] P. F. Skiba, S. Fulford, D. C. Clarke, D. W. Jones, "Intramuscular determinants of the
   ability to recover work capacity above critical power", Eur. J. Appl. Physiol. 115, 703-713, 2015.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.errors import InputError, NotAdmissibleError, VerificationError
from optivelo.model import dynamics
from optivelo.model.course import uniform_grid
from optivelo.model.problem import CourseInputs, Objective, Problem
from optivelo.ride.plan import Phase, PhaseKind, Plan, profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment, program_w_prime_balance, simulate
from optivelo.ride.verify import INTEGRATION_RTOL, verify_plan

__all__ = ["W_PRIME_RTOL", "DPOptions", "solve_dp"]

W_PRIME_RTOL = 1e-3
"""Largest deficit of the re-simulated balance of W' [-], as a fraction of ``W'_0`` (as the collocation engine's)."""

SUBSTEP_M = 10.0
"""Longest Runge-Kutta step inside a stage [m]."""

_UNREACHABLE_S = 1e12
"""The value of a state from which B cannot be reached [s]: finite, so that interpolation never meets ``inf * 0``."""


@dataclass(frozen=True)
class DPOptions:
    """The grid of the dynamic programme.

    Parameters
    ----------
    step_m : float
        Length of a stage [m].
    speed_step_mps : float
        Spacing of the speed grid [m/s].
    power_levels : int
        Power settings evenly spaced from 0 to 1 [-] (``CP / N`` is added), at least 2.
    w_prime_points : int
        Levels of the balance of W' from 0 to ``W'_0`` [-], at least 2.
    """

    step_m: float = 50.0
    speed_step_mps: float = 0.25
    power_levels: int = 41
    w_prime_points: int = 21

    def __post_init__(self) -> None:
        checks = [
            ("step_m", math.isfinite(self.step_m) and self.step_m > 0.0, "a positive length in m"),
            ("speed_step_mps", math.isfinite(self.speed_step_mps) and self.speed_step_mps > 0.0,
             "a positive speed in m/s"),
            ("power_levels", self.power_levels >= 2, "an integer of at least 2"),
            ("w_prime_points", self.w_prime_points >= 2, "an integer of at least 2"),
        ]  # fmt: skip
        for name, valid, expected in checks:
            if not valid:
                raise InputError(f"dp.{name}", f"must be {expected}, got {getattr(self, name)!r}")

    def refined(self) -> DPOptions:
        """The grid with every spacing halved, for an estimate of the grid's error."""
        return DPOptions(
            self.step_m / 2.0, self.speed_step_mps / 2.0, 2 * self.power_levels - 1, 2 * self.w_prime_points - 1
        )


@dataclass(frozen=True)
class _Grid:
    """The programme's grid: stages [m], speeds [m/s], settings [-], balances [J], and the inputs of eq. (13)."""

    stages_m: FloatArray
    speed_mps: FloatArray
    settings: FloatArray
    levels_j: FloatArray
    substeps: int
    inputs: CourseInputs
    """At the Runge-Kutta points of every stage: ``2 * substeps + 1`` per stage, stage by stage."""

    def stage_inputs(self, i: int) -> CourseInputs:
        """The inputs at the Runge-Kutta points of stage ``i``."""
        n = 2 * self.substeps + 1
        return CourseInputs(**{
            name: value[i * n : (i + 1) * n] if isinstance(value, np.ndarray) else value
            for name, value in vars(self.inputs).items()
        })  # fmt: skip


def _check(problem: Problem) -> None:
    """Raise unless the problem is the fastest ride of a critical-power rider with a free finishing speed."""
    objective = problem.objective
    if not problem.rider.has_w_prime:
        raise NotAdmissibleError("the dynamic programme plans a critical-power rider (rider.critical_power_w)")
    if objective.kind != "min-time" or objective.energy_j is not None or not objective.free_end_speed:
        raise NotAdmissibleError(
            "the dynamic programme plans the fastest ride for the rider's W' alone: objective.kind = "
            '"min-time" without objective.energy_j, the finishing speed free'
        )


def _grid(problem: Problem, options: DPOptions) -> _Grid:
    """Stages, the speed grid up to the full-power ride's top speed, the settings, the balances, the inputs."""
    course, rider = problem.course, problem.rider
    stages = uniform_grid(course.start_m, course.end_m, options.step_m)
    full = simulate(problem, PowerProgram.from_samples(stages, np.ones(stages.size)), rtol=1e-8)
    if full.stalled_at_m is not None:
        raise NotAdmissibleError(f"even full power all the way stops at {full.stalled_at_m:.0f} m")
    floor = problem.boundary.floor_mps
    top = float(full.speed_mps.max()) + options.speed_step_mps
    count = math.ceil((top - floor) / options.speed_step_mps) + 1
    speed = floor + options.speed_step_mps * np.arange(count, dtype=float)
    assert rider.critical_power_w is not None
    assert rider.w_prime_j is not None
    critical = rider.critical_power_w / rider.max_power_at(float(np.median(full.speed_mps)))
    settings = np.union1d(np.linspace(0.0, 1.0, options.power_levels), [min(critical, 1.0)])
    substeps = max(1, math.ceil(float(np.max(np.diff(stages))) / SUBSTEP_M))
    points = np.concatenate([np.linspace(a, b, 2 * substeps + 1) for a, b in itertools.pairwise(stages)])
    return _Grid(stages, speed, settings, np.linspace(0.0, rider.w_prime_j, options.w_prime_points), substeps,
                 problem.inputs(points))  # fmt: skip


def _resistance(problem: Problem, inputs: CourseInputs, k: int, speed: FloatArray) -> FloatArray:
    """``R(x, v)`` of eq. (13) [N] at the ``k``-th Runge-Kutta point of a stage."""
    slope = inputs.rolling_force_speed_slope_n_s_per_m
    rolling = inputs.rolling_force_n[k] + (slope[k] if isinstance(slope, np.ndarray) else slope) * speed
    drag = dynamics.drag_force_n(inputs.drag_coefficient_kg_per_m[k], speed, inputs.wind_tail_mps[k],
                                 inputs.wind_cross_mps[k])  # fmt: skip
    return drag + rolling + problem.rider.mass_kg * problem.gravity_mps2 * inputs.grade[k]


def _advance(
    problem: Problem, grid: _Grid, i: int, speed: FloatArray, setting: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Speed at the end of stage ``i`` [m/s] and the time it takes [s], from ``speed`` at a constant ``setting``.

    Classical Runge-Kutta in ``q = v^2`` and ``t``, ``grid.substeps`` steps; a speed that falls
    to the floor comes out as ``nan``.
    """
    inputs = grid.stage_inputs(i)
    m = problem.rider.mass_kg
    h = (grid.stages_m[i + 1] - grid.stages_m[i]) / grid.substeps
    floor = problem.boundary.floor_mps

    def rate(k: int, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        v = np.sqrt(np.maximum(q, floor**2))
        power = setting * problem.rider.max_power(v)
        return 2.0 / m * (power / v - _resistance(problem, inputs, k, v)), 1.0 / v

    q = np.broadcast_to(np.asarray(speed) ** 2, np.broadcast_shapes(np.shape(speed), np.shape(setting))).copy()
    elapsed = np.zeros_like(q)
    for s in range(grid.substeps):
        k = 2 * s
        q1, t1 = rate(k, q)
        q2, t2 = rate(k + 1, q + 0.5 * h * q1)
        q3, t3 = rate(k + 1, q + 0.5 * h * q2)
        q4, t4 = rate(k + 2, q + h * q3)
        q = q + h / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
        elapsed = elapsed + h / 6.0 * (t1 + 2.0 * t2 + 2.0 * t3 + t4)
    end = np.sqrt(np.maximum(q, 0.0))
    return np.where(q >= floor**2 * (1.0 - 1e-12), end, np.nan), elapsed


def _balance_after(problem: Problem, balance_j: FloatArray, power_w: FloatArray, duration_s: FloatArray) -> FloatArray:
    """Skiba's balance of W' [J] after ``duration_s`` [s] at a constant ``power_w`` [W], from ``balance_j``.

    ``power_w`` and ``duration_s`` have the choices' shape, ``balance_j`` one more (last) axis.
    """
    cp, w0 = problem.rider.critical_power_w, problem.rider.w_prime_j
    assert cp is not None
    assert w0 is not None
    above = power_w - cp
    kept = np.exp(np.minimum(above, 0.0) * duration_s / w0)[..., None]  # the share of the deficit left
    drained = (above * duration_s)[..., None]
    return np.where((above >= 0.0)[..., None], balance_j - drained, w0 - (w0 - balance_j) * kept)


def _interpolate(value: FloatArray, grid: _Grid, speed_mps: FloatArray, balance_j: FloatArray) -> FloatArray:
    """``value`` (shape ``(n_speed, n_levels)``) interpolated bilinearly at speeds [m/s] and balances [J].

    ``balance_j`` has the shape of ``speed_mps`` and one more (last) axis. The rows of the
    two speeds around each speed are blended first, then each blend is read at its balances.
    A speed off the grid (``nan``: below the floor) or a balance below 0 is unreachable.
    """
    speed, levels = grid.speed_mps, grid.levels_j
    v = np.nan_to_num((speed_mps - speed[0]) / (speed[1] - speed[0]), nan=-1.0)
    i = np.clip(v, 0.0, speed.size - 1.0)
    i0 = np.minimum(i.astype(np.intp), speed.size - 2)
    a = (i - i0)[..., None]
    rows = value[i0] * (1.0 - a) + value[i0 + 1] * a
    w = balance_j / (levels[1] - levels[0])
    j = np.clip(w, 0.0, levels.size - 1.0)
    j0 = np.minimum(j.astype(np.intp), levels.size - 2)
    low = np.take_along_axis(rows, j0, axis=-1)
    result = low + (np.take_along_axis(rows, j0 + 1, axis=-1) - low) * (j - j0)
    return np.where((v >= 0.0)[..., None] & (w >= -1e-9), result, _UNREACHABLE_S)


def _admissible_end(problem: Problem, grid: _Grid, i: int, end_mps: FloatArray) -> FloatArray:
    """Whether the speeds at the end of stage ``i`` keep the floor (not ``nan``) and any speed limit."""
    limit = problem.course.speed_limit_mps
    ok = np.isfinite(end_mps)
    if limit is not None:
        ok &= np.nan_to_num(end_mps) <= limit.at(float(grid.stages_m[i + 1])) + 1e-9
    return ok


def _choices(
    problem: Problem, grid: _Grid, i: int, speed: FloatArray, balance: FloatArray, value_next: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Time to B [s] for each speed (axis 0), setting (axis 1) and balance (axis 2) at stage ``i``.

    Also the end speed [m/s], the stage's duration [s] and the balance after it [J] of each choice.
    """
    end, duration = _advance(problem, grid, i, speed[:, None], grid.settings[None, :])
    power = grid.settings[None, :] * problem.rider.max_power(np.nan_to_num(0.5 * (speed[:, None] + end)))
    after = _balance_after(problem, balance, power, duration)
    ahead = _interpolate(value_next, grid, end, after)
    ok = _admissible_end(problem, grid, i, end)[:, :, None]
    return np.where(ok, duration[:, :, None] + ahead, _UNREACHABLE_S), end, duration, after


def _backward(problem: Problem, grid: _Grid) -> list[FloatArray]:
    """Bellman's recursion from B: the least time to B [s] from each ``(v, W'_bal)`` at each stage."""
    values = [np.zeros((grid.speed_mps.size, grid.levels_j.size))]  # a free finishing speed: nothing left at B
    for i in range(grid.stages_m.size - 2, -1, -1):
        total = _choices(problem, grid, i, grid.speed_mps, grid.levels_j, values[-1])[0]
        values.append(np.minimum(total.min(axis=1), _UNREACHABLE_S))
    return values[::-1]


def _forward(problem: Problem, grid: _Grid, values: list[FloatArray]) -> tuple[FloatArray, float]:
    """The programme's ride from ``v_A`` with a full W': the setting on each stage [-] and its own time [s]."""
    v = float(problem.boundary.start_speed_mps)
    balance = float(grid.levels_j[-1])
    chosen = np.empty(grid.stages_m.size - 1)
    elapsed = 0.0
    for i in range(chosen.size):
        total, end, duration, after = _choices(problem, grid, i, np.array([v]), np.array([balance]), values[i + 1])
        best = int(np.argmin(total[0, :, 0]))
        if total[0, best, 0] >= _UNREACHABLE_S:
            raise NotAdmissibleError(
                f"no ride on the dynamic programme's grid reaches B from {grid.stages_m[i]:.0f} m "
                f"(speed {v:.2f} m/s, W' {balance:.0f} J)"
            )
        chosen[i] = grid.settings[best]
        elapsed += float(duration[0, best])
        v, balance = float(end[0, best]), float(after[0, best, 0])
    return chosen, elapsed


def _phases(stages_m: FloatArray, settings: FloatArray) -> tuple[Phase, ...]:
    """Stages at full power, coasting, or in between (``"cruise"``), merged where they follow each other."""
    kinds: list[PhaseKind] = ["max-power" if s >= 1.0 else "coast" if s <= 0.0 else "cruise" for s in settings]
    phases: list[Phase] = []
    for i, kind in enumerate(kinds):
        if phases and phases[-1].kind == kind:
            phases[-1] = Phase(kind, phases[-1].start_m, float(stages_m[i + 1]))
        else:
            phases.append(Phase(kind, float(stages_m[i]), float(stages_m[i + 1])))
    return tuple(phases)


def solve_dp(problem: Problem, options: DPOptions | None = None) -> Plan:
    """The fastest ride of a critical-power rider by dynamic programming, re-simulated and checked.

    Parameters
    ----------
    problem : Problem
        A critical-power rider (``Rider.critical_power_w``, ``Rider.w_prime_j``) and
        ``Objective.min_time(free_end_speed=True)``, without an energy budget.
    options : DPOptions, optional
        The grid; :class:`DPOptions` by default.

    Returns
    -------
    Plan
        The programme's settings ridden through eq. (8): time, energy, profile (with
        ``w_prime_balance_j``), phases; ``lagrange_multiplier`` 0 (no energy budget).
        ``solver`` holds the grid and ``programme_time_s``, the time the programme predicts.

    Raises
    ------
    NotAdmissibleError
        For any other problem, or where no ride on the grid reaches B.
    VerificationError
        If the re-simulated ride stops, disagrees with the plan, or its balance of W'
        falls below ``-W_PRIME_RTOL W'_0``.
    """
    _check(problem)
    options = options or DPOptions()
    started = time.perf_counter()
    grid = _grid(problem, options)
    settings, programme_time = _forward(problem, grid, _backward(problem, grid))
    stages = grid.stages_m
    program = PowerProgram(tuple(
        ProgramSegment(float(stages[i]), float(stages[i + 1]), stages[i : i + 2], np.array([s, s]))
        for i, s in enumerate(settings.tolist())
    ))  # fmt: skip
    ride = simulate(problem, program, rtol=INTEGRATION_RTOL)
    if ride.stalled_at_m is not None:
        raise VerificationError(f"the dynamic programme's ride stops at {ride.stalled_at_m:.1f} m")
    nodal = np.append(settings, settings[-1])
    table = np.vstack([ride.distance_m, ride.speed_mps, ride.time_s, ride.energy_j, ride.drag_work_j,
                       ride.rolling_work_j, nodal * problem.rider.max_power(ride.speed_mps), nodal])  # fmt: skip
    profile = profile_from_table(problem, table)
    profile["w_prime_balance_j"] = program_w_prime_balance(problem, program, ride.time_s, ride.speed_mps)
    solver = {
        "method": "dp",
        "seconds": time.perf_counter() - started,
        "step_m": options.step_m,
        "speed_step_mps": options.speed_step_mps,
        "power_levels": int(grid.settings.size),
        "w_prime_points": options.w_prime_points,
        "stages": int(stages.size - 1),
        "programme_time_s": programme_time,
    }
    plan = Plan(problem, float(ride.time_s[-1]), float(ride.energy_j[-1]), 0.0, _phases(stages, settings), profile,
                program, solver)  # fmt: skip
    return replace(plan, verification=_verify(plan))


def _verify(plan: Plan) -> dict[str, float]:
    """Check the plan against its re-simulation (its own finishing speed and energy), then its balance of W'."""
    problem = plan.problem
    end_mps = float(plan.profile["speed_mps"][-1])  # a finish at the floor may round a hair below it
    checked = replace(
        problem,
        boundary=problem.boundary.with_finish(end_mps),
        objective=Objective.min_time(plan.energy_j),
    )
    report = verify_plan(replace(plan, problem=checked))
    w0 = problem.rider.w_prime_j
    assert w0 is not None
    balance = plan.profile["w_prime_balance_j"]
    lowest = float(balance.min())
    if lowest < -W_PRIME_RTOL * w0:
        where = float(plan.profile["distance_m"][int(np.argmin(balance))])
        raise VerificationError(
            f"the dynamic programme's re-simulated balance of W' falls to {lowest:.1f} J at {where:.0f} m "
            f"(tolerance {-W_PRIME_RTOL * w0:.1f} J, {W_PRIME_RTOL:g} of W'_0 = {w0:g} J)"
        )
    report["w_prime_balance_min_j"] = lowest
    return report
