"""Work done in a forked child process while the command goes on: its result handed back pickled.

``optivelo plan`` reads and cleans its course in a child while it loads the engines
(numba, CasADi, scipy), two costs of some 0.6 s each that otherwise follow one
another on a machine with a second core free. The child is a fork of the command
as it stands (nothing is imported again, and the child computes exactly what the
command would); only a result is handed back, never an error: where the child
fails in any way (an error, a crash, a result that does not pickle), the command
does the work itself, and so raises its own error as it would have without a
child. Where there is no ``os.fork``, on macOS (whose system libraries are not
safe to fork), or where the process runs other threads (a fork copies only the
calling thread, and with it any lock another thread held), the work is done in
the process itself, when asked for.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Callable
from typing import Generic, TypeVar

from optivelo.forking import can_fork

__all__ = ["ForkedCall"]

_T = TypeVar("_T")


class ForkedCall(Generic[_T]):
    """``function()`` started in a forked child at construction; :meth:`result` waits for it.

    Parameters
    ----------
    function : callable
        The work, without arguments; its result must pickle.
    """

    def __init__(self, function: Callable[[], _T]) -> None:
        self._function = function
        self._pid: int | None = None
        self._pipe = -1
        if not can_fork():
            return
        read_end, write_end = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: the work, its result down the pipe, then out without Python's exit handlers
            os.close(read_end)  # (nor its buffers: what the parent had not yet printed is never printed twice)
            os._exit(_child(function, write_end))
        os.close(write_end)
        self._pid, self._pipe = pid, read_end

    def result(self) -> _T:
        """The child's result; the work done here where there is no child or it failed."""
        pid, self._pid = self._pid, None
        if pid is None:
            return self._function()
        payload, status = b"", 1
        try:
            with os.fdopen(self._pipe, "rb") as pipe:
                payload = pipe.read()
            status = os.waitpid(pid, 0)[1]
            pid = None
        finally:
            if pid is not None:  # interrupted (the time budget, ^C): the child is not needed any more
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
        if status != 0 or not payload:
            return self._function()
        result: _T = pickle.loads(payload)
        return result

    def close(self) -> None:
        """End a child still running (its result not asked for: the command failed meanwhile)."""
        pid, self._pid = self._pid, None
        if pid is not None:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(self._pipe)


def _child(function: Callable[[], object], pipe: int) -> int:
    """Run the work in the child and write its pickled result to ``pipe``: the child's exit status."""
    try:
        payload = pickle.dumps(function(), protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(pipe, "wb") as out:
            out.write(payload)
    except BaseException:  # any failure: the parent does the work itself, and says what failed
        return 1
    return 0
