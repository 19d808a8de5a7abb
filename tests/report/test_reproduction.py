"""The reproduction table: the paper's transcribed values against its .tex, and the table built
from a reduced run of the paper's own scenario files (real SUMO runs)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.cli.main import main
from emato_sumo.report.reproduction import STUDIES, deviation, paper_values, tolerance
from emato_sumo.study.studies import load_study
from emato_sumo.study.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]
PAPER_TEX = ROOT.parent / "shared" / "paper" / "emato_paper.tex"
ROWS_PER_LABEL = {"tab:acc_results": 18, "tab:frenet_results": 18, "tab:ablation": 36, "sec:png": 4, "sec:experiments": 2}


def test_paper_values_have_one_row_per_printed_number() -> None:
    values = paper_values()
    assert values.groupby("label", sort=False).size().to_dict() == ROWS_PER_LABEL
    assert set(values["label"]) == set(STUDIES)
    assert not values.duplicated(["label", "row", "column"]).any()
    assert values["value"].notna().all()
    ablation = values[values["label"] == "tab:ablation"]
    assert ablation.groupby("column").size().to_dict() == {"avg_speed_mps": 12, "mean_sq_jerk": 12, "mpg": 12}


def _tex_rows(tex: str, label: str) -> list[tuple[str, list[float]]]:
    """The body rows of the table labelled ``label``: (row name, numbers) per row."""
    start = tex.rindex(r"\begin{table}", 0, tex.index(rf"\label{{{label}}}"))
    body = tex[start : tex.index(r"\end{table}", start)]
    rows = []
    for line in body.splitlines():
        cells = [re.sub(r"\\textbf\{([^}]*)\}", r"\1", c).strip(" \\") for c in line.split("&")]
        numbers = [float(c) for c in cells if re.fullmatch(r"\d+\.\d+", c)]
        if numbers:
            rows.append((cells[1].lower(), numbers))
    return rows


@pytest.mark.skipif(not PAPER_TEX.is_file(), reason=f"the paper's source is not at {PAPER_TEX}")
def test_paper_values_equal_the_tex() -> None:
    """Every transcribed table cell, in order, is the .tex's; the text's PnG and solve-time numbers are in it."""
    tex = PAPER_TEX.read_text()
    values = paper_values()
    for label in ("tab:acc_results", "tab:frenet_results", "tab:ablation"):
        ours = values[values["label"] == label]
        rows = _tex_rows(tex, label)
        assert [v for _, numbers in rows for v in numbers] == ours["value"].tolist(), label
        per_row = len(rows[0][1])
        assert [name for name, _ in rows] == [r.split("/")[0] for r in ours["row"].iloc[::per_row]], label
    assert _tex_rows(tex, "tab:acc_results")[0] == ("truck", [7.02, 35.11, 49.97])
    assert _tex_rows(tex, "tab:ablation")[-1] == ("holistic", [22.17, 0.02382, 13.53])
    for text in ("68.47~mL", "at 67.88 mL", "consumes 68.67~mL", r"1.16\% efficiency", "is 0.0104s", "is 0.0396s"):
        assert text in tex, text


def _study(folder: Path) -> Path:
    """A reduced paper_all.yaml over the shipped scenario files: short runs, fewer sweep values."""
    scenarios = ROOT / "scenarios"
    entries = {
        "png_900m.yaml": ["stop.distance_m=300"],
        "ablation_hwfet.yaml": ["stop.time_s=4", "sweep.weights=[jerk,holistic]", "sweep.slope=[flat]"],
        "acc_combined.yaml": ["cycle=HWFET", "stop.time_s=4", "sweep.vehicle=[truck]", "sweep.slope=[flat]",
                              "sweep.algorithm=[Quintic,EMATO-R]"],
        "paper_frenet.yaml": ["stop.distance_m=30", "sweep.vehicle=[truck]", "sweep.slope=[flat]", "sweep.algorithm=[QF-V,EMATO-FV]"],
    }
    lines = [f"  - file: {scenarios / name}\n    set: [{', '.join(repr(s) for s in sets)}]\n" for name, sets in entries.items()]
    ours = ["name=ablation_hwfet_ours", "acc.opening_decel_mps2=0.5", "acc.elastic_end=true", *entries["ablation_hwfet.yaml"]]
    lines.append(f"  - file: {scenarios / 'ablation_hwfet.yaml'}\n    set: [{', '.join(repr(s) for s in ours)}]\n")
    path = folder / "reduced.yaml"
    path.write_text("studies:\n" + "".join(lines))
    return path


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> tuple[Path, pd.DataFrame]:
    folder = tmp_path_factory.mktemp("reproduction")
    results = folder / "results"
    run_sweep(load_study(_study(folder)), results, jobs=2).raise_failures()
    assert main(["report", str(results), "--out", str(folder / "report")]) == 0
    return results, pd.read_csv(folder / "report" / "reproduction.csv")


def _summary(results: Path, scenario: str) -> pd.DataFrame:
    return pd.read_csv(results / scenario / "summary.csv")


def _cell(table: pd.DataFrame, label: str, row: str, column: str) -> pd.Series:
    match = table[(table["label"] == label) & (table["row"] == row) & (table["column"] == column)]
    assert len(match) == 1
    return match.iloc[0]


@pytest.mark.sumo
@pytest.mark.slow
def test_reproduction_of_a_reduced_paper_run(report: tuple[Path, pd.DataFrame]) -> None:
    results, table = report
    assert table.groupby("label", sort=False).size().to_dict() == ROWS_PER_LABEL
    # ACC, truck, flat: EMATO-R over Quintic from the two runs' own mpg (one cycle: the summary's).
    acc = _summary(results, "acc_combined").set_index("algorithm")
    cell = _cell(table, "tab:acc_results", "truck/flat", "EMATO-R vs Quintic")
    expected = (acc.loc["EMATO-R", "mpg"] / acc.loc["Quintic", "mpg"] - 1) * 100
    assert cell["ours"] == pytest.approx(expected, rel=1e-9)
    assert cell["ours_hbefa4"] == pytest.approx((acc.loc["EMATO-R", "sumo_mpg"] / acc.loc["Quintic", "sumo_mpg"] - 1) * 100, rel=1e-9)
    assert cell["deviation"] == pytest.approx(expected - 35.11, rel=1e-9) and cell["deviation_unit"] == "pp"
    assert _cell(table, "tab:acc_results", "truck/flat", "EMATO-B vs Quintic")["reason"] == "not run"
    assert _cell(table, "tab:acc_results", "sedan/steep", "EMATO-V vs Quintic")["reason"] == "not run"
    # Table IV: the jerk/flat run's mpg, relative deviation; our improvements' run beside it.
    ablation = _summary(results, "ablation_hwfet").set_index("weights")
    improved = _summary(results, "ablation_hwfet_ours").set_index("weights")
    cell = _cell(table, "tab:ablation", "jerk/flat", "mpg")
    assert cell["ours"] == pytest.approx(ablation.loc["jerk", "mpg"], rel=1e-9)
    assert cell["ours_hbefa4"] == pytest.approx(ablation.loc["jerk", "sumo_mpg"], rel=1e-9)
    assert cell["ours_improved"] == pytest.approx(improved.loc["jerk", "mpg"], rel=1e-9)
    assert cell["ours_improved"] != pytest.approx(cell["ours"], rel=1e-6)  # the gentle opening changes the first 4 s
    assert cell["deviation"] == pytest.approx((ablation.loc["jerk", "mpg"] / 13.37 - 1) * 100, rel=1e-9)
    assert cell["tolerance"] == "±3 %"
    speed = _cell(table, "tab:ablation", "holistic/flat", "avg_speed_mps")
    assert speed["deviation"] == pytest.approx(ablation.loc["holistic", "avg_speed_mps"] - 22.15, abs=1e-12)
    assert speed["deviation_unit"] == "m/s" and np.isnan(speed["ours_hbefa4"])
    assert _cell(table, "tab:ablation", "general/steep", "mpg")["reason"] == "not run"
    # PnG: CC's fuel [mL] and EMATO's mpg over CC.
    png = _summary(results, "png_900m").set_index("algorithm")
    cc = _cell(table, "sec:png", "CC", "fuel_ml")
    assert cc["ours"] == pytest.approx(png.loc["CC", "fuel_ml"], rel=1e-9)
    assert cc["deviation"] == pytest.approx((png.loc["CC", "fuel_ml"] / 68.47 - 1) * 100, rel=1e-9)
    assert _cell(table, "sec:png", "EMATO", "mpg vs CC")["ours"] == pytest.approx(
        (png.loc["EMATO", "mpg"] / png.loc["CC", "mpg"] - 1) * 100, rel=1e-9)
    # Highway and solve time: run, not comparable or not measured.
    assert not np.isnan(_cell(table, "tab:frenet_results", "truck/flat", "EMATO-FV vs QF-V")["ours"])
    assert _cell(table, "sec:experiments", "EMATO (Intel i7)", "solve_ms")["reason"].startswith("decision 17")
    assert _cell(table, "sec:experiments", "EMATO (Nvidia Xavier)", "solve_ms")["reason"].startswith("not measured")
    # The verdict is the stated tolerance: within it exactly when |deviation| is at most it.
    judged = table[table["ours"].notna() & table["tolerance"].notna()]
    limit = judged["tolerance"].str.extract(r"±([0-9.]+) (\S+)")
    assert (limit[1] == judged["deviation_unit"]).all()
    np.testing.assert_array_equal(judged["reason"] == "within tolerance", judged["deviation"].abs() <= limit[0].astype(float))
    assert len(judged) == 1 + 1 + 6 + 4  # the cells run (acc, frenet, ablation, png); the solve time has no tolerance


def test_tolerances_and_deviations_follow_the_stated_rules() -> None:
    assert tolerance("tab:ablation", "jerk/steep", "mpg") == (3.0, "%")
    assert tolerance("tab:ablation", "efficiency/flat", "mpg") == (3.0, "%")
    assert tolerance("tab:ablation", "general/flat", "mpg") == (1.5, "%")
    assert tolerance("tab:ablation", "holistic/steep", "avg_speed_mps") == (0.05, "m/s")
    assert tolerance("tab:acc_results", "truck/flat", "EMATO-R vs Quintic") == (1.0, "pp")
    assert tolerance("sec:experiments", "EMATO (Intel i7)", "solve_ms") is None
    assert deviation(35.11, 36.11, "%") == (pytest.approx(1.0), "pp")
    assert deviation(22.15, 22.10, "m/s") == (pytest.approx(-0.05), "m/s")
    assert deviation(13.37, 13.66, "mpg") == (pytest.approx(2.1690351533), "%")


@pytest.mark.sumo
@pytest.mark.slow
def test_reproduction_markdown_lists_every_row(report: tuple[Path, pd.DataFrame], tmp_path: Path) -> None:
    results, table = report
    out = tmp_path / "again"
    assert main(["report", str(results), "--out", str(out)]) == 0
    text = (out / "reproduction.md").read_text()
    assert text.count("\n|") == len(table) + 2
    assert "Table IV (`tab:ablation`): 36 numbers, 6 run" in text
    pd.testing.assert_frame_equal(pd.read_csv(out / "reproduction.csv"), table)
