"""Vehicle models: longitudinal resistance, the differentiable fuel-rate model, bounds.

This module is the single definition of the vehicle physics used by the planners, the
EMATO NLP, the simulator bookkeeping and the tests (docs/method.md section 2, decision 2):

* resistance acceleration ``a_r = k1 v^2 + k2 cos(theta) + k3 sin(theta)`` [m/s^2],
  slope ``theta`` in radians;
* force balance ``a = a_t - a_b - a_r`` (apparent, traction and brake acceleration);
* fuel rate ``f_r = o0 + o1 v + o2 v^2 + o3 v^3 + o4 v^4 + (c0 + c1 v + c2 v^2) a_t`` [mL/s],
  with the idle clamp ``max(idle, f_r)`` for the accounting of executed motion;
* the discrete state transition ``s += v dt + a dt^2/2``, ``v += a dt``, ``a += j dt``.

Every formula is written once and evaluates on Python floats, numpy arrays and CasADi
``SX``/``MX``/``DM`` symbols alike.

Models are loaded by name (``sedan``, ``truck``: the presets shipped in
``emato_sumo/world/data/vehicles``) or from a YAML file of the same layout.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, model_validator

from emato_sumo.core.config import StrictModel, nested_validation_error, parse, read_yaml
from emato_sumo.core.io import names_a_file
from emato_sumo.errors import InputError

PRESET_DIR = Path(__file__).parent / "data" / "vehicles"
PRESETS = ("sedan", "truck")
KMH_PER_MPS = 3.6  # speed [km/h] = speed [m/s] * KMH_PER_MPS
ML_PER_L = 1000.0


def fuel_volume_ml(mass_g: Any, density_gpl: float) -> Any:
    """Volume [mL] of fuel of mass ``mass_g`` [g] at density ``density_gpl`` [g/L] (also per
    second: g/s -> mL/s)."""
    return mass_g / density_gpl * ML_PER_L


def fuel_mass_g(volume_ml: Any, density_gpl: float) -> Any:
    """Mass [g] of ``volume_ml`` [mL] of fuel at density ``density_gpl`` [g/L], the inverse of
    :func:`fuel_volume_ml`."""
    return volume_ml / ML_PER_L * density_gpl


def math_module(*values: Any) -> ModuleType:
    """The module whose ``cos``/``sin``/``fmax`` apply to ``values``: casadi or numpy."""
    for value in values:
        if type(value).__module__.startswith("casadi"):
            import casadi

            return casadi
    return np


def fmax(a: Any, b: Any) -> Any:
    """Element-wise maximum on floats, numpy arrays and CasADi symbols."""
    lib = math_module(a, b)
    return lib.fmax(a, b) if lib is not np else np.maximum(a, b)


Grade = tuple[Any, Any]  # (cos(theta), sin(theta)) of a slope theta


def grade_of(slope_rad: Any, *operands: Any) -> Grade:
    """The cosine and sine of the slope ``slope_rad`` [rad], the terms the resistance and the
    highway's path speed take (floats, arrays, CasADi: CasADi's functions when the slope or one
    of the ``operands`` the terms are combined with is a CasADi value)."""
    lib = math_module(slope_rad, *operands)
    return lib.cos(slope_rad), lib.sin(slope_rad)


def transition(s: Any, v: Any, a: Any, j: Any, dt: float) -> tuple[Any, Any, Any]:
    """One step of the discrete longitudinal dynamics (docs/method.md section 2.6).

    ``s`` [m], ``v`` [m/s], ``a`` [m/s^2], ``j`` [m/s^3], ``dt`` [s]; returns the next
    ``(s, v, a)``: ``s + v dt + a dt^2/2`` (no jerk term), ``v + a dt``, ``a + j dt``.
    """
    return s + v * dt + 0.5 * a * dt * dt, v + a * dt, a + j * dt


Interval = tuple[float, float]


class Resistance(StrictModel):
    """Coefficients of ``a_r = k1 v^2 + k2 cos(theta) + k3 sin(theta)``."""

    k1_per_m: float = Field(ge=0, le=0.01, description="aerodynamic term, 0.5 Cd rho A / M [1/m]")
    k2_mps2: float = Field(ge=0, le=5, description="rolling term mu g [m/s^2]")
    k3_mps2: float = Field(gt=0, le=20, description="grade term g [m/s^2]")

    def acceleration(self, v_mps: Any, slope_rad: Any, grade: Grade | None = None) -> Any:
        """``a_r = k1 v^2 + k2 cos(theta) + k3 sin(theta)`` [m/s^2] (floats, arrays, CasADi);
        ``grade``: the slope's cosine and sine when the caller has them (:func:`grade_of`)."""
        cos_theta, sin_theta = grade_of(slope_rad, v_mps) if grade is None else grade
        return self.k1_per_m * v_mps * v_mps + self.k2_mps2 * cos_theta + self.k3_mps2 * sin_theta


