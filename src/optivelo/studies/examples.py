"""The paper's two worked examples, ready to run: Fig. 3 (hilly 40 km in 1 h) and Fig. 5 (a windy track).

>>> sorted(EXAMPLES)
['maronski1994-fig3', 'maronski1994-fig5']

``EXAMPLES[name].run()`` solves an example; its result prints a summary in
people's units, writes JSON and draws the paper's figure.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from optivelo.arrays import FloatArray
from optivelo.engines.dispatch import solve
from optivelo.engines.exact.cruise import cruise_speed
from optivelo.model.course import circular_track, maronski1994_fig2
from optivelo.model.problem import Boundary, Objective, Problem
from optivelo.model.resistance import Resistance
from optivelo.model.rider import Rider
from optivelo.model.wind import Wind
from optivelo.outputs.plotting import plot_cruise_speeds, plot_domain
from optivelo.ride.domain import AdmissibleDomain, admissible_domain
from optivelo.ride.plan import Phase, Plan, write_atomically
from optivelo.units import format_duration, format_energy, format_speed

__all__ = [
    "EXAMPLES",
    "FIG5_LAP_LENGTH_M",
    "FIG5_WIND_FROM_DEG",
    "FIG5_WIND_SPEEDS_MPS",
    "CruiseRun",
    "Example",
    "ExampleResult",
    "Fig3Result",
    "Fig5Result",
    "maronski1994_fig3_problem",
    "maronski1994_fig5_problem",
]


WEIGHT_N = 750.0
"""The paper's ``m g`` [N]."""
MAX_POWER_W = 906.0
"""The paper's maximal power ``N`` [W]."""
DRAG_COEFFICIENT_KG_PER_M = 0.189
"""The paper's ``d`` [kg/m]."""
ROLLING_FORCE_N = 5.0
"""The paper's ``F`` [N]."""

FIG3_START_SPEED_MPS = 5.0 / 3.6
"""``v_A`` of Fig. 3, 5 km/h [m/s]."""
FIG3_END_SPEED_MPS = 55.0 / 3.6
"""``v_B`` of Fig. 3, 55 km/h [m/s]."""
FIG3_TIME_S = 3600.0
"""``t_B`` of Fig. 3, 1 h [s]."""

FIG5_AVERAGE_SPEED_MPS = 40.0 / 3.6
"""Average speed of Fig. 5, 40.0 km/h [m/s]; also ``v_A = v_B`` (a flying start)."""
FIG5_LAP_LENGTH_M = 4000.0
"""Lap of the track of Fig. 5 [m]; the paper gives none (the cruise speeds hardly depend on it)."""
FIG5_WIND_FROM_DEG = 0.0
"""Bearing the wind of Fig. 5 blows from [deg]: the rider's heading at the start, a head wind at ``delta = 0``."""
FIG5_WIND_SPEEDS_MPS = (1.0, 2.0, 3.0, 4.0, 5.0)
"""Wind speeds of Fig. 5 [m/s]; the paper's values are not legible, these span a light to a moderate breeze."""


def _paper_rider() -> Rider:
    return Rider.from_weight(WEIGHT_N, MAX_POWER_W)


def _paper_resistance() -> Resistance:
    return Resistance.constant(DRAG_COEFFICIENT_KG_PER_M, ROLLING_FORCE_N)


def maronski1994_fig3_problem() -> Problem:
    """Build the problem of the paper's Fig. 3: least energy over the 40 km route of Fig. 2 in 1 h (Problem 1).

    ``mg = 750 N``, ``N = 906 W``, ``d = 0.189 kg/m``, ``F = 5 N``,
    ``v_A = 5 km/h``, ``v_B = 55 km/h``, floor 5 km/h, still air.
    """
    return Problem(
        course=maronski1994_fig2(),
        rider=_paper_rider(),
        resistance=_paper_resistance(),
        boundary=Boundary(FIG3_START_SPEED_MPS, FIG3_END_SPEED_MPS),
        objective=Objective.min_energy(FIG3_TIME_S),
    )


def maronski1994_fig5_problem(wind_speed_mps: float, lap_length_m: float = FIG5_LAP_LENGTH_M) -> Problem:
    """Build the problem of the paper's Fig. 5 for one wind speed: least energy for one lap at 40.0 km/h (Problem 1).

    A flat circular track ridden clockwise from a flying start ``v_A = v_B = 40 km/h``,
    the rider data of Fig. 3, and a wind of ``wind_speed_mps`` blowing from
    :data:`FIG5_WIND_FROM_DEG`, the heading at the start.

    Parameters
    ----------
    wind_speed_mps : float
        Wind speed [m/s].
    lap_length_m : float
        Length of the lap [m].
    """
    return Problem(
        course=circular_track(lap_length_m, start_heading_deg=FIG5_WIND_FROM_DEG),
        rider=_paper_rider(),
        resistance=_paper_resistance(),
        boundary=Boundary(FIG5_AVERAGE_SPEED_MPS, FIG5_AVERAGE_SPEED_MPS),
        objective=Objective.min_energy(lap_length_m / FIG5_AVERAGE_SPEED_MPS),
        wind=Wind.vector(wind_speed_mps, FIG5_WIND_FROM_DEG),
    )


