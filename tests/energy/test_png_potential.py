"""How much pulse and glide can save: the continuous-time bound and the discrete cycle."""

from __future__ import annotations

import numpy as np
import pytest

from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.energy.png_potential import (
    PeriodicCycle,
    continuous_bound_pct,
    cruise_rate,
    lower_convex_envelope,
)


def test_the_lower_convex_envelope() -> None:
    x = np.linspace(-1.0, 1.0, 201)
    np.testing.assert_allclose(lower_convex_envelope(x, x**2), x**2)
    np.testing.assert_allclose(lower_convex_envelope(x, -(x**2)), -1.0, atol=1e-12)  # the chord of a concave arc
    w = np.sin(3 * x)
    envelope = lower_convex_envelope(x, w)
    assert np.all(envelope <= w + 1e-12) and np.all(np.diff(envelope, 2) >= -1e-12)


def test_the_truck_cannot_save_anything_in_continuous_time(truck, sedan) -> None:
    """The truck's cruise rate is convex at every speed; the sedan's bends down below ~4 m/s."""
    speeds = np.arange(1.0, 27.0, 0.5)
    assert np.all(continuous_bound_pct(truck, speeds, 0.0) == 0.0)
    sedan_bound = continuous_bound_pct(sedan, speeds, 0.0)
    assert sedan_bound[speeds <= 4.0].min() > 0.0 and np.all(sedan_bound[speeds >= 7.0] == 0.0)


@pytest.mark.parametrize(("name", "mean_speed"), [("truck", 20.0), ("sedan", 3.0), ("sedan", 20.0)])
def test_no_periodic_profile_beats_the_bound(truck, sedan, name: str, mean_speed: float) -> None:
    """Random periodic speed profiles, their fuel integrated finely (1 ms): never below the
    bound's share of the cruise fuel at the same average speed."""
    vehicle = {"truck": truck, "sedan": sedan}[name]
    rng = np.random.default_rng(7)
    dt, period = 1e-3, 10.0
    t = np.arange(0.0, period, dt)
    bound = float(continuous_bound_pct(vehicle, np.array([mean_speed]), 0.0)[0])
    cruise = float(cruise_rate(vehicle, mean_speed, 0.0)) * period
    for _ in range(20):
        harmonics = rng.integers(1, 6, 3)
        v = mean_speed + sum(rng.uniform(-1, 1) * np.sin(2 * np.pi * h * t / period + rng.uniform(0, 6)) for h in harmonics)
        v = mean_speed + (v - v.mean()) * min(1.0, 0.9 * mean_speed / np.abs(v - v.mean()).max())
        a = np.gradient(v, dt)
        fuel = float(np.sum(vehicle.executed_fuel_rate(v, a, 0.0)) * dt)
        assert fuel >= (1.0 - bound / 100.0) * cruise * (1.0 - 1e-6)


def test_the_discrete_cycle_saving_is_the_time_step_artefact(truck) -> None:
    """The best 7.5 s cycle at 20 m/s saves a little in the forward-Euler accounting, and
    about proportionally less at a finer step; the bound is zero."""
    savings = {}
    for dt in (0.1, 0.05):
        cycle = PeriodicCycle(truck, int(round(7.5 / dt)), dt, 2.0, 0.0)
        savings[dt] = 1.0 - cycle.fuel_ml(20.0) / (float(cruise_rate(truck, 20.0, 0.0)) * 7.5)
    assert 5e-4 < savings[0.1] < 3e-3
    assert 0.0 <= savings[0.05] < 0.6 * savings[0.1]


def test_the_command_prints_the_table_and_rejects_bad_speeds(capsys, tmp_path) -> None:
    assert main(["png-potential", "--vehicle", "truck", "--speeds", "20,20,1", "--plot", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.strip().startswith("20.00"))
    assert row.split()[3] == "0.000" and float(row.split()[4]) > 0.1  # bound 0, best cycle ~0.2 %
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["png-potential", "--vehicle", "truck", "--speeds", "20,40,1"]) == EXIT_INPUT
    assert "--speeds" in capsys.readouterr().err