class Physical(StrictModel):
    """Physical vehicle data from which the resistance coefficients follow (paper Eq. k)."""

    mass_kg: float = Field(gt=0, le=100_000, description="vehicle mass M [kg]")
    frontal_area_m2: float = Field(gt=0, le=20, description="frontal area A [m^2]")
    drag_coefficient: float = Field(gt=0, le=3, description="aerodynamic drag coefficient Cd [-]")
    rolling_coefficient: float = Field(ge=0, le=0.5, description="rolling resistance coefficient mu [-]")
    air_density_kgpm3: float = Field(default=1.184, gt=0, le=2, description="air density rho [kg/m^3]")
    gravity_mps2: float = Field(default=9.81, gt=0, le=20, description="gravitational acceleration g [m/s^2]")

    def road_load(self) -> Resistance:
        """``k1 = Cd rho A / (2 M)``, ``k2 = mu g``, ``k3 = g``."""
        return Resistance(
            k1_per_m=0.5 * self.drag_coefficient * self.air_density_kgpm3 * self.frontal_area_m2 / self.mass_kg,
            k2_mps2=self.rolling_coefficient * self.gravity_mps2,
            k3_mps2=self.gravity_mps2,
        )


class FuelPolynomial(StrictModel):
    """``f_r(v, a_t) = sum_i o_i v^i + (c0 + c1 v + c2 v^2) a_t`` [mL/s] and the idle rate."""

    o: tuple[float, float, float, float, float] = Field(description="o0 ... o4: the rate without traction, o0 + o1 v + ... + o4 v^4 "
                                                        "[mL/s, mL/s per (m/s)^i]")
    c: tuple[float, float, float] = Field(description="c0, c1, c2: the rate per unit traction, (c0 + c1 v + c2 v^2) a_t "
                                          "[mL/s per m/s^2, per (m/s)^i]")
    idle_mlps: float = Field(ge=0, le=100, description="idle fuel rate, lower clamp of the accounting [mL/s]")
    braking: Literal["idle_clamp", "fuel_cut"] = Field(
        default="idle_clamp",
        description="accounting of executed motion: idle_clamp = max(idle, f(v, max(0, a + a_r))) (decision 2, the paper); "
        "fuel_cut = max(0, f(v, a + a_r)), the polynomial continued to negative traction down to a fuel cut "
        "(what SUMO's HBEFA classes do; set by `fit` for them)",
    )


MAX_SPEED_MPS = 60.0  # the highest speed bound of a vehicle file; the vType speed of externally driven vehicles
MAX_ACCELERATION_MPS2 = 20.0


def _interval(low: float, high: float, unit: str) -> Any:
    return Annotated[tuple[Annotated[float, Field(ge=low, le=high)], Annotated[float, Field(ge=low, le=high)]],
                     Field(description=f"[lower, upper] [{unit}], each in [{low:g}, {high:g}], lower below upper")]


