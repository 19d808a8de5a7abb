"""Worker processes: a dying worker costs only its own task; no worker outlives its parent.

Real processes and real signals: the tasks are module-level functions of the standard library
(``time.sleep``, ``os.getpid``, ``signal.raise_signal``), so the tests need no SUMO.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from emato_sumo.study.pool import run_in_processes

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads the process tree from /proc")]


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, their children, ...), from /proc."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] not in ("Z", "X"):
            parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def test_a_worker_that_dies_fails_only_its_own_task_and_the_others_run_in_a_fresh_worker() -> None:
    tasks = [(0, time.sleep, (0.5,)), (1, signal.raise_signal, (signal.SIGKILL,)), (2, time.sleep, (0.2,)), (3, os.getpid, ()),
             (4, os.getpid, ())]
    ends = dict(run_in_processes(tasks, jobs=2))
    assert sorted(ends) == [0, 1, 2, 3, 4]
    assert ends[1].lost == "the worker process running it died (killed by SIGKILL; out of memory?)"
    assert all(ends[k].lost is None and not ends[k].interrupted for k in (0, 2, 3, 4))
    assert {ends[3].value, ends[4].value}.isdisjoint({os.getpid()})  # ran in workers


def test_a_worker_killed_while_idle_costs_no_task() -> None:
    """SIGKILL of a worker between two tasks: the task it is given next goes to a fresh worker."""
    tasks = [(0, os.getpid, ()), (1, time.sleep, (1.0,))] + [(k, os.getpid, ()) for k in range(2, 6)]
    ends, killed = {}, None
    for key, end in run_in_processes(tasks, jobs=2):
        ends[key] = end
        if key == 0:
            killed = end.value
            os.kill(killed, signal.SIGKILL)
    assert sorted(ends) == list(range(6)) and all(end.lost is None for end in ends.values())
    assert killed not in {ends[k].value for k in range(2, 6)}


PARENT = textwrap.dedent("""
    import time
    from emato_sumo.study.pool import run_in_processes
    for _ in run_in_processes([(k, time.sleep, (60,)) for k in range(4)], jobs=2):
        pass
""")


@pytest.mark.parametrize("delay_s", [0.0, 0.2, 3.0])
def test_kill_9_of_the_parent_ends_every_worker_and_the_resource_tracker(delay_s: float, marked) -> None:
    """At any moment (spawning the workers, starting them, inside a task): after the parent's
    SIGKILL every process it started (found by a mark in their environment) is gone within a
    few seconds."""
    mark = f"EMATO_TEST_MARK_{os.getpid()}_{delay_s}"
    parent = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT), mark: "1"})
    deadline = time.monotonic() + 30
    while not descendants(parent.pid) and time.monotonic() < deadline:
        time.sleep(0.002)
    time.sleep(delay_s)
    started = descendants(parent.pid)
    assert started, "the pool started no process"
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 5.0
    while marked(mark) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marked(mark) == set(), f"still running 5 s after the parent's death (it had started {len(started)})"
