"""The collocation engine's nonlinear program: states, controls, trapezoidal defects, one IPOPT solve on one mesh."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr
from dataclasses import dataclass, replace
from io import StringIO
from typing import Any

import casadi as ca
import numpy as np

from optivelo.arrays import FloatArray
from optivelo.brent import brentq
from optivelo.budget import raise_if_spent, remaining_s
from optivelo.engines.bounds import full_power_sweep
from optivelo.engines.collocation.options import CollocationOptions
from optivelo.model import dynamics
from optivelo.model.problem import CourseInputs, Problem
from optivelo.ride.arcs import SPEED_CAP_MPS

_COST_SCALE = 100.0
"""The cost is the scaled ``W(B)`` or ``t(B)`` times this [-]: the largest gradient IPOPT leaves unscaled
(``nlp_scaling_max_gradient``), so that the multipliers of the bounds on ``eta`` are as large as can be and
the barrier leaves the controls closest to their bounds."""
_WARM_BARRIER = 1e-6
"""IPOPT's initial barrier parameter and push from the bounds when it starts from a previous solution [-]
(about 20 iterations instead of 35).

The refined solve from the search solve (``SEARCH_TOLERANCE``) spends them in three barrier stages
(Edge 810 1:30:00, 9,955 intervals: 7 iterations at 1e-6, 14 at 1e-9, 8 at 1e-11; measured 2026-12-18).
Tried there, on 2015-10-13 (0:25:00) and garmin-edge-500 (3:30:00), against 29, 19 and 34: the
adaptive rule, quality-function oracle (23, 23, 54), probing (35, 26, 40), probing from 1e-9 (36, 28,
39), loqo (41, 28, 47); monotone from 1e-9 (34-48) or 1e-11 (45-82); ``barrier_tol_factor`` 100 to
1e4 (30-34); the search solve at 1e-10 and the refined one from 1e-8 to 1e-11 (37-79): the switches
and corners the refined mesh resolves change their controls' bounds, which blocks the steps of a
start near the end of the barrier's path (:data:`~optivelo.engines.collocation.warm.WARM_IPOPT`)."""
_COLD_BARRIER = 1e-3
"""IPOPT's initial barrier parameter from a constant-speed start, without W' [-] (its default 0.1 first drives
the controls to the middle of their bounds, and the cost far above the optimum)."""
_COLD_BARRIER_CEILING = 1.0
"""The most the adaptive rule may raise IPOPT's barrier parameter to in a cold solve without W' [-] (``mu_max``,
IPOPT's default 1e5).

From :data:`_COLD_BARRIER` the probing oracle first raised it to 10^1.6 (Edge 810 at 1:30:00), which drove the
controls towards the middle of their bounds and the cost to five times its optimum in the first two iterations.
Capped at 1, the search solve took (measured 2026-12-18, paired with IPOPT's default, in-process): Edge 810 at
1:30:00 28 iterations instead of 29, at 600 kJ 29 instead of 34 (the refined solve 29 instead of 28);
2015-10-13 at 0:25:00 25 instead of 26, at 150 kJ 24 instead of 25; garmin-edge-500 at 3:30:00 33 instead of 34;
fenix-5 at 0:01:10 17 instead of 22; the plans' energies and times the same to 1e-10. At 0.1: 28, 29, 21, 23,
42 and 15; at 1e-2 34 on Edge 810 at 1:30:00, at 1e-3 30; at 10: 32 at 600 kJ, 26 on 2015-10-13.
"""
_AIRSPEED_FLOOR_MPS = 1e-6
"""Added in quadrature to the airspeed [m/s], so that its derivative exists where the rider moves with the air."""
_POWER_CURVE_SAMPLES = 256
"""Samples of a speed-dependent ``N(v)`` from the floor to the speed cap, for its cubic B-spline [-]."""
_BLEND_STEPS = 8
"""Bisection steps of the W' cold start's share between CP's steady speed and the constant start [-]."""
_BRAKE_WEIGHT = 1e-6
"""Weight of the brakes' work in the cost, relative to the scaled cost [-] (see the module): it only breaks ties."""
_LINEAR_ALGEBRA: dict[str, Any] = {
    "ipopt.mumps_mem_percent": 50,
    "ipopt.mumps_pivot_order": 6,
    "ipopt.min_refinement_steps": 0,
}
"""IPOPT's options for its linear algebra (MUMPS), which take about a third off each iteration.

The program's KKT matrix is banded but for the row of the time or energy target, and
IPOPT factors it once per iteration (without W', no inertia correction: the ``lg(rg)``
column of ``print_level 5`` stays empty, cold and warm), so the time of an iteration is MUMPS's
on about four rows per interval (some 25 ms on 10,000 intervals, as much as on a banded
program without the dense row). Three settings cut it:

* ``mumps_mem_percent`` 50 instead of IPOPT's 1000: MUMPS allocates its estimated
  workspace plus that percentage at every factorization; at 1000 % the 67 MB on
  9,895 intervals lie above the C library's ceiling for reusing freed memory (32 MB),
  so that each factorization maps fresh pages and faults on them (45,000 page faults a
  solve, 6,000 at 50 %, where MUMPS allocates 11 MB and uses 9). Where the estimate
  falls short, MUMPS says so and IPOPT doubles the percentage and factors again.
* ``mumps_pivot_order`` 6 (QAMD, which sets dense rows apart) instead of IPOPT's
  automatic choice (METIS's nested dissection here), for the target's dense row.
* ``min_refinement_steps`` 0 instead of 1: no back solve of iterative refinement where
  the first solve's residual already meets ``residual_ratio_max`` (IPOPT refines where
  it does not).

Measured on issue 13's rider (1:30:00 on the 41 km Edge 810 recording, standing start),
IPOPT's CPU time, medians of 4 interleaved runs, OMP_NUM_THREADS=1, the machine loaded
(2 cores, load 4-5): the cold solve on 8,350 intervals 1.32 s -> 0.87 s (33 iterations
either way), the refined warm solve on 9,895 intervals 1.29 s -> 0.77 s (29 either way);
on the 92.6 km garmin-edge-500 recording at 3:30:00, 3.69 s -> 2.35 s (20,260 intervals,
37 iterations) and 4.67 s -> 2.93 s (29,329 intervals, 35 iterations); the energies equal
to 1e-14. The whole ``optivelo plan`` of issue 13 (current main, 5 paired runs): CPU
4.69 s -> 3.91 s, the two solves 1.15 s -> 0.74 s each, the plan's energy equal to 4e-16.
Each setting alone takes 12-20 % off. On a critical-power rider (CP 250 W, W' 20 kJ, the
same course and time) the ordering decides the iterations too: the first solve took 233
iterations (55 s) with IPOPT's settings, 309 with only the ordering METIS's (258 of them
with the Hessian regularized to correct the inertia MUMPS reported), 65 (5 s, 8 regularized)
with these. ``benchmarks/bench_fastest.py``: the same iterations, CPU 0.77-0.83 on 40 km.
Tried without a gain: the running time as a state (``t_k``, a defect per interval and
``t_N = T`` in place of the dense row: the same optimum in the same iterations, but 50 %
slower, its KKT matrix half as large again); MUMPS's scaling off (``mumps_scaling`` 0);
the other orderings (AMD, AMF, PORD, METIS); ``mumps_pivtol`` 0; ``mumps_mem_percent`` 5
to 20 (as 50); ``expand`` (SX functions: 5 s more to build the program, whose evaluations
take a tenth of IPOPT's time); ``fixed_variable_treatment make_parameter_nodual``.
"""


