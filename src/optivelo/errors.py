"""Exceptions raised by optivelo.

Every error says what is wrong, where, and what would be valid, so that a rider
reading the command line and a script catching the exception both know what to
change.
"""

from __future__ import annotations

__all__ = [
    "BudgetExceededError",
    "InfeasibleError",
    "InputError",
    "NotAdmissibleError",
    "OptiveloError",
    "SolverError",
    "VerificationError",
]


class OptiveloError(Exception):
    """Base class of all errors raised on purpose by optivelo."""


class InputError(OptiveloError, ValueError):
    """A scenario, file or argument value is missing, malformed or non-physical.

    Parameters
    ----------
    field : str
        The key or argument at fault, e.g. ``"rider.mass_kg"``.
    message : str
        What is wrong and what would be valid.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class InfeasibleError(OptiveloError):
    """The target cannot be met by any admissible ride.

    Parameters
    ----------
    message : str
        Which target, and the limit it must respect.
    limit : float or None
        The limit itself in SI units (e.g. the shortest possible time [s]).
    proved : bool
        Whether the refusal is proved (a bound that no ride beats, by its own
        construction); ``False`` where a solver only found no ride (IPOPT's
        ``Infeasible_Problem_Detected``), which method ``"auto"`` never hands on as
        an infeasibility.
    """

    def __init__(self, message: str, limit: float | None = None, *, proved: bool = True) -> None:
        self.limit = limit
        self.proved = proved
        super().__init__(message)


class NotAdmissibleError(OptiveloError):
    """The paper's construction does not apply to this case.

    Raised for instance where holding the cruise speed would need a power
    setting outside [0, 1] (a steep climb or descent).

    Parameters
    ----------
    message : str
        What fails and where.
    distance_m : float or None
        Where along the course it fails [m].
    """

    def __init__(self, message: str, distance_m: float | None = None) -> None:
        self.distance_m = distance_m
        super().__init__(message)


class VerificationError(OptiveloError):
    """A plan's re-simulation disagrees with what the solver claims."""


class SolverError(OptiveloError):
    """A numerical back end stopped without a solution.

    Parameters
    ----------
    message : str
        What happened and what to change.
    status : str
        The back end's return status, e.g. IPOPT's ``"Maximum_Iterations_Exceeded"``.
    """

    def __init__(self, message: str, status: str) -> None:
        self.status = status
        super().__init__(message)


class BudgetExceededError(SolverError):
    """The work ran longer than its time budget (``--max-seconds``, :func:`~optivelo.budget.time_budget`).

    Parameters
    ----------
    message : str
        What ran out of time, and what to change.
    max_seconds : float
        The budget [s].
    """

    def __init__(self, message: str, max_seconds: float) -> None:
        self.max_seconds = max_seconds
        super().__init__(message, "max_seconds")
