"""Road slope profiles: slope, elevation and horizontal progress along the road.

The distance coordinate ``s`` [m] is the distance travelled along the road surface (3-D arc
length), so it equals SUMO's lane position (plus the start of its edge) on a network built
from the profile. The slope
``theta(s)`` is in radians (docs/method.md, decision 4); elevation and horizontal progress are

    z(s) = z0 + integral_0^s sin(theta) ds,     x(s) = integral_0^s cos(theta) ds,

with z0 = 100 m for the named profiles.

Named profiles (decision 4): ``flat``; ``rolling`` = 0.05 sin(2 pi s/1870) + 0.02 sin(2 pi
s/1136) (what the paper's experiments used); ``steep`` = 0.05 sin(2 pi s/2380) + 0.02
sin(2 pi s/1860) + 0.01 sin(2 pi s/1430) + 0.02; ``rolling_fig`` = 0.04 sin(2 pi s/2870) +
0.02 sin(2 pi s/2136) (the profile the paper's figure plots). A profile can also come from a
CSV file with a ``distance_m`` column and one of ``elevation_m``, ``slope_rad`` or
``grade_pct`` (percent grade, 100 tan(theta)).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from emato_sumo.core.io import names_a_file
from emato_sumo.errors import InputError
from emato_sumo.world.uniform_table import UniformTable

PROFILE_NAMES = ("flat", "rolling", "steep", "rolling_fig")
START_ELEVATION_M = 100.0
MAX_GRADE = 0.30  # |tan(theta)| allowed in user profiles (30 %)
MAX_PROFILE_LENGTH_M = 100_000.0  # user profiles (the longest road is 25 km)
SLOPE_COLUMNS = ("elevation_m", "slope_rad", "grade_pct")  # a profile CSV has exactly one of them, beside distance_m
INTEGRATION_STEP_M = 0.25  # grid of the elevation / horizontal-progress integrals

# (amplitude rad, wavelength m) terms and offset rad of the named profiles.
_SINE_TERMS: dict[str, tuple[tuple[tuple[float, float], ...], float]] = {
    "flat": ((), 0.0),
    "rolling": (((0.05, 1870.0), (0.02, 1136.0)), 0.0),
    "steep": (((0.05, 2380.0), (0.02, 1860.0), (0.01, 1430.0)), 0.02),
    "rolling_fig": (((0.04, 2870.0), (0.02, 2136.0)), 0.0),
}
DEFAULT_NAMED_LENGTH_M = 50_000.0


@dataclass(frozen=True)
class SlopeProfile:
    """Slope as a function of road distance, with its elevation and horizontal progress.

    Subclasses define :meth:`slope_rad`; the integrals are tabulated once on a
    ``INTEGRATION_STEP_M`` grid over ``[0, length_m]`` (trapezoid rule) and interpolated.
    """

    name: str
    length_m: float
    start_elevation_m: float = START_ELEVATION_M
    _elevation: UniformTable = field(init=False, repr=False, compare=False)
    _horizontal: UniformTable = field(init=False, repr=False, compare=False)
    _run_table: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)  # (x, s) samples, to invert x(s)

    def __post_init__(self) -> None:
        n = max(2, int(math.ceil(self.length_m / INTEGRATION_STEP_M)) + 1)
        grid = np.linspace(0.0, self.length_m, n)
        theta = self.slope_rad(grid)
        ds = np.diff(grid)
        rise = np.concatenate(([0.0], np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * ds)))
        run = np.concatenate(([0.0], np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * ds)))
        object.__setattr__(self, "_elevation", UniformTable(grid[1] - grid[0], self.start_elevation_m + rise))
        object.__setattr__(self, "_horizontal", UniformTable(grid[1] - grid[0], run))
        object.__setattr__(self, "_run_table", (run, grid))

    def slope_rad(self, s_m: np.ndarray | float) -> np.ndarray:
        """Slope angle [rad] at road distance ``s_m`` [m]."""
        raise NotImplementedError

    def _check_domain(self, s: np.ndarray) -> None:
        if s.size and not (s.min() >= -1e-9 and s.max() <= self.length_m + 1e-9):  # NaN fails too
            raise ValueError(
                f"slope profile {self.name!r} is defined on [0, {self.length_m:g}] m; "
                f"asked for s in [{s.min():g}, {s.max():g}] m"
            )

    def elevation_m(self, s_m: np.ndarray | float) -> np.ndarray:
        """Elevation ``z(s)`` [m] = start elevation + integral of sin(theta)."""
        s = np.asarray(s_m, dtype=float)
        self._check_domain(s)
        return self._elevation(s)

    def horizontal_m(self, s_m: np.ndarray | float) -> np.ndarray:
        """Horizontal progress ``x(s)`` [m] = integral of cos(theta)."""
        s = np.asarray(s_m, dtype=float)
        self._check_domain(s)
        return self._horizontal(s)

    def distance_at_horizontal_m(self, x_m: np.ndarray | float) -> np.ndarray:
        """Road distance ``s`` [m] whose horizontal progress is ``x_m`` [m] (inverse of :meth:`horizontal_m`)."""
        x = np.asarray(x_m, dtype=float)
        run, grid = self._run_table
        if x.size and (x.min() < -1e-9 or x.max() > run[-1] + 1e-9):
            raise ValueError(
                f"slope profile {self.name!r} covers horizontal progress [0, {run[-1]:g}] m; "
                f"asked for [{x.min():g}, {x.max():g}] m"
            )
        return np.interp(x, run, grid)


@dataclass(frozen=True)
class SineProfile(SlopeProfile):
    """``theta(s) = sum_i A_i sin(2 pi s / L_i) + offset`` [rad] (the paper's profiles)."""

    terms: tuple[tuple[float, float], ...] = ()
    offset_rad: float = 0.0

    def slope_rad(self, s_m: np.ndarray | float) -> np.ndarray:
        s = np.asarray(s_m, dtype=float)
        theta = np.full(s.shape, self.offset_rad)
        for amplitude, wavelength in self.terms:
            theta = theta + amplitude * np.sin(2.0 * np.pi * s / wavelength)
        return theta


@dataclass(frozen=True)
class TabulatedProfile(SlopeProfile):
    """Slope given at distances ``s_table_m`` [m], linearly interpolated (``theta_table_rad``)."""

    s_table_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta_table_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def slope_rad(self, s_m: np.ndarray | float) -> np.ndarray:
        s = np.asarray(s_m, dtype=float)
        self._check_domain(s)
        return self.slope_rad_held(s)

    def slope_rad_held(self, s_m: np.ndarray | float) -> np.ndarray:
        """Slope [rad] at ``s_m`` [m], held at the end values outside ``[0, length_m]`` (the
        per-step look-up of the planners, whose horizon may run past the road's ends)."""
        return np.interp(s_m, self.s_table_m, self.theta_table_rad)


@lru_cache(maxsize=32)
def named(name: str, length_m: float = DEFAULT_NAMED_LENGTH_M) -> SineProfile:
    """One of the named profiles (``PROFILE_NAMES``) over ``[0, length_m]`` (cached, immutable)."""
    if name not in _SINE_TERMS:
        raise InputError(f"unknown slope profile {name!r}: allowed {', '.join(PROFILE_NAMES)} or a CSV path", key="slope")
    terms, offset = _SINE_TERMS[name]
    return SineProfile(name=name, length_m=length_m, terms=terms, offset_rad=offset)


def _column(rows: list[dict[str, str]], column: str, path: Path) -> np.ndarray:
    values = []
    for number, row in enumerate(rows, start=2):
        text = (row.get(column) or "").strip()
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"row {number}: {text!r} is not a number", source=path, key=column) from None
        if not math.isfinite(value):
            raise InputError(f"row {number}: value {text!r} is not finite (NaN or inf)", source=path, key=column)
        values.append(value)
    return np.array(values)