class ExampleResult(Protocol):
    """What running an example gives."""

    def summary(self) -> str:
        """Describe the result in a few lines in people's units (km/h, h:mm:ss, kJ)."""
        ...

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write the result as JSON to ``path``, atomically."""
        ...

    def plot(self, path: str | os.PathLike[str] | None = None) -> Figure:
        """Draw the paper's figure; also write it as a PNG to ``path`` if given."""
        ...


@dataclass(frozen=True)
class Example:
    """A worked example.

    Attributes
    ----------
    name : str
        Key in :data:`EXAMPLES`.
    description : str
        The data, and the choices made where the paper is silent.
    runner : callable
        Solves the example.
    """

    name: str
    description: str
    runner: Callable[[], ExampleResult]

    def run(self) -> ExampleResult:
        """Solve the example."""
        return self.runner()


@dataclass(frozen=True)
class Fig3Result:
    """The optimal ride of Fig. 3 and its admissible domain.

    Attributes
    ----------
    plan : Plan
        The optimal ride.
    domain : AdmissibleDomain
        The admissible domain it lies in.
    """

    plan: Plan
    domain: AdmissibleDomain

    @property
    def cruise_speed_mps(self) -> float:
        """Mean speed on the cruise phases [m/s] (constant there: corollary 2)."""
        profile = self.plan.profile
        inside = np.zeros(profile["distance_m"].shape, dtype=bool)
        for p in self.plan.phase("cruise"):
            inside |= _within(profile["distance_m"], p)
        return float(np.mean(profile["speed_mps"][inside]))

    def summary(self) -> str:
        """Summarise the plan and compare it with the paper's Fig. 3."""
        plan = self.plan
        first, last = plan.phases[0], plan.phases[-1]
        lines = [
            plan.summary(),
            "  paper (Fig. 3): acceleration at full power, constant cruise, finish at full power;",
            f"    here: {' / '.join(p.kind for p in plan.phases)}; first arc {first.end_m - first.start_m:.0f} m, "
            f"last arc {last.end_m - last.start_m:.0f} m",
            f"    cruise {format_speed(self.cruise_speed_mps)} against distance / time "
            f"{format_speed(plan.average_speed_mps)}",
        ]
        return "\n".join(lines)

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write the plan as JSON (the contract of docs/reference/plan-json.rst), atomically."""
        self.plan.to_json(path)

    def plot(self, path: str | os.PathLike[str] | None = None) -> Figure:
        """Draw the paper's Fig. 3: the admissible domain with the optimal path."""
        return plot_domain(self.domain, self.plan, path=path)


@dataclass(frozen=True)
class CruiseRun:
    """The optimal lap for one wind speed and its cruise speeds all round the track.

    Attributes
    ----------
    wind_speed_mps : float
        Wind speed [m/s].
    plan : Plan
        The optimal lap.
    delta_deg : ndarray
        Angular positions on the track [deg], the course grid.
    cruise_speed_mps : ndarray
        Speed solving the cruise condition at each ``delta`` for the plan's
        multiplier [m/s]: the curve of Fig. 5, also where the lap starts and
        ends on a boundary arc.
    """

    wind_speed_mps: float
    plan: Plan
    delta_deg: FloatArray
    cruise_speed_mps: FloatArray

    @property
    def lowest(self) -> tuple[float, float]:
        """Lowest cruise speed [m/s] and where it is, ``delta`` [deg]."""
        i = int(np.argmin(self.cruise_speed_mps))
        return float(self.cruise_speed_mps[i]), float(self.delta_deg[i])

    @property
    def highest(self) -> tuple[float, float]:
        """Highest cruise speed [m/s] and where it is, ``delta`` [deg]."""
        i = int(np.argmax(self.cruise_speed_mps))
        return float(self.cruise_speed_mps[i]), float(self.delta_deg[i])

    def to_dict(self) -> dict[str, Any]:
        """Return the run as plain JSON-ready data."""
        (low, low_at), (high, high_at) = self.lowest, self.highest
        return {
            "wind_speed_mps": self.wind_speed_mps,
            "lagrange_multiplier": self.plan.lagrange_multiplier,
            "lowest": {"cruise_speed_mps": low, "delta_deg": low_at},
            "highest": {"cruise_speed_mps": high, "delta_deg": high_at},
            "delta_deg": self.delta_deg.tolist(),
            "cruise_speed_mps": self.cruise_speed_mps.tolist(),
            "plan": self.plan.to_dict(),
        }