SpeedInterval = _interval(0.0, MAX_SPEED_MPS, "m/s")
MagnitudeInterval = _interval(0.0, MAX_ACCELERATION_MPS2, "m/s^2")
AccelerationInterval = _interval(-MAX_ACCELERATION_MPS2, MAX_ACCELERATION_MPS2, "m/s^2")


class Limits(StrictModel):
    """Bounds every plan respects (docs/method.md sections 2.3 and 5.2)."""

    v_mps: SpeedInterval = Field(default=(0.0, 27.0), description="speed bounds [m/s]")
    a_traction_mps2: MagnitudeInterval = Field(default=(0.0, 3.0), description="traction acceleration bounds a_t [m/s^2]")
    a_brake_mps2: MagnitudeInterval = Field(default=(0.0, 5.0), description="brake acceleration bounds a_b [m/s^2]")
    a_mps2: AccelerationInterval = Field(default=(-3.0, 2.0), description="apparent acceleration bounds a [m/s^2]")
    jerk_max_mps3: float = Field(gt=0, le=100, description="jerk bound, |j| <= jerk_max [m/s^3]")

    @model_validator(mode="after")
    def _ordered(self) -> "Limits":
        for name in ("v_mps", "a_traction_mps2", "a_brake_mps2", "a_mps2"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"{name}: lower bound {low} must be below upper bound {high}")
        return self


class SumoType(StrictModel):
    """How SUMO represents and scores the vehicle."""

    emission_class: str = Field(description="one of SUMO's emission classes, e.g. HBEFA4/PC_petrol_Euro-4 (checked with SUMO's list)")
    fuel: Literal["petrol", "diesel"] = Field(description="the fuel SUMO's class burns")
    fuel_density_gpl: float = Field(gt=0, le=2000, description="fuel density [g/L], converts SUMO's mg/s to mL/s (petrol 745, diesel 835)")
    length_m: float = Field(gt=0, le=30, description="body length in SUMO [m]")
    width_m: float = Field(gt=0, le=4, description="body width in SUMO [m]")


class FitRegion(StrictModel):
    """A (speed, traction) cell of a fit's residuals."""

    v_mps: Interval = Field(description="speed range of the cell [m/s]")
    a_traction_mps2: Interval = Field(description="traction range of the cell [m/s^2]")
    mean_abs_error_pct: float = Field(description="mean absolute percentage error of the fit in the cell [%]")
    points: int = Field(description="fitted points in the cell")


class FitReport(StrictModel):
    """Where a fitted fuel polynomial comes from and how well it fits (see emato_sumo.energy)."""

    source: str = Field(description="what was fitted, e.g. 'SUMO emissionsMap HBEFA4/PC_petrol_Euro-4'")
    accuracy_pct: float = Field(description="100 % minus the mean absolute percentage error over the fitted points")
    points: int = Field(ge=0, description="points the polynomial was fitted to")
    metric: str = Field(default="100 % - MAPE over points with v > 0, a_t > 0 and a rate above idle",
                        description="how accuracy_pct is measured")
    worst_regions: tuple[FitRegion, ...] = Field(default=(), description="the (speed, traction) cells the fit misses most")


