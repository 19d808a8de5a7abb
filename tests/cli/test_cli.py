"""The command line: help, validate, bad input, networks build --check, exit statuses, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from emato_sumo.cli.main import EXIT_FAILURE, EXIT_INPUT, exit_status, main

ROOT = Path(__file__).resolve().parents[2]


def test_python_dash_m_help_lists_the_commands() -> None:
    result = subprocess.run([sys.executable, "-m", "emato_sumo", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0
    for command in ("run", "validate", "networks"):
        assert command in result.stdout
    for sub in (["validate", "--help"], ["networks", "build", "--help"], ["run", "--help"]):
        assert main_exit(sub) == 0


def main_exit(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return int(exc.code or 0)


def test_validate_prints_the_fully_resolved_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(ROOT / "scenarios" / "acc_hwfet.yaml"), "--set", "horizon_s=4"]) == 0
    out = capsys.readouterr().out
    resolved = yaml.safe_load(out)
    assert resolved["horizon_s"] == 4.0 and resolved["acc"]["d_min_m"] == 30.0
    assert resolved["weights"] == {"preset": "acc_2024", "w_v": 0.0, "w_a": 14.51, "w_b": 14.51, "w_j": 1.16, "w_f": 38.91}
    assert "# 1 run(s):" in out


def test_invalid_scenario_exits_2_naming_file_and_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: acc\nalgorithm: EMATO-Z\n")
    assert main(["validate", str(bad)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert str(bad) in err and "algorithm" in err and "EMATO-R" in err
    assert main([str(bad)]) == EXIT_INPUT  # the bare run form validates first
    assert main(["validate", str(bad), "--set", "algorithm"]) == EXIT_INPUT
    assert "--set" in capsys.readouterr().err


def test_a_frenet_scenario_with_its_own_network_is_refused_before_anything_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "custom.yaml"
    bad.write_text("kind: frenet\nnetwork: my.net.xml\n")
    assert main([str(bad), "--out", str(tmp_path / "out")]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert str(bad) in err and "network" in err and "three-lane" in err
    assert not (tmp_path / "out").exists()


def test_a_highway_run_past_the_road_end_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(ROOT / "scenarios" / "frenet_3lane.yaml"), "--set", "stop.distance_m=3600", "--out", str(tmp_path)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "stop.distance_m" in err and "m highway" in err
    assert not any(tmp_path.iterdir())


@pytest.mark.sumo
@pytest.mark.slow
def test_networks_build_check_matches_the_committed_networks(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["networks", "build", "--check"]) == 0
    assert "12 of 12 networks" in capsys.readouterr().out


@pytest.mark.sumo
@pytest.mark.slow
def test_networks_build_check_reports_a_stale_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["networks", "build", "--out", str(tmp_path)]) == 0
    (tmp_path / "three_lane_flat.net.xml").write_text("stale")
    assert main(["networks", "build", "--check", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "three_lane_flat.net.xml" in out and "11 of 12 networks" in out
    assert os.path.getsize(tmp_path / "single_lane_flat.net.xml") > 100_000


def test_validate_lists_the_kinds_algorithms_from_the_registry(capsys: pytest.CaptureFixture[str]) -> None:
    from emato_sumo.kinds import KINDS

    assert main(["validate", str(ROOT / "scenarios" / "png_900m.yaml")]) == 0
    out = capsys.readouterr().out
    assert "# kind png: " in out and "# 3 run(s):" in out
    for name, algorithm in KINDS["png"].algorithms.items():
        assert f"#   {name}" in out and algorithm.summary in out


@pytest.mark.sumo
@pytest.mark.slow
def test_ctrl_c_inside_a_solve_exits_130_and_leaves_nothing_behind(tmp_path: Path) -> None:
    """A real SIGINT to `python -m emato_sumo` during an EMATO run: exit 130 with one line,
    no file under --out, no SUMO temporary folder. The run solves with IPOPT every step, so
    nearly all of its time (and the interrupt) falls inside a CasADi solve."""
    (tmp_path / "wave.csv").write_text("time_s,speed_mps\n0,12\n40,16\n80,9\n120,14\n")
    scenario = tmp_path / "short.yaml"
    scenario.write_text("kind: acc\ncycle: wave.csv\nalgorithm: EMATO-R\nsolver: {method: ipopt}\n")
    out, scratch = tmp_path / "out", tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch), "EMATO_COMPILE": "0"}
    process = subprocess.Popen([sys.executable, "-m", "emato_sumo", "-v", str(scenario), "--out", str(out)], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in process.stderr:  # the planners are built before SUMO starts; the solves begin right after
        seen.append(line)
        if "starting" in line:
            break
    time.sleep(1.5)
    assert process.poll() is None, "".join(seen)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, "".join(seen) + err
    assert err.strip().splitlines()[-1].startswith("interrupted:") and "Traceback" not in err
    assert not [p for p in out.rglob("*") if p.is_file()], "a file was written under --out"
    assert not list(scratch.glob("emato_*")), "a temporary folder was left behind"


def test_input_errors_of_runs_exit_2_only_when_no_run_wrote_results() -> None:
    import pandas as pd

    from emato_sumo.study.sweep import RunFailure, SweepResult

    bad = RunFailure("sw", "slope-custom", "profile.csv: cannot be read", None)
    crash = RunFailure("sw", "slope-flat", "RuntimeError: boom", Path("sw/slope-flat/error.txt"))
    assert exit_status(SweepResult(pd.DataFrame(), (), (), ("sw/slope-flat",))) == 0
    assert exit_status(SweepResult(pd.DataFrame(), (bad,), (), ())) == EXIT_INPUT
    assert exit_status(SweepResult(pd.DataFrame(), (bad,), ("sw/slope-rolling",), ())) == EXIT_INPUT  # skipped: nothing written now
    assert exit_status(SweepResult(pd.DataFrame(), (bad,), (), ("sw/slope-rolling",))) == EXIT_FAILURE  # another run wrote its folder
    assert exit_status(SweepResult(pd.DataFrame(), (bad, crash), (), ())) == EXIT_FAILURE


@pytest.mark.sumo
@pytest.mark.slow
def test_ctrl_c_during_report_says_the_report_stopped_not_a_sweep(tmp_path: Path, wave_cycle: Path) -> None:
    """A real SIGINT while ``report`` writes its tables and figures: exit 130, a line about the
    report and nothing about runs."""
    from emato_sumo.study import scenario
    from emato_sumo.study.sweep import run_sweep

    path = tmp_path / "sw.yaml"
    path.write_text(f"kind: acc\ncycle: {wave_cycle}\nwindow: full\nstop: {{time_s: 5}}\nsweep:\n  algorithm: [Quintic, SUMO-IDM]\n")
    run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures()
    process = subprocess.Popen([sys.executable, "-m", "emato_sumo", "report", str(tmp_path / "results")], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "results" / "report").is_dir() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)  # until the report has begun to write
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted: stopped report" and "runs" not in err
