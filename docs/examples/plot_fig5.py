"""
The paper's Fig. 5: cruise speed on a windy track
=================================================

Maroński's second example: a flat circular track ridden at an average of 40 km/h
from a flying start, in a wind of constant speed and direction. The wind relative to
the rider changes with the angular position ``δ`` on the track, and so does the
optimal cruise speed: slower into the head wind, faster with the tail wind — unlike
the still air of Fig. 3, where it is constant.

The drag acts along the relative air velocity and is projected onto the track, so a
cross wind costs energy too.
"""

import optivelo
from optivelo.studies.examples import EXAMPLES, maronski1994_fig5_problem

# %%
# One lap in a 3 m/s wind blowing from the heading at the start (a head wind at
# ``δ = 0``, a tail wind at ``δ = 180°``), solved exactly:
plan = optivelo.solve(maronski1994_fig5_problem(3.0), method="exact")
print(plan.summary())

# %%
# The whole figure: the optimal cruise speed against ``δ``, one line per wind speed
# from 1 to 5 m/s.
result = EXAMPLES["maronski1994-fig5"].run()
print(result.summary())
figure = result.plot()
