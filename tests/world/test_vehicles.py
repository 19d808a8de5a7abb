"""Tests for emato_sumo.world.vehicles: presets, resistance, fuel model, dynamics, YAML loading.

Reference numbers are the ones of docs/method.md section 2.3 (parameter values) and 2.4 (derived
characteristics, computed from the reference implementation's coefficients).
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml
from pydantic import ValidationError
from scipy.optimize import brentq, minimize_scalar

from emato_sumo.errors import InputError
from emato_sumo.world import vehicles
from emato_sumo.world.vehicles import VehicleModel, fmax, transition

ML_PER_GALLON = 3785.41178
M_PER_MILE = 1609.344


def mpg(v_mps: float, rate_mlps: float) -> float:
    return v_mps / rate_mlps * ML_PER_GALLON / M_PER_MILE


def cruise_rate(model: VehicleModel, v: float, theta: float) -> float:
    """Steady cruise: a_v = 0, so the traction equals the resistance."""
    return float(model.fuel_rate_clamped(v, model.resistance(v, theta)))


def half_unit_of_last_digit(text: str) -> float:
    """Half a unit in the last printed digit of ``text`` (the rounding error of a printed value)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** (-decimals)


@pytest.fixture(scope="module")
def models(sedan: VehicleModel, truck: VehicleModel) -> dict[str, VehicleModel]:
    return {"sedan": sedan, "truck": truck}


# ---------------------------------------------------------------------------------------
# docs/method.md section 2.4 cruise table: rate [mL/s] (mpg), idle-clamped, a_t = resistance(v, theta)

SPEEDS = (10.0, 15.0, 19.44, 20.0, 25.0, 27.0)
CRUISE_TABLE = {
    ("sedan", 0.0): ("0.3875 60.70", "0.5592 63.09", "0.7919 57.74", "0.8283 56.79", "1.2396 47.44", "1.4539 43.68"),
    ("sedan", 0.02): ("0.6127 38.39", "0.9057 38.96", "1.2549 36.44", "1.3066 36.00", "1.8603 31.61", "2.1345 29.75"),
    ("truck", 0.0): ("0.7204 32.65", "1.0408 33.90", "1.4581 31.36", "1.5216 30.92", "2.2188 26.50", "2.5712 24.70"),
    ("truck", 0.02): ("1.4652 16.05", "2.1454 16.45", "2.8841 15.85", "2.9883 15.74", "4.0500 14.52", "4.5489 13.96"),
}
CRUISE_CASES = [
    (name, theta, v, *cell.split())
    for (name, theta), cells in CRUISE_TABLE.items()
    for v, cell in zip(SPEEDS, cells)
]


@pytest.mark.parametrize(("name", "theta", "v", "rate_text", "mpg_text"), CRUISE_CASES)
def test_cruise_table(models, name, theta, v, rate_text, mpg_text):
    model = models[name]
    rate = cruise_rate(model, v, theta)
    # The table is printed to 4 decimals (>= 4 significant digits): agree to its rounding.
    assert abs(rate - float(rate_text)) <= half_unit_of_last_digit(rate_text) + 1e-12
    assert abs(mpg(v, rate) - float(mpg_text)) <= half_unit_of_last_digit(mpg_text) + 1e-12


def test_cruise_uses_true_o4_v4_term(sedan, truck):
    # Decision 1: o4 v^4, not the Frenet code's o4 v^2 typo (+0.0604 / -0.0099 mL/s at 19.44).
    for model, typo_effect in ((sedan, 0.0604), (truck, -0.0099)):
        v = 19.44
        o4 = model.fuel.o[4]
        assert o4 * (v**2 - v**4) == pytest.approx(typo_effect, abs=1e-4)
        a_t = model.resistance(v, 0.0)
        expected = sum(o * v**i for i, o in enumerate(model.fuel.o)) + (
            model.fuel.c[0] + model.fuel.c[1] * v + model.fuel.c[2] * v**2
        ) * a_t
        assert model.fuel_rate(v, a_t) == pytest.approx(expected, rel=1e-14)


