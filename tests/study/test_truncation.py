"""Truncated runs: stop.time_s ending a run before its drive cycles or its distance; per cycle in car following."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from emato_sumo.cli.main import main
from emato_sumo.study import scenario
from emato_sumo.study.run import truncated


def follow(tmp_path: Path, wave_cycle: Path, extra: str = "", cycles: int = 1) -> Path:
    names = []
    for i in range(cycles):
        shutil.copy(wave_cycle, tmp_path / f"wave{i}.csv")
        names.append(f"wave{i}.csv")
    path = tmp_path / "follow.yaml"
    path.write_text(f"kind: acc\ncycle: [{', '.join(names)}]\nalgorithm: Quintic\n{extra}")
    return path


def test_a_car_following_run_is_truncated_when_stop_time_ends_it_before_its_cycles(tmp_path: Path, wave_cycle: Path) -> None:
    path = follow(tmp_path, wave_cycle)  # the wave cycle lasts 80 s
    assert truncated(scenario.load(path, ["stop.time_s=2"]).runs[0].scenario, 25.0)
    assert not truncated(scenario.load(path, ["stop.time_s=80"]).runs[0].scenario, 25.0)  # the whole cycle
    assert not truncated(scenario.load(path).runs[0].scenario, 25.0)


def test_a_run_with_a_distance_is_truncated_when_it_ends_short_of_it(tmp_path: Path) -> None:
    path = tmp_path / "cruise.yaml"
    path.write_text("kind: png\nstop: {distance_m: 150}\n")
    cruise = scenario.load(path).runs[0].scenario
    assert not truncated(cruise, 150.0) and not truncated(cruise, 150.0 - 1e-4) and truncated(cruise, 149.9)
    highway = tmp_path / "highway.yaml"
    highway.write_text("kind: frenet\nstop: {time_s: 5}\n")
    assert not truncated(scenario.load(highway).runs[0].scenario, 10.0)  # a time without a distance is the run's end


def test_validate_says_that_stop_time_applies_to_each_cycle(tmp_path: Path, wave_cycle: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = follow(tmp_path, wave_cycle, cycles=3)
    assert main(["validate", str(path), "--set", "stop.time_s=4"]) == 0
    assert "# stop.time_s = 4 s applies to each drive cycle: a run of 3 cycles simulates 3 x 4 s\n" in capsys.readouterr().out
    assert main(["validate", str(follow(tmp_path, wave_cycle)), "--set", "stop.time_s=4"]) == 0
    assert "applies to each drive cycle" not in capsys.readouterr().out
    description = scenario.Stop.model_fields["time_s"].description
    assert "in car following per drive cycle" in description
