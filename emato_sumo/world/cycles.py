"""Drive cycles: reading, resampling to the simulation grid and the paper's windows.

A drive cycle is the leader's speed over time. It is read from an ADVISOR ``.mat`` file
(variable ``cyc_mph``: an ``(n, 2)`` array of [time s, speed mph], 1 Hz) or from a CSV
file with a time column and one speed column (see :func:`read_csv`), and turned into a
:class:`LeaderProfile` on the simulation grid (docs/method.md section 4.2, decision 6).

Units
    Time in seconds [s], positions in metres [m], speeds in metres per second [m/s],
    accelerations in [m/s^2]. Speeds in mph are converted with the reference
    implementation's factor 1609.34/3600 (see :data:`MPH_TO_MPS`), speeds in km/h with 1/3.6.

Resampling (:meth:`DriveCycle.resample`)
    Fine grid ``t_k = t_0 + k*dt`` for every k with ``t_k < t_last`` (the reference's
    ``arange(t_first, t_last, dt)``, so the last second of a 1 Hz cycle is dropped), speed
    linearly interpolated, position ``s = cumsum(v*dt)`` (so ``s[0] = dt*v[0]``), acceleration
    the backward difference ``a[k] = (v[k] - v[k-1])/dt`` with ``a[0] = 0``.

Window convention (:meth:`LeaderProfile.window`)
    A window ``(ts, te)`` keeps the samples ``i0 = round(ts/dt)`` to ``i1 = round(te/dt)``
    INCLUSIVE (indices counted from the cycle's first sample, i.e. ``ts``/``te`` are times on
    the cycle's own clock, which starts at 0 s for the ADVISOR files). A simulation over the
    window makes ``K = i1 - i0`` steps of ``dt``, starting from samples ``i0 .. i1-1``; the
    leader reaches sample ``i1`` after the last step. The window's leader distance is
    ``s[i1] - s[i0]`` and its duration is the paper's recorded duration ``(K - 1)*dt``
    (time of the last recorded step minus time of the first).

The paper's combined study simulates each of the seven cycles independently over its own
window (:data:`PAPER_WINDOWS_S`); the combined distance and duration are the sums
(:func:`load_paper_windows`, :func:`total_distance_m`, :func:`total_duration_s`).

Locating the cycle files
    :func:`cycle_file` and :func:`load` resolve a cycle name (e.g. ``"HWFET"``) to a file in
    a folder given explicitly, else in the folder named by the environment variable
    ``EMATO_CYCLES`` (:data:`CYCLES_ENV`), else in the packaged folder :data:`PACKAGED_DIR`,
    which holds the seven cycles as ``<NAME>.csv`` (``time_s,speed_mps``: the ADVISOR
    samples, converted bit for bit by ``tools/convert_cycles.py``; origin and licence in its
    ``PROVENANCE.md``). A folder may hold ADVISOR ``.mat`` or CSV files under either naming
    scheme (:func:`cycle_file_names`).
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from emato_sumo.core.io import atomic_path, cache_dir, file_sha256, names_a_file
from emato_sumo.errors import InputError
from emato_sumo.world.vehicles import KMH_PER_MPS

logger = logging.getLogger(__name__)

CYCLE_NAMES: tuple[str, ...] = (
    "HWFET",
    "EUDC",
    "INDIA_HWY",
    "INDIA_URBAN",
    "MANHATTAN",
    "NYCC",
    "NYCTRUCK",
)
"""Names of the seven drive cycles of the paper's ACC study."""

PAPER_WINDOWS_S: dict[str, tuple[float, float]] = {
    "HWFET": (12.0, 750.0),
    "EUDC": (36.0, 380.0),
    "INDIA_HWY": (20.0, 870.0),
    "INDIA_URBAN": (25.0, 870.0),
    "MANHATTAN": (30.0, 750.0),
    "NYCC": (70.0, 570.0),
    "NYCTRUCK": (160.0, 1000.0),
}
"""Simulation window ``(ts, te)`` [s] per cycle, as in the reference (docs/method.md section 4.3)."""

PAPER_INITIAL_GAPS_M: dict[str, float] = {
    "HWFET": 14.25,
    "EUDC": 37.2,
    "INDIA_HWY": 97.6,
    "INDIA_URBAN": 73.7,
    "MANHATTAN": 94.8,
    "NYCC": 79.9,
    "NYCTRUCK": 51.0,
}
"""Initial leader-to-ego gap [m] per cycle: the reference's effective gaps (decision 8)."""

