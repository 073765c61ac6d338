"""The verification's integrator: classical Runge-Kutta (RK4) steps with step doubling, cell by cell.

The state equation (8) with the rates of eqs. 10 and 11 and the work against drag
and rolling resistance, ``d(v, t, E, W_D, W_F)/dx``, is integrated over cells
``[a, a + h]`` whose inputs have been evaluated beforehand at the five points
``a + h (0, 1/4, 1/2, 3/4, 1)``: one RK4 step over the cell and two over its
halves, the difference (divided by 15, Richardson) estimating the local error of
the two half steps, which are kept. Only the speed couples the equations, so the
four quadratures follow the speed's stages.

Compiled by numba as :mod:`optivelo.model.kernels` is; :data:`python_ride_cells`
is the plain loop, the reference the compiled one is tested against. Import this
module only where it is used: numba takes a while to load.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.model.kernels import compile_kernel, max_power, speed_rate

__all__ = ["POINTS", "python_ride_cells", "ride_cells"]

POINTS = (0.0, 0.25, 0.5, 0.75, 1.0)
"""Where in a cell the inputs (``model.kernels.INPUT_COLUMNS``) are evaluated, as fractions of its width [-]."""


@compile_kernel
def rk4_step(
    v: float,
    h: float,
    rows: FloatArray,
    first: int,
    stride: int,
    mass_kg: float,
    knots: FloatArray,
    coefficients: FloatArray,
    stall_mps: float,
) -> tuple[float, float, float, float, float, bool]:
    """One RK4 step of width ``h`` [m] from the point ``first`` of ``rows``, its middle and end ``stride`` further on.

    Returns the speed at the end [m/s], the increments of ``t`` [s], ``E``, ``W_D``,
    ``W_F`` [J], and whether a stage fell below ``stall_mps``.
    """
    dt = de = dd = df = 0.0
    k_prev = 0.0
    dv = 0.0
    for stage in range(4):
        point = first + stride * (0 if stage == 0 else (1 if stage < 3 else 2))
        speed = v if stage == 0 else v + (0.5 if stage < 3 else 1.0) * h * k_prev
        if not speed >= stall_mps:
            return v, 0.0, 0.0, 0.0, 0.0, True
        row = rows[point]
        power = row[6] * max_power(speed, knots, coefficients)
        k, drag, rolling = speed_rate(speed, row, mass_kg, power)
        weight = 1.0 if stage in (0, 3) else 2.0
        dv += weight * k
        dt += weight / speed
        de += weight * power / speed
        dd += weight * drag
        df += weight * rolling
        k_prev = k
    s = h / 6.0
    return v + s * dv, s * dt, s * de, s * dd, s * df, False


@compile_kernel
def ride_cells(
    widths_m: FloatArray,
    inputs: FloatArray,
    mass_kg: float,
    start_speed_mps: float,
    knots: FloatArray,
    coefficients: FloatArray,
    stall_mps: float,
    rtol: float,
) -> tuple[FloatArray, FloatArray, int]:
    """Integrate the state over consecutive cells from ``(v_A, 0, 0, 0, 0)``.

    Parameters
    ----------
    widths_m : ndarray
        Cell widths ``h`` [m], shape ``(n,)``.
    inputs : ndarray
        The inputs of :data:`INPUT_COLUMNS` at the :data:`POINTS` of each cell, shape ``(n, 5, 8)``.
    mass_kg : float
        ``m`` [kg].
    start_speed_mps : float
        ``v_A`` [m/s].
    knots, coefficients : ndarray
        ``N(v)`` as for :func:`max_power`.
    stall_mps : float
        A stage below this speed [m/s] stops the ride.
    rtol : float
        Relative tolerance of each cell's local error [-].

    Returns
    -------
    states : ndarray
        ``(v, t, E, W_D, W_F)`` at the end of each cell, shape ``(n, 5)`` (rows from the stall on undefined).
    errors : ndarray
        Each cell's local error estimate over its tolerance [-]: at most 1 is accurate enough.
    stalled : int
        The cell where the ride stalled, or -1.
    """
    n = widths_m.size
    states = np.zeros((n, 5))
    errors = np.zeros(n)
    v, t, e, d, f = start_speed_mps, 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        h = widths_m[i]
        rows = inputs[i]
        vc, tc, ec, dc, fc, low = rk4_step(v, h, rows, 0, 2, mass_kg, knots, coefficients, stall_mps)
        vm, t1, e1, d1, f1, low1 = rk4_step(v, 0.5 * h, rows, 0, 1, mass_kg, knots, coefficients, stall_mps)
        vf, t2, e2, d2, f2, low2 = rk4_step(vm, 0.5 * h, rows, 2, 1, mass_kg, knots, coefficients, stall_mps)
        if low or low1 or low2:
            return states, errors, i
        tf, ef, df_, ff = t1 + t2, e1 + e2, d1 + d2, f1 + f2
        errors[i] = max(
            abs(vf - vc) / (rtol * abs(vf) + 1e-14),
            abs(tf - tc) / (rtol * abs(tf) + 1e-14),
            abs(ef - ec) / (rtol * abs(ef) + 1e-9),
            abs(df_ - dc) / (rtol * abs(df_) + 1e-9),
            abs(ff - fc) / (rtol * abs(ff) + 1e-9),
        ) / 15.0
        v, t, e, d, f = vf, t + tf, e + ef, d + df_, f + ff
        states[i, 0] = v
        states[i, 1] = t
        states[i, 2] = e
        states[i, 3] = d
        states[i, 4] = f
    return states, errors, -1


python_ride_cells: Callable[..., tuple[FloatArray, FloatArray, int]] = getattr(ride_cells, "py_func", ride_cells)
""":func:`ride_cells`'s loop in plain Python (its helpers compiled when numba is installed)."""
