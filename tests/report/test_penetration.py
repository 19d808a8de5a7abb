"""The report's penetration section over a real replicated mixed-platoon sweep (short SUMO runs):
its tables recomputed from the sweep's summary.csv and the runs' fleet.csv (fleet fuel, the
followers' fuel by place, string stability), and its figures read back against them."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import load_results
from emato_sumo.report import write_report
from emato_sumo.report.against_share import draw_string_stability, string_stability_table
from emato_sumo.report.followers import DODGE, draw_followers, followers_table
from emato_sumo.report.followers import TABLE as FOLLOWERS
from emato_sumo.report.penetration import TABLE, draw_penetration, penetration_table, t_interval
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep

pytestmark = pytest.mark.sumo

T_975_2 = 4.302652729749464  # Student's t, 97.5 % quantile, 2 degrees of freedom
SHARES = (0.0, 0.25, 0.5, 1.0)  # of four: none, vehicle 1, vehicles 0 and 2, all automated


def sweep_text(wave_cycle: Path, replications: int) -> str:
    """Four trucks behind the wave cycle, p in {0 (added as the baseline), 0.25, 0.5, 1} of SUMO's ACC, the rest Krauss
    (sigma 0.5), 50 s (the leader brakes from 40 s on)."""
    return (f"name: mixed\nkind: acc\nvehicle: truck\nslope: flat\ncycle: {wave_cycle}\nwindow: full\nalgorithm: SUMO-ACC\nseed: 11\n"
            f"replications: {replications}\nacc: {{initial_gap_m: target, platoon_size: 4, penetration: {{share: 0}}}}\n"
            "stop: {time_s: 50}\nsweep: {acc.penetration.share: [0.25, 0.5, 1]}\n")


def run(folder: Path, wave_cycle: Path, replications: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "mixed.yaml").write_text(sweep_text(wave_cycle, replications))
    run_sweep(scenario.load(folder / "mixed.yaml"), folder / "results", jobs=1).raise_failures()
    return folder / "results"


@pytest.fixture(scope="module")
def replicated(tmp_path_factory, wave_cycle) -> Path:
    return run(tmp_path_factory.mktemp("replicated"), wave_cycle, 3)


def test_the_table_is_the_mean_change_against_p0_of_the_same_seed_with_its_t_interval(replicated: Path, tmp_path: Path) -> None:
    report = write_report(replicated, tmp_path / "report")
    table = pd.read_csv(tmp_path / "report" / f"{TABLE}.csv")
    summary = pd.read_csv(replicated / "mixed" / "summary.csv")
    assert len(summary) == 12 and sorted(set(summary["replication"])) == [0, 1, 2]
    assert list(table["share"]) == list(SHARES) and (table["replications"] == 3).all()
    for model, column in (("planner", "fleet_l_per_100km"), ("sumo", "fleet_sumo_l_per_100km")):
        by_share = {p: summary[summary["acc.penetration.share"] == p].set_index("replication")[column] for p in SHARES}
        for p in SHARES:
            change = (by_share[p] / by_share[0.0] - 1.0) * 100.0  # aligned by replication: the same seed
            half = T_975_2 * change.std(ddof=1) / np.sqrt(3)
            row = table[table["share"] == p].iloc[0]
            assert row[f"{model}_l_per_100km"] == pytest.approx(by_share[p].mean(), rel=1e-12)
            assert row[f"{model}_change_pct"] == pytest.approx(change.mean(), rel=1e-12, abs=1e-12)
            assert row[f"{model}_change_low_pct"] == pytest.approx(change.mean() - half, rel=1e-9, abs=1e-12)
            assert row[f"{model}_change_high_pct"] == pytest.approx(change.mean() + half, rel=1e-9, abs=1e-12)
            if p:
                assert row[f"{model}_interval_contains_0"] == ("yes" if change.mean() - half <= 0 <= change.mean() + half else "no")
                assert half > 0  # the seeds differ: the SUMO drivers' draws move the fleet's fuel
            else:
                assert pd.isna(row[f"{model}_interval_contains_0"]) and half == 0
    assert TABLE in {t.name for t in report.tables} and (tmp_path / "report" / "penetration_fuel.png").is_file()
    assert "Mixed platoons" in (tmp_path / "report" / "report.md").read_text()


def test_the_figure_has_a_panel_per_fuel_model_with_the_tables_means(replicated: Path) -> None:
    tables = {t.name: t for t in penetration_table(load_results(replicated))}
    fig = draw_penetration(tables)
    try:
        frame = tables[TABLE].frame
        assert len(fig.axes) == 2
        for ax, model in zip(fig.axes, ("planner", "sumo"), strict=True):
            (bars,) = ax.containers  # one cell: one line with its error bars
            line = bars.lines[0]
            np.testing.assert_array_equal(line.get_xdata(), SHARES)
            np.testing.assert_allclose(line.get_ydata(), frame[f"{model}_change_pct"], rtol=1e-12)
        assert "HBEFA4" in fig.axes[1].get_title() and "planner" in fig.axes[0].get_title()
    finally:
        plt.close(fig)


def test_one_replication_has_no_interval_and_says_so(tmp_path: Path, wave_cycle: Path) -> None:
    (table,) = penetration_table(load_results(run(tmp_path, wave_cycle, 1)))
    assert table.frame["planner_change_low_pct"].isna().all() and table.frame["planner_interval_contains_0"].isna().all()
    assert any("one replication have no interval" in note for note in table.lacking)
    assert table.frame["planner_change_pct"].iloc[0] == 0.0 and table.frame["planner_change_pct"].iloc[2] < 0


def test_t_interval() -> None:
    mean, low, high = t_interval(np.array([1.0, 2.0, 3.0]))
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - T_975_2 / np.sqrt(3), 2.0 + T_975_2 / np.sqrt(3)), rel=1e-12)
    assert np.isnan(t_interval(np.array([4.0]))[1])


def _followers_by_hand(results: Path, share: float, replication: int, behind: int) -> tuple[int, dict[str, float]]:
    """The SUMO drivers at ``behind`` places behind an automated vehicle in the run at ``share``:
    how many, and their fuel per distance's change against the same positions at p = 0 (same
    seed), per fuel model, from the two runs' fleet.csv."""
    summary = pd.read_csv(results / "mixed" / "summary.csv")

    def fleet(p: float) -> pd.DataFrame:
        (run_id,) = summary.loc[(summary["acc.penetration.share"] == p) & (summary["replication"] == replication), "run_id"]
        return pd.read_csv(results / "mixed" / run_id / "fleet.csv").set_index("position")

    at_p, base = fleet(share), fleet(0.0)
    drivers = at_p[~at_p["automated"] & (at_p["behind_automated"] == behind)].index
    change = {model: (at_p.loc[drivers, fuel].sum() / at_p.loc[drivers, "distance_m"].sum()
                      / (base.loc[drivers, fuel].sum() / base.loc[drivers, "distance_m"].sum()) - 1.0) * 100.0
              for model, fuel in (("planner", "fuel_ml"), ("sumo", "sumo_fuel_ml"))}
    return len(drivers), change


