"""The paper's tables from a :func:`~emato_sumo.analysis.load_results` frame.

Every table compares runs of one scenario (sweep) that differ only in the compared value
(algorithm or weight set); a comparison table needs a scenario holding a baseline and an
algorithm paired with it (:func:`requirement`). Rows are vehicle x slope plus any other
swept key; runs that differ only in their drive cycle (a swept ``cycle``) and the egos of a
run are pooled as the paper pools its cycles: total distance / total fuel for mpg, total
distance / total duration for the average speed, the pooled mean of jerk^2 over every
recorded sample for the jerk. Within a row every compared value is pooled over the same
cycles and egos: over those all of them have when some lack one (a missing or failed run),
and the row is left out when they have none in common; the table's notes say which
(:func:`common_units`). Each metric can be computed with the planner's fuel model
(``fuel_ml``) or SUMO's emission model (``sumo_fuel_ml``), which gives the cross-model
table. The highway (Frenet) tables compare on ``mpg_ke`` (equal start and end speed, the
docs/usage.md's metric for highway runs) beside ``mpg``.
Runs of algorithm ``SUMO`` (SUMO's own driver) join the ACC, Frenet and PnG tables' rows and
metric columns as a reference, without being asked for (no table lacks them, no improvement
is computed against them).

One sign convention (:data:`SIGN_CONVENTION`): an mpg improvement and a fuel saving are
positive when the compared algorithm uses less fuel than its baseline. The CSV files keep
the column names and every digit; :func:`column_format` gives the Markdown tables' headers
(units in words) and a fixed number of decimals per column.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from emato_sumo.kinds import KINDS
from emato_sumo.kinds.drivers import SUMO_ALGORITHM
from emato_sumo.metrics.records import mpg

ACC_BASELINE = "Quintic"  # the paper's baselines
PNG_BASELINE = "CC"
ACC_EMATO = tuple(name for name in KINDS["acc"].algorithms if name.startswith("EMATO-"))
FRENET_PAIRS = {name: name.replace("EMATO-F", "QF-", 1) for name in KINDS["frenet"].algorithms if name.startswith("EMATO-F")}
PNG_ALGORITHMS = tuple(name for name in KINDS["png"].algorithms if name != SUMO_ALGORITHM)
PNG_PAIRS = {name: PNG_BASELINE for name in PNG_ALGORITHMS if name != PNG_BASELINE}
ACC_PAIRS = {name: ACC_BASELINE for name in ACC_EMATO}
COMPARISONS = {"acc": ACC_PAIRS, "frenet": FRENET_PAIRS, "png": PNG_PAIRS}  # kind -> the pairs its tables compare
ROW_KEYS = ("vehicle", "slope")
POOLED = ("cycle", "vehicle_id")  # summed over: a swept drive cycle, the egos of a run
FUEL_MODELS = {"planner": "fuel_ml", "sumo": "sumo_fuel_ml"}
HIGHWAY_METRIC = "mpg_ke"  # the highway runs' fuel economy at equal start and end speed (docs/usage.md: compare highway runs on it)
NOT_SWEPT = "-"  # a row key that another scenario of the same table sweeps


@dataclass
class Table:
    """A finished table: its file stem, title, rows, and the runs it lacks (no rows: why it was left out)."""

    name: str
    title: str
    frame: pd.DataFrame
    lacking: list[str] = field(default_factory=list)


def _left_out(names: Sequence[str], notes: list[str]) -> list[Table]:
    """Tables ``names`` without rows, carrying why they were left out (``notes``); none without notes."""
    return [Table(name, "", pd.DataFrame(), notes) for name in names] if notes else []


def _swept(runs: pd.DataFrame) -> list[str]:
    """The sweep keys whose values vary among ``runs``."""
    return [k for k in runs.attrs.get("sweep_keys", []) if k in runs.columns and runs[k].nunique(dropna=False) > 1]


def requirement(kind: str, pairs: dict[str, str]) -> str:
    """What a comparison of ``kind`` needs (the rule :func:`comparison` applies), in words."""
    baselines = list(dict.fromkeys(pairs.values()))
    if len(baselines) == 1:
        return f"kind-{kind} runs of {baselines[0]} and at least one of {', '.join(pairs)} in one scenario"
    named = [f"{baseline} and {algorithm}" for algorithm, baseline in pairs.items()]
    return f"kind-{kind} runs of one of the pairs {', '.join(named[:-1])} or {named[-1]} in one scenario"


def row_keys(runs: pd.DataFrame, compared: str) -> list[str]:
    """``scenario``, vehicle, slope and any other swept key except ``compared`` and the pooled ones."""
    extra = [k for k in _swept(runs) if k not in (*ROW_KEYS, compared, *POOLED) and not k.startswith(compared + ".")]
    return ["scenario", *ROW_KEYS, *extra]


def pooled(runs: pd.DataFrame, keys: Sequence[str], fuel: str = "fuel_ml") -> pd.DataFrame:
    """Totals per group of ``keys``: distance, duration, fuel (column ``fuel``), mpg, the fuel
    and mpg at equal start and end speed (``fuel_ke_ml``, ``mpg_ke``: the planner's model),
    average speed, pooled mean jerk^2 and RMS jerk [m/s^3] and the number of runs."""
    runs = runs.assign(_samples=runs["duration_s"] / runs["dt_s"])  # steps: the duration covers every step
    rows = []
    for key, group in runs.groupby(list(keys), observed=True, sort=False):
        distance, duration, used, used_ke = (group[c].sum() for c in ("distance_m", "duration_s", fuel, "fuel_ke_ml"))
        mean_sq = float(np.average(group["mean_sq_jerk"], weights=group["_samples"]))
        rows.append({**dict(zip(keys, key if isinstance(key, tuple) else (key,))), "runs": group["run_id"].nunique(),
                     "distance_m": distance, "duration_s": duration, "fuel_ml": used, "mpg": mpg(distance, used),
                     "fuel_ke_ml": used_ke, "mpg_ke": mpg(distance, used_ke),
                     "avg_speed_mps": distance / duration if duration > 0 else np.nan, "mean_sq_jerk": mean_sq,
                     "rms_jerk_mps3": np.sqrt(mean_sq)})
    return pd.DataFrame(rows)


def _describe(row: pd.Series, keys: Sequence[str]) -> str:
    return ", ".join(f"{k}={row[k]}" for k in keys)


def _lacking(totals: pd.DataFrame, keys: Sequence[str], compared: str, expected: Sequence[str]) -> list[str]:
    """Rows (every combination of the row keys' values within a scenario) that miss one of ``expected``."""
    notes = []
    for scenario, group in totals.groupby("scenario", observed=True, sort=False):
        others = [k for k in keys if k != "scenario"]
        combos = pd.MultiIndex.from_product([list(dict.fromkeys(group[k])) for k in others], names=others).to_frame(index=False)
        for _, combo in combos.iterrows():
            match = group
            for k in others:
                match = match[match[k] == combo[k]]
            missing = [a for a in expected if a not in set(match[compared])]
            if missing:
                notes.append(f"{scenario}: {_describe(combo, others)} lacks {', '.join(missing)}")
    return notes


def _units(runs: pd.DataFrame) -> pd.Series:
    """Each row's pooled unit in words: its cycle and ego (``cycle=HWFET, ego=ego``), naming
    only those of the two that vary among ``runs``."""
    present = runs[list(POOLED)].astype(object).fillna(NOT_SWEPT).astype(str)
    varying = [k for k in POOLED if present[k].nunique() > 1] or list(POOLED)
    names = {"cycle": "cycle", "vehicle_id": "ego"}
    return present[varying].apply(lambda row: ", ".join(f"{names[k]}={row[k]}" for k in varying), axis=1)


def common_units(runs: pd.DataFrame, keys: Sequence[str], compared: str) -> tuple[pd.DataFrame, list[str]]:
    """The rows of ``runs`` (one per ego and cycle of a run) whose cycle and ego every value of
    ``compared`` in the same table row (``keys``) has, so that each is pooled over the same
    ones, and a note per table row where that left rows out (naming what each value lacks), or
    where nothing is common and the whole table row is left out."""
    units = _units(runs)
    kept, notes = [], []
    for key, group in runs.groupby(list(keys), observed=True, sort=False):
        unit = units[group.index]
        have = {value: set(unit[group[compared] == value]) for value in dict.fromkeys(group[compared])}
        every, common = set().union(*have.values()), set.intersection(*have.values())
        if common == every:
            kept.append(group)
            continue
        row = dict(zip(keys, key))
        where = f"{row.get('scenario', '')}: {', '.join(f'{k}={v}' for k, v in row.items() if k != 'scenario')}"
        lacks = "; ".join(f"{value} lacks {', '.join(u for u in dict.fromkeys(unit) if u not in own)}"
                          for value, own in have.items() if own != every)
        if common:
            kept.append(group[unit.isin(common)])
            shared = ", ".join(u for u in dict.fromkeys(unit) if u in common)
            notes.append(f"{where} pooled over {shared} only, the ones every {compared} has ({lacks})")
        else:
            notes.append(f"{where} left out: no cycle and ego that every {compared} has ({lacks})")
    return (pd.concat(kept) if kept else runs.iloc[:0]), notes


def comparison(results: pd.DataFrame, kind: str, pairs: dict[str, str], fuel: str) -> tuple[pd.DataFrame, list[str], list[str]]:
    """Pooled totals per row and algorithm of the ``kind`` scenarios that hold a baseline and
    an algorithm paired with it in ``pairs`` (:func:`requirement`), with the reference ``SUMO``
    runs of those scenarios, the row keys (the union
    over those scenarios) and the notes of :func:`common_units`."""
    algorithms = list(dict.fromkeys([*pairs.values(), *pairs]))
    runs = results[(results["kind"] == kind) & results["algorithm"].isin((*algorithms, SUMO_ALGORITHM))]
    keep = [s for s, g in runs.groupby("scenario", observed=True) if any({a, b} <= set(g["algorithm"]) for a, b in pairs.items())]
    runs = runs[runs["scenario"].isin(keep)]
    frames, keys, notes = [], {}, []
    for _, group in runs.groupby("scenario", observed=True, sort=False):
        group.attrs = results.attrs
        own = row_keys(group, "algorithm")
        group, left_out = common_units(group, own, "algorithm")
        notes += left_out
        if not group.empty:
            keys.update(dict.fromkeys(own))
            frames.append(pooled(group, [*own, "algorithm"], fuel))
    if not frames:
        return pd.DataFrame(), [], notes
    totals = pd.concat(frames, ignore_index=True)
    for k in keys:
        totals[k] = totals[k].astype(object).fillna(NOT_SWEPT) if k in totals.columns else NOT_SWEPT
    return totals, list(keys), notes


def _improvements(totals: pd.DataFrame, keys: Sequence[str], pairs: dict[str, str], metrics: Sequence[str] = ("mpg",)) -> pd.DataFrame:
    """Per row and metric (``mpg``, ``mpg_ke``): the metric of every algorithm and
    ``(metric / metric of its baseline - 1) * 100`` per pair, in column ``A vs B %`` (one
    metric) or ``A vs B % (metric)`` (several)."""
    order = list(dict.fromkeys([*pairs.values(), *pairs, SUMO_ALGORITHM]))
    frames = []
    for metric in metrics:
        wide = totals.set_index([*keys, "algorithm"])[metric].unstack("algorithm")
        wide = wide[[a for a in order if a in wide.columns]]
        wide.columns = [f"{metric} {a}" for a in wide.columns]
        for algorithm, baseline in pairs.items():
            if f"{metric} {algorithm}" in wide and f"{metric} {baseline}" in wide:
                name = f"{algorithm} vs {baseline} %" + (f" ({metric})" if len(metrics) > 1 else "")
                wide[name] = (wide[f"{metric} {algorithm}"] / wide[f"{metric} {baseline}"] - 1.0) * 100.0
        frames.append(wide)
    rows = totals[keys].drop_duplicates()  # the rows in the order the runs came
    return rows.merge(pd.concat(frames, axis=1).reset_index(), on=keys, how="left").dropna(axis=1, how="all")


def _metrics(totals: pd.DataFrame, keys: Sequence[str], fuel_economy: Sequence[str] = ("mpg",)) -> pd.DataFrame:
    return totals[[*keys, "algorithm", "runs", "avg_speed_mps", "rms_jerk_mps3", *fuel_economy, "fuel_ml", "distance_m", "duration_s"]]


def acc_tables(results: pd.DataFrame) -> list[Table]:
    """Table III: mpg % of EMATO-B/R/V over Quintic per vehicle x slope, and each algorithm's
    average speed, RMS jerk and mpg (paper Fig. 6A-C)."""
    totals, keys, notes = comparison(results, "acc", ACC_PAIRS, "fuel_ml")
    if totals.empty:
        return _left_out(("acc_improvement", "acc_metrics"), notes)
    lacking = _lacking(totals, keys, "algorithm", (ACC_BASELINE, *ACC_EMATO)) + notes
    return [Table("acc_improvement", "ACC: mpg improvement of EMATO over Quintic (all cycles pooled)",
                  _improvements(totals, keys, ACC_PAIRS), lacking),
            Table("acc_metrics", "ACC: average speed, RMS jerk and mpg per algorithm (all cycles pooled)", _metrics(totals, keys), lacking)]


def frenet_tables(results: pd.DataFrame) -> list[Table]:
    """Table V: the improvement of EMATO-FV/FM/FE over QF-V/M/E per vehicle x slope in
    ``mpg_ke`` (equal start and end speed) and in ``mpg``, and each algorithm's average speed
    (along s), RMS jerk, mpg_ke and mpg (paper Fig. 6D-F)."""
    totals, keys, notes = comparison(results, "frenet", FRENET_PAIRS, "fuel_ml")
    if totals.empty:
        return _left_out(("frenet_improvement", "frenet_metrics"), notes)
    lacking = _lacking(totals, keys, "algorithm", (*FRENET_PAIRS.values(), *FRENET_PAIRS)) + notes
    both = (HIGHWAY_METRIC, "mpg")
    return [Table("frenet_improvement", f"Frenet: improvement of EMATO-F over its quintic in {HIGHWAY_METRIC} (at equal start and end "
                  "speed, the metric to compare highway runs on) and in mpg", _improvements(totals, keys, FRENET_PAIRS, both), lacking),
            Table("frenet_metrics", f"Frenet: average speed (along s), RMS jerk, {HIGHWAY_METRIC} and mpg per algorithm",
                  _metrics(totals, keys, both), lacking)]


def weight_set(results: pd.DataFrame) -> pd.Series:
    """The weight set of each row: the swept ``weights`` value, else the preset's name."""
    if "weights" in results.columns:
        return results["weights"].astype(str)
    return results["weights.preset"].astype(str)


def ablation_table(results: pd.DataFrame) -> list[Table]:
    """Table IV: average speed, mean jerk^2 and mpg per weight set x slope, of the acc
    scenarios that sweep the objective weights."""
    frames, lacking = [], []
    for scenario, runs in results[results["kind"] == "acc"].groupby("scenario", observed=True, sort=False):
        runs = runs.copy()
        runs.attrs = results.attrs
        if not any(k == "weights" or k.startswith("weights.") for k in _swept(runs)):
            continue
        runs["weight_set"] = weight_set(runs)
        keys = [k for k in row_keys(runs, "weights") if k != "vehicle"] + ["vehicle", "algorithm"]
        weight_sets = list(dict.fromkeys(runs["weight_set"]))
        runs, notes = common_units(runs, keys, "weight_set")
        lacking += notes
        if runs.empty:
            continue
        totals = pooled(runs, ["weight_set", *keys])
        frames.append(totals)
        lacking += _lacking(totals, [k for k in keys if k != "algorithm"], "weight_set", weight_sets)
    if not frames:
        return _left_out(("ablation",), lacking)
    frame = pd.concat(frames, ignore_index=True)
    columns = ["scenario", "weight_set", "slope", "vehicle", "algorithm", "avg_speed_mps", "mean_sq_jerk", "mpg"]
    extra = [c for c in frame.columns if c not in columns and c not in ("runs", "distance_m", "duration_s", "fuel_ml", "fuel_ke_ml", "mpg_ke",
                                                                        "rms_jerk_mps3")]
    return [Table("ablation", "Ablation: average speed, mean jerk^2 and mpg per weight set", frame[columns[:3] + extra + columns[3:]], lacking)]


def png_table(results: pd.DataFrame) -> list[Table]:
    """The PnG study: fuel and travel time of CC, Quintic-E and EMATO, and the saving over CC."""
    totals, keys, notes = comparison(results, "png", PNG_PAIRS, "fuel_ml")
    if totals.empty:
        return _left_out(("png",), notes)
    sumo, _, _ = comparison(results, "png", PNG_PAIRS, "sumo_fuel_ml")
    totals["sumo_fuel_ml"] = sumo["fuel_ml"].to_numpy()
    baseline = totals[totals["algorithm"] == PNG_BASELINE].set_index(keys)["fuel_ml"]
    cc = totals.set_index(keys).index.map(baseline.get)
    totals["fuel_saving_vs_CC_pct"] = (1.0 - totals["fuel_ml"] / np.asarray(cc, dtype=float)) * 100.0
    frame = totals[[*keys, "algorithm", "fuel_ml", "duration_s", "distance_m", "mpg", "sumo_fuel_ml", "fuel_saving_vs_CC_pct"]]
    return [Table("png", "Pulse and glide: fuel and travel time", frame.rename(columns={"duration_s": "travel_time_s"}),
                  _lacking(totals, keys, "algorithm", PNG_ALGORITHMS) + notes)]


def cross_model_table(results: pd.DataFrame) -> list[Table]:
    """Every improvement of the ACC, Frenet and PnG tables computed with the planner's fuel
    model and with SUMO's emission model of the same runs, side by side."""
    rows, lacking = [], []
    for kind, pairs in COMPARISONS.items():
        by_model = {}
        for model, fuel in FUEL_MODELS.items():
            totals, keys, notes = comparison(results, kind, pairs, fuel)
            lacking += notes if model == "planner" else []
            if totals.empty:
                break
            by_model[model] = totals.set_index([*keys, "algorithm"])["mpg"]
        else:
            index = by_model["planner"].index
            for algorithm, baseline in pairs.items():
                for row in dict.fromkeys(i[:-1] for i in index):
                    if (*row, algorithm) not in index or (*row, baseline) not in index:
                        continue
                    entry = {"study": kind, **dict(zip(keys, row)), "algorithm": algorithm, "baseline": baseline}
                    for model, mpgs in by_model.items():
                        entry[f"{model}_mpg_improvement_pct"] = (mpgs[(*row, algorithm)] / mpgs[(*row, baseline)] - 1.0) * 100.0
                    rows.append(entry)
    if not rows:
        return _left_out(("cross_model",), lacking)
    frame = pd.DataFrame(rows)
    frame["difference_pct_points"] = frame["sumo_mpg_improvement_pct"] - frame["planner_mpg_improvement_pct"]
    return [Table("cross_model", "Every mpg improvement with the planner's fuel model and with SUMO's (HBEFA4) fuel "
                  f"(in mpg: SUMO's fuel has no {HIGHWAY_METRIC}; the highway's {HIGHWAY_METRIC} is in frenet_improvement)", frame, lacking)]


def all_tables(results: pd.DataFrame) -> list[Table]:
    """Every table the runs in ``results`` allow, and, without rows, those left out for a reason."""
    return [*acc_tables(results), *frenet_tables(results), *ablation_table(results), *png_table(results), *cross_model_table(results)]


SIGN_CONVENTION = ("Improvements and savings are positive when the algorithm uses less fuel than its baseline: "
                   "mpg improvement = (mpg / the baseline's mpg - 1) x 100 %, fuel saving = (1 - fuel / the baseline's fuel) x 100 %.")


@dataclass(frozen=True)
class ColumnFormat:
    """How a column shows in a Markdown table: its header (units in words) and its decimals
    (``None``: as it is, e.g. a name or a count)."""

    header: str
    decimals: int | None


COLUMN_FORMATS = {
    "runs": ColumnFormat("runs", None),
    "weight_set": ColumnFormat("weight set", None),
    "avg_speed_mps": ColumnFormat("average speed, m/s", 2),
    "rms_jerk_mps3": ColumnFormat("RMS jerk, m/s³", 3),
    "mean_sq_jerk": ColumnFormat("mean squared jerk, m²/s⁶", 3),
    "mpg": ColumnFormat("fuel economy, mpg", 2),
    "mpg_ke": ColumnFormat("fuel economy at equal start and end speed, mpg", 2),
    "fuel_ml": ColumnFormat("fuel (planner's model), mL", 2),
    "fuel_ke_ml": ColumnFormat("fuel at equal start and end speed, mL", 2),
    "sumo_fuel_ml": ColumnFormat("fuel (SUMO's HBEFA4), mL", 2),
    "distance_m": ColumnFormat("distance, m", 1),
    "duration_s": ColumnFormat("duration, s", 1),
    "travel_time_s": ColumnFormat("travel time, s", 1),
    "fuel_saving_vs_CC_pct": ColumnFormat("fuel saving vs CC, %", 2),
    "planner_mpg_improvement_pct": ColumnFormat("mpg improvement, planner's model, %", 2),
    "sumo_mpg_improvement_pct": ColumnFormat("mpg improvement, SUMO's HBEFA4, %", 2),
    "difference_pct_points": ColumnFormat("SUMO's minus the planner's, percentage points", 2),
    "share": ColumnFormat("automated share p", None),
    "replications": ColumnFormat("replications", None),
    "behind": ColumnFormat("places behind the nearest automated vehicle", None),
    "drivers": ColumnFormat("SUMO drivers there (per run)", None),
    "speed_std_ratio": ColumnFormat("speed standard deviation, last vehicle / leader", 3),
    "peak_decel_ratio": ColumnFormat("peak deceleration, last vehicle / leader", 3),
    **{f"{model}_{column}": ColumnFormat(f"{header}, {name}{unit}", decimals)
       for model, name in (("planner", "planner's model"), ("sumo", "SUMO's HBEFA4"))
       for column, header, unit, decimals in (("l_per_100km", "fuel", ", L/100 km", 3), ("p0_l_per_100km", "fuel at p = 0", ", L/100 km", 3),
                                             ("change_pct", "fuel change against p = 0", ", %", 2),
                                             ("change_low_pct", "95 % interval from", ", %", 2),
                                             ("change_high_pct", "95 % interval to", ", %", 2),
                                             ("interval_contains_0", "interval contains 0", "", None))},
}
_PATTERNS = (  # columns named after the algorithms they compare
    (re.compile(r"^mpg (?P<a>.+)$"), lambda m: ColumnFormat(f"{m['a']}, mpg", 2)),
    (re.compile(r"^(?P<a>.+) vs (?P<b>.+) %$"), lambda m: ColumnFormat(f"{m['a']} vs {m['b']}, mpg improvement, %", 2)),
)
_UNITS = (("_mps3", "m/s³", 3), ("_mps2", "m/s²", 3), ("_mps", "m/s", 2), ("_pct", "%", 2), ("_ml", "mL", 2), ("_vph", "veh/h", 0),
          ("_m", "m", 1), ("_s", "s", 1))
_INTERVAL_END = re.compile(r"^(?P<stem>.+)_(?P<end>low|high)$")  # a column's interval end, its unit cut off (report/penetration.interval_columns)


def unit_suffix(column: str) -> str:
    """The unit ``column``'s name ends in (``_pct``, ``_vph``, ``_mps``, ...; one of ``_UNITS``), ``""`` without one."""
    return next((suffix for suffix, _, _ in _UNITS if column.endswith(suffix)), "")


def column_format(column: str) -> ColumnFormat:
    """The header and decimals of ``column``: its own where listed, else from the algorithms
    it names (``mpg EMATO-R``, ``EMATO-R vs Quintic %``), else that of the column whose interval
    end it is (``X_low``, ``X_high`` before X's unit: X's header with "95 % interval from/to"),
    else from the unit its name ends in (``_m``, ``_s``, ``_ml``, ``_mps``, ``_pct``, ``_vph``:
    up to three decimals), else the name with spaces and three decimals."""
    if column in COLUMN_FORMATS:
        return COLUMN_FORMATS[column]
    for pattern, make in _PATTERNS:
        match = pattern.match(column)
        if match:
            return make(match)
    unit = unit_suffix(column)
    end = _INTERVAL_END.match(column[: len(column) - len(unit)])
    if end:  # speed_std_ratio_low, throughput_high_vph: the interval ends of speed_std_ratio, throughput_vph
        of = column_format(end["stem"] + unit)
        return ColumnFormat(f"{of.header}: 95 % interval {'from' if end['end'] == 'low' else 'to'}", of.decimals)
    for suffix, unit, decimals in _UNITS:
        if column.endswith(suffix):
            return ColumnFormat(f"{column[: -len(suffix)].replace('_', ' ')}, {unit}", decimals)
    return ColumnFormat(column.replace("_", " "), 3)


def has_savings(frame: pd.DataFrame) -> bool:
    """Whether ``frame`` holds an improvement or saving column (so its table states :data:`SIGN_CONVENTION`)."""
    return any(word in column_format(str(c)).header for c in frame.columns for word in ("improvement", "saving"))
