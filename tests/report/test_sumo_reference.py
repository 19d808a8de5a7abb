"""SUMO's own driver (algorithm SUMO) in the report's tables: a reference row, never asked for."""

from __future__ import annotations

import pytest

from emato_sumo.analysis import load_results
from emato_sumo.metrics.records import mpg
from emato_sumo.report.tables import all_tables
from emato_sumo.study.studies import load_study
from emato_sumo.study.sweep import run_sweep

pytestmark = pytest.mark.sumo

STUDIES = {
    "acc_ref.yaml": "kind: acc\nvehicle: truck\nslope: flat\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\nstop: {{time_s: 8}}\n"
                    "sweep:\n  algorithm: [Quintic, EMATO-R, SUMO]\n",
    "png_ref.yaml": "kind: png\nvehicle: truck\nslope: flat\nstop: {{distance_m: 160}}\nsweep:\n  algorithm: [CC, Quintic-E, SUMO]\n",
}


@pytest.fixture(scope="module")
def tables(tmp_path_factory, wave_cycle):
    folder = tmp_path_factory.mktemp("reference")
    for name, text in STUDIES.items():
        (folder / name).write_text(text.format(cycle=wave_cycle))
    (folder / "all.yaml").write_text("studies: [" + ", ".join(STUDIES) + "]\n")
    run_sweep(load_study(folder / "all.yaml"), folder / "results", jobs=1).raise_failures()
    results = load_results(folder / "results")
    return results, {table.name: table for table in all_tables(results)}


def test_the_sumo_driver_is_a_row_beside_the_baselines(tables) -> None:
    results, by_name = tables
    for scenario, name, compared in (("acc_ref", "acc_metrics", ["Quintic", "EMATO-R"]), ("png_ref", "png", ["CC", "Quintic-E"])):
        runs = results[results["scenario"] == scenario].set_index("algorithm")
        frame = by_name[name].frame.set_index("algorithm")
        assert list(frame.index) == [*compared, "SUMO"], name
        expected = mpg(runs.loc["SUMO", "distance_m"], runs.loc["SUMO", "fuel_ml"])
        assert frame.loc["SUMO", "mpg"] == pytest.approx(expected, rel=1e-12)
        assert not any("SUMO" in note for note in by_name[name].lacking)  # a reference: no table asks for it
    improvement = by_name["acc_improvement"].frame.iloc[0]
    runs = results[results["scenario"] == "acc_ref"].set_index("algorithm")
    assert improvement["mpg SUMO"] == pytest.approx(mpg(runs.loc["SUMO", "distance_m"], runs.loc["SUMO", "fuel_ml"]), rel=1e-12)
    png = by_name["png"].frame.set_index("algorithm")
    assert png.loc["SUMO", "fuel_saving_vs_CC_pct"] == pytest.approx((1 - png.loc["SUMO", "fuel_ml"] / png.loc["CC", "fuel_ml"]) * 100)
    assert not any(column.startswith("SUMO vs") for column in by_name["cross_model"].frame.columns)  # SUMO has no baseline
