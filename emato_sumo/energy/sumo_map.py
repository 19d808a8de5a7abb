"""Fuel-rate samples of a SUMO emission class, from SUMO's ``emissionsMap`` tool.

``emissionsMap`` evaluates an emission class on a speed x acceleration x slope grid and
writes ``v;a;slope;pollutant;value`` rows (slope in degrees; fuel in mg/s, the same model as
``vehicle.getFuelConsumption``). Each point becomes ``(v, a_t, rate)`` with the traction
acceleration ``a_t = a + a_r(v, theta)`` of the vehicle's resistance and the rate in mL/s
by the fuel density (g/L = mg/mL).
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from emato_sumo.errors import InputError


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
            raise InputError("the grid must contain v = 0, a = 0, slope = 0 (the idle point)", key="--grid")
        return float(self.rate_mlps[at_rest][0])


def emissions_map(emission_class: str, density_g_per_l: float, grid: Grid = Grid()) -> FuelSamples:
    """Run ``emissionsMap`` for ``emission_class`` and return its fuel rates in mL/s."""
    import sumolib

    with tempfile.TemporaryDirectory(prefix="emato_fit_") as folder:
        out = Path(folder) / "map.csv"
        command = [sumolib.checkBinary("emissionsMap"), "-e", emission_class, "-o", str(out), *grid.options()]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0 or not out.is_file():
            message = (done.stderr or done.stdout).strip().splitlines()
            raise InputError(f"SUMO's emissionsMap rejected emission class {emission_class!r}: {message[0] if message else 'no output'}",
                             key="--emission-class")
        table = pd.read_csv(out, sep=";", names=["v", "a", "slope", "pollutant", "value"])
    fuel = table[table["pollutant"] == "fuel"]
    if fuel.empty:
        raise InputError(f"emission class {emission_class!r} reports no fuel consumption", key="--emission-class")
    return FuelSamples(fuel["v"].to_numpy(float), fuel["a"].to_numpy(float), np.radians(fuel["slope"].to_numpy(float)),
                       fuel["value"].to_numpy(float) / density_g_per_l)