# ---------------------------------------------------------------------------------------
# docs/method.md section 2.3 parameter values


def test_sedan_preset_values(sedan):
    r = sedan.road_load
    assert r.k1_per_m == 0.0003946666666666667
    assert r.k2_mps2 == 0.14715
    assert r.k3_mps2 == 9.81
    assert sedan.physical is None
    assert sedan.fuel.o == (0.146269884, 0.0102544085, -0.00092819697, 2.154232e-05, -4.242666666666667e-07)
    assert sedan.fuel.c == (0.07224, 0.09681, 0.001075)
    assert sedan.fuel.idle_mlps == 0.052
    assert sedan.limits.jerk_max_mps3 == 10.0


def test_truck_preset_values(truck):
    r = truck.road_load
    assert r.k1_per_m == pytest.approx(1.85e-4, rel=1e-12)
    assert r.k2_mps2 == 0.05886
    assert r.k3_mps2 == 9.81
    assert truck.fuel.o == (3.35052784e-01, 9.09017093e-03, 3.75745106e-08, 3.49357492e-08, 6.97402869e-08)
    assert truck.fuel.c == (1.65498859e-01, 3.60700787e-01, 2.42297665e-04)
    assert truck.fuel.idle_mlps == 0.058
    assert truck.limits.jerk_max_mps3 == 5.0


def test_truck_k_from_physical_data(truck):
    p = truck.physical
    assert p is not None
    assert (p.mass_kg, p.frontal_area_m2, p.drag_coefficient, p.rolling_coefficient) == (4800.0, 2.5, 0.6, 0.006)
    assert (p.air_density_kgpm3, p.gravity_mps2) == (1.184, 9.81)
    k1 = 0.5 * p.drag_coefficient * p.air_density_kgpm3 * p.frontal_area_m2 / p.mass_kg
    assert k1 == pytest.approx(1.85e-4, rel=1e-12)
    derived = p.road_load()
    assert derived.k1_per_m == pytest.approx(1.85e-4, rel=1e-12)
    assert derived.k2_mps2 == pytest.approx(0.006 * 9.81, rel=1e-12) == pytest.approx(0.05886, rel=1e-12)
    assert derived.k3_mps2 == 9.81
    # The preset states both; they must agree.
    for key in ("k1_per_m", "k2_mps2", "k3_mps2"):
        assert getattr(derived, key) == pytest.approx(getattr(truck.road_load, key), rel=1e-12)


@pytest.mark.parametrize("name", ["sedan", "truck"])
def test_preset_bounds(models, name):
    limits = models[name].limits
    assert limits.v_mps == (0.0, 27.0)
    assert limits.a_traction_mps2 == (0.0, 3.0)
    assert limits.a_brake_mps2 == (0.0, 5.0)
    assert limits.a_mps2 == (-3.0, 2.0)


def test_sedan_o_is_the_classic_model_remapped(sedan):
    # docs/method.md section 2.3 provenance: o from b = (0.1569, 0.0245, -0.0007415, 0.00005975) and a_v -> a_t.
    b0, b1, b2, b3 = 0.1569, 0.0245, -0.0007415, 0.00005975
    c0, c1, c2 = sedan.fuel.c
    k1, k2 = sedan.road_load.k1_per_m, sedan.road_load.k2_mps2
    expected = (b0 - c0 * k2, b1 - c1 * k2, b2 - c2 * k2 - c0 * k1, b3 - c1 * k1, -c2 * k1)
    np.testing.assert_allclose(sedan.fuel.o, expected, rtol=1e-6)


# ---------------------------------------------------------------------------------------
# docs/method.md section 2.4 derived characteristics


