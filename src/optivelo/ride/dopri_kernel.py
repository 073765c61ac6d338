"""The engines' compiled integrator: Dormand-Prince 5(4) steps over cells whose inputs are known beforehand.

The state ``(v, t, E, W_D, W_F)`` (eqs. 8, 10, 11 and the work against drag and
rolling resistance) is advanced over a cell ``[a, a + h]`` (``h < 0`` backwards)
by one Dormand-Prince step, the inputs (:data:`~optivelo.model.kernels.INPUT_COLUMNS`)
having been evaluated on arrays at the six stage points ``a + c h`` of
:data:`STAGES`. The embedded fourth-order solution estimates the step's error; the
caller splits the cells whose error exceeds the tolerance. :func:`dopri_cells`
rides consecutive cells from an initial state and stops at a floor or a cap of the
speed; :func:`dopri_steps` takes independent steps (the state between the cells'
ends). This is not the verification's integrator (:mod:`~optivelo.ride.rk4_kernel`).
"""

from __future__ import annotations

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_kernel, max_power, speed_rate

__all__ = ["DENSE_WEIGHTS", "STAGES", "TABLEAU", "dense", "dopri_cells", "dopri_steps"]

STAGES = (0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0)
"""The distinct stage points of a step, as fractions of its width [-] (the seventh is the end again)."""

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


@compile_kernel
def dopri_step(
    v: float, h: float, rows: FloatArray, mass_kg: float, knots: FloatArray, coefficients: FloatArray
) -> tuple[FloatArray, FloatArray, bool, FloatArray]:
    """One step of width ``h`` [m] from speed ``v``: the increments of ``(v, t, E, W_D, W_F)`` and their errors.

    ``False`` in the third place when a stage's speed is not positive (the cell is too wide);
    last, the rates at the seven stages, shape ``(7, 5)``.
    """
    k = np.zeros((7, 5))
    for stage in range(7):
        speed = v
        for j in range(stage if stage < 6 else 6):
            coefficient = _A[stage, j] if stage < 6 else _B[j]
            speed += h * coefficient * k[j, 0]
        if not speed > 0.0:
            return np.zeros(5), np.zeros(5), False, k
        row = rows[stage if stage < 6 else 5]
        power = row[6] * max_power(speed, knots, coefficients)
        rate, drag, rolling = speed_rate(speed, row, mass_kg, power)
        k[stage, 0] = rate
        k[stage, 1] = 1.0 / speed
        k[stage, 2] = power / speed
        k[stage, 3] = drag
        k[stage, 4] = rolling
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
    n = widths_m.size
    states = np.zeros((n, 5))
    errors = np.zeros(n)
    state = start.copy()
    for i in range(n):
        increment, error, ok, k = dopri_step(state[0], widths_m[i], inputs[i], mass_kg, knots, coefficients)
        if not ok:
            return states, errors, i, 3
        rates[i] = k
        new = state + increment
        worst = 0.0
        for c in range(5):
            scale = atol[c] + rtol * max(abs(state[c]), abs(new[c]))
            worst = max(worst, abs(error[c]) / scale)
        errors[i] = worst
        state = new
        states[i] = state
        if state[0] < floor_mps:
            return states, errors, i, 1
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
