"""Cells of integration split into equal parts: the arithmetic every cell integrator shares.

The compiled integrators (:mod:`optivelo.ride.dopri_kernel`, :mod:`optivelo.ride.rk4_kernel`,
:mod:`optivelo.engines.exact.adjoint_kernel`) ride a course over cells, each a start and
a width [m] with the inputs at its stages, and split a cell whose step misses the
tolerance into equal cells. :func:`split_cells` says where the new cells lie and which
old cell each comes from; :meth:`CellSplit.rows` carries the inputs of the cells left
whole and has the caller evaluate those of the new ones. :func:`refined_parts` says
into how many cells a Dormand-Prince pass splits each.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from optivelo.arrays import FloatArray

__all__ = [
    "BAD_STAGE_SPLIT",
    "MAX_SPLIT",
    "SMALLEST_CELL_M",
    "CellSplit",
    "cell_places",
    "refined_parts",
    "split_cells",
]

MAX_SPLIT = 64
"""A cell is split into at most this many in one pass [-]."""
BAD_STAGE_SPLIT = 8
"""Into how many a cell is split where a stage's speed is not positive [-]."""
SMALLEST_CELL_M = 1e-7
"""Cells are not split below this width [m]."""


class CellSplit(NamedTuple):
    """Cells split into equal parts (:func:`split_cells`), one entry per new cell.

    Attributes
    ----------
    owner : ndarray of int
        The old cell each new cell lies in.
    start_m : ndarray
        Where each new cell starts [m].
    width_m : ndarray
        Each new cell's width [m] (negative against the course's direction).
    last : ndarray of bool
        Whether the new cell ends where its old cell ends.
    kept : ndarray of bool
        Whether the new cell is its old cell, left whole (its inputs are still good).
    """

    owner: NDArray[np.int_]
    start_m: FloatArray
    width_m: FloatArray
    last: NDArray[np.bool_]
    kept: NDArray[np.bool_]

    def rows(self, inputs: FloatArray, evaluate: Callable[[FloatArray, FloatArray], FloatArray]) -> FloatArray:
        """The new cells' inputs: the old rows of the cells kept, ``evaluate(start_m, width_m)`` [m] for the others.

        Parameters
        ----------
        inputs : ndarray
            The old cells' inputs, one row (of any shape) per old cell.
        evaluate : callable
            The inputs of the cells starting at ``start_m`` [m], ``width_m`` [m] wide.
        """
        rows = np.empty((self.owner.size, *inputs.shape[1:]))
        rows[self.kept] = inputs[self.owner[self.kept]]
        fresh = np.flatnonzero(~self.kept)
        rows[fresh] = evaluate(self.start_m[fresh], self.width_m[fresh])
        return rows


def cell_places(parts: NDArray[np.int_]) -> tuple[NDArray[np.int_], NDArray[np.int_]]:
    """For cells split into ``parts`` cells each: each new cell's old cell, and its place in it (0 first).

    Examples
    --------
    >>> owner, offset = cell_places(np.array([1, 3, 2]))
    >>> owner.tolist(), offset.tolist()
    ([0, 1, 1, 1, 2, 2], [0, 0, 1, 2, 0, 1])
    """
    owner = np.repeat(np.arange(parts.size), parts)
    offset = np.arange(owner.size) - np.repeat(np.cumsum(parts) - parts, parts)
    return owner, offset


def split_cells(
    start_m: FloatArray, width_m: FloatArray, parts: NDArray[np.int_], end_m: FloatArray | None = None
) -> CellSplit:
    """Each cell split into ``parts`` equal cells, in order.

    The ``k``-th part of a cell starts at ``a + k (h / n)`` [m] for a cell from ``a``
    [m], ``h`` [m] wide, split into ``n``; each part but the last is ``h / n`` wide up
    to rounding, and the last ends where the cell did.

    Parameters
    ----------
    start_m : ndarray
        Where each cell starts [m].
    width_m : ndarray
        Each cell's width [m] (negative for cells ridden against the course's direction).
    parts : ndarray of int
        Into how many cells to split each, at least 1.
    end_m : ndarray, optional
        Where each cell ends [m], where that is known more exactly than
        ``start_m + width_m`` (the samples of a course); by default that sum.

    Returns
    -------
    CellSplit
        The new cells: their old cells, starts [m], widths [m], and which are ends of
        old cells and which old cells left whole.
    """
    owner, offset = cell_places(parts)
    last = offset == parts[owner] - 1
    width = width_m[owner] / parts[owner]
    start = start_m[owner] + offset * width
    end = start_m[owner] + width_m[owner] if end_m is None else end_m[owner]
    return CellSplit(owner, start, np.where(last, end, start + width) - start, last, parts[owner] == 1)


def refined_parts(errors: FloatArray, width_m: FloatArray, stop: int, bad_stage: bool) -> NDArray[np.int_]:
    """Into how many cells to split each after a Dormand-Prince pass: by the step's error over its tolerance.

    A step's local error goes as ``h^5``: a cell whose error over the tolerance is
    ``e > 1`` is split into ``ceil(1.2 e^(1/5))`` (2 to :data:`MAX_SPLIT`). Cells after
    the pass's stop are left whole; the cell where a stage's speed was not positive
    (``bad_stage``, at ``stop``) into :data:`BAD_STAGE_SPLIT`. No cell narrower than
    :data:`SMALLEST_CELL_M` is split.

    Parameters
    ----------
    errors : ndarray
        Each cell's error estimate over its tolerance [-], up to the stop.
    width_m : ndarray
        The cells' widths [m] (negative against the course's direction).
    stop : int
        The cell where the pass stopped, or -1 where it rode them all.
    bad_stage : bool
        Whether it stopped because a stage's speed in cell ``stop`` was not positive.
    """
    end = width_m.size if stop < 0 else stop + (0 if bad_stage else 1)
    parts = np.ones(width_m.size, dtype=int)
    coarse = np.flatnonzero(errors[:end] > 1.0)
    if coarse.size == 0 and not bad_stage:  # every cell within its tolerance: none split
        return parts
    parts[coarse] = np.minimum(np.maximum(np.ceil(1.2 * errors[coarse] ** 0.2), 2), MAX_SPLIT).astype(int)
    if bad_stage:
        parts[stop] = BAD_STAGE_SPLIT
    parts[np.abs(width_m) < SMALLEST_CELL_M] = 1
    return parts
