r"""The collocation engine: Problems 1 and 2 by direct transcription with CasADi and IPOPT.

The optimal control problem of the paper -- the state equation (8) with the
boundary speeds (9), the external energy (10) and the time (11) -- is
discretised in distance and solved as one nonlinear program:

* the mesh ``x_0 < ... < x_n`` is graded: its step grows geometrically away from
  A, B and (after a first solve) every switching point of the control, up to a
  largest step (:func:`graded_mesh`); the boundary arcs are only tens of metres
  long, and the speed climbs steeply out of a slow start;
* the states at the nodes are the kinetic energy per unit mass ``e = v^2 / 2``
  (better conditioned than ``v`` where the rider starts slowly), the time ``t``
  and the external work ``W``; the floor and :data:`~optivelo.arcs.SPEED_CAP_MPS`
  bound the speed;
* the control is the power setting ``eta_k`` in [0, 1], constant on each interval;
* the trapezoidal rule integrates (8), (11) and (10) over each interval,

  .. math::

     m \frac{e_{k+1} - e_k}{\Delta x_k} = \eta_k \bar q_k - \bar D_k - \bar F_k
         - m g \frac{h(x_{k+1}) - h(x_k)}{\Delta x_k},
     \qquad
     \frac{t_{k+1} - t_k}{\Delta x_k} = \overline{(1/v)}_k,
     \qquad
     \frac{W_{k+1} - W_k}{\Delta x_k} = \eta_k \bar q_k,

  with ``Delta x_k`` the step, ``q = N(v) / v`` the propulsive force at full power (4),
  the bars the means of the values at the two nodes, and the drag
  ``D = d |u| (v - w_t)`` projected from the relative air velocity ``u`` (5a and
  the remark on Fig. 5). The weight term uses the exact rise of the profile, so
  that the split of the energy (12) in the plan's profile holds on the mesh.

Problem 1 minimises ``W(B)`` subject to ``t(B) = t_B``; Problem 2 minimises
``t(B)`` subject to ``W(B) <= E_B``. IPOPT's multiplier of that constraint is the
paper's ``lambda`` (eq. 19) or ``lambda_2 = 1 / lambda`` (eq. 26).

No regularisation is needed: with a control constant on each interval, every
``eta_k`` is fixed by the speeds at the two ends of its interval, so on the
singular (cruise) arc the control is as well determined as the speed, which the
strictly convex drag fixes; it does not chatter.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import trapezoid
from scipy.optimize import brentq

from .arcs import SPEED_CAP_MPS
from .domain import admissible_domain
from .errors import InfeasibleError, InputError, SolverError
from .plan import Phase, PhaseKind, Plan, profile_from_table
from .problem import Problem
from .simulate import PowerProgram, ProgramSegment
from .units import format_duration, format_energy, format_speed
from .verify import verify_plan

__all__ = [
    "ENERGY_RTOL",
    "SPEED_TOLERANCE_MPS",
    "TIME_RTOL",
    "CollocationOptions",
    "SolverError",
    "graded_mesh",
    "solve_collocation",
]

FloatArray = NDArray[np.float64]
Guess = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
"""``(e [m^2/s^2], t [s], W [J])`` at the nodes and ``eta [-]`` on the intervals."""

TIME_RTOL = 1e-4
"""Relative tolerance on the time between a plan and its re-simulation [-].

The trapezoidal rule is of second order, and so is the program's PCHIP through
the settings of the cruise (see :func:`_program`). On the default mesh (steps
from 0.02 m growing by 10 % to 1/800 of the course) the differences have two
parts: some 1e-3 s and 1 J on the arc out of a slow start, where the propulsive
force ``N / v`` falls steeply, and some 2e-6 of the totals along the cruise.
Measured: at most 7e-7 of the time and 3e-6 of the energy on the test cases
(40 km, 4 km, 5 km), 4e-6 and 1e-5 on a 1 km sprint from 5 km/h. The tolerances
leave an order of magnitude above the sprint.
"""
ENERGY_RTOL = 1e-4
"""Relative tolerance on the energy between a plan and its re-simulation [-] (see :data:`TIME_RTOL`)."""
SPEED_TOLERANCE_MPS = 1e-2
"""Tolerance on the speed at every node between a plan and its re-simulation [m/s] (measured: at most 1.3e-3)."""

_BOUND_TOLERANCE = 1e-3
"""Power settings within this of 0 or 1 count as coasting or full power, and are set to it [-].

