"""The engines' compiled integrator: Dormand-Prince 5(4) steps over cells whose inputs are known beforehand.

The state ``(v, t, E, W_D, W_F)`` (eqs. 8, 10, 11 and the work against drag and
rolling resistance) is advanced over a cell ``[a, a + h]`` (``h < 0`` backwards)
by one Dormand-Prince step, the inputs (:data:`~optivelo.model.kernels.INPUT_COLUMNS`)
having been evaluated on arrays at the six stage points ``a + c h`` of
:data:`STAGES`. The embedded fourth-order solution estimates the step's error; the
caller splits the cells whose error exceeds the tolerance. :func:`dopri_cells`
rides consecutive cells from an initial state and stops at a floor or a cap of the
speed; :func:`dopri_steps` takes independent steps (the state between the cells'
ends). :func:`law_cells` rides cells under a fixed law other than ``eta N(v)``: a
constant power, or the speed held with the brakes (:mod:`~optivelo.ride.fixed_laws`);
:func:`launch` starts such a ride from standing, in time.
This is not the verification's integrator (:mod:`~optivelo.ride.rk4_kernel`). A stage's ``N(v)`` is
:func:`~optivelo.model.kernels.max_power`'s, taken into this module's compiled code: its on-disk
cache is this file's, so a change there is seen here once this file changes too.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_inlined, compile_kernel, max_power, speed_rate
from optivelo.ride.cells import BAD_STAGE_SPLIT, MAX_SPLIT, SMALLEST_CELL_M

__all__ = [
    "DENSE_WEIGHTS",
    "LAUNCH_STEPS",
    "LAW_CONSTANT_POWER",
    "LAW_HOLD_SPEED",
    "LAW_SETTING",
    "STAGES",
    "TABLEAU",
    "dense",
    "dense_value",
    "dopri_cells",
    "dopri_steps",
    "launch",
    "law_cells",
    "split_coarse",
]

STAGES = (0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0)
"""The distinct stage points of a step, as fractions of its width [-] (the seventh is the end again)."""

_C = np.array(STAGES)
"""The stage points as an array, for the kernels."""

LAW_SETTING = 0
"""The law ``P = eta N(v)``, ``eta`` and the brake force from the inputs (the engines' arcs)."""
LAW_CONSTANT_POWER = 1
"""The law ``P = min(P_0, N(v))``, no brakes (a pacing baseline)."""
LAW_HOLD_SPEED = 2
"""The law holding the speed: ``P = max(R v, 0)``, ``B = max(-R, 0)`` (the constant-speed baseline)."""
LAUNCH_STEPS = 400
"""Steps of :func:`launch` from standing [-]: its time at 1 m/s within 1e-11 s of the Python launch's
(:func:`~optivelo.ride.simulate.integrate_state` in time at ``rtol = 1e-11``)."""

_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    ]
)
_B = np.array([35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0])
_E = np.array([71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0])
"""Dormand and Prince's coefficients: stages, fifth-order weights, and fifth minus fourth order."""
_D = np.array(
    [
        -12715105075.0 / 11282082432.0,
        0.0,
        87487479700.0 / 32700410799.0,
        -10690763975.0 / 1880347072.0,
        701980252875.0 / 199316789632.0,
        -1453857185.0 / 822651844.0,
        69997945.0 / 29380423.0,
    ]
)
"""The coefficients of the fourth-order continuous extension (Hairer, Norsett and Wanner's DOPRI5 ``CONTD5``)."""
TABLEAU = (_A, _B, _E)
"""The stages' coefficients, the fifth-order weights and the error weights, for other kernels of the same method."""
DENSE_WEIGHTS = _D
"""The continuous extension's weights of the stages' rates, for :func:`dense` written out elsewhere."""


