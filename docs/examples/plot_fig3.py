"""
The paper's Fig. 3: least energy over a hill in one hour
=========================================================

Maroński's first example: 40 km over the cosine valley of his Fig. 2 (400 m deep) in
one hour, in still air, spending the least external energy (Problem 1). The rider:
``mg = 750 N``, ``N = 906 W``; the resistances ``d = 0.189 kg/m``, ``F = 5 N``; a
standing start at 5 km/h and a finish at 55 km/h.

The problem is built from optivelo's containers and solved by the exact engine
(Miele's construction).
"""

import optivelo
from optivelo.outputs.plotting import plot_domain

problem = optivelo.Problem(
    course=optivelo.maronski1994_fig2(resolution_m=20.0),
    rider=optivelo.Rider.from_weight(750.0, 906.0),
    resistance=optivelo.Resistance.constant(0.189, 5.0),
    boundary=optivelo.Boundary(5 / 3.6, 55 / 3.6),
    objective=optivelo.Objective.min_energy(3600.0),
)
plan = optivelo.solve(problem, method="exact")
print(plan.summary())

# %%
# The plan has the paper's three parts: full power from the start up to the cruise
# speed, a constant cruise at 40 km/h over the whole hill (corollary 2: the cruise
# speed does not depend on the slope), and full power into the finish.
for phase in plan.phases:
    print(f"{phase.kind:<10} {phase.start_m:9.1f} m to {phase.end_m:9.1f} m")

# %%
# The admissible domain in the (x, v) plane, bounded by the curves at full power and
# coasting from A and into B and by the floor of 5 km/h, with the optimal path drawn
# bold: the paper's Fig. 3.
figure = plot_domain(optivelo.admissible_domain(problem), plan)
