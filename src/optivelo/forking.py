"""Forked children that go on running Python: whether to fork, and how a long-lived child keeps its memory.

``optivelo plan`` reads a course in a forked child (:mod:`optivelo.commands.overlap`) and a sweep solves in
forked workers (:mod:`optivelo.studies.sweep`). A fork copies the calling thread alone, and with it any lock
another thread held; on macOS the system libraries are not safe to fork at all. Where :func:`can_fork` says no,
each does its work another way (in this process, or in joblib's fresh workers).

A sweep's worker solves variant after variant, each allocating and freeing the same few megabytes of arrays;
:func:`keep_freed_memory` keeps glibc's allocator from handing that memory back to the system after each.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading

__all__ = ["MMAP_THRESHOLD_BYTES", "TRIM_THRESHOLD_BYTES", "can_fork", "keep_freed_memory"]

MMAP_THRESHOLD_BYTES = 32 << 20
"""Blocks from this size on are mapped apart from the heap [bytes]: glibc's largest for its own adjustment (64-bit)."""

TRIM_THRESHOLD_BYTES = 64 << 20
"""Free memory at the top of the heap kept, not given back to the system, up to this [bytes]: twice the above,
as glibc's own adjustment would set it after a block of that size."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
"""``mallopt``'s parameters (glibc's ``malloc.h``)."""


def can_fork() -> bool:
    """Whether to fork: ``os.fork`` there, not macOS (where system libraries are not safe to fork), one thread."""
    return hasattr(os, "fork") and sys.platform != "darwin" and threading.active_count() == 1


def keep_freed_memory() -> bool:
    """Have glibc's ``malloc`` keep the memory this process frees, for its next allocations; for a worker process.

    By default glibc gives the free memory at the top of its heap back to the system beyond a threshold it
    adjusts as it goes (twice the largest block it has mapped apart and freed), and the next allocation takes
    it again page by page, each page a fault zeroed by the kernel. A sweep's forked worker hit that at every
    variant: measured 2026-12-18 on ``studies.sweep`` of 1,000 Fig. 3 variants on 2 workers, 430-500 minor
    page faults a variant and 1.2-1.5 ms of its 5.1-5.6 ms of CPU in the kernel; with the thresholds fixed
    (:data:`MMAP_THRESHOLD_BYTES`, :data:`TRIM_THRESHOLD_BYTES`) 9 faults and 3.8-4.0 ms, the table the same
    to the bit. The cost: up to :data:`TRIM_THRESHOLD_BYTES` of freed memory held by the process.

    Returns
    -------
    bool
        Whether the thresholds were set: on glibc (Linux); elsewhere nothing is done.
    """
    if not _glibc():
        return False
    mallopt = ctypes.CDLL(None).mallopt
    mapped = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    return bool(mapped) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))


def _glibc() -> bool:
    """Whether the C library is glibc (no ``os.confstr`` on Windows; no such name, or none, elsewhere)."""
    try:
        return bool(os.confstr("CS_GNU_LIBC_VERSION"))
    except (AttributeError, ValueError, OSError):
        return False
