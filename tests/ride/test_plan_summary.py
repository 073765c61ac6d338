"""The summary a rider reads: consecutive short phases (a corner's switches) on one line, the plan's phases kept."""

from __future__ import annotations

import dataclasses

import optivelo as ov
from optivelo.ride.plan import SHORT_PHASE_M, Phase
from optivelo.studies.examples import maronski1994_fig3_problem


def test_consecutive_short_phases_are_one_line_and_a_lone_short_one_keeps_its_kind() -> None:
    plan = ov.solve(maronski1994_fig3_problem(), "exact")
    phases = (
        Phase("max-power", 0.0, 48.0),
        Phase("cruise", 48.0, 20_000.0),
        Phase("coast", 20_000.0, 20_001.0),
        Phase("brake", 20_001.0, 20_001.5),
        Phase("coast", 20_001.5, 20_003.0),
        Phase("cruise", 20_003.0, 30_000.0),
        Phase("coast", 30_000.0, 30_000.0 + 0.5 * SHORT_PHASE_M),
        Phase("cruise", 30_000.0 + 0.5 * SHORT_PHASE_M, 39_826.0),
        Phase("max-power", 39_826.0, 40_000.0),
    )
    lines = dataclasses.replace(plan, phases=phases).summary().splitlines()
    rows = lines[lines.index("  phases:") + 1: -1]
    assert len(rows) == 7  # nine phases, the three consecutive short ones on one line
    folded = rows[2]
    assert folded.split()[:5] == ["3", "short", "20.000", "-", "20.003"]
    assert folded.endswith("(brake, coast)")
    assert rows[4].split()[0] == "coast"  # alone between two long phases: its own line
    assert [p.kind for p in dataclasses.replace(plan, phases=phases).phases].count("coast") == 3
