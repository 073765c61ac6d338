"""CP and W' from rides: synthetic rides of maximal efforts that follow the two-parameter model."""

from __future__ import annotations

import contextlib
import io
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from optivelo import cli
from optivelo.errors import InfeasibleError
from optivelo.studies.fitness import fit_critical_power, mean_maximal_power, power_at_1hz

TRUE_CP_W = 285.0
TRUE_W_PRIME_J = 21_500.0
EFFORTS_S = (120, 200, 300, 450, 720, 1200)
RECOVERY_S = 600


def effort_ride(efforts_s: tuple[int, ...], seed: int, step_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Time and power of a ride of maximal efforts ``CP + W'/t`` with easy riding between, and sensor noise.

    The power of each sample has pedal-stroke noise of 12 W; the rider rides
    ``RECOVERY_S`` seconds at 55 % of CP before and after each effort.
    """
    rng = np.random.default_rng(seed)
    pieces = [np.full(RECOVERY_S, 0.55 * TRUE_CP_W)]
    for duration in efforts_s:
        pieces += [np.full(duration, TRUE_CP_W + TRUE_W_PRIME_J / duration), np.full(RECOVERY_S, 0.55 * TRUE_CP_W)]
    power = np.concatenate(pieces)
    power = power + rng.normal(0.0, 12.0, power.size)
    time = np.arange(power.size, dtype=float)
    keep = np.arange(0, power.size, int(step_s))
    return time[keep], power[keep]


def write_ride_csv(path: Path, time_s: np.ndarray, power_w: np.ndarray) -> Path:
    """A ride CSV (the calibration's columns) with the power given and a steady 9 m/s on the flat."""
    rows = ["time_s,distance_m,speed_mps,power_w,elevation_m"]
    rows += [f"{t:.1f},{9.0 * t:.1f},9.0,{p:.1f},100.0" for t, p in zip(time_s, power_w, strict=True)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def test_mean_maximal_power_against_brute_force() -> None:
    rng = np.random.default_rng(3)
    rides = [rng.uniform(0.0, 500.0, 70), rng.uniform(0.0, 500.0, 50)]
    curve = mean_maximal_power(rides)
    for length in (1, 7, 50, 70):
        expected = max(
            max(ride[i : i + length].mean() for i in range(ride.size - length + 1))
            for ride in rides
            if ride.size >= length
        )
        assert curve[length - 1] == pytest.approx(expected, rel=1e-12)


def test_gaps_count_as_zero_and_sparse_samples_are_held() -> None:
    power = power_at_1hz([0.0, 2.0, 4.0, 100.0, 101.0], [300.0, 310.0, 320.0, 330.0, np.nan])
    assert power.size == 102
    assert power[:6].tolist() == [300.0, 300.0, 310.0, 310.0, 320.0, 320.0]
    assert np.all(power[14:100] == 0.0)  # the sample at 4 s does not hold across the 96 s pause
    assert power[100] == 330.0
    assert power[101] == 0.0


@pytest.mark.parametrize("step_s", [1.0, 2.0])
def test_fit_recovers_cp_and_w_prime(step_s: float) -> None:
    first = effort_ride(EFFORTS_S[::2], seed=1, step_s=step_s)
    second = effort_ride(EFFORTS_S[1::2], seed=2, step_s=step_s)
    curve = mean_maximal_power([power_at_1hz(*first), power_at_1hz(*second)])
    fit = fit_critical_power(curve)
    assert fit.critical_power_w == pytest.approx(TRUE_CP_W, rel=0.03)
    assert fit.w_prime_j == pytest.approx(TRUE_W_PRIME_J, rel=0.10)
    low, high = fit.critical_power_interval_w
    assert low < fit.critical_power_w < high
    assert fit.window_s == (120.0, 1200.0)
    assert 120.0 <= fit.bounds_s[0] < fit.bounds_s[1] <= 1200.0


def test_an_ordinary_regression_over_all_durations_would_be_biased() -> None:
    """Why the hull: the points between efforts hold recovery and pull a plain fit off the rider's line."""
    curve = mean_maximal_power([power_at_1hz(*effort_ride(EFFORTS_S, seed=4))])
    time = np.arange(120.0, 1201.0)
    slope, intercept = np.polyfit(time, curve[119:1200] * time, 1)
    assert abs(intercept - TRUE_W_PRIME_J) > 0.10 * TRUE_W_PRIME_J or abs(slope - TRUE_CP_W) > 0.03 * TRUE_CP_W
    fit = fit_critical_power(curve)
    assert fit.w_prime_j == pytest.approx(TRUE_W_PRIME_J, rel=0.10)


def test_a_short_ride_is_refused_with_the_reason() -> None:
    curve = mean_maximal_power([power_at_1hz(*effort_ride((), seed=5))])[:130]
    with pytest.raises(InfeasibleError, match="longest ride is 130 s, shorter than the fit window's 1200 s"):
        fit_critical_power(curve)
    steady = mean_maximal_power([np.full(1500, 200.0)])
    with pytest.raises(InfeasibleError, match="no hard effort"):
        fit_critical_power(steady)


def test_command_writes_json_rider_toml_and_plot(tmp_path: Path) -> None:
    rides = [
        write_ride_csv(tmp_path / "a.csv", *effort_ride(EFFORTS_S[:3], seed=6)),
        write_ride_csv(tmp_path / "b.csv", *effort_ride(EFFORTS_S[3:], seed=7)),
    ]
    rider = tmp_path / "rider.toml"
    rider.write_text("[rider]\nmass_kg = 75.0\nmax_power_w = 900.0\ncritical_power_w = 1.0\n\n[resistance]\n"
                     "cda_m2 = 0.3\ncrr = 0.004\n", encoding="utf-8")  # fmt: skip
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(["fitness", *map(str, rides), "--json", str(tmp_path / "f.json"),
                         "--rider-toml", str(rider), "--plot", str(tmp_path / "f.png")])  # fmt: skip
    assert code == 0, out.getvalue()
    data = json.loads((tmp_path / "f.json").read_text(encoding="utf-8"))
    assert data["critical_power_w"] == pytest.approx(TRUE_CP_W, rel=0.03)
    assert data["w_prime_j"] == pytest.approx(TRUE_W_PRIME_J, rel=0.10)
    toml = tomllib.loads(rider.read_text(encoding="utf-8"))
    assert toml["rider"]["mass_kg"] == 75.0
    assert toml["resistance"]["crr"] == 0.004
    assert toml["rider"]["critical_power_w"] == pytest.approx(data["critical_power_w"], abs=0.1)
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    assert "CP " in out.getvalue()
    assert "from 120 s to 1200 s" in out.getvalue()