IPOPT's barrier leaves a control on its bound at about ``mu / z`` from it, where
``z``, the multiplier of the bound, is the discrete switching function; ``z``
vanishes at a switching point, so the last intervals of a full-power arc end a
few 1e-4 below 1.
"""
_COST_SCALE = 100.0
"""The cost is the scaled ``W(B)`` or ``t(B)`` times this [-]: the largest gradient IPOPT leaves unscaled
(``nlp_scaling_max_gradient``), so that the multipliers of the bounds on ``eta`` are as large as can be and
the barrier leaves the controls closest to their bounds."""
_WARM_BARRIER = 1e-6
"""IPOPT's initial barrier parameter and push from the bounds when it starts from a previous solution [-]
(about 20 iterations instead of 35)."""
_AIRSPEED_FLOOR_MPS = 1e-6
"""Added in quadrature to the airspeed [m/s], so that its derivative exists where the rider moves with the air."""
_POWER_CURVE_SAMPLES = 256
"""Samples of a speed-dependent ``N(v)`` from the floor to the speed cap, for its cubic B-spline [-]."""
_INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected", "Restoration_Failed"})
"""IPOPT's return statuses that mean it found no point satisfying the constraints."""


@dataclass(frozen=True)
class CollocationOptions:
    """Mesh and solver settings of the collocation engine.

    Parameters
    ----------
    intervals : int
        Intervals of a uniform mesh of the course; its step is the largest step of
        the graded mesh [-].
    first_step_m : float
        Step at A, at B and at every switching point [m].
    growth : float
        Ratio of neighbouring steps away from those points [-], above 1.
    refinements : int
        Re-solves on a mesh graded also towards the switching points found by the
        previous solve [-].
    tolerance : float
        IPOPT's convergence tolerance on the scaled program (its option ``tol``) [-].
    max_iterations : int
        IPOPT's iteration limit per solve [-].
    """

    intervals: int = 800
    first_step_m: float = 0.02
    growth: float = 1.1
    refinements: int = 2
    tolerance: float = 1e-10
    max_iterations: int = 500

    def __post_init__(self) -> None:
        checks = [
            ("intervals", self.intervals >= 2, "an integer of at least 2"),
            ("first_step_m", np.isfinite(self.first_step_m) and self.first_step_m > 0.0, "a positive step in m"),
            ("growth", np.isfinite(self.growth) and 1.0 < self.growth <= 2.0, "a ratio above 1 and at most 2"),
            ("refinements", self.refinements >= 0, "a non-negative integer"),
            ("tolerance", np.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0, "between 0 and 1"),
            ("max_iterations", self.max_iterations >= 1, "a positive integer"),
        ]
        for name, valid, expected in checks:
            if not valid:
                raise InputError(f"collocation.{name}", f"must be {expected}, got {getattr(self, name)!r}")


