"""The collocation engine's settings and the tolerances of its re-simulation check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optivelo.errors import InputError
from optivelo.ride.verify import Tolerances

TIME_RTOL = 1e-4
"""Relative tolerance on the time between a plan and its re-simulation [-].

The trapezoidal rule is of second order, and so is the program on a cruise,
the law that holds the PCHIP of the speeds (see :func:`build_program`). On the default
mesh (steps from 0.02 m growing by 10 % to 1/800 of the course) the differences
have two parts: some 1e-3 s and 1 J on the arc out of a slow start, where the
propulsive force ``N / v`` falls steeply, and some 2e-6 of the totals along the
cruise. Measured: at most 7e-7 of the time and 3e-6 of the energy on the test
cases (40 km, 4 km, 5 km), 4e-6 and 1e-5 on a 1 km sprint from 5 km/h; on Fig. 3
with ``F_1 = 0.5 N s/m`` 1e-7 and 8e-7. The tolerances leave an order of
magnitude above the sprint. On a real course whose grade changes within a step
the first plan may be far off (the bundled FIT ride, 57.6 km in 2:36 h on 72 m
steps: 11.8 s with the settings interpolated between intervals, 0.4 s in time
but 0.1 m/s in speed down the descents with the law); the mesh repairs then
split the steps at the course's points (one repair there: 0.06 s, 2e-3 m/s).
"""
ENERGY_RTOL = 1e-4
"""Relative tolerance on the energy between a plan and its re-simulation [-] (see :data:`TIME_RTOL`)."""
SPEED_TOLERANCE_MPS = 1e-2
"""Tolerance on the speed at every node between a plan and its re-simulation [m/s] (measured: at most 1.3e-3)."""
TOLERANCES = Tolerances(TIME_RTOL, ENERGY_RTOL, SPEED_TOLERANCE_MPS)
"""The collocation engine's record for :func:`~optivelo.ride.verify.verify_plan`."""
W_PRIME_RTOL = 1e-4
"""How far below zero the re-simulated balance of W' may go, as a fraction of ``W'_0`` [-]."""
W_PRIME_MAX_STEP_M = 20.0
"""Largest step of the mesh for a critical-power rider unless given [m].

Such a plan holds ``CP`` over much of a hilly course, so that its speed follows every
grade (on 7 % grades, by 0.6 m/s in 25 m), and the trapezoidal rule's error in the
speed grows with the square of the step. Measured on cosine hills with grades up
to 6.9 %: 0.019 m/s at 50 m steps and 0.005 m/s at 25 m over 40 km, 0.0096 m/s at
25 m over 20 km (shorter hills), against :data:`SPEED_TOLERANCE_MPS`.
"""
FASTEST_MU_SAFEGUARD = 1e-3
"""IPOPT's ``adaptive_mu_safeguard_factor`` for the cold solve of a critical-power rider's fastest ride [-].

The cold W' solve follows the adaptive barrier rule with the quality-function oracle
(:meth:`~optivelo.engines.collocation.transcription.Transcription.solve`), which on rolling
courses drove the barrier parameter to 1e-5.5 within three iterations while the start was
still far from feasible, and then crawled (steps of 5-10 % for 110 iterations) until its
fallback to the monotone rule. The safeguard keeps ``mu`` above this fraction of the
current infeasibility. Measured 2026-12-18 on ``benchmarks/bench_fastest.py``'s rider
(IPOPT iterations without -> with; every time the same to 1e-12): rolling 40 km 174 -> 87,
rolling 10 km 178 -> 111, flat 10 km 50 -> 28, 6 km at 8 % 33 -> 28, the 41 km Edge 810
recording 70 -> 77. At 1e-2: 73, 93, 112, 51, 110; at 2e-3: 92, 133, -, -, 119; at 5e-4:
114, -, -, -, 76; at 1e-4: 163, 133, 35, 31, 72 -- a rugged landscape, of which 1e-3 is the
best measured on the sum.
"""
FASTEST_IPOPT: dict[str, float | str] = {
    "ipopt.adaptive_mu_safeguard_factor": FASTEST_MU_SAFEGUARD,
    "ipopt.adaptive_mu_globalization": "kkt-error",
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
}
"""IPOPT's options for a critical-power rider's fastest ride, over the engine's own: :data:`FASTEST_MU_SAFEGUARD`,
the adaptive barrier rule's globalization by the KKT error, and MUMPS's scalings off (its iterative scaling
recomputed at each factorization).

The globalization ``kkt-error`` (IPOPT's default: ``obj-constr-filter``) falls back to the monotone rule
where the free mode has not cut the optimality error by ``adaptive_mu_kkterror_red_fact`` in
``adaptive_mu_kkterror_red_iters`` iterations. On korita part 1 (78 kg, 1000 W, CP 300 W, W' 20 kJ, grades
to 25 %) the free mode crawled for some 300 iterations, two thirds of them with the Hessian regularized
(its negative curvature), at ``mu`` 1e-6 to 1e-7: the first solve took 420 iterations (34 s of IPOPT's CPU)
and 109 with it (7.5 s), the plan's time equal to 1e-15. On ``benchmarks/bench_fastest.py``'s courses
(measured 2026-12-18, load 6-7, every time equal to 1e-4 s): Edge 810 70 -> 62, rolling 40 km 99 -> 79,
rolling 10 km 80 -> 80, flat 10 km 27 -> 25, the climb 28 -> 27.

Without the scalings, the 41 km Edge 810 recording (8,350 intervals graded at 140 corner ramps) took
the same 77 iterations to the same plan (its time equal to 1e-15) in 5.31-6.28 s of IPOPT's CPU
against 5.85-8.20 s, less in each of 7 pairs (median 0.5 s; load 3.7-4); the uniform meshes of
the rolling 40 and 10 km, the flat 10 km and the climb took the same iterations in the same CPU
(measured 2026-12-18).
"""
FASTEST_COARSE_STEP_M = 80.0
"""Step of the coarse mesh whose solve starts a critical-power rider's fastest ride [m] (about; a whole
number of the mesh's largest steps, :func:`~optivelo.engines.collocation.mesh.coarsened`).

The cold solve of the W' program on the mesh's uniform stretches coarsened to this step, then the mesh's
own solve warm from it (its plan, as without the coarse start, the plan where it passes its check).
Measured 2026-12-18 on ``benchmarks/bench_fastest.py``'s rider, in-process, the machine loaded (load 6-13),
IPOPT iterations and CPU of the solves, one solve -> coarse + warm: rolling 40 km 79 (2.43 s) -> 59 + 40
(0.30 + 0.77 s; at 160 m 60 + 60, 1.39 s; at 40 m 67 + 31, 1.22-1.30 s; at 20 m 84 + 26, 1.84 s), rolling
10 km 80 (0.64 s) -> 50 + 35 (0.34 s; at 160 m 56 + 53, at 40 m 63 + 29, 0.40-0.41 s), flat 10 km 25
(0.24 s) -> 35 + 23 (0.25 s), 6 km at 8 % 27 (0.17 s) -> 31 + 20 (0.18 s); every time the same to 1e-10.
Not where the mesh is mostly graded: the 41 km Edge 810 recording (8,350 intervals, half of them graded
towards 140 corner ramps; :data:`FASTEST_COARSE_SHARE`) took 59-74 + 45-52 iterations, more CPU than its
one solve of 62, the warm solve crawling from the corners. The warm solve from ``mu`` 1e-5 instead of 1e-6:
32 and 31 iterations on the rolling courses, but 36 on the flat 10 km (not taken).
"""
FASTEST_COARSE_SHARE = 1.0 / 3.0
"""The most intervals the coarse mesh of :data:`FASTEST_COARSE_STEP_M` may keep, as a share of the mesh's [-]:
beyond it (a mesh graded towards many corners) the fastest ride is solved cold on its own mesh."""
SEARCH_TOLERANCE = 1e-5
"""IPOPT's ``tol`` for the first solve of a plan without W' [-], where a refined solve follows it (unless
:attr:`CollocationOptions.tolerance` is looser).

That solve only finds the switching points, the intervals to split and the start of
the refined solve, which converges to ``tolerance`` on its own mesh. At
1e-5 the adaptive barrier rule stops some 4 to 7 iterations earlier than at 1e-10
(measured 2026-12-18 on the 41 km Edge 810 recording, 8,350 intervals: 29 iterations
instead of 33, its energy the same to 1e-10). Not 1e-4 (25 iterations there): its mixed
controls place the switches of the refined mesh less well, and the refined plan of the
cross-engine case ``track-wind-vector`` missed the exact engine's multiplier by 3.7e-6,
beyond ten times the agreement measured (``tests/engines/test_cross_engine.py``).

The refined solve and the mesh repairs keep :attr:`CollocationOptions.tolerance`: warm
from ``mu = 1e-6`` (monotone rule) each decade below 1e-8 is a barrier stage of its own
(Edge 810, 9,895 intervals: 21 iterations at 1e-8, 26 at 1e-9, 29 at 1e-10), but looser
than 1e-10 the plans' re-simulations drift near their tolerances, and plans that passed
needed mesh repairs: at 1e-9 garmin-edge-500 two (4 solves, 64,803 intervals, some 5x the
time), at 1e-8 korita-zbevnica part 1 four instead of one.
"""
CORNER_SEARCH_TOLERANCE = 1e-4
"""IPOPT's ``tol`` for the search solve of a recorded course with corners (beyond
:data:`~optivelo.engines.collocation.solve.CORNER_RAMPS` ends of the speed limit's ramps), without W' [-].

There the refined mesh is graded towards the corners again whatever the search finds
(:func:`~optivelo.engines.collocation.solve.corners_regraded`), and the search's switches
place only the refined mesh's grading at the other switches. Measured 2026-12-18 on the 24
plans of :data:`~optivelo.engines.collocation.solve.REFINED_CORNER_FIRST_STEP_M` (in-process, side
by side with :data:`SEARCH_TOLERANCE`): 1-3 search iterations fewer on every cornered course (Edge
810 at 28 km/h 21 instead of 23, garmin-edge-500 at 28 km/h 26 instead of 29), the same solves
(no mesh repair more or less), the energies within 6.4e-6 of those at 1e-5 (Edge 810's at 28 km/h
4.0e-6 lower). Elsewhere (a course without corners, as the cross-engine cases) 1e-4 misplaces the
switches, as :data:`SEARCH_TOLERANCE` says."""
MESH_REPAIRS = 6
"""How many times a plan that fails its re-simulation is solved again on a mesh refined where it failed [-].

Each repair splits the intervals that carry all but a quarter of the
tolerances at the course's points inside them, or halves them (see :func:`repaired_mesh`).
"""


