"""Fuel-rate samples of a SUMO emission class, from SUMO's ``emissionsMap`` tool.

``emissionsMap`` evaluates an emission class on a speed x acceleration x slope grid and
writes ``v;a;slope;pollutant;value`` rows (slope in degrees; fuel in mg/s, the same model as
``vehicle.getFuelConsumption``). Each point becomes ``(v, a_t, rate)`` with the traction
acceleration ``a_t = a + a_r(v, theta)`` of the vehicle's resistance and the rate in mL/s
by the fuel density (g/L = mg/mL).
"""

from __future__ import annotations

import difflib
import hashlib
import re
import subprocess
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from emato_sumo.core.io import cache_dir, scratch_dir, write_text_atomic
from emato_sumo.errors import InputError

_ONE_POINT = ["--v-min", "0", "--v-max", "0", "--v-step", "1", "--a-min", "0", "--a-max", "0", "--a-step", "1",
              "--s-min", "0", "--s-max", "0", "--s-step", "1"]
_MISSING_FOLDER = re.compile(r"Could not open file '(.+)/[^/]+' for writing")
MAX_GRID_POINTS = 1_000_000  # emissionsMap samples; the default grid has 37 x 25 x 13 = 12 025


def _emissions_map_binary() -> str:
    import sumolib

    return sumolib.checkBinary("emissionsMap")


@lru_cache(maxsize=1)
def emission_classes() -> frozenset[str]:
    """SUMO's emission classes (``HBEFA4/PC_petrol_Euro-4``, ...), as its ``emissionsMap``
    lists them without a simulation (``--iterate`` writes one map per class into a folder per
    model); cached per SUMO binary in the cache folder. PHEMlight classes, which need data
    files, are not listed (:func:`check_emission_class` asks SUMO about those one by one)."""
    binary = Path(_emissions_map_binary())
    stat = binary.stat()
    key = hashlib.sha256(f"{binary.resolve()}:{stat.st_size}:{stat.st_mtime_ns}".encode()).hexdigest()[:16]
    try:
        cached: Path | None = cache_dir("sumo") / f"emission_classes_{key}.txt"
    except InputError:  # an unusable cache folder is reported before a run (outputs.check_output_folders)
        cached = None
    if cached is not None and cached.is_file():
        return frozenset(cached.read_text().split())
    with scratch_dir("classes") as folder:
        for _ in range(50):  # emissionsMap writes <folder>/<model>/<class>.csv but creates no folder
            done = subprocess.run([str(binary), "--iterate", "-o", f"{folder}/", *_ONE_POINT], capture_output=True, text=True)
            missing = _MISSING_FOLDER.search(done.stderr + done.stdout)
            if done.returncode == 0 or missing is None:
                break
            Path(missing.group(1)).mkdir(parents=True)
        names = sorted(f"{path.parent.name}/{path.stem}" for path in Path(folder).glob("*/*.csv"))
    if not names:
        raise RuntimeError(f"emissionsMap --iterate listed no emission class: {done.stderr.strip()}")
    if cached is not None:
        write_text_atomic("\n".join(names) + "\n", cached)
    return frozenset(names)


def _complaint(done: subprocess.CompletedProcess, default: str) -> str:
    """The first line a finished SUMO tool wrote to stderr (else stdout), or ``default``."""
    lines = (done.stderr or done.stdout).strip().splitlines()
    return lines[0] if lines else default


@lru_cache(maxsize=64)
def _sumo_accepts(emission_class: str) -> str:
    """SUMO's complaint about ``emission_class`` ("" when emissionsMap evaluates it)."""
    with scratch_dir("emissions-map") as folder:
        done = subprocess.run([_emissions_map_binary(), "-e", emission_class, "-o", str(Path(folder) / "map.csv"), *_ONE_POINT],
                              capture_output=True, text=True)
    return "" if done.returncode == 0 else _complaint(done, "rejected")


def check_emission_class(emission_class: str) -> None:
    """Raise :class:`InputError` unless SUMO knows ``emission_class`` (names are case-sensitive)."""
    known = emission_classes()
    if emission_class in known or not _sumo_accepts(emission_class):
        return
    close = difflib.get_close_matches(emission_class, sorted(known), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    models = sorted({name.split("/")[0] for name in known})
    raise InputError(f"{emission_class!r} is not one of SUMO's {len(known)} emission classes (<model>/<class>, models "
                     f"{', '.join(models)}; e.g. HBEFA4/PC_petrol_Euro-4){hint}")


@dataclass(frozen=True)
class Grid:
    """The sampled grid: speeds [m/s], accelerations [m/s^2], slopes [deg] as (min, max, step)."""

    v_mps: tuple[float, float, float] = (0.0, 36.0, 1.0)
    a_mps2: tuple[float, float, float] = (-3.0, 3.0, 0.25)
    slope_deg: tuple[float, float, float] = (-6.0, 6.0, 1.0)

    def options(self) -> list[str]:
        """The ``emissionsMap`` options of this grid."""
        out = []
        for flag, (low, high, step) in (("v", self.v_mps), ("a", self.a_mps2), ("s", self.slope_deg)):
            if not (low <= high and step > 0):
                raise InputError(f"grid {flag}: need min <= max and step > 0, got {low:g}, {high:g}, {step:g}", key=f"--{flag}-grid")
            out += [f"--{flag}-min", f"{low:g}", f"--{flag}-max", f"{high:g}", f"--{flag}-step", f"{step:g}"]
        return out


@dataclass(frozen=True)
class FuelSamples:
    """Fuel rate [mL/s] at speed ``v_mps``, acceleration ``a_mps2`` and slope ``slope_rad``."""

    v_mps: np.ndarray
    a_mps2: np.ndarray
    slope_rad: np.ndarray
    rate_mlps: np.ndarray

    @property
    def idle_mlps(self) -> float:
        """The rate at standstill on the level, not accelerating."""
        at_rest = (self.v_mps == 0) & (self.a_mps2 == 0) & (self.slope_rad == 0)
        if not at_rest.any():
            raise InputError("the grid must contain v = 0, a = 0, slope = 0 (the idle point)", key="--v-grid/--a-grid/--slope-grid")
        return float(self.rate_mlps[at_rest][0])


def emissions_map(emission_class: str, density_gpl: float, grid: Grid = Grid()) -> FuelSamples:
    """Run ``emissionsMap`` for ``emission_class`` and return its fuel rates in mL/s."""
    with scratch_dir("emissions-map") as folder:
        out = Path(folder) / "map.csv"
        command = [_emissions_map_binary(), "-e", emission_class, "-o", str(out), *grid.options()]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0 or not out.is_file():
            raise InputError(f"SUMO's emissionsMap rejected emission class {emission_class!r}: {_complaint(done, 'no output')}",
                             key="--emission-class")
        import pandas as pd  # only to fit: the emission-class check of every scenario needs no pandas

        table = pd.read_csv(out, sep=";", names=["v", "a", "slope", "pollutant", "value"])
    fuel = table[table["pollutant"] == "fuel"]
    if fuel.empty:
        raise InputError(f"emission class {emission_class!r} reports no fuel consumption", key="--emission-class")
    return FuelSamples(fuel["v"].to_numpy(float), fuel["a"].to_numpy(float), np.radians(fuel["slope"].to_numpy(float)),
                       fuel["value"].to_numpy(float) / density_gpl)  # mg/s over g/L = mg/mL: mL/s