@compile_inlined
def law_rate(
    speed: float,
    row: FloatArray,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
) -> tuple[float, float, float, float]:
    """``dv/dx`` [1/s], the rider's power [W], the drag and the rolling resistance [N] under a law at one point.

    ``law`` is :data:`LAW_SETTING` (``P = eta N(v)``, ``eta`` and the brake force
    ``B`` from the row), :data:`LAW_CONSTANT_POWER` (``P = min(power_w, N(v))``, no
    brakes) or :data:`LAW_HOLD_SPEED` (``P = max(R v, 0)`` and ``B = max(-R, 0)``:
    the speed held, ``dv/dx = 0``; eq. 13 for ``R``).
    """
    if law == LAW_HOLD_SPEED:
        _, drag, rolling = speed_rate(speed, row, mass_kg, 0.0)
        resistance = drag + rolling + row[5]
        power = max(resistance * speed, 0.0)
        brake = max(-resistance, 0.0)
        rate = (power / speed - drag - rolling - row[5] - brake) / (mass_kg * speed)
        return rate, power, drag, rolling
    most = max_power(speed, knots, coefficients)
    power = row[6] * most if law == LAW_SETTING else min(power_w, most)
    rate, drag, rolling = speed_rate(speed, row, mass_kg, power)
    return rate, power, drag, rolling


@compile_inlined
def law_stages(
    v: float,
    h: float,
    rows: FloatArray,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    k: FloatArray,
) -> bool:
    """The rates of ``(v, t, E, W_D, W_F)`` at the seven stages of a step of width ``h`` [m] from ``v``, into ``k``.

    ``k`` has shape ``(7, 5)``; the law as in :func:`law_rate`. ``False`` when a
    stage's speed is not positive (the cell is too wide; ``k`` is then zero). Taken into
    its callers' loops, as :func:`law_rate` into it (``inline="always"``): the arcs' cells
    of Fig. 3, 561 a solve, 249 -> 177 us.
    """
    for stage in range(7):
        speed = v
        for j in range(stage if stage < 6 else 6):
            coefficient = _A[stage, j] if stage < 6 else _B[j]
            speed += h * coefficient * k[j, 0]
        if not speed > 0.0:
            k[:, :] = 0.0
            return False
        row = rows[stage if stage < 6 else 5]
        rate, power, drag, rolling = law_rate(speed, row, mass_kg, knots, coefficients, law, power_w)
        k[stage, 0] = rate
        k[stage, 1] = 1.0 / speed
        k[stage, 2] = power / speed
        k[stage, 3] = drag
        k[stage, 4] = rolling
    return True


@compile_kernel
def dopri_step(
    v: float, h: float, rows: FloatArray, mass_kg: float, knots: FloatArray, coefficients: FloatArray
) -> tuple[FloatArray, FloatArray, bool, FloatArray]:
    """One step of width ``h`` [m] from speed ``v``: the increments of ``(v, t, E, W_D, W_F)`` and their errors.

    ``False`` in the third place when a stage's speed is not positive (the cell is too wide);
    last, the rates at the seven stages, shape ``(7, 5)``. The power is ``eta N(v)``
    (:data:`LAW_SETTING`).
    """
    k = np.zeros((7, 5))
    if not law_stages(v, h, rows, mass_kg, knots, coefficients, LAW_SETTING, 0.0, k):
        return np.zeros(5), np.zeros(5), False, k
    increment = np.zeros(5)
    error = np.zeros(5)
    for stage in range(7):
        increment += h * _B[stage] * k[stage]
        error += h * _E[stage] * k[stage]
    return increment, error, True, k


@compile_kernel
def dopri_cells(
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    start: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    floor_mps: float,
    cap_mps: float,
    rtol: float,
    atol: FloatArray,
    rates: FloatArray,
) -> tuple[FloatArray, FloatArray, int, int]:
    """Ride consecutive cells from the state ``start`` until the speed leaves ``[floor_mps, cap_mps]``.

    Parameters
    ----------
    widths_m : ndarray
        Signed cell widths [m], shape ``(n,)``.
    inputs : ndarray
        The inputs at the :data:`STAGES` of each cell, shape ``(n, 6, 8)``.
    mass_kg : float
        ``m`` [kg].
    start : ndarray
        ``(v, t, E, W_D, W_F)`` at the first cell's start.
    knots, coefficients : ndarray
        ``N(v)`` (see :func:`~optivelo.model.kernels.max_power`).
    floor_mps, cap_mps : float
        The speeds [m/s] that stop the ride.
    rtol : float
        Relative tolerance of each step [-].
    atol : ndarray
        Absolute tolerances of the five states.
    rates : ndarray
        Filled with the rates at the stages of each cell, shape ``(n, 7, 5)``, for :func:`dense`.

    Returns
    -------
    states : ndarray
        The state at the end of each cell, shape ``(n, 5)`` (undefined from the stop on).
    errors : ndarray
        Each step's error over its tolerance [-] (at most 1 is accurate enough).
    stop : int
        The cell where the ride stops, or -1.
    reason : int
        0 none, 1 below the floor, 2 above the cap, 3 a stage's speed not positive.
    """
    return _ride_cells(
        widths_m,
        inputs,
        mass_kg,
        start,
        knots,
        coefficients,
        LAW_SETTING,
        0.0,
        floor_mps,
        cap_mps,
        rtol,
        atol,
        rates,
        False,
    )