@dataclass(frozen=True)
class Fig5Result:
    """The optimal laps of Fig. 5, one per wind speed.

    Attributes
    ----------
    runs : tuple of CruiseRun
        One per wind speed, in increasing order.
    lap_length_m : float
        Length of the lap [m].
    wind_from_deg : float
        Bearing the wind blows from [deg].
    """

    runs: tuple[CruiseRun, ...]
    lap_length_m: float
    wind_from_deg: float

    def summary(self) -> str:
        """Per wind speed: the range of the cruise speed, where it is lowest and highest, time and energy."""
        lines = [
            f"maronski1994-fig5: one lap of {self.lap_length_m / 1000.0:.3f} km, flying start at "
            f"{format_speed(FIG5_AVERAGE_SPEED_MPS)}, wind from {self.wind_from_deg:g} deg "
            "(a head wind at delta = 0)",
        ]
        for run in self.runs:
            (low, low_at), (high, high_at) = run.lowest, run.highest
            plan = run.plan
            arcs = ", ".join(f"{p.kind} {p.end_m - p.start_m:.0f} m" for p in plan.phases)
            lines += [
                f"  wind {run.wind_speed_mps:g} m/s: cruise {format_speed(low)} (delta {low_at:.0f} deg) to "
                f"{format_speed(high)} (delta {high_at:.0f} deg), range {(high - low) * 3.6:.1f} km/h",
                f"    time {format_duration(plan.time_s)}, energy {format_energy(plan.energy_j)}, "
                f"lambda = {plan.lagrange_multiplier:.4g} W; {arcs}",
            ]
        return "\n".join(lines)

    def to_json(self, path: str | os.PathLike[str]) -> None:
        """Write one plan per wind speed and the cruise speeds against ``delta`` as JSON, atomically."""
        data = {
            "example": "maronski1994-fig5",
            "lap_length_m": self.lap_length_m,
            "wind_from_deg": self.wind_from_deg,
            "average_speed_mps": FIG5_AVERAGE_SPEED_MPS,
            "runs": [run.to_dict() for run in self.runs],
        }
        write_atomically(Path(path), json.dumps(data, indent=1))

    def plot(self, path: str | os.PathLike[str] | None = None) -> Figure:
        """Draw the paper's Fig. 5: cruise speed against ``delta``, one line per wind speed."""
        return plot_cruise_speeds(self.runs, path)


def _within(distance_m: FloatArray, phase: Phase) -> NDArray[np.bool_]:
    return (distance_m >= phase.start_m) & (distance_m <= phase.end_m)


def _run_fig3() -> Fig3Result:
    problem = maronski1994_fig3_problem()
    return Fig3Result(solve(problem, "exact"), admissible_domain(problem))


def _run_fig5() -> Fig5Result:
    runs = []
    for wind_speed in FIG5_WIND_SPEEDS_MPS:
        problem = maronski1994_fig5_problem(wind_speed)
        plan = solve(problem, "exact")
        x = problem.course.distance_m
        runs.append(CruiseRun(
            wind_speed_mps=wind_speed,
            plan=plan,
            delta_deg=360.0 * x / problem.course.length_m,
            cruise_speed_mps=cruise_speed(problem, problem.inputs(x), plan.lagrange_multiplier),
        ))
    return Fig5Result(tuple(runs), FIG5_LAP_LENGTH_M, FIG5_WIND_FROM_DEG)


EXAMPLES: dict[str, Example] = {
    "maronski1994-fig3": Example(
        name="maronski1994-fig3",
        description=(
            "Paper, Figs. 2-3: least external energy (Problem 1) to ride the 40 km cosine route of Fig. 2 "
            "(h_m = 400 m) in 1 h in still air; mg = 750 N, N = 906 W, d = 0.189 kg/m, F = 5 N, "
            "v_A = 5 km/h, v_B = 55 km/h, floor 5 km/h. The plot is Fig. 3: the admissible domain "
            "and the optimal path (full power, constant cruise, full power)."
        ),
        runner=_run_fig3,
    ),
    "maronski1994-fig5": Example(
        name="maronski1994-fig5",
        description=(
            "Paper, Figs. 4-5: least external energy (Problem 1) for one lap of a flat circular track at an "
            "average of 40.0 km/h from a flying start (v_A = v_B = 40 km/h), d = 0.189 kg/m, in a wind of "
            "constant speed and direction; drag along the relative air velocity, projected onto the track. "
            f"Choices where the paper is silent: a lap of {FIG5_LAP_LENGTH_M / 1000.0:g} km (the paper gives "
            "none); the rider data of Fig. 3 (mg = 750 N, N = 906 W, F = 5 N; the paper does not restate "
            f"them); wind speeds {', '.join(f'{w:g}' for w in FIG5_WIND_SPEEDS_MPS)} m/s (the paper's are not "
            "legible) blowing from the rider's heading at the start, so a head wind at delta = 0 and a tail "
            "wind at delta = 180 deg. The plot is Fig. 5: the optimal cruise speed against delta per wind speed."
        ),
        runner=_run_fig5,
    ),
}
"""The paper's worked examples by name."""