def _check_grade(s: np.ndarray, theta: np.ndarray, origin_m: float, path: Path, key: str) -> None:
    grade = np.abs(np.tan(theta))
    if np.any(grade > MAX_GRADE):
        worst = int(np.argmax(grade))
        raise InputError(
            f"grade {100 * grade[worst]:.1f} % near distance {s[worst] + origin_m:g} m exceeds the allowed +-30 %",
            source=path,
            key=key,
        )


def read_csv(path: str | Path) -> TabulatedProfile:
    """Read a slope profile from a CSV file.

    Columns: ``distance_m`` (distance along the road, strictly increasing; taken relative
    to the first row) and one of ``slope_rad``, ``grade_pct`` (percent grade: rise over
    horizontal run x 100, so ``theta = atan(grade_pct / 100)``) or ``elevation_m``. With
    elevations the slope of each segment is ``asin(dz/ds)``, assigned to the segment midpoint;
    slopes and grades apply at their rows. Grades beyond +-30 % (|tan(theta)| > 0.3) are
    rejected. The elevation of the profile starts at the first ``elevation_m`` value, else at
    100 m.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("slope profile file not found", source=path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            reader = csv.DictReader(handle)
            header = [h.strip() for h in (reader.fieldnames or [])]
            reader.fieldnames = header
            rows = list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read as a CSV text file: {exc}", source=path) from None
    if "distance_m" not in header or sum(column in header for column in SLOPE_COLUMNS) != 1:
        raise InputError(
            f"needs a 'distance_m' column and exactly one of {', '.join(repr(c) for c in SLOPE_COLUMNS)}; found columns {header}",
            source=path,
        )
    if len(rows) < 2:
        raise InputError("needs at least two rows", source=path)
    distance = _column(rows, "distance_m", path)
    steps = np.diff(distance)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 3
        raise InputError(f"must be strictly increasing (row {row}: {distance[row - 2]:g} after {distance[row - 3]:g})", source=path, key="distance_m")
    s = distance - distance[0]
    if s[-1] > MAX_PROFILE_LENGTH_M:
        raise InputError(f"the profile spans {s[-1]:g} m; a profile may span at most {MAX_PROFILE_LENGTH_M:g} m", source=path, key="distance_m")
    if "slope_rad" in header or "grade_pct" in header:
        column = "slope_rad" if "slope_rad" in header else "grade_pct"
        values = _column(rows, column, path)
        theta = values if column == "slope_rad" else np.arctan(values / 100.0)
        _check_grade(s, theta, distance[0], path, column)
        s_table, start = s, START_ELEVATION_M
    else:
        elevation = _column(rows, "elevation_m", path)
        sine = np.diff(elevation) / steps
        if np.any(np.abs(sine) >= 1):
            raise InputError("rises faster than the distance along the road (|dz/ds| >= 1)", source=path, key="elevation_m")
        theta_mid = np.arcsin(sine)
        s_mid = 0.5 * (s[1:] + s[:-1])
        _check_grade(s_mid, theta_mid, distance[0], path, "elevation_m")
        s_table = np.concatenate(([0.0], s_mid, [s[-1]]))
        theta = np.concatenate(([theta_mid[0]], theta_mid, [theta_mid[-1]]))
        start = float(elevation[0])
    return TabulatedProfile(
        name=path.stem, length_m=float(s[-1]), start_elevation_m=start, s_table_m=s_table, theta_table_rad=theta
    )


def is_profile_file(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` is the path of a profile CSV (:func:`~emato_sumo.core.io.names_a_file`), not a profile name."""
    text = str(name_or_path)
    return text not in PROFILE_NAMES and names_a_file(text)


def load(name_or_path: str | Path, length_m: float = DEFAULT_NAMED_LENGTH_M) -> SlopeProfile:
    """A named profile (``PROFILE_NAMES``, over ``[0, length_m]``) or one read from a CSV path."""
    text = str(name_or_path)
    if text in PROFILE_NAMES:
        return named(text, length_m)
    if is_profile_file(text):
        return read_csv(text)
    raise InputError(f"unknown slope profile {text!r}: allowed {', '.join(PROFILE_NAMES)} or a CSV path", key="slope")
