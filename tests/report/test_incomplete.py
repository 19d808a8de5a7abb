"""Reports and load_results over incomplete results: a run whose summary is unreadable or gone,
a failed run, a run folder deleted. Real short SUMO runs: an ACC sweep over three drive
cycles and two algorithms, then one run damaged (issue 26, item 5)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import IncompleteResultsWarning, load_results, load_timeseries
from emato_sumo.cli.main import main
from emato_sumo.errors import InputError
from emato_sumo.metrics.records import mpg
from emato_sumo.study.scenario import load
from emato_sumo.study.sweep import run_sweep

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

CYCLES = {"rise": [10, 16, 16], "fall": [16, 9, 9], "wave": [12, 17, 11]}  # speeds [m/s] at 0, 15 and 40 s
DAMAGED = "cycle-fall.csv__algorithm-Quintic"
SCENARIO = ("kind: acc\nvehicle: truck\nslope: flat\nwindow: full\nacc: {initial_gap_m: 40}\nstop: {time_s: 6}\n"
            "sweep:\n  cycle: [rise.csv, fall.csv, wave.csv]\n  algorithm: [Quintic, EMATO-R]\n")


@pytest.fixture(scope="module")
def complete(tmp_path_factory) -> Path:
    """The results root of the six runs, all finished."""
    folder = tmp_path_factory.mktemp("three_cycles")
    t = np.arange(0, 41)
    for name, speeds in CYCLES.items():
        pd.DataFrame({"time_s": t, "speed_mps": np.interp(t, [0, 15, 40], speeds)}).to_csv(folder / f"{name}.csv", index=False)
    (folder / "acc3.yaml").write_text(SCENARIO)
    out = folder / "results"
    run_sweep(load(folder / "acc3.yaml"), out, jobs=2).raise_failures()
    return out


def damage(complete: Path, tmp_path: Path, how: str) -> Path:
    """A copy of the results with run ``DAMAGED`` damaged ``how``."""
    results = tmp_path / "results"
    shutil.copytree(complete, results)
    run = results / "acc3" / DAMAGED
    if how == "unreadable summary":
        (run / "summary.csv").write_text('run_id,scenario\n"unclosed,acc3\n')
    elif how == "summary deleted":
        (run / "summary.csv").unlink()
    elif how == "failed":  # what a sweep leaves of a run that raised
        shutil.rmtree(run)
        run.mkdir()
        (run / "error.txt").write_text("Traceback (most recent call last):\n  ...\nRuntimeError: libsumo died\n")
    else:  # the folder removed; the sweep's summary still lists it
        shutil.rmtree(run)
    return results


def improvement(runs: pd.DataFrame, quintic_cycles: list[str], emato_cycles: list[str]) -> float:
    """EMATO-R's pooled mpg over ``emato_cycles`` against Quintic's over ``quintic_cycles``, per cent."""
    def pooled(algorithm: str, cycles: list[str]) -> float:
        rows = runs[(runs["algorithm"] == algorithm) & runs["cycle"].isin(cycles)]
        return mpg(rows["distance_m"].sum(), rows["fuel_ml"].sum())

    return (pooled("EMATO-R", emato_cycles) / pooled("Quintic", quintic_cycles) - 1.0) * 100.0


def test_a_complete_sweep_pools_every_cycle(complete: Path, tmp_path: Path) -> None:
    runs = load_results(complete)
    assert runs.attrs["skipped_runs"] == [] and len(runs) == 6
    main(["report", str(complete), "--out", str(tmp_path / "report")])
    table = pd.read_csv(tmp_path / "report" / "acc_improvement.csv")
    every = ["rise.csv", "fall.csv", "wave.csv"]
    assert table["EMATO-R vs Quintic %"].iloc[0] == pytest.approx(improvement(runs, every, every), rel=1e-12)
    assert "ncomplete" not in (tmp_path / "report" / "report.md").read_text()


@pytest.mark.parametrize("how", ["unreadable summary", "summary deleted", "failed", "folder gone"])
def test_a_report_over_a_damaged_run_pools_the_common_cycles_and_says_so(complete: Path, tmp_path: Path, how: str,
                                                                           capsys: pytest.CaptureFixture[str]) -> None:
    results = damage(complete, tmp_path, how)
    truth = load_results(complete)
    common = ["rise.csv", "wave.csv"]
    naive = improvement(truth, common, ["rise.csv", "fall.csv", "wave.csv"])  # what the report printed: 2 cycles against 3
    fair = improvement(truth, common, common)
    assert abs(naive - fair) > 5.0, (naive, fair)  # the damage matters (here +622.8 % against +563.8 %)

    assert main(["report", str(results), "--out", str(tmp_path / "report")]) == 0
    printed = capsys.readouterr().out
    table = pd.read_csv(tmp_path / "report" / "acc_improvement.csv")
    assert table["EMATO-R vs Quintic %"].iloc[0] == pytest.approx(fair, rel=1e-12)
    metrics = pd.read_csv(tmp_path / "report" / "acc_metrics.csv").set_index("algorithm")
    assert metrics.loc["EMATO-R", "distance_m"] == pytest.approx(
        truth[(truth["algorithm"] == "EMATO-R") & truth["cycle"].isin(common)]["distance_m"].sum(), rel=1e-12)
    cross = pd.read_csv(tmp_path / "report" / "cross_model.csv")
    assert cross["planner_mpg_improvement_pct"].iloc[0] == pytest.approx(fair, rel=1e-12)

    report = (tmp_path / "report" / "report.md").read_text()
    assert report.splitlines()[2].startswith(f"**Incomplete results: 1 run(s) missing or failed are left out: acc3/{DAMAGED} (")
    pooled_note = ("acc3: vehicle=truck, slope=flat pooled over cycle=rise.csv, cycle=wave.csv only, the ones every algorithm has "
                   "(Quintic lacks cycle=fall.csv)")
    for name in ("acc_improvement", "acc_metrics", "cross_model"):
        section = report.split(f"`{name}.csv`", 1)[1].split("\n## ", 1)[0]
        assert f"- incomplete: 1 run(s) of its scenarios missing or failed, left out: acc3/{DAMAGED}" in section, name
        assert pooled_note in section, name
        assert pooled_note in (tmp_path / "report" / f"{name}.md").read_text(), name
        assert f"note: {name}: {pooled_note}" in printed
    reason = {"unreadable summary": "summary.csv unreadable", "summary deleted": "no summary.csv",
              "failed": "failed: RuntimeError: libsumo died", "folder gone": "folder missing"}[how]
    assert f"acc3/{DAMAGED} ({reason}" in report


def test_load_results_refuses_incomplete_results_unless_told(complete: Path, tmp_path: Path) -> None:
    results = damage(complete, tmp_path, "failed")
    with pytest.raises(InputError, match=rf"1 run\(s\) missing or failed: acc3/{DAMAGED} \(failed: RuntimeError: libsumo died\)"
                                         ".*allow_incomplete=True"):
        load_results(results)
    with pytest.raises(InputError, match="allow_incomplete=True"):
        load_timeseries(results, algorithm="EMATO-R")
    with pytest.warns(IncompleteResultsWarning, match=f"left out 1 run\\(s\\) missing or failed: acc3/{DAMAGED}"):
        runs = load_results(results, allow_incomplete=True)
    assert len(runs) == 5 and DAMAGED not in set(runs["run_id"])
    (skipped,) = runs.attrs["skipped_runs"]
    assert (skipped.scenario, skipped.run_id, skipped.reason) == ("acc3", DAMAGED, "failed: RuntimeError: libsumo died")


def test_a_row_with_no_cycle_in_common_is_left_out_with_the_reason(complete: Path, tmp_path: Path) -> None:
    results = tmp_path / "results"
    shutil.copytree(complete, results)
    for run in ("cycle-rise.csv__algorithm-Quintic", "cycle-wave.csv__algorithm-Quintic",
                "cycle-fall.csv__algorithm-EMATO-R"):
        (results / "acc3" / run / "summary.csv").unlink()
    assert main(["report", str(results), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert not (tmp_path / "report" / "acc_improvement.csv").exists()
    assert ("- no table acc_improvement: acc3: vehicle=truck, slope=flat left out: no cycle and ego that every algorithm has "
            "(EMATO-R lacks cycle=fall.csv; Quintic lacks cycle=rise.csv, cycle=wave.csv)") in report
