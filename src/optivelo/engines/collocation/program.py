"""A collocation solution as phases and a power program: the control law re-simulated by the verification."""

from __future__ import annotations

from collections.abc import Callable
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.collocation.options import SPEED_TOLERANCE_MPS
from optivelo.engines.collocation.transcription import Solution
from optivelo.model.problem import Problem
from optivelo.ride.holding import holding_laws
from optivelo.ride.plan import Phase, PhaseKind
from optivelo.ride.simulate import PowerProgram, ProgramSegment

_BOUND_TOLERANCE = 1e-3
"""Power settings within this of 0 or 1 count as coasting or full power, and are set to it [-].

IPOPT's barrier leaves a control on its bound at about ``mu / z`` from it, where
``z``, the multiplier of the bound, is the discrete switching function; ``z``
vanishes at a switching point, so the last intervals of a full-power arc end a
few 1e-4 below 1.
"""
_LIMIT_TOLERANCE_MPS = 1e-4
"""An interval whose speed at both nodes is within this of the speed limit rides at the limit [m/s]."""
_SNAP_SHARE = 0.1
"""The share of :data:`SPEED_TOLERANCE_MPS` that setting a run's controls to their bound may move the speed by [-].

Beyond it the run is ridden at the controls the transcription optimised (:func:`_snapped_departure_mps`).
"""
_BRAKING_SIDE = 2
"""The side of an interval's label where the brakes hold the speed limit (see :func:`_interval_labels`)."""


def _interval_kinds(solution: Solution) -> list[PhaseKind]:
    """The kind of control on each interval (:func:`_kind_array`) as a list."""
    return _kind_array(solution).tolist()


def _kind_array(solution: Solution) -> NDArray[np.str_]:
    """The kind of control on each interval: at the speed limit, braking, or by its power setting [-].

    An interval is at the limit when the speed is at both its nodes, or at one of
    them while the brakes are on: they brake the rider onto the limit (the mesh
    has no node where coasting reaches it) or release it.
    """
    braking = solution.braking()
    eta = solution.power_setting
    at_limit = np.zeros(braking.shape, dtype=bool)
    if solution.limit_mps is not None:
        near = solution.speed_mps >= solution.limit_mps - _LIMIT_TOLERANCE_MPS
        # at the limit throughout, or braking onto it or off it
        at_limit = (near[1:] & near[:-1]) | ((near[1:] | near[:-1]) & (braking > _BOUND_TOLERANCE))
    conditions = [at_limit, braking > _BOUND_TOLERANCE, eta >= 1.0 - _BOUND_TOLERANCE, eta <= _BOUND_TOLERANCE]
    return np.select(conditions, ["limit", "brake", "max-power", "coast"], "cruise")


def fixed_intervals(solution: Solution) -> NDArray[np.bool_]:
    """Which intervals the program rides at their own control: full power, coasting, braking at ``B_max`` [-].

    Elsewhere (a cruise, a speed limit, gentler braking) the program is the law
    that holds the plan's speed (:func:`build_program`); for a critical-power
    rider every interval is ridden at its own controls (:func:`_stepwise`).
    """
    if solution.above_w is not None:
        return np.ones(solution.power_setting.shape, dtype=bool)
    kinds = _kind_array(solution)
    full_brake = solution.braking() >= 1.0 - _BOUND_TOLERANCE
    return (kinds == "max-power") | (kinds == "coast") | ((kinds == "brake") & full_brake)


def _interval_labels(solution: Solution) -> list[tuple[PhaseKind, int]]:
    """The kind of control on each interval and a side that cuts the program where the control may jump.

    At a speed limit the side is :data:`_BRAKING_SIDE` where the brakes hold the
    limit, so that the program never pushes and brakes at once. Braking, it is 1
    at ``B_max`` and 0 below, as where braking starts inside an interval. Else it
    is 0. (A critical-power rider's program has a segment per interval wherever
    its control is not fixed, :func:`_stepwise`: its runs need no other cut.)
    """
    kind_of = _kind_array(solution)
    kinds: list[PhaseKind] = kind_of.tolist()
    sides = np.zeros(len(kinds), dtype=int)
    braking = solution.braking()
    sides = np.where((kind_of == "limit") & (braking > _BOUND_TOLERANCE), _BRAKING_SIDE, sides)
    sides = np.where(kind_of == "brake", (braking >= 1.0 - _BOUND_TOLERANCE).astype(int), sides)
    return list(zip(kinds, sides.tolist(), strict=True))