def test_sedan_coasting_polynomial(sedan):
    coast = lambda v: float(sedan.fuel_rate(v, 0.0))  # noqa: E731
    root = brentq(coast, 20.0, 27.0, xtol=1e-10)
    assert 24.69 <= root <= 24.71
    v = np.linspace(0.0, 27.0, 27001)
    f = sedan.fuel_rate(v, 0.0)
    assert np.all(f[v < root - 1e-6] > 0)
    assert np.all(f[v > root + 1e-6] < 0)
    below_idle = brentq(lambda u: coast(u) - 0.052, 15.0, 24.0, xtol=1e-10)
    assert 22.03 <= below_idle <= 22.05
    assert np.all(f[v > below_idle + 1e-6] < 0.052)
    assert np.all(f[v < below_idle - 1e-6] > 0.052)
    # Spot values quoted in docs/method.md section 2.4.
    assert coast(0.0) == pytest.approx(0.146, abs=5e-4)
    assert coast(10.0) == pytest.approx(0.173, abs=5e-4)
    assert coast(20.0) == pytest.approx(0.085, abs=5e-4)
    assert coast(27.0) == pytest.approx(-0.055, abs=5e-4)


def test_clamped_rate_never_below_idle(sedan, truck):
    v, a_t = np.meshgrid(np.linspace(0.0, 27.0, 271), np.linspace(0.0, 3.0, 31))
    for model in (sedan, truck):
        raw = model.fuel_rate(v, a_t)
        clamped = model.fuel_rate_clamped(v, a_t)
        assert clamped.min() >= model.fuel.idle_mlps
        np.testing.assert_array_equal(clamped, np.maximum(raw, model.fuel.idle_mlps))
    # Where the sedan polynomial is below idle, the clamp binds exactly.
    assert sedan.fuel_rate_clamped(27.0, 0.0) == 0.052
    assert sedan.fuel_rate_clamped(0.0, 0.0) == pytest.approx(0.146269884, rel=1e-15)


def test_truck_coasting_never_below_0335(truck):
    v = np.linspace(0.0, 27.0, 27001)
    f = truck.fuel_rate(v, 0.0)
    assert f.min() >= 0.335
    assert f.min() == pytest.approx(0.335052784, rel=1e-12)
    assert f.max() == pytest.approx(0.62, abs=0.005)
    # So the truck's idle clamp (0.058) never binds when coasting.
    np.testing.assert_array_equal(truck.fuel_rate_clamped(v, 0.0), f)


@pytest.mark.parametrize(("name", "ml_per_m", "mpg_value"), [("sedan", 0.03700, 63.6), ("truck", 0.06892, 34.1)])
def test_most_economical_cruise_speed(models, name, ml_per_m, mpg_value):
    model = models[name]
    res = minimize_scalar(
        lambda v: cruise_rate(model, v, 0.0) / v, bounds=(5.0, 27.0), method="bounded", options={"xatol": 1e-8}
    )
    assert res.x == pytest.approx(13.46, abs=0.01)
    assert res.fun == pytest.approx(ml_per_m, abs=5e-6)
    assert ML_PER_GALLON / M_PER_MILE / res.fun == pytest.approx(mpg_value, abs=0.05)


def test_traction_cost(sedan, truck):
    assert truck.fuel_rate(20.0, 3.0) == pytest.approx(22.96, abs=0.005)
    assert sedan.fuel_rate(20.0, 3.0) == pytest.approx(7.40, abs=0.005)
    # dF/da_t via a CasADi jacobian.
    v, a = ca.SX.sym("v"), ca.SX.sym("a")
    for model, expected in ((truck, 7.48), (sedan, 2.44)):
        grad = ca.Function("g", [v, a], [ca.jacobian(model.fuel_rate(v, a), a)])
        value = float(grad(20.0, 1.0))
        assert value == pytest.approx(expected, abs=0.005)
        c0, c1, c2 = model.fuel.c
        assert value == pytest.approx(c0 + c1 * 20.0 + c2 * 400.0, rel=1e-14)


# ---------------------------------------------------------------------------------------
# One formula on floats, numpy arrays, CasADi SX / MX