def graded_mesh(
    start_m: float, end_m: float, clusters_m: FloatArray, first_step_m: float, growth: float, max_step_m: float
) -> FloatArray:
    """Nodes from ``start_m`` to ``end_m`` [m], graded towards the cluster points.

    The step at distance ``s`` from the nearest cluster point is about
    ``first_step_m + (growth - 1) s``, so that neighbouring steps grow by the ratio
    ``growth``, up to ``max_step_m``. The nodes are spread evenly in the
    fractional node count, so that the steps vary smoothly right up to ``end_m``.

    Parameters
    ----------
    start_m, end_m : float
        Ends of the mesh [m].
    clusters_m : ndarray
        Points to grade the mesh towards [m] (A, B and the switching points).
    first_step_m, max_step_m : float
        Smallest and largest step [m].
    growth : float
        Ratio of neighbouring steps [-].

    Examples
    --------
    >>> x = graded_mesh(0.0, 100.0, np.array([0.0, 100.0]), 1.0, 1.5, 10.0)
    >>> float(x[0]), float(x[-1]), round(float(x[1] - x[0]), 2), round(float(np.diff(x).max()), 2)
    (0.0, 100.0, 0.97, 9.73)
    """
    marks = [start_m]
    while marks[-1] < end_m:
        nearest = float(np.min(np.abs(clusters_m - marks[-1])))
        marks.append(marks[-1] + min(max_step_m, first_step_m + (growth - 1.0) * nearest))
    points = np.array(marks)
    count = points.size - 2 + (end_m - points[-2]) / (points[-1] - points[-2])
    points[-1] = end_m
    index = np.arange(points.size, dtype=float)
    index[-1] = count
    return np.interp(np.linspace(0.0, count, max(1, round(count)) + 1), index, points)


@dataclass(frozen=True)
class _Solution:
    """One solve on one mesh, in SI units."""

    distance_m: FloatArray
    speed_mps: FloatArray
    time_s: FloatArray
    energy_j: FloatArray
    power_setting: FloatArray
    multiplier: float
    iterations: int
    status: str

    def on(self, mesh: FloatArray) -> Guess:
        """The solution interpolated onto another mesh [m]: the start of the next solve."""
        x = self.distance_m
        middles = 0.5 * (mesh[1:] + mesh[:-1])
        inside = np.clip(np.searchsorted(x, middles) - 1, 0, self.power_setting.size - 1)
        return (
            np.interp(mesh, x, 0.5 * self.speed_mps**2),
            np.interp(mesh, x, self.time_s),
            np.interp(mesh, x, self.energy_j),
            self.power_setting[inside],
        )


