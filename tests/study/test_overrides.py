"""Overrides (``--set``, ``overrides=``, a study's entries): where their paths resolve, what they
do to a sweep, and where a study-wide one applies."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pandas as pd
import pytest

import emato_sumo
from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.errors import InputError
from emato_sumo.study import scenario
from emato_sumo.study.shipped import SCENARIO_DIR
from emato_sumo.study.studies import load_study
from emato_sumo.world.vehicles import PRESET_DIR

ROOT = Path(__file__).resolve().parents[2]


def vehicle_file(path: Path, name: str) -> Path:
    """A copy of the truck preset called ``name`` at ``path``."""
    text = (PRESET_DIR / "truck.yaml").read_text()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(re.sub(r"(?m)^name: .*$", f"name: {name}", text))
    return path


# -- defect 2: paths given on the command line or in overrides= resolve against the current folder


def test_a_path_given_with_set_is_relative_to_the_current_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """``--set vehicle=my_truck.yaml`` names the file in the current folder, not one beside the
    shipped scenario (issue 29, defect 2); the README's sweep form too."""
    mine = vehicle_file(tmp_path / "my_truck.yaml", "my_truck")
    monkeypatch.chdir(tmp_path)
    loaded = scenario.load(SCENARIO_DIR / "png_900m.yaml", ["vehicle=my_truck.yaml"])
    assert {run.scenario.vehicle for run in loaded.runs} == {str(mine)}
    assert main(["validate", "png_900m", "--set", "vehicle=my_truck.yaml"]) == 0
    assert f"vehicle: {mine}" in capsys.readouterr().out
    swept = load_study("png_900m", ["sweep={vehicle: [sedan, my_truck.yaml], algorithm: [CC]}"])[0]
    assert [run.scenario.vehicle_model.name for run in swept.runs] == ["sedan", "my_truck"]
    assert [run.scenario.vehicle for run in swept.runs][1] == str(mine)


def test_paths_in_a_file_stay_relative_to_the_file_and_overrides_to_the_current_folder(tmp_path: Path,
                                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    files = tmp_path / "studies"
    own = vehicle_file(files / "own.yaml", "own")
    given = vehicle_file(tmp_path / "work" / "own.yaml", "given")  # the same name in the current folder
    (files / "cruise.yaml").write_text("kind: png\nvehicle: own.yaml\nstop: {distance_m: 300}\n")
    monkeypatch.chdir(tmp_path / "work")
    assert emato_sumo.load_scenario(files / "cruise.yaml").runs[0].scenario.vehicle == str(own)
    assert emato_sumo.load_scenario(files / "cruise.yaml", {"vehicle": "own.yaml"}).runs[0].scenario.vehicle == str(given)
    # a study file's own `set:` is written in the study file: relative to it
    (files / "study.yaml").write_text("studies:\n  - file: cruise.yaml\n    set: [vehicle=own.yaml]\n")
    assert load_study(files / "study.yaml")[0].runs[0].scenario.vehicle == str(own)
    assert load_study(files / "study.yaml", ["vehicle=own.yaml"])[0].runs[0].scenario.vehicle == str(given)


def test_a_missing_file_given_with_set_is_named_in_the_current_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=re.escape(f"(--set vehicle=nothing.yaml): vehicle: {tmp_path / 'nothing.yaml'}: vehicle file not found")):
        scenario.load(SCENARIO_DIR / "png_900m.yaml", ["vehicle=nothing.yaml"])


# -- defect 9: a --set of a swept key replaces the sweep (and says so), never ignored


def test_setting_a_swept_key_replaces_the_sweep_and_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    loaded = scenario.load(SCENARIO_DIR / "frenet_3lane.yaml", ["algorithm=EMATO-FM"])
    assert [(run.run_id, run.scenario.algorithm) for run in loaded.runs] == [("single", "EMATO-FM")]
    assert loaded.notes == ("--set algorithm=EMATO-FM replaces the sweep over algorithm ([QF-M, EMATO-FM])",)
    assert main(["validate", "frenet_3lane", "--set", "algorithm=EMATO-FM"]) == 0
    out, err = capsys.readouterr()
    assert "# 1 run(s):\n#   single\n" in out and "algorithm: EMATO-FM" in out
    assert err == "note: --set algorithm=EMATO-FM replaces the sweep over algorithm ([QF-M, EMATO-FM]) (frenet_3lane)\n"
    # in Python alike; a later sweep override sweeps again
    assert [r.scenario.algorithm for r in emato_sumo.load_scenario("png_900m", {"algorithm": "CC"}).runs] == ["CC"]
    again = scenario.load(SCENARIO_DIR / "png_900m.yaml", ["algorithm=CC", "sweep.algorithm=[CC, EMATO]"])
    assert [r.scenario.algorithm for r in again.runs] == ["CC", "EMATO"]