_INTERRUPT_WARNING = "KeyboardInterruptException"
"""What CasADi writes to the standard error when the budget's timer stops IPOPT, which it reports as an interrupt."""


@contextmanager
def _without_interrupt_warning() -> Iterator[None]:
    """Pass on what CasADi writes to the standard error over the body, except its warning of an interrupt.

    The budget's timer stops IPOPT through an interrupt that CasADi reports as a
    warning before the solve returns; the budget's own error (:func:`raise_if_spent`)
    then says what happened, so the warning would only be noise above it.
    """
    captured = StringIO()
    try:
        with redirect_stderr(captured):
            yield
    finally:
        kept = "".join(line for line in captured.getvalue().splitlines(keepends=True) if _INTERRUPT_WARNING not in line)
        if kept:  # write() alone: a stream put in place of sys.stderr (Sphinx-Gallery's) may have no writelines()
            sys.stderr.write(kept)


class IpoptStopError(Exception):
    """IPOPT stopped without a solution; ``status`` is its return status."""

    def __init__(self, status: str) -> None:
        super().__init__(status)
        self.status = status


@dataclass(frozen=True)
class Guess:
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
    duals: Duals | None = None


@dataclass(frozen=True)
class Duals:
    """IPOPT's multipliers of a solve per unit length of the mesh, for a warm start on another mesh.

    The multipliers of the scaled defects and of the bounds grow with the step of their interval (or,
    at a node, the mean of the steps either side): divided by it, they are samples of the costates
    and of the switching function, which carry over to another mesh.
    ``nodes`` maps a node block's name to its densities at the nodes, ``intervals`` an interval
    block's (and ``"defects"``, rows of the defects of each interval) to theirs on the intervals;
    ``target`` is the multiplier of the time or energy constraint (unscaled by length).
    """

    nodes: dict[str, FloatArray]
    intervals: dict[str, FloatArray]
    target: FloatArray


