"""Progress while running: the bar or the log lines, their totals (each kind's expected steps), the announcements."""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.core import announcements
from emato_sumo.study import progress, scenario
from emato_sumo.study.run import expected_steps
from emato_sumo.study.sweep import run_sweep


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_log_lines_every_tenth_counting_from_the_first_step() -> None:
    stream = io.StringIO()
    bar = progress.StepProgress("[1/2] single", 50, stream)
    assert stream.getvalue() == ""
    for k in range(50):
        bar(k)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0] == "[1/2] single:  10 % (5/50 steps, 0 s, about 0 s left)"
    assert lines[9] == "[1/2] single: 100 % (50/50 steps, 0 s, about 0 s left)"


def test_log_lines_without_a_total_every_thousand_steps() -> None:
    stream = io.StringIO()
    bar = progress.StepProgress("run", None, stream)
    for k in range(2500):
        bar(k)
    bar.close()
    assert stream.getvalue().splitlines() == ["run: 1000 steps, 0 s", "run: 2000 steps, 0 s"]


def test_a_terminal_gets_a_bar_with_its_total() -> None:
    stream = Terminal()
    bar = progress.StepProgress("[1/1] single", 40, stream)
    for k in range(40):
        bar(k)
    bar.close()
    assert "[1/1] single:   0%|" in stream.getvalue() and "0/40 [00:00<?" in stream.getvalue()  # total and ETA (tqdm redraws at most every 0.1 s)


def test_durations() -> None:
    assert [progress._duration(s) for s in (4.4, 65, 3725)] == ["4 s", "1:05", "1:02:05"]


def test_compilation_messages_reach_the_console_without_verbose(capsys: pytest.CaptureFixture[str]) -> None:
    logger = logging.getLogger(announcements.ANNOUNCED_LOGGERS[0])
    level, propagate = logger.level, logger.propagate
    with announcements.announcements():
        logger.info("compiling the EMATO-R problem (about a minute on first use)")
        logging.getLogger("emato_sumo.study.run").info("not announced")
    logger.info("after the run")
    err = capsys.readouterr().err
    assert err == "compiling the EMATO-R problem (about a minute on first use)\n"
    assert (logger.level, logger.propagate) == (level, propagate)


@pytest.fixture(scope="module")
def cycle_csv(tmp_path_factory) -> Path:
    """A 30 s cycle at 1 Hz between 10 and 14 m/s."""
    t = np.arange(0, 31)
    path = tmp_path_factory.mktemp("cycle") / "wave.csv"
    pd.DataFrame({"time_s": t, "speed_mps": 12 + 2 * np.sin(t / 5)}).to_csv(path, index=False)
    return path


@pytest.mark.sumo
@pytest.mark.parametrize("text, steps", [
    ("kind: acc\ncycle: {cycle}\nwindow: full\nalgorithm: Quintic\nacc: {{initial_gap_m: 40}}\n", 299),
    ("kind: acc\ncycle: {cycle}\nwindow: [2, 20]\nalgorithm: Quintic\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 5}}\n", 50),
    ("kind: acc\ncycle: {cycle}\nwindow: [2, 10]\nalgorithm: Quintic\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 50}}\n", 80),
    ("kind: png\nalgorithm: CC\nstop: {{distance_m: 900, time_s: 3}}\n", 30),
    ("kind: frenet\nalgorithm: QF-V\nstop: {{distance_m: 2200, time_s: 0.5}}\n", 5),
])
def test_expected_steps_are_the_steps_the_run_takes(tmp_path: Path, cycle_csv: Path, text: str, steps: int) -> None:
    path = tmp_path / "short.yaml"
    path.write_text(text.format(cycle=cycle_csv))
    loaded = scenario.load(path)
    assert expected_steps(loaded.runs[0]) == steps
    run_sweep(loaded, tmp_path, jobs=1).raise_failures()
    timeseries = pd.read_csv(tmp_path / "short" / "single" / "timeseries.csv")
    assert (timeseries["vehicle_id"] == "ego").sum() == steps + 1  # and the state after the last step


def test_expected_steps_of_a_distance_to_drive_are_nominal() -> None:
    png = scenario.load_mapping({"kind": "png", "stop": {"distance_m": 900}}).runs[0]
    assert expected_steps(png) == 450  # 900 m at 20 m/s
    highway = scenario.load_mapping({"kind": "frenet", "stop": {"distance_m": 1400}}).runs[0]
    assert expected_steps(highway) == 720  # ceil(1400 m / 19.444 m/s / 0.1 s)
