"""load_results / load_timeseries and `report` on a small real results folder (short runs of every study)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import load_results, load_timeseries
from emato_sumo.cli.main import main
from emato_sumo.metrics.records import SUMMARY_COLUMNS, mpg

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

STUDIES = {
    "acc_small.yaml": "kind: acc\nvehicle: truck\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 8}}\n"
                      "sweep:\n  slope: [flat, rolling]\n  algorithm: [Quintic, EMATO-B, EMATO-V]\n",
    "ablation_small.yaml": "kind: acc\nvehicle: truck\ncycle: {cycle}\nwindow: full\nalgorithm: EMATO-R\nacc: {{initial_gap_m: 40}}\n"
                           "stop: {{time_s: 8}}\nsweep:\n  weights: [jerk, holistic]\n",
    "png_small.yaml": "kind: png\nvehicle: truck\nslope: flat\nstop: {{distance_m: 160}}\nsweep:\n  algorithm: [CC, Quintic-E, EMATO]\n",
    "frenet_small.yaml": "kind: frenet\nvehicle: truck\nslope: rolling\nstop: {{distance_m: 60}}\noutput: {{traffic: true}}\n"
                         "sweep:\n  algorithm: [QF-M, EMATO-FM]\n",
}


@pytest.fixture(scope="module")
def results(run_studies) -> Path:
    return run_studies("study", STUDIES)


def test_load_results_has_typed_scenario_and_sweep_columns(results: Path) -> None:
    frame = load_results(results)
    assert len(frame) == 6 + 2 + 3 + 2
    assert list(frame.columns[: len(SUMMARY_COLUMNS)]) == list(SUMMARY_COLUMNS)
    for column in ("scenario", "kind", "vehicle", "slope", "algorithm", "run_id", "weights", "solver.method", "scenario_hash"):
        assert isinstance(frame[column].dtype, pd.CategoricalDtype), column
    acc = frame[frame["scenario"] == "acc_small"]
    assert list(acc["algorithm"]) == ["Quintic", "EMATO-B", "EMATO-V"] * 2  # sweep order
    # Categories in the order the runs list them: scenario folders by name, each in sweep order.
    assert list(frame["algorithm"].cat.categories[:4]) == ["EMATO-R", "Quintic", "EMATO-B", "EMATO-V"]
    for column in ("acc.d_min_m", "weights.w_f", "horizon_s", "traffic.seed", "png.segment_m", "stop.distance_m"):
        assert pd.api.types.is_float_dtype(frame[column]) or pd.api.types.is_integer_dtype(frame[column]), column
    assert frame["output.traffic"].dtype == bool and frame["output.timeseries"].all()
    assert frame.loc[frame["kind"] == "acc", "acc.d_min_m"].eq(30.0).all() and frame.loc[frame["kind"] != "acc", "acc.d_min_m"].isna().all()
    assert set(frame.loc[frame["scenario"] == "ablation_small", "weights"]) == {"jerk", "holistic"}
    assert frame.attrs["sweep_keys"] == ["weights", "slope", "algorithm"]  # ablation_small first


def test_load_timeseries_selects_runs_and_rows(results: Path) -> None:
    rows = load_timeseries(results, columns=("time_s", "v_mps", "role"), algorithm="EMATO-B", slope="rolling", role="ego")
    assert len(rows) == 81 and set(rows["role"]) == {"ego"} and set(rows["run_id"]) == {"slope-rolling__algorithm-EMATO-B"}
    assert {"scenario", "kind", "vehicle", "slope", "weights"} <= set(rows.columns)
    traffic = load_timeseries(results, scenario="frenet_small", algorithm="QF-M", role="traffic")
    assert traffic["vehicle_id"].nunique() == 72 and traffic["fuel_ml"].isna().all() and traffic["sumo_fuel_mgps"].gt(0).any()


def test_report_writes_every_table_and_figure(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    assert main(["report", str(results), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    rows = {"acc_improvement": 2, "acc_metrics": 6, "frenet_improvement": 1, "frenet_metrics": 2, "ablation": 2, "png": 3,
            "cross_model": 2 * 2 + 1 + 2}
    for name, count in rows.items():
        assert len(pd.read_csv(out / f"{name}.csv")) == count, name
        assert (out / f"{name}.md").read_text().count("\n|") == count + 2, name
    for figure in ("timeseries_png", "timeseries_acc", "timeseries_frenet", "bars_acc", "bars_frenet", "elevation", "highway_xy"):
        assert (out / f"{figure}.png").stat().st_size > 20_000, figure
    assert "acc_improvement: acc_small: vehicle=truck, slope=flat lacks EMATO-R" in printed
    assert "frenet_improvement: frenet_small: vehicle=truck, slope=rolling lacks QF-V, QF-E, EMATO-FV, EMATO-FE" in printed
    assert "lacks" in (out / "report.md").read_text()
    # The numbers are the pooled summaries' own.
    summary = load_results(results)
    acc = summary[summary["scenario"] == "acc_small"].set_index(["slope", "algorithm"])
    table = pd.read_csv(out / "acc_improvement.csv").set_index("slope")
    for slope in ("flat", "rolling"):
        expected = (acc.loc[(slope, "EMATO-B"), "mpg"] / acc.loc[(slope, "Quintic"), "mpg"] - 1) * 100
        assert table.loc[slope, "EMATO-B vs Quintic %"] == pytest.approx(expected, rel=1e-9)
        sumo = (mpg(acc.loc[(slope, "EMATO-V"), "distance_m"], acc.loc[(slope, "EMATO-V"), "sumo_fuel_ml"])
                / mpg(acc.loc[(slope, "Quintic"), "distance_m"], acc.loc[(slope, "Quintic"), "sumo_fuel_ml"]) - 1) * 100
        cross = pd.read_csv(out / "cross_model.csv")
        row = cross[(cross["slope"] == slope) & (cross["algorithm"] == "EMATO-V")].iloc[0]
        assert row["sumo_mpg_improvement_pct"] == pytest.approx(sumo, rel=1e-9)
        assert row["planner_mpg_improvement_pct"] == pytest.approx(table.loc[slope, "EMATO-V vs Quintic %"], rel=1e-9)
    ablation = pd.read_csv(out / "ablation.csv")
    assert list(ablation["weight_set"]) == ["jerk", "holistic"]
    runs = summary[summary["scenario"] == "ablation_small"]
    assert ablation["mean_sq_jerk"].to_numpy() == pytest.approx(runs["mean_sq_jerk"].to_numpy(), rel=1e-9)
    png = pd.read_csv(out / "png.csv").set_index("algorithm")
    assert png.loc["CC", "fuel_saving_vs_CC_pct"] == 0.0
    assert np.isfinite(png["travel_time_s"]).all() and png["distance_m"].between(160, 163).all()  # the step that reaches 160 m counts
