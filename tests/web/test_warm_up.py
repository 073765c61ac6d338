"""The server's warm-up: the compiled kernels a plan runs are loaded before any worker is forked."""

from __future__ import annotations

import subprocess
import sys

import pytest

KERNELS = (
    "optivelo.ride.rk4_kernel.ride_cells",  # the verification's re-simulation
    "optivelo.ride.refine_kernel.after_ride",  # its refinement of the cells between two rides
    "optivelo.ride.dopri_kernel.law_cells",  # the engines' rides of a law (the full-power ride of build_problem)
)

PROBE = """
import importlib
from optivelo.web import service
service.warm_up()
for name in {kernels!r}:
    module, _, function = name.rpartition(".")
    kernel = getattr(importlib.import_module(module), function)
    print(name, len(getattr(kernel, "signatures", [])) if hasattr(kernel, "signatures") else "not compiled")
"""


@pytest.mark.slow
def test_warm_up_loads_the_kernels_a_plan_runs_in_a_fresh_process() -> None:
    pytest.importorskip("numba", reason="without numba the kernels are plain Python: nothing to load")
    probe = subprocess.run([sys.executable, "-c", PROBE.format(kernels=KERNELS)], capture_output=True, text=True,
                           timeout=300, check=True)  # fmt: skip
    loaded = dict(line.rsplit(" ", 1) for line in probe.stdout.splitlines())
    assert set(loaded) == set(KERNELS)
    for name, signatures in loaded.items():
        assert signatures != "not compiled", name
        assert int(signatures) >= 1, name


def test_warm_up_runs_once_a_process(monkeypatch: pytest.MonkeyPatch) -> None:
    from optivelo.web import service

    planned: list[None] = []
    monkeypatch.setattr(service, "_load_kernels", lambda: planned.append(None))
    service.warm_up.cache_clear()
    try:
        service.warm_up()
        service.warm_up()
    finally:
        service.warm_up.cache_clear()  # a later warm-up plans for real
    assert len(planned) == 1
