"""Sweeps: parallel runs, resume after a kill, reruns of changed runs, failing runs isolated, Ctrl-C,
and faults: dying parents and workers, a second sweep into one folder, a full disk, failed reruns."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from emato_sumo.cli.main import EXIT_FAILURE, EXIT_INPUT, EXIT_INTERRUPTED, main
from emato_sumo.core.io import LOCK_FILE, SCRATCH_PREFIX
from emato_sumo.study import scenario
from emato_sumo.study.outputs import ERROR_FILE, SUMMARY_FILE
from emato_sumo.study.sweep import SweepListener, run_sweep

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
    forced = run_sweep(scenario.load(path, ["acc.d_min_m=25"]), out, jobs=1, force=True)  # every run depends on it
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
    assert sweep.returncode == EXIT_INTERRUPTED
    assert err.strip().splitlines()[-1] == ("interrupted: stopped 2 unfinished run(s), which wrote nothing, 4 not started; the 0 "
                                            "finished run(s) are in place: run the same command again to resume"), err
    assert time.monotonic() - started < 10
    assert not list(scratch.iterdir())
    assert not list(out.rglob("*.partial")) if out.exists() else True
    finished = [f for f in out.rglob(SUMMARY_FILE)] if out.exists() else []
    assert all((f.parent / "scenario.yaml").is_file() for f in finished)


# -- faults: dying parents and workers, a second sweep, a full disk, failed reruns (issue 26) ---


def run_scratch(scratch: Path) -> list[Path]:
    """The scratch folders of runs under way (``emato_sumo_<worker pid>_run_*``)."""
    return [p for p in scratch.iterdir() if p.name.startswith(SCRATCH_PREFIX) and "_run_" in p.name]


def wait_for(condition, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def folder_bytes(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` but a lock file (a killed sweep cannot remove its own; the next one reuses it)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file() and p.name != LOCK_FILE}


def test_kill_9_of_a_sweeps_parent_ends_its_workers_within_seconds(tmp_path: Path, wave_cycle: Path, marked) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  slope: [flat, rolling]\n  algorithm: [Quintic, SUMO-IDM]\n", stop_s=60)
    scratch, mark = tmp_path / "tmp", f"EMATO_TEST_MARK_{os.getpid()}_sweep"
    scratch.mkdir()
    sweep = subprocess.Popen(command(path, tmp_path / "out", "--jobs", "2"), env={**os.environ, "TMPDIR": str(scratch), mark: "1"},
                             cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: run_scratch(scratch))  # a worker is inside a run
        assert len(marked(mark)) >= 3  # the sweep, its workers and the resource tracker
        sweep.kill()  # the parent only
        sweep.wait()
        deadline = time.monotonic() + 5
        while marked(mark) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marked(mark) == set()
    finally:
        for pid in marked(mark):
            os.kill(pid, signal.SIGKILL)


def test_a_worker_killed_inside_a_run_fails_only_that_run(tmp_path: Path, wave_cycle: Path) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  slope: [flat, rolling, steep]\n  algorithm: [Quintic, SUMO-IDM]\n", stop_s=20)
    scratch, out = tmp_path / "tmp", tmp_path / "out"
    scratch.mkdir()
    sweep = subprocess.Popen(command(path, out, "--jobs", "2"), env={**os.environ, "TMPDIR": str(scratch)}, cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: run_scratch(scratch))
    worker = int(run_scratch(scratch)[0].name.split("_")[2])
    os.kill(worker, signal.SIGKILL)  # as the OOM killer would
    _, err = sweep.communicate(timeout=300)
    assert sweep.returncode == EXIT_FAILURE, err
    failed = [f for f in (out / "sw").iterdir() if (f / ERROR_FILE).is_file()]
    assert len(failed) == 1
    assert "the worker process running it died (killed by SIGKILL; out of memory?)" in (failed[0] / ERROR_FILE).read_text()
    assert err.count("failed: sw/") == 1 and f"failed: sw/{failed[0].name}: the worker process running it died" in err
    complete = {p.parent.name for p in (out / "sw").glob(f"*/{SUMMARY_FILE}")}
    assert len(complete) == 5 and failed[0].name not in complete
    assert set(pd.read_csv(out / "sw" / SUMMARY_FILE)["run_id"]) == complete


def test_a_second_sweep_into_the_same_folder_waits_then_skips_what_the_first_finished(tmp_path: Path) -> None:
    # A 900 s cycle (the 25 km road allows no longer), so that the first sweep still holds the folder when the second starts.
    cycle = tmp_path / "long.csv"
    seconds = np.arange(0, 901)
    pd.DataFrame({"time_s": seconds, "speed_mps": 14.0 + 4.0 * np.sin(seconds / 60.0)}).to_csv(cycle, index=False)
    path = sweep_file(tmp_path, cycle, "  slope: [flat, rolling, steep]\n  algorithm: [Quintic, SUMO-IDM]\n", stop_s=900)
    scratch, out = tmp_path / "tmp", tmp_path / "out"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    first = subprocess.Popen(command(path, out, "--jobs", "2"), env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: run_scratch(scratch))  # the first sweep is running
    second = subprocess.Popen(command(path, out, "--jobs", "2"), env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, first_err = first.communicate(timeout=300)
    _, second_err = second.communicate(timeout=300)
    assert first.returncode == 0 and "Traceback" not in first_err, first_err
    assert second.returncode == 0, second_err
    assert f"another sweep (process {first.pid}) is writing into {(out / 'sw').resolve()}: waiting for it to finish" in second_err
    assert "skipped 6 finished run(s)" in second_err and "running" not in second_err  # no run executed twice
    assert first_err.count("] sw/") == 6
    assert len(pd.read_csv(out / "sw" / SUMMARY_FILE)) == 6
    assert not list(out.rglob("*.partial")) and not list(out.rglob(".emato_sumo*"))


@pytest.fixture
def full_disk(tmp_path: Path):
    """A 3 MB tmpfs mounted at ``tmp_path/disk`` (root only), then filled up but for ``free`` bytes."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(disk)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small file system here (needs root)")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=True)


