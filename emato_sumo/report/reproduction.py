"""The reproduction table: every number the paper prints, beside ours, with the reason for each gap.

The paper's values are reference data, transcribed once from the paper's source into
``paper_values.csv`` (columns ``table, label, row, column, value, unit``; ``label`` is the
``\\label`` of the table or section in the .tex). :func:`reproduction` puts beside each:

* ``ours``: the same number from the runs of the paper's study (``scenarios/paper_all.yaml``:
  the scenario :data:`STUDIES` names for its label), with the planner's fuel model;
* ``ours_hbefa4``: the same with SUMO's HBEFA4 fuel of the same motion, where the number is a
  fuel figure (mpg, mL, an mpg improvement);
* ``ours_improved``: the planner's number from the runs of ``scenarios/paper_ours.yaml``
  (scenario ``<name>_ours``: this project's improvements switched on), where present;
* ``deviation`` of ``ours`` from the paper (``deviation_unit``: ``pp`` for an improvement in %,
  ``%`` relative for mpg, fuel, jerk and time, ``m/s`` for a speed), the ``tolerance`` it is
  judged by, and ``reason``: ``within tolerance``, ``not run`` (no runs of that study in the
  folder), or the decisions of docs/method.md that explain the gap.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from emato_sumo.core.io import write_csv_atomic, write_text_atomic
from emato_sumo.report.tables import cross_model_table, pooled, weight_set

PAPER_VALUES_FILE = "paper_values.csv"
OURS_SUFFIX = "_ours"  # scenario names of paper_ours.yaml
STUDIES = {"tab:acc_results": "acc_combined", "tab:frenet_results": "paper_frenet", "tab:ablation": "ablation_hwfet",
           "sec:png": "png_900m", "sec:experiments": None}  # None: the EMATO runs of every study above
COLUMNS = ["table", "label", "row", "column", "unit", "paper", "ours", "ours_hbefa4", "ours_improved", "deviation",
           "deviation_unit", "tolerance", "reason"]

# Why a number is off, by (label, column); docs/method.md section 9 and docs/reproduce.md measure them.
REASONS = {
    ("tab:acc_results", None): "decisions 29, 7, 20: the Quintic's executed jerk is bounded; the leader prediction has N + 1 "
                               "samples and the targets sit at the NLP's last sample (not switchable; not measured one by one)",
    ("tab:frenet_results", None): "decisions 26, 5: the reference charged its quintics the fuel of forward differences of its "
                                  "table points in its chord parameter (55-68 % above the physical fuel); decision 10: failed "
                                  "EMATO-F solves fall back where the reference executed IPOPT's failed iterate; decisions 1, 16, "
                                  "17, 23, 25, 28 and the bodies' centres in the traffic tests (all but 16 switchable: reference:, "
                                  "measured in docs/reproduce.md 'Table III decomposed')",
    ("tab:ablation", "mean_sq_jerk"): "decisions 3, 8: the realised jerk, including the emergency opening of the 14.25 m start "
                                      "gap (mean_sq_jerk_opened leaves those seconds out)",
    ("tab:ablation", "avg_speed_mps"): "decision 10: a failed solve falls back (jerk weights: 42 per run) where the reference "
                                       "executed IPOPT's failed iterate",
    ("tab:ablation", "mpg"): "decision 10: a failed solve falls back where the reference executed IPOPT's failed iterate",
    ("sec:png", "fuel_ml"): "decisions 12, 2: EMATO's jerk bound 2 m/s^3 (the paper's figure) and the forward-Euler "
                            "accounting (its saving is within the discretisation error)",
    ("sec:png", "mpg vs CC"): "the paper's 1.16 % does not follow from its own 68.47 and 67.88 mL (0.87 %); decisions 12, 2",
    ("sec:experiments", None): "decision 17: the SQP (IPOPT only for the first solve and rescues), on another machine: not "
                               "comparable",
}
NOT_MEASURED = {("sec:experiments", "EMATO (Nvidia Xavier)"): "not measured: no Nvidia Xavier here"}


def paper_values() -> pd.DataFrame:
    """The paper's numbers (``paper_values.csv``), one row each."""
    with resources.files(__package__).joinpath(PAPER_VALUES_FILE).open() as handle:
        return pd.read_csv(handle, dtype={"table": str, "label": str, "row": str, "column": str, "unit": str, "value": float})