@compile_kernel
def law_cells(
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    start: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    floor_mps: float,
    cap_mps: float,
    rtol: float,
    atol: FloatArray,
    rates: FloatArray,
) -> tuple[FloatArray, FloatArray, int, int]:
    """Ride cells under a law (see :func:`law_rate`) until the speed falls through the floor or passes the cap.

    As :func:`dopri_cells`, with ``law`` and ``power_w`` [W]; a start below the
    floor rises through it (only a fall from at or above the floor stops the ride,
    as in :func:`~optivelo.ride.simulate.integrate_state`).
    """
    return _ride_cells(
        widths_m,
        inputs,
        mass_kg,
        start,
        knots,
        coefficients,
        law,
        power_w,
        floor_mps,
        cap_mps,
        rtol,
        atol,
        rates,
        True,
    )


@compile_kernel
def _ride_cells(
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    start: FloatArray,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    floor_mps: float,
    cap_mps: float,
    rtol: float,
    atol: FloatArray,
    rates: FloatArray,
    rising: bool,
) -> tuple[FloatArray, FloatArray, int, int]:
    """The loop of :func:`dopri_cells` and :func:`law_cells`; ``rising``: the floor stops only a fall through it."""
    n = widths_m.size
    states = np.zeros((n, 5))
    errors = np.zeros(n)
    state = start.copy()
    armed = not rising or start[0] >= floor_mps
    for i in range(n):
        h = widths_m[i]
        k = rates[i]
        if not law_stages(state[0], h, inputs[i], mass_kg, knots, coefficients, law, power_w, k):
            return states, errors, i, 3
        worst = 0.0
        for c in range(5):
            increment = 0.0
            error = 0.0
            for stage in range(7):
                increment += h * _B[stage] * k[stage, c]
                error += h * _E[stage] * k[stage, c]
            new = state[c] + increment
            scale = atol[c] + rtol * max(abs(state[c]), abs(new))
            worst = max(worst, abs(error) / scale)
            state[c] = new
            states[i, c] = new
        errors[i] = worst
        if state[0] < floor_mps and armed:
            return states, errors, i, 1
        armed = armed or state[0] >= floor_mps
        if state[0] > cap_mps:
            return states, errors, i, 2
    return states, errors, -1, 0


@compile_kernel
def dopri_steps(
    starts: FloatArray,
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
) -> FloatArray:
    """Independent steps: from each state ``starts[i]`` (shape ``(q, 5)``) over ``widths_m[i]``; the states reached."""
    q = widths_m.size
    ends = np.empty((q, 5))
    for i in range(q):
        increment, _, ok, _ = dopri_step(starts[i, 0], widths_m[i], inputs[i], mass_kg, knots, coefficients)
        if ok:
            ends[i] = starts[i] + increment
        else:
            ends[i] = np.nan
    return ends


def dense(
    start: FloatArray, end: FloatArray, rates: FloatArray, width_m: FloatArray, fraction: FloatArray
) -> FloatArray:
    """The state inside cells by the continuous extension of their steps, shape ``(q, 5)``.

    Parameters
    ----------
    start, end : ndarray
        The states at the cells' ends, shape ``(q, 5)``.
    rates : ndarray
        The rates at the cells' stages (from :func:`dopri_cells`), shape ``(q, 7, 5)``.
    width_m : ndarray
        The cells' signed widths [m], shape ``(q,)``.
    fraction : ndarray
        Where in each cell, ``theta = (x - a) / h`` in [0, 1], shape ``(q,)``.
    """
    h = width_m[:, None]
    theta = fraction[:, None]
    difference = end - start
    first = h * rates[:, 0] - difference
    second = difference - h * rates[:, 6] - first
    third = h * np.einsum("s,qsc->qc", _D, rates)
    return start + theta * (difference + (1.0 - theta) * (first + theta * (second + (1.0 - theta) * third)))


