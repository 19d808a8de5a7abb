"""The throughput table's rule on given numbers, its figure read back, the interval columns'
headers, and the report of a short real stream sweep."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from emato_sumo.kinds.frenet import PENETRATION_SHARE  # the stream's key of p: throughput is a stream's
from emato_sumo.metrics.fleet import FLEET_ID
from emato_sumo.report.against_share import THROUGHPUT, THROUGHPUT_COLUMNS, draw_throughput, throughput_table
from emato_sumo.report import write_report
from emato_sumo.report.tables import column_format
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep

T_975_2 = 4.302652729749464  # Student's t, 97.5 % quantile, 2 degrees of freedom


def fleet_rows(columns: dict[str, list[float]], shares=(0.0, 0.0, 0.0, 0.25, 0.25, 0.25), cycle: str = "stream") -> pd.DataFrame:
    """Fleet summary rows of one cell: ``shares`` with replications 0, 1, 2 each, and ``columns``."""
    frame = pd.DataFrame({"scenario": "s", "vehicle": "truck", "slope": "flat", "cycle": cycle, "algorithm": "EMATO-FM",
                          "vehicle_id": FLEET_ID, PENETRATION_SHARE: list(shares), "replication": [i % 3 for i in range(len(shares))], **columns})
    frame.attrs["sweep_keys"] = [PENETRATION_SHARE]
    return frame


def test_the_table_holds_the_columns_with_numbers_and_their_means_and_intervals() -> None:
    stream = fleet_rows({"throughput_vph": [1800, 1790, 1810, 1850, 1840, 1860], "delay_s": [20, 22, 24, 15, 15, 15],
                         "travel_time_s": [np.nan] * 6})
    platoon = fleet_rows({}, cycle="HWFET")  # a platoon's fleet rows: none of the columns
    results = pd.concat([stream, platoon], ignore_index=True)
    results.attrs = stream.attrs
    (table,) = throughput_table(results)
    frame = table.frame
    assert table.name == THROUGHPUT and list(frame["cycle"]) == ["stream", "stream"]  # the platoon's cell has no row
    assert "travel_time_s" not in frame and "speed_spread_upstream_mps" not in frame  # all NaN, absent: not in the table
    assert list(frame["share"]) == [0.0, 0.25] and list(frame["replications"]) == [3, 3]
    half = T_975_2 * 10.0 / np.sqrt(3)  # the sample standard deviation of 1800, 1790, 1810 (and 1850, 1840, 1860) is 10
    assert frame[["throughput_vph", "throughput_low_vph", "throughput_high_vph"]].to_numpy() == pytest.approx(
        np.array([[1800.0, 1800.0 - half, 1800.0 + half], [1850.0, 1850.0 - half, 1850.0 + half]]), rel=1e-12)
    assert frame[["delay_s", "delay_low_s", "delay_high_s"]].to_numpy() == pytest.approx(
        np.array([[22.0, 22.0 - 2.0 * T_975_2 / np.sqrt(3), 22.0 + 2.0 * T_975_2 / np.sqrt(3)], [15.0, 15.0, 15.0]]), rel=1e-12)
    assert table.lacking == []

    fig = draw_throughput({table.name: table})
    try:
        assert [ax.get_title() for ax in fig.axes] == ["throughput, veh/h", "delay, s"]
        for ax, column in zip(fig.axes, ("throughput_vph", "delay_s"), strict=True):
            (bars,) = ax.containers
            np.testing.assert_array_equal(bars.lines[0].get_xdata(), [0.0, 0.25])
            np.testing.assert_allclose(bars.lines[0].get_ydata(), frame[column], rtol=1e-12)
    finally:
        plt.close(fig)


def test_without_numbers_the_table_is_left_out_and_says_why() -> None:
    (table,) = throughput_table(fleet_rows({"throughput_vph": [np.nan] * 6}))
    assert table.frame.empty and draw_throughput({table.name: table}) is None
    (note,) = table.lacking
    assert all(column in note for column in THROUGHPUT_COLUMNS) and "a platoon" in note and "throughput.png" in note
    assert throughput_table(fleet_rows({}).assign(vehicle_id="ego")) == []  # no fleet rows: no section, no note


def test_one_replication_has_no_interval_and_says_so() -> None:
    (table,) = throughput_table(fleet_rows({"throughput_vph": [1800.0, 1850.0]}, shares=(0.0, 0.25)).assign(replication=0))
    assert table.frame["throughput_vph"].tolist() == [1800.0, 1850.0] and table.frame["throughput_low_vph"].isna().all()
    assert any("one replication have no interval" in note for note in table.lacking)


@pytest.mark.parametrize(("column", "header", "decimals"), [
    ("throughput_low_vph", "throughput, veh/h: 95 % interval from", 0),
    ("speed_spread_upstream_high_mps", "speed spread upstream, m/s: 95 % interval to", 2),
    ("speed_std_ratio_low", "speed standard deviation, last vehicle / leader: 95 % interval from", 3),
    ("planner_change_low_pct", "95 % interval from, planner's model, %", 2),
])
def test_an_interval_end_is_headed_by_the_column_it_bounds(column: str, header: str, decimals: int) -> None:
    assert (column_format(column).header, column_format(column).decimals) == (header, decimals)


@pytest.mark.sumo
def test_the_report_of_a_real_stream_sweep_has_its_throughput_and_no_string_stability(tmp_path) -> None:
    """A short mixed stream (p = 0 added as the baseline, and 0.5) through ``report``: the
    throughput table holds each run's summary figures, the platoon's string stability is left
    out (a stream has none), and no ego figure is attempted on runs without egos."""
    scenario_file = tmp_path / "stream.yaml"
    scenario_file.write_text(
        "name: stream\nkind: frenet\nvehicle: truck\nslope: flat\nalgorithm: QF-M\nstop: {time_s: 25}\n"
        "traffic: {inflow: {vehicles_per_hour_per_lane: 1200, duration_s: 8, leave_at_m: 400, upstream_m: 100, downstream_m: 350}}\n"
        "sweep: {frenet.penetration.share: [0.5]}\n")
    run_sweep(scenario.load(scenario_file), tmp_path / "results", jobs=1).raise_failures()
    report = write_report(tmp_path / "results", tmp_path / "report")
    names = {t.name for t in report.tables}
    assert {"penetration", THROUGHPUT} <= names and "string_stability" not in names
    assert "throughput.png" in {p.name for p in report.figures}
    summary = pd.read_csv(tmp_path / "results" / "stream" / "summary.csv").sort_values(PENETRATION_SHARE)
    table = pd.read_csv(tmp_path / "report" / f"{THROUGHPUT}.csv").sort_values("share")
    assert list(table["share"]) == [0.0, 0.5] == list(summary[PENETRATION_SHARE])
    for column in THROUGHPUT_COLUMNS:
        assert table[column].to_numpy() == pytest.approx(summary[column].to_numpy(), rel=1e-12)
