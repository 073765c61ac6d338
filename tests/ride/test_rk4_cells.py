"""The verification's compiled cell splitting against the shared numpy split, and its inlined stage helpers."""

from __future__ import annotations

import numpy as np
import pytest

from optivelo.model.kernels import power_table
from optivelo.model.rider import Rider
from optivelo.ride import rk4_kernel
from optivelo.ride.cells import split_cells


def cells_and_parts(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    edges = np.cumsum(np.concatenate(([12.5], rng.uniform(0.01, 40.0, 200))))
    return edges[:-1], edges[1:], rng.integers(1, 9, edges.size - 1)


def test_the_compiled_split_lies_where_the_numpy_split_does_and_leaves_no_gap() -> None:
    for seed in range(5):
        start, end, parts = cells_and_parts(seed)
        new_start, new_end, owner, last = rk4_kernel.split_cells(start, end, end - start, parts)
        reference = split_cells(start, end - start, parts, end)
        np.testing.assert_array_equal(owner, reference.owner)
        np.testing.assert_array_equal(last, reference.last)
        np.testing.assert_allclose(new_start, reference.start_m, rtol=1e-14)
        np.testing.assert_allclose(new_end, reference.start_m + reference.width_m, rtol=1e-14)
        assert np.array_equal(new_start[1:], new_end[:-1])  # each cell starts where the one before ends, to the bit
        assert np.array_equal(new_end[last], end)
        assert np.array_equal(new_start[np.r_[True, last[:-1]]], start)


def test_the_compiled_split_and_its_plain_loop_agree_to_the_bit() -> None:
    start, end, parts = cells_and_parts(7)
    compiled = rk4_kernel.split_cells(start, end, end - start, parts)
    plain = rk4_kernel.split_cells.py_func(start, end, end - start, parts)  # type: ignore[attr-defined]
    for a, b in zip(compiled, plain, strict=True):
        np.testing.assert_array_equal(a, b)


def test_an_inlined_stage_called_from_python_is_its_plain_function() -> None:
    knots, coefficients = power_table(Rider(76.0, 906.0))  # type: ignore[misc]
    row = np.array([0.189, 1.5, 0.5, 5.0, 0.01, 12.0, 0.8, 0.0])
    compiled = rk4_kernel.first_stage(9.0, row, 1.0 / 76.0, knots, coefficients)
    plain = rk4_kernel.first_stage.py_func(9.0, row, 1.0 / 76.0, knots, coefficients)  # type: ignore[attr-defined]
    np.testing.assert_allclose(compiled, plain, rtol=1e-15)
    relative = 9.0 - 1.5
    drag = 0.189 * np.hypot(relative, 0.5) * relative
    rolling = 5.0 + 0.01 * 9.0
    rate = (0.8 * 906.0 / 9.0 - drag - rolling - 12.0) / (76.0 * 9.0)  # eq. (8)
    np.testing.assert_allclose(compiled, (rate, 0.8 * 906.0, drag, rolling), rtol=1e-14)


def test_cells_split_at_the_knots_inside_them_end_at_every_knot_and_cell_end() -> None:
    rng = np.random.default_rng(3)
    edges = np.sort(rng.uniform(0.0, 1_000.0, 40))
    knots = np.sort(rng.uniform(0.0, 1_000.0, 300))
    start, end = edges[:-1], edges[1:]
    first = np.searchsorted(knots, start, side="right")
    parts = np.maximum(np.searchsorted(knots, end, side="left") - first, 0) + 1
    bare = (np.empty(0), np.empty(0), 4e-3, 0.5, 64)  # no expected speeds: the split at the knots alone
    new_start, new_end, owner, last = rk4_kernel.program_cells(start, end, knots, 0.0, *bare)
    inside = knots[(knots > edges[0]) & (knots < edges[-1])]
    np.testing.assert_array_equal(new_end, np.union1d(inside, end))  # every knot inside and every cell's end, in order
    assert np.array_equal(new_start[1:], new_end[:-1])
    assert np.array_equal(new_start[0], start[0])
    np.testing.assert_array_equal(new_end[last], end)
    np.testing.assert_array_equal(np.bincount(owner, minlength=start.size), parts)


def test_a_launch_step_cut_at_a_node_ends_on_it_as_brents_method_finds() -> None:
    """``cut_width`` (Illinois) against scipy's Brent's method on the same step's reach, from standing on a climb."""
    from scipy.optimize import brentq

    knots, coefficients = power_table(Rider(76.0, 906.0))  # type: ignore[misc]
    rows = np.tile(np.array([0.189, 0.0, 0.0, 5.0, 0.0, 30.0, 1.0, 0.0]), (4, 1))
    positions = np.empty(4)
    state = (2.0, 0.0, 0.0, 0.0, 0.0)

    def reach(width: float) -> float:
        return float(rk4_kernel.launch_step(0.0, width, state, rows, positions, 76.0, knots, coefficients)[0])

    for node in (2.0 + 1e-6, 2.003, 2.02):
        width = rk4_kernel.cut_width(0.0, 1.0, reach(1.0), state, rows, positions, node, 76.0, knots, coefficients)
        assert 0.0 <= reach(width) - node <= 4.0 * np.finfo(float).eps * node
        assert width == pytest.approx(brentq(lambda w, node=node: reach(w) - node, 0.0, 1.0, xtol=1e-15), rel=1e-9)


def knot_then_speed_split(
    start: np.ndarray, end: np.ndarray, knots: np.ndarray, at: np.ndarray, speed: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The two splits one after the other in numpy: at the knots inside, then by the change of the expected speed."""
    margin, change, slowest = 1e-6, 4e-3, 0.5
    first = np.searchsorted(knots, start + margin, side="right")
    parts = np.maximum(np.searchsorted(knots, end - margin, side="left") - first, 0) + 1
    a, b, owner, last = _split_at_knots(start, end, knots, first, parts)
    va, vb = np.interp(a, at, speed), np.interp(b, at, speed)
    more = np.clip(np.ceil(np.abs(vb - va) / (change * np.maximum(np.minimum(va, vb), slowest))), 1, 64).astype(int)
    a2, b2, owner2, last2 = rk4_kernel.split_cells(a, b, b - a, more)
    return a2, b2, owner[owner2], last[owner2] & last2


def test_the_one_pass_split_of_a_program_is_the_two_splits_one_after_the_other_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    for seed in range(4):
        start, end, _ = cells_and_parts(seed)
        knots = np.sort(rng.uniform(start[0] - 5.0, end[-1] + 5.0, 150))
        knots = np.concatenate((knots, start[::7], end[::11] + 1e-7))  # knots on a cell's end, and within the margin
        knots.sort()
        at = np.linspace(start[0] - 1.0, end[-1] + 1.0, 500)
        speed = 8.0 + 3.0 * np.sin(at / 37.0) + (seed == 0) * np.where(at < 100.0, 0.0, 1.0)  # a jump in one
        reference = knot_then_speed_split(start, end, knots, at, speed)
        for kernel in (rk4_kernel.program_cells, rk4_kernel.program_cells.py_func):  # type: ignore[attr-defined]
            found = kernel(start, end, knots, 1e-6, at, speed, 4e-3, 0.5, 64)
            for a, b in zip(found, reference, strict=True):
                np.testing.assert_array_equal(a, b)
        bare = rk4_kernel.program_cells(start, end, knots, 1e-6, np.empty(0), np.empty(0), 4e-3, 0.5, 64)
        assert np.array_equal(bare[0], _split_at_knots(start, end, knots, *_first_and_parts(start, end, knots))[0])


def _split_at_knots(
    start: np.ndarray, end: np.ndarray, knots: np.ndarray, first: np.ndarray, parts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each cell split into ``parts`` at the knots ``first, first + 1, ...`` inside it, the last at its end."""
    a: list[float] = []
    b: list[float] = []
    owner: list[int] = []
    last: list[bool] = []
    for i, n in enumerate(parts):
        ends = [*knots[first[i]:first[i] + n - 1], end[i]]
        a += [start[i], *ends[:-1]]
        b += ends
        owner += [i] * n
        last += [False] * (n - 1) + [True]
    return np.array(a), np.array(b), np.array(owner), np.array(last)


def _first_and_parts(start: np.ndarray, end: np.ndarray, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    first = np.searchsorted(knots, start + 1e-6, side="right")
    return first, np.maximum(np.searchsorted(knots, end - 1e-6, side="left") - first, 0) + 1


def test_the_points_of_cells_end_to_end_are_held_once_and_of_others_each_on_its_own() -> None:
    start, end, _ = cells_and_parts(2)
    points, index, chained = rk4_kernel.cell_points(start, end - start, end)
    x = start[:, None] + (end - start)[:, None] * np.asarray(rk4_kernel.POINTS)[None, :]
    x[:, -1] = end
    assert chained
    assert points.size == 4 * start.size + 1
    np.testing.assert_array_equal(points[index], x)
    apart = np.arange(0, start.size, 2)
    points, index, chained = rk4_kernel.cell_points(start[apart], (end - start)[apart], end[apart])
    assert not chained
    assert points.size == 5 * apart.size
    np.testing.assert_array_equal(points[index], x[apart])