@compile_kernel
def cell_states(
    x: FloatArray,
    forward: bool,
    origin_m: float,
    origin_state: FloatArray,
    ends_m: FloatArray,
    starts_m: FloatArray,
    widths_m: FloatArray,
    start_states: FloatArray,
    step_ends: FloatArray,
    rates: FloatArray,
    end_states: FloatArray,
) -> FloatArray:
    """The state at distances ``x`` [m] along consecutive cells from ``origin_m``, shape ``(5, n)``.

    At a cell's end its state there, at the origin the origin's, inside a cell the
    continuous extension of its step (:func:`dense`, written out per point); ``x``
    beyond the last cell falls in it (the caller clips ``x`` to the cells).

    Parameters
    ----------
    x : ndarray
        Distances within the cells [m], shape ``(n,)``.
    forward : bool
        Whether the cells run towards larger distances.
    origin_m, origin_state : float, ndarray
        Where the first cell starts [m] and the state there, shape ``(5,)``.
    ends_m, starts_m, widths_m : ndarray
        Each cell's end and start [m] and its step's signed width [m], shape ``(c,)``.
    start_states, step_ends, rates, end_states : ndarray
        The state at each cell's start, at its step's end, the rates at its stages
        and the state at its end, shapes ``(c, 5)``, ``(c, 5)``, ``(c, 7, 5)``, ``(c, 5)``.
    """
    n = x.size
    result = np.empty((5, n))
    count = ends_m.size
    if count == 0:
        for k in range(n):
            for c in range(5):
                result[c, k] = origin_state[c]
        return result
    index = np.searchsorted(ends_m, x) if forward else np.searchsorted(-ends_m, -x)
    for k in range(n):  # element by element: a column's slice assignment per point takes several times as long
        s = x[k]
        i = min(index[k], count - 1)
        if s == origin_m:
            for c in range(5):
                result[c, k] = origin_state[c]
        elif ends_m[i] == s:
            for c in range(5):
                result[c, k] = end_states[i, c]
        else:
            for c in range(5):
                result[c, k] = dense_value(s, i, c, starts_m, widths_m, start_states, step_ends, rates)
    return result


@compile_inlined
def dense_value(
    s: float, i: int, c: int, starts_m: FloatArray, widths_m: FloatArray, start_states: FloatArray,
    step_ends: FloatArray, rates: FloatArray,
) -> float:
    """Component ``c`` of the state at ``s`` [m] inside cell ``i``: its step's continuous extension (:func:`dense`)."""
    h = widths_m[i]
    theta = (s - starts_m[i]) / h
    start = start_states[i, c]
    difference = step_ends[i, c] - start
    first = h * rates[i, 0, c] - difference
    second = difference - h * rates[i, 6, c] - first
    third = 0.0
    for stage in range(7):
        third += _D[stage] * rates[i, stage, c]
    third *= h
    return start + theta * (difference + (1.0 - theta) * (first + theta * (second + (1.0 - theta) * third)))


@compile_kernel
def _launch_rates(
    y: FloatArray,
    s: float,
    rows: FloatArray,
    width_m: float,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    row: FloatArray,
    out: FloatArray,
) -> None:
    """The rates of ``(x, v^2, E, W_D, W_F)`` in ``s = t^(1/2)`` (see :func:`launch`) into ``out``; ``row`` scratch."""
    v = math.sqrt(max(y[1], 0.0))
    fraction = y[0] / width_m
    row[:] = 0.0
    for k in range(6):  # the inputs by Lagrange's polynomial through the cell's stage points
        weight = 1.0
        for j in range(6):
            if j != k:
                weight *= (fraction - _C[j]) / (_C[k] - _C[j])
        for c in range(row.size):
            row[c] += weight * rows[k, c]
    most = max_power(v, knots, coefficients)
    power = row[6] * most if law == LAW_SETTING else min(power_w, most)
    relative = v - row[1]
    drag = row[0] * math.sqrt(relative * relative + row[2] * row[2]) * relative
    rolling = row[3] + row[4] * v
    scale = 2.0 * s  # dt = 2 s ds
    out[0] = scale * v
    out[1] = scale * 2.0 * (power - (drag + rolling + row[5]) * v) / mass_kg
    out[2] = scale * power
    out[3] = scale * drag * v
    out[4] = scale * rolling * v