@dataclass(frozen=True)
class Solution:
    """One solve on one mesh, in SI units (the W' and brake fields as in :class:`Guess`).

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
    duals: Duals | None = None

    def on(self, mesh: FloatArray) -> Guess:
        """The solution interpolated onto another mesh [m]: the start of the next solve.

        Linear in the kinetic energy, the states miss the trapezoidal defects at nodes added inside
        an interval where the forces change across it: the refined solve of 1:30:00 on the 41 km
        Edge 810 recording starts with its scaled defects off by up to 2.0 (30 N: the standing
        start's ``N / v`` over the first 2 cm, crests inside 10 m steps), a re-plan by 1.3, against
        1e-10 on the old mesh. Re-solving the kinetic energy at the new nodes from the defects (least
        squares on each old interval) brought that to 0.087, in the same IPOPT iterations (29 and 41;
        19 and 27 on the 11.5 km 2015-10-13 recording; measured 2026-12-18): not what costs them
        (see :data:`~optivelo.engines.collocation.warm.WARM_IPOPT`).
        """
        x = self.distance_m
        middles = 0.5 * (mesh[1:] + mesh[:-1])
        inside = np.clip(np.searchsorted(x, middles) - 1, 0, self.power_setting.size - 1)
        return Guess(
            np.interp(mesh, x, 0.5 * self.speed_mps**2),
            np.interp(mesh, x, self.time_s),
            np.interp(mesh, x, self.energy_j),
            self.power_setting[inside],
            None if self.balance_j is None else np.interp(mesh, x, self.balance_j),
            None if self.above_w is None else self.above_w[inside],
            None if self.below_w is None else self.below_w[inside],
            None if self.brake_setting is None else self.brake_setting[inside],
            None if self.duals is None else Duals(
                {name: np.interp(mesh, x, values) for name, values in self.duals.nodes.items()},
                {name: values[inside] for name, values in self.duals.intervals.items()},
                self.duals.target,
            ),
        )

    def braking(self) -> FloatArray:
        """The brake setting on each interval [-]: zeros for a rider without brakes."""
        return np.zeros_like(self.power_setting) if self.brake_setting is None else self.brake_setting


class Transcription:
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
        self.split_row = not self.w_prime or callable(problem.rider.max_power_w)
        """Whether the power setting ``eta`` is a variable of its own: always without W'. A critical-power rider's
        power ``eta N`` is ``CP (1 + a - u)`` with ``a`` and ``u`` its parts above and below ``CP`` (scaled by
        ``CP``); where ``N`` is constant, ``eta`` is that linear function of them (:meth:`_setting_of_split`), and
        the bounds of ``a`` and ``u`` (``[0, N / CP - 1]`` and ``[0, 1]``) hold it in ``[0, 1]``: neither the
        variable nor the row that ties it to them (a third of each interval's rows) is in the program. Where
        ``N`` depends on the speed, both are."""
        self.ipopt_settings: dict[str, Any] = {}
        """IPOPT options set over the engine's own (:mod:`~optivelo.engines.collocation.warm`'s re-plans)."""
        self.time_price_w: float | None = None
        """For ``min-energy``, where set: ``t(B)`` free (no time constraint), the cost ``W(B) + p t(B)`` with this
        price ``p`` [W] -- 0 for the least energy of any ride, ``p = lambda`` for Problem 1 at the time where its
        multiplier is ``lambda`` (:mod:`~optivelo.engines.collocation.least`); the target time only scales it."""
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
            self.energy_scale_j = min(objective.target, sustainable_energy_j(problem, self.time_scale_s))

    def _defects(self, variables: dict[str, ca.MX], mesh: FloatArray) -> tuple[ca.MX, ca.MX, ca.MX]:
        """The scaled defects of all intervals, interval by interval, and each interval's time [s] and work [J].

        The trapezoidal rule for (8) and Skiba's equation are the defects; the
        time (11) and the work (10) of each interval are explicit in the speeds
        and the setting (no states: their sums are the cost and the target).

        Built from whole vectors (one expression node per operation, not per
        interval), so that building the program and its derivatives costs little
        more on 10,000 intervals than on 100. The nodal terms (speed, drag, the
        push ``N / v``) are formed once per node and averaged over each interval.
        """
        problem = self.problem
        m = problem.rider.mass_kg
        length = problem.course.length_m
        inputs = problem.inputs(mesh)
        step = ca.DM(np.diff(mesh))
        e = variables["e"]
        v = ca.sqrt(2.0 * e)
        tail = ca.DM(np.broadcast_to(inputs.wind_tail_mps, mesh.shape))
        # the cross wind with the airspeed floor under the root: a smooth drag law where the rider moves with the air
        cross = ca.DM(np.hypot(np.broadcast_to(inputs.wind_cross_mps, mesh.shape), _AIRSPEED_FLOOR_MPS))
        d = ca.DM(np.broadcast_to(inputs.drag_coefficient_kg_per_m, mesh.shape))
        slope = ca.DM(np.broadcast_to(inputs.rolling_force_speed_slope_n_s_per_m, mesh.shape))
        nodal_force = dynamics.drag_force_n(d, v, tail, cross) + dynamics.rolling_resistance_n(0.0, slope, v)
        other = 0.5 * (inputs.rolling_force_n[1:] + inputs.rolling_force_n[:-1]) + dynamics.weight_component_n(
            m, problem.gravity_mps2, np.diff(inputs.elevation_m) / np.diff(mesh)
        )
        resisting = 0.5 * (nodal_force[:-1] + nodal_force[1:]) + ca.DM(other)
        if self.brakes:
            resisting += variables["brake"] * self.max_brake_force_n
        power_nodes = self._max_power(v)
        push_nodes = power_nodes / v
        push = 0.5 * (push_nodes[:-1] + push_nodes[1:])
        eta = variables["eta"] if self.split_row else self._setting_of_split(variables["a"], variables["u"])
        defects = [(m * (e[1:] - e[:-1]) / step - eta * push + resisting) * (length / self.energy_scale_j)]
        interval_s = step * 0.5 * (1.0 / v[:-1] + 1.0 / v[1:])
        interval_j = step * eta * push
        if self.w_prime:
            cp, w0 = critical_power(problem)
            b, above, below = variables["b"], variables["a"], variables["u"]
            power = 0.5 * (power_nodes[:-1] + power_nodes[1:])
            # Skiba's equation integrated exactly over the interval at its constant power (above or below CP)
            drained = interval_s * (cp / w0)
            balance = 1.0 - (1.0 - b[:-1]) * ca.exp(-below * drained) - above * drained
            if self.split_row:
                defects.append((eta * power - cp) / cp - (above - below))
            defects.append((b[1:] - balance) / step * length)
        return ca.vec(ca.horzcat(*defects).T), interval_s, interval_j

    def _setting_of_split(self, above: Any, below: Any) -> Any:
        """The power setting ``eta = CP (1 + a - u) / N`` of the scaled power above and below ``CP`` [-].

        For a critical-power rider of constant maximal power ``N``, where the setting is not a
        variable of its own (:attr:`split_row` false): CasADi's expressions or numpy's arrays.
        """
        cp, _ = critical_power(self.problem)
        max_power_w = self.problem.rider.max_power_w
        assert not callable(max_power_w)
        return cp * (1.0 + above - below) / max_power_w

    def _max_power(self, speed: ca.MX) -> ca.MX:
        """``N(v)`` [W] at the nodes: the constant, or a cubic B-spline through samples of the rider's curve."""
        max_power = _max_power_function(self.problem)
        if isinstance(max_power, ca.Function):
            return max_power.map(speed.numel())(speed.T).T
        return max_power(speed) * ca.DM.ones(speed.numel())

    def solve(self, mesh: FloatArray, guess: Guess | None) -> Solution:
        """Solve the program on ``mesh`` [m] from ``guess``, or from a constant speed.

        Raises
        ------
        IpoptStopError
            If IPOPT stops without a solution (:class:`IpoptStopError`, which the engine explains).
        """
        problem = self.problem
        objective = problem.objective
        n = mesh.size - 1
        limit = limit_bound_mps(problem, mesh)
        start = guess if guess is not None else self._constant_speed_guess(mesh)
        blocks = self._blocks(n, start, limit)
        variables = {name: ca.MX.sym(name, size) for name, size, *_ in blocks}

        defects, interval_s, interval_j = self._defects(variables, mesh)
        total_t, total_w = ca.sum1(interval_s) / self.time_scale_s, ca.sum1(interval_j) / self.energy_scale_j
        cost = total_w if objective.kind == "min-energy" else total_t
        if objective.kind == "min-energy" and self.time_price_w:
            cost += self.time_price_w * total_t * self.time_scale_s / self.energy_scale_j
        if self.brakes:  # the brakes' work, scaled like W
            cost += _BRAKE_WEIGHT * ca.dot(variables["brake"], np.diff(mesh)) * self.max_brake_force_n / (
                self.energy_scale_j
            )
        constraints = [ca.vec(defects)]
        lower_g, upper_g = [np.zeros(defects.numel())], [np.zeros(defects.numel())]
        if objective.kind == "min-energy":
            if self.time_price_w is None:  # t(B) = t_B
                constraints.append(total_t)
                lower_g.append(np.ones(1))
                upper_g.append(np.ones(1))
        elif np.isfinite(objective.target):  # W(B) <= E_B
            constraints.append(total_w)
            lower_g.append(np.full(1, -np.inf))
            upper_g.append(np.ones(1))
        settings = self._settings(guess)
        duals = None if guess is None else guess.duals
        sizes = [size for _, size, *_ in blocks]
        rows = defects.numel() // n
        starts: dict[str, Any] = {}
        if duals is not None:  # IPOPT's multipliers too, from the previous solve's densities
            settings["ipopt.warm_start_init_point"] = "yes"
            starts["lam_x0"] = np.concatenate([
                duals.nodes[name] * _node_weights(mesh) if size == n + 1 else duals.intervals[name] * np.diff(mesh)
                for name, size in zip(variables, sizes, strict=True)
            ])  # fmt: skip
            defect_duals = (duals.intervals["defects"] * np.diff(mesh)[:, None]).ravel()
            target = np.zeros(len(constraints) - 1)  # none from a solve without the target's row (time_price_w)
            target[: duals.target.size] = duals.target[: target.size]
            starts["lam_g0"] = np.concatenate([defect_duals, target])
        solver = ca.nlpsol(
            "collocation",
            "ipopt",
            {"x": ca.vertcat(*variables.values()), "f": _COST_SCALE * cost, "g": ca.vertcat(*constraints)},
            settings,
        )
        lower, upper, x0 = (np.concatenate([block[k] for block in blocks]) for k in (2, 3, 4))
        bounds = {"lbx": lower, "ubx": upper, "lbg": np.concatenate(lower_g), "ubg": np.concatenate(upper_g)}
        with _without_interrupt_warning():
            result = solver(x0=np.clip(x0, lower, upper), **bounds, **starts)
        stats = solver.stats()
        status = str(stats["return_status"])
        if not stats["success"]:
            raise_if_spent()  # IPOPT out of wall time, or the budget's timer fired inside it
            raise IpoptStopError(status)
        z = np.asarray(result["x"], dtype=float).ravel()
        rides = ca.Function("rides", [ca.vertcat(*variables.values())], [interval_s, interval_j])
        times, works = (np.concatenate([[0.0], np.cumsum(np.asarray(r, dtype=float).ravel())]) for r in rides(z))
        values = dict(zip(variables, np.split(z, np.cumsum([size for _, size, *_ in blocks])[:-1]), strict=True))
        # d(cost)/d(target) = -lam_g: lambda [W] (eq. 19), or lambda_2 = 1 / lambda [s/J] (eq. 26).
        multiplier = float(result["lam_g"][-1]) / _COST_SCALE if len(constraints) > 1 else 0.0
        if objective.kind == "min-energy":
            multiplier *= self.energy_scale_j / self.time_scale_s
        else:
            multiplier *= self.time_scale_s / self.energy_scale_j
        solution = Solution(
            distance_m=mesh,
            speed_mps=np.sqrt(2.0 * values["e"]),
            time_s=times,
            energy_j=works,
            power_setting=np.clip(values["eta"] if self.split_row else self._setting_of_split(values["a"], values["u"]),
                                  0.0, 1.0),
            multiplier=multiplier,
            iterations=int(stats["iter_count"]),
            status=status,
            brake_setting=np.clip(values["brake"], 0.0, 1.0) if self.brakes else None,
            max_brake_force_n=self.max_brake_force_n,
            limit_mps=limit,
            duals=_duals(mesh, variables, sizes, np.asarray(result["lam_x"]).ravel(),
                         np.asarray(result["lam_g"]).ravel(), rows),
        )
        if not self.w_prime:
            return solution
        cp, w0 = critical_power(problem)
        return replace(solution, balance_j=values["b"] * w0, above_w=values["a"] * cp, below_w=values["u"] * cp)

    def _settings(self, guess: Guess | None) -> dict[str, Any]:
        """IPOPT's options for a solve from ``guess`` (a previous solution), or from a constant speed.

        Without W' the barrier parameter follows IPOPT's adaptive rule (Mehrotra's
        probing), from :data:`_COLD_BARRIER` when cold: 33 iterations instead of 51
        on a 41 km recording; and at most :data:`_COLD_BARRIER_CEILING`. The W' program, cold, follows the
        adaptive rule with the quality-function oracle from IPOPT's default start: on
        the fastest ride of issue 13's strong rider 41-47 iterations instead of 82
        (monotone rule) on a flat 10 km, 33 instead of 114 on a 6 km climb at 8 %, 74
        instead of 151 on the 41 km Edge 810 recording. Warm, both follow the monotone rule
        (from :data:`_WARM_BARRIER`), starting from the previous solve's multipliers
        too: the W' refined solve on 40 km of rolling hills took 53 iterations, against
        119 with the quality-function oracle (the probing oracle warm: 62-248 on 10 km);
        without W' the refined solve on the 92.6 km garmin-edge-500 recording (28,532
        intervals) took 38 instead of 53 with the probing oracle, and 35 with IPOPT's own
        warm-start pushes of the point and the multipliers at :data:`_WARM_BARRIER` too
        (IPOPT's default 1e-3); 27 instead of 34 on Edge 810 at 28 km/h.
        """
        settings: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": self.options.tolerance,
            "ipopt.max_iter": self.options.max_iterations,
            **_LINEAR_ALGEBRA,
        }
        left_s = remaining_s()
        if left_s is not None:  # a time budget in force (optivelo.budget): IPOPT runs in C, out of the timer's reach
            settings["ipopt.max_wall_time"] = max(left_s, 0.1)
        if guess is None:
            settings.update({"ipopt.mu_strategy": "adaptive", "ipopt.mu_oracle": "quality-function"} if self.w_prime
                            else {"ipopt.mu_strategy": "adaptive", "ipopt.mu_oracle": "probing",
                                  "ipopt.mu_init": _COLD_BARRIER, "ipopt.mu_max": _COLD_BARRIER_CEILING})
        else:  # start near the previous solution, and near the end of the barrier's path (the monotone rule)
            settings.update({"ipopt.mu_init": _WARM_BARRIER, "ipopt.bound_push": _WARM_BARRIER,
                             "ipopt.bound_frac": _WARM_BARRIER})
            if guess.duals is not None:  # IPOPT's own pushes of a warm start's point and multipliers (1e-3)
                settings.update({f"ipopt.warm_start_{name}": _WARM_BARRIER for name in
                                 ("bound_push", "bound_frac", "slack_bound_push", "slack_bound_frac",
                                  "mult_bound_push")})
        settings.update(self.ipopt_settings)
        return settings

    def _blocks(
        self, n: int, start: Guess, limit_mps: FloatArray | None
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
        blocks = [("e", n + 1, lower_e, upper_e, start.kinetic)]
        controls = [("eta", n, np.zeros(n), np.ones(n), start.power_setting)] if self.split_row else []
        if self.brakes:
            braking = np.zeros(n) if start.brake_setting is None else start.brake_setting
            controls.append(("brake", n, np.zeros(n), np.ones(n), braking))
        if not self.w_prime:
            return [*blocks, *controls]
        assert start.balance_j is not None
        assert start.above_w is not None
        assert start.below_w is not None
        cp, w0 = critical_power(problem)
        lower_b, upper_b = np.zeros(n + 1), np.ones(n + 1)
        lower_b[0] = upper_b[0] = problem.rider.w_prime_at_start_j / w0  # b(A): 1 fresh, less after a launch
        top = float(np.max(problem.rider.max_power(np.linspace(boundary.floor_mps, SPEED_CAP_MPS, 64))))
        return [
            *blocks,
            ("b", n + 1, lower_b, upper_b, start.balance_j / w0),
            *controls,
            ("a", n, np.zeros(n), np.full(n, max(top - cp, 0.0) / cp), start.above_w / cp),
            ("u", n, np.zeros(n), np.ones(n), start.below_w / cp),
        ]

    def _constant_speed_guess(self, mesh: FloatArray) -> Guess:
        """A guess that nearly meets the state equation: the guess speed, within reach from A and into B.

        The speed is the least of the guess speed, the speed limit, the
        full-power ride from A (:func:`~optivelo.engines.bounds.full_power_sweep`)
        and, into a fixed ``v_B`` below it, a gentle slowing (the resistance at the
        guess speed over the mass); the power setting of each interval is the one
        that rides that speed by the trapezoidal rule, clipped to [0, 1], and the
        time and energy follow from it.

        For a critical-power rider on a course where full power cannot hold that speed
        steadily on some pitch, the speed is taken between the speed ``CP`` holds
        steadily (:func:`_critical_speeds`) and that speed: ``v_CP + s (v - v_CP)`` with
        the largest share ``s`` in [0, 1] (bisection, :data:`_BLEND_STEPS`) whose guess
        keeps its balance of W' above 0 after A (``s = 0`` if none does); in any case
        it is made reachable by full power and the brakes (:func:`_ridable_speeds`),
        the brakes' setting the one that rides it. From the constant speed (55 km/h
        on korita part 1, grades to 26 %) the balance of W' fell to its bound and the
        speed missed (8) where the guess needs brakes, and IPOPT's first solve crawled
        (steps of 1e-3, the infeasibility 4e3 down 10 % in 60 iterations) for minutes.
        The full cap (``s = 0``) cost iterations on the rolling 40 km of
        ``benchmarks/bench_fastest.py`` (215 against 76 from the constant start, which
        does not plan korita); the share takes 174 there, and 114 against 134 on korita
        part 2 (part 1: 320 either way). Where full power holds the
        constant speed everywhere, the cap costs iterations (issue 13's rider, the
        first solve: 60 against 46 on a flat 10 km, 46 against 33 on 6 km at 8 %, 85
        against 70 on the 41 km Edge 810 recording), so it is left out there.
        """
        problem = self.problem
        boundary = problem.boundary
        limit = limit_bound_mps(problem, mesh)
        speed_nodes = np.full(mesh.shape, self.guess_speed_mps) if limit is None else np.minimum(
            self.guess_speed_mps, limit
        )
        sweep = full_power_sweep(problem)
        reach = np.interp(mesh, sweep.distance_m, sweep.speed_mps, right=boundary.floor_mps)
        speed_nodes = np.maximum(np.minimum(speed_nodes, reach), boundary.floor_mps)
        inputs = problem.inputs(mesh)
        if not self.w_prime:
            return self._guess_at(mesh, inputs, speed_nodes)
        if not np.any(_steady_speeds(problem, inputs, problem.rider.max_power) < speed_nodes):
            return self._guess_at(mesh, inputs, _ridable_speeds(problem, inputs, speed_nodes))
        critical = np.minimum(speed_nodes, _critical_speeds(problem, inputs))

        def blended(share: float) -> Guess:
            wanted = critical + share * (speed_nodes - critical)
            return self._guess_at(mesh, inputs, _ridable_speeds(problem, inputs, wanted))

        low, high = 0.0, 1.0
        guess = blended(low)
        for _ in range(_BLEND_STEPS):
            middle = 0.5 * (low + high)
            trial = blended(middle)
            if trial.balance_j is not None and np.min(trial.balance_j[1:]) > 0.0:
                low, guess = middle, trial
            else:
                high = middle
        return guess

    def _guess_at(self, mesh: FloatArray, inputs: CourseInputs, speed_nodes: FloatArray) -> Guess:
        """The guess that rides ``speed_nodes`` [m/s] on ``mesh``, slowing into a fixed ``v_B`` (see above)."""
        problem = self.problem
        boundary = problem.boundary
        m = problem.rider.mass_kg
        if not problem.objective.free_end_speed:
            slowing = max(float(np.mean(problem.resistance_n(inputs, speed_nodes))) / m, 0.05)
            into_b = np.sqrt(boundary.end_speed_mps**2 + 2.0 * slowing * (mesh[-1] - mesh))
            speed_nodes = np.minimum(speed_nodes, into_b)
        kinetic = 0.5 * speed_nodes**2
        kinetic[0] = 0.5 * boundary.start_speed_mps**2
        if not problem.objective.free_end_speed:
            kinetic[-1] = 0.5 * boundary.end_speed_mps**2
        speed_nodes = np.sqrt(2.0 * kinetic)
        step = np.diff(mesh)
        drag, rolling, _ = problem.forces(inputs, speed_nodes)
        resisting = 0.5 * ((drag + rolling)[1:] + (drag + rolling)[:-1])
        resisting += m * problem.gravity_mps2 * np.diff(inputs.elevation_m) / step
        push_nodes = problem.rider.max_power(speed_nodes) / speed_nodes
        push = 0.5 * (push_nodes[1:] + push_nodes[:-1])
        needed = (m * np.diff(kinetic) / step + resisting) / push
        setting = np.clip(needed, 0.0, 1.0)
        speed = 0.5 * (speed_nodes[1:] + speed_nodes[:-1])
        max_power = problem.rider.max_power(speed)
        elapsed = np.concatenate([[0.0], np.cumsum(step * 0.5 * (1.0 / speed_nodes[1:] + 1.0 / speed_nodes[:-1]))])
        work = np.concatenate([[0.0], np.cumsum(step * setting * push)])
        guess = Guess(kinetic, elapsed, work, setting)
        if self.brakes:
            braking = np.zeros(setting.shape)
            if self.w_prime:  # the brakes that ride the guess where it slows faster than coasting
                braking = np.clip(-needed * push / self.max_brake_force_n, 0.0, 1.0)
            guess = replace(guess, brake_setting=braking)
        if not self.w_prime:
            return guess
        cp, w0 = critical_power(problem)
        excess = setting * max_power - cp
        power = np.concatenate([excess[:1], 0.5 * (excess[1:] + excess[:-1]), excess[-1:]]) + cp
        balance = np.clip(problem.rider.w_prime_balance(guess.time_s, power), 0.0, w0)
        return replace(guess, balance_j=balance, above_w=np.maximum(excess, 0.0), below_w=np.maximum(-excess, 0.0))


def _critical_speeds(problem: Problem, inputs: CourseInputs) -> FloatArray:
    """The steady speed at ``CP`` at each node [m/s] (:func:`_steady_speeds`)."""
    cp, _ = critical_power(problem)
    return _steady_speeds(problem, inputs, lambda speed: np.full(speed.shape, cp))


def _steady_speeds(problem: Problem, inputs: CourseInputs, power_w: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """The steady speed at the power ``power_w(v)`` [W] at each node [m/s].

    By bisection between the floor and :data:`SPEED_CAP_MPS` (the cap where the power goes faster).
    """
    low = np.full(inputs.distance_m.shape, problem.boundary.floor_mps)
    high = np.full(inputs.distance_m.shape, SPEED_CAP_MPS)
    for _ in range(40):
        middle = 0.5 * (low + high)
        over = middle * problem.resistance_n(inputs, middle) > power_w(middle)
        high = np.where(over, middle, high)
        low = np.where(over, low, middle)
    return low


def _ridable_speeds(problem: Problem, inputs: CourseInputs, wanted_mps: FloatArray) -> FloatArray:
    """The highest speeds under ``wanted_mps`` [m/s] that full power can reach from ``v_A`` and the brakes obey.

    A forward pass caps each node's kinetic energy by full power's gain over the
    interval before it, a backward pass by the brakes' and the resistance's loss over the
    interval after it (both at the earlier node's speed): a start that nearly meets (8).
    """
    rider, boundary = problem.rider, problem.boundary
    m = rider.mass_kg
    x = inputs.distance_m
    step = (np.diff(x) / m).tolist()
    floor_mps = boundary.floor_mps
    floor = 0.5 * floor_mps**2
    # the resistance at the nodes by the formulas of point_resistance, on Python floats (two passes of 8,000 nodes)
    d, tail, cross, rolling, slope = (np.broadcast_to(np.asarray(column, dtype=float), x.shape).tolist() for column in (
        inputs.drag_coefficient_kg_per_m, inputs.wind_tail_mps, inputs.wind_cross_mps, inputs.rolling_force_n,
        inputs.rolling_force_speed_slope_n_s_per_m))  # fmt: skip
    weight = dynamics.weight_component_n(m, problem.gravity_mps2, inputs.grade).tolist()

    def resistance(i: int, v: float) -> float:
        return dynamics.drag_force_n(d[i], v, tail[i], cross[i]) + rolling[i] + slope[i] * v + weight[i]

    kinetic = (0.5 * wanted_mps**2).tolist()
    kinetic[0] = 0.5 * boundary.start_speed_mps**2
    for i, gain in enumerate(step):
        v = max(math.sqrt(2.0 * kinetic[i]), floor_mps)
        force = rider.max_power_at(v) / v - resistance(i, v)
        kinetic[i + 1] = max(min(kinetic[i + 1], kinetic[i] + gain * force), floor)
    brake = rider.max_brake_force_n
    for i in range(len(step) - 1, 0, -1):
        v = math.sqrt(2.0 * kinetic[i + 1])
        kinetic[i] = max(min(kinetic[i], kinetic[i + 1] + step[i] * (brake + resistance(i + 1, v))), floor)
    return np.sqrt(2.0 * np.array(kinetic))


def _node_weights(mesh: FloatArray) -> FloatArray:
    """The length that each node of ``mesh`` stands for [m]: half the steps either side."""
    step = np.diff(mesh)
    return 0.5 * (np.concatenate([[0.0], step]) + np.concatenate([step, [0.0]]))


def _duals(mesh: FloatArray, variables: dict[str, Any], sizes: list[int], lam_x: FloatArray, lam_g: FloatArray,
           rows: int) -> Duals:
    """IPOPT's multipliers per unit length (:class:`Duals`)."""
    n = mesh.size - 1
    step = np.diff(mesh)
    parts = np.split(lam_x, np.cumsum(sizes)[:-1])
    nodes = {name: part / _node_weights(mesh) for name, part, size in zip(variables, parts, sizes, strict=True)
             if size == n + 1}
    intervals = {name: part / step for name, part, size in zip(variables, parts, sizes, strict=True) if size == n}
    intervals["defects"] = lam_g[: n * rows].reshape(n, rows) / step[:, None]
    return Duals(nodes, intervals, lam_g[n * rows:])


def critical_power(problem: Problem) -> tuple[float, float]:
    """``CP`` [W] and ``W'_0`` [J] of the problem's rider."""
    rider = problem.rider
    assert rider.critical_power_w is not None
    assert rider.w_prime_j is not None
    return rider.critical_power_w, rider.w_prime_j


def sustainable_energy_j(problem: Problem, time_s: float) -> float:
    """The most work a critical-power rider can do in ``time_s`` [s], ``CP t + W'(A)`` [J]; ``inf`` for another."""
    if not problem.rider.has_w_prime:
        return np.inf
    cp, _ = critical_power(problem)
    return cp * time_s + problem.rider.w_prime_at_start_j


def _max_power_function(problem: Problem) -> Callable[[ca.MX], Any]:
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
        budget = min(objective.target, sustainable_energy_j(problem, course.length_m / v))
        return float(np.trapezoid(drag + rolling, grid)) + fixed - budget

    if surplus(floor) >= 0.0:
        return floor
    if surplus(SPEED_CAP_MPS) <= 0.0:
        return SPEED_CAP_MPS
    return brentq(surplus, floor, SPEED_CAP_MPS, xtol=1e-6)


def limit_bound_mps(problem: Problem, mesh: FloatArray) -> FloatArray | None:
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
