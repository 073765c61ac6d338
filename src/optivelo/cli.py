"""The command line: ``optivelo solve SCENARIO.toml`` and ``optivelo example NAME``.

Exit codes: 0 on success, 2 for bad input (:class:`~optivelo.errors.InputError`
or bad arguments), 1 when the solve fails (infeasible, not admissible, not
verified, over its time budget ``--max-seconds``), an output cannot be written or
memory runs out, 3 for an internal error -- a bug: the message asks for a report
with the input files, and no traceback is printed (``OPTIVELO_TRACEBACK=1`` shows it).

The command line runs its linear algebra on one thread: unless the user set them,
``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` are set to 1 before numpy, scipy
and IPOPT are loaded (:data:`THREAD_VARIABLES`). The solves are sparse and small
per factorisation: more threads did not shorten them, their spinning only took
the other cores (on the 41 km plan of the README, the same wall time, a third less
processor time). Only :func:`main` sets them: a program using optivelo as a library
keeps its own.
Outputs are written only after a successful solve, so a failed run leaves no JSON
and no plot behind.

The program itself (the ``optivelo`` script and ``python -m optivelo``) is
:func:`run`: :func:`main`, then the process ends without the interpreter's
teardown (:func:`end_process`).
"""

from __future__ import annotations

import argparse
import atexit
import os
import sys
import textwrap
import threading
from collections.abc import MutableMapping, Sequence
from typing import NoReturn

from optivelo import __version__
from optivelo.budget import add_max_seconds, time_budget
from optivelo.commands import calibrate as calibrate_command
from optivelo.commands import fitness as fitness_command
from optivelo.commands import plan as plan_command
from optivelo.commands import serve as serve_command
from optivelo.commands import sweep as sweep_command
from optivelo.errors import InputError, OptiveloError

