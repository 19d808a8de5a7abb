"""The console table: its width on the shipped scenarios, its columns and formats, the notes under it."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from emato_sumo.cli import console
from emato_sumo.cli.main import main
from emato_sumo.core.config import read_yaml
from emato_sumo.metrics.records import SUMMARY_COLUMNS
from emato_sumo.study import scenario
from emato_sumo.study.studies import STUDY_KEY
from emato_sumo.study.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.stem for p in (ROOT / "scenarios").glob("*.yaml") if STUDY_KEY not in read_yaml(p))  # study files list these
HEADER = ["distance", "time", "fuel", "fuel", "mpg", "speed", "RMS", "jerk", "gap", "collisions", "fallbacks"]
UNITS = ["m", "s", "mL", "SUMO", "mL", "m/s", "m/s^3", "min", "m"]


def short_run(name: str, out: Path) -> tuple[pd.DataFrame, scenario.ScenarioFile]:
    """A shipped scenario, every run of its sweep, cut to 0.3 s (one cycle for the seven-cycle study)."""
    overrides = ["stop.time_s=0.3", "output.timeseries=false"] + (["cycle=HWFET"] if name == "acc_combined" else [])
    loaded = scenario.load(ROOT / "scenarios" / f"{name}.yaml", overrides)
    return run_sweep(loaded, out, jobs=1).raise_failures().summary, loaded


@pytest.fixture(scope="module")
def png_summary(tmp_path_factory) -> pd.DataFrame:
    """Two real 150 m cruise runs (no leader: no gap)."""
    path = tmp_path_factory.mktemp("png") / "cruise.yaml"
    path.write_text("kind: png\nvehicle: sedan\nstop: {distance_m: 150}\nsweep: {algorithm: [CC, Quintic-E]}\n")
    return run_sweep(scenario.load(path), path.parent / "results", jobs=1).raise_failures().summary


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_the_table_of_every_shipped_scenario_fits_100_columns(tmp_path: Path, name: str) -> None:
    summary, loaded = short_run(name, tmp_path)
    text = console.table(summary, list(loaded.base.sweep))
    lines = text.splitlines()
    assert max(map(len, lines)) <= console.TABLE_WIDTH, text
    header = next(i for i, line in enumerate(lines) if line.split()[-2:] == ["collisions", "fallbacks"])
    has_gap = name not in ("png_900m", "penetration_highway")  # cruising alone, the stream's first vehicle alone in 0.3 s: no gap
    expected = HEADER if has_gap else [h for h in HEADER if h != "gap"]
    assert lines[header].split()[-len(expected):] == expected
    units = (UNITS if has_gap else UNITS[:-2])
    if console.unequal_groups(summary, list(loaded.base.sweep)):  # 0.3 s runs may end apart: mpg_ke in place of mpg
        units = [*units[:5], "ke", *units[5:]]
    assert lines[header + 1].split() == units
    rows = lines[header + 2:]
    assert "nan" not in text.lower()
    for run in loaded.runs:  # every run's labels are shown: in its row, a heading or the line above the table
        for value in run.sweep_values.values():
            assert str(value) in text
    data_rows = [line for line in rows if "=" not in line]
    assert len(data_rows) == len(summary)
    assert all(len(row.split()) == len(data_rows[0].split()) for row in data_rows)


@pytest.mark.sumo
def test_columns_that_do_not_apply_are_left_out_and_each_has_one_format(png_summary: pd.DataFrame) -> None:
    lines = console.table(png_summary).splitlines()
    assert lines[0].split() == ["algorithm", "distance", "time", "fuel", "fuel", "mpg", "speed", "RMS", "jerk", "collisions", "fallbacks"]
    cc = lines[2].split()
    row = png_summary.iloc[0]
    assert cc == ["CC", f"{row.distance_m:.1f}", f"{row.duration_s:.1f}", f"{row.fuel_ml:.1f}", f"{row.sumo_fuel_ml:.1f}",
                  f"{row.mpg:.2f}", f"{row.avg_speed_mps:.2f}", f"{row.rms_jerk:.3f}", "0", "0"]
    assert max(map(len, lines)) <= console.TABLE_WIDTH


@pytest.mark.sumo
def test_no_mpg_without_distance(png_summary: pd.DataFrame) -> None:
    standing = png_summary.assign(distance_m=[2e-10, 150.0], mpg=[3e-9, 40.0], mpg_ke=[3e-9, 40.0])  # unequal: mpg_ke shown
    rows = [line.split() for line in console.table(standing).splitlines()[2:]]
    assert rows[0][5] == console.MISSING and rows[1][5] == "40.00"
    assert "mpg" not in console.table(standing.iloc[:1]).splitlines()[0]  # a column with no value at all is left out


@pytest.mark.sumo
def test_notes_explain_collisions_and_many_fallbacks(png_summary: pd.DataFrame) -> None:
    dt = {run_id: 0.1 for run_id in png_summary["run_id"]}
    assert console.notes(png_summary, ["algorithm"], dt) == []
    highway = png_summary.assign(kind="frenet", collisions=[3, 0], overlap_steps=[0, 0], n_fallbacks=[0, 30])
    notes = console.notes(highway, ["algorithm"], dt)
    assert len(notes) == 2 and all(len(line) <= console.TABLE_WIDTH for note in notes for line in note.splitlines())
    text = " ".join(" ".join(note.split()) for note in notes)
    steps = png_summary["duration_s"].iloc[1] / 0.1
    assert "collisions (CC: 3) are SUMO's reports" in text and "every report is SUMO's alone" in text
    assert f"fallbacks (Quintic-E: 30 of {steps:.0f} steps, {3000 / steps:.1f} %)" in text
    overlapping = highway.assign(overlap_steps=[4, 0])
    assert "the bodies really overlapped in 4 steps" in " ".join(console.notes(overlapping, ["algorithm"], dt)[0].split())
    many = pd.concat([highway.assign(run_id=highway["run_id"] + f"-{i}") for i in range(2)], ignore_index=True)
    many = many.assign(collisions=[3, 0, 5, 0], n_fallbacks=[30, 30, 60, 60])
    grouped = " ".join(" ".join(note.split()) for note in console.notes(many, ["algorithm"], dict.fromkeys(many["run_id"], 0.1)))
    assert f"Quintic-E: 2 runs, {3000 / steps:.1f} to {6000 / steps:.1f} % of their steps)" in grouped and "fallbacks (CC: 2 runs, " in grouped
    assert "collisions (CC: 3; CC: 5)" in grouped  # up to three runs are named one by one
    following = highway.assign(kind="acc", n_fallbacks=0)
    assert "fell below the leader's length" in " ".join(" ".join(console.notes(following, ["algorithm"], dt)).split())


@pytest.mark.sumo
def test_wide_shows_every_summary_column_under_its_csv_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "cruise.yaml"
    path.write_text("kind: png\nstop: {distance_m: 100}\nalgorithm: CC\n")
    assert main([str(path), "--out", str(tmp_path), "--wide"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == list(SUMMARY_COLUMNS)
    assert out.splitlines()[-1] == f"results: {tmp_path / 'cruise'}/"
    assert main([str(path), "--out", str(tmp_path)]) == 0
    default = capsys.readouterr().out.splitlines()
    assert default[0].split()[:3] == ["algorithm", "distance", "time"] and max(map(len, default[:-1])) <= console.TABLE_WIDTH


@pytest.mark.sumo
def test_an_ego_sumo_drives_has_no_fallbacks_to_show(tmp_path: Path) -> None:
    path = tmp_path / "reference.yaml"
    path.write_text("kind: png\nvehicle: sedan\nstop: {distance_m: 150}\nsweep: {algorithm: [CC, SUMO]}\n")
    summary = run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures().summary
    lines = console.table(summary).splitlines()
    assert lines[0].split()[-1] == "fallbacks"
    cc, sumo = (line.split() for line in lines[2:])
    assert (cc[0], cc[-1]) == ("CC", "0") and (sumo[0], sumo[-1]) == ("SUMO", console.MISSING)
    assert "fallbacks" not in console.table(summary.iloc[1:]).splitlines()[0]  # SUMO alone: the column does not apply


def test_truncated_runs_and_unequal_end_states_are_noted_and_compared_on_mpg_ke(png_summary: pd.DataFrame) -> None:
    """The runs of the issue's example: over 60 s of HWFET one drives 944 m and ends slower than
    the other's 973 m; the table shows mpg_ke in place of mpg and the notes say why."""
    dt = {run_id: 0.1 for run_id in png_summary["run_id"]}
    equal = console.table(png_summary, ["algorithm"])
    assert equal.splitlines()[1].split()[:4] == ["m", "s", "mL", "SUMO"] and " ke " not in equal  # equal runs: plain mpg
    assert console.notes(png_summary, ["algorithm"], dt) == []
    apart = png_summary.assign(kind="acc", truncated=True, duration_s=60.0, distance_m=[973.1, 944.2], end_speed_mps=[22.3, 20.1],
                               mpg_ke=[17.5, 16.25])
    lines = console.table(apart, ["algorithm"]).splitlines()
    assert lines[0].split()[5] == "mpg" and lines[1].split()[5] == "ke"
    assert [line.split()[5] for line in lines[2:]] == ["17.50", "16.25"]
    text = [" ".join(note.split()) for note in console.notes(apart, ["algorithm"], dt)]
    assert text[0].startswith("note: truncated runs (CC: 973.1 m in 60.0 s; Quintic-E: 944.2 m in 60.0 s): stop.time_s (in car "
                              "following it applies to each drive cycle)")
    assert text[1].startswith("note: unequal end states (944.2 to 973.1 m, end speed 20.10 to 22.30 m/s): the runs compared here end more than 1 % apart")
    assert "the table shows mpg_ke instead of mpg" in text[1]
    close = apart.assign(truncated=False, distance_m=[1000.0, 1009.0], end_speed_mps=[20.0, 20.15])  # within 1 %
    assert console.notes(close, ["algorithm"], dt) == [] and console.unequal_groups(close, ["algorithm"]) == []
    grouped = pd.concat([apart.assign(vehicle="truck"), close.assign(vehicle="sedan")], ignore_index=True)
    assert [label for label, _ in console.unequal_groups(grouped, ["vehicle", "algorithm"])] == ["vehicle=truck"]