def fill(disk: Path, free: int) -> Path:
    """Fill ``disk`` with a file until ``free`` bytes are left; returns the file."""
    filler = disk / "filler"
    filler.write_bytes(b"\0" * (shutil.disk_usage(disk).free - free))
    return filler


def test_a_full_disk_gives_one_line_exit_1_and_nothing_half_written(tmp_path: Path, wave_cycle: Path, full_disk: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    out = full_disk / "out"
    filler = fill(full_disk, free=8192)
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == EXIT_FAILURE
    err = capsys.readouterr().err
    assert "Traceback" not in err
    message = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(message) == 1 and re.search(rf"error: no space left under {re.escape(str(out))}/sw/\S+: about \d+\.\d\d MB needed, "
                                           r"0\.0\d MB free; the runs already finished are in place", message[0]), err
    assert not [p for p in out.rglob("*") if p.is_file()]  # nothing half-written, no lock left
    filler.unlink()
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 0
    assert len(pd.read_csv(out / "sw" / SUMMARY_FILE)) == 2


def test_a_dangling_symlink_as_out_is_an_input_error_before_anything_runs(tmp_path: Path, wave_cycle: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    link = tmp_path / "results"
    link.symlink_to(tmp_path / "gone")
    started = time.monotonic()
    assert main([str(path), "--out", str(link)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert f"error: --out {link}: {link} is a symbolic link to {tmp_path / 'gone'}, which does not exist" in err
    assert time.monotonic() - started < 5 and link.is_symlink() and not (tmp_path / "gone").exists()


INSTALL = """
import sys
from pathlib import Path
from emato_sumo.study import scenario
from emato_sumo.study.sweep import RunOutcome, _install, plan
item = plan([scenario.load(sys.argv[1])], sys.argv[2])[0]
files = {p.name: p.read_bytes() for p in item.run_dir.iterdir()}
files.update({f"fcd_{k}.xml": bytes([k]) * 10**7 for k in range(40)})  # 400 MB: the install takes a while
print("ready", flush=True)
sys.stdin.readline()
_install(item, RunOutcome(files=files))
"""


def test_a_rerun_killed_while_its_results_are_written_keeps_the_earlier_results(tmp_path: Path, wave_cycle: Path) -> None:
    """SIGKILL at the moment a rerun's results begin to be written: the earlier folder stays
    whole (the new one is built aside and swapped in as one step)."""
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    out = tmp_path / "out"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    before = folder_bytes(out)

    def names() -> tuple[list[str], list[str]]:
        return sorted(os.listdir(out / "sw")), sorted(os.listdir(out / "sw" / "algorithm-Quintic"))

    listed = names()
    writer = subprocess.Popen([sys.executable, "-c", INSTALL, str(path), str(out)], cwd=ROOT, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    assert writer.stdout.readline() == "ready\n"
    writer.stdin.write("\n")
    writer.stdin.flush()
    wait_for(lambda: names() != listed, timeout_s=60)  # the first trace of the write
    writer.kill()
    writer.wait()
    left = [p for p in (out / "sw").iterdir() if p.name.startswith(f".{SCRATCH_PREFIX}{writer.pid}_install_")]
    assert len(left) == 1  # the new folder being built aside
    assert {k: v for k, v in folder_bytes(out).items() if not k.startswith(f"sw/{left[0].name}/")} == before
    again = run_sweep(scenario.load(path), out, jobs=1)
    assert len(again.skipped) == 2 and not left[0].exists()  # the dead writer's folder removed
    assert folder_bytes(out) == before  # both runs' folders and the table, byte for byte


def test_a_failing_force_rerun_keeps_the_earlier_results_and_says_so(tmp_path: Path, wave_cycle: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    network = tmp_path / "road.net.xml"
    good = (ROOT / "networks" / "single_lane_flat.net.xml").read_text()
    network.write_text(good)
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    path.write_text(path.read_text() + f"network: {network}\n")
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 0
    before = folder_bytes(out)
    network.write_text(re.sub(r"\s*<junction [^>]*?(/>|>.*?</junction>)", "", good, flags=re.S))  # SUMO cannot load it
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == EXIT_INPUT  # a file it names changed: not replaced silently
    assert "Nothing was run: --force" in capsys.readouterr().err and folder_bytes(out) == before
    assert main([str(path), "--out", str(out), "--jobs", "1", "--force"]) == EXIT_FAILURE
    err = capsys.readouterr().err
    after = folder_bytes(out)
    errors = {name: content for name, content in after.items() if name.endswith("/rerun_error.txt")}
    assert len(errors) == 2 and all(b"Traceback" in content for content in errors.values())
    assert {name: content for name, content in after.items() if name not in errors} == before
    for run_id in ("algorithm-Quintic", "algorithm-SUMO-IDM"):
        assert re.search(rf"failed: sw/{run_id}: .* \(the earlier results stay in place\) \(traceback in \S+/{run_id}/rerun_error.txt\)", err)


def test_the_sweep_table_lists_exactly_the_complete_run_folders(tmp_path: Path, wave_cycle: Path) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    out = tmp_path / "out"
    run_sweep(scenario.load(path), out, jobs=1).raise_failures()
    table = out / "sw" / SUMMARY_FILE
    whole = table.read_bytes()
    pd.read_csv(table).iloc[:1].to_csv(table, index=False)  # as a kill between a run's last write and the table's left it
    again = run_sweep(scenario.load(path), out, jobs=1)
    assert len(again.skipped) == 2 and table.read_bytes() == whole
    (out / "sw" / "algorithm-SUMO-IDM" / SUMMARY_FILE).unlink()  # an incomplete folder: its row goes at the start
    with pytest.raises(KeyboardInterrupt):
        run_sweep(scenario.load(path), out, jobs=1, listener=InterruptAtStart())
    assert list(pd.read_csv(table)["run_id"]) == ["algorithm-Quintic"]


class InterruptAtStart(SweepListener):
    def planned(self, pending, skipped, workers) -> None:
        raise KeyboardInterrupt


def test_a_changed_value_that_is_not_swept_never_replaces_results_silently(tmp_path: Path, wave_cycle: Path,
                                                                             capsys: pytest.CaptureFixture[str]) -> None:
    path = sweep_file(tmp_path, wave_cycle, "  algorithm: [Quintic, SUMO-IDM]\n", stop_s=5)
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 0
    before = folder_bytes(out)
    recorded = yaml.safe_load((out / "sw" / "algorithm-Quintic" / "scenario.yaml").read_text())["run"]["scenario_hash"]
    changed = scenario.load(path, ["acc.d_min_m=25"]).runs[0]
    assert main([str(path), "--out", str(out), "--set", "acc.d_min_m=25"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert (f"2 run folder(s) under {out} hold the results of a different resolved scenario" in err
            and f"sw/algorithm-Quintic (recorded {recorded[:12]}, this run {changed.scenario_hash[:12]})" in err
            and "--force (force=True) replaces them, or choose another --out to keep both" in err), err
    assert folder_bytes(out) == before
    assert main([str(path), "--out", str(out), "--set", "acc.d_min_m=25", "--force", "--jobs", "1"]) == 0
    assert yaml.safe_load((out / "sw" / "algorithm-Quintic" / "scenario.yaml").read_text())["run"]["scenario_hash"] == changed.scenario_hash
