"""Shared fixtures: the paper's Fig. 3 solution (builders in ``tests.helpers``)."""

from __future__ import annotations

import pytest

import optivelo as ov
from tests.helpers import paper_problem


@pytest.fixture(scope="session")
def fig3_plan() -> ov.Plan:
    """The paper's Fig. 3 solution by the exact engine."""
    return ov.solve(paper_problem(), "exact")