class _Transcription:
    """The nonlinear program of one problem, built for any mesh.

    The states are scaled by a time and an energy of the ride (the given target
    and a rough estimate of the other), and the defects by the forces and rates
    they imply, so that all are of order one.
    """

    def __init__(self, problem: Problem, options: CollocationOptions) -> None:
        self.problem = problem
        self.options = options
        self.guess_speed_mps = _guess_speed(problem)
        objective = problem.objective
        length = problem.course.length_m
        if objective.kind == "min-energy":
            inputs = problem.inputs(problem.course.distance_m)
            still_air = inputs.drag_coefficient_kg_per_m * self.guess_speed_mps**2 + inputs.rolling_force_n
            self.time_scale_s = objective.target
            self.energy_scale_j = float(np.mean(still_air)) * length
        else:
            self.time_scale_s = length / self.guess_speed_mps
            self.energy_scale_j = objective.target
        self.interval = self._interval_function()

    def _interval_function(self) -> ca.Function:
        """The three scaled defects of one interval: the trapezoidal rule for eqs. (8), (11) and (10)."""
        problem = self.problem
        m = problem.rider.mass_kg
        length = problem.course.length_m
        e, t, w = ca.SX.sym("e", 2), ca.SX.sym("t", 2), ca.SX.sym("w", 2)
        eta, step = ca.SX.sym("eta"), ca.SX.sym("h")
        d, tail, cross = ca.SX.sym("d", 2), ca.SX.sym("wt", 2), ca.SX.sym("wn", 2)
        other = ca.SX.sym("c")  # mean rolling resistance plus the mean weight component [N]
        v = ca.sqrt(2.0 * e)
        relative = v - tail
        drag = d * ca.sqrt(relative**2 + cross**2 + _AIRSPEED_FLOOR_MPS**2) * relative
        max_power = _max_power_function(problem)
        push = 0.5 * (max_power(v[0]) / v[0] + max_power(v[1]) / v[1])
        defects = ca.vertcat(
            (m * (e[1] - e[0]) / step - eta * push + 0.5 * (drag[0] + drag[1]) + other) * length / self.energy_scale_j,
            ((t[1] - t[0]) / step - 0.5 * (1.0 / v[0] + 1.0 / v[1]) / self.time_scale_s) * length,
            ((w[1] - w[0]) / step - eta * push / self.energy_scale_j) * length,
        )
        return ca.Function("interval", [e, t, w, eta, ca.vertcat(step, d, tail, cross, other)], [defects])

    def solve(self, mesh: FloatArray, guess: Guess | None) -> _Solution:
        """Solve the program on ``mesh`` [m] from ``guess``, or from a constant speed.

        Raises
        ------
        InfeasibleError, SolverError
            If IPOPT stops without a solution (see :func:`_failure`).
        """
        problem = self.problem
        boundary = problem.boundary
        n = mesh.size - 1
        inputs = problem.inputs(mesh)
        step = np.diff(mesh)
        other = 0.5 * (inputs.rolling_force_n[1:] + inputs.rolling_force_n[:-1]) + (
            problem.rider.mass_kg * problem.gravity_mps2 * np.diff(inputs.elevation_m) / step
        )
        nodal = (inputs.drag_coefficient_kg_per_m, inputs.wind_tail_mps, inputs.wind_cross_mps)
        parameters = np.vstack([step, *[row for a in nodal for row in (a[:-1], a[1:])], other])

        e, t, w, eta = ca.MX.sym("e", n + 1), ca.MX.sym("t", n + 1), ca.MX.sym("w", n + 1), ca.MX.sym("eta", n)

        def ends(z: ca.MX) -> ca.MX:
            return ca.horzcat(z[:-1], z[1:]).T

        defects = self.interval.map(n)(ends(e), ends(t), ends(w), eta.T, parameters)
        if problem.objective.kind == "min-energy":
            cost, final, final_bounds = w[-1], t[-1], (1.0, 1.0)
        else:
            cost, final, final_bounds = t[-1], w[-1], (-np.inf, 1.0)
        settings: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": self.options.tolerance,
            "ipopt.max_iter": self.options.max_iterations,
        }
        if guess is not None:  # start near the previous solution, and near the end of the barrier's path
            settings.update({"ipopt.mu_init": _WARM_BARRIER, "ipopt.bound_push": _WARM_BARRIER,
                             "ipopt.bound_frac": _WARM_BARRIER})
        solver = ca.nlpsol(
            "collocation",
            "ipopt",
            {"x": ca.vertcat(e, t, w, eta), "f": _COST_SCALE * cost, "g": ca.vertcat(ca.vec(defects), final)},
            settings,
        )
        lower_e = np.full(n + 1, 0.5 * boundary.floor_mps**2)
        upper_e = np.full(n + 1, 0.5 * SPEED_CAP_MPS**2)
        lower_e[0] = upper_e[0] = 0.5 * boundary.start_speed_mps**2
        lower_e[-1] = upper_e[-1] = 0.5 * boundary.end_speed_mps**2
        free = np.full(n + 1, np.inf)
        free[0] = 0.0  # t(A) = W(A) = 0
        lower = np.concatenate([lower_e, -free, -free, np.zeros(n)])
        upper = np.concatenate([upper_e, free, free, np.ones(n)])
        kinetic, elapsed, energy, setting = guess if guess is not None else self._constant_speed_guess(mesh)
        start = np.concatenate([kinetic, elapsed / self.time_scale_s, energy / self.energy_scale_j, setting])
        result = solver(
            x0=np.clip(start, lower, upper),
            lbx=lower,
            ubx=upper,
            lbg=np.concatenate([np.zeros(3 * n), [final_bounds[0]]]),
            ubg=np.concatenate([np.zeros(3 * n), [final_bounds[1]]]),
        )
        stats = solver.stats()
        status = str(stats["return_status"])
        if not stats["success"]:
            raise _failure(problem, status)
        z = np.asarray(result["x"], dtype=float).ravel()
        # d(cost)/d(target) = -lam_g: lambda [W] (eq. 19), or lambda_2 = 1 / lambda [s/J] (eq. 26).
        multiplier = float(result["lam_g"][-1]) / _COST_SCALE
        if problem.objective.kind == "min-energy":
            multiplier *= self.energy_scale_j / self.time_scale_s
        else:
            multiplier *= self.time_scale_s / self.energy_scale_j
        return _Solution(
            distance_m=mesh,
            speed_mps=np.sqrt(2.0 * z[: n + 1]),
            time_s=z[n + 1 : 2 * n + 2] * self.time_scale_s,
            energy_j=z[2 * n + 2 : 3 * n + 3] * self.energy_scale_j,
            power_setting=np.clip(z[3 * n + 3 :], 0.0, 1.0),
            multiplier=multiplier,
            iterations=int(stats["iter_count"]),
            status=status,
        )

    def _constant_speed_guess(self, mesh: FloatArray) -> Guess:
        """The guess speed everywhere between A and B, and the power setting that would hold it."""
        problem = self.problem
        v = self.guess_speed_mps
        kinetic = np.full(mesh.shape, 0.5 * v**2)
        kinetic[[0, -1]] = 0.5 * problem.boundary.start_speed_mps**2, 0.5 * problem.boundary.end_speed_mps**2
        middles = problem.inputs(0.5 * (mesh[1:] + mesh[:-1]))
        speed = np.full(middles.distance_m.shape, v)
        setting = np.clip(v * problem.resistance_n(middles, speed) / problem.rider.max_power(speed), 0.0, 1.0)
        fraction = (mesh - mesh[0]) / (mesh[-1] - mesh[0])
        return kinetic, fraction * self.time_scale_s, fraction * self.energy_scale_j, setting


