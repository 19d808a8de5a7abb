"""Atomic writes, leftovers of interrupted writes and the cache folder."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest

from emato_sumo.core import io


def test_an_atomic_write_leaves_only_the_file(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "summary.csv"
    io.write_csv_atomic(pd.DataFrame({"a": [1, 2]}), target)
    io.write_text_atomic("x: 1\n", tmp_path / "deep" / "scenario.yaml")
    io.write_bytes_atomic(b"\x00\x01", tmp_path / "deep" / "fcd.xml")
    assert sorted(p.name for p in target.parent.iterdir()) == ["fcd.xml", "scenario.yaml", "summary.csv"]
    assert pd.read_csv(target)["a"].tolist() == [1, 2] and (tmp_path / "deep" / "fcd.xml").read_bytes() == b"\x00\x01"


def test_a_failed_write_leaves_neither_the_file_nor_its_temporary(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), io.atomic_path(target) as partial:
        partial.write_text("half")
        raise RuntimeError("killed")
    assert not target.exists() and not list(tmp_path.iterdir())


def test_an_existing_file_is_replaced_whole(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    io.write_text_atomic("new", target)
    assert target.read_text() == "new"


def test_leftover_partials_are_removed(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    leftover = tmp_path / "run" / f".summary.csv.{dead_pid()}.partial"
    leftover.write_text("half")
    (tmp_path / "run" / "summary.csv").write_text("whole")
    assert io.remove_partials(tmp_path) == [leftover]
    assert [p.name for p in (tmp_path / "run").iterdir()] == ["summary.csv"]


def test_the_cache_folder_follows_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(io.CACHE_ENV, str(tmp_path))
    assert io.cache_dir("nlp") == tmp_path / "nlp"
    monkeypatch.delenv(io.CACHE_ENV)
    assert io.cache_dir("nlp") == Path.home() / ".cache" / "emato_sumo" / "nlp"


def test_a_killed_process_that_is_not_reaped_yet_counts_as_gone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import subprocess
    import sys
    import time

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 10
    while io._process_exists(child.pid) and time.monotonic() < deadline:  # exited, not yet waited for: a zombie
        time.sleep(0.01)
    assert not io._process_exists(child.pid)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    stale, live = tmp_path / f"{io.SCRATCH_PREFIX}{child.pid}_run_x", tmp_path / f"{io.SCRATCH_PREFIX}{os.getpid()}_run_y"
    stale.mkdir(), live.mkdir()
    assert io.remove_stale_scratch() == [stale] and live.is_dir()
    child.wait()


@pytest.mark.sumo
def test_sumo_tools_work_in_scratch_folders_a_sweep_can_remove(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """netconvert and emissionsMap run inside ``emato_sumo_<pid>_<purpose>_*`` folders (found
    and removed by :func:`io.remove_stale_scratch` once their process is gone), removed after."""
    import subprocess
    import tempfile

    from emato_sumo.energy import sumo_map
    from emato_sumo.world import network, road

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv(io.CACHE_ENV, str(tmp_path / "cache"))
    during = []
    real_run = subprocess.run

    def run_and_look(*args, **kwargs):  # the real tool runs; we only note the temporary folders it runs beside
        during.append(sorted(p.name for p in (tmp_path / "tmp").iterdir()))
        return real_run(*args, **kwargs)

    monkeypatch.setattr(subprocess, "run", run_and_look)
    network.build_network(network.road_geometry("single_lane", road.named("flat", 300.0)), tmp_path / "road.net.xml")
    grid = sumo_map.Grid((0.0, 1.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    assert len(sumo_map.emissions_map("HBEFA4/PC_petrol_Euro-4", 745.0, grid).rate_mlps) == 2
    assert sumo_map._sumo_accepts.__wrapped__("HBEFA4/PC_petrol_Euro-4") == ""
    assert "HBEFA4/PC_petrol_Euro-4" in sumo_map.emission_classes.__wrapped__()
    assert len(during) >= 4
    for names in during:
        assert len(names) == 1 and io._SCRATCH_NAME.match(names[0]).group(1) == str(os.getpid()), names
    assert {names[0].split("_")[3] for names in during} == {"netconvert", "emissions-map", "classes"}
    assert not list((tmp_path / "tmp").iterdir())


def test_a_files_sha256_is_that_of_its_bytes_across_read_blocks(tmp_path: Path) -> None:
    import hashlib

    content = bytes(range(256)) * (5 * 4096 + 17)  # 5.3 MB: several blocks of a megabyte and a part
    path = tmp_path / "data.bin"
    path.write_bytes(content)
    assert io.file_sha256(path) == hashlib.sha256(content).hexdigest()
    assert io.file_sha256(str(path)) == io.file_sha256(path)


def dead_pid() -> int:
    """The process id of a process that has exited and was reaped."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_partials_of_a_live_process_are_its_writes_in_progress_and_stay(tmp_path: Path) -> None:
    live, stale = tmp_path / f".summary.csv.{os.getpid()}.partial", tmp_path / f".summary.csv.{dead_pid()}.partial"
    live.write_text("being written")
    stale.write_text("half")
    assert io.remove_partials(tmp_path) == [stale] and live.read_text() == "being written"