MAX_DURATION_S = 100_000.0
"""The longest drive cycle read (27.8 h; the paper's last 1 000 to 2 000 s)."""

CYCLES_ENV = "EMATO_CYCLES"
"""Environment variable naming a folder of cycle files that replaces the packaged cycles."""

PACKAGED_DIR = Path(__file__).parent / "data" / "cycles"
"""The packaged cycles: ``<NAME>.csv`` with columns ``time_s`` [s] and ``speed_mps`` [m/s]."""

# mph -> m/s with the reference implementation's mile of 1609.34 m (the exact international
# mile is 1609.344 m); kept so that the paper's window distances are reproduced exactly.
MPH_TO_MPS = 1609.34 / 3600.0
KMH_TO_MPS = 1.0 / KMH_PER_MPS

_MAT_KEY = "cyc_mph"
_SAMPLE_CYCLES = frozenset({"INDIA_HWY", "INDIA_URBAN"})

# CSV header parsing: a header is split into tokens, e.g. "speed [km/h]" -> ["speed", "km/h"].
_TOKEN_SPLIT = re.compile(r"[\s_\[\]()\-,;:]+")
_TIME_WORDS = frozenset({"time", "t"})
_TIME_UNITS = frozenset({"s", "sec", "secs", "second", "seconds"})
_SPEED_WORDS = frozenset({"speed", "v", "vel", "velocity"})
_SPEED_UNITS: dict[str, tuple[str, float]] = {
    "mps": ("m/s", 1.0),
    "m/s": ("m/s", 1.0),
    "kmh": ("km/h", KMH_TO_MPS),
    "km/h": ("km/h", KMH_TO_MPS),
    "kph": ("km/h", KMH_TO_MPS),
    "kmph": ("km/h", KMH_TO_MPS),
    "mph": ("mph", MPH_TO_MPS),
    "mi/h": ("mph", MPH_TO_MPS),
}
_ACCEPTED_CSV_HEADERS = (
    "time column: a header containing 'time' or 't' with an optional unit s "
    "(e.g. 'time_s', 'time [s]', 't_s'); speed column: a header stating its unit, "
    "m/s ('speed_mps', 'v [m/s]', 'speed_m/s'), km/h ('speed_kmh', 'speed [km/h]', 'kph') "
    "or mph ('speed_mph', '[mph]')"
)


# --------------------------------------------------------------------------------------------
# Data classes
# --------------------------------------------------------------------------------------------


