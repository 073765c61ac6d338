"""The command line: ``optivelo solve SCENARIO.toml`` and ``optivelo example NAME``.

Exit codes: 0 on success, 2 for bad input (:class:`~optivelo.errors.InputError`
or bad arguments), 1 when the solve fails (infeasible, not admissible, not
verified) or an output cannot be written. Outputs are written only after a
successful solve, so a failed run leaves no JSON and no plot behind.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence

from optivelo import __version__
from optivelo.commands import calibrate as calibrate_command
from optivelo.commands import fitness as fitness_command
from optivelo.commands import plan as plan_command
from optivelo.commands import sweep as sweep_command
from optivelo.errors import InputError, OptiveloError
from optivelo.scenario.loader import solve_scenario

__all__ = ["main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The exit code: 0 on success, 1 for a failed solve or an unwritable
        output, 2 for bad input.
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exit_:  # --help, --version and argument errors
        return exit_.code if isinstance(exit_.code, int) else EXIT_BAD_INPUT
    try:
        args.command(args)
    except InputError as error:
        return _fail(error, EXIT_BAD_INPUT)
    except (OptiveloError, OSError) as error:
        return _fail(error, EXIT_FAILED)
    return EXIT_OK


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
    solve.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario (see INTERFACE.md)")
    solve.add_argument("--method", default="exact", help="the engine (default: %(default)s)")
    _add_outputs(solve, "the plan")
    solve.set_defaults(command=_solve)

    example = commands.add_parser("example", help="run one of the paper's worked examples")
    example.add_argument("name", nargs="?", metavar="NAME", help="the example (see --list)")
    example.add_argument("--list", action="store_true", help="list the examples and exit")
    _add_outputs(example, "the result")
    example.set_defaults(command=_example)
    for command in (plan_command, calibrate_command, fitness_command, sweep_command):
        command.add_parser(commands)
    return parser


def _add_outputs(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the ``--json`` and ``--plot`` options."""
    parser.add_argument("--json", metavar="OUT", help=f"write {what} as JSON to OUT")
    parser.add_argument("--plot", metavar="PNG", help=f"draw {what} into the image PNG")


def _solve(args: argparse.Namespace) -> None:
    """``optivelo solve``: solve, print the summary, then write the outputs."""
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