@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
@pytest.mark.parametrize("name", ["sedan", "truck"])
def test_same_formula_numpy_and_casadi(models, name, symbol):
    model = models[name]
    v, theta, a = symbol.sym("v"), symbol.sym("theta"), symbol.sym("a")
    a_r = model.resistance(v, theta)
    a_t, a_b, _ = model.traction_brake(v, a, theta)
    fn = ca.Function(
        "f",
        [v, theta, a],
        [model.fuel_rate_clamped(v, a_r), a_r, model.fuel_rate(v, a), a_t, a_b, model.executed_fuel_rate(v, a, theta)],
    )
    rng = np.random.default_rng(7)
    vs = rng.uniform(0.0, 27.0, 200)
    thetas = rng.uniform(-0.1, 0.1, 200)
    accels = rng.uniform(-3.0, 2.0, 200)
    out = [np.asarray(x).ravel() for x in fn(vs[None, :], thetas[None, :], accels[None, :])]
    ar_np = model.resistance(vs, thetas)
    at_np, ab_np, _ = model.traction_brake(vs, accels, thetas)
    expected = [
        model.fuel_rate_clamped(vs, ar_np),
        ar_np,
        model.fuel_rate(vs, accels),
        at_np,
        ab_np,
        model.executed_fuel_rate(vs, accels, thetas),
    ]
    for got, want in zip(out, expected):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # Python floats give the same numbers as the arrays.
    for i in range(0, 200, 37):
        assert float(model.resistance(float(vs[i]), float(thetas[i]))) == pytest.approx(ar_np[i], abs=1e-15)
        assert float(model.fuel_rate_clamped(float(vs[i]), float(ar_np[i]))) == pytest.approx(expected[0][i], abs=1e-15)


def test_resistance_values(sedan, truck):
    assert truck.resistance(20.0, 0.0) == pytest.approx(1.85e-4 * 400 + 0.05886, rel=1e-14)
    theta = 0.05
    expected = 0.0003946666666666667 * 100 + 0.14715 * math.cos(theta) + 9.81 * math.sin(theta)
    assert sedan.resistance(10.0, theta) == pytest.approx(expected, rel=1e-14)
    # Slope in radians, not degrees: 0.05 rad adds 9.81 sin(0.05) - k2 (1 - cos 0.05) = 0.4902 m/s^2.
    assert truck.resistance(0.0, theta) - truck.resistance(0.0, 0.0) == pytest.approx(0.4902, abs=1e-4)


def test_fmax_types():
    assert fmax(1.0, 2.0) == 2.0
    np.testing.assert_array_equal(fmax(np.array([1.0, 3.0]), 2.0), [2.0, 3.0])
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [fmax(0.5, x)])
    assert float(f(0.2)) == 0.5 and float(f(0.7)) == 0.7
    assert vehicles.math_module(1.0, np.ones(2)) is np
    assert vehicles.math_module(1.0, x) is ca


# ---------------------------------------------------------------------------------------
# traction / brake split and the discrete transition


def test_traction_brake_split(truck, sedan):
    rng = np.random.default_rng(3)
    v = rng.uniform(0.0, 27.0, 5000)
    a = rng.uniform(-3.0, 2.0, 5000)
    theta = rng.uniform(-0.1, 0.1, 5000)
    for model in (truck, sedan):
        a_t, a_b, a_r = model.traction_brake(v, a, theta)
        np.testing.assert_allclose(a_t - a_b - a_r, a, rtol=0, atol=1e-14)
        np.testing.assert_allclose(a_r, model.resistance(v, theta), rtol=0, atol=0)
        assert np.all(a_t >= 0) and np.all(a_b >= 0)
        assert np.all((a_t > 0) != (a_b > 0))  # exactly one is non-zero (no exact zero demand here)
        assert np.all(a_t * a_b == 0)
        np.testing.assert_allclose(
            model.executed_fuel_rate(v, a, theta), model.fuel_rate_clamped(v, np.maximum(0.0, a + a_r)), atol=0
        )
    # Hand-computed cases (truck): cruising on the flat needs traction...
    a_t, a_b, a_r = truck.traction_brake(20.0, 0.0, 0.0)
    assert (float(a_t), float(a_b), float(a_r)) == pytest.approx((0.13286, 0.0, 0.13286), abs=1e-12)
    # ... holding speed downhill needs the brake.
    a_t, a_b, a_r = truck.traction_brake(20.0, 0.0, -0.05)
    expected_r = 0.074 + 0.05886 * math.cos(-0.05) + 9.81 * math.sin(-0.05)
    assert float(a_t) == 0.0
    assert float(a_b) == pytest.approx(-expected_r, abs=1e-12) == pytest.approx(0.3575, abs=1e-4)


