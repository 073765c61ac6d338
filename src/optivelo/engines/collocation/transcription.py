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
  and the external work ``W``; the floor and :data:`~optivelo.ride.arcs.SPEED_CAP_MPS`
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

The power setting needs no regularisation: with a control constant on each
interval, every ``eta_k`` is fixed by the speeds at the two ends of its
interval, so on the singular (cruise) arc the control is as well determined as
the speed, which the strictly convex drag fixes; it does not chatter.

A rolling force growing with the speed, ``F = F_0(x) + F_1(x) v`` (eq. 28), enters
``\bar F_k`` as the mean of its values at the two nodes, as the drag does.

Brakes and speed limits
-----------------------
For a rider with brakes (``Rider.brake_deceleration_mps2``) each interval has a
second control, the brake setting ``beta_k`` in [0, 1], and the state equation
gains the brake force ``beta_k B_max`` on its resistance side
(``B_max = Rider.max_brake_force_n``); the brakes' work is not the rider's, so it
leaves ``W`` alone. Braking while pushing is never optimal, and braking at all
only where the ride must slow (a low ``v_B`` at the foot of a descent, a speed
limit ahead), but where neither the energy nor the time gains from the brakes
(e.g. a critical-power rider's slack energy) their setting would be free; the cost
therefore adds the brakes' work with the tiny weight :data:`_BRAKE_WEIGHT`, which
makes the clean solution the only one and moves the optimum by its square.

A speed limit ``v_max(x)`` (``Course.speed_limit_mps``, eq. 29) bounds the speed
at every node by the limit there and at the middles of the intervals either side,
so that the mean speed of an interval keeps below the limit at its middle.

The plan's phases gain "brake" (coasting with the brakes on) and "limit" (at the
limit, held by the power or the brakes); the program brakes at ``B_max`` where
the solution does, and elsewhere follows the law that holds the plan's speed
(:func:`_program`), so that it never pushes and brakes at once. At the limit that
law pushes or brakes, whichever the holding force needs: where a descent eases
under the limit the brake setting of the solution fades below the tolerance that
labels an interval braking, and a law that could only push would let the rider
run away (0.2 N over 85 m is 0.01 m/s). The mesh is graded from the first solve
towards the ends of the limit's steep ramps (:func:`_limit_ramp_ends`), where
the rider brakes onto it.

