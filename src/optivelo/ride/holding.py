"""Control laws that hold a speed profile: the push or the brake force under which eq. (8) follows ``v(x)``.

The state equation (8), ``m v dv/dx = P / v - R(x, v) - B``, solved for the
controls: a speed ``v(x)`` is held by the net force ``R + m v v'``, pushed as the
power setting ``eta = (R + m v v') v / N(v)`` where it is positive and braked as
``B = -(R + m v v')`` where it is negative, each clipped to its bounds. An engine
that hands the verification such a law (a cruise, a speed limit) gives it as a
:class:`~optivelo.ride.simulate.ControlLaw`, on one point and on arrays, so that
the re-simulation evaluates it at all its points at once.
"""

from __future__ import annotations

import numpy as np

from optivelo.arrays import FloatArray
from optivelo.model.fields import Field
from optivelo.model.problem import Problem
from optivelo.ride.simulate import ControlLaw

__all__ = ["holding_laws"]


def holding_laws(
    problem: Problem, distance_m: FloatArray, speed_mps: FloatArray, max_brake_n: float
) -> tuple[ControlLaw, ControlLaw]:
    """The power setting [-] and the brake force [N] that hold the speed of samples, PCHIP between them.

    Parameters
    ----------
    problem : Problem
        The model: ``R(x, v)`` and ``N(v)``.
    distance_m, speed_mps : ndarray
        The samples of the speed to hold [m, m/s].
    max_brake_n : float
        ``B_max`` [N], the largest brake force.

    Returns
    -------
    setting, brake : ControlLaw
        ``x [m] -> eta`` in ``[0, 1]`` and ``x [m] -> B`` in ``[0, B_max]``.
    """
    speed = Field.from_samples(distance_m, speed_mps)
    mass = problem.rider.mass_kg
    rider = problem.rider

    def force(x: float) -> float:
        v = speed.at(x)
        return sum(problem.point_forces(x, v)) + mass * v * speed.derivative_at(x)

    def forces(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        v = speed(x)
        drag, rolling, weight = problem.forces(problem.inputs(x), v)
        return drag + rolling + weight + mass * v * speed.derivative(x), v

    def setting(x: float) -> float:
        v = speed.at(x)
        return min(max(force(x) * v / rider.max_power_at(v), 0.0), 1.0)

    def settings(x: FloatArray) -> FloatArray:
        net, v = forces(x)
        return np.clip(net * v / rider.max_power(v), 0.0, 1.0)

    def brake(x: float) -> float:
        return min(max(-force(x), 0.0), max_brake_n)

    def brakes(x: FloatArray) -> FloatArray:
        return np.clip(-forces(x)[0], 0.0, max_brake_n)

    return ControlLaw(setting, settings), ControlLaw(brake, brakes)