def test_transition_floats_and_arrays():
    s, v, a = transition(10.0, 20.0, 1.5, -4.0, 0.1)
    assert s == pytest.approx(10.0 + 2.0 + 0.5 * 1.5 * 0.01, abs=1e-14)
    assert v == pytest.approx(20.15, abs=1e-14)
    assert a == pytest.approx(1.1, abs=1e-14)
    arrays = transition(np.array([0.0, 5.0]), np.array([1.0, 2.0]), np.array([2.0, -1.0]), np.array([0.0, 3.0]), 0.5)
    np.testing.assert_allclose(arrays[0], [0.0 + 0.5 + 0.25, 5.0 + 1.0 - 0.125], atol=1e-14)
    np.testing.assert_allclose(arrays[1], [2.0, 1.5], atol=1e-14)
    np.testing.assert_allclose(arrays[2], [2.0, 0.5], atol=1e-14)


def test_transition_casadi():
    s, v, a, j = ca.MX.sym("s"), ca.MX.sym("v"), ca.MX.sym("a"), ca.MX.sym("j")
    fn = ca.Function("step", [s, v, a, j], list(transition(s, v, a, j, 0.1)))
    out = [float(x) for x in fn(3.0, 12.0, -2.0, 7.0)]
    assert out == pytest.approx([3.0 + 1.2 - 0.01, 11.8, -1.3], abs=1e-14)
    # Position ignores the jerk: d s_next / d j = 0; d s_next / d a = dt^2 / 2.
    jac = ca.Function("J", [s, v, a, j], [ca.jacobian(transition(s, v, a, j, 0.1)[0], ca.vertcat(s, v, a, j))])
    np.testing.assert_allclose(np.asarray(jac(0, 0, 0, 0)).ravel(), [1.0, 0.1, 0.005, 0.0], atol=1e-15)


# ---------------------------------------------------------------------------------------
# Loading from YAML and the errors


def preset_dict(name: str) -> dict:
    return yaml.safe_load((vehicles.PRESET_DIR / f"{name}.yaml").read_text())


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_load_user_yaml_with_resistance(tmp_path):
    data = preset_dict("sedan")
    data["name"] = "my_car"
    data["resistance"]["k1_per_m"] = 5e-4
    data["fuel"]["idle_mlps"] = 0.1
    data["limits"]["jerk_max_mps3"] = 3.0
    path = write_yaml(tmp_path / "my_car.yaml", data)
    model = vehicles.load(path)
    assert model.name == "my_car"
    assert model.road_load.k1_per_m == 5e-4
    assert model.limits.jerk_max_mps3 == 3.0
    assert model.resistance(10.0, 0.0) == pytest.approx(5e-4 * 100 + 0.14715, rel=1e-14)
    assert model.fuel_rate_clamped(27.0, 0.0) == 0.1
    assert vehicles.load(str(path)) == model  # a string path works as well