def _frozen_array(values: object) -> np.ndarray:
    """A read-only float64 copy of ``values``."""
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LeaderProfile:
    """The leader's motion on the simulation grid.

    Attributes
    ----------
    name:
        Cycle name.
    dt_s:
        Grid step [s].
    time_s:
        Sample times [s] on the cycle's clock.
    s_m:
        Leader position [m] (running sum of ``v*dt`` from the start of the cycle, so a window
        keeps the cycle's absolute positions).
    v_mps:
        Leader speed [m/s].
    a_mps2:
        Leader acceleration [m/s^2] (backward difference of the speed).
    """

    name: str
    dt_s: float
    time_s: np.ndarray
    s_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray

    def __post_init__(self) -> None:
        for field in ("time_s", "s_m", "v_mps", "a_mps2"):
            object.__setattr__(self, field, _frozen_array(getattr(self, field)))
        lengths = {len(self.time_s), len(self.s_m), len(self.v_mps), len(self.a_mps2)}
        if len(lengths) != 1:
            raise ValueError(
                f"LeaderProfile {self.name!r}: time_s, s_m, v_mps and a_mps2 must have equal "
                f"lengths, got {len(self.time_s)}, {len(self.s_m)}, {len(self.v_mps)}, "
                f"{len(self.a_mps2)}"
            )

    def __len__(self) -> int:
        return len(self.time_s)

    @property
    def n_steps(self) -> int:
        """Number K of simulation steps over this profile: ``len - 1``."""
        return len(self.time_s) - 1

    @property
    def distance_m(self) -> float:
        """Leader distance [m] from the first to the last sample: ``s[-1] - s[0]``."""
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def duration_s(self) -> float:
        """The paper's recorded duration [s]: ``(n_steps - 1)*dt``.

        This is ``t[K-1] - t[0]``, the time of the last recorded simulation step minus that of
        the first (the reference records the state at the start of each of the K steps), one
        ``dt`` less than the simulated span ``K*dt``.
        """
        return (self.n_steps - 1) * self.dt_s

    def window(self, ts_s: float, te_s: float) -> LeaderProfile:
        """The samples from ``ts_s`` to ``te_s`` [s], both included.

        With ``i0 = round(ts_s/dt)`` and ``i1 = round(te_s/dt)`` (indices from this profile's
        first sample, times on the cycle's clock) the result holds samples ``i0 .. i1``:
        ``K = i1 - i0`` simulation steps start at samples ``i0 .. i1-1`` and the leader reaches
        sample ``i1`` after the last step.

        Raises
        ------
        InputError
            If ``te_s <= ts_s`` (after rounding to the grid) or the window lies outside the
            profile.
        """
        if not (math.isfinite(ts_s) and math.isfinite(te_s)):
            raise InputError(
                f"window times must be finite, got ts = {ts_s} s, te = {te_s} s",
                source=self.name,
                key="window",
            )
        t0 = float(self.time_s[0])
        i0 = int(round((ts_s - t0) / self.dt_s))
        i1 = int(round((te_s - t0) / self.dt_s))
        if i1 <= i0:
            raise InputError(
                f"the window end te = {te_s} s must lie after its start ts = {ts_s} s "
                f"(by at least one step of {self.dt_s} s)",
                source=self.name,
                key="window",
            )
        last = len(self.time_s) - 1
        if i0 < 0 or i1 > last:
            raise InputError(
                f"window {ts_s}..{te_s} s lies outside the cycle, whose grid covers "
                f"{t0}..{float(self.time_s[-1]):.6g} s (steps of {self.dt_s} s)",
                source=self.name,
                key="window",
            )
        sl = slice(i0, i1 + 1)
        return LeaderProfile(
            name=self.name,
            dt_s=self.dt_s,
            time_s=self.time_s[sl],
            s_m=self.s_m[sl],
            v_mps=self.v_mps[sl],
            a_mps2=self.a_mps2[sl],
        )

    def paper_window(self) -> LeaderProfile:
        """The paper's window :data:`PAPER_WINDOWS_S` for this cycle.

        The cycle name is matched case-insensitively; the ADVISOR file stems
        (``CYC_HWFET``, ``CYC_INDIA_HWY_SAMPLE``, ...) are recognised too.

        Raises
        ------
        InputError
            If the cycle has no paper window.
        """
        paper = _paper_name(self.name)
        if paper is None:
            raise InputError(
                f"no paper window for cycle {self.name!r}; paper windows exist for "
                f"{', '.join(CYCLE_NAMES)}",
                source=self.name,
                key="paper_window",
            )
        return self.window(*PAPER_WINDOWS_S[paper])


