"""The report's bar figures (paper Fig. 6), from its tables; every bar carries its value.

* ``bars_acc.png``: per vehicle (columns; each row of panels shares its y axis) and road
  slope (groups): the mpg improvement of each EMATO variant over Quintic with the planner's
  fuel model and with SUMO's (HBEFA4) side by side (the ``cross_model`` table's values), and
  the change of RMS jerk and of average speed against Quintic (``acc_metrics``). The runs
  drive the same windows in the same time, so the speed change is also the change of the
  distance driven: what an mpg gain costs in distance.
* ``bars_frenet.png``: per vehicle and slope, the mpg at equal start and end speed
  (``mpg_ke``, the metric to compare highway runs on: they end at different speeds), the mpg,
  RMS jerk and average speed along the road of each algorithm (``frenet_metrics``); QF-X and
  EMATO-FX side by side in one hue (light, dark).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from emato_sumo.report.style import style
from emato_sumo.report.tables import (
    ACC_BASELINE,
    FRENET_PAIRS,
    FUEL_MODELS,
    ROW_KEYS,
    Table,
)

FUEL_MODEL_NAMES = {"planner": "planner's fuel model", "sumo": "SUMO (HBEFA4)"}
HATCH = "////"
GROUP_WIDTH = 0.84  # of the distance between two groups' centres
FRENET_ORDER = tuple(name for pair in FRENET_PAIRS.items() for name in reversed(pair))  # QF-V, EMATO-FV, QF-M, ...


def improvement_column(model: str) -> str:
    """The ``cross_model`` column of the mpg improvement [%] under fuel model ``model``."""
    return f"{model}_mpg_improvement_pct"


def one_case(frame: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The rows of the scenario with the most rows and, for every further swept key (neither
    vehicle nor slope), of its first value; and those fixed values (``scenario`` included)."""
    scenario = frame["scenario"].value_counts(sort=True).index[0]
    fixed = {"scenario": scenario}
    frame = frame[frame["scenario"] == scenario]
    for key in [c for c in frame.columns[: frame.columns.get_loc("algorithm")] if c not in ("scenario", *ROW_KEYS)]:
        fixed[key] = frame[key].iloc[0]
        frame = frame[frame[key] == fixed[key]]
    return frame, fixed


def _value(frame: pd.DataFrame, vehicle: str, slope: str, algorithm: str, column: str) -> float:
    match = frame[(frame["vehicle"] == vehicle) & (frame["slope"] == slope) & (frame["algorithm"] == algorithm)]
    return float(match[column].iloc[0]) if len(match) else np.nan


def _grouped(ax: plt.Axes, groups: Sequence[str], bars: Sequence[tuple[str, Sequence[float], dict[str, Any]]], digits: int) -> None:
    """Bars side by side within each group, each labelled with its value to ``digits`` decimals."""
    width = GROUP_WIDTH / len(bars)
    for i, (label, heights, look) in enumerate(bars):
        x = np.arange(len(groups)) + (i - (len(bars) - 1) / 2) * width
        container = ax.bar(x, heights, width, label=label, **look)
        ax.bar_label(container, labels=[f"{h:.{digits}f}" if np.isfinite(h) else "" for h in heights],
                     fontsize=6, rotation=90, padding=2)
    ax.set_xticks(np.arange(len(groups)), [str(g) for g in groups])
    ax.axhline(0.0, color="k", lw=0.6)
    ax.grid(axis="y", alpha=0.3)


def _panels(rows: int, vehicle_names: Sequence[str], height: float) -> tuple[plt.Figure, np.ndarray]:
    fig, axes = plt.subplots(rows, len(vehicle_names), figsize=(5.2 * len(vehicle_names), height), squeeze=False, sharey="row")
    for col, vehicle in enumerate(vehicle_names):
        axes[0][col].set_title(str(vehicle))
        axes[-1][col].set_xlabel("road slope profile")
    return fig, axes


def _finish(fig: plt.Figure, axes: np.ndarray, labels: Sequence[str], handles: list, title: str) -> plt.Figure:
    for row, label in enumerate(labels):
        axes[row][0].set_ylabel(label)
        for ax in axes[row]:
            ax.margins(y=0.22)  # room for the values
    fig.tight_layout(rect=(0, 0, 1, 0.935))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8, bbox_to_anchor=(0.5, 0.935), frameon=False)
    fig.suptitle(title, y=0.995)
    return fig


