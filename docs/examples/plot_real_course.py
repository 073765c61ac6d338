"""
A real course: a time trial on a GPS track
==========================================

Part 2 of ``korita-zbevnica.gpx``, a GPS recording bundled with optivelo: a 6.3 km
out and back between 753 m and 1017 m of altitude, with grades to 18 %. An 80 kg
rider with 900 W at most, a drag area of 0.3 m² and a rolling coefficient of 0.004,
with brakes of 3 m/s², rides it on the least time for 300 kJ in a 4 m/s wind from the
west, from a standing start to 29 km/h at the finish.

This is ``examples/korita-time-trial.toml`` as a dict, on a coarse 100 m grid to keep
the page quick. The exact construction does not plan this course (its steep sections
lie too close to the start), so the collocation engine solves it.
"""

import optivelo
from optivelo.outputs.plotting import plot_plan

scenario = {
    "course": {"file": "korita-zbevnica.gpx", "part": 2, "resolution_m": 100},
    "rider": {"mass_kg": 80, "max_power_w": 900, "brake_deceleration_mps2": 3.0},
    "resistance": {"cda_m2": 0.3, "crr": 0.004},
    "wind": {"speed_mps": 4.0, "from_deg": 270},
    "boundary": {"start_speed_mps": 1.389, "end_speed_mps": 8.0},
    "objective": {"kind": "min-time", "energy_j": 300_000},
}
plan = optivelo.solve_scenario(scenario, method="collocation")
print(plan.summary())

# %%
# The plan was re-simulated through the state equation before it was returned; the
# largest differences found:
for quantity, difference in plan.verification.items():
    print(f"{quantity:<16} {difference:.1e}")

# %%
# Elevation, speed and power along the course, the phases shaded: full power up the
# climbs, coasting down the long descent, a cruise where the road allows it.
figure = plot_plan(plan)
