"""optivelo: the optimal way to ride a course (Maroński 1994, and beyond).

The public names below are imported when first used (PEP 562), so that
``import optivelo`` and the command line's ``--help`` start without NumPy,
SciPy, CasADi or matplotlib; ``optivelo.Problem`` and
``from optivelo import solve`` work as for any module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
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

_HOMES = {
    "solve": "optivelo.engines",
    **dict.fromkeys(
        ("InfeasibleError", "InputError", "NotAdmissibleError", "OptiveloError", "SolverError", "VerificationError"),
        "optivelo.errors",
    ),
    **dict.fromkeys(("Course", "circular_track", "maronski1994_fig2"), "optivelo.model.course"),
    "Field": "optivelo.model.fields",
    **dict.fromkeys(("Boundary", "Objective", "Problem"), "optivelo.model.problem"),
    "Resistance": "optivelo.model.resistance",
    "Rider": "optivelo.model.rider",
    "Wind": "optivelo.model.wind",
    **dict.fromkeys(("AdmissibleDomain", "admissible_domain"), "optivelo.ride.domain"),
    **dict.fromkeys(("Phase", "Plan"), "optivelo.ride.plan"),
    **dict.fromkeys(("PowerProgram", "Trajectory", "simulate"), "optivelo.ride.simulate"),
    **dict.fromkeys(("load_scenario", "solve_scenario"), "optivelo.scenario.loader"),
}
"""The module each public name comes from (the same as the imports above, read by type checkers)."""


def __getattr__(name: str) -> object:
    """Import a public name from its module on first use (PEP 562)."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'optivelo' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """List the module's names, the public ones not yet imported included."""
    return sorted({*globals(), *__all__})