@dataclass(frozen=True)
class DriveCycle:
    """A drive cycle as read from its file.

    Attributes
    ----------
    name:
        Cycle name (a paper cycle name or the file stem).
    time_s:
        Sample times [s], strictly increasing (1 Hz for the ADVISOR files).
    speed_mps:
        Speed [m/s] at each sample, finite and >= 0.
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", _frozen_array(self.time_s))
        object.__setattr__(self, "speed_mps", _frozen_array(self.speed_mps))
        _validate(self.time_s, self.speed_mps, source=self.name, time_key="time_s",
                  speed_key="speed_mps")

    def resample(self, dt_s: float = 0.1) -> LeaderProfile:
        """The leader profile on a grid of step ``dt_s`` [s] (docs/method.md section 4.2, decision 6).

        Grid ``t_k = t_0 + k*dt_s`` for every k with ``t_k < t_last`` (the last sample time is
        excluded, as with ``arange``; the count is computed without float drift), speed [m/s]
        by linear interpolation, position ``s = cumsum(v*dt_s)`` [m] (so ``s[0] = dt_s*v[0]``),
        acceleration ``a[k] = (v[k] - v[k-1])/dt_s`` [m/s^2] with ``a[0] = 0``.

        Raises
        ------
        InputError
            If ``dt_s`` is not a positive number or gives fewer than 2 grid samples.
        """
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InputError(f"dt_s must be a positive number of seconds, got {dt_s}",
                             source=self.name, key="dt_s")
        t0 = float(self.time_s[0])
        span_steps = (float(self.time_s[-1]) - t0) / dt_s
        nearest = round(span_steps)
        # Number of k >= 0 with t0 + k*dt < t_last; a span that is a whole number of steps
        # up to rounding error excludes the end point exactly.
        if abs(span_steps - nearest) <= 1e-9 * max(1.0, span_steps):
            n = int(nearest)
        else:
            n = int(math.ceil(span_steps))
        if n < 2:
            raise InputError(
                f"dt_s = {dt_s} s gives fewer than 2 grid samples over the cycle's "
                f"{float(self.time_s[-1]) - t0} s",
                source=self.name,
                key="dt_s",
            )
        t = t0 + dt_s * np.arange(n)
        v = np.interp(t, self.time_s, self.speed_mps)
        s = np.cumsum(v * dt_s)
        a = np.empty_like(v)
        a[0] = 0.0
        a[1:] = np.diff(v) / dt_s
        return LeaderProfile(name=self.name, dt_s=float(dt_s), time_s=t, s_m=s, v_mps=v,
                             a_mps2=a)


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _validate(time_s: np.ndarray, speed_mps: np.ndarray, *, source: object, time_key: str,
              speed_key: str, speed_factor: float = 1.0, speed_unit: str = "m/s") -> None:
    """Check a cycle: >= 2 samples, finite, strictly increasing time, speed >= 0.

    ``speed_factor`` converts the given speeds back to the file's unit for messages. Row
    numbers in messages are 1-based data rows.
    """
    if time_s.shape != speed_mps.shape or time_s.ndim != 1:
        raise InputError(
            f"time and speed must be 1-D arrays of equal length, got shapes {time_s.shape} "
            f"and {speed_mps.shape}",
            source=source,
            key=f"{time_key}, {speed_key}",
        )
    if len(time_s) < 2:
        raise InputError(f"a drive cycle needs at least 2 samples, got {len(time_s)}",
                         source=source, key=time_key)
    for arr, key in ((time_s, time_key), (speed_mps, speed_key)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            row = int(bad[0])
            raise InputError(
                f"values must be finite numbers; row {row + 1} holds {arr[row]}",
                source=source,
                key=key,
            )
    if time_s[-1] - time_s[0] > MAX_DURATION_S:
        raise InputError(f"the cycle lasts {time_s[-1] - time_s[0]:g} s; a drive cycle may last at most {MAX_DURATION_S:g} s",
                         source=source, key=time_key)
    steps = np.diff(time_s)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        row = int(bad[0]) + 1
        raise InputError(
            f"time must be strictly increasing; row {row + 1} (time {time_s[row]:g} s) does "
            f"not come after row {row} (time {time_s[row - 1]:g} s)",
            source=source,
            key=time_key,
        )
    bad = np.flatnonzero(speed_mps < 0)
    if bad.size:
        row = int(bad[0])
        raise InputError(
            f"speed must be >= 0; row {row + 1} (time {time_s[row]:g} s) holds "
            f"{speed_mps[row] / speed_factor:g} {speed_unit}",
            source=source,
            key=speed_key,
        )


# --------------------------------------------------------------------------------------------
# Readers
# --------------------------------------------------------------------------------------------


def read_mat(path: str | os.PathLike[str]) -> DriveCycle:
    """Read an ADVISOR drive cycle ``.mat`` file.

    The file must hold the variable ``cyc_mph`` of shape ``(n, 2)``: time [s] and speed
    [mph] (converted to m/s with :data:`MPH_TO_MPS`). The cycle is named after the file stem.

    Raises
    ------
    InputError
        If the file is missing or unreadable, ``cyc_mph`` is missing or not ``(n, 2)``, or the
        data are invalid (fewer than 2 samples, time not strictly increasing, speed negative
        or not finite).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"drive cycle file not found (looked at {path})", source=path)
    arr = _cached_mat_array(path)
    time_s = arr[:, 0].astype(float)
    speed_mps = arr[:, 1].astype(float) * MPH_TO_MPS
    _validate(time_s, speed_mps, source=path, time_key=f"{_MAT_KEY} column 1 (time s)",
              speed_key=f"{_MAT_KEY} column 2 (speed mph)", speed_factor=MPH_TO_MPS,
              speed_unit="mph")
    return DriveCycle(name=path.stem, time_s=time_s, speed_mps=speed_mps)


