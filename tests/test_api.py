"""The Python API: run_scenario on files and mappings, its results, its errors; the examples."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

import emato_sumo
from emato_sumo.cli.main import main
from emato_sumo.errors import InputError
from emato_sumo.study.outputs import NETWORK_FILE

ROOT = Path(__file__).resolve().parents[1]
PNG_300M = {"kind": "png", "vehicle": "sedan", "stop": {"distance_m": 300}, "sweep": {"algorithm": ["CC", "Quintic-E"]}}
COMPARED = ["run_id", "algorithm", "duration_s", "distance_m", "fuel_ml", "sumo_fuel_ml", "rms_jerk", "n_solves"]


@pytest.mark.sumo
def test_a_mapping_runs_exactly_like_the_same_scenario_file_on_the_command_line(tmp_path: Path) -> None:
    results = emato_sumo.run_scenario({"name": "png_300m", **PNG_300M}, out=tmp_path / "api", progress=False)
    assert results.path == tmp_path / "api" / "png_300m"
    assert list(results.summary["algorithm"]) == ["CC", "Quintic-E"]
    # distance between the first and the last recorded sample: the last step (20 m/s x 0.1 s) is not counted
    assert results.summary["distance_m"].min() >= 300 - 2.0 - 1e-6 and results.summary["sumo_fuel_ml"].min() > 0
    (tmp_path / "png_300m.yaml").write_text(yaml.safe_dump(PNG_300M))
    assert main([str(tmp_path / "png_300m.yaml"), "--out", str(tmp_path / "cli")]) == 0
    from_cli = pd.read_csv(tmp_path / "cli" / "png_300m" / "summary.csv")
    pd.testing.assert_frame_equal(results.summary[COMPARED], from_cli[COMPARED])
    summary, path = results  # unpacks as (summary, path)
    assert path == results.path and summary is results.summary
    assert results.run_dir("algorithm-CC") == path / "algorithm-CC"
    with pytest.raises(ValueError, match="2 runs: name one of algorithm-CC, algorithm-Quintic-E"):
        results.run_dir()
    with pytest.raises(ValueError, match="no run 'CC'"):
        results.run_dir("CC")


@pytest.mark.sumo
def test_a_file_with_overrides_and_its_run_folder(tmp_path: Path) -> None:
    scenario = tmp_path / "cruise.yaml"
    scenario.write_text("kind: png\nvehicle: truck\nslope: rolling\nstop: {distance_m: 900}\n")
    results = emato_sumo.run_scenario(scenario, overrides={"stop.distance_m": 150, "algorithm": "CC", "png.v_desired_mps": 15},
                                      out=tmp_path, progress=False)
    row = results.summary.iloc[0]
    assert row["algorithm"] == "CC" and row["avg_speed_mps"] == pytest.approx(15.0, abs=0.05)
    assert 150.0 - 1.5 - 1e-6 <= row["distance_m"] <= 150.0  # the last step (15 m/s x 0.1 s) is not counted
    run_dir = results.run_dir()
    assert run_dir == tmp_path / "cruise" / "single"
    resolved = yaml.safe_load((run_dir / "scenario.yaml").read_text())
    assert resolved["stop"]["distance_m"] == 150 and resolved["png"]["v_desired_mps"] == 15
    assert (run_dir / NETWORK_FILE).read_bytes() == (ROOT / "networks" / "single_lane_rolling.net.xml").read_bytes()
    timeseries = pd.read_csv(run_dir / "timeseries.csv")
    assert timeseries["v_mps"].iloc[-1] == pytest.approx(15.0, abs=1e-6)


def test_invalid_input_raises_before_anything_is_written(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"^<scenario mapping>: png.segment_m: must be a finite number in \(0, 10000\] \(got -1\)$"):
        emato_sumo.run_scenario({**PNG_300M, "png": {"segment_m": -1}}, out=tmp_path)
    with pytest.raises(InputError, match=r"acc_hwfet.yaml \(overrides stop.time_s=-3\): stop.time_s: must be a finite number in"):
        emato_sumo.run_scenario(ROOT / "scenarios" / "acc_hwfet.yaml", overrides={"stop.time_s": -3}, out=tmp_path)
    with pytest.raises(InputError, match=r"^overrides: stop.time_s\[0\]: \[0\] indexes a list, but this is a mapping$"):
        emato_sumo.run_scenario(PNG_300M, overrides={"stop.time_s[0]": 1}, out=tmp_path)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(("arguments", "message"), [
    ({"overrides": [("stop.time_s", 5)]}, "overrides: expected a mapping of dotted keys to values such as {'stop.time_s': 30}, got a list"),
    ({"overrides": {5: 5}}, "overrides: key 5 is not a dotted scenario key: keys are texts such as 'stop.time_s'"),
    ({"overrides": "stop.time_s=5"}, "overrides: expected a mapping of dotted keys to values such as {'stop.time_s': 30}, "
                                     "got the text 'stop.time_s=5'"),
    ({"jobs": "2"}, "jobs: expected a whole number of runs at a time (1 or more), got '2' (str)"),
    ({"jobs": 0}, "jobs: must be at least 1, got 0"),
    ({"jobs": 1.5}, "jobs: expected a whole number of runs at a time (1 or more), got 1.5 (float)"),
])
def test_arguments_of_the_wrong_type_are_input_errors_naming_the_parameter(tmp_path: Path, arguments: dict, message: str) -> None:
    with pytest.raises(InputError) as raised:
        emato_sumo.run_scenario(PNG_300M, out=tmp_path, progress=False, **arguments)
    assert str(raised.value).startswith(message) and "--set" not in message and "--jobs" not in str(raised.value)
    if "overrides" in arguments:
        with pytest.raises(InputError, match="^" + re.escape(message)):
            emato_sumo.load_scenario(PNG_300M, arguments["overrides"])
    assert not any(tmp_path.iterdir())


def test_a_loaded_scenario_takes_no_overrides(tmp_path: Path) -> None:
    loaded = emato_sumo.load_scenario(PNG_300M)
    with pytest.raises(InputError, match="^overrides: a loaded scenario takes no overrides: pass them to load_scenario$"):
        emato_sumo.run_scenario(loaded, overrides={"stop.distance_m": 10}, out=tmp_path, progress=False)


def test_load_scenario_resolves_a_mapping_with_its_overrides() -> None:
    loaded = emato_sumo.load_scenario(PNG_300M, overrides={"png.segment_m": 100})
    assert loaded.base.name == "scenario" and [run.run_id for run in loaded.runs] == ["algorithm-CC", "algorithm-Quintic-E"]
    assert {run.scenario.png.segment_m for run in loaded.runs} == {100.0}


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.parametrize("example", sorted(p.name for p in (ROOT / "examples").glob("*.py")))
def test_the_examples_run(tmp_path: Path, example: str) -> None:
    """Each script in examples/ runs from any folder (it names shipped scenarios, or none) and
    writes its results there."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(ROOT / "examples" / example)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    written = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("summary.csv")}
    if example == "run_and_plot.py":
        assert written == {"results/acc_hwfet/single/summary.csv"}
        assert (tmp_path / "acc_hwfet.png").stat().st_size > 10_000
        assert "sumo_fuel_ml" in done.stdout and "EMATO-R" in done.stdout
        assert "single: 100 % (300/300 steps" in done.stderr  # stderr is not a terminal: one line per 10 %
    else:
        assert "results/png_300m/summary.csv" in written and len(written) == 5
        assert "sumo_fuel_ml" in done.stdout
