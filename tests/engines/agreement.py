"""How closely two engines' plans of one problem agree, and the tight check of it.

The cross-engine tests measure the agreement of the exact engine and the collocation
engine per quantity and allow about ten times what was measured (see each test's
``MEASURED`` table), so that a degraded solver — a coarser mesh, a lost refinement, a
looser tolerance — fails the check rather than passing under a loose bound.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

import optivelo as ov

MARGIN = 10.0
"""Tolerance over the agreement measured: about ten times."""

CRUISE_MARGIN_M = 300.0
"""The cruise speed is compared this far [m] from every switching point of the exact plan."""


@dataclass(frozen=True)
class Agreement:
    """Differences between two plans of one problem (or the tolerances on them); ``None`` where not compared.

    Attributes
    ----------
    energy_rtol, time_rtol, multiplier_rtol : float
        Relative differences in energy, time and the Lagrange multiplier [-].
    cruise_kmh : float or None
        Largest speed difference [km/h] on the exact plan's cruise arcs, ``CRUISE_MARGIN_M`` from their ends.
    switch_m : float or None
        Largest difference of the phases' start and end points [m] (the phases being the same kinds).
    onset_m : float or None
        Difference of the start of the first phase of ``onset_kind`` [m] (e.g. the brake onset).
    """

    energy_rtol: float
    time_rtol: float
    multiplier_rtol: float | None = None
    cruise_kmh: float | None = None
    switch_m: float | None = None
    onset_m: float | None = None

    def times(self, factor: float = MARGIN, **floors: float) -> Agreement:
        """Each quantity times ``factor``; ``floors`` give a quantity's least tolerance (round-off) by name."""
        values = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            values[field.name] = None if value is None else max(factor * value, floors.get(field.name, 0.0))
        return Agreement(**values)

    def capped(self, **caps: float) -> Agreement:
        """The same, no tolerance looser than ``caps`` by name (a check the suite had already, kept as tight)."""
        return dataclasses.replace(self, **{name: min(getattr(self, name), cap) for name, cap in caps.items()})


def _relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b != 0.0 else abs(a - b)


def _cruise_kmh(exact: ov.Plan, other: ov.Plan) -> float | None:
    x = other.profile["distance_m"]
    inside = np.zeros(x.shape, dtype=bool)
    for phase in exact.phase("cruise"):
        inside |= (x > phase.start_m + CRUISE_MARGIN_M) & (x < phase.end_m - CRUISE_MARGIN_M)
    if not inside.any():
        return None
    theirs = np.interp(x[inside], exact.profile["distance_m"], exact.profile["speed_mps"])
    return float(np.max(np.abs(other.profile["speed_mps"][inside] - theirs)) * 3.6)


def measure(exact: ov.Plan, other: ov.Plan, onset_kind: str | None = None) -> Agreement:
    """The differences between ``other`` and the reference plan ``exact`` (see :class:`Agreement`)."""
    same_kinds = [p.kind for p in exact.phases] == [p.kind for p in other.phases]
    switch = None
    if same_kinds:
        switch = max(max(abs(a.start_m - b.start_m), abs(a.end_m - b.end_m))
                     for a, b in zip(exact.phases, other.phases, strict=True))  # fmt: skip
    onset = None
    if onset_kind is not None and exact.phase(onset_kind) and other.phase(onset_kind):
        onset = abs(exact.phase(onset_kind)[0].start_m - other.phase(onset_kind)[0].start_m)
    multiplier = None
    if exact.lagrange_multiplier and math.isfinite(exact.lagrange_multiplier):
        multiplier = _relative(other.lagrange_multiplier, exact.lagrange_multiplier)
    return Agreement(
        energy_rtol=_relative(other.energy_j, exact.energy_j),
        time_rtol=_relative(other.time_s, exact.time_s),
        multiplier_rtol=multiplier,
        cruise_kmh=_cruise_kmh(exact, other),
        switch_m=switch,
        onset_m=onset,
    )


def assert_agree(exact: ov.Plan, other: ov.Plan, tolerance: Agreement, onset_kind: str | None = None) -> Agreement:
    """Raise :class:`AssertionError` naming every quantity in which ``other`` is further from ``exact`` than allowed.

    A quantity with a tolerance must be measurable: the same phase kinds for the switching
    points, a cruise arc for the cruise speed, a phase of ``onset_kind`` in both plans.
    Returns what was measured.
    """
    found = measure(exact, other, onset_kind)
    failures = []
    for field in dataclasses.fields(tolerance):
        allowed = getattr(tolerance, field.name)
        if allowed is None:
            continue
        value = getattr(found, field.name)
        if value is None:
            failures.append(f"{field.name}: not measurable (phases {[p.kind for p in other.phases]})")
        elif not value <= allowed:
            failures.append(f"{field.name}: {value:.3g} > {allowed:.3g}")
    assert not failures, "the engines disagree: " + "; ".join(failures)
    return found
