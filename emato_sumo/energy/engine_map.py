"""Fuel-rate samples from an engine map through the ECO gear policy (paper Section II).

An engine map is a CSV on a full grid of engine speed x torque with one fuel column:
``fuel_mlps`` [mL/s], ``fuel_gps`` [g/s] or ``fuel_kgph`` [kg/h] (converted by the fuel
density), or ``bsfc_g_per_kwh`` (brake-specific consumption; rate = BSFC x power). Cells
beyond the full-load curve are left empty. The map is interpolated bilinearly.

For a vehicle state ``(v, a_t)`` the wheels need the force ``M a_t`` (``a_t`` already holds
the resistance), i.e. the torque ``M a_t r_w``; in gear ``g`` the engine turns at
``v / r_w * i_g * i_f`` and delivers ``M a_t r_w / (i_g i_f eta)``. The **ECO gear policy**
takes, among the gears whose operating point lies inside the map, the one with the lowest
fuel rate; states no gear can serve are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from emato_sumo.errors import InputError
from emato_sumo.world.vehicles import fuel_volume_ml

RAD_PER_S_PER_RPM = 2.0 * np.pi / 60.0
FUEL_COLUMNS = ("fuel_mlps", "fuel_gps", "fuel_kgph", "bsfc_g_per_kwh")


@dataclass(frozen=True)
class EngineMap:
    """Fuel rate [mL/s] on a grid of engine speed [rpm] x torque [N m] (NaN: beyond full load)."""

    speed_rpm: np.ndarray
    torque_nm: np.ndarray
    fuel_mlps: np.ndarray  # (speeds, torques)

    def rate(self, speed_rpm: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        """Bilinear interpolation [mL/s]; NaN outside the map or next to an empty cell."""
        from scipy.interpolate import RegularGridInterpolator

        interpolate = RegularGridInterpolator((self.speed_rpm, self.torque_nm), self.fuel_mlps, bounds_error=False, fill_value=np.nan)
        points = np.stack(np.broadcast_arrays(np.asarray(speed_rpm, dtype=float), np.asarray(torque_nm, dtype=float)), axis=-1)
        return interpolate(points)

    @property
    def idle_mlps(self) -> float:
        """The rate at the lowest speed and zero torque."""
        if self.torque_nm[0] > 0:
            raise InputError("the engine map has no zero-torque column, so its idle rate is unknown", key="torque_nm")
        return float(self.fuel_mlps[0, 0])


def read_engine_map(path: str | Path, density_gpl: float) -> EngineMap:
    """Read an engine-map CSV (see the module doc); errors name the file and the column."""
    path = Path(path)
    try:
        table = pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"cannot read the engine map: {exc}", source=str(path)) from None
    missing = [c for c in ("speed_rpm", "torque_nm") if c not in table.columns]
    fuel_columns = [c for c in FUEL_COLUMNS if c in table.columns]
    if missing or len(fuel_columns) != 1:
        need = ", ".join(missing) if missing else f"exactly one of {', '.join(FUEL_COLUMNS)}"
        raise InputError(f"columns found: {', '.join(map(str, table.columns))}; needed: {need}", source=str(path), key="columns")
    fuel_column = fuel_columns[0]
    for column in ("speed_rpm", "torque_nm", fuel_column):
        numbers = pd.to_numeric(table[column], errors="coerce")
        bad = numbers.isna() & table[column].notna()
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise InputError(f"row {row + 2} holds {table[column].iloc[row]!r}, not a number", source=str(path), key=column)
        table[column] = numbers
    for column in ("speed_rpm", "torque_nm"):
        if not np.all(np.isfinite(table[column].to_numpy(float))):
            raise InputError("every row needs a finite value", source=str(path), key=column)
    if (table["speed_rpm"] <= 0).any() or (table["torque_nm"] < 0).any():
        raise InputError("speeds must be positive and torques non-negative", source=str(path), key="speed_rpm/torque_nm")
    speeds, torques = np.unique(table["speed_rpm"].to_numpy(float)), np.unique(table["torque_nm"].to_numpy(float))
    if len(table) != len(speeds) * len(torques) or table.duplicated(["speed_rpm", "torque_nm"]).any():
        raise InputError(f"the map must be a full grid: {len(speeds)} speeds x {len(torques)} torques = {len(speeds) * len(torques)} rows, "
                         f"found {len(table)} (leave the fuel value empty beyond full load)", source=str(path), key="speed_rpm/torque_nm")
    if len(speeds) < 2 or len(torques) < 2:
        raise InputError("the map needs at least two speeds and two torques", source=str(path), key="speed_rpm/torque_nm")
    grid = table.set_index(["speed_rpm", "torque_nm"])[fuel_column].unstack().reindex(index=speeds, columns=torques).to_numpy(float)
    if np.nanmin(grid) < 0:
        raise InputError("fuel values must be non-negative", source=str(path), key=fuel_column)
    power_kw = (speeds[:, None] * RAD_PER_S_PER_RPM) * torques[None, :] / 1000.0
    grams_per_s = {"fuel_mlps": None, "fuel_gps": grid, "fuel_kgph": grid / 3.6, "bsfc_g_per_kwh": grid * power_kw / 3600.0}[fuel_column]
    rate = grid if grams_per_s is None else fuel_volume_ml(grams_per_s, density_gpl)
    return EngineMap(speeds, torques, rate)


@dataclass(frozen=True)
class Driveline:
    """Gear ratios, final drive, wheel radius [m], transmission efficiency and vehicle mass [kg]."""

    gear_ratios: tuple[float, ...]
    final_drive: float
    wheel_radius_m: float
    efficiency: float
    mass_kg: float

    def __post_init__(self) -> None:
        checks = {"--gear-ratios": all(g > 0 for g in self.gear_ratios) and len(self.gear_ratios) > 0,
                  "--final-drive": self.final_drive > 0, "--wheel-radius-m": self.wheel_radius_m > 0,
                  "--efficiency": 0 < self.efficiency <= 1, "--mass-kg": self.mass_kg > 0}
        for key, ok in checks.items():
            if not ok:
                raise InputError("must be positive (efficiency in (0, 1], at least one gear)", key=key)

    def operating_points(self, v_mps: np.ndarray, a_traction_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Engine speed [rpm] and torque [N m] in every gear: arrays (gears, points)."""
        ratios = np.asarray(self.gear_ratios)[:, None] * self.final_drive
        speed = np.asarray(v_mps, dtype=float)[None, :] / self.wheel_radius_m * ratios / RAD_PER_S_PER_RPM
        torque = self.mass_kg * np.asarray(a_traction_mps2, dtype=float)[None, :] * self.wheel_radius_m / (ratios * self.efficiency)
        return speed, torque


def eco_gear(engine: EngineMap, driveline: Driveline, v_mps: np.ndarray, a_traction_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ECO gear (0-based; -1 where no gear can serve) and its fuel rate [mL/s] (NaN there)."""
    speed, torque = driveline.operating_points(v_mps, a_traction_mps2)
    rates = engine.rate(speed, torque)
    feasible = np.isfinite(rates)
    gear = np.where(feasible.any(axis=0), np.argmin(np.where(feasible, rates, np.inf), axis=0), -1)
    rate = np.where(gear >= 0, np.take_along_axis(rates, np.maximum(gear, 0)[None, :], axis=0)[0], np.nan)
    return gear, rate