def test_the_followers_table_is_the_drivers_change_by_place_against_the_same_positions_at_p0(replicated: Path) -> None:
    (table,) = followers_table(load_results(replicated))
    frame = table.frame
    # of four: p = 0.25 automates vehicle 1 (vehicle 0 has none in front: no place), vehicles 2, 3 at places 1, 2;
    # p = 0.5 automates 0 and 2 (1 and 3 at place 1); p = 0 and 1 have no SUMO driver behind an automated one
    assert list(zip(frame["share"], frame["behind"], frame["drivers"])) == [(0.25, 1, 1), (0.25, 2, 1), (0.5, 1, 2)]
    assert (frame["replications"] == 3).all()
    for _, row in frame.iterrows():
        counts, changes = zip(*(_followers_by_hand(replicated, row["share"], r, row["behind"]) for r in range(3)))
        assert set(counts) == {row["drivers"]}
        for model in ("planner", "sumo"):
            change = np.array([c[model] for c in changes])
            half = T_975_2 * change.std(ddof=1) / np.sqrt(3)
            assert row[f"{model}_change_pct"] == pytest.approx(change.mean(), rel=1e-9)
            assert row[f"{model}_change_low_pct"] == pytest.approx(change.mean() - half, rel=1e-9)
            assert row[f"{model}_change_high_pct"] == pytest.approx(change.mean() + half, rel=1e-9)
            assert half > 0 and row[f"{model}_interval_contains_0"] == ("yes" if abs(change.mean()) <= half else "no")
            assert row[f"{model}_change_pct"] == pytest.approx(  # the mean change is not the change of the mean fuels
                (row[f"{model}_l_per_100km"] / row[f"{model}_p0_l_per_100km"] - 1.0) * 100.0, abs=0.5)