Cells = dict[tuple[str, str], tuple[float, float]]  # (row, column) -> (planner, HBEFA4)


def _improvement_cells(runs: pd.DataFrame, study: str) -> Cells:
    """``vehicle/slope`` x ``ALGORITHM vs BASELINE``: mpg improvements [%] under both fuel models."""
    tables = cross_model_table(runs)
    if not tables:
        return {}
    frame = tables[0].frame
    frame = frame[frame["study"] == study]
    return {(f"{r.vehicle}/{r.slope}", f"{r.algorithm} vs {r.baseline}"): (r.planner_mpg_improvement_pct, r.sumo_mpg_improvement_pct)
            for r in frame.itertuples()}


def _acc_cells(runs: pd.DataFrame) -> Cells:
    return _improvement_cells(runs, "acc")


def _frenet_cells(runs: pd.DataFrame) -> Cells:
    return _improvement_cells(runs, "frenet")


def _ablation_cells(runs: pd.DataFrame) -> Cells:
    """``weights/slope`` x average speed, mean jerk^2, mpg (HBEFA4: mpg only)."""
    if runs.empty:
        return {}
    runs = runs.assign(weight_set=weight_set(runs))
    planner = pooled(runs, ["weight_set", "slope"])
    sumo = pooled(runs, ["weight_set", "slope"], "sumo_fuel_ml")
    cells = {}
    for own, theirs in zip(planner.itertuples(), sumo.itertuples(), strict=True):
        row = f"{own.weight_set}/{own.slope}"
        cells[(row, "avg_speed_mps")] = (own.avg_speed_mps, np.nan)
        cells[(row, "mean_sq_jerk")] = (own.mean_sq_jerk, np.nan)
        cells[(row, "mpg")] = (own.mpg, theirs.mpg)
    return cells


def _png_cells(runs: pd.DataFrame) -> Cells:
    """``CC``, ``Quintic-E``, ``EMATO`` x fuel [mL]; EMATO's mpg improvement over CC [%]."""
    if runs.empty:
        return {}
    planner = pooled(runs, ["algorithm"]).set_index("algorithm")["fuel_ml"]
    sumo = pooled(runs, ["algorithm"], "sumo_fuel_ml").set_index("algorithm")["fuel_ml"]
    cells = {(a, "fuel_ml"): (planner[a], sumo[a]) for a in planner.index}
    for (_, column), value in _improvement_cells(runs, "png").items():
        if column == "EMATO vs CC":
            cells[("EMATO", "mpg vs CC")] = value
    return cells


def _solve_cells(runs: pd.DataFrame) -> Cells:
    """The median over the EMATO runs of their median solve time [ms] (the i7 row only)."""
    emato = runs[runs["algorithm"].astype(str).str.startswith("EMATO") & runs["solve_ms_median"].notna()]
    if emato.empty:
        return {}
    return {("EMATO (Intel i7)", "solve_ms"): (float(emato["solve_ms_median"].median()), np.nan)}


CELLS: dict[str, Callable[[pd.DataFrame], Cells]] = {
    "tab:acc_results": _acc_cells, "tab:frenet_results": _frenet_cells, "tab:ablation": _ablation_cells,
    "sec:png": _png_cells, "sec:experiments": _solve_cells,
}


def tolerance(label: str, row: str, column: str) -> tuple[float, str] | None:
    """The tolerance a number is judged by (value, unit of the deviation), ``None`` when it is
    not comparable. Improvements: 1 percentage point; Table IV: mpg 1.5 % (General, Holistic)
    or 3 % (Jerk, Efficiency), average speed 0.05 m/s, mean jerk^2 10 %; PnG fuel 0.5 %."""
    if label in ("tab:acc_results", "tab:frenet_results"):
        return 1.0, "pp"
    if label == "tab:ablation":
        if column == "mpg":
            return (3.0 if row.split("/")[0] in ("jerk", "efficiency") else 1.5), "%"
        return (0.05, "m/s") if column == "avg_speed_mps" else (10.0, "%")
    if label == "sec:png":
        return (0.5, "pp") if column == "mpg vs CC" else (0.5, "%")
    return None


