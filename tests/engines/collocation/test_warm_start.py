"""The collocation engine's warm start: IPOPT's multipliers carried from one solve to the next.

A solution re-solved on its own mesh from itself -- states, controls and the
multipliers per unit length (:class:`~optivelo.engines.collocation.transcription.Duals`)
turned back into IPOPT's -- starts at IPOPT's own optimum: it must stop within a few
iterations at the same ride. Without the multipliers (or with IPOPT's own start
for them) it needs about as many iterations as a cold solve: the barrier starts
again from the bounds (Fig. 3 on 250 intervals: 17 against 18 cold, 4 with them).
"""

from __future__ import annotations

import numpy as np

from optivelo.engines.collocation import CollocationOptions
from optivelo.engines.collocation.mesh import graded_mesh
from optivelo.engines.collocation.transcription import Transcription
from optivelo.studies.examples import maronski1994_fig3_problem


def test_a_solution_re_solved_from_itself_with_its_multipliers_stays_put() -> None:
    problem = maronski1994_fig3_problem()
    course = problem.course
    mesh = graded_mesh(course.start_m, course.end_m, np.array([course.start_m, course.end_m]), 0.5, 1.2, 200.0)
    transcription = Transcription(problem, CollocationOptions())
    cold = transcription.solve(mesh, None)
    assert cold.duals is not None
    warm = transcription.solve(mesh, cold.on(mesh))
    assert warm.iterations <= max(3, cold.iterations // 4)
    assert abs(warm.energy_j[-1] - cold.energy_j[-1]) <= 1e-7 * cold.energy_j[-1]
    assert np.max(np.abs(warm.speed_mps - cold.speed_mps)) <= 1e-6

