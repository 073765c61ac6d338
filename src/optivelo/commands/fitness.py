"""``optivelo fitness RIDE [RIDE …]``: the rider's critical power and W' from recorded rides.

The mean-maximal power curve of the rides (FIT, TCX or CSV, read by
:func:`optivelo.io.rides.read_ride`) and the two-parameter model fitted to it
over 2 to 20 minutes (see :mod:`optivelo.studies.fitness`) are printed;
``--json`` writes them (keys ``critical_power_w`` and ``w_prime_j``),
``--rider-toml`` writes or updates the ``[rider]`` section of a rider file,
``--plot`` draws the curve and the fit.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from optivelo.studies.fitness import CriticalPowerFit

    SubParsers = argparse._SubParsersAction[argparse.ArgumentParser]

__all__ = ["add_parser", "rider_toml_text", "run", "summary"]


def add_parser(subparsers: SubParsers) -> argparse.ArgumentParser:
    """Add ``optivelo fitness`` to the subcommands of the command line.

    Parameters
    ----------
    subparsers : argparse subparsers action
        What :meth:`argparse.ArgumentParser.add_subparsers` returned.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser; its ``command`` default is :func:`run`.
    """
    parser = subparsers.add_parser(
        "fitness",
        help="fit the critical power CP and W' to the mean-maximal power of recorded rides",
        description="The mean-maximal power curve of the rides and the two-parameter model P = W'/t + CP "
        "fitted to its maximal efforts between --min and --max duration, with 95 % intervals.",
    )
    parser.add_argument("rides", nargs="+", metavar="RIDE", help="FIT, TCX or CSV rides with power")
    parser.add_argument("--min", dest="min_s", type=float, default=120.0, metavar="S",
                        help="shortest duration fitted [s] (default %(default)s)")  # fmt: skip
    parser.add_argument("--max", dest="max_s", type=float, default=1200.0, metavar="S",
                        help="longest duration fitted [s] (default %(default)s)")  # fmt: skip
    parser.add_argument("--json", metavar="OUT", help="write CP, W', the fit and the curve as JSON")
    parser.add_argument("--rider-toml", metavar="OUT", help="write critical_power_w and w_prime_j into the "
                        "[rider] section of OUT (created, or updated keeping its other keys)")  # fmt: skip
    parser.add_argument("--plot", metavar="PNG", help="draw the curve and the fit")
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo fitness``: read the rides, fit, print the result, write the outputs.

    Raises
    ------
    InputError
        For a bad ride file or option.
    InfeasibleError
        When the rides hold too few maximal efforts in the window.
    """
    from optivelo.io.rides import read_ride  # here, not at the top: --help starts without NumPy
    from optivelo.ride.plan import write_atomically
    from optivelo.studies.fitness import fit_critical_power, mean_maximal_power, plot_fitness, power_at_1hz

    rides = [read_ride(path) for path in args.rides]
    curve = mean_maximal_power([power_at_1hz(ride.time_s, ride.power_w) for ride in rides])
    fit = fit_critical_power(curve, args.min_s, args.max_s)
    print(summary(fit))
    if args.json is not None:
        write_atomically(args.json, json.dumps(fit.to_dict(), indent=1) + "\n")
        print(f"wrote {args.json}")
    if args.rider_toml is not None:
        path = Path(args.rider_toml)
        write_atomically(path, rider_toml_text(fit, path.read_text(encoding="utf-8") if path.exists() else None))
        print(f"wrote {args.rider_toml}")
    if args.plot is not None:
        plot_fitness(fit, args.plot)
        print(f"wrote {args.plot}")


def summary(fit: CriticalPowerFit) -> str:
    """A few lines for the rider: CP, W', their 95 % intervals and which durations bound the fit.

    Parameters
    ----------
    fit : CriticalPowerFit
        What :func:`optivelo.studies.fitness.fit_critical_power` returned.
    """
    cp_low, cp_high = fit.critical_power_interval_w
    w_low, w_high = fit.w_prime_interval_j
    first, last = fit.bounds_s
    return "\n".join([
        f"CP  {fit.critical_power_w:.0f} W    (95 % {cp_low:.0f} to {cp_high:.0f} W)",
        f"W'  {fit.w_prime_j / 1000:.1f} kJ  (95 % {w_low / 1000:.1f} to {w_high / 1000:.1f} kJ)",
        f"fitted to {fit.fit_duration_s.size} maximal efforts from {first:.0f} s to {last:.0f} s "
        f"(window {fit.window_s[0]:.0f} to {fit.window_s[1]:.0f} s); residual {fit.residual_rms_w:.1f} W rms",
    ])  # fmt: skip


_SECTION = re.compile(r"^\s*\[([^\]]+)\]\s*(#.*)?$")
_KEYS = ("critical_power_w", "w_prime_j")


def rider_toml_text(fit: CriticalPowerFit, existing: str | None = None) -> str:
    r"""A rider file with the fitted ``critical_power_w`` and ``w_prime_j`` in its ``[rider]`` section.

    Parameters
    ----------
    fit : CriticalPowerFit
        The fit.
    existing : str, optional
        A rider file to update: its other keys and sections are kept, the two keys replaced.

    Examples
    --------
    >>> import numpy as np
    >>> from optivelo.studies.fitness import fit_critical_power
    >>> durations = np.arange(1, 1201.0)
    >>> fit = fit_critical_power(300.0 + 20000.0 / durations)
    >>> print(rider_toml_text(fit, "[rider]\nmass_kg = 75\n").strip())
    [rider]
    critical_power_w = 300.0
    w_prime_j = 20000.0
    mass_kg = 75
    """
    values = [f"critical_power_w = {round(fit.critical_power_w, 1)!r}", f"w_prime_j = {round(fit.w_prime_j, -1)!r}"]
    if existing is None:
        return (
            "# CP and W' fitted by optivelo fitness; add mass_kg and max_power_w\n[rider]\n" + "\n".join(values) + "\n"
        )
    section = ""
    found = False
    kept: list[str] = []
    for line in existing.splitlines():
        match = _SECTION.match(line)
        if match:
            section = match.group(1).strip()
        if section == "rider" and line.split("=")[0].strip() in _KEYS:
            continue
        kept.append(line)
        if match and section == "rider":
            kept.extend(values)
            found = True
    if not found:
        kept = ["[rider]", *values, "", *kept]
    return "\n".join(kept) + "\n"