Mesh repair
-----------
On a real course the grade may change several times within one step of the
graded mesh (tens of metres), which the trapezoidal rule averages but the
re-simulated rider feels: the time of such intervals is off by a second or more.
When the re-simulation of a plan disagrees with it, the intervals that carry the
disagreement are split at the points of the course grid inside them (where the
course's data change) or halved (:func:`_repaired_mesh`), and the program is
solved again from the previous solution, up to :data:`MESH_REPAIRS` times; the
tolerances stay.

The critical-power rider
------------------------
With ``Rider.critical_power_w`` (``CP``) and ``Rider.w_prime_j`` (``W'_0``) the
program has a fourth state, the balance ``b = W'_bal / W'_0`` at the nodes, and
the power of each interval is split into its parts above and below ``CP``,

.. math::

   \eta_k \bar N_k - CP = CP\,(a_k - c_k), \qquad a_k, c_k \ge 0,

so that Skiba's equation (Skiba et al. 2015; MODEL.md section 5), in distance form,
is smooth in the variables:

.. math::

   \frac{b_{k+1} - b_k}{\Delta x_k} = \frac{CP}{W'_0}\,
       \overline{\left(\frac{-a_k + (1 - b)\,c_k}{v}\right)}_k,
   \qquad 0 \le b \le 1, \quad b(A) = 1.

Neither a smoothed ``max(P - CP, 0)`` nor a complementarity constraint
``a_k c_k = 0`` is needed. For a given power an overlap ``o = min(a_k, c_k) > 0``
only changes the rate by ``-b o CP / (W'_0 v) <= 0``, and a higher balance never
hurts later (solutions of the scalar equation do not cross), so the optimum has no
overlap wherever the balance constrains the ride, and the lifting is exact there.
Where the balance is slack up to B an overlap costs nothing and may remain, which
would understate the balance; the plan's ``w_prime_balance_j`` is therefore
Skiba's equation integrated exactly for the plan's power
(:meth:`~optivelo.model.rider.Rider.w_prime_balance`), not ``b``. ``min-time`` then
minimises ``t(B)`` subject to ``b >= 0`` (and ``W(B) <= E_B`` if an energy is given,
as a budget); ``min-energy`` minimises ``W(B)`` for ``t(B) = t_B`` and ``b >= 0``.
With ``Objective.free_end_speed`` the speed at B is free, as in a time trial.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from itertools import pairwise
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import trapezoid
from scipy.optimize import brentq

from optivelo.arrays import FloatArray
from optivelo.budget import remaining_s
from optivelo.errors import InfeasibleError, InputError, OptiveloError, SolverError, VerificationError
from optivelo.model.fields import Field
from optivelo.model.problem import Boundary, Objective, Problem
from optivelo.ride.arcs import SPEED_CAP_MPS, boundary_arc
from optivelo.ride.domain import admissible_domain, check_slowest_time
from optivelo.ride.plan import Phase, PhaseKind, Plan, profile_from_table
from optivelo.ride.simulate import PowerProgram, ProgramSegment, integrate_state, simulate
from optivelo.ride.verify import INTEGRATION_RTOL, verify_plan
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "ENERGY_RTOL",
    "MESH_REPAIRS",
    "SPEED_TOLERANCE_MPS",
    "TIME_RTOL",
    "W_PRIME_MAX_STEP_M",
    "W_PRIME_RTOL",
    "CollocationOptions",
    "SolverError",
    "graded_mesh",
    "solve_collocation",
]


TIME_RTOL = 1e-4
"""Relative tolerance on the time between a plan and its re-simulation [-].

The trapezoidal rule is of second order, and so is the program on a cruise,
the law that holds the PCHIP of the speeds (see :func:`_program`). On the default
mesh (steps from 0.02 m growing by 10 % to 1/800 of the course) the differences
have two parts: some 1e-3 s and 1 J on the arc out of a slow start, where the
propulsive force ``N / v`` falls steeply, and some 2e-6 of the totals along the
cruise. Measured: at most 7e-7 of the time and 3e-6 of the energy on the test
cases (40 km, 4 km, 5 km), 4e-6 and 1e-5 on a 1 km sprint from 5 km/h; on Fig. 3
with ``F_1 = 0.5 N s/m`` 1e-7 and 8e-7. The tolerances leave an order of
magnitude above the sprint. On a real course whose grade changes within a step
the first plan may be far off (the bundled FIT ride, 57.6 km in 2:36 h on 72 m
steps: 11.8 s with the settings interpolated between intervals, 0.4 s in time
but 0.1 m/s in speed down the descents with the law); the mesh repairs then
split the steps at the course's points (one repair there: 0.06 s, 2e-3 m/s).
"""
ENERGY_RTOL = 1e-4
"""Relative tolerance on the energy between a plan and its re-simulation [-] (see :data:`TIME_RTOL`)."""
SPEED_TOLERANCE_MPS = 1e-2
"""Tolerance on the speed at every node between a plan and its re-simulation [m/s] (measured: at most 1.3e-3)."""
W_PRIME_RTOL = 1e-3
"""How far below zero the re-simulated balance of W' may go, as a fraction of ``W'_0`` [-]."""
W_PRIME_MAX_STEP_M = 20.0
"""Largest step of the mesh for a critical-power rider unless given [m].

Such a plan holds ``CP`` over much of a hilly course, so that its speed follows every
grade (on 7 % grades, by 0.6 m/s in 25 m), and the trapezoidal rule's error in the
speed grows with the square of the step. Measured on cosine hills with grades up
to 6.9 %: 0.019 m/s at 50 m steps and 0.005 m/s at 25 m over 40 km, 0.0096 m/s at
25 m over 20 km (shorter hills), against :data:`SPEED_TOLERANCE_MPS`.
"""

MESH_REPAIRS = 6
"""How many times a plan that fails its re-simulation is solved again on a mesh refined where it failed [-].

Each repair splits the intervals that carry all but a quarter of the
tolerances at the course's points inside them, or halves them (see :func:`_repaired_mesh`).
"""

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
_EXCESS_TOLERANCE_W = 0.1
"""A critical-power rider's power within this of ``CP`` counts as at ``CP`` [W] (see :func:`_interval_labels`)."""
_POWER_CURVE_SAMPLES = 256
"""Samples of a speed-dependent ``N(v)`` from the floor to the speed cap, for its cubic B-spline [-]."""
_BRAKE_WEIGHT = 1e-6
"""Weight of the brakes' work in the cost, relative to the scaled cost [-] (see the module): it only breaks ties."""
_LIMIT_TOLERANCE_MPS = 1e-4
"""An interval whose speed at both nodes is within this of the speed limit rides at the limit [m/s]."""
_REPAIR_SHARE = 0.25
"""The share of each tolerance that the intervals left alone by a mesh repair may carry [-]."""
_BRAKING_SIDE = 2
"""The side of an interval's label where the brakes hold the speed limit (see :func:`_interval_labels`)."""
_STEEP_LIMIT_MPS2 = 1.0
"""A speed limit whose ``v_max^2 / 2`` changes faster than this along the course ramps steeply [m/s^2]
(see :func:`_limit_ramp_ends`): faster than a rider brakes gently or speeds up at full power."""
_INFEASIBLE_STATUSES = frozenset({"Infeasible_Problem_Detected", "Restoration_Failed"})
"""IPOPT's return statuses that mean it found no point satisfying the constraints."""


@dataclass(frozen=True)
class CollocationOptions:
    """Mesh and solver settings of the collocation engine.

    Parameters
    ----------
    intervals : int
        Intervals of a uniform mesh of the course; its step is the largest step of
        the graded mesh [-], unless ``max_step_m`` is smaller.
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
    max_step_m : float, optional
        Largest step of the mesh [m], if smaller than the course over ``intervals``;
        by default :data:`W_PRIME_MAX_STEP_M` for a critical-power rider, none otherwise.
    """

    intervals: int = 800
    first_step_m: float = 0.02
    growth: float = 1.1
    refinements: int = 2
    tolerance: float = 1e-10
    max_iterations: int = 500
    max_step_m: float | None = None

    def __post_init__(self) -> None:
        checks = [
            ("intervals", self.intervals >= 2, "an integer of at least 2"),
            ("first_step_m", np.isfinite(self.first_step_m) and self.first_step_m > 0.0, "a positive step in m"),
            ("growth", np.isfinite(self.growth) and 1.0 < self.growth <= 2.0, "a ratio above 1 and at most 2"),
            ("refinements", self.refinements >= 0, "a non-negative integer"),
            ("tolerance", np.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0, "between 0 and 1"),
            ("max_iterations", self.max_iterations >= 1, "a positive integer"),
            ("max_step_m", self.max_step_m is None or (np.isfinite(self.max_step_m) and self.max_step_m > 0.0),
             "a positive step in m"),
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
class _Guess:
    """A start of IPOPT: states at the nodes, controls on the intervals, in SI units.

    ``balance_j`` (W'_bal [J], nodes), ``above_w`` and ``below_w`` (the power above
    and below ``CP`` [W], intervals) are ``None`` without a critical-power rider;
    ``brake_setting`` (the brake force over its greatest, intervals [-]) is ``None``
    for a rider without brakes.
    """

    kinetic: FloatArray
    time_s: FloatArray
    energy_j: FloatArray
    power_setting: FloatArray
    balance_j: FloatArray | None = None
    above_w: FloatArray | None = None
    below_w: FloatArray | None = None
    brake_setting: FloatArray | None = None


@dataclass(frozen=True)
class _Solution:
    """One solve on one mesh, in SI units (the W' and brake fields as in :class:`_Guess`).

    ``max_brake_force_n`` is ``B_max`` [N] (0 without brakes), and ``limit_mps`` the
    bound of the speed limit at the nodes [m/s] (``None`` without a limit).
    """

    distance_m: FloatArray
    speed_mps: FloatArray
    time_s: FloatArray
    energy_j: FloatArray
    power_setting: FloatArray
    multiplier: float
    iterations: int
    status: str
    balance_j: FloatArray | None = None
    above_w: FloatArray | None = None
    below_w: FloatArray | None = None
    brake_setting: FloatArray | None = None
    max_brake_force_n: float = 0.0
    limit_mps: FloatArray | None = None

    def on(self, mesh: FloatArray) -> _Guess:
        """The solution interpolated onto another mesh [m]: the start of the next solve."""
        x = self.distance_m
        middles = 0.5 * (mesh[1:] + mesh[:-1])
        inside = np.clip(np.searchsorted(x, middles) - 1, 0, self.power_setting.size - 1)
        return _Guess(
            np.interp(mesh, x, 0.5 * self.speed_mps**2),
            np.interp(mesh, x, self.time_s),
            np.interp(mesh, x, self.energy_j),
            self.power_setting[inside],
            None if self.balance_j is None else np.interp(mesh, x, self.balance_j),
            None if self.above_w is None else self.above_w[inside],
            None if self.below_w is None else self.below_w[inside],
            None if self.brake_setting is None else self.brake_setting[inside],
        )

    def braking(self) -> FloatArray:
        """The brake setting on each interval [-]: zeros for a rider without brakes."""
        return np.zeros_like(self.power_setting) if self.brake_setting is None else self.brake_setting


class _Transcription:
    """The nonlinear program of one problem, built for any mesh.

    The states are scaled by a time and an energy of the ride (the given target
    and a rough estimate of the other), the balance of W' by ``W'_0``, the power
    above and below ``CP`` by ``CP``, the brake force by ``B_max``, and the defects
    by the forces and rates they imply, so that all are of order one.
    """

    def __init__(self, problem: Problem, options: CollocationOptions) -> None:
        self.problem = problem
        self.options = options
        self.w_prime = problem.rider.has_w_prime
        self.brakes = problem.rider.has_brakes
        self.max_brake_force_n = problem.rider.max_brake_force_n
        self.guess_speed_mps = _guess_speed(problem)
        objective = problem.objective
        length = problem.course.length_m
        if objective.kind == "min-energy":
            inputs = problem.inputs(problem.course.distance_m)
            v = self.guess_speed_mps
            rolling = inputs.rolling_force_n + inputs.rolling_force_speed_slope_n_s_per_m * v
            self.time_scale_s = objective.target
            self.energy_scale_j = float(np.mean(inputs.drag_coefficient_kg_per_m * v**2 + rolling)) * length
        else:
            self.time_scale_s = length / self.guess_speed_mps
            self.energy_scale_j = min(objective.target, _sustainable_energy_j(problem, self.time_scale_s))
        self.interval = self._interval_function()

    @property
    def node_names(self) -> tuple[str, ...]:
        """The states at the nodes, in the order of the program's variables."""
        return ("e", "t", "w", "b") if self.w_prime else ("e", "t", "w")

    @property
    def control_names(self) -> tuple[str, ...]:
        """The controls on the intervals, in the order of the program's variables (after the states)."""
        return ("eta", *(("brake",) if self.brakes else ()), *(("a", "u") if self.w_prime else ()))

    def _interval_function(self) -> ca.Function:
        """The scaled defects of one interval: the trapezoidal rule for eqs. (8), (11), (10) and Skiba's."""
        problem = self.problem
        m = problem.rider.mass_kg
        length = problem.course.length_m
        e, t, w = ca.SX.sym("e", 2), ca.SX.sym("t", 2), ca.SX.sym("w", 2)
        eta, step = ca.SX.sym("eta"), ca.SX.sym("h")
        d, tail, cross = ca.SX.sym("d", 2), ca.SX.sym("wt", 2), ca.SX.sym("wn", 2)
        slope = ca.SX.sym("f1", 2)  # F_1 at the nodes [N s/m] (eq. 28)
        other = ca.SX.sym("c")  # mean F_0 plus the mean weight component [N]
        v = ca.sqrt(2.0 * e)
        relative = v - tail
        drag = d * ca.sqrt(relative**2 + cross**2 + _AIRSPEED_FLOOR_MPS**2) * relative
        resisting = 0.5 * (drag[0] + drag[1] + slope[0] * v[0] + slope[1] * v[1]) + other
        controls = [eta]
        if self.brakes:
            brake = ca.SX.sym("beta")
            resisting += brake * self.max_brake_force_n
            controls.append(brake)
        max_power = _max_power_function(problem)
        push = 0.5 * (max_power(v[0]) / v[0] + max_power(v[1]) / v[1])
        defects = [
            (m * (e[1] - e[0]) / step - eta * push + resisting) * length / self.energy_scale_j,
            ((t[1] - t[0]) / step - 0.5 * (1.0 / v[0] + 1.0 / v[1]) / self.time_scale_s) * length,
            ((w[1] - w[0]) / step - eta * push / self.energy_scale_j) * length,
        ]
        nodal = [e, t, w]
        if self.w_prime:
            cp, w0 = _critical_power(problem)
            b, above, below = ca.SX.sym("b", 2), ca.SX.sym("a"), ca.SX.sym("u")
            power = 0.5 * (max_power(v[0]) + max_power(v[1]))
            rate = 0.5 * sum((-above + (1.0 - b[i]) * below) / v[i] for i in range(2)) * cp / w0
            defects += [(eta * power - cp) / cp - (above - below), ((b[1] - b[0]) / step - rate) * length]
            nodal, controls = [*nodal, b], [*controls, above, below]
        parameters = ca.vertcat(step, d, tail, cross, slope, other)
        return ca.Function("interval", [*nodal, *controls, parameters], [ca.vertcat(*defects)])

    def _parameters(self, mesh: FloatArray) -> FloatArray:
        """The inputs of the intervals of ``mesh`` [m], one column each, in the order of :meth:`_interval_function`."""
        problem = self.problem
        inputs = problem.inputs(mesh)
        step = np.diff(mesh)
        other = 0.5 * (inputs.rolling_force_n[1:] + inputs.rolling_force_n[:-1]) + (
            problem.rider.mass_kg * problem.gravity_mps2 * np.diff(inputs.elevation_m) / step
        )
        slope = np.broadcast_to(inputs.rolling_force_speed_slope_n_s_per_m, mesh.shape)
        nodal = (inputs.drag_coefficient_kg_per_m, inputs.wind_tail_mps, inputs.wind_cross_mps, slope)
        return np.vstack([step, *[row for a in nodal for row in (a[:-1], a[1:])], other])

    def solve(self, mesh: FloatArray, guess: _Guess | None) -> _Solution:
        """Solve the program on ``mesh`` [m] from ``guess``, or from a constant speed.

        Raises
        ------
        InfeasibleError, SolverError
            If IPOPT stops without a solution (see :func:`_failure`).
        """
        problem = self.problem
        objective = problem.objective
        n = mesh.size - 1
        limit = _limit_bound_mps(problem, mesh)
        start = guess if guess is not None else self._constant_speed_guess(mesh)
        blocks = self._blocks(n, start, limit)
        variables = {name: ca.MX.sym(name, size) for name, size, *_ in blocks}

        def ends(z: ca.MX) -> ca.MX:
            return ca.horzcat(z[:-1], z[1:]).T

        defects = self.interval.map(n)(
            *[ends(variables[name]) for name in self.node_names],
            *[variables[name].T for name in self.control_names],
            self._parameters(mesh),
        )
        t, w = variables["t"], variables["w"]
        cost = w[-1] if objective.kind == "min-energy" else t[-1]
        if self.brakes:  # the brakes' work, scaled like W
            cost += _BRAKE_WEIGHT * ca.dot(variables["brake"], np.diff(mesh)) * self.max_brake_force_n / (
                self.energy_scale_j
            )
        constraints = [ca.vec(defects)]
        lower_g, upper_g = [np.zeros(defects.numel())], [np.zeros(defects.numel())]
        if objective.kind == "min-energy":  # t(B) = t_B
            constraints.append(t[-1])
            lower_g.append(np.ones(1))
            upper_g.append(np.ones(1))
        elif np.isfinite(objective.target):  # W(B) <= E_B
            constraints.append(w[-1])
            lower_g.append(np.full(1, -np.inf))
            upper_g.append(np.ones(1))
        settings: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": self.options.tolerance,
            "ipopt.max_iter": self.options.max_iterations,
        }
        left_s = remaining_s()
        if left_s is not None:  # a time budget in force (optivelo.budget): IPOPT runs in C, out of the timer's reach
            settings["ipopt.max_wall_time"] = max(left_s, 0.1)
        if guess is not None:  # start near the previous solution, and near the end of the barrier's path
            settings.update({"ipopt.mu_init": _WARM_BARRIER, "ipopt.bound_push": _WARM_BARRIER,
                             "ipopt.bound_frac": _WARM_BARRIER})
        solver = ca.nlpsol(
            "collocation",
            "ipopt",
            {"x": ca.vertcat(*variables.values()), "f": _COST_SCALE * cost, "g": ca.vertcat(*constraints)},
            settings,
        )
        lower, upper, x0 = (np.concatenate([block[k] for block in blocks]) for k in (2, 3, 4))
        result = solver(
            x0=np.clip(x0, lower, upper), lbx=lower, ubx=upper, lbg=np.concatenate(lower_g), ubg=np.concatenate(upper_g)
        )
        stats = solver.stats()
        status = str(stats["return_status"])
        if not stats["success"]:
            raise _failure(problem, status, self.options)
        z = np.asarray(result["x"], dtype=float).ravel()
        values = dict(zip(variables, np.split(z, np.cumsum([size for _, size, *_ in blocks])[:-1]), strict=True))
        # d(cost)/d(target) = -lam_g: lambda [W] (eq. 19), or lambda_2 = 1 / lambda [s/J] (eq. 26).
        multiplier = float(result["lam_g"][-1]) / _COST_SCALE if len(constraints) > 1 else 0.0
        if objective.kind == "min-energy":
            multiplier *= self.energy_scale_j / self.time_scale_s
        else:
            multiplier *= self.time_scale_s / self.energy_scale_j
        solution = _Solution(
            distance_m=mesh,
            speed_mps=np.sqrt(2.0 * values["e"]),
            time_s=values["t"] * self.time_scale_s,
            energy_j=values["w"] * self.energy_scale_j,
            power_setting=np.clip(values["eta"], 0.0, 1.0),
            multiplier=multiplier,
            iterations=int(stats["iter_count"]),
            status=status,
            brake_setting=np.clip(values["brake"], 0.0, 1.0) if self.brakes else None,
            max_brake_force_n=self.max_brake_force_n,
            limit_mps=limit,
        )
        if not self.w_prime:
            return solution
        cp, w0 = _critical_power(problem)
        return replace(solution, balance_j=values["b"] * w0, above_w=values["a"] * cp, below_w=values["u"] * cp)

    def _blocks(
        self, n: int, start: _Guess, limit_mps: FloatArray | None
    ) -> list[tuple[str, int, FloatArray, FloatArray, FloatArray]]:
        """The program's variables in order: name, size, lower and upper bounds, and start (all scaled).

        ``limit_mps`` bounds the speed at the inner nodes [m/s] (and the free end speed), if given.
        """
        problem = self.problem
        boundary = problem.boundary
        lower_e = np.full(n + 1, 0.5 * boundary.floor_mps**2)
        upper_e = 0.5 * np.full(n + 1, SPEED_CAP_MPS if limit_mps is None else np.minimum(limit_mps, SPEED_CAP_MPS))**2
        lower_e[0] = upper_e[0] = 0.5 * boundary.start_speed_mps**2
        if not problem.objective.free_end_speed:
            lower_e[-1] = upper_e[-1] = 0.5 * boundary.end_speed_mps**2
        free = np.full(n + 1, np.inf)
        free[0] = 0.0  # t(A) = W(A) = 0
        blocks = [
            ("e", n + 1, lower_e, upper_e, start.kinetic),
            ("t", n + 1, -free, free, start.time_s / self.time_scale_s),
            ("w", n + 1, -free, free, start.energy_j / self.energy_scale_j),
        ]
        controls = [("eta", n, np.zeros(n), np.ones(n), start.power_setting)]
        if self.brakes:
            braking = np.zeros(n) if start.brake_setting is None else start.brake_setting
            controls.append(("brake", n, np.zeros(n), np.ones(n), braking))
        if not self.w_prime:
            return [*blocks, *controls]
        assert start.balance_j is not None
        assert start.above_w is not None
        assert start.below_w is not None
        cp, w0 = _critical_power(problem)
        lower_b = np.zeros(n + 1)
        lower_b[0] = 1.0  # b(A) = 1: the rider starts fresh
        top = float(np.max(problem.rider.max_power(np.linspace(boundary.floor_mps, SPEED_CAP_MPS, 64))))
        return [
            *blocks,
            ("b", n + 1, lower_b, np.ones(n + 1), start.balance_j / w0),
            *controls,
            ("a", n, np.zeros(n), np.full(n, max(top - cp, 0.0) / cp), start.above_w / cp),
            ("u", n, np.zeros(n), np.ones(n), start.below_w / cp),
        ]

    def _constant_speed_guess(self, mesh: FloatArray) -> _Guess:
        """The guess speed everywhere between A and B (below the limit), and the power setting that would hold it."""
        problem = self.problem
        boundary = problem.boundary
        limit = _limit_bound_mps(problem, mesh)
        speed_nodes = np.full(mesh.shape, self.guess_speed_mps) if limit is None else np.minimum(
            self.guess_speed_mps, limit
        )
        kinetic = 0.5 * speed_nodes**2
        kinetic[0] = 0.5 * boundary.start_speed_mps**2
        if not problem.objective.free_end_speed:
            kinetic[-1] = 0.5 * boundary.end_speed_mps**2
        middles = problem.inputs(0.5 * (mesh[1:] + mesh[:-1]))
        speed = 0.5 * (speed_nodes[1:] + speed_nodes[:-1])
        max_power = problem.rider.max_power(speed)
        setting = np.clip(speed * problem.resistance_n(middles, speed) / max_power, 0.0, 1.0)
        fraction = (mesh - mesh[0]) / (mesh[-1] - mesh[0])
        guess = _Guess(kinetic, fraction * self.time_scale_s, fraction * self.energy_scale_j, setting)
        if self.brakes:
            guess = replace(guess, brake_setting=np.zeros(setting.shape))
        if not self.w_prime:
            return guess
        cp, w0 = _critical_power(problem)
        excess = setting * max_power - cp
        power = np.concatenate([excess[:1], 0.5 * (excess[1:] + excess[:-1]), excess[-1:]]) + cp
        balance = np.clip(problem.rider.w_prime_balance(guess.time_s, power), 0.0, w0)
        return replace(guess, balance_j=balance, above_w=np.maximum(excess, 0.0), below_w=np.maximum(-excess, 0.0))


def _limit_bound_mps(problem: Problem, mesh: FloatArray) -> FloatArray | None:
    """The speed limit's bound at the nodes of ``mesh`` [m]: the least of the limit there and at the adjacent middles.

    ``None`` [m/s] for a course without a speed limit.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return None
    middles = limit(0.5 * (mesh[1:] + mesh[:-1]))
    bound = limit(mesh)
    bound[:-1] = np.minimum(bound[:-1], middles)
    bound[1:] = np.minimum(bound[1:], middles)
    return bound


def _limit_ramp_ends(problem: Problem) -> FloatArray:
    """The ends of the stretches of the course grid where the speed limit ramps steeply [m]; none without a limit.

    A step in the limit is a ramp over one interval of the course grid, which a
    rider cannot follow: they brake onto the lower limit at its foot, a fraction of
    a metre before it flattens, or leave it at its top. Graded towards only the
    switching points of the previous solve, the mesh resolves that junction late:
    on the first, uniform mesh a ramp of 10 m lies inside one interval, its bound
    (the limit at the middles, :func:`_limit_bound_mps`) brakes the rider tens of
    metres early, and the junction moves by metres from one solve to the next,
    always where the mesh is coarse; the program's law that holds the limit
    (:func:`_run_segments`) then smooths the kink of the speed there over a step
    of half a metre, which needs more than ``B_max`` and misses the speed by
    0.014 m/s (Fig. 3 with 9 m/s from 10 to 20 km). The mesh is therefore graded
    towards the ends of every stretch where ``v_max^2 / 2`` changes faster than
    :data:`_STEEP_LIMIT_MPS2` from the first solve on.
    """
    limit = problem.course.speed_limit_mps
    if limit is None:
        return np.empty(0)
    x = problem.course.distance_m
    steep = np.abs(np.diff(0.5 * limit(x) ** 2) / np.diff(x)) > _STEEP_LIMIT_MPS2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], steep.astype(int), [0]])))
    return x[edges]


def _critical_power(problem: Problem) -> tuple[float, float]:
    """``CP`` [W] and ``W'_0`` [J] of the problem's rider."""
    rider = problem.rider
    assert rider.critical_power_w is not None
    assert rider.w_prime_j is not None
    return rider.critical_power_w, rider.w_prime_j


def _sustainable_energy_j(problem: Problem, time_s: float) -> float:
    """The most work a critical-power rider can do in ``time_s`` [s], ``CP t + W'_0`` [J]; ``inf`` for another."""
    if not problem.rider.has_w_prime:
        return np.inf
    cp, w0 = _critical_power(problem)
    return cp * time_s + w0


def _max_power_function(problem: Problem) -> Callable[[ca.SX], Any]:
    """``N(v)`` [W] for CasADi: the constant, or a cubic B-spline through samples of the rider's curve."""
    rider = problem.rider
    if not callable(rider.max_power_w):
        value = float(rider.max_power_w)
        return lambda speed: value
    samples = np.linspace(problem.boundary.floor_mps, SPEED_CAP_MPS, _POWER_CURVE_SAMPLES)
    return ca.interpolant("max_power", "bspline", [samples], rider.max_power(samples))


def _guess_speed(problem: Problem) -> float:
    """A constant speed [m/s] that roughly meets the target: the start of the first solve.

    For ``min-time`` the speed at which the work against the resistances matches the
    energy budget, or what the critical-power rider can sustain (``CP t + W'_0``), if less.
    """
    course = problem.course
    objective = problem.objective
    floor = problem.boundary.floor_mps
    if objective.kind == "min-energy":
        return float(np.clip(course.length_m / objective.target, floor, SPEED_CAP_MPS))
    grid = course.distance_m
    inputs = problem.inputs(grid)
    m = problem.rider.mass_kg
    boundary = problem.boundary
    end_speed = boundary.start_speed_mps if objective.free_end_speed else boundary.end_speed_mps
    fixed = m * problem.gravity_mps2 * (inputs.elevation_m[-1] - inputs.elevation_m[0]) + 0.5 * m * (
        end_speed**2 - boundary.start_speed_mps**2
    )

    def surplus(v: float) -> float:
        drag, rolling, _ = problem.forces(inputs, np.full(grid.shape, v))
        budget = min(objective.target, _sustainable_energy_j(problem, course.length_m / v))
        return float(trapezoid(drag + rolling, grid)) + fixed - budget

    if surplus(floor) >= 0.0:
        return floor
    if surplus(SPEED_CAP_MPS) <= 0.0:
        return SPEED_CAP_MPS
    return float(brentq(surplus, floor, SPEED_CAP_MPS, xtol=1e-6))


def _check_speed_limit(problem: Problem) -> None:
    """Refuse a speed limit a rider without brakes cannot keep to.

    (A limit below the floor, ``v_A`` or ``v_B`` is refused when the problem is
    built, :meth:`~optivelo.model.problem.Problem._check_limit_above_boundary_speeds`.)

    Raises
    ------
    InfeasibleError
        For a rider without brakes on a descent where even coasting from the floor
        at its top exceeds the limit (:func:`_unbraked_excess`).
    """
    limit = problem.course.speed_limit_mps
    if limit is None or problem.rider.has_brakes:
        return
    excess = _unbraked_excess(problem)
    if excess is not None:
        where_m, speed = excess
        raise InfeasibleError(
            f"without brakes the rider cannot keep to course.speed_limit_mps: even coasting from the floor "
            f"{format_speed(problem.boundary.floor_mps)} at the top of the descent, they reach {format_speed(speed)} "
            f"at {where_m:.0f} m, above the limit {format_speed(float(limit(where_m)))} there; give "
            "rider.brake_deceleration_mps2 (about 3 m/s^2 is firm braking) or raise the limit",
            limit=speed,
        )


def _check_unbraked_finish(problem: Problem) -> None:
    """Refuse ``v_B`` where a rider without brakes cannot slow to it (a descent into B).

    Coasting backwards from B at ``v_B`` gives the fastest speeds from which the
    rider can still slow to ``v_B`` without brakes (the upper border of the
    admissible domain); where it falls to the floor before A, no ride does.

    Raises
    ------
    InfeasibleError
        Naming ``boundary.end_speed_mps`` and the point where the border meets the floor.
    """
    if problem.rider.has_brakes or problem.objective.free_end_speed:
        return
    border = boundary_arc(problem, forward=False, power_setting=0.0)
    if border.stop_reason == "floor" and border.stop_m > problem.course.start_m:
        boundary = problem.boundary
        raise InfeasibleError(
            f"boundary.end_speed_mps = {boundary.end_speed_mps:g} m/s cannot be reached without brakes: to arrive "
            f"that slowly, coasting, the rider would have to be below the floor {format_speed(boundary.floor_mps)} "
            f"before {border.stop_m:.0f} m; give rider.brake_deceleration_mps2 (about 3 m/s^2 is firm braking) "
            "or raise the finishing speed",
            limit=border.stop_m,
        )


def _unbraked_excess(problem: Problem) -> tuple[float, float] | None:
    """Where a rider without brakes must exceed the speed limit: ``(distance [m], speed [m/s])``, or ``None``.

    On every stretch of the course grid where the resistance at the limit is
    negative (gravity alone would speed the rider up there), the rider coasts from
    the floor at its start: no ride is slower through the stretch, as pushing only
    adds speed and every ride keeps above the floor. Where even that ride exceeds
    the limit, no ride keeps to it.
    """
    limit = problem.course.speed_limit_mps
    assert limit is not None
    x = problem.course.distance_m
    inputs = problem.inputs(x)
    accelerating = problem.resistance_n(inputs, limit(x)) < 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], accelerating.astype(int), [0]])))
    for first, last in zip(edges[::2], edges[1::2], strict=True):
        start, end = int(max(first - 1, 0)), int(min(last, x.size - 1))
        if end <= start:
            continue
        grid = x[start : end + 1]
        _, _, _, _, states = integrate_state(
            problem, float(grid[0]), float(grid[-1]), [problem.boundary.floor_mps, 0.0, 0.0, 0.0, 0.0],
            lambda _x, _v: 0.0, floor_mps=0.5 * problem.boundary.floor_mps, t_eval=grid, rtol=INTEGRATION_RTOL,
        )
        over = np.flatnonzero(states[0] > limit(grid[: states.shape[1]]) + SPEED_TOLERANCE_MPS)
        if over.size:
            return float(grid[over[0]]), float(states[0][over[0]])
    return None


