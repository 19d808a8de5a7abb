"""The report's figures read back from their matplotlib objects, on short real runs: what each
bar and line shows equals the tables' and summaries' numbers; the panels, labels and line
styles a reader needs are there. Also the Markdown tables' formatting."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import load_results, load_timeseries
from emato_sumo.metrics.records import sumo_fuel_used_g
from emato_sumo.report import bars, figures, markdown, write_report
from emato_sumo.report.style import style
from emato_sumo.report.tables import SIGN_CONVENTION, all_tables, column_format
from emato_sumo.study.studies import load_study
from emato_sumo.study.sweep import run_sweep
from emato_sumo.world.vehicles import fuel_volume_ml

STUDIES = {
    "acc_two.yaml": "kind: acc\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 8}}\n"
                    "sweep:\n  vehicle: [sedan, truck]\n  slope: [flat, rolling]\n  algorithm: [Quintic, EMATO-R]\n",
    "png_short.yaml": "kind: png\nvehicle: truck\nslope: flat\nstop: {{distance_m: 160}}\nsweep:\n  algorithm: [CC, Quintic-E, EMATO]\n",
    "frenet_ties.yaml": "kind: frenet\nvehicle: truck\nslope: rolling\nstop: {{distance_m: 60}}\noutput: {{traffic: true}}\n"
                        "sweep:\n  algorithm: [QF-V, QF-M, EMATO-FV, EMATO-FM]\n",
}


@pytest.fixture(scope="module")
def results(tmp_path_factory, wave_cycle) -> pd.DataFrame:
    folder = tmp_path_factory.mktemp("figures")
    for name, text in STUDIES.items():
        (folder / name).write_text(text.format(cycle=wave_cycle))
    (folder / "all.yaml").write_text("studies: [" + ", ".join(STUDIES) + "]\n")
    run_sweep(load_study(folder / "all.yaml"), folder / "results", jobs=2).raise_failures()
    return load_results(folder / "results")


@pytest.fixture(scope="module")
def tables(results: pd.DataFrame) -> dict:
    return {t.name: t for t in all_tables(results)}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _containers(ax: plt.Axes) -> dict[str, list[float]]:
    return {c.get_label(): [p.get_height() for p in c.patches] for c in ax.containers}


def _lines(ax: plt.Axes) -> dict[str, plt.Line2D]:
    return {line.get_label(): line for line in ax.get_lines()}


pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def test_bars_acc_plot_the_cross_model_improvements_and_the_changes_against_quintic(tables: dict) -> None:
    fig = bars.draw_bars_acc(tables)
    axes = np.array(fig.axes).reshape(3, 2)
    cross = tables["cross_model"].frame
    metrics = tables["acc_metrics"].frame.set_index(["vehicle", "slope", "algorithm"])
    for col, vehicle in enumerate(("sedan", "truck")):
        assert axes[0][col].get_title() == vehicle
        heights = _containers(axes[0][col])
        for model in ("planner", "sumo"):
            expected = cross[(cross["vehicle"] == vehicle) & (cross["algorithm"] == "EMATO-R")].set_index("slope")
            assert heights[f"EMATO-R, {model}"] == pytest.approx(list(expected.loc[["flat", "rolling"], f"{model}_mpg_improvement_pct"]), rel=1e-12)
        printed = [t.get_text() for t in axes[0][col].texts]
        assert printed == [f"{h:.1f}" for c in axes[0][col].containers for h in (p.get_height() for p in c.patches)]
        for row, column in ((1, "rms_jerk_mps3"), (2, "avg_speed_mps")):
            change = [(metrics.loc[(vehicle, s, "EMATO-R"), column] / metrics.loc[(vehicle, s, "Quintic"), column] - 1) * 100 for s in ("flat", "rolling")]
            assert _containers(axes[row][col])["EMATO-R"] == pytest.approx(change, rel=1e-12)
    for row in range(3):  # one scale per row, across the vehicles
        assert axes[row][0].get_ylim() == axes[row][1].get_ylim()
    assert axes[0][0].get_ylabel() == "mpg improvement\nover Quintic [%]"
    assert "distance in the same time" in axes[2][0].get_ylabel()
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["EMATO-R", "planner's fuel model", "SUMO (HBEFA4)"]


def test_bars_frenet_pair_each_quintic_with_its_emato_and_show_mpg_ke(results: pd.DataFrame, tables: dict) -> None:
    fig = bars.draw_bars_frenet(tables)
    axes = np.array(fig.axes).reshape(4, 1)
    summary = results[results["scenario"] == "frenet_ties"].set_index("algorithm")
    for row, column in enumerate(("mpg_ke", "mpg", "rms_jerk", "avg_speed_mps")):
        heights = _containers(axes[row][0])
        assert list(heights) == ["QF-V", "EMATO-FV", "QF-M", "EMATO-FM"]  # each quintic beside its EMATO
        for algorithm, (height,) in heights.items():
            assert height == pytest.approx(summary.loc[algorithm, column], rel=1e-9), (column, algorithm)
    assert "mpg_ke" in axes[0][0].get_ylabel()
    patches = {c.get_label(): c.patches[0].get_facecolor() for c in axes[0][0].containers}
    assert patches["QF-V"] != patches["EMATO-FV"] and patches["QF-V"] != patches["QF-M"]


def test_png_series_show_the_saving_against_cc_at_equal_distance_under_both_models(results: pd.DataFrame) -> None:
    fig = figures.draw_timeseries_png(results, {})
    speed, jerk, planner, sumo = fig.axes
    assert speed.get_xlabel() == "" and sumo.get_xlabel().startswith("distance driven [m]")
    lines = _lines(speed)
    assert lines["CC"].get_linestyle() == "-" and lines["Quintic-E"].get_linestyle() == "--"  # the tie stays visible
    assert lines["Quintic-E"].get_zorder() > lines["CC"].get_zorder() and lines["CC"].get_linewidth() > lines["Quintic-E"].get_linewidth()
    summary = results[results["scenario"] == "png_short"].set_index("algorithm")
    rows = load_timeseries(results[results["scenario"] == "png_short"], columns=("s_m", "fuel_ml"), role="ego")
    track = {a: (g["s_m"].to_numpy() - g["s_m"].iloc[0], g["fuel_ml"].to_numpy()) for a, g in rows.groupby("algorithm", observed=True)}
    common = summary["distance_m"].min()  # EMATO's last step passes 160 m by 2 m: compared at 160 m
    assert summary.loc["EMATO", "distance_m"] > common + 1.0
    emato = planner.get_lines()[list(summary.index).index("EMATO")]
    assert emato.get_xdata()[-1] == pytest.approx(common, rel=1e-12)
    saved = np.interp(common, *track["CC"]) - np.interp(common, *track["EMATO"])
    assert emato.get_ydata()[-1] == pytest.approx(saved, rel=1e-9)
    assert f"saved at {common:.1f} m: Quintic-E: +0.000 mL (+0.00 %), EMATO: {saved:+.3f} mL" in planner.get_title(loc="right")
    for algorithm, run in summary.iterrows():  # SUMO's running fuel ends at the summary's total
        rates = load_timeseries(results[results["run_id"] == run["run_id"]], columns=("sumo_fuel_mgps",), role="ego")["sumo_fuel_mgps"]
        used = fuel_volume_ml(sumo_fuel_used_g(rates.to_numpy(), run["dt_s"]), run["fuel_density_gpl"])
        assert used[0] == 0.0 and used[-1] == pytest.approx(run["sumo_fuel_ml"], rel=1e-12), algorithm
    cc_sumo = sumo.get_lines()[list(summary.index).index("CC")]
    assert np.all(cc_sumo.get_ydata() == 0.0) and sumo.get_title(loc="right").startswith(f"saved at {common:.1f} m")
    assert "(+ = less fuel)" in planner.get_ylabel()


def test_frenet_series_run_over_distance_with_a_lane_panel_and_tied_runs_visible(results: pd.DataFrame) -> None:
    fig = figures.draw_timeseries_frenet(results, {})
    speed, lateral, jerk, fuel = fig.axes
    assert fuel.get_xlabel().startswith("distance driven [m]")
    lines = _lines(speed)
    assert list(lines) == ["QF-V", "QF-M", "EMATO-FV", "EMATO-FM"]
    for line in lines.values():
        assert line.get_xdata()[0] == 0.0 and line.get_xdata()[-1] == pytest.approx(60.0, abs=2.0)  # every run ends at its distance
    assert lines["QF-V"].get_linestyle() != lines["QF-M"].get_linestyle() and lines["EMATO-FV"].get_linestyle() != lines["EMATO-FM"].get_linestyle()
    assert lines["QF-V"].get_color() != lines["EMATO-FV"].get_color() and style("QF-V")["ls"] == style("EMATO-FV")["ls"]
    assert [t.get_text().strip() for t in lateral.texts] == ["lane 0 (traffic 50 km/h)", "lane 1 (traffic 56 km/h)", "lane 2 (traffic 60 km/h)"]
    assert lateral.get_ylim() == (-6.0, 6.0) and "lateral offset d" in lateral.get_ylabel()
    chosen_cycle = figures.draw_timeseries_frenet(results, {"cycle": "NYCC"})  # a cycle selection for the ACC runs
    assert list(_lines(chosen_cycle.axes[0])) == list(lines)


def test_acc_series_have_a_gap_panel_with_d_min_and_state_where_t_is_zero(results: pd.DataFrame) -> None:
    fig = figures.draw_timeseries_acc(results, {})
    speed, gap, jerk, fuel = fig.axes
    assert gap.get_ylabel() == "gap to the leader [m]"
    assert any(np.allclose(line.get_ydata(), 30.0) for line in gap.get_lines())
    assert [t.get_text() for t in gap.get_legend().get_texts()] == ["d_min = 30 m"]
    summary = results[(results["scenario"] == "acc_two") & (results["vehicle"] == "truck") & (results["slope"] == "rolling")]
    for line, (_, run) in zip(gap.get_lines()[:2], summary.iterrows(), strict=True):  # the paper's case: truck, rolling
        assert line.get_ydata()[0] == pytest.approx(40.0) and line.get_ydata().min() == pytest.approx(run["min_gap_m"], rel=1e-12)
    assert fuel.get_xlabel() == "time t [s]   (t = 0 is the start of wave)"
    assert list(_lines(speed)) == ["leader (wave)", "Quintic", "EMATO-R"]
    row = results[results["kind"] == "acc"].iloc[0].copy()
    row["window"] = "paper"
    assert figures.window_start(row, "HWFET") == "second 12 of HWFET, the start of the paper's window"
    row["window"] = "[30.0, 90.0]"
    assert figures.window_start(row, "EUDC") == "second 30 of EUDC, the start of the scenario's window"


def test_highway_close_up_is_in_frenet_coordinates_with_labelled_lanes(results: pd.DataFrame) -> None:
    fig = figures.draw_highway(results)
    overview, zoom = fig.axes[:2]
    assert zoom.get_xlabel() == "distance along the road s [m]" and zoom.get_ylim() == (-6.0, 6.0)
    assert [t.get_text().strip() for t in zoom.texts] == ["lane 0 (traffic 50 km/h)", "lane 1 (traffic 56 km/h)", "lane 2 (traffic 60 km/h)"]
    s0, s1 = zoom.get_xlim()
    assert len(zoom.patches) > figures.SNAPSHOTS and 2 * figures.ZOOM_MARGIN_M < s1 - s0 < 200.0
    assert overview.get_aspect() == 1.0 and overview.get_xlabel() == "x [m]"


def test_write_figures_saves_each_figure(results: pd.DataFrame, tables: dict, tmp_path: Path) -> None:
    paths, notes = figures.write_figures(results, list(tables.values()), {}, tmp_path)
    assert [p.name for p in paths] == [f"{n}.png" for n in ("timeseries_png", "timeseries_acc", "timeseries_frenet", "bars_acc",
                                                            "bars_frenet", "elevation", "highway_xy")]
    assert all(p.stat().st_size > 20_000 for p in paths) and notes == []


def test_markdown_fixes_decimals_per_column_and_states_the_sign_convention() -> None:
    frame = pd.DataFrame({"algorithm": ["CC", "EMATO"], "runs": [1, 1], "fuel_ml": [68.47326634, 68.4], "mpg": [30.9, 30.95123],
                          "distance_m": [900.0, 899.96], "rms_jerk_mps3": [0.0, 0.8301], "fuel_saving_vs_CC_pct": [0.0, 0.11224],
                          "EMATO vs CC %": [np.nan, 0.1]})
    text = markdown(frame)
    header, rule, cc, emato = text.splitlines()[:4]
    assert header == ("| algorithm | runs | fuel (planner's model), mL | fuel economy, mpg | distance, m | RMS jerk, m/s³ "
                      "| fuel saving vs CC, % | EMATO vs CC, mpg improvement, % |")
    assert rule == "|---|---:|---:|---:|---:|---:|---:|---:|"
    assert cc == "| CC | 1 | 68.47 | 30.90 | 900.0 | 0.000 | 0.00 |  |"
    assert emato == "| EMATO | 1 | 68.40 | 30.95 | 900.0 | 0.830 | 0.11 | 0.10 |"
    assert SIGN_CONVENTION in text and SIGN_CONVENTION not in markdown(frame[["algorithm", "mpg"]])
    assert column_format("gap_min_m").header == "gap min, m"
    assert column_format("gap_min_m").decimals == 1 and column_format("some_ratio").decimals == 3


def test_the_report_notes_only_the_tables_left_out_for_the_kinds_it_has(results: pd.DataFrame, tmp_path: Path) -> None:
    png_only = Path(results.loc[results["kind"] == "png", "run_dir"].iloc[0]).parent
    assert write_report(png_only, tmp_path / "png").notes == []  # no note on ACC or highway tables it never could have
    report = write_report(Path(results["run_dir"].iloc[0]).parents[1], tmp_path / "all")
    assert report.notes == ["no table ablation: needs kind-acc runs that sweep the weights"]
    text = (tmp_path / "all" / "report.md").read_text()
    notes, tables = text.split("## Notes", 1)[1].split("\n## ", 1)
    assert "lacks" not in notes and "- frenet_ties: vehicle=truck, slope=rolling lacks QF-E, EMATO-FE" in tables
    assert "note: frenet_metrics: frenet_ties: vehicle=truck, slope=rolling lacks QF-E, EMATO-FE" in report.text()