def draw_bars_acc(tables: Mapping[str, Table]) -> plt.Figure | None:
    """The mpg improvement over Quintic (planner's model and HBEFA4), and the RMS jerk and
    average speed against Quintic, per EMATO variant x slope x vehicle (module doc)."""
    if "acc_metrics" not in tables or "cross_model" not in tables:
        return None
    metrics, fixed = one_case(tables["acc_metrics"].frame)
    cross = tables["cross_model"].frame
    cross = cross[cross["study"] == "acc"]
    for key, value in fixed.items():
        cross = cross[cross[key] == value] if key in cross.columns else cross
    if cross.empty:
        return None
    variants = list(dict.fromkeys(cross["algorithm"]))
    vehicle_names, slopes = list(dict.fromkeys(metrics["vehicle"])), list(dict.fromkeys(metrics["slope"]))
    fig, axes = _panels(3, vehicle_names, 9.5)
    for col, vehicle in enumerate(vehicle_names):
        improvement = []
        for algorithm in variants:
            colour = style(algorithm)["color"]
            looks = {"planner": {"color": colour}, "sumo": {"facecolor": "white", "edgecolor": colour, "hatch": HATCH, "lw": 0.8}}
            improvement += [(f"{algorithm}, {model}", [_value(cross, vehicle, s, algorithm, improvement_column(model)) for s in slopes], looks[model])
                            for model in FUEL_MODELS]
        _grouped(axes[0][col], slopes, improvement, 1)
        for row, column in ((1, "rms_jerk_mps3"), (2, "avg_speed_mps")):
            changes = [(algorithm, [(_value(metrics, vehicle, s, algorithm, column) / _value(metrics, vehicle, s, ACC_BASELINE, column) - 1) * 100
                                    for s in slopes], {"color": style(algorithm)["color"]}) for algorithm in variants]
            _grouped(axes[row][col], slopes, changes, 1)
    handles = [plt.Rectangle((0, 0), 1, 1, color=style(a)["color"], label=a) for a in variants]
    handles += [plt.Rectangle((0, 0), 1, 1, facecolor="0.5", label=FUEL_MODEL_NAMES["planner"]),
                plt.Rectangle((0, 0), 1, 1, facecolor="white", edgecolor="0.3", hatch=HATCH, label=FUEL_MODEL_NAMES["sumo"])]
    labels = (f"mpg improvement\nover {ACC_BASELINE} [%]", f"RMS jerk\nvs {ACC_BASELINE} [%]",
              f"average speed vs {ACC_BASELINE} [%]\n(= distance in the same time)")
    return _finish(fig, axes, labels, handles, f"{fixed['scenario']} (acc): EMATO against {ACC_BASELINE}, all cycles pooled")


def draw_bars_frenet(tables: Mapping[str, Table]) -> plt.Figure | None:
    """mpg_ke, mpg, RMS jerk and average speed per algorithm x slope x vehicle, QF-X beside
    EMATO-FX in one hue (module doc)."""
    if "frenet_metrics" not in tables:
        return None
    metrics, fixed = one_case(tables["frenet_metrics"].frame)
    present = set(metrics["algorithm"])
    algorithms = [a for a in FRENET_ORDER if a in present] + [a for a in dict.fromkeys(metrics["algorithm"]) if a not in FRENET_ORDER]
    vehicle_names, slopes = list(dict.fromkeys(metrics["vehicle"])), list(dict.fromkeys(metrics["slope"]))
    rows = (("mpg_ke", "fuel economy at equal start\nand end speed, mpg_ke [mpg]", 1), ("mpg", "fuel economy [mpg]", 1),
            ("rms_jerk_mps3", "RMS jerk [m/s³]", 2), ("avg_speed_mps", "average speed\nalong the road [m/s]", 1))
    fig, axes = _panels(len(rows), vehicle_names, 12.0)
    for col, vehicle in enumerate(vehicle_names):
        for row, (column, _, digits) in enumerate(rows):
            _grouped(axes[row][col], slopes, [(a, [_value(metrics, vehicle, s, a, column) for s in slopes], {"color": style(a)["color"]})
                                              for a in algorithms], digits)
    handles = [plt.Rectangle((0, 0), 1, 1, color=style(a)["color"], label=a) for a in algorithms]
    return _finish(fig, axes, [label for _, label, _ in rows], handles,
                   f"{fixed['scenario']} (frenet): each quintic planner QF-X (light) and EMATO on top of it, EMATO-FX (dark)")