def _fastest_time_s(problem: Problem) -> float:
    """The fastest possible ride [s], at full power throughout (into ``v_B``, if imposed), ignoring W' and limits.

    With brakes, or a free finishing speed, this is full power from A to B, which
    no ride beats (with brakes it is a lower bound: the fastest ride brakes into ``v_B``).

    Raises
    ------
    InfeasibleError
        If full power does not carry the rider to B, or ``v_B`` cannot be reached.
    """
    if not problem.objective.free_end_speed and not problem.rider.has_brakes:
        return admissible_domain(problem).fastest_time_s()
    course = problem.course
    full_power = PowerProgram((ProgramSegment(course.start_m, course.end_m, course.distance_m[[0, -1]],
                                              np.ones(2)),))
    ride = simulate(problem, full_power, rtol=INTEGRATION_RTOL)
    if ride.stalled_at_m is not None:
        raise InfeasibleError(
            f"full power from the start cannot carry the rider to the finish (it stops at {ride.stalled_at_m:.0f} m)"
        )
    arrival, target = float(ride.speed_mps[-1]), problem.boundary.end_speed_mps
    if not problem.objective.free_end_speed and arrival < target * (1.0 - 1e-9):
        raise InfeasibleError(
            f"boundary.end_speed_mps = {target:g} m/s cannot be reached: full power from the start "
            f"arrives at {arrival:.3f} m/s ({format_speed(arrival)})",
            limit=arrival,
        )
    return float(ride.time_s[-1])


