"""Whether this process may fork a child that goes on running Python: the one rule of every fork optivelo makes.

``optivelo plan`` reads a course in a forked child (:mod:`optivelo.commands.overlap`) and a sweep solves in
forked workers (:mod:`optivelo.studies.sweep`). A fork copies the calling thread alone, and with it any lock
another thread held; on macOS the system libraries are not safe to fork at all. Where :func:`can_fork` says no,
each does its work another way (in this process, or in joblib's fresh workers).
"""

from __future__ import annotations

import os
import sys
import threading

__all__ = ["can_fork"]


def can_fork() -> bool:
    """Whether to fork: ``os.fork`` there, not macOS (where system libraries are not safe to fork), one thread."""
    return hasattr(os, "fork") and sys.platform != "darwin" and threading.active_count() == 1
