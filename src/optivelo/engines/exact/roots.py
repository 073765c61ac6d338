"""scipy.optimize's Brent root-finder and bounded minimiser, imported when the exact engine first needs them.

scipy.optimize takes about a second to import (it pulls in its linear programming and
sparse linear algebra): importing the engines, and a command that does not shoot, need
not pay for it. :func:`brentq` is ``scipy.optimize.brentq`` and :func:`bounded_minimum`
``scipy.optimize.minimize_scalar(method="bounded")``, each loaded at its first call.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["bounded_minimum", "brentq"]


def brentq(f: Callable[[float], float], a: float, b: float, **options: float) -> float:
    """A root of ``f`` in ``[a, b]`` by Brent's method (``scipy.optimize.brentq``, with its ``options``).

    Raises
    ------
    ValueError
        If ``f(a)`` and ``f(b)`` have the same sign.
    """
    from scipy.optimize import brentq as scipy_brentq

    return float(scipy_brentq(f, a, b, **options))


def bounded_minimum(f: Callable[[float], float], low: float, high: float, xatol: float) -> float:
    """The point of ``[low, high]`` where ``f`` is least, within ``xatol`` (Brent's bounded search, scipy's)."""
    from scipy.optimize import minimize_scalar

    return float(minimize_scalar(f, bounds=(low, high), method="bounded", options={"xatol": xatol}).x)