def _fastest_within_limit_s(problem: Problem) -> float:
    """A lower bound of the time [s] of any ride within the speed limit: at the lesser of it and full power from A.

    No ride is faster anywhere than full power from A all the way (solutions of
    the state equation do not cross) nor than the limit; the time at the lesser
    of the two is integrated by the trapezoidal rule on the course grid.
    """
    limit = problem.course.speed_limit_mps
    assert limit is not None
    x = problem.course.distance_m
    full = boundary_arc(problem, forward=True, power_setting=1.0).speed(x)
    speed = np.minimum(limit(x), np.where(np.isnan(full), np.inf, full))
    return float(trapezoid(1.0 / speed, x))


def _failure(problem: Problem, status: str, options: CollocationOptions) -> InfeasibleError | SolverError:
    """The error for an IPOPT run that ended without a solution: an infeasible target, or a solver failure."""
    objective = problem.objective
    try:
        fastest = _fastest_time_s(problem)
    except InfeasibleError as error:  # v_B cannot be reached at all
        return error
    if objective.kind == "min-energy" and objective.target < fastest:
        return InfeasibleError(
            f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than the "
            f"fastest possible ride of this course, {fastest:.3f} s ({format_duration(fastest)}) (IPOPT: {status})",
            limit=fastest,
        )
    if objective.kind == "min-energy" and problem.course.speed_limit_mps is not None:
        within = _fastest_within_limit_s(problem)
        if objective.target < within:
            return InfeasibleError(
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is shorter than "
                f"the fastest ride within the speed limit course.speed_limit_mps, at least {within:.3f} s "
                f"({format_duration(within)}) (IPOPT: {status})",
                limit=within,
            )
    if status in _INFEASIBLE_STATUSES:
        if objective.kind == "min-energy" and problem.rider.has_w_prime:
            return _fitness_failure(problem, status, options)
        if objective.kind == "min-energy":
            hint = (
                f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)}) is probably longer "
                "than the slowest ride that keeps above the floor: shorten it or lower boundary.min_speed_mps"
            )
            if not problem.rider.has_brakes:
                hint += " (without brakes the rider speeds up down every descent; rider.brake_deceleration_mps2 "
                hint += "lets them brake)"
        else:
            hint = (
                f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is probably less "
                "than the least energy that carries the rider to B at v_B: raise it"
            )
        if problem.course.speed_limit_mps is not None:
            hint += "; or the speed limit course.speed_limit_mps leaves no such ride: raise it"
        return InfeasibleError(f"IPOPT finds no admissible ride ({status}): {hint}")
    return SolverError(
        f"IPOPT stopped without a solution ({status}): try more intervals, a larger max_iterations "
        "or a looser tolerance in CollocationOptions, or the exact engine",
        status,
    )


