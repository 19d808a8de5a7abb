"""Sweeps: parallel runs, resume after a kill, reruns of changed runs, failing runs isolated, Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from emato_sumo.cli.main import EXIT_FAILURE, EXIT_INTERRUPTED, main
from emato_sumo.core.io import SCRATCH_PREFIX
from emato_sumo.study import scenario
from emato_sumo.study.outputs import ERROR_FILE, SUMMARY_FILE
from emato_sumo.study.sweep import run_sweep

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
TIMING = re.compile(r"_ms_|^wall_s$")


def sweep_file(folder: Path, cycle: Path, sweep: str, stop_s: float = 20.0) -> Path:
    path = folder / "sw.yaml"
    path.write_text(f"kind: acc\nvehicle: truck\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: {stop_s}}}\n"
                    f"sweep:\n{sweep}")
    return path


def without_timing(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[[c for c in frame.columns if not TIMING.search(c)]]


def command(path: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "emato_sumo", str(path), "--out", str(out), *extra]


def test_a_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path: Path, wave_cycle: Path) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  slope: [flat, rolling]\n  algorithm: [Quintic, SUMO-IDM]\n", stop_s=60)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    killed, summary = tmp_path / "killed", tmp_path / "killed" / "sw" / SUMMARY_FILE
    sweep = subprocess.Popen(command(path, killed, "--jobs", "2"), env=env, cwd=ROOT, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not summary.is_file() and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(sweep.pid, signal.SIGKILL)  # the sweep and its workers, mid-way
    sweep.wait()
    partial = pd.read_csv(summary)
    assert 1 <= len(partial) < 4  # a correct partial table: the finished runs only
    # a run folder can be complete before the sweep's table is rewritten after it
    finished = {p.parent.name for p in (killed / "sw").glob(f"*/{SUMMARY_FILE}")}
    assert set(partial["run_id"]) <= finished and len(finished) < 4
    resumed = subprocess.run(command(path, killed, "--jobs", "2"), env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert f"skipped {len(finished)} finished run(s)" in resumed.stderr
    assert not [p for p in scratch.iterdir() if p.name.startswith(SCRATCH_PREFIX)]  # the killed workers' folders removed
    assert not list(killed.rglob("*.partial"))
    whole = run_sweep(scenario.load(path), tmp_path / "whole", jobs=1).raise_failures()
    pd.testing.assert_frame_equal(without_timing(pd.read_csv(summary)), without_timing(pd.read_csv(tmp_path / "whole" / "sw" / SUMMARY_FILE)))
    assert len(whole.summary) == 4


def test_finished_runs_are_skipped_and_changed_runs_rerun(tmp_path: Path, wave_cycle: Path) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  slope: [flat, rolling]\n  algorithm: [Quintic, SUMO-IDM]\n")
    out = tmp_path / "out"
    first = run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    assert len(first.executed) == 4 and not first.skipped
    again = run_sweep(scenario.load(path), out, jobs=1)
    assert not again.executed and len(again.skipped) == 4
    pd.testing.assert_frame_equal(again.summary, first.summary)
    changed = run_sweep(scenario.load(path, ["sweep.slope=[flat, steep]"]), out, jobs=1)
    assert sorted(changed.executed) == ["sw/slope-steep__algorithm-Quintic", "sw/slope-steep__algorithm-SUMO-IDM"]
    assert list(pd.read_csv(out / "sw" / SUMMARY_FILE)["slope"]) == ["flat", "flat", "steep", "steep"]
    value = run_sweep(scenario.load(path, ["acc.d_min_m=25"]), out, jobs=1)  # every run depends on it
    assert len(value.executed) == 4
    forced = run_sweep(scenario.load(path, ["acc.d_min_m=25"]), out, jobs=1, force=True)
    assert len(forced.executed) == 4


def test_a_failing_run_does_not_stop_the_others(tmp_path: Path, wave_cycle: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A network sumolib reads (so the scenario validates) but SUMO cannot load: no junctions.
    text = (ROOT / "networks" / "single_lane_flat.net.xml").read_text()
    broken = tmp_path / "nojunction.net.xml"
    broken.write_text(re.sub(r"\s*<junction [^>]*?(/>|>.*?</junction>)", "", text, flags=re.S))
    path = sweep_file(tmp_path, wave_cycle, f"  network: [{ROOT / 'networks' / 'single_lane_flat.net.xml'}, {broken}]\n"
                      "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=10)
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--jobs", "2"]) == EXIT_FAILURE
    err = capsys.readouterr().err
    failed = [f for f in (out / "sw").iterdir() if (f / ERROR_FILE).is_file()]
    assert len(failed) == 2 and all(not (f / SUMMARY_FILE).exists() for f in failed)
    for folder in failed:
        assert "Traceback" in (folder / ERROR_FILE).read_text()
        assert f"failed: sw/{folder.name}" in err and str(folder / ERROR_FILE) in err
    assert len(pd.read_csv(out / "sw" / SUMMARY_FILE)) == 2  # the two good runs finished


def test_ctrl_c_stops_a_parallel_sweep_at_once_leaving_nothing_half_done(tmp_path: Path, wave_cycle: Path) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  slope: [flat, rolling, steep]\n  algorithm: [Quintic, SUMO-IDM]\n", stop_s=60)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    out = tmp_path / "out"
    sweep = subprocess.Popen(command(path, out, "--jobs", "2"), env={**os.environ, "TMPDIR": str(scratch)}, cwd=ROOT,
                             start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(p.name.startswith(SCRATCH_PREFIX) for p in scratch.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.02)  # until a worker has started a run
    started = time.monotonic()
    os.kill(sweep.pid, signal.SIGINT)  # the sweep process only: it must stop its workers
    _, err = sweep.communicate(timeout=30)
    assert sweep.returncode == EXIT_INTERRUPTED and "interrupted" in err
    assert time.monotonic() - started < 10
    assert not list(scratch.iterdir())
    assert not list(out.rglob("*.partial")) if out.exists() else True
    finished = [f for f in out.rglob(SUMMARY_FILE)] if out.exists() else []
    assert all((f.parent / "scenario.yaml").is_file() for f in finished)
