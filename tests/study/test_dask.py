"""The Dask executor: a four-run sweep through a LocalCluster of two worker processes on loopback."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from emato_sumo.study import scenario
from emato_sumo.study.outputs import SUMMARY_FILE
from emato_sumo.study.sweep import run_sweep

pytestmark = [pytest.mark.sumo, pytest.mark.slow]
distributed = pytest.importorskip("distributed")


def test_a_sweep_on_a_local_dask_cluster_matches_the_local_run(tmp_path: Path, wave_cycle: Path) -> None:
    path = tmp_path / "dask.yaml"
    path.write_text(f"kind: acc\nvehicle: truck\ncycle: {wave_cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 10}}\n"
                    "sweep:\n  slope: [flat, rolling]\n  algorithm: [Quintic, SUMO-IDM]\n")
    loaded = scenario.load(path)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        result = run_sweep(loaded, tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address).raise_failures()
    assert len(result.executed) == 4
    local = run_sweep(loaded, tmp_path / "local", jobs=1).raise_failures()
    timing = re.compile(r"_ms_|^wall_s$")

    def numbers(root: Path) -> pd.DataFrame:
        frame = pd.read_csv(root / "dask" / SUMMARY_FILE)
        return frame[[c for c in frame.columns if not timing.search(c)]]

    pd.testing.assert_frame_equal(numbers(tmp_path / "dask"), numbers(tmp_path / "local"))
    for run in loaded.runs:  # the client wrote every run's files
        assert {p.name for p in (tmp_path / "dask" / "dask" / run.run_id).iterdir()} == {"scenario.yaml", "network.net.xml", "timeseries.csv", "summary.csv"}
    assert len(local.summary) == 4