def _fitness_failure(problem: Problem, status: str, options: CollocationOptions) -> InfeasibleError | SolverError:
    """The error for a time a critical-power rider finds no ride for: compared with their fastest ride."""
    objective = problem.objective
    cp, w0 = _critical_power(problem)
    rider = f"rider.critical_power_w = {cp:g} W and rider.w_prime_j = {w0:g} J"
    asked = f"objective.time_s = {objective.target:g} s ({format_duration(objective.target)})"
    fastest_problem = replace(problem, objective=Objective.min_time(free_end_speed=objective.free_end_speed))
    try:
        fastest = solve_collocation(fastest_problem, options).time_s
    except OptiveloError as error:
        return InfeasibleError(f"IPOPT finds no ride of {asked} for {rider} ({status}); nor the fastest ({error})")
    if objective.target < fastest:
        return InfeasibleError(
            f"{asked} is too short for {rider}: their fastest ride of this course keeping W'_bal >= 0 takes "
            f"{fastest:.1f} s ({format_duration(fastest)}) (IPOPT: {status})",
            limit=fastest,
        )
    return SolverError(
        f"IPOPT stopped without a solution ({status}) of {asked}, though {rider} can ride the course in "
        f"{fastest:.1f} s: try more intervals or a looser tolerance in CollocationOptions",
        status,
    )


