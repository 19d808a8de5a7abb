"""Scenario files: validation, defaults, presets, overrides and sweep expansion."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from emato_sumo.errors import InputError
from emato_sumo.study import scenario

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p for p in (ROOT / "scenarios").glob("*.yaml") if "studies" not in yaml.safe_load(p.read_text()))  # study files: tests/study


def write(tmp_path: Path, text: str, name: str = "case.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def synthetic_acc(tmp_path: Path) -> str:
    """The head of an acc scenario behind a short synthetic cycle (no paper cycles needed)."""
    (tmp_path / "wave.csv").write_text("time_s,speed_mps\n0,12\n30,15\n60,10\n")
    return "kind: acc\ncycle: wave.csv\nwindow: full\nacc: {initial_gap_m: 40}\n"


def error_of(path: Path, overrides: tuple[str, ...] = ()) -> InputError:
    with pytest.raises(InputError) as info:
        scenario.load(path, overrides)
    return info.value


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_validate_and_round_trip(path: Path, tmp_path: Path) -> None:
    loaded = scenario.load(path)
    assert loaded.runs
    # The resolved form is itself a valid scenario that resolves to the same values.
    resolved = loaded.base.resolved()
    again = scenario.load(write(tmp_path, yaml.safe_dump(resolved), name=f"{path.stem}.yaml"))
    assert again.base.resolved() == resolved


def test_sweep_sizes_of_the_paper_studies() -> None:
    runs = {p.stem: len(scenario.load(p).runs) for p in SHIPPED}
    assert runs["acc_combined"] == 2 * 3 * 4
    assert runs["ablation_hwfet"] == 4 * 3
    assert runs["paper_frenet"] == 2 * 3 * 6
    assert runs["png_900m"] == 3
    assert runs["frenet_3lane"] == 2
    assert runs["acc_hwfet"] == 1


def test_defaults_of_kind_acc(tmp_path: Path) -> None:
    acc = scenario.load(write(tmp_path, "kind: acc\n")).base
    assert (acc.vehicle, acc.slope, acc.algorithm, acc.cycle, acc.window) == ("truck", "flat", "EMATO-R", "HWFET", "paper")
    assert acc.acc.d_min_m == 30.0 and acc.acc.d_max_m == 200.0 and acc.acc.time_headway_s == 1.5
    assert acc.horizon.n == 50 and acc.horizon_s == 4.9 and acc.stop.distance_m is None
    assert acc.weights.as_tuple() == (0.0, 14.51, 14.51, 1.16, 38.91)


def test_defaults_of_kinds_frenet_and_png(tmp_path: Path) -> None:
    frenet = scenario.load(write(tmp_path, "kind: frenet\n")).base
    assert (frenet.vehicle, frenet.slope, frenet.algorithm) == ("truck", "rolling", "EMATO-FM")
    assert frenet.stop.distance_m == 2200.0
    assert frenet.frenet.v_desired_mps == pytest.approx(70 / 3.6)
    assert [lane.count for lane in frenet.traffic.lanes] == [26, 20, 26]
    assert sum(lane.count for lane in frenet.traffic.lanes) == 72
    assert [lane.speed_kmh for lane in frenet.traffic.lanes] == [50.0, 56.0, 60.0]
    png = scenario.load(write(tmp_path, "kind: png\n")).base
    assert png.stop.distance_m == 900.0 and png.png.segment_m == 150.0 and png.png.emato_jerk_max_mps3 == 2.0
    assert png.weights.as_tuple() == (0.0, 1e-4, 1e-4, 1e-4, 35.0)


def test_resolved_drops_sections_of_other_kinds(tmp_path: Path) -> None:
    resolved = scenario.load(write(tmp_path, "kind: png\n")).base.resolved()
    assert "png" in resolved and not {"acc", "frenet", "traffic", "cycle", "window"} & set(resolved)


@pytest.mark.parametrize(
    ("preset", "vehicle", "expected"),
    [
        ("holistic", "truck", (0.0, 9.51, 9.51, 1.16, 38.91)),
        ("Jerk", "truck", (0.0, 0.0, 0.0, 1.16, 0.0)),
        ("general", "truck", (0.0, 9.51, 9.51, 1.16, 0.0)),
        ("efficiency", "truck", (0.0, 0.0, 0.0, 0.0, 1.0)),
        ("frenet_2024", "truck", (0.0, 5.0, 5.0, 0.1, 10.0)),
        ("frenet_2024", "sedan", (0.0, 5.0, 5.0, 0.1, 2.0)),
    ],
)
def test_weight_presets(tmp_path: Path, preset: str, vehicle: str, expected: tuple[float, ...]) -> None:
    base = scenario.load(write(tmp_path, f"kind: frenet\nvehicle: {vehicle}\nweights: {preset}\n")).base
    assert base.weights.as_tuple() == expected
    assert base.weights.preset == preset.lower()


def test_weight_preset_with_override_and_explicit_weights(tmp_path: Path) -> None:
    base = scenario.load(write(tmp_path, synthetic_acc(tmp_path) + "weights: {preset: holistic, w_f: 5}\n")).base
    assert base.weights.as_tuple() == (0.0, 9.51, 9.51, 1.16, 5.0)
    # Without a preset key a mapping refines the kind's default preset; preset: null starts from zeros.
    base = scenario.load(write(tmp_path, synthetic_acc(tmp_path) + "weights: {w_j: 2}\n")).base
    assert base.weights.as_tuple() == (0.0, 14.51, 14.51, 2.0, 38.91) and base.weights.preset == "acc_2024"
    base = scenario.load(write(tmp_path, synthetic_acc(tmp_path) + "weights: {preset: null, w_j: 2}\n")).base
    assert base.weights.as_tuple() == (0.0, 0.0, 0.0, 2.0, 0.0) and base.weights.preset is None


def test_sweep_resolves_vehicle_dependent_preset_per_run(tmp_path: Path) -> None:
    loaded = scenario.load(write(tmp_path, "kind: frenet\nweights: frenet_2024\nsweep: {vehicle: [sedan, truck]}\n"))
    assert [run.scenario.weights.w_f for run in loaded.runs] == [2.0, 10.0]
    assert [run.run_id for run in loaded.runs] == ["vehicle-sedan", "vehicle-truck"]


def test_sweep_expansion_order_ids_and_dotted_keys(tmp_path: Path) -> None:
    loaded = scenario.load(
        write(tmp_path, synthetic_acc(tmp_path) + "sweep:\n  slope: [flat, steep]\n  acc.d_min_m: [20, 40]\n  weights: [jerk, holistic]\n")
    )
    assert len(loaded.runs) == 8
    first = loaded.runs[0]
    assert first.run_id == "slope-flat__d_min_m-20__weights-jerk"
    assert first.sweep_values == {"slope": "flat", "acc.d_min_m": 20, "weights": "jerk"}
    assert (first.scenario.acc.d_min_m, first.scenario.weights.preset) == (20.0, "jerk")
    assert loaded.runs[-1].scenario.slope == "steep" and loaded.runs[-1].scenario.acc.d_min_m == 40.0
    assert len({run.run_id for run in loaded.runs}) == 8


def test_overrides_parse_yaml_values(tmp_path: Path) -> None:
    path = write(tmp_path, synthetic_acc(tmp_path) + "sweep: {vehicle: [sedan, truck]}\n")
    loaded = scenario.load(path, ("horizon_s=4", "sweep.vehicle=[truck]", "acc.d_min_m=25", "weights.w_f=1", "window=[5, 50]"))
    assert len(loaded.runs) == 1 and loaded.runs[0].scenario.vehicle == "truck"
    assert loaded.base.horizon.n == 41 and loaded.base.acc.d_min_m == 25.0
    assert loaded.base.weights.w_f == 1.0 and loaded.base.weights.preset == "acc_2024"
    assert loaded.base.window == (5.0, 50.0)


def test_relative_paths_resolve_against_the_scenario_file(tmp_path: Path) -> None:
    vehicle = (ROOT / "emato_sumo" / "world" / "data" / "vehicles" / "truck.yaml").read_text().replace("name: truck", "name: my_truck")
    (tmp_path / "cars").mkdir()
    (tmp_path / "cars" / "mine.yaml").write_text(vehicle)
    (tmp_path / "hill.csv").write_text("distance_m,slope_rad\n0,0\n1000,0.01\n")
    base = scenario.load(write(tmp_path, synthetic_acc(tmp_path) + "vehicle: cars/mine.yaml\nslope: hill.csv\n")).base
    assert base.vehicle == str(tmp_path / "cars" / "mine.yaml")
    assert base.slope == str(tmp_path / "hill.csv")


@pytest.mark.parametrize(
    ("text", "key", "fragment"),
    [
        ("kind: acc\nalgoritm: EMATO-R\n", "algoritm", "unknown key"),
        ("kind: bus\n", "kind", "allowed acc, png, frenet"),
        ("vehicle: truck\n", "kind", "required key is missing"),
        ("kind: acc\nalgorithm: QF-M\n", "algorithm", "allowed Quintic, EMATO-B, EMATO-R, EMATO-V, SUMO, SUMO-IDM, SUMO-ACC"),
        ("kind: acc\nacc: {d_min_m: -3}\n", "acc.d_min_m", "must be a finite number in (0, 1000] (got -3)"),
        ("kind: acc\nacc: {gap: 3}\n", "acc.gap", "unknown key"),
        ("kind: acc\nvehicle: bus\n", "vehicle", "use a preset (sedan, truck)"),
        ("kind: acc\nweights: heavy\n", "weights.preset", "allowed holistic, acc_2024"),
        ("kind: acc\nweights: {w_f: -1}\n", "weights.w_f", "must be a finite number >= 0"),
        ("kind: acc\nhorizon_s: 0.35\n", "horizon_s", "multiple"),
        ("kind: acc\ncycle: FOO\n", "cycle", "unknown drive cycle 'FOO'"),
        ("kind: acc\ncycle: missing.mat\nacc: {initial_gap_m: 20}\n", "cycle", "not found"),
        ("kind: acc\nslope: hilly\n", "slope", "allowed flat, rolling, steep, rolling_fig"),
        ("kind: acc\nwindow: [50, 10]\n", "window", "need 0 <= start < end"),
        ("kind: png\ncycle: HWFET\n", "cycle", "applies to kind acc only"),
        ("kind: png\nacc: {}\n", "acc", "applies to kind acc only"),
        ("kind: acc\ntraffic: {}\n", "traffic", "applies to kind frenet only"),
        ("kind: acc\ncycle: my.csv\n", "cycle", "my.csv not found"),
        ("kind: frenet\nfrenet: {start_lane: 3}\n", "frenet.start_lane", "must be a whole number in [0, 2]"),
        ("kind: frenet\ntraffic: {lanes: [{lane: 3, speed_kmh: 50, first_s_m: 0, spacing_m: 70, count: 2}]}\n", "traffic.lanes[0].lane", "must be a whole number in [0, 2]"),
        ("kind: png\nhorizon_s: 5\n", "horizon_s", "the segment's cruise time, 7.5 s"),
        ("kind: frenet\ntraffic: {lanes: [{lane: 0, speed_kmh: 50, first_s_m: 0, spacing_m: 70, count: 100}]}\n", "traffic.lanes[0]",
         "would start at 6930 m, beyond the"),
        ("kind: acc\nsweep: {vehcle: [sedan]}\n", "sweep.vehcle", "vehcle is not a scenario key to sweep over"),
        ("kind: acc\nsweep: {vehicle: []}\n", "sweep.vehicle", "at least one value"),
        ("kind: png\nsweep: {vehicle: [sedan, bus]}\n", "vehicle", "sweep run vehicle=bus"),
        ("kind: frenet\nweights: frenet_2024\nvehicle: sedan\nsweep: {weights: [holistic, bogus]}\n", "weights.preset", "weights=bogus"),
        ("- just\n- a list\n", None, "mapping"),
        ("kind: [unclosed\n", None, "not valid YAML"),
    ],
)
def test_errors_name_file_key_and_allowed(tmp_path: Path, text: str, key: str | None, fragment: str) -> None:
    path = write(tmp_path, text)
    error = error_of(path)
    assert str(path) in str(error)
    if key is not None:
        assert error.key == key or f"{key}:" in str(error)
    assert fragment in str(error)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("horizon_s", "expected key.path=value"),
        ("acc..d=1", "expected key.path=value"),
        ("horizon_s=[1,", "not valid YAML"),
        ("traffic.lanes[3].lane=1", "no list entry [3]"),
        ("dt_s.x=1", "not a mapping or list"),
    ],
)
def test_override_errors_name_the_option(tmp_path: Path, override: str, fragment: str) -> None:
    error = error_of(write(tmp_path, "kind: acc\ndt_s: 0.1\n"), (override,))
    assert "--set" in str(error) and fragment in str(error)


def test_the_paper_gap_of_a_custom_cycle_is_refused_naming_the_key(tmp_path: Path) -> None:
    (tmp_path / "my.csv").write_text("time_s,speed_mps\n0,10\n60,12\n")
    error = error_of(write(tmp_path, "kind: acc\ncycle: my.csv\nwindow: full\nacc: {initial_gap_m: paper}\n"))
    assert error.key == "acc.initial_gap_m" and "set a gap in metres or 'target'" in str(error)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    error = error_of(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(error) and "file not found" in str(error)


def test_a_file_is_told_from_a_name_by_its_form_and_read_beside_the_scenario(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Whether a vehicle, slope or cycle value is a file follows from its form alone (a suffix or
    a folder), the same for resolving it against the scenario's folder and for loading it; the
    current folder plays no part."""
    from emato_sumo.world import cycles, road, vehicles

    sedan = (ROOT / "emato_sumo" / "world" / "data" / "vehicles" / "sedan.yaml").read_text()
    (tmp_path / "study" / "data").mkdir(parents=True)
    (tmp_path / "study" / "data" / "car").write_text(sedan)  # a vehicle file without a suffix
    (tmp_path / "car").write_text(sedan)  # in the current folder only: a name there, not a file
    (tmp_path / "study" / "grade.csv").write_text("distance_m,grade_pct\n0,1\n5000,1\n")
    monkeypatch.chdir(tmp_path)
    loaded = scenario.load(write(tmp_path / "study", "kind: png\nvehicle: data/car\nslope: grade.csv\n"))
    assert loaded.base.vehicle == str(tmp_path / "study" / "data" / "car") and loaded.base.vehicle_model.name == "sedan"
    assert loaded.base.slope == str(tmp_path / "study" / "grade.csv")
    error = error_of(write(tmp_path / "study", "kind: png\nvehicle: car\n"))
    assert error.key == "vehicle" and "unknown vehicle 'car'" in str(error)
    for value, is_file in (("truck", False), ("car.yaml", True), ("data/car", True), ("car", False)):
        assert vehicles.is_vehicle_file(value) is is_file
    for value, is_file in (("rolling", False), ("grade.csv", True), ("grade", False)):
        assert road.is_profile_file(value) is is_file
    for value, is_file in (("hwfet", False), ("CYC_HWFET.mat", True), ("cycles/wave", True), ("wave", False)):
        assert cycles.is_cycle_file(value) is is_file


def test_a_file_name_that_is_not_a_valid_name_is_told_where_the_name_comes_from(tmp_path: Path) -> None:
    path = write(tmp_path, "kind: png\n", name="scé nario ü.yaml")
    error = error_of(path)
    assert error.source == str(path) and error.key == "name"
    assert "the file has no `name:`, so the scenario's name (the name of its results folder) defaults to the file name, 'scé nario ü'" in str(error)
    assert "add e.g. `name: sc_nario` to the file, or rename the file" in str(error)
    assert scenario.load(path, ["name=mine"]).base.name == "mine"
    assert scenario.load(write(tmp_path, "name: mine\nkind: png\n", name="scé nario ü.yaml")).base.name == "mine"
