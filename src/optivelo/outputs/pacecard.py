"""The pace card: the plan as few segments as a rider can follow, with targets as a head unit shows them.

The card starts from the plan's steady segments
(:func:`~optivelo.outputs.segments.segments_frame` with ``by="steady"``) and
merges every segment a rider cannot follow -- shorter than
:data:`MIN_CARD_LENGTH_M` (200 m) *or* than :data:`MIN_CARD_DURATION_S` (20 s)
-- into a neighbour, the shortest first (by time), until none is left: into the
neighbour on the same kind of road (climb, flat or descent, by the sign of the
gradient beyond :data:`FLAT_GRADE`, 1 %), and among those (or when neither is) into
the one whose average power is closer. A short surge at full power before a
climb thus joins the climb, a coast into a corner the descent before it. A
course shorter than the minimum is one segment.

Targets are rounded as head units display and riders read them: power to
:data:`POWER_STEP_W` (5 W), speed to :data:`SPEED_STEP_KMH` (0.5 km/h), grade to
0.1 %; a value that rounds to zero is written ``0``, never ``-0``. The FIT
workout (:func:`~optivelo.outputs.exports.fit_bytes`) is built from the card's
rows and rounded targets.

The card is computed as columns of numpy arrays (:func:`pace_card_columns`) and
printed as plain text (:func:`pace_card_text`) without pandas, which ``optivelo
plan`` needs only to write files; :func:`pace_card` and :func:`format_pace_card`
give the same as pandas tables.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from optivelo.arrays import FloatArray
from optivelo.outputs.segments import format_clock, segment_bounds, segment_columns
from optivelo.ride.plan import Plan

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "FLAT_GRADE",
    "MIN_CARD_DURATION_S",
    "MIN_CARD_LENGTH_M",
    "POWER_STEP_W",
    "SPEED_STEP_KMH",
    "format_pace_card",
    "format_pace_card_columns",
    "pace_card",
    "pace_card_columns",
    "pace_card_text",
    "round_to",
]

MIN_CARD_LENGTH_M = 200.0
"""No segment of the card is shorter than this [m] (unless the course is)."""
MIN_CARD_DURATION_S = 20.0
"""No segment of the card lasts less than this [s] (unless the ride does)."""
FLAT_GRADE = 0.01
"""Segments steeper than this (up or down) are climbs or descents when merging [-]."""
POWER_STEP_W = 5.0
"""Power targets are rounded to this [W]."""
SPEED_STEP_KMH = 0.5
"""Speed targets are rounded to this [km/h]."""


def round_to(values: ArrayLike, step: float) -> FloatArray:
    """Values rounded to the nearest multiple of ``step``, with no negative zero.

    Examples
    --------
    >>> round_to(np.array([-0.4, 247.4, 247.6, 2.0]), 5.0).tolist()
    [0.0, 245.0, 250.0, 0.0]
    """
    return np.round(np.asarray(values, dtype=float) / step) * step + 0.0


def pace_card(
    plan: Plan, min_length_m: float = MIN_CARD_LENGTH_M, min_duration_s: float = MIN_CARD_DURATION_S
) -> pd.DataFrame:
    """The plan's pace card: steady segments merged until none is too short to follow (see the module).

    Parameters
    ----------
    plan : Plan
        The ride.
    min_length_m, min_duration_s : float
        The shortest segment [m] and the briefest [s] a rider can follow.

    Returns
    -------
    pandas.DataFrame
        The columns of :data:`~optivelo.outputs.segments.SEGMENT_COLUMNS`, and the
        rounded targets ``target_power_w`` [W] and ``target_speed_kmh`` [km/h].
    """
    import pandas as pd

    return pd.DataFrame(pace_card_columns(plan, min_length_m, min_duration_s))


def pace_card_columns(
    plan: Plan, min_length_m: float = MIN_CARD_LENGTH_M, min_duration_s: float = MIN_CARD_DURATION_S
) -> dict[str, Any]:
    """The columns of :func:`pace_card` (numpy arrays, and a list of str for ``phase``), without pandas."""
    bounds = segment_bounds(plan, by="steady")
    length = np.diff(bounds)
    time = np.interp(bounds, plan.profile["distance_m"], plan.profile["time_s"])
    energy = np.interp(bounds, plan.profile["distance_m"], plan.profile["energy_j"])
    rise = np.diff(np.interp(bounds, plan.profile["distance_m"], plan.profile["elevation_m"]))
    pieces = [
        [float(a), float(b), float(e), float(h)]
        for a, b, e, h in zip(length, np.diff(time), np.diff(energy), rise, strict=True)
    ]
    keep = list(bounds)
    while len(pieces) > 1:
        short = [k for k, (m, s, _, _) in enumerate(pieces) if m < min_length_m or s < min_duration_s]
        if not short:
            break
        k = min(short, key=lambda i: pieces[i][1])
        other = _neighbour(pieces, k)
        first, second = min(k, other), max(k, other)
        pieces[first] = [a + b for a, b in zip(pieces[first], pieces[second], strict=True)]
        del pieces[second]
        del keep[second]
    card = segment_columns(plan, np.asarray(keep, dtype=float))
    card["target_power_w"] = round_to(card["power_w"], POWER_STEP_W)
    card["target_speed_kmh"] = round_to(card["speed_mps"] * 3.6, SPEED_STEP_KMH)
    return card


def _neighbour(pieces: list[list[float]], k: int) -> int:
    """The neighbour segment ``k`` merges into: same kind of road first, then the closer power."""
    candidates = [i for i in (k - 1, k + 1) if 0 <= i < len(pieces)]
    if len(candidates) == 1:
        return candidates[0]

    def road(i: int) -> int:
        length, _, _, rise = pieces[i]
        grade = rise / length if length > 0.0 else 0.0
        return 0 if abs(grade) <= FLAT_GRADE else int(np.sign(grade))

    def power(i: int) -> float:
        _, duration, work, _ = pieces[i]
        return work / duration if duration > 0.0 else 0.0

    same = [i for i in candidates if road(i) == road(k)]
    pool = same if len(same) == 1 else candidates
    return min(pool, key=lambda i: abs(power(i) - power(k)))


def _kind(grade: float, phase: str, power_w: float) -> str:
    """What the segment is to a rider: climb, flat or descent, or the coast or braking it is ridden by."""
    if phase in ("coast", "brake") and power_w < POWER_STEP_W:
        return phase
    if grade > FLAT_GRADE:
        return "climb"
    return "descent" if grade < -FLAT_GRADE else "flat"


def format_pace_card(card: Mapping[str, Any]) -> pd.DataFrame:
    """The pace card in people's units, as text (km, W to 5, km/h to 0.5, %, h:mm:ss).

    Parameters
    ----------
    card : pandas.DataFrame or mapping of str to array
        What :func:`pace_card` or :func:`pace_card_columns` returned.
    """
    import pandas as pd

    return pd.DataFrame(format_pace_card_columns(card))


def format_pace_card_columns(card: Mapping[str, Any]) -> dict[str, list[str]]:
    """The columns of :func:`format_pace_card`, without pandas: a list of str each, the unit in its name."""
    low = round_to(card["power_min_w"], POWER_STEP_W)
    high = round_to(card["power_max_w"], POWER_STEP_W)
    grade = np.round(np.asarray(card["grade"], dtype=float) * 100.0, 1) + 0.0
    return {
        "#": [str(number) for number in card["segment"]],
        "from [km]": [f"{x / 1000.0:.2f}" for x in card["start_m"]],
        "length [m]": [f"{x:.0f}" for x in card["length_m"]],
        "power [W]": [f"{p:.0f}" for p in card["target_power_w"]],
        "range [W]": [f"{a:.0f}" if a == b else f"{a:.0f} to {b:.0f}" for a, b in zip(low, high, strict=True)],
        "speed [km/h]": [f"{v:.1f}" for v in card["target_speed_kmh"]],
        "grade [%]": [f"{g:+.1f}" if g != 0.0 else "0.0" for g in grade],
        "split": [format_clock(t) for t in card["split_s"]],
        "at": [format_clock(t) for t in card["elapsed_s"]],
        "road": [_kind(g, p, w) for g, p, w in zip(card["grade"], card["phase"], card["target_power_w"], strict=True)],
    }


def pace_card_text(card: Mapping[str, Any]) -> str:
    """The pace card as a plain text table: a header line, a line a segment, columns right-aligned.

    The text of pandas' ``format_pace_card(card).to_string(index=False)``, without pandas.

    Parameters
    ----------
    card : pandas.DataFrame or mapping of str to array
        What :func:`pace_card` or :func:`pace_card_columns` returned.
    """
    columns = format_pace_card_columns(card)
    widths = [max(len(name), *map(len, cells)) for name, cells in columns.items()]
    lines = [[name.rjust(width) for name, width in zip(columns, widths, strict=True)]]
    lines += [
        [cell.rjust(width) for cell, width in zip(row, widths, strict=True)]
        for row in zip(*columns.values(), strict=True)
    ]
    return "\n".join(" ".join(line) for line in lines)