def _interval_kinds(solution: _Solution) -> list[PhaseKind]:
    """The kind of control on each interval: at the speed limit, braking, or by its power setting [-].

    An interval is at the limit when the speed is at both its nodes, or at one of
    them while the brakes are on: they brake the rider onto the limit (the mesh
    has no node where coasting reaches it) or release it.
    """
    braking = solution.braking()
    at_limit = np.zeros(braking.shape, dtype=bool)
    if solution.limit_mps is not None:
        near = solution.speed_mps >= solution.limit_mps - _LIMIT_TOLERANCE_MPS
        # at the limit throughout, or braking onto it or off it
        at_limit = (near[1:] & near[:-1]) | ((near[1:] | near[:-1]) & (braking > _BOUND_TOLERANCE))
    kinds: list[PhaseKind] = []
    for eta, beta, limited in zip(solution.power_setting, braking, at_limit, strict=True):
        if limited:
            kinds.append("limit")
        elif beta > _BOUND_TOLERANCE:
            kinds.append("brake")
        elif eta >= 1.0 - _BOUND_TOLERANCE:
            kinds.append("max-power")
        else:
            kinds.append("coast" if eta <= _BOUND_TOLERANCE else "cruise")
    return kinds


def _interval_labels(solution: _Solution) -> list[tuple[PhaseKind, int]]:
    """The kind of control on each interval and a side that cuts the program where the control may jump.

    For a critical-power rider the side is 1 above ``CP``, -1 below and 0 at
    ``CP`` (within :data:`_EXCESS_TOLERANCE_W`): the optimal power may jump where
    it crosses ``CP`` or where W' runs out, as the rate of Skiba's equation has a
    kink at ``CP``; the program must not smooth it there. At a speed limit the
    side is :data:`_BRAKING_SIDE` where the brakes hold the limit, so that the
    program never pushes and brakes at once. Braking, it is 1 at ``B_max`` and 0
    below, as where braking starts inside an interval.
    """
    kinds = _interval_kinds(solution)
    sides = np.zeros(len(kinds), dtype=int)
    if solution.above_w is not None and solution.below_w is not None:
        excess = solution.above_w - solution.below_w
        sides = np.where(excess > _EXCESS_TOLERANCE_W, 1, np.where(excess < -_EXCESS_TOLERANCE_W, -1, 0))
    braking = solution.braking()
    kind_of = np.array(kinds)
    sides = np.where((kind_of == "limit") & (braking > _BOUND_TOLERANCE), _BRAKING_SIDE, sides)
    sides = np.where(kind_of == "brake", (braking >= 1.0 - _BOUND_TOLERANCE).astype(int), sides)
    return list(zip(kinds, sides.tolist(), strict=True))


def _runs(labels: list[tuple[PhaseKind, int]]) -> list[tuple[tuple[PhaseKind, int], int, int]]:
    """Maximal runs of intervals of one label: ``(label, first interval, one past the last)``."""
    cuts = [0, *[k for k in range(1, len(labels)) if labels[k] != labels[k - 1]], len(labels)]
    return [(labels[i], i, j) for i, j in pairwise(cuts)]


def _switching_points(solution: _Solution) -> FloatArray:
    """Nodes where the kind of control changes [m] (not the side of ``CP``: the speed is smooth there)."""
    runs = _runs([(kind, 0) for kind in _interval_kinds(solution)])
    return solution.distance_m[[i for _, i, _ in runs[1:]]]


def _holding_force(problem: Problem, distance_m: FloatArray, speed_mps: FloatArray) -> Callable[[float], float]:
    """The net force that holds the speed of the samples, PCHIP in between: ``x [m] -> R + m v dv/dx`` [N].

    The state equation (8) solved for what the rider's push minus the brakes must
    be for the speed to follow ``v(x)`` exactly.
    """
    speed = Field.from_samples(distance_m, speed_mps)
    m = problem.rider.mass_kg

    def force(x: float) -> float:
        v = speed.at(x)
        return sum(problem.point_forces(x, v)) + m * v * speed.derivative_at(x)

    return force


def _smoothed(solution: _Solution, i: int, j: int) -> list[ProgramSegment]:
    """A critical-power rider's program on intervals ``i`` to ``j`` of a cruise (or at a limit): PCHIP of settings.

    The samples at the inner nodes are the means of the settings of the two
    intervals, those at the ends the settings of the first and last interval: a
    second-order approximation of the piecewise-constant control, like the
    trapezoidal rule itself. The first and last interval are pieces of their own:
    the control may jump between arcs on either side of ``CP``, inside the
    interval where one ends, and smoothing that interval's setting into its
    neighbour's would move the speed by some 0.05 m/s, and the balance of W',
    integrated from the power at the nodes, with it. The mesh is not graded
    towards these points (some 40 on a hilly 20 km), so between them the
    settings at the ends are extrapolated linearly from the last two intervals:
    the end value of the first or last interval would shift its mean by a
    quarter of the change from one interval to the next.
    """
    x, values = solution.distance_m, solution.power_setting
    pieces = [(i, i + 1), (i + 1, j - 1), (j - 1, j)] if j - i >= 3 else [(i, j)]
    segments = []
    for a, b in pieces:
        inner = values[a:b]
        first, last = inner[:1], inner[-1:]
        if inner.size >= 2:
            first, last = 1.5 * first - 0.5 * inner[1:2], 1.5 * last - 0.5 * inner[-2:-1]
        samples = np.clip(np.concatenate([first, 0.5 * (inner[1:] + inner[:-1]), last]), 0.0, 1.0)
        segments.append(ProgramSegment(float(x[a]), float(x[b]), x[a : b + 1], samples))
    return segments


def _run_segments(
    problem: Problem, solution: _Solution, label: tuple[PhaseKind, int], i: int, j: int
) -> list[ProgramSegment]:
    """The program on intervals ``i`` to ``j`` of one label (see :func:`_program`)."""
    x, kind = solution.distance_m, label[0]
    nodes = x[i : j + 1]
    if kind in ("max-power", "coast"):
        constant = np.full(nodes.size, 1.0 if kind == "max-power" else 0.0)
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, constant)]
    max_brake = solution.max_brake_force_n
    if kind == "brake" and np.all(solution.braking()[i:j] >= 1.0 - _BOUND_TOLERANCE):
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, np.zeros(nodes.size),
                               brake_force_n=np.full(nodes.size, max_brake))]
    force = _holding_force(problem, nodes, solution.speed_mps[i : j + 1])

    def brake(s: float) -> float:
        return min(max(-force(s), 0.0), max_brake)

    if kind == "brake" or (label == ("limit", _BRAKING_SIDE) and solution.above_w is not None):
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, np.zeros(nodes.size),
                               brake_force_n=np.array([brake(s) for s in nodes.tolist()]), brake_function=brake)]
    if solution.above_w is not None:
        return _smoothed(solution, i, j)
    rider = problem.rider
    speed = Field.from_samples(nodes, solution.speed_mps[i : j + 1])

    def setting(s: float) -> float:
        v = speed.at(s)
        return min(max(force(s) * v / rider.max_power_at(v), 0.0), 1.0)

    samples = np.array([setting(s) for s in nodes.tolist()])
    if kind == "limit" and max_brake > 0.0:  # held from both sides: push where the force is positive, else brake
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, samples, setting_function=setting,
                               brake_force_n=np.array([brake(s) for s in nodes.tolist()]), brake_function=brake)]
    return [ProgramSegment(float(x[i]), float(x[j]), nodes, samples, setting_function=setting)]