def test_setting_part_of_a_swept_key_is_an_error_naming_the_sweep(tmp_path: Path) -> None:
    path = tmp_path / "cruise.yaml"
    path.write_text("kind: png\nstop: {distance_m: 300}\nsweep:\n  weights: [png, holistic]\n  png.segment_m: [100, 150]\n")
    with pytest.raises(InputError, match=r"^--set weights.w_f=1: sweep.weights: the file sweeps weights, so each run would set "
                                         r"weights and undo this override: change the sweep instead"):
        scenario.load(path, ["weights.w_f=1"])
    with pytest.raises(InputError, match=r"^overrides png=\{'segment_m': 50\}: sweep.png.segment_m: the file sweeps png.segment_m"):
        emato_sumo.load_scenario(path, {"png": {"segment_m": 50}})
    assert [r.scenario.png.segment_m for r in scenario.load(path, ["png.segment_m=50"]).runs] == [50, 50]


# -- defect 1: a study-wide --set applies to the files whose kind accepts it


def readme_short_paper_command() -> list[str]:
    """The arguments of the README's short whole-paper command."""
    line = next(line for line in re.findall(r"`(python -m emato_sumo [^`]*)`", (ROOT / "README.md").read_text())
                if "paper_all" in line and "stop.time_s" in line)
    return shlex.split(line)[3:]


def test_the_readmes_short_paper_command_is_accepted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The README's command validates (exit 0, what ``run`` loads first); stop.distance_m is not
    applied to the car-following files, and the console says so."""
    argv = readme_short_paper_command()
    assert "paper_all" in argv[0] and "--jobs" in argv and "stop.distance_m=60" in argv
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert main(["validate", argv[0], *[a for s in sets for a in ("--set", s)]]) == 0
    err = capsys.readouterr().err
    assert ("note: --set stop.distance_m=60 is not applied to kind acc: kind acc runs over the cycle's window: it has no distance "
            "to drive; end it earlier with stop.time_s (per cycle) or window: [start_s, end_s] (ablation_hwfet, acc_combined)\n") in err
    files = {f.base.name: f for f in load_study(argv[0], sets)}
    assert {r.scenario.stop.distance_m for r in files["acc_combined"].runs} == {None}
    assert {(r.scenario.stop.time_s, r.scenario.stop.distance_m) for r in files["paper_frenet"].runs} == {(4.0, 60.0)}


@pytest.mark.sumo
def test_a_study_wide_set_runs_where_it_applies(tmp_path: Path, wave_cycle: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A study of a car-following and a pulse-and-glide file with the README's two --set: both
    run for 2 s, the cruise also limited to 60 m; algorithm=CC applies to the cruise alone."""
    shutil.copy(wave_cycle, tmp_path / "wave.csv")
    (tmp_path / "follow.yaml").write_text("kind: acc\ncycle: wave.csv\nalgorithm: Quintic\n")
    (tmp_path / "study.yaml").write_text(f"studies:\n  - follow.yaml\n  - {SCENARIO_DIR / 'png_900m.yaml'}\n")
    argv = [str(tmp_path / "study.yaml"), "--out", str(tmp_path / "out"), "--jobs", "1", "--set", "stop.time_s=2",
            "--set", "stop.distance_m=60", "--set", "algorithm=CC"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "note: --set stop.distance_m=60 is not applied to kind acc: kind acc runs over the cycle's window" in err
    assert "note: --set algorithm=CC is not applied to kind acc: kind acc has none of these algorithms" in err
    assert "note: --set algorithm=CC replaces the sweep over algorithm ([CC, Quintic-E, EMATO]) (png_900m)" in err
    follow = pd.read_csv(tmp_path / "out" / "follow" / "single" / "summary.csv").iloc[0]
    cruise = pd.read_csv(tmp_path / "out" / "png_900m" / "single" / "summary.csv").iloc[0]
    assert follow["algorithm"] == "Quintic" and follow["duration_s"] == pytest.approx(2.0)
    assert cruise["algorithm"] == "CC" and cruise["duration_s"] == pytest.approx(2.0)  # 2 s come before 60 m at 20 m/s
    assert cruise["distance_m"] == pytest.approx(40.0, abs=1e-6)
    assert bool(follow["truncated"]) and bool(cruise["truncated"])  # both cut by the 2 s (of 80 s, and of 60 m)
    assert cruise["end_speed_mps"] == pytest.approx(20.0, abs=1e-6)
    assert "note: truncated runs (" in out


def test_a_study_wide_set_that_no_file_accepts_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "study.yaml").write_text("studies: [a.yaml, b.yaml]\n")
    for name in ("a", "b"):
        (tmp_path / f"{name}.yaml").write_text("kind: frenet\nstop: {distance_m: 300}\n")
    assert main(["validate", str(tmp_path / "study.yaml"), "--set", "acc.d_min_m=20"]) == EXIT_INPUT
    assert capsys.readouterr().err == "error: --set acc.d_min_m=20: no file of the study accepts it (kind frenet: acc applies to kind acc only)\n"
