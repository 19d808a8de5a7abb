"""The report's penetration section over a real replicated mixed-platoon sweep (short SUMO runs):
its table recomputed from the sweep's summary.csv, and its two-panel figure."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import load_results
from emato_sumo.report import write_report
from emato_sumo.report.penetration import TABLE, draw_penetration, penetration_table, t_interval
from emato_sumo.study import scenario
from emato_sumo.study.sweep import run_sweep

pytestmark = pytest.mark.sumo

T_975_2 = 4.302652729749464  # Student's t, 97.5 % quantile, 2 degrees of freedom
SHARES = (0.0, 0.5, 1.0)


def sweep_text(wave_cycle: Path, replications: int) -> str:
    """Four trucks behind the wave cycle, p in {0 (added as the baseline), 0.5, 1} of SUMO's ACC, the rest Krauss (sigma 0.5), 15 s."""
    return (f"name: mixed\nkind: acc\nvehicle: truck\nslope: flat\ncycle: {wave_cycle}\nwindow: full\nalgorithm: SUMO-ACC\nseed: 11\n"
            f"replications: {replications}\nacc: {{initial_gap_m: target, platoon_size: 4, penetration: {{share: 0}}}}\n"
            "stop: {time_s: 15}\nsweep: {acc.penetration.share: [0.5, 1]}\n")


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
    assert len(summary) == 9 and sorted(set(summary["replication"])) == [0, 1, 2]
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
