"""``optivelo calibrate RIDE_FILE --mass KG``: drag area and rolling coefficient from a recorded ride.

The ride is a FIT, TCX or CSV file with power, speed and elevation (see
:func:`optivelo.io.rides.read_ride`). The drag area ``CdA``, the rolling
coefficient ``Crr`` and their 95 % intervals are printed; ``--json`` writes them
(``docs/guide/calibrate.rst``), ``--rider-toml`` writes a rider file for ``optivelo plan``,
``--plot`` draws the virtual elevation. Without ``--wind`` a steady wind is
fitted when the ride has positions; ``--air-density`` fixes the density, which
otherwise follows the elevation and temperature along the ride.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from optivelo.defaults import DEFAULT_DRIVETRAIN_EFFICIENCY

if TYPE_CHECKING:  # the calibration is imported where used: --help starts without NumPy and SciPy
    from optivelo.studies.calibrate import Calibration, WindOption

    SubParsers = argparse._SubParsersAction[argparse.ArgumentParser]

__all__ = ["add_parser", "run", "summary"]


def add_parser(subparsers: SubParsers) -> argparse.ArgumentParser:
    """Add ``optivelo calibrate`` to the subcommands of the command line.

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
        "calibrate",
        help="fit CdA and Crr (and the wind) to a ride recorded with a power meter",
        description="Fit the drag area CdA and the rolling coefficient Crr to a recorded ride (FIT, TCX, CSV) "
        "by the virtual-elevation method, with 95 % intervals from a moving-block bootstrap.",
    )
    parser.add_argument("ride", metavar="RIDE_FILE", help="FIT, TCX or CSV ride with power, speed and elevation")
    parser.add_argument("--mass", required=True, type=float, metavar="KG", help="mass of rider and bicycle [kg]")
    parser.add_argument("--air-density", type=float, metavar="RHO", help="air density [kg/m^3] (default: from "
                        "the elevation and temperature)")  # fmt: skip
    parser.add_argument("--wind", metavar="SPEED@FROM_DEG", help="a known wind, e.g. 3@270 (default: fitted)")
    parser.add_argument("--efficiency", type=float, default=DEFAULT_DRIVETRAIN_EFFICIENCY, metavar="ETA",
                        help=f"drivetrain efficiency (default {DEFAULT_DRIVETRAIN_EFFICIENCY})")  # fmt: skip
    parser.add_argument("--bootstrap", type=int, default=200, metavar="N", help="bootstrap resamples (default 200)")
    parser.add_argument("--json", metavar="OUT", help="write the calibration as JSON")
    parser.add_argument("--rider-toml", metavar="OUT", help="write a rider file ([rider], [resistance])")
    parser.add_argument("--max-power", type=float, metavar="W", help="max_power_w of the rider file "
                        "(default: left for you to give; a ride's 1 s peak is not the maximal power)")  # fmt: skip
    parser.add_argument("--plot", metavar="PNG", help="draw the virtual elevation")
    parser.set_defaults(command=run)
    return parser


def run(args: argparse.Namespace) -> None:
    """Run ``optivelo calibrate``: read the ride, fit, print the result, write the outputs.

    Raises
    ------
    InputError
        For a bad ride file or option, or a ride without power.
    InfeasibleError
        When the ride cannot identify the parameters (too short, too steady).
    """
    import json
    from pathlib import Path

    from optivelo.io.rides import read_ride
    from optivelo.scenario.planning import parse_wind
    from optivelo.studies.calibrate import calibrate, plot_virtual_elevation, write_rider_toml

    wind: WindOption = "auto" if args.wind is None else parse_wind(args.wind)
    calibration = calibrate(
        read_ride(args.ride),
        args.mass,
        args.air_density,
        wind=wind,
        drivetrain_efficiency=args.efficiency,
        bootstrap_resamples=args.bootstrap,
    )
    print(summary(calibration))
    if args.json is not None:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(calibration.to_dict(), indent=1) + "\n", encoding="utf-8")
    if args.rider_toml is not None:
        Path(args.rider_toml).parent.mkdir(parents=True, exist_ok=True)
        write_rider_toml(calibration, args.rider_toml, max_power_w=args.max_power)
    if args.plot is not None:
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        plot_virtual_elevation(calibration, args.plot)


def summary(calibration: Calibration) -> str:
    """A few lines for the rider: the values, their 95 % intervals, the wind and the samples used.

    Parameters
    ----------
    calibration : Calibration
        What :func:`optivelo.studies.calibrate.calibrate` returned.
    """
    from optivelo.studies.calibrate import plausibility_warnings

    c = calibration
    wind = "fitted" if c.wind_fitted else "given"
    excluded = ", ".join(f"{reason} {count}" for reason, count in c.excluded.items() if count) or "none"
    return "\n".join([
        f"CdA  {c.cda_m2:.3f} m²   (95 % {c.cda_interval_m2[0]:.3f} to {c.cda_interval_m2[1]:.3f})",
        f"Crr  {c.crr:.4f}     (95 % {c.crr_interval[0]:.4f} to {c.crr_interval[1]:.4f})",
        f"d    {c.drag_coefficient_kg_per_m:.4f} kg/m at air density {c.air_density_kg_per_m3:.3f} kg/m³",
        f"wind {c.wind_speed_mps:.1f} m/s from {c.wind_from_deg:.0f}° ({wind})",
        f"used {c.samples_used} of {c.samples_total} samples ({c.duration_used_s / 60.0:.0f} min); "
        f"left out: {excluded}; residual {c.residual_rms_w:.0f} W rms",
        *(f"warning: {text}" for text in plausibility_warnings(c)),
    ])  # fmt: skip
