"""SUMO's own drivers: the ``sumo_driver:`` block and the vType it gives a vehicle.

Algorithm ``SUMO`` (every kind) hands the ego to SUMO's car-following and lane-change models,
configured by the scenario's ``sumo_driver`` block; the vehicle keeps its mass, shape and
emission class, and its records are scored like every other ego's (the planner's fuel model
applied to the recorded motion, SUMO's HBEFA fuel, jerk). The block describes one human (or
industry) driver and is what SUMO-driven vehicles of a mixed fleet are meant to reuse.

Defaults and their source: ``car_follow_model`` Krauss, ``lane_change_model`` LC2013,
``tau_s`` 1 s, ``min_gap_m`` 2.5 m and Krauss's ``sigma`` 0.5 are SUMO's vType defaults
(SUMO documentation, "Definition of Vehicles, Vehicle Types, and Routes": car-following
and lane-changing models); ``accel_mps2`` and ``decel_mps2`` default to the vehicle file's
``limits.a_mps2`` (the bounds the planners keep to) instead of SUMO's passenger-car 2.6 and
4.5 m/s^2, which lie beyond them. Acc's ``SUMO-IDM`` and ``SUMO-ACC`` are this driver with
the ACC spacing (:func:`acc_spacing_driver`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, Optional

from pydantic import Field, model_validator

from emato_sumo.core.config import KeyedValueError, StrictModel
from emato_sumo.cosim.session import VehicleType
from emato_sumo.world.vehicles import VehicleModel

if TYPE_CHECKING:
    from emato_sumo.planning.settings import AccSettings

SUMO_ALGORITHM = "SUMO"  # the algorithm name of an ego SUMO drives with the scenario's sumo_driver block
CAR_FOLLOW_MODELS = ("Krauss", "IDM", "EIDM", "ACC", "CACC")
LANE_CHANGE_MODELS = ("LC2013", "SL2015")
IMPERFECT_MODELS = ("Krauss",)  # the car-following models of CAR_FOLLOW_MODELS with a driver imperfection sigma
SUMO_SIGMA = 0.5  # Krauss's default driver imperfection (SUMO's vType default)


class SumoDriver(StrictModel):
    """The ``sumo_driver:`` block: SUMO's models and their parameters for a SUMO-driven vehicle.
    Written out for algorithm SUMO; the defaults are SUMO's own vType defaults except the
    acceleration bounds, which are the vehicle's (docs/method.md, section 6.2)."""

    car_follow_model: Literal[CAR_FOLLOW_MODELS] = Field(  # type: ignore[valid-type]
        default="Krauss", description=f"SUMO's car-following model: {' | '.join(CAR_FOLLOW_MODELS)} (SUMO's default: Krauss)")
    tau_s: float = Field(default=1.0, gt=0, le=10, description="the driver's desired time gap (reaction time for Krauss) [s], at "
                         "least dt_s (SUMO's default: 1)")
    accel_mps2: Optional[float] = Field(default=None, gt=0, le=20, description="maximum acceleration [m/s^2], at most the vehicle's "
                                        "limits.a_mps2 upper bound (default: that bound)")
    decel_mps2: Optional[float] = Field(default=None, gt=0, le=20, description="comfortable deceleration [m/s^2], at most minus the "
                                        "vehicle's limits.a_mps2 lower bound (default: that bound)")
    sigma: Optional[float] = Field(default=None, ge=0, le=1, description=f"Krauss's driver imperfection, 0 (none) to 1 (default "
                                   f"{SUMO_SIGMA:g}, SUMO's); the other models have none: leave it out")
    min_gap_m: float = Field(default=2.5, ge=0, le=1000, description="bumper gap kept at a standstill [m] (SUMO's default: 2.5)")
    lane_change_model: Literal[LANE_CHANGE_MODELS] = Field(  # type: ignore[valid-type]
        default="LC2013", description="SUMO's lane-change model on the highway: LC2013 (SUMO's default; instantaneous) | SL2015 "
        "(switches on SUMO's sublane model, lateral resolution 0.8 m, for the whole simulation: every SUMO-driven vehicle then "
        "changes lanes by SL2015, moving sideways)")

    @model_validator(mode="before")
    @classmethod
    def _krauss_sigma(cls, data: Any) -> Any:
        """Krauss's sigma defaults to SUMO's 0.5 (written out in the resolved scenario)."""
        if isinstance(data, dict) and data.get("car_follow_model", "Krauss") in IMPERFECT_MODELS and data.get("sigma") is None:
            return {**data, "sigma": SUMO_SIGMA}
        return data

    @model_validator(mode="after")
    def _sigma_applies(self) -> SumoDriver:
        if self.sigma is not None and self.car_follow_model not in IMPERFECT_MODELS:
            raise KeyedValueError("sigma", f"SUMO's {self.car_follow_model} model has no driver imperfection (only "
                                  f"{', '.join(IMPERFECT_MODELS)} has one): leave sigma out")
        return self


