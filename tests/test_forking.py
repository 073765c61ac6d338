"""A worker's memory: glibc's allocator keeps what a solve frees for the next (optivelo.forking.keep_freed_memory)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from optivelo import forking

CYCLES = """
import resource
import numpy as np
from optivelo.forking import keep_freed_memory

kept = keep_freed_memory()
block = 10 * 2**20 // 8  # 10 MiB of floats: mapped apart and trimmed back to the system by glibc's defaults
np.ones(block)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    np.ones(block)  # allocated, written, freed
print(kept, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def test_a_worker_takes_the_memory_it_freed_again_without_page_faults() -> None:
    if sys.platform != "linux":
        pytest.skip("glibc's allocator only")
    done = subprocess.run([sys.executable, "-c", CYCLES], capture_output=True, text=True, timeout=120, check=True)
    kept, faults = done.stdout.split()
    if kept != "True":
        pytest.skip("not glibc")
    assert int(faults) < 20, f"{faults} minor page faults over 20 cycles of 10 MiB (2,560 pages each)"


def test_nothing_is_done_where_the_c_library_is_not_glibc(monkeypatch: pytest.MonkeyPatch) -> None:
    def not_here(name: str) -> str:
        raise ValueError(f"unrecognized configuration name {name!r}")

    monkeypatch.setattr(os, "confstr", not_here)
    assert forking.keep_freed_memory() is False