def _program(problem: Problem, solution: _Solution) -> tuple[tuple[Phase, ...], PowerProgram]:
    """The phases and the power program of a solution.

    On full power, coasting and braking at ``B_max`` the setting is exactly 1 or 0
    (and the brake force ``B_max``). Elsewhere -- a cruise, a speed limit, braking
    below ``B_max`` -- the program is the control law that holds the plan's speed,
    interpolated (PCHIP) between the nodes (:func:`_holding_force`): the setting
    ``eta = (R + m v v') v / N(v)``, or the brake force ``-(R + m v v')``, clipped
    to their bounds; at a speed limit, for a rider with brakes, both: the setting
    where the holding force is positive and the brake force where it is negative,
    on either side of the label, so that the speed is held wherever the sign of the
    force changes (on a descent that eases or steepens under the limit), not only
    where the solution's brake setting exceeds :data:`_BOUND_TOLERANCE`. The
    piecewise-constant settings of the intervals follow the grade only on average,
    and on a real course the grade changes within a few metres: a setting
    interpolated between intervals misses the power that a steep pitch needs, by
    some ``m g`` times the change of grade over the step.

    A label's side (:func:`_interval_labels`) starts a segment of its own, as the
    control may jump where it crosses ``CP`` or starts to brake at a limit. For a
    critical-power rider the setting on a cruise is interpolated between the
    intervals instead (:func:`_smoothed`): the balance of W' is integrated from the
    power at the nodes, which must keep the jumps at ``CP`` that the law smooths.
    """
    x = solution.distance_m
    phases: list[Phase] = []
    segments: list[ProgramSegment] = []
    for label, i, j in _runs(_interval_labels(solution)):
        kind = label[0]
        if phases and phases[-1].kind == kind:
            phases[-1] = Phase(kind, phases[-1].start_m, float(x[j]))
        else:
            phases.append(Phase(kind, float(x[i]), float(x[j])))
        segments.extend(_run_segments(problem, solution, label, i, j))
    return tuple(phases), PowerProgram(tuple(segments))


def _nodal(segments: tuple[ProgramSegment, ...], values: Callable[[ProgramSegment], FloatArray]) -> FloatArray:
    """Samples of the segments joined on the program's nodes (the first sample of each after the first dropped)."""
    return np.concatenate([values(segments[0]), *[values(s)[1:] for s in segments[1:]]])


def _brake_samples(segment: ProgramSegment) -> FloatArray:
    """The brake force at a segment's nodes [N]: zeros where it does not brake."""
    brake = segment.brake_force_n
    return np.zeros(segment.distance_m.shape) if brake is None else np.asarray(brake, dtype=float)


def _plan(problem: Problem, solution: _Solution, solves: list[dict[str, Any]], seconds: float) -> Plan:
    """Assemble the profile, phases and program of the last solve."""
    phases, program = _program(problem, solution)
    x, v = solution.distance_m, solution.speed_mps
    segments = program.segments
    setting = _nodal(segments, lambda segment: segment.power_setting)
    drag, rolling, _ = problem.forces(problem.inputs(x), v)
    step = np.diff(x)
    drag_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (drag[1:] + drag[:-1]))])
    rolling_work = np.concatenate([[0.0], np.cumsum(0.5 * step * (rolling[1:] + rolling[:-1]))])
    power = setting * problem.rider.max_power(v)
    table = np.vstack([x, v, solution.time_s, solution.energy_j, drag_work, rolling_work, power, setting])
    by_time = problem.objective.kind == "min-energy"
    solver: dict[str, Any] = {
        "method": "collocation",
        "seconds": seconds,
        "scheme": "trapezoidal",
        "intervals": int(step.size),
        "smallest_step_m": float(step.min()),
        "largest_step_m": float(step.max()),
        "ipopt_status": solution.status,
        "solves": solves,
    }
    if by_time or (np.isfinite(problem.objective.target) and solution.multiplier > 0.0):
        solver["lagrange_multiplier_w"] = solution.multiplier if by_time else 1.0 / solution.multiplier
    profile = profile_from_table(problem, table, _nodal(segments, _brake_samples))
    if solution.balance_j is not None and solution.above_w is not None and solution.below_w is not None:
        profile["w_prime_balance_j"] = _program_balance(problem, program, solution.time_s, v)
        _, w0 = _critical_power(problem)
        charged = np.minimum(solution.balance_j[1:], solution.balance_j[:-1]) > W_PRIME_RTOL * w0
        overlap = np.minimum(solution.above_w, solution.below_w)[charged]
        solver["w_prime"] = {
            "formulation": "power split above and below CP, both non-negative; no smoothing",
            # The program's b against Skiba's equation integrated exactly for the plan's power [J].
            "program_balance_error_j": float(np.max(np.abs(solution.balance_j - profile["w_prime_balance_j"]))),
            # Power both above and below CP on one interval where W' is left [W]: zero where the lifting is exact.
            "largest_overlap_w": float(overlap.max()) if overlap.size else 0.0,
        }
    return Plan(problem, float(solution.time_s[-1]), float(solution.energy_j[-1]), solution.multiplier,
                phases, profile, program, solver)


def _program_balance(problem: Problem, program: PowerProgram, time_s: FloatArray, speed_mps: FloatArray) -> FloatArray:
    """The balance of W' [J] at the program's nodes, for a ride of the given times [s] and speeds [m/s] there.

    Skiba's equation is integrated segment by segment, with the power
    ``eta N(v)`` linear in time between nodes (:meth:`~optivelo.model.rider.Rider.w_prime_balance`),
    so that the power may jump where one segment meets the next.
    """
    rider = problem.rider
    balance = np.empty(time_s.shape)
    balance[0] = rider.w_prime_j
    first = 0
    for segment in program.segments:
        last = first + segment.distance_m.size
        power = segment.power_setting * rider.max_power(speed_mps[first:last])
        balance[first:last] = rider.w_prime_balance(time_s[first:last], power, start_j=float(balance[first]))
        first = last - 1
    return balance


def _verify(plan: Plan) -> dict[str, float]:
    """Re-simulate the plan and check it (:func:`~optivelo.ride.verify.verify_plan`, then the balance of W').

    A free finishing speed is checked as the plan's own, and ``min-time`` for a
    critical-power rider against the energy the plan spends (a budget, not a
    target): ``verify_plan`` checks both against the problem.

    Raises
    ------
    VerificationError
        If the re-simulation disagrees, or its balance of W' falls below
        ``-W_PRIME_RTOL W'_0``.
    """
    problem = plan.problem
    checked = problem
    if problem.objective.free_end_speed:
        boundary = problem.boundary
        checked = replace(checked, boundary=Boundary(boundary.start_speed_mps, float(plan.profile["speed_mps"][-1]),
                                                     boundary.floor_mps))
    if problem.objective.kind == "min-time" and problem.rider.has_w_prime:
        checked = replace(checked, objective=Objective.min_time(plan.energy_j))
    report = verify_plan(replace(plan, problem=checked), time_rtol=TIME_RTOL, energy_rtol=ENERGY_RTOL,
                         speed_tolerance_mps=SPEED_TOLERANCE_MPS)
    if not problem.rider.has_w_prime:
        return report
    _, w0 = _critical_power(problem)
    ride = simulate(problem, plan.program, rtol=INTEGRATION_RTOL)
    balance = _program_balance(problem, plan.program, ride.time_s, ride.speed_mps)
    lowest = float(balance.min())
    if lowest < -W_PRIME_RTOL * w0:
        where = float(ride.distance_m[int(np.argmin(balance))])
        raise VerificationError(
            f"the re-simulated balance of W' falls to {lowest:.1f} J at {where:.0f} m "
            f"(tolerance {-W_PRIME_RTOL * w0:.1f} J, {W_PRIME_RTOL:g} of W'_0 = {w0:g} J)"
        )
    report["w_prime_balance_min_j"] = lowest
    report["w_prime_balance_error_j"] = float(np.max(np.abs(balance - plan.profile["w_prime_balance_j"])))
    return report