def _cached_mat_array(path: Path) -> np.ndarray:
    """The ``cyc_mph`` array of a ``.mat`` file, from the cache when this exact file was read
    before (keyed by a hash of its bytes): reading it needs scipy.io, a quarter of a second
    of imports that a run with a cached cycle does without."""
    cached = cache_dir("cycles") / f"{path.stem}_{file_sha256(path)[:20]}.npy"
    if cached.is_file():
        return np.load(cached)
    arr = _read_mat_array(path)
    with atomic_path(cached) as partial, partial.open("wb") as file:
        np.save(file, arr)
    return arr


def _read_mat_array(path: Path) -> np.ndarray:
    """The checked ``cyc_mph`` array of a ``.mat`` file (scipy.io); :func:`read_mat` converts it."""
    import scipy.io

    try:
        data = scipy.io.loadmat(str(path))
    except Exception as exc:  # loadmat fails with many exception types on a corrupt file
        raise InputError(
            f"cannot read as a MATLAB .mat file ({type(exc).__name__}: {exc}); expected an "
            "ADVISOR cycle file holding cyc_mph",
            source=path,
        ) from exc
    held = sorted(k for k in data if not k.startswith("__"))
    if _MAT_KEY not in data:
        raise InputError(
            f"variable {_MAT_KEY!r} (an (n, 2) array of [time s, speed mph]) not found; "
            f"the file holds: {', '.join(held) if held else 'no variables'}",
            source=path,
            key=_MAT_KEY,
        )
    arr = np.asarray(data[_MAT_KEY])
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.issubdtype(arr.dtype, np.number):
        raise InputError(
            f"must be a numeric array of shape (n, 2) = [time s, speed mph], got shape "
            f"{arr.shape} of type {arr.dtype}; the file holds: {', '.join(held)}",
            source=path,
            key=_MAT_KEY,
        )
    return arr


def _tokens(header: str) -> list[str]:
    return [t for t in _TOKEN_SPLIT.split(header.strip().lower()) if t]


def _is_time_header(tokens: list[str]) -> bool:
    return bool(tokens) and (tokens[0] in _TIME_WORDS or "time" in tokens)


def _speed_units(tokens: list[str]) -> set[str]:
    """The speed units (``m/s``, ``km/h``, ``mph``) named in a header's tokens."""
    return {_SPEED_UNITS[t][0] for t in tokens if t in _SPEED_UNITS}