def test_load_user_yaml_with_physical(tmp_path):
    data = preset_dict("truck")
    del data["resistance"]
    data["name"] = "bus"
    data["physical"] = {"mass_kg": 12000.0, "frontal_area_m2": 7.5, "drag_coefficient": 0.65, "rolling_coefficient": 0.008}
    path = write_yaml(tmp_path / "bus.yml", data)
    model = vehicles.load(path)
    # Defaults: air density 1.184 kg/m^3, g = 9.81 m/s^2.
    assert model.road_load.k1_per_m == pytest.approx(0.5 * 0.65 * 1.184 * 7.5 / 12000.0, rel=1e-14)
    assert model.road_load.k1_per_m == pytest.approx(2.405e-4, rel=1e-12)
    assert model.road_load.k2_mps2 == pytest.approx(0.07848, rel=1e-12)
    assert model.road_load.k3_mps2 == 9.81
    assert model.resistance(20.0, 0.03) == pytest.approx(
        2.405e-4 * 400 + 0.07848 * math.cos(0.03) + 9.81 * math.sin(0.03), rel=1e-12
    )


def test_physical_data_contradicting_resistance_is_an_error(tmp_path):
    data = preset_dict("truck")
    data["resistance"]["k1_per_m"] = 2e-4  # the physical data give 1.85e-4
    with pytest.raises(InputError) as info:
        vehicles.load(write_yaml(tmp_path / "odd.yaml", data))
    assert "odd.yaml" in str(info.value) and "k1_per_m" in str(info.value) and "contradicts" in str(info.value)


def test_an_edited_vehicle_file_is_read_again(tmp_path):
    data = preset_dict("sedan")
    path = write_yaml(tmp_path / "car.yaml", data)
    assert vehicles.load(path).fuel.idle_mlps == 0.052
    data["fuel"]["idle_mlps"] = 0.2
    write_yaml(path, data)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000))
    assert vehicles.load(path).fuel.idle_mlps == 0.2


def test_unknown_vehicle_name_lists_presets():
    with pytest.raises(InputError) as info:
        vehicles.load("bus")
    message = str(info.value)
    assert "'bus'" in message and "sedan" in message and "truck" in message


def _load_error(tmp_path: Path, data: dict | None = None, text: str | None = None, name: str = "vehicle.yaml") -> InputError:
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    else:
        write_yaml(path, data)
    with pytest.raises(InputError) as info:
        vehicles.load(path)
    assert str(path) in str(info.value)
    return info.value


def test_unknown_key_names_file_and_key(tmp_path):
    data = preset_dict("sedan")
    data["fuel"]["o5"] = 1.0
    err = _load_error(tmp_path, data)
    assert "fuel.o5" in str(err) and "unknown key" in str(err)
    data = preset_dict("sedan")
    data["colour"] = "red"
    err = _load_error(tmp_path, data, name="top.yaml")
    assert "colour" in str(err) and "unknown key" in str(err)


def test_unknown_key_in_physical_names_full_key_path(tmp_path):
    for with_resistance in (True, False):
        data = preset_dict("truck")
        if not with_resistance:
            del data["resistance"]
        data["physical"]["wheelbase_m"] = 3.0
        err = _load_error(tmp_path, data, name=f"phys_{with_resistance}.yaml")
        assert "physical.wheelbase_m" in str(err) and "unknown key" in str(err)
    data = preset_dict("truck")
    del data["resistance"]
    data["physical"]["mass_kg"] = -1.0
    err = _load_error(tmp_path, data, name="negative_mass.yaml")
    assert "physical.mass_kg" in str(err) and "in (0, 100000] (got -1.0)" in str(err)


def test_missing_key_names_file_and_key(tmp_path):
    data = preset_dict("sedan")
    del data["fuel"]["idle_mlps"]
    err = _load_error(tmp_path, data)
    assert "fuel.idle_mlps" in str(err) and "missing" in str(err)
    data = preset_dict("sedan")
    del data["resistance"]
    err = _load_error(tmp_path, data, name="no_resistance.yaml")
    assert "resistance" in str(err) and "physical" in str(err)


