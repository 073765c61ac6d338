"""optivelo: the optimal way to ride a course (Maroński 1994, and beyond)."""

from .course import Course, circular_track, maronski1994_fig2
from .domain import AdmissibleDomain, admissible_domain
from .errors import InfeasibleError, InputError, NotAdmissibleError, OptiveloError, SolverError, VerificationError
from .fields import Field
from .plan import Phase, Plan
from .problem import Boundary, Objective, Problem
from .resistance import Resistance
from .rider import Rider
from .scenario import load_scenario, solve_scenario
from .simulate import PowerProgram, Trajectory, simulate
from .wind import Wind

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
    "solve_scenario",
]
__version__ = "0.1.0"