@compile_kernel
def _launch_step(
    y: FloatArray,
    s: float,
    ds: float,
    rows: FloatArray,
    width_m: float,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    work: FloatArray,
    row: FloatArray,
    ahead: FloatArray,
) -> None:
    """One classical Runge-Kutta step of ``ds`` [s^(1/2)] of :func:`launch`'s state into ``ahead``; ``work`` scratch."""
    for stage in range(4):
        for c in range(5):
            if stage == 0:
                work[4, c] = y[c]
            elif stage == 3:
                work[4, c] = y[c] + ds * work[2, c]
            else:
                work[4, c] = y[c] + 0.5 * ds * work[stage - 1, c]
        at = s if stage == 0 else (s + ds if stage == 3 else s + 0.5 * ds)
        _launch_rates(work[4], at, rows, width_m, mass_kg, knots, coefficients, law, power_w, row, work[stage])
    for c in range(5):
        ahead[c] = y[c] + ds * (work[0, c] + 2.0 * (work[1, c] + work[2, c]) + work[3, c]) / 6.0


@compile_kernel
def launch(
    rows: FloatArray,
    width_m: float,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    law: int,
    power_w: float,
    speed_mps: float,
    steps: int,
) -> tuple[FloatArray, bool]:
    r"""From standing to ``speed_mps`` in time, within the first cell: ``(x, v, t, E, W_D, W_F)`` there.

    With ``u = v^2`` the state equation in time is regular at ``v = 0``:
    :math:`\dot x = \sqrt u`, :math:`\dot u = 2 (P - R \sqrt u) / m`, :math:`\dot E = P`,
    :math:`\dot W_D = D \sqrt u`, :math:`\dot W_F = F \sqrt u`; in ``s = \sqrt t`` (``v``
    grows as ``\sqrt t`` from standing, linearly in ``s``) it is smooth, and is
    integrated by the classical Runge-Kutta rule in about ``steps`` steps of the
    time it takes without resistance (``m v^2 / (2 P)``), the crossing of
    ``speed_mps`` located by bisection of the last step. The inputs are Lagrange's
    polynomial through the cell's stage rows ``(6, 8)`` (of width ``width_m`` [m]):
    exact for the quadratic grade of a cubic profile. The law is :data:`LAW_SETTING`
    or :data:`LAW_CONSTANT_POWER` (see :func:`law_rate`). ``False`` when the rider
    does not reach the speed within the cell or within ``20 steps`` steps.
    """
    result = np.zeros(6)
    most = max_power(0.0, knots, coefficients)
    power = rows[0, 6] * most if law == LAW_SETTING else min(power_w, most)
    if not power > 0.0:
        return result, False
    ds = math.sqrt(mass_kg * speed_mps * speed_mps / (2.0 * power)) / steps
    target = speed_mps * speed_mps
    y = np.zeros(5)
    ahead = np.zeros(5)
    work = np.zeros((5, 5))
    row = np.zeros(rows.shape[1])
    s = 0.0
    for _ in range(20 * steps):
        _launch_step(y, s, ds, rows, width_m, mass_kg, knots, coefficients, law, power_w, work, row, ahead)
        if ahead[0] > width_m or ahead[1] < y[1]:
            return result, False
        if ahead[1] >= target:
            low, high = 0.0, ds
            for _ in range(60):
                middle = 0.5 * (low + high)
                _launch_step(y, s, middle, rows, width_m, mass_kg, knots, coefficients, law, power_w, work, row, ahead)
                if ahead[1] < target:
                    low = middle
                else:
                    high = middle
            _launch_step(y, s, high, rows, width_m, mass_kg, knots, coefficients, law, power_w, work, row, ahead)
            result[0] = ahead[0]
            result[1] = math.sqrt(ahead[1])
            result[2] = (s + high) ** 2
            result[3] = ahead[2]
            result[4] = ahead[3]
            result[5] = ahead[4]
            return result, True
        y[:] = ahead
        s += ds
    return result, False