def test_a_dangling_symbolic_link_cannot_be_written_into(tmp_path: Path) -> None:
    (tmp_path / "link").symlink_to(tmp_path / "gone")
    reason = f"{tmp_path / 'link'} is a symbolic link to {tmp_path / 'gone'}, which does not exist"
    assert io.unwritable_reason(tmp_path / "link") == reason
    assert io.unwritable_reason(tmp_path / "link" / "scenario") == reason
    with pytest.raises(io.InputError, match="which does not exist"):
        io.require_writable(tmp_path / "link" / "scenario", source="--out")


def test_a_folder_is_replaced_whole_and_the_old_one_is_handed_back(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "summary.csv").write_text("old")
    (tmp_path / "run" / "timeseries.csv").write_text("old")
    new = tmp_path / ".new"
    new.mkdir()
    (new / "summary.csv").write_text("new")
    io.replace_folder(new, tmp_path / "run")
    assert [(p.name, p.read_text()) for p in (tmp_path / "run").iterdir()] == [("summary.csv", "new")]
    assert sorted(p.name for p in new.iterdir()) == ["summary.csv", "timeseries.csv"]  # the old folder, to remove
    fresh = tmp_path / ".fresh"
    fresh.mkdir()
    io.replace_folder(fresh, tmp_path / "another")
    assert (tmp_path / "another").is_dir() and not fresh.exists()


def test_a_folder_lock_makes_a_second_process_wait_and_names_the_holder(tmp_path: Path) -> None:
    import subprocess
    import sys
    import time

    folder = tmp_path / "out" / "sw"
    script = ("import time\nfrom emato_sumo.core.io import folder_lock\n"
              f"with folder_lock({str(folder)!r}):\n    print('held', flush=True)\n    time.sleep(2)\n")
    holder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert holder.stdout.readline() == "held\n"
    told, started = [], time.monotonic()
    with io.folder_lock(folder, told.append, poll_s=0.05):
        assert time.monotonic() - started > 1.0  # until the holder let go
        assert (folder / io.LOCK_FILE).read_text() == str(os.getpid())
    assert told == [holder.pid]
    with io.folder_lock(tmp_path / "new" / "folder"):
        assert (tmp_path / "new" / "folder" / io.LOCK_FILE).is_file()
    assert not (tmp_path / "new").exists()  # the lock file and the folders the lock created are gone
    assert not (folder / io.LOCK_FILE).exists()
    holder.wait()


def test_a_scratch_folder_beside_results_gets_the_mode_of_a_folder_made_there(tmp_path: Path) -> None:
    (tmp_path / "plain").mkdir()
    with io.scratch_dir("install", tmp_path) as scratch:
        assert Path(scratch).name.startswith(f".{io.SCRATCH_PREFIX}{os.getpid()}_install_")
        assert Path(scratch).stat().st_mode == (tmp_path / "plain").stat().st_mode  # not a private 0700 folder
        Path(scratch).rename(tmp_path / "run")  # swapped in: nothing left to remove
    assert not Path(scratch).exists() and (tmp_path / "run").is_dir()
