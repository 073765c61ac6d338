"""Cells split into equal parts (optivelo.ride.cells) against a construction cell by cell."""

from __future__ import annotations

import numpy as np
import pytest

from optivelo.ride.cells import BAD_STAGE_SPLIT, MAX_SPLIT, refined_parts, split_cells

START_M = np.array([0.0, 10.0, 12.5, 40.0, 41.0])
WIDTH_M = np.array([10.0, 2.5, 27.5, 1.0, 3.0])
PARTS = np.array([1, 4, 3, 1, 7])


def direct(start_m: np.ndarray, end_m: np.ndarray, parts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The new cells' owners, starts and ends [m], built one old cell at a time with ``np.linspace``."""
    owner = np.concatenate([np.full(n, k) for k, n in enumerate(parts)])
    nodes = [np.linspace(a, b, n + 1) for a, b, n in zip(start_m, end_m, parts, strict=True)]
    return owner, np.concatenate([x[:-1] for x in nodes]), np.concatenate([x[1:] for x in nodes])


@pytest.mark.parametrize("direction", [1.0, -1.0], ids=["forward", "backward"])
def test_the_split_cells_are_the_equal_parts_of_each_cell(direction: float) -> None:
    start, width = direction * START_M, direction * WIDTH_M
    split = split_cells(start, width, PARTS)
    owner, starts, ends = direct(start, start + width, PARTS)
    np.testing.assert_array_equal(split.owner, owner)
    np.testing.assert_allclose(split.start_m, starts, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(split.start_m + split.width_m, ends, rtol=0.0, atol=1e-12)
    assert split.start_m[0] == start[0]
    np.testing.assert_array_equal(split.last, np.r_[owner[1:] != owner[:-1], True])
    np.testing.assert_array_equal(split.kept, np.repeat(PARTS == 1, PARTS))
    np.testing.assert_array_equal(split.start_m[split.kept], start[PARTS == 1])
    np.testing.assert_array_equal(split.width_m[split.kept], width[PARTS == 1])


def test_the_last_part_ends_exactly_where_the_cell_does() -> None:
    end = START_M + WIDTH_M + np.array([0.0, 1e-13, 0.0, -1e-13, 0.0])  # ends known apart from start + width
    split = split_cells(START_M, WIDTH_M, PARTS, end)
    np.testing.assert_array_equal((split.start_m + split.width_m)[split.last], end)


def test_only_the_new_cells_inputs_are_evaluated() -> None:
    inputs = np.arange(WIDTH_M.size * 6, dtype=float).reshape(WIDTH_M.size, 3, 2)
    asked: list[np.ndarray] = []

    def evaluate(start_m: np.ndarray, width_m: np.ndarray) -> np.ndarray:
        asked.append(start_m)
        return np.broadcast_to(-(start_m + width_m)[:, None, None], (start_m.size, 3, 2))

    split = split_cells(START_M, WIDTH_M, PARTS)
    rows = split.rows(inputs, evaluate)
    assert rows.shape == (PARTS.sum(), 3, 2)
    np.testing.assert_array_equal(rows[split.kept], inputs[PARTS == 1])
    np.testing.assert_array_equal(asked[0], split.start_m[~split.kept])
    ends = (split.start_m + split.width_m)[~split.kept]
    np.testing.assert_array_equal(rows[~split.kept], -np.broadcast_to(ends[:, None, None], (ends.size, 3, 2)))


def test_the_parts_follow_the_errors_up_to_the_stop() -> None:
    errors = np.array([0.5, 2.0, 1e9, 3.0, 4.0])
    width = np.array([1.0, 1.0, 1.0, 1e-8, 1.0])
    np.testing.assert_array_equal(refined_parts(errors, width, -1, False), [1, 2, MAX_SPLIT, 1, 2])
    # 1.2 * 2 ** 0.2 = 1.38 -> 2; the cell too narrow (1e-8 m) is kept whole
    np.testing.assert_array_equal(refined_parts(errors, width, 1, False), [1, 2, 1, 1, 1])
    np.testing.assert_array_equal(refined_parts(errors, width, 2, True), [1, 2, BAD_STAGE_SPLIT, 1, 1])
    np.testing.assert_array_equal(refined_parts(errors, -width, 2, True), [1, 2, BAD_STAGE_SPLIT, 1, 1])


@pytest.mark.parametrize("direction", [1.0, -1.0], ids=["forward", "backward"])
def test_the_compiled_split_of_a_pass_is_refined_parts_then_split_cells_to_the_bit(direction: float) -> None:
    from optivelo.ride.dopri_kernel import split_coarse

    rng = np.random.default_rng(5)
    for trial in range(40):
        n = int(rng.integers(1, 60))
        start = direction * np.cumsum(rng.uniform(1e-8, 30.0, n))
        width = direction * rng.uniform(1e-8, 30.0, n)
        errors = np.exp(rng.normal(0.0, 4.0, n))  # many within the tolerance, some far outside it
        stop = -1 if trial % 3 == 0 else int(rng.integers(0, n))
        bad = trial % 3 == 2
        inputs = rng.normal(size=(n, 6, 8))
        parts = refined_parts(errors, width, stop, bad)
        found = split_coarse(start, width, inputs, errors, stop, bad)
        if np.all(parts == 1):
            assert found[0].size == 0
            continue
        split = split_cells(start, width, parts)
        np.testing.assert_array_equal(found[0], split.start_m)
        np.testing.assert_array_equal(found[1], split.width_m)
        np.testing.assert_array_equal(found[3], np.flatnonzero(~split.kept))
        np.testing.assert_array_equal(found[2][split.kept], inputs[split.owner[split.kept]])
