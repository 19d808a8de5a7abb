"""A vehicle file from a fitted fuel polynomial: validated as a model, written atomically."""

from __future__ import annotations

from pathlib import Path

import yaml

from emato_sumo.core.io import write_text_atomic
from emato_sumo.energy.polynomial import FuelFit
from emato_sumo.errors import InputError
from emato_sumo.world.vehicles import (
    FitReport,
    FuelPolynomial,
    Limits,
    Physical,
    SumoType,
    VehicleModel,
)

FUEL_DENSITY_GPL = {"petrol": 745.0, "diesel": 835.0}


def fitted_vehicle(name: str, physical: Physical, fuel_fit: FuelFit, sumo: SumoType, limits: Limits, source: str,
                   braking: str = "idle_clamp", description: str = "") -> VehicleModel:
    """The vehicle model of a fit (resistance from ``physical``, the fit's report attached);
    ``braking`` is the accounting of braking phases (see ``FuelPolynomial.braking``)."""
    return VehicleModel.model_validate({
        "name": name,
        "description": description or f"fuel polynomial fitted to {source}",
        "physical": physical.model_dump(),
        "fuel": FuelPolynomial(o=fuel_fit.o, c=fuel_fit.c, idle_mlps=fuel_fit.idle_mlps, braking=braking).model_dump(),
        "limits": limits.model_dump(),
        "sumo": sumo.model_dump(),
        "fit": FitReport(source=source, accuracy_pct=fuel_fit.accuracy_pct, points=fuel_fit.points,
                         worst_regions=fuel_fit.worst_regions).model_dump(),
    })


def write_vehicle(model: VehicleModel, path: Path) -> Path:
    """Write ``model`` as a vehicle YAML that every scenario accepts (``vehicle: <path>``)."""
    path = checked_vehicle_path(path)
    data = model.model_dump(mode="json", by_alias=True, exclude_none=True)
    header = f"# {model.description}\n# fit accuracy {model.fit.accuracy_pct:.2f} % over {model.fit.points} points\n" if model.fit else ""
    return write_text_atomic(header + yaml.safe_dump(data, sort_keys=False), path)


def checked_vehicle_path(path: Path) -> Path:
    """``path`` if it names a YAML file, else an input error."""
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"the vehicle file must end in .yaml or .yml, got {path.name!r}", key="-o")
    return path


def fuel_of(emission_class: str) -> str:
    """``petrol`` or ``diesel`` as the emission class names it (diesel for heavy-duty classes)."""
    name = emission_class.lower()
    return "petrol" if ("petrol" in name or "gasoline" in name) else "diesel"
