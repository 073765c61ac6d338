r"""Calibrate the rider model from a recorded ride: drag area and rolling coefficient.

A ride recorded with a power meter, a speed sensor and a barometric altimeter
holds everything the road power model of Martin et al. [1]_ needs to identify
the drag area :math:`C_D A` and the rolling coefficient :math:`C_{rr}` of the
rider: over a stretch of road

.. math:: \eta \int P \, dt = C_D A \int \tfrac12 \rho\, v_a |v_a|\, v \, dt
          + C_{rr} \, m g \int v \, dt + m g \, \Delta h + \tfrac12 m \, \Delta (v^2)

(power balance of [1]_ integrated over time; :math:`v_a = v + w_h` the air speed
with the head wind :math:`w_h`). The method is Chung's virtual elevation [2]_ in
its windowed form: the ride's usable samples are cut into windows of about
``window_s`` seconds, each window gives one equation above, and the equations are
fitted by robust non-linear least squares (:func:`scipy.optimize.least_squares`
with a ``soft_l1`` loss, its scale the normalised median absolute deviation of a
first linear fit) for :math:`C_D A`, :math:`C_{rr}` and, when the ride has
positions, a steady wind vector. Integrating over a window uses the elevation and
the speed only at its ends, so the noise of differentiating the altimeter and the
speed sensor at 1 Hz does not enter.

The 95 % intervals come from a moving-block bootstrap over the windows (blocks of
``block_s`` seconds, resampled with replacement and refitted): the residuals of
neighbouring windows are correlated (gusts, altimeter drift, a wrong power
offset), which intervals from the Jacobian would ignore and so state too narrow.
An interval is the estimate plus or minus the bootstrap standard error times
Student's ``t`` quantile with one degree of freedom fewer than the ride has
blocks: an hour's ride holds only a dozen nearly independent blocks, and the
percentile interval of so few understates the spread (on simulated hour-long
rides it covered the true drag area 10 times in 12; the ``t`` interval 37 times
in 40, the rolling coefficient 38 times in 40).

Samples that break the model are left out, each by a threshold of
:class:`SampleFilter`: missing values (dropouts), stops (``v < 2 m/s``), coasting
and braking (``P < 10 W``: the model cannot see the brakes; a power meter
reporting zero while the rider moves is a dropout too), power spikes, hard
accelerations, steep descents, and gaps in the recording. The virtual elevation
follows the recorded elevation across what was left out, so its drift shows the
fit only where the fit looked.

The model leaves out the wheels' inertia (about 1.5 kg added to the mass in
acceleration) and the bearing losses of [1]_ (absorbed in :math:`C_{rr}`), as
:mod:`optivelo.ride.simulate` does; :math:`\cos` of the slope is taken as 1.

References
----------
.. [1] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden, A. R. Coggan,
   "Validation of a mathematical model for road cycling power", J. Appl. Biomech.
   14, 276-291, 1998. https://doi.org/10.1123/jab.14.3.276
.. [2] R. Chung, "Estimating CdA with a power meter", 2012 (the virtual-elevation
   method).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.stats import t as student_t

from optivelo.arrays import FloatArray
from optivelo.defaults import DEFAULT_DRIVETRAIN_EFFICIENCY
from optivelo.errors import InfeasibleError, InputError
from optivelo.io.rides import Ride
from optivelo.model.atmosphere import air_density_kg_per_m3, standard_pressure_pa, standard_temperature_c
from optivelo.model.problem import STANDARD_GRAVITY_MPS2
from optivelo.ride.plan import write_atomically

__all__ = [
    "DEFAULT_DRIVETRAIN_EFFICIENCY",
    "PLAUSIBLE_CDA_M2",
    "PLAUSIBLE_CRR",
    "Calibration",
    "SampleFilter",
    "calibrate",
    "plausibility_warnings",
    "plot_virtual_elevation",
    "write_rider_toml",
]

BoolArray = NDArray[np.bool_]
WindOption = Literal["auto", "fit", "still"] | tuple[float, float]

_EARTH_RADIUS_M = 6_371_008.8
_MAD_TO_SIGMA = 1.4826
_HEADING_SMOOTHING_SAMPLES = 5
_GRADE_HALF_WINDOW_SAMPLES = 5


@dataclass(frozen=True)
class SampleFilter:
    """Which samples the calibration leaves out, and why: each threshold can be changed.

    Attributes
    ----------
    min_speed_mps : float
        Slower samples are stops or walking [m/s].
    min_power_w : float
        Samples with less power are coasting, braking or power dropouts [W].
    max_power_w : float
        Samples with more power are spikes of the power meter [W].
    max_acceleration_mps2 : float
        Samples accelerating or decelerating harder are sprints, braking or speed glitches [m/s^2].
    max_descent_grade : float
        Samples on a steeper descent (a fraction, 0.05 = 5 %) are where riders brake [-].
    max_gap_s : float
        A longer step between samples is a pause of the recording, never bridged [s].
    """

    min_speed_mps: float = 2.0
    min_power_w: float = 10.0
    max_power_w: float = 2000.0
    max_acceleration_mps2: float = 1.0
    max_descent_grade: float = 0.05
    max_gap_s: float = 3.0


@dataclass(frozen=True)
class Calibration:
    """Drag area, rolling coefficient and wind fitted to a ride, with 95 % intervals.

    Attributes
    ----------
    cda_m2, cda_interval_m2 : float, (float, float)
        Drag area ``C_D A`` and its interval [m^2].
    crr, crr_interval : float, (float, float)
        Rolling coefficient and its interval [-].
    air_density_kg_per_m3 : float
        Air density the drag area goes with: given, or the mean over the used samples [kg/m^3].
    drag_coefficient_kg_per_m, drag_coefficient_interval_kg_per_m : float, (float, float)
        The paper's ``d = 0.5 rho C_D A`` at that density, and its interval [kg/m].
    wind_speed_mps, wind_from_deg : float
        The steady wind: fitted, given or still air; blowing from the bearing [m/s], [deg].
    wind_fitted : bool
        Whether the wind was fitted.
    drivetrain_efficiency : float
        Efficiency assumed between power meter and wheel [-].
    mass_kg : float
        Mass of rider and bicycle [kg].
    samples_used, samples_total : int
        Samples in the fit, and in the ride.
    duration_used_s : float
        Time covered by the fit [s].
    excluded : dict of str to int
        Samples left out by reason (the first that applies).
    windows : int
        Number of windows (equations) fitted.
    condition_number : float
        Of the column-scaled Jacobian at the solution [-]: large when the
        parameters cannot be told apart.
    residual_rms_w : float
        Root mean square of the windows' mean power residuals [W].
    peak_power_w : float
        Highest power recorded [W].
    distance_m, elevation_m, virtual_elevation_m : ndarray
        Per sample: distance [m], recorded and virtual elevation [m].
    used : ndarray of bool
        Per sample: in the fit.
    confidence : float
        Level of the intervals [-].
    bootstrap_resamples, block_s : int, float
        Resamples of the moving-block bootstrap, and its block length [s].
    """

    cda_m2: float
    cda_interval_m2: tuple[float, float]
    crr: float
    crr_interval: tuple[float, float]
    air_density_kg_per_m3: float
    drag_coefficient_kg_per_m: float
    drag_coefficient_interval_kg_per_m: tuple[float, float]
    wind_speed_mps: float
    wind_from_deg: float
    wind_fitted: bool
    drivetrain_efficiency: float
    mass_kg: float
    samples_used: int
    samples_total: int
    duration_used_s: float
    excluded: dict[str, int]
    windows: int
    condition_number: float
    residual_rms_w: float
    peak_power_w: float
    distance_m: FloatArray = field(repr=False)
    elevation_m: FloatArray = field(repr=False)
    virtual_elevation_m: FloatArray = field(repr=False)
    used: BoolArray = field(repr=False)
    confidence: float = 0.95
    bootstrap_resamples: int = 200
    block_s: float = 300.0

    def to_dict(self, series: bool = True) -> dict[str, Any]:
        """The calibration as JSON-ready data (at least ``cda_m2``, ``crr`` and their intervals).

        Parameters
        ----------
        series : bool
            Include the per-sample distance, elevation, virtual elevation and use.
        """
        data: dict[str, Any] = {
            "cda_m2": self.cda_m2,
            "cda_interval_m2": list(self.cda_interval_m2),
            "crr": self.crr,
            "crr_interval": list(self.crr_interval),
            "air_density_kg_per_m3": self.air_density_kg_per_m3,
            "drag_coefficient_kg_per_m": self.drag_coefficient_kg_per_m,
            "drag_coefficient_interval_kg_per_m": list(self.drag_coefficient_interval_kg_per_m),
            "wind": {"speed_mps": self.wind_speed_mps, "from_deg": self.wind_from_deg, "fitted": self.wind_fitted},
            "drivetrain_efficiency": self.drivetrain_efficiency,
            "mass_kg": self.mass_kg,
            "confidence": self.confidence,
            "samples": {
                "used": self.samples_used,
                "total": self.samples_total,
                "duration_used_s": self.duration_used_s,
                "excluded": dict(self.excluded),
                "windows": self.windows,
            },
            "fit": {
                "method": "windowed virtual elevation, robust least squares (soft_l1)",
                "interval_method": "moving-block bootstrap standard error, Student t (blocks - 1)",
                "bootstrap_resamples": self.bootstrap_resamples,
                "block_s": self.block_s,
                "condition_number": self.condition_number,
                "residual_rms_w": self.residual_rms_w,
            },
            "peak_power_w": self.peak_power_w,
            "warnings": plausibility_warnings(self),
        }
        if series:
            data["virtual_elevation"] = {
                "distance_m": self.distance_m.tolist(),
                "elevation_m": _nan_to_none(self.elevation_m),
                "virtual_elevation_m": _nan_to_none(self.virtual_elevation_m),
                "used": self.used.tolist(),
            }
        return data


def calibrate(
    ride: Ride,
    mass_kg: float,
    air_density_kg_per_m3: float | None = None,
    wind: WindOption = "auto",
    drivetrain_efficiency: float = DEFAULT_DRIVETRAIN_EFFICIENCY,
    sample_filter: SampleFilter | None = None,
    window_s: float = 30.0,
    block_s: float = 300.0,
    bootstrap_resamples: int = 200,
    min_duration_s: float = 300.0,
    max_condition_number: float = 30.0,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
    seed: int = 0,
) -> Calibration:
    """Fit the drag area, the rolling coefficient and (optionally) a steady wind to a ride.

    Parameters
    ----------
    ride : Ride
        The recorded ride (see :func:`read_ride`).
    mass_kg : float
        Mass of rider and bicycle [kg].
    air_density_kg_per_m3 : float, optional
        Air density [kg/m^3]; by default per sample from the elevation (standard
        atmosphere) and the recorded temperature (the standard one where none).
    wind : {"auto", "fit", "still"} or (float, float)
        ``"fit"``: fit a steady wind vector (needs positions for the headings);
        ``"still"``: still air; ``(speed_mps, from_deg)``: a known wind [m/s],
        [deg]; ``"auto"``: fit where the ride has positions, still air otherwise.
    drivetrain_efficiency : float
        Fraction of the measured power that reaches the wheel [-].
    sample_filter : SampleFilter, optional
        Thresholds that leave out what breaks the model (the defaults of :class:`SampleFilter`).
    window_s : float
        Length of the windows the power balance is integrated over [s].
    block_s : float
        Block length of the moving-block bootstrap [s].
    bootstrap_resamples : int
        Number of bootstrap refits.
    min_duration_s : float
        Least usable time for a fit [s].
    max_condition_number : float
        Largest condition number of the scaled Jacobian that still separates the parameters [-].
    gravity_mps2 : float
        Gravitational acceleration [m/s^2].
    seed : int
        Seed of the bootstrap, for reproducible intervals.

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        For a ride without power, a non-physical argument, or ``wind="fit"`` without positions.
    InfeasibleError
        When too little of the ride is usable, the parameters cannot be told
        apart (a narrow range of speeds, or of headings for the wind), or the
        fit is not physical (a negative drag area or rolling coefficient).
    """
    _check_arguments(mass_kg, air_density_kg_per_m3, drivetrain_efficiency, window_s, block_s, bootstrap_resamples)
    if not np.any(np.isfinite(ride.power_w) & (ride.power_w > 0.0)):
        raise InputError(f"{ride.source}: power_w", "the ride has no power; calibration needs a power meter")
    if not np.any(np.isfinite(ride.elevation_m)):
        raise InputError(
            f"{ride.source}: elevation_m",
            f"none of the ride's {len(ride)} samples has an altitude (FIT enhanced_altitude or altitude, TCX "
            "AltitudeMeters, CSV elevation_m); calibration needs the road's elevation",
        )
    limits = sample_filter or SampleFilter()
    fit_wind, wind_vector = _wind_option(wind, ride)
    usable, excluded = _usable_samples(ride, limits)
    step_ok = usable[:-1] & usable[1:] & (np.diff(ride.time_s) <= limits.max_gap_s)
    window_of_step = _windows(ride.time_s, step_ok, window_s)
    windows = int(window_of_step.max(initial=-1)) + 1
    in_window = window_of_step >= 0
    duration_used_s = float(np.sum(np.diff(ride.time_s)[in_window]))
    if duration_used_s < min_duration_s:
        raise InfeasibleError(
            f"{ride.source}: only {duration_used_s:.0f} s of the ride are usable (excluded samples: "
            f"{_describe(excluded)}); calibration needs at least {min_duration_s:.0f} s of steady riding",
            limit=min_duration_s,
        )
    terms = _Terms.build(ride, mass_kg, air_density_kg_per_m3, drivetrain_efficiency, gravity_mps2, window_of_step)
    estimate, scale, jacobian = _fit(terms, fit_wind, wind_vector, np.arange(windows))
    condition = _condition_number(jacobian)
    if not condition <= max_condition_number:
        wind_hint = " and headings (or give the wind)" if fit_wind else ""
        raise InfeasibleError(
            f"{ride.source}: the drag area and the rolling coefficient{' and the wind' if fit_wind else ''} cannot "
            f"be told apart (condition number {condition:.0f} > {max_condition_number:.0f}); the ride needs a "
            f"wider range of speeds{wind_hint}",
            limit=max_condition_number,
        )
    if not (estimate[0] > 0.0 and estimate[1] >= 0.0):
        raise InfeasibleError(
            f"{ride.source}: the fit is not physical (CdA {estimate[0]:.3f} m^2, Crr {estimate[1]:.4f}); check the "
            "mass of rider and bicycle, the power meter's calibration and the drivetrain efficiency"
        )
    replicates, blocks = _bootstrap(terms, fit_wind, wind_vector, estimate, scale, windows, window_s, block_s,
                                    bootstrap_resamples, seed)  # fmt: skip
    half_width = student_t.ppf(0.975, max(blocks - 1, 1)) * np.std(replicates, axis=0, ddof=1)
    low, high = estimate[:2] - half_width, estimate[:2] + half_width
    cda, crr = float(estimate[0]), float(estimate[1])
    wind_e, wind_n = (float(estimate[2]), float(estimate[3])) if fit_wind else wind_vector
    residual = terms.residual_w(estimate, fit_wind, wind_vector, np.arange(windows))
    density = float(np.mean(terms.density[in_window])) if air_density_kg_per_m3 is None else air_density_kg_per_m3
    used = np.zeros(len(ride), dtype=bool)
    used[:-1] |= in_window
    used[1:] |= in_window
    return Calibration(
        cda_m2=cda,
        cda_interval_m2=(float(low[0]), float(high[0])),
        crr=crr,
        crr_interval=(float(low[1]), float(high[1])),
        air_density_kg_per_m3=density,
        drag_coefficient_kg_per_m=0.5 * density * cda,
        drag_coefficient_interval_kg_per_m=(0.5 * density * float(low[0]), 0.5 * density * float(high[0])),
        wind_speed_mps=math.hypot(wind_e, wind_n),
        wind_from_deg=math.degrees(math.atan2(-wind_e, -wind_n)) % 360.0 if wind_e or wind_n else 0.0,
        wind_fitted=fit_wind,
        drivetrain_efficiency=drivetrain_efficiency,
        mass_kg=mass_kg,
        samples_used=int(used.sum()),
        samples_total=len(ride),
        duration_used_s=duration_used_s,
        excluded=excluded,
        windows=windows,
        condition_number=condition,
        residual_rms_w=float(np.sqrt(np.mean(residual**2))),
        peak_power_w=float(np.nanmax(ride.power_w)),
        distance_m=ride.distance_m,
        elevation_m=ride.elevation_m,
        virtual_elevation_m=terms.virtual_elevation_m(cda, crr, (wind_e, wind_n), ride.elevation_m),
        used=used,
        bootstrap_resamples=bootstrap_resamples,
        block_s=block_s,
    )


def plot_virtual_elevation(calibration: Calibration, path: str | os.PathLike[str] | None = None) -> Figure:
    """Recorded and virtual elevation along the ride, and their difference.

    Parameters
    ----------
    calibration : Calibration
        What :func:`calibrate` returned.
    path : str or path-like, optional
        Where to save the figure (PNG, SVG, PDF by the suffix).

    Returns
    -------
    matplotlib.figure.Figure
        Drawn on the Agg canvas (no pyplot, no display needed).
    """
    figure = Figure(figsize=(10.0, 6.0), layout="constrained")
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    distance_km = calibration.distance_m / 1000.0
    top.plot(distance_km, calibration.elevation_m, color="tab:gray", label="recorded")
    top.plot(distance_km, calibration.virtual_elevation_m, color="tab:red", label="virtual")
    top.set_ylabel("elevation [m]")
    c = calibration
    top.set_title(
        f"CdA {c.cda_m2:.3f} m² ({c.cda_interval_m2[0]:.3f} to {c.cda_interval_m2[1]:.3f}),"
        f" Crr {c.crr:.4f} ({c.crr_interval[0]:.4f} to {c.crr_interval[1]:.4f}),"
        f" wind {c.wind_speed_mps:.1f} m/s from {c.wind_from_deg:.0f}°"
    )
    top.legend()
    bottom.plot(distance_km, calibration.virtual_elevation_m - calibration.elevation_m, color="tab:red")
    bottom.fill_between(distance_km, 0.0, 1.0, where=~calibration.used, transform=bottom.get_xaxis_transform(),
                        color="tab:gray", alpha=0.2, linewidth=0, label="left out")  # fmt: skip
    bottom.axhline(0.0, color="black", linewidth=0.5)
    bottom.set_xlabel("distance [km]")
    bottom.set_ylabel("virtual - recorded [m]")
    bottom.legend()
    if path is not None:
        figure.savefig(path)
    return figure


PLAUSIBLE_CRR = (0.002, 0.010)
"""Rolling coefficients of bicycle tyres on roads, track tubulars to worn gravel tyres [-]."""
PLAUSIBLE_CDA_M2 = (0.15, 0.6)
"""Drag areas of riders, a time-trial position to sitting upright in loose clothes [m^2]."""


def plausibility_warnings(calibration: Calibration) -> list[str]:
    """Warnings for a drag area or rolling coefficient outside its physical range, with the likely causes.

    The fit absorbs into ``CdA`` and ``Crr`` whatever the model misses: a rolling
    coefficient out of range usually means a wrong mass (the rolling and the
    climbing terms both scale with it), a power meter or drivetrain loss off
    (``--efficiency``), a wind the fit could not see, or an elevation that is not
    the road's (GPS or map elevations, an altimeter drifting); a drag area out of
    range, a wind, the air density, or the power meter. The ranges are
    :data:`PLAUSIBLE_CRR` and :data:`PLAUSIBLE_CDA_M2`.
    """
    warnings = []
    low, high = PLAUSIBLE_CRR
    if not low <= calibration.crr <= high:
        side = "high" if calibration.crr > high else "low"
        warnings.append(
            f"Crr {calibration.crr:.4f} is {side}: bicycle tyres on roads are {low} to {high}. Likely causes: the "
            f"mass {calibration.mass_kg:g} kg (rider, bicycle and kit; the fit scales with it), the drivetrain "
            f"efficiency {calibration.drivetrain_efficiency:g} or the power meter's calibration, a wind the fit "
            "could not separate (give --wind), or an elevation that is not the road's (GPS or map elevation, "
            "altimeter drift); rough surfaces and rubbing brakes raise it too."
        )
    low, high = PLAUSIBLE_CDA_M2
    if not low <= calibration.cda_m2 <= high:
        side = "high" if calibration.cda_m2 > high else "low"
        warnings.append(
            f"CdA {calibration.cda_m2:.3f} m² is {side}: riders are {low} to {high} m². Likely causes: a wind "
            f"the fit could not separate (give --wind), the air density {calibration.air_density_kg_per_m3:.3f} "
            "kg/m³ (give --air-density), the power meter's calibration or the drivetrain efficiency, the mass, "
            "or the elevation source."
        )
    return warnings


def write_rider_toml(calibration: Calibration, path: str | os.PathLike[str], max_power_w: float | None = None) -> None:
    """Write a rider file (``[rider]`` and ``[resistance]`` of a scenario) from a calibration.

    The file holds the mass, ``cda_m2`` and ``crr``: not the ride's air density
    (a plan takes the density of its own day and course), nor its peak power (a
    one-second peak is not the rider's maximal power ``N(v)``). Without
    ``max_power_w`` the file says where to give it.

    Parameters
    ----------
    calibration : Calibration
        What :func:`calibrate` returned.
    path : str or path-like
        The TOML file to write (atomically).
    max_power_w : float, optional
        The rider's maximal power ``N`` [W].

    Raises
    ------
    InputError
        For a maximal power that is not positive.
    """
    if max_power_w is not None and not float(max_power_w) > 0.0:
        raise InputError("max_power_w", f"must be a positive power in W, got {max_power_w!r}")
    low, high = calibration.cda_interval_m2
    crr_low, crr_high = calibration.crr_interval
    power = (
        f"# max_power_w = ...   # give the rider's maximal power N in W (the ride's 1 s peak was "
        f"{calibration.peak_power_w:.0f} W)\n"
        if max_power_w is None
        else f"max_power_w = {float(max_power_w)!r}\n"
    )
    warnings = "".join(f"# warning: {text}\n" for text in plausibility_warnings(calibration))
    text = (
        "# Calibrated by optivelo from a recorded ride\n"
        f"# CdA 95 % interval {low:.4f} to {high:.4f} m^2, Crr 95 % interval {crr_low:.5f} to {crr_high:.5f}\n"
        f"# fitted at a mean air density of {calibration.air_density_kg_per_m3:.3f} kg/m^3\n"
        f"{warnings}"
        "[rider]\n"
        f"mass_kg = {calibration.mass_kg!r}\n"
        f"{power}"
        "\n[resistance]\n"
        f"cda_m2 = {round(calibration.cda_m2, 5)!r}\n"
        f"crr = {round(calibration.crr, 6)!r}\n"
    )
    write_atomically(path, text)


@dataclass(frozen=True)
class _Terms:
    """Per step between samples (``k`` to ``k + 1``) the pieces of the power balance, and its window (-1: none)."""

    window: NDArray[np.int64]
    input_j: FloatArray  # eta P dt
    aero_factor: FloatArray  # 0.5 rho v dt (times v_a |v_a| and CdA: aerodynamic work)
    rolling_j: FloatArray  # m g v dt (times Crr)
    lift_j: FloatArray  # m g dh
    kinetic_j: FloatArray  # 0.5 m d(v^2)
    speed_mps: FloatArray
    heading: FloatArray  # unit vectors of travel (east, north), shape (steps, 2)
    duration_s: FloatArray
    density: FloatArray
    weight_n: float

    @classmethod
    def build(
        cls, ride: Ride, mass_kg: float, density: float | None, efficiency: float, gravity_mps2: float,
        window: NDArray[np.int64],
    ) -> _Terms:  # fmt: skip
        dt = np.diff(ride.time_s)
        v = 0.5 * (ride.speed_mps[1:] + ride.speed_mps[:-1])
        power = 0.5 * (ride.power_w[1:] + ride.power_w[:-1])
        rho = _density(ride) if density is None else np.full(dt.shape, density)
        weight_n = mass_kg * gravity_mps2
        return cls(
            window=window,
            input_j=efficiency * power * dt,
            aero_factor=0.5 * rho * v * dt,
            rolling_j=weight_n * v * dt,
            lift_j=weight_n * np.diff(ride.elevation_m),
            kinetic_j=0.5 * mass_kg * np.diff(ride.speed_mps**2),
            speed_mps=v,
            heading=_headings(ride),
            duration_s=dt,
            density=rho,
            weight_n=weight_n,
        )

    def step_residual_j(self, cda: float, crr: float, wind: tuple[float, float]) -> FloatArray:
        """Energy the model needs minus what the rider put in, per step [J] (NaN outside the fitted steps)."""
        air = self.speed_mps - (self.heading @ np.asarray(wind))
        aerodynamic_j = cda * self.aero_factor * air * np.abs(air)
        return aerodynamic_j + crr * self.rolling_j + self.lift_j + self.kinetic_j - self.input_j

    def residual_w(
        self, parameters: FloatArray, fit_wind: bool, wind: tuple[float, float], windows: NDArray[np.int64]
    ) -> FloatArray:
        """Mean power residual of the chosen windows [W] (windows may repeat)."""
        vector = (float(parameters[2]), float(parameters[3])) if fit_wind else wind
        inside = self.window >= 0
        count = int(self.window.max()) + 1
        energy = np.bincount(self.window[inside], self.step_residual_j(parameters[0], parameters[1], vector)[inside],
                             minlength=count)  # fmt: skip
        duration = np.bincount(self.window[inside], self.duration_s[inside], minlength=count)
        return (energy / duration)[windows]

    def virtual_elevation_m(
        self, cda: float, crr: float, wind: tuple[float, float], elevation_m: FloatArray
    ) -> FloatArray:
        """Chung's virtual elevation: the recorded climb replaced by the model's in the fitted windows [m]."""
        residual = self.step_residual_j(cda, crr, wind)
        virtual_step = np.where(self.window >= 0, self.lift_j - residual, self.lift_j) / self.weight_n
        virtual_step = np.where(np.isfinite(virtual_step), virtual_step, 0.0)
        start = np.flatnonzero(np.isfinite(elevation_m))
        origin = float(elevation_m[start[0]]) if start.size else 0.0
        return origin + np.concatenate([[0.0], np.cumsum(virtual_step)])


def _fit(
    terms: _Terms, fit_wind: bool, wind: tuple[float, float], windows: NDArray[np.int64]
) -> tuple[FloatArray, float, FloatArray]:
    """Robust fit: parameters (CdA, Crr[, wind east, wind north]), the loss scale [W] and the Jacobian."""
    start = np.array([0.3, 0.005, 0.0, 0.0] if fit_wind else [0.3, 0.005])
    linear = least_squares(terms.residual_w, start, args=(fit_wind, wind, windows), method="lm")
    scale = max(1.0, _MAD_TO_SIGMA * float(np.median(np.abs(linear.fun - np.median(linear.fun)))))
    robust = least_squares(terms.residual_w, linear.x, args=(fit_wind, wind, windows), loss="soft_l1", f_scale=scale)
    return np.asarray(robust.x), scale, np.asarray(robust.jac)


def _bootstrap(
    terms: _Terms, fit_wind: bool, wind: tuple[float, float], estimate: FloatArray, scale: float, windows: int,
    window_s: float, block_s: float, resamples: int, seed: int,
) -> tuple[FloatArray, int]:  # fmt: skip
    """Moving-block bootstrap refits of (CdA, Crr), one row per resample, and the number of blocks per resample."""
    rng = np.random.default_rng(seed)
    block = int(min(windows, max(1, round(block_s / window_s))))
    blocks = math.ceil(windows / block)
    rows = np.empty((resamples, 2))
    for index in range(resamples):
        starts = rng.integers(0, windows - block + 1, size=blocks)
        chosen = (starts[:, None] + np.arange(block)).ravel()[:windows]
        refit = least_squares(terms.residual_w, estimate, args=(fit_wind, wind, chosen), loss="soft_l1", f_scale=scale)
        rows[index] = refit.x[:2]
    return rows, blocks


def _condition_number(jacobian: FloatArray) -> float:
    """Condition number of the Jacobian with its columns scaled to unit length [-]."""
    norms = np.linalg.norm(jacobian, axis=0)
    if np.any(norms == 0.0):
        return math.inf
    return float(np.linalg.cond(jacobian / norms))


def _usable_samples(ride: Ride, limits: SampleFilter) -> tuple[BoolArray, dict[str, int]]:
    """Which samples the model can use, and how many were left out for each reason (the first that applies)."""
    v, power = ride.speed_mps, ride.power_w
    time = ride.time_s
    acceleration = np.gradient(v, time) if len(ride) > 1 else np.zeros_like(v)
    grade = _grade(ride)
    with np.errstate(invalid="ignore"):
        reasons = {
            "missing speed": ~np.isfinite(v),
            "missing power": ~np.isfinite(power),
            "missing elevation": ~np.isfinite(ride.elevation_m),
            "stopped": v < limits.min_speed_mps,
            "coasting, braking or power dropout": power < limits.min_power_w,
            "power spike": power > limits.max_power_w,
            "hard acceleration": ~(np.abs(acceleration) <= limits.max_acceleration_mps2),
            "steep descent": grade < -limits.max_descent_grade,
        }
    usable = np.ones(len(ride), dtype=bool)
    excluded = {}
    for reason, fails in reasons.items():
        excluded[reason] = int(np.sum(fails & usable))
        usable &= ~fails
    return usable, excluded


def _grade(ride: Ride) -> FloatArray:
    """Grade of the road over about ten samples around each one [-] (NaN where not defined)."""
    n, half = len(ride), _GRADE_HALF_WINDOW_SAMPLES
    ahead = np.minimum(np.arange(n) + half, n - 1)
    behind = np.maximum(np.arange(n) - half, 0)
    run = ride.distance_m[ahead] - ride.distance_m[behind]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(run > 1.0, (ride.elevation_m[ahead] - ride.elevation_m[behind]) / run, np.nan)


def _windows(time_s: FloatArray, step_ok: BoolArray, window_s: float) -> NDArray[np.int64]:
    """Window number of every step: runs of usable steps cut into pieces of about ``window_s``; -1 outside."""
    window = np.full(step_ok.shape, -1, dtype=np.int64)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], step_ok.astype(np.int8), [0]])))
    dt = np.diff(time_s)
    number = 0
    for first, stop in zip(edges[::2], edges[1::2], strict=True):
        duration = float(np.sum(dt[first:stop]))
        if duration < 0.5 * window_s:
            continue
        for piece in np.array_split(np.arange(first, stop), max(1, round(duration / window_s))):
            window[piece] = number
            number += 1
    return window


def _density(ride: Ride) -> FloatArray:
    """Air density per step from the elevation and the temperature (standard where not recorded) [kg/m^3]."""
    elevation = 0.5 * (ride.elevation_m[1:] + ride.elevation_m[:-1])
    temperature = 0.5 * (ride.temperature_c[1:] + ride.temperature_c[:-1])
    known = np.isfinite(elevation)
    temperature = np.where(np.isfinite(temperature), temperature, standard_temperature_c(np.nan_to_num(elevation)))
    density = np.full(elevation.shape, np.nan)
    density[known] = air_density_kg_per_m3(temperature[known], standard_pressure_pa(elevation[known]))
    return density


def _headings(ride: Ride) -> FloatArray:
    """Unit vectors (east, north) of travel per step, from positions smoothed over a few samples; 0 without any."""
    steps = len(ride) - 1
    if not ride.has_position:
        return np.zeros((steps, 2))
    index = np.arange(len(ride))
    known = np.isfinite(ride.latitude_deg) & np.isfinite(ride.longitude_deg)
    latitude = np.interp(index, index[known], ride.latitude_deg[known])
    longitude = np.interp(index, index[known], ride.longitude_deg[known])
    north = np.radians(_moving_average(latitude, _HEADING_SMOOTHING_SAMPLES)) * _EARTH_RADIUS_M
    east = np.radians(_moving_average(longitude, _HEADING_SMOOTHING_SAMPLES)) * _EARTH_RADIUS_M
    east *= math.cos(math.radians(float(np.mean(latitude))))
    step = np.column_stack([np.diff(east), np.diff(north)])
    length = np.linalg.norm(step, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length[:, None] > 0.0, step / length[:, None], 0.0)


def _moving_average(values: FloatArray, samples: int) -> FloatArray:
    """Centred moving average over an odd number of samples, the ends padded with the end values.

    Examples
    --------
    >>> np.round(_moving_average(np.array([0.0, 3.0, 6.0, 12.0]), 3), 6).tolist()
    [1.0, 3.0, 7.0, 10.0]
    """
    half = samples // 2
    padded = np.pad(values, half, mode="edge")
    return np.convolve(padded, np.ones(2 * half + 1) / (2 * half + 1), mode="valid")


def _wind_option(wind: WindOption, ride: Ride) -> tuple[bool, tuple[float, float]]:
    """Whether to fit the wind, and else the wind vector it blows towards (east, north) [m/s]."""
    if isinstance(wind, tuple):
        speed_mps, from_deg = (float(value) for value in wind)
        if not (speed_mps >= 0.0 and math.isfinite(from_deg)):
            raise InputError("wind", f"must be (speed_mps >= 0, from_deg), got {wind!r}")
        if speed_mps > 0.0 and not ride.has_position:
            raise InputError("wind", f"{ride.source} has no positions, hence no headings for a wind from a bearing")
        bearing = math.radians(from_deg)
        return False, (-speed_mps * math.sin(bearing), -speed_mps * math.cos(bearing))
    if wind == "fit" and not ride.has_position:
        raise InputError("wind", f"{ride.source} has no positions, hence no headings to fit a wind; use 'still'")
    if wind in ("fit", "still", "auto"):
        return wind == "fit" or (wind == "auto" and ride.has_position), (0.0, 0.0)
    raise InputError("wind", f"must be 'auto', 'fit', 'still' or (speed_mps, from_deg), got {wind!r}")


def _check_arguments(
    mass_kg: float, density: float | None, efficiency: float, window_s: float, block_s: float, resamples: int
) -> None:
    """Raise :class:`InputError` naming the first non-physical argument of :func:`calibrate`."""
    checks = (
        ("mass_kg", mass_kg, 0.0 < mass_kg < 500.0, "a mass of rider and bicycle in kg"),
        ("air_density_kg_per_m3", density, density is None or 0.3 < density < 1.6, "between 0.3 and 1.6 kg/m^3"),
        ("drivetrain_efficiency", efficiency, 0.5 < efficiency <= 1.0, "a fraction between 0.5 and 1"),
        ("window_s", window_s, window_s > 0.0, "a positive duration in s"),
        ("block_s", block_s, block_s > 0.0, "a positive duration in s"),
        ("bootstrap_resamples", resamples, resamples >= 20, "at least 20"),
    )
    for name, value, valid, expected in checks:
        if not valid:
            raise InputError(name, f"must be {expected}, got {value!r}")


def _describe(excluded: Mapping[str, int]) -> str:
    """``"stopped 120, power spike 3"``: the reasons that left samples out."""
    return ", ".join(f"{reason} {count}" for reason, count in excluded.items() if count) or "none"


def _nan_to_none(values: FloatArray) -> list[float | None]:
    """A list for JSON, NaN as null."""
    return [None if math.isnan(value) else value for value in values.tolist()]
