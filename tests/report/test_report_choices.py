"""What `report` compares and selects: the notes of tables it cannot make, the highway's
metric (mpg_ke), and --select values and columns that match nothing (issue 29, defects 4-5).
Real short SUMO runs."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from emato_sumo.analysis import load_results
from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.metrics.records import mpg
from emato_sumo.report import bars
from emato_sumo.report.tables import frenet_tables

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

STUDIES = {
    "acc_no_quintic.yaml": "kind: acc\nvehicle: truck\nslope: flat\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\n"
                           "stop: {{time_s: 4}}\nsweep:\n  algorithm: [EMATO-B, EMATO-V]\n",
    "frenet_pair.yaml": "kind: frenet\nvehicle: truck\nslope: rolling\nstop: {{distance_m: 60}}\nsweep:\n  algorithm: [QF-M, EMATO-FM]\n",
}


@pytest.fixture(scope="module")
def results(run_studies) -> Path:
    return run_studies("choices", STUDIES)


def test_a_table_left_out_names_what_it_needs(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two EMATO variants without Quintic make no ACC comparison, and the note says what would."""
    assert main(["report", str(results), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    needs = "needs kind-acc runs of Quintic and at least one of EMATO-B, EMATO-R, EMATO-V in one scenario"
    for name in ("acc_improvement", "acc_metrics"):
        assert f"note: no table {name}: {needs}" in printed
        assert not (tmp_path / f"{name}.csv").exists()
    assert "no table png" not in printed  # no png runs: no table of theirs is missed
    assert "frenet_improvement" not in "".join(line for line in printed.splitlines() if "no table" in line)


def test_the_highway_tables_and_bars_compare_on_mpg_ke(results: Path, tmp_path: Path) -> None:
    assert main(["report", str(results), "--out", str(tmp_path)]) == 0
    runs = load_results(results).set_index("algorithm")
    table = pd.read_csv(tmp_path / "frenet_improvement.csv").iloc[0]
    for metric, fuel in (("mpg_ke", "fuel_ke_ml"), ("mpg", "fuel_ml")):
        ratio = mpg(runs.loc["EMATO-FM", "distance_m"], runs.loc["EMATO-FM", fuel]) / mpg(runs.loc["QF-M", "distance_m"], runs.loc["QF-M", fuel])
        assert table[f"EMATO-FM vs QF-M % ({metric})"] == pytest.approx((ratio - 1) * 100, rel=1e-9), metric
        assert table[f"{metric} QF-M"] == pytest.approx(runs.loc["QF-M", metric], rel=1e-9), metric
    assert runs.loc["EMATO-FM", "mpg_ke"] != pytest.approx(runs.loc["EMATO-FM", "mpg"], rel=1e-3), "the two metrics differ here"
    assert "mpg_ke" in (tmp_path / "frenet_improvement.md").read_text().splitlines()[0]
    metrics = pd.read_csv(tmp_path / "frenet_metrics.csv").set_index("algorithm")
    assert metrics.loc["EMATO-FM", "mpg_ke"] == pytest.approx(runs.loc["EMATO-FM", "mpg_ke"], rel=1e-9)

    fig = bars.draw_bars_frenet({t.name: t for t in frenet_tables(load_results(results))})
    fuel_axis = fig.axes[0]
    assert "mpg_ke" in fuel_axis.get_ylabel()
    heights = [bar.get_height() for bar in fuel_axis.patches]
    assert heights == pytest.approx([runs.loc["QF-M", "mpg_ke"], runs.loc["EMATO-FM", "mpg_ke"]], rel=1e-12)


@pytest.mark.parametrize(("select", "message"), [
    (["vehicle=bus"], "--select: vehicle: no run has vehicle=bus; the runs have truck"),
    (["colour=red"], "--select: colour: no column 'colour' in the results; the runs' labels are scenario, kind, vehicle, slope, "
                     "algorithm, cycle"),
    (["algorithm=EMATO-B", "kind=frenet"], "--select: no run has algorithm=EMATO-B and kind=frenet at once"),
    (["slope"], "--select: expected COLUMN=VALUE, got 'slope'"),
])
def test_a_selection_that_matches_nothing_is_an_input_error(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                            select: list[str], message: str) -> None:
    argv = ["report", str(results), "--out", str(tmp_path / "report")]
    for text in select:
        argv += ["--select", text]
    assert main(argv) == EXIT_INPUT
    assert message in capsys.readouterr().err
    assert not (tmp_path / "report").exists(), "nothing written"


def test_a_selection_names_values_as_the_results_hold_them(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``acc.d_min_m=30`` names the number 30.0; a kind the selection leaves out gets a note."""
    assert main(["report", str(results), "--out", str(tmp_path), "--select", "acc.d_min_m=30", "--select", "algorithm=EMATO-V"]) == 0
    printed = capsys.readouterr().out
    assert "figure timeseries_acc.png" in printed
    assert "note: no figure timeseries_frenet.png: no kind-frenet run with a timeseries has acc.d_min_m=30.0, algorithm=EMATO-V" in printed
