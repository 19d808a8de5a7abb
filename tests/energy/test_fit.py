"""Fitting the fuel polynomial: synthetic data, SUMO's emissionsMap, an analytic engine map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.energy import engine_map, polynomial, sumo_map
from emato_sumo.errors import InputError
from emato_sumo.world import vehicles

TRUCK_ROAD_LOAD = ["--mass-kg", "4800", "--frontal-area-m2", "2.5", "--cd", "0.6", "--rolling-coeff", "0.006"]
# A Willans-line diesel: fuel power = (engine power + friction c_f w) / e, heating value 43 kJ/g,
# 835 g/L; full load 400 N m from 800 to 3500 rpm.
EFFICIENCY, FRICTION_NM, HEATING_J_PER_G, DENSITY = 0.4, 20.0, 43e3, 835.0
GEARS, FINAL_DRIVE, WHEEL_RADIUS_M, TRANSMISSION, MASS_KG = (6.0, 3.5, 2.2, 1.5, 1.0, 0.8), 3.9, 0.4, 0.92, 4800.0


def willans_rate(speed_rpm, torque_nm):
    """The exact fuel rate [mL/s] of the analytic engine."""
    omega = np.asarray(speed_rpm) * 2 * np.pi / 60
    return (np.asarray(torque_nm) + FRICTION_NM) * omega / EFFICIENCY / HEATING_J_PER_G / DENSITY * 1000.0


@pytest.fixture(scope="module")
def willans_csv(tmp_path_factory) -> Path:
    speed, torque = np.meshgrid(np.arange(800.0, 3501.0, 100.0), np.arange(0.0, 401.0, 25.0), indexing="ij")
    path = tmp_path_factory.mktemp("engine") / "willans.csv"
    grams = willans_rate(speed, torque) * DENSITY / 1000.0
    pd.DataFrame({"speed_rpm": speed.ravel(), "torque_nm": torque.ravel(), "fuel_gps": grams.ravel()}).to_csv(path, index=False)
    return path


def test_the_fit_recovers_known_coefficients_exactly():
    rng = np.random.default_rng(3)
    v, a_t = rng.uniform(0.5, 30.0, 400), rng.uniform(0.01, 3.0, 400)
    truth = np.array([0.3, 0.01, 2e-4, 3e-6, 4e-8, 0.17, 0.36, 2.4e-4])
    rate = polynomial.design_matrix(v, a_t) @ truth
    result = polynomial.fit(v, a_t, rate, idle_mlps=0.05)
    np.testing.assert_allclose([*result.o, *result.c], truth, rtol=1e-9, atol=1e-12)
    assert result.accuracy_pct == pytest.approx(100.0, abs=1e-9) and result.points == 400
    # Idle, standstill and coasting points are left out of the fit and of the metric.
    keep = polynomial.fitted_points(np.array([0.0, 5.0, 5.0, 5.0]), np.array([1.0, 0.0, 1.0, 1.0]), np.array([1.0, 1.0, 0.0505, 1.0]), 0.05)
    assert keep.tolist() == [False, False, False, True]


def test_too_few_points_are_refused():
    with pytest.raises(ValueError, match="do not determine the 8 coefficients"):
        polynomial.fit(np.full(20, 10.0), np.linspace(0.1, 2.0, 20), np.linspace(1.0, 3.0, 20), 0.05)


def test_accuracy_is_100_minus_the_mean_absolute_percentage_error():
    assert polynomial.accuracy_pct(np.array([1.0, 2.0, 4.0]), np.array([1.1, 1.8, 4.0])) == pytest.approx(100 - 100 * (0.1 + 0.1 + 0) / 3)


@pytest.mark.sumo
def test_emissions_map_samples_one_class_on_a_small_grid():
    grid = sumo_map.Grid(v_mps=(0.0, 20.0, 5.0), a_mps2=(-1.0, 1.0, 0.5), slope_deg=(0.0, 2.0, 2.0))
    samples = sumo_map.emissions_map("HBEFA4/PC_petrol_Euro-4", 745.0, grid)
    assert len(samples.v_mps) == 5 * 5 * 2
    assert samples.idle_mlps > 0 and np.all(samples.rate_mlps >= 0)
    # Uphill costs more than level at the same speed and acceleration.
    level = samples.rate_mlps[(samples.v_mps == 10) & (samples.a_mps2 == 0.5) & (samples.slope_rad == 0)]
    uphill = samples.rate_mlps[(samples.v_mps == 10) & (samples.a_mps2 == 0.5) & (samples.slope_rad > 0)]
    assert uphill[0] > level[0]
    with pytest.raises(InputError, match="emission class 'HBEFA4/NOPE'"):
        sumo_map.emissions_map("HBEFA4/NOPE", 745.0, grid)


@pytest.mark.sumo
def test_fit_command_writes_a_vehicle_file_every_scenario_accepts(tmp_path: Path, capsys):
    out = tmp_path / "rigid_truck.yaml"
    code = main(["fit", "--emission-class", "HBEFA4/RT_le7.5t_Euro-VI_A-C", *TRUCK_ROAD_LOAD, "--length-m", "7.5", "--width-m", "2.4",
                 "-o", str(out), "--v-grid=0,30,2", "--a-grid=-2,2,0.5", "--slope-grid=-4,4,2"])
    assert code == 0
    printed = capsys.readouterr().out
    model = vehicles.load(out)
    assert model.fit is not None and model.fit.accuracy_pct >= 98.0 and f"{model.fit.accuracy_pct:.3f}" in printed
    assert model.sumo.emission_class == "HBEFA4/RT_le7.5t_Euro-VI_A-C" and model.sumo.fuel == "diesel"
    assert model.sumo.fuel_density_gpl == 835.0
    assert model.road_load.k1_per_m == pytest.approx(0.5 * 0.6 * 1.184 * 2.5 / 4800)
    from emato_sumo.study import scenario

    loaded = scenario.load(_scenario(tmp_path, out))
    assert loaded.base.vehicle == str(out)


def _scenario(tmp_path: Path, vehicle: Path) -> Path:
    path = tmp_path / "uses_fit.yaml"
    path.write_text(f"kind: png\nvehicle: {vehicle}\n")
    return path


def test_the_eco_gear_policy_picks_the_highest_gear_that_can_serve(willans_csv: Path):
    engine = engine_map.read_engine_map(willans_csv, DENSITY)
    driveline = engine_map.Driveline(GEARS, FINAL_DRIVE, WHEEL_RADIUS_M, TRANSMISSION, MASS_KG)
    v, a_t = np.meshgrid(np.arange(2.0, 30.0, 1.0), np.arange(0.1, 2.0, 0.1))
    v, a_t = v.ravel(), a_t.ravel()
    gear, rate = engine_map.eco_gear(engine, driveline, v, a_t)
    speed, torque = driveline.operating_points(v, a_t)
    inside = (speed >= 800) & (speed <= 3500) & (torque <= 400)
    # Friction grows with engine speed at equal power, so the slowest-turning feasible gear wins.
    expected = np.where(inside.any(axis=0), len(GEARS) - 1 - np.argmax(inside[::-1], axis=0), -1)
    np.testing.assert_array_equal(gear, expected)
    served = gear >= 0
    assert served.mean() > 0.5
    exact = willans_rate(speed[gear[served], np.flatnonzero(served)], torque[gear[served], np.flatnonzero(served)])
    np.testing.assert_allclose(rate[served], exact, rtol=1e-9)  # bilinear map, bilinear interpolation: exact


@pytest.mark.sumo
@pytest.mark.slow
def test_fit_command_from_an_engine_map_writes_the_figure(tmp_path: Path, willans_csv: Path, capsys):
    out, figure = tmp_path / "willans.yaml", tmp_path / "willans.png"
    code = main(["fit", "--engine-map", str(willans_csv), *TRUCK_ROAD_LOAD, "--gear-ratios", ",".join(map(str, GEARS)),
                 "--final-drive", str(FINAL_DRIVE), "--wheel-radius-m", str(WHEEL_RADIUS_M), "--efficiency", str(TRANSMISSION),
                 "--sumo-emission-class", "HBEFA4/RT_le7.5t_Euro-VI_A-C", "-o", str(out), "--plot", str(figure)])
    assert code == 0
    model = vehicles.load(out)
    assert model.fit.accuracy_pct > 90.0 and "ECO gear" in model.fit.source
    assert model.fuel.idle_mlps == pytest.approx(willans_rate(800.0, 0.0))
    assert figure.stat().st_size > 10_000 and figure.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("content", "message"), [
    ("speed_rpm,torque_nm\n1000,0\n", "needed: exactly one of fuel_mlps"),
    ("speed_rpm,fuel_gps\n1000,0.1\n", "needed: torque_nm"),
    ("speed_rpm,torque_nm,fuel_gps\n1000,0,0.1\n1000,100,0.5\n2000,0,0.2\n", "full grid"),
    ("speed_rpm,torque_nm,fuel_gps\n1000,0,0.1\n1000,100,-0.5\n2000,0,0.2\n2000,100,0.9\n", "non-negative"),
    ("speed_rpm,torque_nm,fuel_gps\n-1000,0,0.1\n-1000,100,0.5\n2000,0,0.2\n2000,100,0.9\n", "positive"),
])
def test_malformed_engine_maps_are_refused_naming_the_file(tmp_path: Path, content: str, message: str, capsys):
    path = tmp_path / "bad_map.csv"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as caught:
        engine_map.read_engine_map(path, DENSITY)
    assert str(path) in str(caught.value)
    out = tmp_path / "never.yaml"
    assert main(["fit", "--engine-map", str(path), *TRUCK_ROAD_LOAD, "--gear-ratios", "3,1", "--final-drive", "4",
                 "--wheel-radius-m", "0.4", "--sumo-emission-class", "HBEFA4/RT_le7.5t_Euro-VI_A-C", "-o", str(out)]) == EXIT_INPUT
    assert str(path) in capsys.readouterr().err and not out.exists()


def test_an_engine_map_fit_needs_the_driveline(tmp_path: Path, willans_csv: Path, capsys):
    assert main(["fit", "--engine-map", str(willans_csv), *TRUCK_ROAD_LOAD, "-o", str(tmp_path / "x.yaml")]) == EXIT_INPUT
    assert "--gear-ratios" in capsys.readouterr().err


@pytest.mark.parametrize(("change", "key"), [({"--mass-kg": "-5"}, "--mass-kg"), ({"--cd": "0"}, "--cd"), ({"-o": "car.txt"}, "-o")])
def test_bad_fit_options_exit_2_naming_the_option(tmp_path: Path, change: dict, key: str, capsys):
    options = {"--emission-class": "HBEFA4/PC_petrol_Euro-4", "--mass-kg": "1500", "--frontal-area-m2": "2.2", "--cd": "0.3",
               "--rolling-coeff": "0.01", "-o": "car.yaml"} | change
    options["-o"] = str(tmp_path / options["-o"])
    assert main(["fit", *[item for pair in options.items() for item in pair]]) == EXIT_INPUT
    assert f"error: {key}:" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_fuel_cut_accounting_continues_the_polynomial_to_a_floor_of_zero():
    truck = vehicles.load("truck")
    cut = truck.model_copy(update={"fuel": truck.fuel.model_copy(update={"braking": "fuel_cut"})})
    v, slope = np.array([15.0, 15.0, 15.0, 0.0]), np.zeros(4)
    a = np.array([0.5, -0.2, -2.0, 0.0])
    demand = a + truck.resistance(v, slope)
    np.testing.assert_allclose(cut.executed_fuel_rate(v, a, slope), np.maximum(0.0, truck.fuel_rate(v, demand)))
    assert cut.executed_fuel_rate(15.0, -2.0, 0.0) == 0.0  # hard braking: fuel cut
    assert truck.executed_fuel_rate(15.0, -2.0, 0.0) == pytest.approx(truck.fuel_rate(15.0, 0.0))  # decision 2: f(v, 0)
    np.testing.assert_allclose(cut.executed_fuel_rate(v[:1], a[:1], slope[:1]), truck.executed_fuel_rate(v[:1], a[:1], slope[:1]))


@pytest.mark.sumo
@pytest.mark.slow
def test_planning_with_a_fitted_class_and_scoring_with_sumo_agree(tmp_path: Path, wave_cycle: Path):
    """Issue item: the planner model's fuel and SUMO's fuel of the same trajectory agree."""
    from emato_sumo.study import scenario
    from emato_sumo.study.sweep import run_sweep

    vehicle = tmp_path / "rigid_truck.yaml"
    assert main(["fit", "--emission-class", "HBEFA4/RT_le7.5t_Euro-VI_A-C", *TRUCK_ROAD_LOAD, "--length-m", "7.5", "--width-m", "2.4",
                 "-o", str(vehicle)]) == 0
    assert vehicles.load(vehicle).fuel.braking == "fuel_cut"
    path = tmp_path / "fitted_acc.yaml"
    path.write_text(f"kind: acc\nvehicle: {vehicle}\nslope: rolling\ncycle: {wave_cycle}\nwindow: full\nalgorithm: EMATO-R\nacc: {{initial_gap_m: 40}}\n")
    summary = run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures().summary
    row = summary.iloc[0]
    assert row["fuel_ml"] == pytest.approx(row["sumo_fuel_ml"], rel=5e-3)