def _runs(labels: list[tuple[PhaseKind, int]]) -> list[tuple[tuple[PhaseKind, int], int, int]]:
    """Maximal runs of intervals of one label: ``(label, first interval, one past the last)``."""
    cuts = [0, *[k for k in range(1, len(labels)) if labels[k] != labels[k - 1]], len(labels)]
    return [(labels[i], i, j) for i, j in pairwise(cuts)]


def switching_points(solution: Solution) -> FloatArray:
    """Nodes where the kind of control changes [m] (not the side of ``CP``: the speed is smooth there)."""
    runs = _runs([(kind, 0) for kind in _interval_kinds(solution)])
    return solution.distance_m[[i for _, i, _ in runs[1:]]]


def switch_estimates(solution: Solution) -> FloatArray:
    """Where inside its interval each change of the kind of control lies [m], from the interval's mixed control.

    At a switch between two arcs the control of the interval that holds it is
    a mix of theirs, ``u_k = f u_left + (1 - f) u_right`` with ``u = eta - beta``
    (the power setting less the brake setting) and ``f`` the share of the
    interval on the left arc: the switch is at ``x_k + f (x_{k+1} - x_k)``.
    """
    x = solution.distance_m
    control = solution.power_setting - solution.braking()
    estimates = []
    for _, i, _ in _runs([(kind, 0) for kind in _interval_kinds(solution)])[1:]:
        k = i if 0 < i < control.size - 1 else min(max(i, 1), control.size - 2)
        left, right = control[k - 1], control[k + 1]
        share = 0.5 if abs(left - right) < 1e-9 else float(np.clip((control[k] - right) / (left - right), 0.0, 1.0))
        estimates.append(x[k] + share * (x[k + 1] - x[k]))
    return np.array(estimates)


def _stepwise(solution: Solution, i: int, j: int) -> list[ProgramSegment]:
    """A critical-power rider's program on intervals ``i`` to ``j``: each interval a segment at its own controls.

    The program is the one the transcription optimised, the same law on the same
    pieces: on each interval the power setting ``eta_k`` and the brake force
    ``beta_k B_max`` are constant, the power ``eta_k N`` above or below ``CP`` as
    Skiba's equation is integrated over it (:mod:`~optivelo.engines.collocation`).
    The re-simulation then differs from the plan only by the trapezoidal rule's
    error of the state equation (8) and of the time (11) over the interval. A law
    that holds the plan's speeds (as without W') or settings interpolated between
    the intervals are other controls: where the speed follows the grade (at ``CP``)
    or holds through a corner, their rides drift from the plan's by the difference.
    Measured on the 41 km Edge 810 recording (issue 13's strong rider, 8,350
    intervals): settings interpolated (PCHIP) on cruises and the holding law at the
    speed limits missed the time by 0.48 s, the energy by 145 J and a speed by
    0.099 m/s; these controls by 0.0085 s, 2.6 J and 0.0042 m/s.
    """
    brake = solution.braking()[i:j] * solution.max_brake_force_n if solution.max_brake_force_n > 0.0 else None
    return list(ProgramSegment.per_interval(solution.distance_m[i : j + 1], solution.power_setting[i:j], brake))


def _net_push_n(problem: Problem, solution: Solution, i: int, j: int) -> tuple[FloatArray, FloatArray]:
    """On intervals ``i`` to ``j``: the net force of the controls ``eta_k N / v - beta_k B_max`` and ``N / v`` [N].

    ``N / v`` as the trapezoidal rule averages it over each interval (the transcription's push).
    """
    v = solution.speed_mps[i : j + 1]
    nodes = problem.rider.max_power(v) / v
    push = 0.5 * (nodes[1:] + nodes[:-1])
    return solution.power_setting[i:j] * push - solution.braking()[i:j] * solution.max_brake_force_n, push