@pytest.mark.parametrize(
    ("key", "bounds"), [("v_mps", [27.0, 27.0]), ("a_mps2", [2.0, -3.0]), ("a_traction_mps2", [3.0, 0.0]), ("a_brake_mps2", [5.0, 1.0])]
)
def test_lower_bound_not_below_upper(tmp_path, key, bounds):
    data = preset_dict("truck")
    data["limits"][key] = bounds
    err = _load_error(tmp_path, data)
    assert "limits" in str(err) and key in str(err) and "lower bound" in str(err)


def test_negative_speed_bound_rejected(tmp_path):
    data = preset_dict("truck")
    data["limits"]["v_mps"] = [-1.0, 27.0]
    err = _load_error(tmp_path, data)
    assert "limits.v_mps[0]" in str(err) and "in [0, 60] (got -1.0)" in str(err)


def test_non_yaml_content(tmp_path):
    err = _load_error(tmp_path, text="name: x\n  fuel: [1, 2\n", name="broken.yaml")
    assert "not valid YAML" in str(err)
    err = _load_error(tmp_path, text="just a sentence, not a mapping\n", name="scalar.yaml")
    assert "mapping" in str(err)


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(InputError) as info:
        vehicles.load(path)
    assert str(path) in str(info.value) and "not found" in str(info.value)


def test_presets_are_frozen(sedan):
    with pytest.raises(ValidationError, match="frozen"):
        sedan.name = "other"  # type: ignore[misc]
    assert copy.deepcopy(sedan) == sedan


def test_the_speed_change_fuel_is_the_traction_part_of_the_executed_fuel() -> None:
    """With traction throughout (no clamp, no braking) the executed fuel of any motion is the
    raw cruise rate integrated over time plus int c(v) dv: what the summary's fuel at equal
    start and end speed takes away."""
    truck = vehicles.load("truck")
    dt = 1e-4
    t = np.arange(0.0, 8.0, dt)
    v = 15.0 + 2.0 * t / 8.0 + 0.1 * np.sin(t)
    a = np.gradient(v, dt)
    assert np.all(a + truck.resistance(v, 0.0) > 0)
    executed = np.sum(truck.executed_fuel_rate(v, a, 0.0)) * dt
    cruise = np.sum(truck.fuel_rate(v, truck.resistance(v, 0.0))) * dt
    assert executed == pytest.approx(cruise + truck.speed_change_fuel_ml(v[0], v[-1]), rel=1e-5)
    c0, c1, c2 = truck.fuel.c
    assert truck.speed_change_fuel_ml(10.0, 20.0) == pytest.approx(c0 * 10 + c1 * 150 + c2 * 7000 / 3)
    assert truck.speed_change_fuel_ml(20.0, 10.0) == pytest.approx(-truck.speed_change_fuel_ml(10.0, 20.0))


@pytest.mark.parametrize("braking", ["idle_clamp", "fuel_cut"])
def test_a_given_grade_is_the_slope_s_cosine_and_sine(truck, braking):
    """The resistance, the traction split and the executed fuel rate take the slope's cosine
    and sine when the caller has them (vehicles.grade_of): the same numbers, bit for bit."""
    model = truck.model_copy(update={"fuel": truck.fuel.model_copy(update={"braking": braking})})
    v, a = np.linspace(0.0, 30.0, 31), np.linspace(-3.0, 2.0, 31)
    theta = np.linspace(-0.07, 0.07, 31)
    grade = vehicles.grade_of(theta)
    np.testing.assert_array_equal(grade[0], np.cos(theta))
    np.testing.assert_array_equal(grade[1], np.sin(theta))
    np.testing.assert_array_equal(model.resistance(v, theta, grade), model.resistance(v, theta))
    for got, expected in zip(model.traction_brake(v, a, theta, grade), model.traction_brake(v, a, theta), strict=True):
        np.testing.assert_array_equal(got, expected)
    rate = model.executed_fuel_rate(v, a, theta)
    assert (rate > 0).any() and (np.diff(rate) != 0).any()
    np.testing.assert_array_equal(model.executed_fuel_rate(v, a, theta, grade), rate)