def _max_power_function(problem: Problem) -> Callable[[ca.SX], Any]:
    """``N(v)`` [W] for CasADi: the constant, or a cubic B-spline through samples of the rider's curve."""
    rider = problem.rider
    if not callable(rider.max_power_w):
        value = float(rider.max_power_w)
        return lambda speed: value
    samples = np.linspace(problem.boundary.floor_mps, SPEED_CAP_MPS, _POWER_CURVE_SAMPLES)
    return ca.interpolant("max_power", "bspline", [samples], rider.max_power(samples))


def _guess_speed(problem: Problem) -> float:
    """A constant speed [m/s] that roughly meets the target: the start of the first solve."""
    course = problem.course
    objective = problem.objective
    floor = problem.boundary.floor_mps
    if objective.kind == "min-energy":
        return float(np.clip(course.length_m / objective.target, floor, SPEED_CAP_MPS))
    grid = course.distance_m
    inputs = problem.inputs(grid)
    m = problem.rider.mass_kg
    boundary = problem.boundary
    fixed = m * problem.gravity_mps2 * (inputs.elevation_m[-1] - inputs.elevation_m[0]) + 0.5 * m * (
        boundary.end_speed_mps**2 - boundary.start_speed_mps**2
    )

    def surplus(v: float) -> float:
        drag, rolling, _ = problem.forces(inputs, np.full(grid.shape, v))
        return float(trapezoid(drag + rolling, grid)) + fixed - objective.target

    if surplus(floor) >= 0.0:
        return floor
    if surplus(SPEED_CAP_MPS) <= 0.0:
        return SPEED_CAP_MPS
    return float(brentq(surplus, floor, SPEED_CAP_MPS, xtol=1e-6))


