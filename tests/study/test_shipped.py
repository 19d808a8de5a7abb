"""The shipped scenarios: one copy in the package, named from any folder, listed."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import pandas as pd
import pytest
import yaml

import emato_sumo
from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.errors import InputError
from emato_sumo.study.shipped import SCENARIO_DIR, description, locate, shipped
from emato_sumo.world.network import NETWORK_DIR

ROOT = Path(__file__).resolve().parents[2]
NAMES = ["ablation_hwfet", "acc_combined", "acc_hwfet", "frenet_3lane", "paper_all", "paper_frenet", "paper_ours", "penetration_highway", "penetration_platoon", "png_900m"]


def test_scenarios_and_networks_live_in_the_package_once() -> None:
    """The project's scenarios/ and networks/ are links to the package's folders (one copy of each
    file), and the package data ship them."""
    assert (ROOT / "scenarios").is_symlink() and (ROOT / "scenarios").resolve() == SCENARIO_DIR
    assert (ROOT / "networks").is_symlink() and (ROOT / "networks").resolve() == NETWORK_DIR
    assert NETWORK_DIR.is_relative_to(ROOT / "emato_sumo") and len(list(NETWORK_DIR.glob("*.net.xml"))) == 12
    assert list(shipped()) == NAMES
    package_data = re.search(r"(?m)^emato_sumo = \[(.*)\]$", (ROOT / "pyproject.toml").read_text()).group(1)  # [tool.setuptools.package-data]
    assert '"study/scenarios/*.yaml"' in package_data and '"world/data/networks/*.net.xml"' in package_data
    assert {p.relative_to(ROOT / "emato_sumo").as_posix() for p in SCENARIO_DIR.glob("*.yaml")} == {
        f"study/scenarios/{name}.yaml" for name in NAMES}


def test_a_name_is_a_shipped_scenario_unless_a_file_of_that_name_exists(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert locate("png_900m") == SCENARIO_DIR / "png_900m.yaml"
    assert locate("png_900m.yaml") == Path("png_900m.yaml")  # a file name means a file in the current folder
    (tmp_path / "png_900m").write_text("kind: png\n")
    assert locate("png_900m") == Path("png_900m")
    with pytest.raises(InputError, match=r"^png_9: no such file, and no shipped scenario of that name: the shipped ones are "
                                         r"ablation_hwfet, acc_combined, .*, png_900m \(python -m emato_sumo list describes them\)$"):
        locate("png_9")
    assert description(SCENARIO_DIR / "png_900m.yaml") == ("The paper's pulse-and-glide case study: truck, flat road, 900 m at 20 m/s, "
                                                           "CC / Quintic-E / EMATO")


def test_list_shows_each_shipped_scenario_with_its_kind_runs_and_description(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "kind", "runs", "description"]
    rows = {line.split()[0]: line.split()[1:3] for line in lines[1:]}
    assert list(rows) == NAMES
    assert rows["png_900m"] == ["png", "3"] and rows["frenet_3lane"] == ["frenet", "2"] and rows["paper_frenet"] == ["frenet", "36"]
    assert rows["paper_all"][0] == "study" and rows["acc_combined"][0] == "acc"
    assert "The main job: the curved three-lane highway" in lines[4]


def test_list_counts_the_runs_of_the_car_following_studies(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    rows = {line.split()[0]: line.split()[1:3] for line in capsys.readouterr().out.splitlines()[1:]}
    assert rows["acc_hwfet"] == ["acc", "1"] and rows["acc_combined"] == ["acc", "24"] and rows["paper_all"] == ["study", "77"]


def test_an_unknown_name_exits_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "png_9"]) == EXIT_INPUT
    assert "no shipped scenario of that name" in capsys.readouterr().err and not any(tmp_path.iterdir())


@pytest.mark.sumo
def test_a_shipped_scenario_runs_by_name_from_any_folder_with_its_phases_logged(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, capsys: pytest.CaptureFixture[str]) -> None:
    """``python -m emato_sumo png_900m`` from a folder that holds no scenarios; ``-v`` logs the
    run's phases (build, insert, steps, write) with their times."""
    monkeypatch.chdir(tmp_path)
    with caplog.at_level(logging.INFO, logger="emato_sumo.phases"):
        assert main(["-v", "png_900m", "--set", "stop.distance_m=150", "--set", "sweep.algorithm=[CC]", "--jobs", "1"]) == 0
    summary = pd.read_csv(tmp_path / "results" / "png_900m" / "algorithm-CC" / "summary.csv")
    assert summary["distance_m"].iloc[0] == pytest.approx(150.0, abs=2.0)
    messages = [r.getMessage() for r in caplog.records if r.name == "emato_sumo.phases"]
    phases = [m.split(": ", 1)[1].split(" ")[0] for m in messages]
    assert phases == ["build", "build", "insert", "steps", "write", "done"], messages
    assert all(m.startswith("png_900m/algorithm-CC: ") for m in messages)
    assert "steps" in messages[3] and "(75 steps)" in messages[3]  # 150 m at 20 m/s
    seconds = [float(re.search(r" (\d+\.\d\d) s", m).group(1)) for m in messages]
    assert all(s >= 0 for s in seconds) and seconds[-1] >= sum(seconds[:-1]) - 0.05  # the total covers the phases


@pytest.mark.sumo
def test_the_api_runs_a_shipped_scenario_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    results = emato_sumo.run_scenario("png_900m", overrides={"stop.distance_m": 150, "sweep.algorithm": ["CC"]}, progress=False)
    assert results.path == Path("results") / "png_900m"
    recorded = yaml.safe_load((results.run_dir() / "scenario.yaml").read_text())
    assert Path(recorded["run"]["network"]) == NETWORK_DIR / "single_lane_flat.net.xml"