def _snapped_departure_mps(problem: Problem, solution: Solution, i: int, j: int, bound: float) -> float:
    """How far riding intervals ``i`` to ``j`` at the setting ``bound`` without brakes may move the speed [m/s].

    The force left out on interval ``k`` is ``|eta_k N / v - beta_k B_max - bound N / v|``
    (:func:`_net_push_n`); by (8), ``m v dv/dx = F``, it moves the speed by at most
    ``sum_k F_k h_k / (m v_k)`` along the run, undamped by the drag (an upper bound).

    Settings within :data:`_BOUND_TOLERANCE` of a bound are mostly the barrier's
    distance from it, near a switch, over a few short intervals; but on a long,
    gentle descent where coasting nearly holds the cruise speed the optimum is a
    cruise at a power of a few tenths of a watt, which the classification calls
    coasting. Measured on the 41 km Edge 810 recording (issue 13's rider, 80 kg,
    ``N`` 900 W, 1:30:15): 66 intervals from 34,064 to 34,547 m at ``eta`` 5e-4 to
    6.5e-4 (0.5 W); ridden at 0 the re-simulation fell 0.022 m/s below the plan
    (this bound 0.050 m/s) and spent 29 J less, on every mesh the repairs tried
    (9,915 to 23,733 intervals), and the plan was refused. The largest bound of
    the other runs there was 5e-4 m/s, and 7e-4 m/s at 1:30:00.
    """
    net, push = _net_push_n(problem, solution, i, j)
    x, v = solution.distance_m[i : j + 1], solution.speed_mps[i : j + 1]
    speed = 0.5 * (v[1:] + v[:-1])
    return float(np.sum(np.abs(net - bound * push) * np.diff(x) / (problem.rider.mass_kg * speed)))


def _fixed_segments(problem: Problem, solution: Solution, kind: PhaseKind, i: int, j: int) -> list[ProgramSegment]:
    """The program on a run of full power or coasting, intervals ``i`` to ``j``.

    At the bound (1 or 0, no brakes) where that moves the speed by at most
    :data:`_SNAP_SHARE` of :data:`SPEED_TOLERANCE_MPS` (:func:`_snapped_departure_mps`);
    else the controls the transcription optimised, each interval a segment of its
    own: the same law on the same pieces, so that the re-simulation differs from
    the plan only by the trapezoidal rule's error, which the mesh repairs reduce.
    The net force of an interval's setting and brake (:func:`_net_push_n`) is its
    setting where it pushes and its brake force where it brakes, never both.
    """
    x = solution.distance_m
    bound = 1.0 if kind == "max-power" else 0.0
    if _snapped_departure_mps(problem, solution, i, j, bound) <= _SNAP_SHARE * SPEED_TOLERANCE_MPS:
        nodes = x[i : j + 1]
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, np.full(nodes.size, bound))]
    return _own_controls(problem, solution, i, j)


def _own_controls(problem: Problem, solution: Solution, i: int, j: int) -> list[ProgramSegment]:
    """Intervals ``i`` to ``j``, each a segment at its own net force (:func:`_net_push_n`); none if ``j <= i``."""
    if j <= i:
        return []
    net, push = _net_push_n(problem, solution, i, j)
    brakes = np.maximum(-net, 0.0) if solution.max_brake_force_n > 0.0 else None
    return list(ProgramSegment.per_interval(solution.distance_m[i : j + 1], np.clip(net / push, 0.0, 1.0), brakes))


