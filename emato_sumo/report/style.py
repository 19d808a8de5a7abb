"""Colours and line styles of the algorithms in the report's figures.

The baselines are drawn wide and solid, the runs that often tie with them dashed on top, so
a tie shows as a dashed line over a solid one instead of one line hiding the other: CC under
Quintic-E, QF-V under QF-M, EMATO-FV under EMATO-FM. A Frenet quintic (QF-X) and the EMATO
plan on top of it (EMATO-FX) share a hue, light and dark.
"""

from __future__ import annotations

from typing import Any

DPI = 130
WIDE, THIN = 2.4, 1.3  # line widths [pt]: the line underneath, the ones on top
_VARIANT_HUES = {"V": ("#6baed6", "#08519c"), "M": ("#fdae6b", "#c44100"), "E": ("#74c476", "#00682a")}  # (QF, EMATO)
_VARIANT_LINES = {"V": ("-", WIDE), "M": ("--", THIN), "E": ("-.", THIN)}


def _line(color: str, ls: str = "-", lw: float = THIN) -> dict[str, Any]:
    return {"color": color, "ls": ls, "lw": lw, "zorder": 2.0 if lw == WIDE else 2.5}  # thin lines over wide ones


def _frenet_styles() -> dict[str, dict[str, Any]]:
    styles = {}
    for variant, (light, dark) in _VARIANT_HUES.items():
        styles[f"QF-{variant}"] = _line(light, *_VARIANT_LINES[variant])
        styles[f"EMATO-F{variant}"] = _line(dark, *_VARIANT_LINES[variant])
    return styles


STYLES: dict[str, dict[str, Any]] = {
    "Quintic": _line("0.25", lw=WIDE), "EMATO-B": _line("#1f77b4"), "EMATO-R": _line("#2ca02c"), "EMATO-V": _line("#d62728"),
    "CC": _line("0.15", lw=WIDE), "Quintic-E": _line("#ff7f0e", "--"), "EMATO": _line("#2ca02c"),
    **_frenet_styles(),
}
_OTHERS = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")


def style(algorithm: str) -> dict[str, Any]:
    """``color``, ``ls``, ``lw``, ``zorder`` (keyword arguments of ``Axes.plot``) of ``algorithm``; an
    algorithm without a style of its own gets one of a few further colours, by its name."""
    if algorithm in STYLES:
        return dict(STYLES[algorithm])
    return _line(_OTHERS[sum(map(ord, algorithm)) % len(_OTHERS)])