class VehicleModel(StrictModel):
    """A vehicle: resistance, fuel model, bounds and its SUMO representation.

    Give ``resistance`` directly, or ``physical`` data from which it is computed. The
    coefficients are the attribute ``road_load``; ``resistance(v, theta)`` evaluates them.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)

    name: str = Field(description="the vehicle's name (summary column `vehicle`; selects vehicle-dependent weight presets)")
    description: str = Field(default="", description="one line about the vehicle")
    physical: Physical | None = Field(default=None, description="physical data, where known; the resistance follows from them "
                                      "(fit writes them; the sedan has none: its model gives only k1 and k2)")
    road_load: Resistance = Field(alias="resistance", description="the resistance coefficients (may be left out when `physical` is given)")
    fuel: FuelPolynomial = Field(description="the fuel model the planners and the bookkeeping use")
    limits: Limits = Field(description="the bounds every plan respects")
    sumo: SumoType = Field(description="how SUMO represents and scores the vehicle")
    fit: FitReport | None = Field(default=None, description="where a fitted fuel model comes from (written by fit)")

    @model_validator(mode="before")
    @classmethod
    def _resistance_from_physical(cls, data: Any) -> Any:
        if isinstance(data, dict) and "resistance" not in data:
            if not isinstance(data.get("physical"), dict):
                raise ValueError("give 'resistance' (k1_per_m, k2_mps2, k3_mps2) or 'physical' vehicle data")
            try:
                physical = Physical.model_validate(data["physical"])
            except ValidationError as exc:  # reported under the key 'physical' (e.g. 'physical.mass_kg')
                raise nested_validation_error(exc, ("physical",)) from None
            data = {**data, "resistance": physical.road_load().model_dump()}
        return data

    @model_validator(mode="after")
    def _physical_matches_resistance(self) -> "VehicleModel":
        if self.physical is not None:
            implied = self.physical.road_load()
            for name in ("k1_per_m", "k2_mps2", "k3_mps2"):
                given, expected = getattr(self.road_load, name), getattr(implied, name)
                if abs(given - expected) > 1e-9 * max(1.0, abs(expected)):
                    raise ValueError(
                        f"resistance.{name} = {given:g} contradicts the physical data, which give {expected:g}; "
                        "give one of 'resistance' and 'physical', or make them agree"
                    )
        return self

    # -- physics -------------------------------------------------------------------------

    def resistance(self, v_mps: Any, slope_rad: Any, grade: Grade | None = None) -> Any:
        """Resistance acceleration ``k1 v^2 + k2 cos(theta) + k3 sin(theta)`` [m/s^2] (``grade``:
        see :meth:`Resistance.acceleration`)."""
        return self.road_load.acceleration(v_mps, slope_rad, grade)

    def fuel_rate(self, v_mps: Any, a_traction_mps2: Any) -> Any:
        """The raw fuel polynomial ``f_r(v, a_t)`` [mL/s] (no idle clamp; may be negative)."""
        o0, o1, o2, o3, o4 = self.fuel.o
        c0, c1, c2 = self.fuel.c
        v = v_mps
        return o0 + v * (o1 + v * (o2 + v * (o3 + v * o4))) + (c0 + v * (c1 + v * c2)) * a_traction_mps2

    def fuel_rate_clamped(self, v_mps: Any, a_traction_mps2: Any) -> Any:
        """Fuel rate with the idle clamp ``max(idle, f_r(v, a_t))`` [mL/s]."""
        return fmax(self.fuel.idle_mlps, self.fuel_rate(v_mps, a_traction_mps2))

    def traction_brake(self, v_mps: Any, a_mps2: Any, slope_rad: Any, grade: Grade | None = None) -> tuple[Any, Any, Any]:
        """Split an apparent acceleration into ``(a_t, a_b, a_r)`` [m/s^2] (decision 2).

        ``a_t = max(0, a + a_r)`` and ``a_b = max(0, -(a + a_r))``, so ``a = a_t - a_b - a_r``
        (``grade``: see :meth:`Resistance.acceleration`).
        """
        a_r = self.resistance(v_mps, slope_rad, grade)
        demand = a_mps2 + a_r
        return fmax(0.0, demand), fmax(0.0, -demand), a_r

    def speed_change_fuel_ml(self, v_from_mps: Any, v_to_mps: Any) -> Any:
        """Fuel [mL] the model's traction term charges for a speed change, ``int c(v) dv`` from
        ``v_from`` to ``v_to`` (``c = c0 + c1 v + c2 v^2``), whatever the time it takes: the
        executed fuel is ``int (f(v) + c(v) a) dt`` plus what braking, coasting and the
        idle clamp add, with ``f`` the raw cruise rate, so this is the kinetic energy's part."""
        c0, c1, c2 = self.fuel.c

        def primitive(v: Any) -> Any:
            return v * (c0 + v * (0.5 * c1 + v * c2 / 3.0))

        return primitive(v_to_mps) - primitive(v_from_mps)

    def with_reference_highway_fuel(self, o4_squared: bool, idle_clamp: bool = True) -> "VehicleModel":
        """This vehicle with the reference's highway fuel quirks (docs/method.md decisions 1, 2):
        ``o4_squared``: the term ``o4 v^2`` in place of ``o4 v^4`` (its typo; as a model, ``o4``
        added to ``o2`` and ``o4 = 0``); ``idle_clamp=False``: the rate floored at 0 instead of the
        idle rate (the reference did not clamp at all; the two differ only where the polynomial
        is negative, the sedan coasting above 24.7 m/s). The vehicle itself when neither applies."""
        fuel = self.fuel
        if o4_squared:
            o0, o1, o2, o3, o4 = fuel.o
            fuel = fuel.model_copy(update={"o": (o0, o1, o2 + o4, o3, 0.0)})
        if not idle_clamp:
            fuel = fuel.model_copy(update={"idle_mlps": 0.0})
        return self if fuel is self.fuel else self.model_copy(update={"fuel": fuel})

    def executed_fuel_rate(self, v_mps: Any, a_mps2: Any, slope_rad: Any, grade: Grade | None = None) -> Any:
        """Fuel rate [mL/s] of executed motion (decision 2): the clamped model at
        ``a_t = max(0, a + a_r)``; with ``fuel.braking = fuel_cut`` the polynomial at the
        signed traction demand ``a + a_r``, floored at zero (``grade``: see
        :meth:`Resistance.acceleration`)."""
        if self.fuel.braking == "fuel_cut":
            return fmax(0.0, self.fuel_rate(v_mps, a_mps2 + self.resistance(v_mps, slope_rad, grade)))
        a_t, _, _ = self.traction_brake(v_mps, a_mps2, slope_rad, grade)
        return self.fuel_rate_clamped(v_mps, a_t)