def read_csv(path: str | os.PathLike[str]) -> DriveCycle:
    """Read a drive cycle from a CSV file with a header row.

    Columns: one time column in seconds (header containing ``time``, or ``t``, with an
    optional unit ``s``: ``time_s``, ``time [s]``, ``t_s``) and one speed column whose header
    states its unit: m/s (``speed_mps``, ``v [m/s]``, ``speed_m/s``), km/h (``speed_kmh``,
    ``speed [km/h]``, ``kph``) or mph (``speed_mph``, ``[mph]``). Other columns are ignored.
    Speeds are converted to m/s (mph with :data:`MPH_TO_MPS`, km/h with 1/3.6). The cycle is
    named after the file stem.

    Raises
    ------
    InputError
        If the file is missing, the time or speed column cannot be identified (no column, or
        several), the speed unit is unknown or ambiguous, a value is not a finite number, or
        the data are invalid (fewer than 2 samples, time not strictly increasing, speed < 0).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"drive cycle file not found (looked at {path})", source=path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            rows = [row for row in csv.reader(fh) if any(cell.strip() for cell in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read as a CSV text file: {exc}", source=path) from exc
    if not rows:
        raise InputError(f"the file is empty; expected a header row ({_ACCEPTED_CSV_HEADERS})",
                         source=path)
    headers = [h.strip() for h in rows[0]]
    tokens = [_tokens(h) for h in headers]

    time_cols = [i for i, tok in enumerate(tokens) if _is_time_header(tok)]
    if len(time_cols) != 1:
        what = "no time column" if not time_cols else (
            "several time columns (" + ", ".join(repr(headers[i]) for i in time_cols) + ")")
        raise InputError(
            f"{what} in header {headers}; accepted headers: {_ACCEPTED_CSV_HEADERS}",
            source=path,
            key="column time",
        )
    t_col = time_cols[0]
    time_units = [t for t in tokens[t_col][1:] if t != "time"]
    if any(u not in _TIME_UNITS for u in time_units):
        raise InputError(
            f"time must be in seconds; cannot read the unit of column {headers[t_col]!r} "
            f"(accepted: {_ACCEPTED_CSV_HEADERS})",
            source=path,
            key=f"column {headers[t_col]}",
        )

    speed_cols: list[tuple[int, str]] = []
    for i, tok in enumerate(tokens):
        if i == t_col:
            continue
        units = _speed_units(tok)
        if len(units) > 1:
            raise InputError(
                f"ambiguous speed unit in column {headers[i]!r}: it names "
                f"{' and '.join(sorted(units))}; accepted headers: {_ACCEPTED_CSV_HEADERS}",
                source=path,
                key=f"column {headers[i]}",
            )
        if units:
            speed_cols.append((i, units.pop()))
        elif tok and tok[0] in _SPEED_WORDS:
            raise InputError(
                f"cannot determine the speed unit of column {headers[i]!r}; "
                f"accepted headers: {_ACCEPTED_CSV_HEADERS}",
                source=path,
                key=f"column {headers[i]}",
            )
    if len(speed_cols) != 1:
        what = "no speed column with a unit" if not speed_cols else (
            "several speed columns ("
            + ", ".join(repr(headers[i]) for i, _ in speed_cols) + "); keep only one")
        raise InputError(
            f"{what} in header {headers}; accepted headers: {_ACCEPTED_CSV_HEADERS}",
            source=path,
            key="column speed",
        )
    v_col, unit = speed_cols[0]
    factor = {"m/s": 1.0, "km/h": KMH_TO_MPS, "mph": MPH_TO_MPS}[unit]

    columns: dict[int, list[float]] = {t_col: [], v_col: []}
    for row_no, row in enumerate(rows[1:], start=1):
        for col in (t_col, v_col):
            cell = row[col].strip() if col < len(row) else ""
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise InputError(
                    f"data row {row_no} (line {row_no + 1}) holds {cell!r}, not a finite number",
                    source=path,
                    key=f"column {headers[col]}",
                )
            columns[col].append(value)
    time_s = np.array(columns[t_col], dtype=float)
    speed_mps = np.array(columns[v_col], dtype=float) * factor
    _validate(time_s, speed_mps, source=path, time_key=f"column {headers[t_col]}",
              speed_key=f"column {headers[v_col]}", speed_factor=factor, speed_unit=unit)
    return DriveCycle(name=path.stem, time_s=time_s, speed_mps=speed_mps)


# --------------------------------------------------------------------------------------------
# Names, files and the paper's study
# --------------------------------------------------------------------------------------------


def is_cycle_file(name_or_path: str | os.PathLike[str]) -> bool:
    """Whether ``name_or_path`` is the path of a cycle file (a :class:`~pathlib.Path`, or text
    that :func:`~emato_sumo.core.io.names_a_file`), not one of :data:`CYCLE_NAMES`."""
    if isinstance(name_or_path, os.PathLike):
        return True
    text = str(name_or_path)
    return text.strip().upper() not in CYCLE_NAMES and names_a_file(text)


def paper_cycle(name_or_path: str) -> str | None:
    """The paper cycle a cycle name (``HWFET``) or file (``.../CYC_HWFET.mat``, by its stem)
    stands for, or None for any other cycle."""
    text = str(name_or_path)
    return _paper_name(Path(text).stem if is_cycle_file(text) else text)


def _paper_name(name: str) -> str | None:
    """The paper cycle name for a cycle name or ADVISOR file stem, or None."""
    upper = name.strip().upper()
    if upper in PAPER_WINDOWS_S:
        return upper
    for cycle in CYCLE_NAMES:
        if upper == _file_stem(cycle):
            return cycle
    return None


def _file_stem(name: str) -> str:
    return f"CYC_{name}_SAMPLE" if name in _SAMPLE_CYCLES else f"CYC_{name}"


def cycle_file_names(name: str) -> tuple[str, ...]:
    """The file names a folder may hold a paper cycle under, in the order they are looked for:
    the ADVISOR stem (``CYC_<NAME>``, ``CYC_<NAME>_SAMPLE`` for the two Indian cycles) as
    ``.mat`` then ``.csv``, then the package's ``<NAME>.csv`` then ``<NAME>.mat``."""
    stem = _file_stem(name)
    return (f"{stem}.mat", f"{stem}.csv", f"{name}.csv", f"{name}.mat")