def _check_time(problem: Problem) -> None:
    """Refuse a time longer than riding the whole course at the floor speed takes (IPOPT would only wander)."""
    objective = problem.objective
    if objective.kind != "min-energy":
        return
    floor = problem.boundary.floor_mps
    slowest = problem.course.length_m / floor
    if objective.target > slowest:
        raise InfeasibleError(
            f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is longer than "
            f"riding the whole course at the floor {format_speed(floor)} takes, {slowest:.1f} s "
            f"({format_duration(slowest)}): shorten it or lower boundary.min_speed_mps",
            limit=slowest,
        )


def _failure(problem: Problem, status: str) -> InfeasibleError | SolverError:
    """The error for an IPOPT run that ended without a solution: an infeasible target, or a solver failure."""
    objective = problem.objective
    try:
        fastest = admissible_domain(problem).fastest_time_s()
    except InfeasibleError as error:  # v_B cannot be reached at all
        return error
    if objective.kind == "min-energy" and objective.target < fastest:
        return InfeasibleError(
            f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than the "
            f"fastest possible ride of this course, {fastest:.3f} s ({format_duration(fastest)}) (IPOPT: {status})",
            limit=fastest,
        )
    if status in _INFEASIBLE_STATUSES:
        if objective.kind == "min-energy":
            hint = (
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is probably longer "
                "than the slowest ride that keeps above the floor: shorten it or lower boundary.min_speed_mps"
            )
        else:
            hint = (
                f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is probably less "
                "than the least energy that carries the rider to B at v_B: raise it"
            )
        return InfeasibleError(f"IPOPT finds no admissible ride ({status}): {hint}")
    return SolverError(
        f"IPOPT stopped without a solution ({status}): try more intervals, a larger max_iterations "
        "or a looser tolerance in CollocationOptions, or the exact engine",
        status,
    )


def _interval_kinds(setting: FloatArray) -> list[PhaseKind]:
    """The kind of control on each interval, from its power setting [-]."""
    return [
        "max-power" if eta >= 1.0 - _BOUND_TOLERANCE else "coast" if eta <= _BOUND_TOLERANCE else "cruise"
        for eta in setting
    ]


def _runs(kinds: list[PhaseKind]) -> list[tuple[PhaseKind, int, int]]:
    """Maximal runs of intervals of one kind: ``(kind, first interval, one past the last)``."""
    cuts = [0, *[k for k in range(1, len(kinds)) if kinds[k] != kinds[k - 1]], len(kinds)]
    return [(kinds[i], i, j) for i, j in pairwise(cuts)]


def _switching_points(solution: _Solution) -> FloatArray:
    """Nodes where the kind of control changes [m]."""
    runs = _runs(_interval_kinds(solution.power_setting))
    return solution.distance_m[[i for _, i, _ in runs[1:]]]


def _program(solution: _Solution) -> tuple[tuple[Phase, ...], PowerProgram]:
    """The phases and the power program of a solution.

    On full power and coasting the setting is exactly 1 or 0. On a cruise the
    program interpolates (PCHIP) the means of the settings of the two intervals
    at each inner node, and the settings of the first and last interval at its
    ends: a second-order approximation of the piecewise-constant control, like
    the trapezoidal rule itself.
    """
    x, eta = solution.distance_m, solution.power_setting
    phases: list[Phase] = []
    segments: list[ProgramSegment] = []
    for kind, i, j in _runs(_interval_kinds(eta)):
        phases.append(Phase(kind, float(x[i]), float(x[j])))
        if kind == "cruise":
            inner = eta[i:j]
            samples = np.concatenate([inner[:1], 0.5 * (inner[1:] + inner[:-1]), inner[-1:]])
        else:
            samples = np.full(j - i + 1, 1.0 if kind == "max-power" else 0.0)
        segments.append(ProgramSegment(float(x[i]), float(x[j]), x[i : j + 1], samples))
    return tuple(phases), PowerProgram(tuple(segments))