@lru_cache(maxsize=64)
def _parse_file(path: Path, mtime_ns: int) -> VehicleModel:
    return parse(VehicleModel, read_yaml(path, what="vehicle file"), source=path)


def _load_file(path: Path) -> VehicleModel:
    """Parse a vehicle file once per modification (cached on path and mtime)."""
    if not path.is_file():
        read_yaml(path, what="vehicle file")  # says why: missing, or a folder
    return _parse_file(path, path.stat().st_mtime_ns)


def is_vehicle_file(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` is the path of a vehicle file (:func:`~emato_sumo.core.io.names_a_file`), not a preset."""
    text = str(name_or_path)
    return text not in PRESETS and names_a_file(text)


def load(name_or_path: str | Path) -> VehicleModel:
    """Load a vehicle model by preset name (``sedan``, ``truck``) or from a YAML file."""
    text = str(name_or_path)
    if text in PRESETS:
        return _load_file(PRESET_DIR / f"{text}.yaml")
    if is_vehicle_file(text):
        return _load_file(Path(text).resolve())
    raise InputError(
        f"unknown vehicle {text!r}: use a preset ({', '.join(PRESETS)}) or the path of a vehicle YAML file",
        key="vehicle",
    )


__all__ = [
    "PRESETS",
    "FuelPolynomial",
    "Grade",
    "Limits",
    "Physical",
    "Resistance",
    "SumoType",
    "VehicleModel",
    "fmax",
    "fuel_volume_ml",
    "grade_of",
    "is_vehicle_file",
    "load",
    "math_module",
    "transition",
]