def solve_collocation(problem: Problem, options: CollocationOptions | None = None) -> Plan:
    """Solve Problem 1 or 2 by direct transcription and return the verified plan.

    Parameters
    ----------
    problem : Problem
        Course, rider, resistance, wind, boundary speeds and objective; with a
        critical-power rider, also the balance of W' (see the module).
    options : CollocationOptions, optional
        Mesh and solver settings; the defaults by default.

    Returns
    -------
    Plan
        Phases, profile and multiplier on the final mesh (with ``brake_force_n``
        and ``brake_work_j`` for a rider with brakes); re-simulated and checked
        by :func:`~optivelo.ride.verify.verify_plan` with :data:`TIME_RTOL`,
        :data:`ENERGY_RTOL` and :data:`SPEED_TOLERANCE_MPS` before it is returned,
        and, for a critical-power rider, the re-simulated balance of W' checked to
        stay above ``-W_PRIME_RTOL W'_0`` (the profile's ``w_prime_balance_j``).

    Raises
    ------
    InputError
        ``min-time`` with neither an energy nor a W' budget; a speed limit below
        the floor, ``v_A`` or ``v_B`` (naming ``course.speed_limit_mps``).
    InfeasibleError
        The target cannot be met: the time is shorter than the fastest possible
        ride (or than the critical-power rider's fastest, or the fastest within
        the speed limit) or longer than the floor allows, the energy is more than
        the fastest ride spends or too little to finish, or ``v_B`` cannot be
        reached; a rider without brakes cannot slow to ``v_B`` at the foot of a
        descent or keep to the speed limit down one.
    SolverError
        IPOPT stops without a solution for another reason; it carries IPOPT's
        return status.
    VerificationError
        The re-simulated plan disagrees with the solution beyond the tolerances,
        after up to :data:`MESH_REPAIRS` repairs of the mesh.
    """
    started = time.perf_counter()
    options = options or CollocationOptions()
    problem.objective.check_rider(problem.rider)
    check_slowest_time(problem)
    _check_speed_limit(problem)
    _check_unbraked_finish(problem)
    course = problem.course
    ends = np.concatenate([[course.start_m, course.end_m], _limit_ramp_ends(problem)])
    max_step = course.length_m / options.intervals
    if options.max_step_m is not None or problem.rider.has_w_prime:
        max_step = min(max_step, W_PRIME_MAX_STEP_M if options.max_step_m is None else options.max_step_m)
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
    spent = float(solution.energy_j[-1])
    if objective.kind == "min-time" and not problem.rider.has_w_prime and spent < objective.target * (1 - ENERGY_RTOL):
        raise InfeasibleError(
            f"objective.energy_j = {objective.target:g} J ({format_energy(objective.target)}) is more than the "
            f"fastest ride spends, {spent:.1f} J ({format_energy(spent)})",
            limit=spent,
        )
    plan = _verified_plan(transcription, solution, solves, started)
    plan.solver["seconds"] = time.perf_counter() - started
    return plan


def _verified_plan(
    transcription: _Transcription, solution: _Solution, solves: list[dict[str, Any]], started: float
) -> Plan:
    """The plan of a solution, verified; repaired (:func:`_repaired_mesh`) and solved again while it fails.

    Raises
    ------
    VerificationError
        If the plan still fails after :data:`MESH_REPAIRS` repairs, or fails where
        a repair cannot help (a stop, or a check that the repair does not make).
    """
    problem = transcription.problem
    plan = _plan(problem, solution, solves, time.perf_counter() - started)
    try:
        object.__setattr__(plan, "verification", _verify(plan))
    except VerificationError:
        for repair in range(1, MESH_REPAIRS + 1):
            mesh = _repaired_mesh(plan)
            if mesh is None:
                break
            solution = transcription.solve(mesh, solution.on(mesh))
            solves.append({"intervals": int(mesh.size - 1), "iterations": solution.iterations,
                           "status": solution.status, "repair": repair})
            plan = _plan(problem, solution, solves, time.perf_counter() - started)
        object.__setattr__(plan, "verification", _verify(plan))
    return plan


def _repaired_mesh(plan: Plan) -> FloatArray | None:
    """The plan's mesh refined where its re-simulation departs from it; ``None`` if it agrees within the tolerances.

    The checks are those of :func:`~optivelo.ride.verify.verify_plan` with the engine's
    tolerances: the time and energy at B and the speed at the nodes. For each
    that fails, every interval has a share of the failure in units of the
    tolerance -- the difference between the re-simulated and the planned time or
    energy over it, or for the speed the growth of the difference over it -- and
    refined are the intervals with the largest shares, all but those whose shares
    add up to at most :data:`_REPAIR_SHARE` (:func:`_largest_shares`).
    An interval is split at the points of the course grid inside it, where the
    course's data change their trend, or halved if there are none
    (:func:`_split`). A ride that stops is not repaired (``None``).
    """
    problem, profile = plan.problem, plan.profile
    ride = simulate(problem, plan.program, rtol=INTEGRATION_RTOL)
    if ride.stalled_at_m is not None:
        return None
    speed_error = ride.speed_mps - profile["speed_mps"]
    failures = [
        (np.diff(ride.time_s) - np.diff(profile["time_s"]), TIME_RTOL * plan.time_s),
        (np.diff(ride.energy_j) - np.diff(profile["energy_j"]), ENERGY_RTOL * max(plan.energy_j, 1.0)),
    ]
    marked = np.zeros(profile["distance_m"].size - 1, dtype=bool)
    for errors, tolerance in failures:
        if abs(float(np.sum(errors))) > tolerance:
            marked |= _largest_shares(np.abs(errors) / tolerance)
    if np.max(np.abs(speed_error)) > SPEED_TOLERANCE_MPS:
        marked |= _largest_shares(np.abs(np.diff(speed_error)) / SPEED_TOLERANCE_MPS)
    if not np.any(marked):
        return None
    return _split(profile["distance_m"], marked, problem.course.distance_m)


def _largest_shares(shares: FloatArray) -> NDArray[np.bool_]:
    """Which shares [-] to repair: all but the smallest, which together come to at most :data:`_REPAIR_SHARE`."""
    order = np.argsort(shares)
    kept = order[np.cumsum(shares[order]) <= _REPAIR_SHARE]
    marked = np.ones(shares.size, dtype=bool)
    marked[kept] = False
    return marked


def _split(mesh: FloatArray, marked: NDArray[np.bool_], grid: FloatArray) -> FloatArray:
    """``mesh`` [m] with the marked intervals split at the points of ``grid`` [m] inside them, or halved.

    Points of ``grid`` closer than a tenth of the interval to its ends are left
    out, so that no sliver of an interval remains.
    """
    start, end = mesh[:-1][marked], mesh[1:][marked]
    margin = 0.1 * (end - start)
    first = np.searchsorted(grid, start + margin, side="right")
    last = np.searchsorted(grid, end - margin, side="left")
    inside = [grid[i:j] for i, j in zip(first.tolist(), last.tolist(), strict=True)]
    halves = [np.array([0.5 * (a + b)]) for a, b, points in zip(start, end, inside, strict=True) if points.size == 0]
    return np.unique(np.concatenate([mesh, *inside, *halves]))