def cycle_file(name: str, cycles_dir: str | os.PathLike[str] | None = None) -> Path:
    """The file of a paper cycle: the first of :func:`cycle_file_names` in its folder.

    ``name`` is one of :data:`CYCLE_NAMES` (case-insensitive). The folder is ``cycles_dir``;
    when that is None, the folder the environment variable ``EMATO_CYCLES`` names; when that
    is unset or empty, the packaged cycles :data:`PACKAGED_DIR`.

    Raises
    ------
    InputError
        If the name is unknown or the folder holds no file of the cycle.
    """
    upper = name.strip().upper()
    if upper not in CYCLE_NAMES:
        raise InputError(
            f"unknown drive cycle {name!r}; allowed names: {', '.join(CYCLE_NAMES)} "
            "(or give the path of a .mat or .csv file)",
            source="drive cycle",
            key=name,
        )
    if cycles_dir is not None:
        folder, where, hint = Path(cycles_dir).expanduser(), str(cycles_dir), ""
    elif env := os.environ.get(CYCLES_ENV, "").strip():
        folder, where = Path(env).expanduser(), f"{CYCLES_ENV}={env}"
        hint = f"; unset {CYCLES_ENV} to use the packaged cycles"
    else:
        folder, where, hint = PACKAGED_DIR, "the packaged cycles", ""
    names = cycle_file_names(upper)
    for file_name in names:
        if (folder / file_name).is_file():
            return folder / file_name
    raise InputError(
        f"the paper's cycle {upper} is not in {where} (looked in {folder} for {', '.join(names)}); "
        f"the folder must hold ADVISOR .mat files (variable cyc_mph) or CSV files under one of these names{hint}"
    )


def _read_file(path: Path) -> DriveCycle:
    """A cycle file read by its suffix: :func:`read_mat` or :func:`read_csv`."""
    suffix = path.suffix.lower()
    if suffix == ".mat":
        cycle = read_mat(path)
    elif suffix == ".csv":
        cycle = read_csv(path)
    else:
        raise InputError(
            f"unsupported drive cycle file type {path.suffix!r}; use a .mat (ADVISOR "
            "cyc_mph) or .csv file",
            source=path,
        )
    logger.debug("loaded drive cycle %s from %s (%d samples)", cycle.name, path, len(cycle.time_s))
    return cycle


def load(name_or_path: str | os.PathLike[str],
         cycles_dir: str | os.PathLike[str] | None = None) -> DriveCycle:
    """Load a drive cycle by paper name or by file path.

    A file (:func:`is_cycle_file`: a :class:`~pathlib.Path`, or a string with a suffix or a
    folder) is read directly (:func:`read_mat` / :func:`read_csv` by suffix; the cycle
    is named after the file stem). Any other string is a cycle name resolved with
    :func:`cycle_file` (the cycle is then named with its canonical upper-case name).
    Speeds are returned in m/s, times in s.

    Raises
    ------
    InputError
        As :func:`cycle_file`, :func:`read_mat` and :func:`read_csv`; also for a file whose
        suffix is neither ``.mat`` nor ``.csv``.
    """
    if is_cycle_file(name_or_path):
        return _read_file(Path(name_or_path).expanduser())
    path = cycle_file(str(name_or_path), cycles_dir)
    return dataclasses.replace(_read_file(path), name=str(name_or_path).strip().upper())


def load_paper_windows(names: Sequence[str] = CYCLE_NAMES,
                       cycles_dir: str | os.PathLike[str] | None = None,
                       dt_s: float = 0.1) -> list[LeaderProfile]:
    """The leader profiles of the paper's ACC study: each cycle resampled to ``dt_s`` [s]
    and cut to its paper window (:data:`PAPER_WINDOWS_S`).

    Each cycle is simulated independently; the study's combined distance [m] and duration
    [s] are the sums :func:`total_distance_m` and :func:`total_duration_s` (all seven
    cycles: 47932.45 m, 4836.3 s).
    """
    return [load(name, cycles_dir).resample(dt_s).paper_window() for name in names]


def total_distance_m(profiles: Iterable[LeaderProfile]) -> float:
    """Sum of the profiles' leader distances [m]."""
    return float(sum(p.distance_m for p in profiles))


def total_duration_s(profiles: Iterable[LeaderProfile]) -> float:
    """Sum of the profiles' recorded durations [s] (see :attr:`LeaderProfile.duration_s`)."""
    return float(sum(p.duration_s for p in profiles))
