"""The exact engine's Brent root-finder and bounded minimiser against scipy.optimize's, to the last bit."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq
from scipy.optimize import minimize_scalar

from optivelo.engines.exact.roots import bounded_minimum, brentq


def _recorded(f: Callable[[float], float], calls: list[float]) -> Callable[[float], float]:
    """``f``, each point it is called at appended to ``calls``."""

    def recorded(x: float) -> float:
        calls.append(float(x))
        return f(x)

    return recorded


ROOT_CASES = [
    (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
    (lambda x: math.cos(x) - x, 0.0, 1.0),
    (lambda x: math.exp(x) - 1e3, 0.0, 10.0),
    (lambda x: (x - 1e-3) ** 3, -1.0, 2.0),
    (lambda x: math.tanh(50.0 * (x - 0.3)), 0.0, 1.0),
    (lambda x: x - 7.0, 7.0, 9.0),
    (lambda x: 1.0 / (x - 0.5) if x != 0.5 else 1.0, 0.0, 1.0),
]


@pytest.mark.parametrize("case", range(len(ROOT_CASES)))
@pytest.mark.parametrize("xtol", [2e-12, 1e-10, 1e-7])
def test_brentq_is_scipys(case: int, xtol: float) -> None:
    f, a, b = ROOT_CASES[case]
    calls: list[float] = []
    theirs: list[float] = []
    assert _outcome(brentq, _recorded(f, calls), a, b, xtol) == _outcome(
        scipy_brentq, _recorded(f, theirs), a, b, xtol
    )
    assert calls == theirs


def _outcome(solver: Callable[..., float], f: Callable[[float], float], a: float, b: float, xtol: float) -> object:
    """The root, or the class and message of the error (a cube's flat root does not converge at 2e-12)."""
    try:
        return solver(f, a, b, xtol=xtol)
    except (ValueError, RuntimeError) as error:
        return type(error), str(error)


def test_brentq_refuses_a_bracket_without_a_sign_change() -> None:
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)


MINIMUM_CASES = [
    (lambda x: (x - 0.3) ** 2, 0.0, 1.0, 1e-5),
    (lambda x: math.cosh(x - 2.0) + 0.1 * x, -5.0, 5.0, 1e-8),
    (lambda x: abs(x - 1.7), 1.0, 3.0, 1e-2),
    (lambda x: x, 0.0, 4.0, 1e-3),
    (lambda x: math.inf if x < 1.2 else (x - 1.5) ** 4, 1.0, 16.0, 1e-2),
]


@pytest.mark.parametrize("case", range(len(MINIMUM_CASES)))
def test_bounded_minimum_is_scipys(case: int) -> None:
    f, lo, hi, xatol = MINIMUM_CASES[case]
    calls: list[float] = []
    theirs: list[float] = []
    mine = bounded_minimum(_recorded(f, calls), lo, hi, xatol=xatol)
    result = minimize_scalar(_recorded(f, theirs), bounds=(lo, hi), method="bounded",
                             options={"xatol": xatol})
    assert mine == float(result.x)
    assert np.array_equal(calls, theirs)


def test_the_exact_engine_imports_no_scipy_optimize() -> None:
    """Importing the exact engine and solving Fig. 3 (fixed and free finish) loads neither scipy.optimize nor
    scipy.integrate: they take about a second to import."""
    script = (
        "import sys, dataclasses; from optivelo.engines.exact.construction import solve_exact; "
        "from optivelo.engines.exact.free_finish import solve_exact_free_finish; "
        "from optivelo.studies.examples import maronski1994_fig3_problem as fig3; p = fig3(); solve_exact(p); "
        "solve_exact_free_finish(dataclasses.replace(p, objective=dataclasses.replace(p.objective, "
        "free_end_speed=True))); print(sorted(m for m in ('scipy.optimize', 'scipy.integrate') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.split("\n")[-2] == "[]"
