"""What the exact constructions of problems on one course, rider, resistance and wind share: inputs and boundary arcs.

A sweep over the target time (or the energy) solves problems that differ in their
objective alone: the model's inputs on the grid and the boundary arcs out of A and
into B (at full power or coasting, from ``v_A`` or ``v_B``) are the same for all of
them. :func:`shared_tables` keeps them for the last few such sets of objects, found by
identity (``problem.course is ...``): the model's objects are frozen, and a variant
made by ``dataclasses.replace`` keeps the ones it does not change. An arc's state at
a distance does not depend on how far it has been integrated (its pieces follow from
its origin in the same order whoever asks), so a problem that finds it integrated
further takes the same switching points from it as from its own: the plans are the
same to the bit as without sharing.

The tables are kept in the main thread alone (a web server's worker threads share
nothing: none extends an arc another reads, and their tables do not pile up thread by
thread; a sweep's worker processes solve in their main threads), for at most
:data:`SHARED_SETS` sets of :data:`SHARED_ARCS` arcs, and not for grids over
:data:`MAX_SHARED_POINTS` points (their memory).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

from optivelo.model.problem import CourseInputs, Problem
from optivelo.ride.arcs import BoundaryArc

__all__ = ["MAX_SHARED_POINTS", "SHARED_ARCS", "SHARED_SETS", "ArcKey", "SharedTables", "shared_tables"]

ArcKey = tuple[bool, float, float, float]
"""A boundary arc by ``(forward, eta, v at its origin [m/s], v_min [m/s])``."""

MAX_SHARED_POINTS = 50_000
"""Grids with more points than this share nothing [-] (their inputs take 64 bytes a point, an arc up to 500)."""

SHARED_ARCS = 4
"""Boundary arcs kept per set, the least recently used dropped first [-] (a sweep over ``v_B`` makes one each)."""

SHARED_SETS = 2
"""Sets of course, rider, resistance and wind whose tables are kept, the least recently used dropped first [-]."""


@dataclass
class SharedTables:
    """The inputs on the grid and the boundary arcs of one course, rider, resistance, wind and gravity.

    Attributes
    ----------
    owners : tuple
        The course, rider, resistance and wind the tables belong to (held, so that their identities stay
        theirs); the gravity is in the key.
    inputs : CourseInputs
        ``problem.inputs(course.distance_m)``; read, never written.
    arcs : OrderedDict
        Boundary arcs by :data:`ArcKey`, integrated as far as any problem asked (see :meth:`arc`).
    """

    owners: tuple[object, ...]
    inputs: CourseInputs
    arcs: OrderedDict[ArcKey, BoundaryArc] = field(default_factory=OrderedDict)

    def arc(self, key: ArcKey, make: Callable[[], BoundaryArc]) -> BoundaryArc:
        """The arc of ``key``, made by ``make`` if it is not kept; the last :data:`SHARED_ARCS` used are kept."""
        arc = self.arcs.get(key)
        if arc is None:
            arc = self.arcs[key] = make()
            while len(self.arcs) > SHARED_ARCS:
                self.arcs.popitem(last=False)
        else:
            self.arcs.move_to_end(key)
        return arc


_KEPT: OrderedDict[tuple[float, ...], SharedTables] = OrderedDict()
"""The tables kept, by the identities of their owners and the gravity, the most recently used last."""


def shared_tables(problem: Problem) -> SharedTables | None:
    """The tables of the problem's course, rider, resistance, wind and gravity, made at the first call.

    ``None`` (nothing shared) outside the main thread and for a grid of more than
    :data:`MAX_SHARED_POINTS` points.
    """
    grid = problem.course.distance_m
    if grid.size > MAX_SHARED_POINTS or threading.current_thread() is not threading.main_thread():
        return None
    kept = _KEPT
    owners = (problem.course, problem.rider, problem.resistance, problem.wind)
    key = (*(id(owner) for owner in owners), problem.gravity_mps2)
    tables = kept.get(key)
    if tables is not None and all(a is b for a, b in zip(tables.owners, owners, strict=True)):
        kept.move_to_end(key)
        return tables
    tables = SharedTables(owners, problem.inputs(grid))
    kept[key] = tables
    while len(kept) > SHARED_SETS:
        kept.popitem(last=False)
    return tables