@dataclass(frozen=True)
class CollocationOptions:
    """Mesh and solver settings of the collocation engine.

    Parameters
    ----------
    intervals : int, optional
        Intervals of a uniform mesh of the course; its step is the largest step of
        the graded mesh [-], unless ``max_step_m`` is smaller. By default the
        course's own grid is the mesh (every grid point a node, graded towards A
        and B, :func:`~optivelo.engines.collocation.mesh.aligned_mesh`), and so
        it is whenever the step asked for is at most the grid's.
    first_step_m : float
        Step at A and at B (and at the switching points of ``refinements``' re-solves) [m].
    growth : float
        Ratio of neighbouring steps away from those points [-], above 1.
    switch_first_step_m, switch_growth : float
        Step at each switching point of the refined solve and the ratio of neighbouring
        steps away from it [m, -] (:func:`~optivelo.engines.collocation.mesh.refined_mesh`).
        Measured on the 92.6 km garmin-edge-500 recording (Problem 1 at 28 km/h, 234
        switches): at 0.02 m and 1.1 (the steps at A and B) the refined mesh had 44,821
        intervals, at 0.2 m and 1.5 28,532; the plans' energies agree to 2e-6 and both
        pass their re-simulation, the coarser with the time off by 0.18 s of 1.19 allowed.
    refinements : int
        Re-solves on a mesh graded also towards the switching points found by the
        previous solve [-]; none by default: one solve on the final mesh.
    tolerance : float
        IPOPT's convergence tolerance on the scaled program (its option ``tol``) [-]; without W'
        the first solve, which a refined solve follows, stops at :data:`SEARCH_TOLERANCE` where
        this is tighter.
    max_iterations : int
        IPOPT's iteration limit per solve [-].
    max_step_m : float, optional
        Largest step of the mesh [m], if smaller than the course over ``intervals``;
        by default :data:`W_PRIME_MAX_STEP_M` for a critical-power rider, none otherwise.
    """

    intervals: int | None = None
    first_step_m: float = 0.02
    growth: float = 1.1
    switch_first_step_m: float = 0.2
    switch_growth: float = 1.5
    refinements: int = 0
    tolerance: float = 1e-10
    max_iterations: int = 1000
    max_step_m: float | None = None

    def __post_init__(self) -> None:
        checks = [
            ("intervals", self.intervals is None or self.intervals >= 2, "an integer of at least 2"),
            ("first_step_m", np.isfinite(self.first_step_m) and self.first_step_m > 0.0, "a positive step in m"),
            ("growth", np.isfinite(self.growth) and 1.0 < self.growth <= 2.0, "a ratio above 1 and at most 2"),
            ("switch_first_step_m", np.isfinite(self.switch_first_step_m) and self.switch_first_step_m > 0.0,
             "a positive step in m"),
            ("switch_growth", np.isfinite(self.switch_growth) and 1.0 < self.switch_growth <= 2.0,
             "a ratio above 1 and at most 2"),
            ("refinements", self.refinements >= 0, "a non-negative integer"),
            ("tolerance", np.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0, "between 0 and 1"),
            ("max_iterations", self.max_iterations >= 1, "a positive integer"),
            ("max_step_m", self.max_step_m is None or (np.isfinite(self.max_step_m) and self.max_step_m > 0.0),
             "a positive step in m"),
        ]
        for name, valid, expected in checks:
            if not valid:
                raise InputError(f"collocation.{name}", f"must be {expected}, got {getattr(self, name)!r}")