def test_the_followers_figure_draws_the_tables_changes_by_place(replicated: Path) -> None:
    tables = {t.name: t for t in followers_table(load_results(replicated))}
    fig = draw_followers(tables)
    try:
        frame = tables[FOLLOWERS].frame
        assert len(fig.axes) == 2  # one cell: one row of panels, a column per fuel model
        for ax, model in zip(fig.axes, ("planner", "sumo"), strict=True):
            lines = {c.get_label(): c.lines[0] for c in ax.containers}
            assert sorted(lines) == ["SUMO-ACC, p = 0.25", "SUMO-ACC, p = 0.5"]
            for share, label in ((0.25, "SUMO-ACC, p = 0.25"), (0.5, "SUMO-ACC, p = 0.5")):
                rows = frame[frame["share"] == share]
                np.testing.assert_allclose(lines[label].get_ydata(), rows[f"{model}_change_pct"], rtol=1e-12)
                np.testing.assert_array_equal(np.round(lines[label].get_xdata()), rows["behind"])  # dodged by at most DODGE
                assert np.abs(lines[label].get_xdata() - rows["behind"].to_numpy()).max() <= DODGE
            assert "HBEFA4" in ax.get_title() if model == "sumo" else "planner" in ax.get_title()
    finally:
        plt.close(fig)


def test_the_string_stability_table_and_figure_are_the_summarys_ratios_with_their_intervals(replicated: Path) -> None:
    summary = pd.read_csv(replicated / "mixed" / "summary.csv")
    (table,) = string_stability_table(load_results(replicated))
    frame = table.frame
    assert list(frame["share"]) == list(SHARES) and (frame["replications"] == 3).all()
    for column in ("speed_std_ratio", "peak_decel_ratio"):
        for p in SHARES:
            values = summary.loc[summary["acc.penetration.share"] == p, column]
            half = T_975_2 * values.std(ddof=1) / np.sqrt(3)
            row = frame[frame["share"] == p].iloc[0]
            assert (row[column], row[f"{column}_low"], row[f"{column}_high"]) == pytest.approx(
                (values.mean(), values.mean() - half, values.mean() + half), rel=1e-9)
    assert frame.loc[frame["share"] == 1.0, "speed_std_ratio_high"].iloc[0] == pytest.approx(  # no SUMO driver left: the seeds agree
        frame.loc[frame["share"] == 1.0, "speed_std_ratio"].iloc[0], rel=1e-12)
    fig = draw_string_stability({table.name: table})
    try:
        for ax, column in zip(fig.axes, ("speed_std_ratio", "peak_decel_ratio"), strict=True):
            (bars,) = ax.containers
            np.testing.assert_array_equal(bars.lines[0].get_xdata(), SHARES)
            np.testing.assert_allclose(bars.lines[0].get_ydata(), frame[column], rtol=1e-12)
            assert 1.0 in [line.get_ydata()[0] for line in ax.get_lines() if line is not bars.lines[0]]  # the level 1 marked
    finally:
        plt.close(fig)


def test_the_report_writes_the_section_and_says_why_it_has_no_throughput(replicated: Path, tmp_path: Path) -> None:
    report = write_report(replicated, tmp_path / "report")
    assert {"penetration", FOLLOWERS, "string_stability"} <= {t.name for t in report.tables}
    names = {p.name for p in report.figures}
    assert {"followers_fuel.png", "string_stability.png"} <= names and "throughput.png" not in names
    (note,) = [n for n in report.notes if n.startswith("no table throughput")]
    assert "throughput_vph" in note and "a platoon" in note
    written = pd.read_csv(tmp_path / "report" / f"{FOLLOWERS}.csv")
    assert len(written) == 3 and "no table throughput" in (tmp_path / "report" / "report.md").read_text()