def _plan(problem: Problem, solution: _Solution, solves: list[dict[str, Any]], seconds: float) -> Plan:
    """Assemble the profile, phases and program of the last solve."""
    phases, program = _program(solution)
    x, v = solution.distance_m, solution.speed_mps
    segments = program.segments
    setting = np.concatenate([segments[0].power_setting, *[s.power_setting[1:] for s in segments[1:]]])
    drag, rolling, _ = problem.forces(problem.inputs(x), v)
    step = np.diff(x)
    drag_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (drag[1:] + drag[:-1]))])
    rolling_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (rolling[1:] + rolling[:-1]))])
    power = setting * problem.rider.max_power(v)
    table = np.vstack([x, v, solution.time_s, solution.energy_j, drag_work, rolling_work, power, setting])
    by_time = problem.objective.kind == "min-energy"
    solver = {
        "method": "collocation",
        "seconds": seconds,
        "scheme": "trapezoidal",
        "intervals": int(step.size),
        "smallest_step_m": float(step.min()),
        "largest_step_m": float(step.max()),
        "ipopt_status": solution.status,
        "solves": solves,
        "lagrange_multiplier_w": solution.multiplier if by_time else 1.0 / solution.multiplier,
    }
    return Plan(problem, float(solution.time_s[-1]), float(solution.energy_j[-1]), solution.multiplier,
                phases, profile_from_table(problem, table), program, solver)


def solve_collocation(problem: Problem, options: CollocationOptions | None = None) -> Plan:
    """Solve Problem 1 or 2 by direct transcription and return the verified plan.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind, boundary speeds and objective.
    options : CollocationOptions, optional
        Mesh and solver settings; the defaults by default.

    Returns
    -------
    Plan
        Phases, profile and multiplier on the final mesh; re-simulated and checked
        by :func:`~optivelo.verify.verify_plan` with :data:`TIME_RTOL`,
        :data:`ENERGY_RTOL` and :data:`SPEED_TOLERANCE_MPS` before it is returned.

    Raises
    ------
    InfeasibleError
        The target cannot be met: the time is shorter than the fastest possible
        ride or longer than the floor allows, the energy is more than the fastest
        ride spends or too little to finish, or ``v_B`` cannot be reached.
    SolverError
        IPOPT stops without a solution for another reason; it carries IPOPT's
        return status.
    VerificationError
        The re-simulated plan disagrees with the solution beyond the tolerances.
    """
    started = time.perf_counter()
    options = options or CollocationOptions()
    _check_time(problem)
    course = problem.course
    ends = np.array([course.start_m, course.end_m])
    max_step = course.length_m / options.intervals
    transcription = _Transcription(problem, options)
    solution: _Solution | None = None
    solves: list[dict[str, Any]] = []
    for _ in range(options.refinements + 1):
        clusters = ends if solution is None else np.concatenate([ends, _switching_points(solution)])
        mesh = graded_mesh(course.start_m, course.end_m, clusters, options.first_step_m, options.growth, max_step)
        solution = transcription.solve(mesh, None if solution is None else solution.on(mesh))
        solves.append({"intervals": int(mesh.size - 1), "iterations": solution.iterations, "status": solution.status})
    assert solution is not None
    objective = problem.objective
    if objective.kind == "min-time" and solution.energy_j[-1] < objective.target * (1.0 - ENERGY_RTOL):
        spent = float(solution.energy_j[-1])
        raise InfeasibleError(
            f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is more than the "
            f"fastest ride spends, {spent:.1f} J ({format_energy(spent)})",
            limit=spent,
        )
    plan = _plan(problem, solution, solves, time.perf_counter() - started)
    report = verify_plan(plan, time_rtol=TIME_RTOL, energy_rtol=ENERGY_RTOL, speed_tolerance_mps=SPEED_TOLERANCE_MPS)
    object.__setattr__(plan, "verification", report)
    plan.solver["seconds"] = time.perf_counter() - started
    return plan