__all__ = ["THREAD_VARIABLES", "cap_threads", "end_process", "main", "run"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_OUTPUT_LOST = 120
"""The exit code when standard output or error cannot be flushed at the end (closed by its reader:
``| head``), as Python's own exit gives."""

ISSUES_URL = "https://github.com/optivelo/optivelo/issues"
"""Where bugs are reported."""

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
"""The thread counts of OpenMP and OpenBLAS (numpy's, and IPOPT's in CasADi) the command line sets to 1 if unset."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The exit code: 0 on success, 1 for a failed solve, an unwritable
        output or too little memory, 2 for bad input, 3 for an internal error.
    """
    cap_threads(os.environ)
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exit_:  # --help, --version and argument errors
        return exit_.code if isinstance(exit_.code, int) else EXIT_BAD_INPUT
    try:
        with time_budget(getattr(args, "max_seconds", None), "the command"):
            args.command(args)
    except InputError as error:
        return _fail(error, EXIT_BAD_INPUT)
    except (OptiveloError, OSError) as error:
        return _fail(error, EXIT_FAILED)
    except MemoryError:
        return _fail(MemoryError("out of memory: the input is too large; coarsen resolution_m (--resolution)"), 1)
    except Exception as error:  # the last resort: a bug, reported without a traceback
        return _internal_error(error, args)
    return EXIT_OK


def run() -> NoReturn:
    """The program ``optivelo`` (its script and ``python -m optivelo``): :func:`main`, then :func:`end_process`."""
    end_process(main())


def end_process(code: int) -> NoReturn:
    """End the process with exit code ``code``, without the interpreter's teardown.

    The exit handlers (:mod:`atexit`) run and standard output and error are flushed,
    as at a normal exit; then the process ends (:func:`os._exit`) without freeing,
    module by module, the objects numba, CasADi and scipy leave behind. After the
    41 km plan of the README that teardown took 0.34-0.52 s, a sixth of the
    command's wall time, once everything had been printed and written. Nothing is
    lost by skipping it: the commands write their files whole and close them before
    they return. Where another thread still runs, the process exits as Python does
    (which waits for it).

    Parameters
    ----------
    code : int
        The exit code; :data:`EXIT_OUTPUT_LOST` instead of 0 when a stream cannot be
        flushed.
    """
    if threading.active_count() > 1:
        raise SystemExit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # closed by its reader (| head) or by the program
            code = code or EXIT_OUTPUT_LOST
    os._exit(code)


def cap_threads(environment: MutableMapping[str, str]) -> None:
    """Set each of :data:`THREAD_VARIABLES` the user has not set to one thread.

    Takes effect on the libraries loaded after it (OpenBLAS and OpenMP read the
    variables when they start), which is why :func:`main` calls it first.

    Parameters
    ----------
    environment : mutable mapping
        The process's environment, ``os.environ``.
    """
    for name in THREAD_VARIABLES:
        environment.setdefault(name, "1")


def _internal_error(error: Exception, args: argparse.Namespace) -> int:
    """Report a bug: what failed, and the input files to send with the report."""
    inputs = [str(getattr(args, key)) for key in ("scenario", "course", "rider", "ride") if getattr(args, key, None)]
    given = f" with the input at {', '.join(inputs)}" if inputs else " with the command line"
    print(
        f"internal error: {type(error).__name__}: {error}\n"
        f"This is a bug in optivelo {__version__}; please report it at {ISSUES_URL}{given}.",
        file=sys.stderr,
    )
    if os.environ.get("OPTIVELO_TRACEBACK"):
        import traceback  # here: only a bug needs it

        traceback.print_exception(error, file=sys.stderr)
    return EXIT_INTERNAL


def _fail(error: Exception, code: int) -> int:
    """Report an error on stderr and give the exit code."""
    print(f"error: {error}", file=sys.stderr)
    return code


def _parser() -> argparse.ArgumentParser:
    """Build the argument parser with its subcommands."""
    parser = argparse.ArgumentParser(
        prog="optivelo", description="Optimal speed and power along a cycling course (Maroński 1994)."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(title="commands", required=True, metavar="COMMAND")

    solve = commands.add_parser("solve", help="solve a scenario file and print the plan")
    solve.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario (docs/reference/scenario.rst)")
    solve.add_argument("--method", default="exact", help="the engine (default: %(default)s)")
    _add_outputs(solve, "the plan")
    add_max_seconds(solve)
    solve.set_defaults(command=_solve)

    example = commands.add_parser("example", help="run one of the paper's worked examples")
    example.add_argument("name", nargs="?", metavar="NAME", help="the example (see --list)")
    example.add_argument("--list", action="store_true", help="list the examples and exit")
    _add_outputs(example, "the result")
    example.set_defaults(command=_example)
    for command in (plan_command, calibrate_command, fitness_command, sweep_command, serve_command):
        command.add_parser(commands)
    return parser


def _add_outputs(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the ``--json`` and ``--plot`` options."""
    parser.add_argument("--json", metavar="OUT", help=f"write {what} as JSON to OUT")
    parser.add_argument("--plot", metavar="PNG", help=f"draw {what} into the image PNG")


def _solve(args: argparse.Namespace) -> None:
    """``optivelo solve``: solve, print the summary, then write the outputs."""
    from optivelo.scenario.loader import solve_scenario  # here, not at the top: --help starts without the engines

    plan = solve_scenario(args.scenario, method=args.method)
    print(plan.summary())
    if args.json is not None:
        plan.to_json(args.json)
        print(f"wrote {args.json}")
    if args.plot is not None:
        from optivelo.outputs.plotting import plot_plan

        plot_plan(plan, args.plot)
        print(f"wrote {args.plot}")


def _example(args: argparse.Namespace) -> None:
    """``optivelo example``: list the examples, or run one, print its summary, then write the outputs."""
    from optivelo.studies.examples import EXAMPLES

    if args.list:
        for name, example in EXAMPLES.items():
            print(name)
            print(textwrap.fill(example.description, width=100, initial_indent="    ", subsequent_indent="    "))
        return
    if args.name not in EXAMPLES:
        given = "no example name" if args.name is None else f"unknown example {args.name!r}"
        raise InputError("example", f"{given}; valid names: {', '.join(EXAMPLES)} (or --list)")
    result = EXAMPLES[args.name].run()
    print(result.summary())
    if args.json is not None:
        result.to_json(args.json)
        print(f"wrote {args.json}")
    if args.plot is not None:
        result.plot(args.plot)
        print(f"wrote {args.plot}")
