"""optivelo: the optimal way to ride a course (Maroński 1994, and beyond)."""

from optivelo.engines import solve
from optivelo.errors import (
    InfeasibleError,
    InputError,
    NotAdmissibleError,
    OptiveloError,
    SolverError,
    VerificationError,
)
from optivelo.model.course import Course, circular_track, maronski1994_fig2
from optivelo.model.fields import Field
from optivelo.model.problem import Boundary, Objective, Problem
from optivelo.model.resistance import Resistance
from optivelo.model.rider import Rider
from optivelo.model.wind import Wind
from optivelo.ride.domain import AdmissibleDomain, admissible_domain
from optivelo.ride.plan import Phase, Plan
from optivelo.ride.simulate import PowerProgram, Trajectory, simulate
from optivelo.scenario.loader import load_scenario, solve_scenario

__all__ = [
    "AdmissibleDomain",
    "Boundary",
    "Course",
    "Field",
    "InfeasibleError",
    "InputError",
    "NotAdmissibleError",
    "Objective",
    "OptiveloError",
    "Phase",
    "Plan",
    "PowerProgram",
    "Problem",
    "Resistance",
    "Rider",
    "SolverError",
    "Trajectory",
    "VerificationError",
    "Wind",
    "admissible_domain",
    "circular_track",
    "load_scenario",
    "maronski1994_fig2",
    "simulate",
    "solve",
    "solve_scenario",
]
__version__ = "0.1.0"