def _vehicle_bounds(vehicle: VehicleModel) -> dict[str, float]:
    """The default acceleration bounds [m/s^2] of a driver of ``vehicle``: its ``limits.a_mps2``."""
    low, high = vehicle.limits.a_mps2
    return {"accel_mps2": high, "decel_mps2": -low}


def with_vehicle_bounds(block: dict[str, Any], vehicle: VehicleModel) -> dict[str, Any]:
    """The ``sumo_driver`` mapping with the acceleration bounds it leaves out taken from ``vehicle``."""
    return {**block, **{key: value for key, value in _vehicle_bounds(vehicle).items() if block.get(key) is None}}


def check_driver(driver: SumoDriver, vehicle: VehicleModel, dt_s: float) -> None:
    """Raise :class:`KeyedValueError` (key ``sumo_driver.*``) unless the driver keeps to the
    vehicle's acceleration bounds and its time gap spans at least one step."""
    low, high = vehicle.limits.a_mps2
    if driver.accel_mps2 is not None and driver.accel_mps2 > high + 1e-12:
        raise KeyedValueError("sumo_driver.accel_mps2", f"{driver.accel_mps2:g} m/s^2 is above the {high:g} m/s^2 vehicle "
                              f"{vehicle.name} can accelerate at (its limits.a_mps2): choose at most {high:g}")
    if driver.decel_mps2 is not None and driver.decel_mps2 > -low + 1e-12:
        raise KeyedValueError("sumo_driver.decel_mps2", f"{driver.decel_mps2:g} m/s^2 is beyond the {-low:g} m/s^2 vehicle "
                              f"{vehicle.name} decelerates at (its limits.a_mps2): choose at most {-low:g}")
    if driver.tau_s < dt_s - 1e-12:
        raise KeyedValueError("sumo_driver.tau_s", f"{driver.tau_s:g} s is shorter than one step (dt_s = {dt_s:g} s); SUMO's models "
                              "then drive into the vehicle ahead: choose at least dt_s")


def driver_type(vehicle: VehicleModel, driver: SumoDriver, type_id: str, max_speed_mps: float) -> VehicleType:
    """The vType of a vehicle of ``vehicle``'s shape and emission class that SUMO drives with
    ``driver``'s models (the bounds it leaves out: the vehicle's), at most at ``max_speed_mps`` [m/s]."""
    bounds = with_vehicle_bounds({"accel_mps2": driver.accel_mps2, "decel_mps2": driver.decel_mps2}, vehicle)
    return body_type(driver.model_copy(update=bounds), type_id, vehicle.sumo.length_m, vehicle.sumo.width_m,
                     vehicle.sumo.emission_class, max_speed_mps)


def body_type(driver: SumoDriver, type_id: str, length_m: float, width_m: float, emission_class: str,
              max_speed_mps: float) -> VehicleType:
    """The vType of a body ``length_m`` x ``width_m`` [m] of ``emission_class`` that SUMO drives
    with ``driver`` (its acceleration bounds given), at most at ``max_speed_mps`` [m/s]."""
    return VehicleType(type_id, length_m, width_m, emission_class, max_speed_mps, accel_mps2=driver.accel_mps2,
                       decel_mps2=driver.decel_mps2, car_following=driver.car_follow_model, tau_s=driver.tau_s,
                       min_gap_m=driver.min_gap_m, sigma=driver.sigma or 0.0, lane_change=driver.lane_change_model)


def acc_spacing_driver(car_follow_model: str, vehicle: VehicleModel, settings: AccSettings) -> SumoDriver:
    """The driver of acc's ``SUMO-IDM`` / ``SUMO-ACC``: ``car_follow_model`` with the ACC
    spacing (time gap ``tau`` = the headway, ``minGap`` = d_min minus the leader's length, the
    leader being of the ego's model) and the vehicle's acceleration bounds."""
    return SumoDriver.model_construct(  # the acc block's ranges hold (a headway of 0 s included, as before this block existed)
        car_follow_model=car_follow_model, tau_s=settings.time_headway_s, **_vehicle_bounds(vehicle), sigma=None,
        min_gap_m=max(settings.d_min_m - vehicle.sumo.length_m, 0.0), lane_change_model="LC2013")