def _run_segments(
    problem: Problem, solution: Solution, label: tuple[PhaseKind, int], i: int, j: int, peel: tuple[int, int] = (0, 0)
) -> list[ProgramSegment]:
    """The program on intervals ``i`` to ``j`` of one label (see :func:`build_program`).

    ``peel`` says whether the run follows and whether it precedes a run of full power
    or coasting (1 if so). A cruise's first and last intervals next to such a run hold
    the switch between them, the transcription's setting there a mix of the two arcs'
    (:func:`switch_estimates`): the law that holds the PCHIP of the speeds cannot
    follow the kink of the speed at the switch (it asks for more than full power
    early in the interval, and is clipped), so those intervals are ridden at their own
    settings (:func:`_own_controls`). Measured on the 41 km Edge 810 recording
    (issue 13's rider, 80 kg, 900 W), at the switch from the launch's full power to
    the first cruise, [11.38, 11.67] m at ``eta`` 0.9976: the holding law fell 0.0105
    m/s behind the plan at 1:30:05 (a mesh repair and a third solve followed) and
    0.007 m/s in the other plans from 1:29:45 to 1:31:00; at the interval's own
    setting 0.0034-0.0037 m/s, with no repair.
    """
    x, kind = solution.distance_m, label[0]
    nodes = x[i : j + 1]
    if kind in ("max-power", "coast"):
        return _fixed_segments(problem, solution, kind, i, j)
    max_brake = solution.max_brake_force_n
    if kind == "brake" and np.all(solution.braking()[i:j] >= 1.0 - _BOUND_TOLERANCE):
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, np.zeros(nodes.size),
                               brake_force_n=np.full(nodes.size, max_brake))]
    if solution.above_w is not None:
        return _stepwise(solution, i, j)
    if kind == "cruise" and peel[0] + peel[1] > 0:
        first, last = i + peel[0], j - peel[1]
        if last - first < 1:
            return _own_controls(problem, solution, i, j)
        return [*_own_controls(problem, solution, i, first),
                *_run_segments(problem, solution, label, first, last),
                *_own_controls(problem, solution, last, j)]
    setting, brake = holding_laws(problem, nodes, solution.speed_mps[i : j + 1], max_brake)
    if kind == "brake":
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, np.zeros(nodes.size),
                               brake_force_n=brake.array(nodes), brake_function=brake)]
    samples = setting.array(nodes)
    if kind == "limit" and max_brake > 0.0:  # held from both sides: push where the force is positive, else brake
        return [ProgramSegment(float(x[i]), float(x[j]), nodes, samples, setting_function=setting,
                               brake_force_n=brake.array(nodes), brake_function=brake)]
    return [ProgramSegment(float(x[i]), float(x[j]), nodes, samples, setting_function=setting)]


def build_program(problem: Problem, solution: Solution) -> tuple[tuple[Phase, ...], PowerProgram]:
    """The phases and the power program of a solution.

    On full power, coasting and braking at ``B_max`` the setting is exactly 1 or 0
    (and the brake force ``B_max``), unless that would move the speed of a run of full
    power or coasting (:func:`_fixed_segments`: there its intervals' own controls);
    the interval of a switch between such a run and a cruise is ridden at its own
    setting too (:func:`_run_segments`).
    Elsewhere -- a cruise, a speed limit, braking below ``B_max`` -- the program is
    the control law that holds the plan's speed, interpolated (PCHIP) between the
    nodes (:func:`~optivelo.ride.holding.holding_laws`): the setting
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
    control may jump where the rider starts to brake at a limit. For a
    critical-power rider every interval that is not at a fixed control is a segment
    of its own at the interval's constant setting and brake force (:func:`_stepwise`):
    the controls the transcription optimised, under which Skiba's equation has the
    balance of the program's ``b`` (integrated exactly at constant power).
    """
    x = solution.distance_m
    phases: list[Phase] = []
    segments: list[ProgramSegment] = []
    runs = _runs(_interval_labels(solution))
    fixed = [label[0] in ("max-power", "coast") for label, _, _ in runs]
    for r, (label, i, j) in enumerate(runs):
        kind = label[0]
        if phases and phases[-1].kind == kind:
            phases[-1] = Phase(kind, phases[-1].start_m, float(x[j]))
        else:
            phases.append(Phase(kind, float(x[i]), float(x[j])))
        peel = (int(r > 0 and fixed[r - 1]), int(r + 1 < len(runs) and fixed[r + 1]))
        segments.extend(_run_segments(problem, solution, label, i, j, peel))
    return tuple(phases), PowerProgram(tuple(segments))


def nodal(segments: tuple[ProgramSegment, ...], values: Callable[[ProgramSegment], FloatArray]) -> FloatArray:
    """Samples of the segments joined on the program's nodes (the first sample of each after the first dropped)."""
    return np.concatenate([values(segments[0]), *[values(s)[1:] for s in segments[1:]]])


def brake_samples(segment: ProgramSegment) -> FloatArray:
    """The brake force at a segment's nodes [N]: zeros where it does not brake."""
    brake = segment.brake_force_n
    return np.zeros(segment.distance_m.shape) if brake is None else np.asarray(brake, dtype=float)


