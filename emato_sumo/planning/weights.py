"""EMATO objective weights and the named sets of the paper and its reference implementation.

The objective (paper Eq. objective, docs/method.md section 5.3) weighs speed tracking ``w_v``,
acceleration ``w_a``, braking ``w_b``, jerk ``w_j`` and fuel efficiency ``w_f``. The presets
are those of decisions 9, 11, 12 and 15: ``holistic`` (the ablation and the paper's default),
``acc_2024`` (the seven-cycle ACC study), the ablation's ``jerk``, ``general`` and
``efficiency``, the PnG BVP's ``png`` and the vehicle-dependent ``frenet_2024``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Annotated

from pydantic import Field

Weight = Annotated[float, Field(ge=0, allow_inf_nan=False)]


@dataclass(frozen=True)
class ObjectiveWeights:
    """EMATO objective weights, named as in the paper: ``w = (w_v, w_a, w_b, w_j, w_f)``."""

    w_v: Annotated[Weight, Field(description="speed tracking: weight of the summed squared deviation from the reference speed")] = 0.0
    w_a: Annotated[Weight, Field(description="acceleration: weight of the summed squared accelerations")] = 0.0
    w_b: Annotated[Weight, Field(description="braking: weight of the summed squared brake accelerations")] = 0.0
    w_j: Annotated[Weight, Field(description="jerk: weight of the summed squared jerks")] = 0.0
    w_f: Annotated[Weight, Field(description="fuel efficiency: weight of the planned fuel per planned distance")] = 0.0

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """``(w_v, w_a, w_b, w_j, w_f)``."""
        return (self.w_v, self.w_a, self.w_b, self.w_j, self.w_f)


WEIGHT_NAMES = tuple(f.name for f in fields(ObjectiveWeights))

PRESETS: dict[str, ObjectiveWeights | dict[str, ObjectiveWeights]] = {
    "holistic": ObjectiveWeights(w_a=9.51, w_b=9.51, w_j=1.16, w_f=38.91),
    "acc_2024": ObjectiveWeights(w_a=14.51, w_b=14.51, w_j=1.16, w_f=38.91),
    "jerk": ObjectiveWeights(w_j=1.16),
    "general": ObjectiveWeights(w_a=9.51, w_b=9.51, w_j=1.16),
    "efficiency": ObjectiveWeights(w_f=1.0),
    "png": ObjectiveWeights(w_a=1e-4, w_b=1e-4, w_j=1e-4, w_f=35.0),
    "frenet_2024": {"truck": ObjectiveWeights(w_a=5.0, w_b=5.0, w_j=0.1, w_f=10.0),
                    "sedan": ObjectiveWeights(w_a=5.0, w_b=5.0, w_j=0.1, w_f=2.0)},
}


def preset(name: str, vehicle_name: str) -> ObjectiveWeights:
    """The weights of preset ``name`` for vehicle ``vehicle_name``; ``KeyError`` naming what
    is allowed when the preset does not exist or is not defined for the vehicle."""
    if name not in PRESETS:
        raise KeyError(f"unknown weight preset {name!r}: allowed {', '.join(PRESETS)}")
    table = PRESETS[name]
    if isinstance(table, dict):
        if vehicle_name not in table:
            raise KeyError(f"{name!r} is defined for the vehicles {', '.join(table)} only, not {vehicle_name!r}")
        return table[vehicle_name]
    return table
