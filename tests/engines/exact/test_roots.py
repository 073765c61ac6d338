"""The exact engine loads scipy.optimize at its first root, and a Fig. 3 solve never loads scipy.integrate."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = (
    "import sys, dataclasses; from optivelo.engines.exact.construction import solve_exact; "
    "from optivelo.engines.exact.free_finish import solve_exact_free_finish; "
    "from optivelo.studies.examples import maronski1994_fig3_problem as fig3; "
    "print(sorted(m for m in ('scipy.optimize', 'scipy.integrate') if m in sys.modules)); p = fig3(); "
    "solve_exact(p); solve_exact_free_finish(dataclasses.replace(p, objective=dataclasses.replace(p.objective, "
    "free_end_speed=True))); print(sorted(m for m in ('scipy.optimize', 'scipy.integrate') if m in sys.modules))"
)


def test_importing_the_exact_engine_loads_no_scipy_optimize_and_fig3_no_scipy_integrate() -> None:
    """scipy.optimize and scipy.integrate take about a second to import: the engine's import loads neither, Fig. 3
    (fixed and free finish) only scipy.optimize, for its roots."""
    result = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True)
    imported, solved = result.stdout.split("\n")[-3:-1]
    assert imported == "[]"
    assert solved == "['scipy.optimize']"