@compile_kernel
def split_parts(width_m: FloatArray, errors: FloatArray, stop: int, bad_stage: bool) -> tuple[NDArray[np.int64], bool]:
    """Into how many equal parts each cell of a pass is split, and whether any is.

    The arithmetic of :func:`~optivelo.ride.cells.refined_parts`, operation for
    operation: the cells up to the pass's stop whose error is over the tolerance in
    ``ceil(1.2 error^0.2)`` parts (2 to ``MAX_SPLIT``), the stopping cell in
    ``BAD_STAGE_SPLIT`` where a stage's speed was not positive, and no cell narrower
    than ``SMALLEST_CELL_M``.

    Parameters
    ----------
    width_m : ndarray
        The cells' signed widths [m], shape ``(n,)``.
    errors, stop, bad_stage
        The pass's errors over the tolerance [-], its stopping cell (negative: none) and
        whether a stage's speed was not positive.

    Returns
    -------
    parts : ndarray of int
        The parts of each cell (1: left whole).
    split : bool
        Whether any cell is split.
    """
    n = width_m.size
    end = n if stop < 0 else stop + (0 if bad_stage else 1)
    parts = np.ones(n, dtype=np.int64)
    for i in range(end):
        if errors[i] > 1.0:
            parts[i] = int(min(max(math.ceil(1.2 * errors[i] ** 0.2), 2.0), float(MAX_SPLIT)))
    if bad_stage:
        parts[stop] = BAD_STAGE_SPLIT
    split = False
    for i in range(n):
        if abs(width_m[i]) < SMALLEST_CELL_M:
            parts[i] = 1
        split = split or parts[i] > 1
    return parts, split


@compile_kernel
def split_coarse(
    start_m: FloatArray, width_m: FloatArray, inputs: FloatArray, errors: FloatArray, stop: int, bad_stage: bool
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """The cells after a pass of :func:`law_cells`, split where the error was too large; none if none is.

    The arithmetic of :func:`~optivelo.ride.cells.refined_parts` and
    :func:`~optivelo.ride.cells.split_cells` (and :meth:`~optivelo.ride.cells.CellSplit.rows`'
    carrying of the inputs of the cells left whole) in one compiled call, operation for
    operation; the caller evaluates the inputs of the others.

    Parameters
    ----------
    start_m, width_m : ndarray
        The cells' starts and signed widths [m], shape ``(n,)``.
    inputs : ndarray
        Their inputs at the stages, shape ``(n, 6, 8)``.
    errors, stop, bad_stage
        The pass's errors over the tolerance [-], its stopping cell and whether a stage's speed was not positive.

    Returns
    -------
    start_m, width_m, inputs : ndarray
        The new cells, as the parameters (empty when no cell is split); the rows of the new
        cells' inputs are unset.
    fresh : ndarray of int
        The new cells whose inputs must be evaluated.
    """
    n = width_m.size
    parts, split = split_parts(width_m, errors, stop, bad_stage)
    if not split:
        return np.empty(0), np.empty(0), np.empty((0, inputs.shape[1], inputs.shape[2])), np.empty(0, dtype=np.int64)
    total = 0
    for i in range(n):
        total += parts[i]
    new_start, new_width = np.empty(total), np.empty(total)
    new_inputs = np.empty((total, inputs.shape[1], inputs.shape[2]))
    fresh = np.empty(total, dtype=np.int64)
    fresh_count, k = 0, 0
    for i in range(n):
        count = parts[i]
        width = width_m[i] / count
        cell_end = start_m[i] + width_m[i]
        for offset in range(count):
            start = start_m[i] + offset * width
            new_start[k] = start
            new_width[k] = (cell_end if offset == count - 1 else start + width) - start
            if count == 1:
                for stage in range(inputs.shape[1]):  # element by element: a slice assignment compiles slowly
                    for column in range(inputs.shape[2]):
                        new_inputs[k, stage, column] = inputs[i, stage, column]
            else:
                fresh[fresh_count] = k
                fresh_count += 1
            k += 1
    return new_start, new_width, new_inputs, fresh[:fresh_count]