def deviation(paper: float, ours: float, unit: str) -> tuple[float, str]:
    """How far ``ours`` is from ``paper``: the difference in percentage points for a value in
    %, in m/s for a speed, else relative [%]."""
    if unit == "%":
        return ours - paper, "pp"
    if unit == "m/s":
        return ours - paper, "m/s"
    return (ours / paper - 1.0) * 100.0, "%"


def _reason(label: str, row: str, column: str, ours: float, gap: float, limit: tuple[float, str] | None) -> str:
    if (label, row) in NOT_MEASURED:
        return NOT_MEASURED[(label, row)]
    if np.isnan(ours):
        return "not run"
    if limit is not None and abs(gap) <= limit[0] + 1e-12:
        return "within tolerance"
    return REASONS.get((label, column), REASONS.get((label, None), "not explained"))


def reproduction(results: pd.DataFrame) -> pd.DataFrame:
    """One row per number of the paper (:func:`paper_values`) with ours beside it (module docstring)."""
    paper = paper_values()
    studies = [name for name in STUDIES.values() if name is not None]
    ours, improved = {}, {}
    for label, cells in CELLS.items():
        names = [STUDIES[label]] if STUDIES[label] is not None else studies
        ours[label] = cells(_runs_of(results, names))
        improved[label] = cells(_runs_of(results, [n + OURS_SUFFIX for n in names]))
    rows = []
    for entry in paper.itertuples():
        key = (entry.row, entry.column)
        own, sumo = ours[entry.label].get(key, (np.nan, np.nan))
        better = improved[entry.label].get(key, (np.nan, np.nan))[0]
        gap, gap_unit = deviation(entry.value, own, entry.unit)
        limit = tolerance(entry.label, entry.row, entry.column)
        rows.append({"table": entry.table, "label": entry.label, "row": entry.row, "column": entry.column, "unit": entry.unit,
                     "paper": entry.value, "ours": own, "ours_hbefa4": sumo, "ours_improved": better, "deviation": gap,
                     "deviation_unit": gap_unit, "tolerance": "" if limit is None else f"±{limit[0]:g} {limit[1]}",
                     "reason": _reason(entry.label, entry.row, entry.column, own, gap, limit)})
    return pd.DataFrame(rows, columns=COLUMNS)


def _runs_of(results: pd.DataFrame, scenarios: list[str]) -> pd.DataFrame:
    """The runs of ``scenarios``, with the results' attributes (the sweep keys)."""
    runs = results[results["scenario"].isin(scenarios)].copy()
    runs.attrs = results.attrs
    return runs


def summary_lines(table: pd.DataFrame) -> list[str]:
    """Per paper table: rows, rows run, rows within tolerance, and the largest deviation."""
    lines = []
    for (name, label), group in table.groupby(["table", "label"], sort=False):
        run = group[group["ours"].notna()]
        within = (run["reason"] == "within tolerance").sum()
        line = f"{name} (`{label}`): {len(group)} numbers, {len(run)} run, {within} within tolerance"
        if not run.empty:
            worst = run.loc[run["deviation"].abs().idxmax()]
            line += f"; largest deviation {worst['deviation']:+.3g} {worst['deviation_unit']} ({worst['row']}, {worst['column']})"
        lines.append(line)
    return lines


def write(results: pd.DataFrame, out: Path) -> list[str]:
    """Write ``reproduction.csv`` and ``reproduction.md`` into ``out``; the summary lines (for
    the report's account and ``report.md``)."""
    # The package's table format; imported here because the package imports this module first.
    from emato_sumo.report import markdown

    table = reproduction(results)
    write_csv_atomic(table, out / "reproduction.csv")
    lines = summary_lines(table)
    shown = table.drop(columns=["label"])
    text = ("# Reproduction: every number of the paper beside ours\n\n"
            "`ours`: the paper's method (scenarios/paper_all.yaml) under the planner's fuel model; `ours_hbefa4`: the same "
            "motion under SUMO's HBEFA4 fuel; `ours_improved`: with this project's improvements (scenarios/paper_ours.yaml). "
            "Reasons cite docs/method.md's decisions.\n\n" + "".join(f"- {line}\n" for line in lines) + "\n" + markdown(shown))
    write_text_atomic(text, out / "reproduction.md")
    return [f"reproduction: {line}" for line in lines]
