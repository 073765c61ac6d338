"""``optivelo serve [--host 127.0.0.1] [--port 8765]``: the web page and HTTP API on this machine.

Opens the page of :mod:`optivelo.web` at ``http://HOST:PORT/``: drop a course,
fill in the rider and the goal, see the plan on the map and download its files.
The server binds to localhost unless told otherwise. It needs the ``web``
extra (Starlette, uvicorn, python-multipart), imported only when the command runs.
"""

from __future__ import annotations

import argparse

from optivelo.defaults import DEFAULT_SERVE_MAX_SECONDS
from optivelo.errors import InputError

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "add_parser", "run"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
INSTALL_HINT = "pip install 'optivelo[web]'"


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> argparse.ArgumentParser:
    """Add the ``serve`` command to the command line's subcommands.

    Parameters
    ----------
    subparsers : argparse subparsers
        What ``ArgumentParser.add_subparsers`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The command's parser, with ``command = run`` as its default.
    """
    parser = subparsers.add_parser(
        "serve",
        help="start the web page: drop a course, set the goal, see and download the plan",
        description="Serve the optivelo web page and its HTTP API (POST /api/plan) on this machine.",
    )
    parser.add_argument("--host", default=DEFAULT_HOST, help="the address to bind (default: %(default)s)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="the port (default: %(default)s)")
    parser.add_argument(
        "--max-seconds",
        dest="solve_seconds",  # not max_seconds: that is the budget of a whole command, and the server runs on
        type=float,
        default=DEFAULT_SERVE_MAX_SECONDS,
        metavar="S",
        help="cut off each plan (reading, solve, files) after S seconds (default: %(default)g)",
    )
    parser.add_argument("--workers", type=int, metavar="N", help="solves at once (default: the number of CPUs)")
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo serve`` until interrupted.

    Raises
    ------
    InputError
        When the ``web`` extra is not installed, saying how to install it.
    """
    try:
        import uvicorn

        from optivelo.web.app import create_app
    except ImportError as error:
        raise InputError("serve", f"needs the web extra ({error.name} is missing): {INSTALL_HINT}") from None
    print(f"optivelo web page at http://{args.host}:{args.port}/ (Ctrl+C stops it)", flush=True)
    uvicorn.run(create_app(args.solve_seconds, max_workers=args.workers), host=args.host, port=args.port)
