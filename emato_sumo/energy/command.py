"""``python -m emato_sumo fit``: fit the fuel polynomial of a vehicle and write its vehicle file.

From a SUMO emission class (``--emission-class``, sampled with ``emissionsMap``) or from
an engine map (``--engine-map`` with the driveline, through the ECO gear policy); the
road-load data (mass, frontal area, drag and rolling coefficients) turn accelerations into
traction accelerations and become the file's ``physical`` section. The fitting code (and
pandas, which it reads tables with) is imported only when a fit runs, so that building the
command line stays fast.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from emato_sumo.core.config import parse
from emato_sumo.core.io import require_writable
from emato_sumo.energy.vehicle_file import (
    FUEL_DENSITY_GPL,
    checked_vehicle_path,
    fitted_vehicle,
    fuel_of,
    write_vehicle,
)
from emato_sumo.errors import InputError
from emato_sumo.world.vehicles import Limits, Physical, SumoType

DEFAULT_ENGINE_MAP_V_MPS = (1.0, 36.0, 0.5)
DEFAULT_ENGINE_MAP_A_MPS2 = (0.05, 3.0, 0.05)


def parse_finite(text: str) -> float:
    """A finite number (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def parse_triple(text: str) -> tuple[float, float, float]:
    """``MIN,MAX,STEP`` with MIN <= MAX and STEP > 0 (argparse type)."""
    values = tuple(parse_finite(x) for x in text.split(","))
    if len(values) != 3 or not (values[0] <= values[1] and values[2] > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not MIN,MAX,STEP with MIN <= MAX and STEP > 0 (write --x-grid=MIN,MAX,STEP "
                                         "when MIN is negative)")
    return values  # type: ignore[return-value]


def _ratios(text: str) -> tuple[float, ...]:
    """Comma-separated finite numbers (argparse type)."""
    return tuple(parse_finite(x) for x in text.split(","))


def _points(*grids: tuple[float, float, float]) -> int:
    """Points of the grid the ``MIN,MAX,STEP`` axes span."""
    return math.prod(int((high - low) / step + 1e-9) + 1 for low, high, step in grids)


DESCRIPTION = """\
Fit the fuel polynomial f = o0 + o1 v + ... + o4 v^4 + (c0 + c1 v + c2 v^2) a_t of a vehicle
and write its vehicle file (YAML, usable as `vehicle: FILE.yaml` in a scenario).

Source: a SUMO emission class (--emission-class, sampled with SUMO's emissionsMap) or an
engine map (--engine-map with --gear-ratios, --final-drive and --wheel-radius-m, through the
ECO gear policy). The road-load data (--mass-kg, --frontal-area-m2, --cd, --rolling-coeff)
turn accelerations into traction accelerations a_t and become the file's `physical` section.
"""


def add_parser(commands) -> None:
    """Register the ``fit`` subcommand."""
    fit = commands.add_parser("fit", help="fit a vehicle's fuel polynomial (SUMO emission class or engine map)",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = fit.add_mutually_exclusive_group(required=True)
    source.add_argument("--emission-class", help="SUMO emission class, e.g. HBEFA4/PC_petrol_Euro-4")
    source.add_argument("--engine-map", type=Path, help="engine map CSV: speed_rpm, torque_nm and one fuel column")
    fit.add_argument("--mass-kg", type=parse_finite, required=True, metavar="KG", help="vehicle mass [kg]")
    fit.add_argument("--frontal-area-m2", type=parse_finite, required=True, metavar="M2", help="frontal area [m^2]")
    fit.add_argument("--cd", type=parse_finite, required=True, help="aerodynamic drag coefficient [-]")
    fit.add_argument("--rolling-coeff", type=parse_finite, required=True, metavar="MU", help="rolling resistance coefficient [-]")
    fit.add_argument("-o", "--output", type=Path, required=True, metavar="FILE.yaml", help="vehicle YAML to write")
    fit.add_argument("--name", help="vehicle name (default: the output file's stem)")
    fit.add_argument("--fuel", choices=sorted(FUEL_DENSITY_GPL), help="fuel (default: from the emission class; diesel for engine maps)")
    fit.add_argument("--fuel-density-gpl", type=parse_finite, help="converts mass to volume (default: petrol 745, diesel 835)")
    fit.add_argument("--sumo-emission-class", help="the class SUMO scores the vehicle with (default: --emission-class)")
    fit.add_argument("--length-m", type=parse_finite, default=4.5, metavar="M", help="body length in SUMO [m] (default 4.5)")
    fit.add_argument("--width-m", type=parse_finite, default=1.8, metavar="M", help="body width in SUMO [m] (default 1.8)")
    fit.add_argument("--jerk-max-mps3", type=parse_finite, default=5.0, metavar="J", help="jerk bound of the plans [m/s^3] (default 5)")
    fit.add_argument("--v-grid", type=parse_triple, help="speeds MIN,MAX,STEP [m/s] (emissionsMap: 0,36,1; engine map: 1,36,0.5)")
    fit.add_argument("--a-grid", type=parse_triple, help="accelerations MIN,MAX,STEP [m/s^2] (emissionsMap: -3,3,0.25; engine map: traction 0.05,3,0.05)")
    fit.add_argument("--slope-grid", type=parse_triple, help="slopes MIN,MAX,STEP [deg] (emissionsMap only)")
    fit.add_argument("--gear-ratios", type=_ratios, help="engine map: gear ratios, e.g. 6.1,3.5,2.2,1.5,1.0,0.8")
    fit.add_argument("--final-drive", type=parse_finite, help="engine map: final drive ratio")
    fit.add_argument("--wheel-radius-m", type=parse_finite, help="engine map: wheel radius [m]")
    fit.add_argument("--efficiency", type=parse_finite, default=0.9, help="engine map: transmission efficiency (default 0.9)")
    fit.add_argument("--braking", choices=("idle_clamp", "fuel_cut"),
                     help="accounting while braking (default: fuel_cut when the emission class cuts the fuel, else idle_clamp)")
    fit.add_argument("--plot", type=Path, help="write the fit figure (PNG) here")


def _axis(low: float, high: float, step: float) -> np.ndarray:
    return np.arange(low, high + 0.5 * step, step)


_OPTION_OF_FIELD = {"mass_kg": "--mass-kg", "frontal_area_m2": "--frontal-area-m2", "drag_coefficient": "--cd",
                    "rolling_coefficient": "--rolling-coeff", "jerk_max_mps3": "--jerk-max-mps3", "length_m": "--length-m",
                    "width_m": "--width-m", "fuel_density_gpl": "--fuel-density-gpl"}


def _validated(model_type, **values):
    """``model_type(**values)``, with a validation error reported against the command-line option."""
    try:
        return parse(model_type, values, source=None)
    except InputError as exc:
        raise InputError(exc.reason, key=_OPTION_OF_FIELD.get(exc.key, exc.key)) from None


def _check_options(args: argparse.Namespace) -> None:
    """What can be checked before fitting: the output paths, the emission classes, the engine
    map's driveline options and the grid sizes."""
    from emato_sumo.energy import sumo_map

    checked_vehicle_path(args.output)
    for option, path in (("-o", args.output), ("--plot", args.plot)):
        if path is not None:
            require_writable(Path(path).absolute().parent, key=option)
    for option in ("--emission-class", "--sumo-emission-class"):
        if getattr(args, option[2:].replace("-", "_")):
            try:
                sumo_map.check_emission_class(getattr(args, option[2:].replace("-", "_")))
            except InputError as exc:
                raise InputError(exc.reason, key=option) from None
    if args.engine_map is not None:
        if not Path(args.engine_map).is_file():
            raise InputError("engine map file not found" if not Path(args.engine_map).is_dir() else "is a folder, not an engine map CSV",
                             source=args.engine_map, key="--engine-map")
        missing = [flag for flag, value in (("--gear-ratios", args.gear_ratios), ("--final-drive", args.final_drive),
                                            ("--wheel-radius-m", args.wheel_radius_m), ("--sumo-emission-class", args.sumo_emission_class))
                   if value is None]
        if missing:
            raise InputError(f"an engine-map fit needs {', '.join(missing)}", key=missing[0])
    points = _points(*_grids(args))
    if points > sumo_map.MAX_GRID_POINTS:
        raise InputError(f"the grid has {points} points; at most {sumo_map.MAX_GRID_POINTS}: coarsen the steps",
                         key="--v-grid/--a-grid/--slope-grid")


def _grids(args: argparse.Namespace) -> tuple[tuple[float, float, float], ...]:
    """The fit's grids ``(min, max, step)``, the options' or the defaults: speed, acceleration
    and (for an emission class) slope."""
    from emato_sumo.energy import sumo_map

    if not args.emission_class:
        return args.v_grid or DEFAULT_ENGINE_MAP_V_MPS, args.a_grid or DEFAULT_ENGINE_MAP_A_MPS2
    default = sumo_map.Grid()
    return args.v_grid or default.v_mps, args.a_grid or default.a_mps2, args.slope_grid or default.slope_deg


def run(args: argparse.Namespace) -> int:
    """Fit, write the vehicle file (and the figure), print the figures of merit."""
    from emato_sumo.energy import engine_map, polynomial, sumo_map
    from emato_sumo.energy.figure import plot_fit

    _check_options(args)
    physical = _validated(Physical, mass_kg=args.mass_kg, frontal_area_m2=args.frontal_area_m2, drag_coefficient=args.cd,
                          rolling_coefficient=args.rolling_coeff)
    fuel = args.fuel or (fuel_of(args.emission_class) if args.emission_class else "diesel")
    density = args.fuel_density_gpl or FUEL_DENSITY_GPL[fuel]
    sumo = _validated(SumoType, emission_class=args.sumo_emission_class or args.emission_class, fuel=fuel, fuel_density_gpl=density,
                      length_m=args.length_m, width_m=args.width_m)
    limits = _validated(Limits, jerk_max_mps3=args.jerk_max_mps3)
    resistance = physical.road_load()
    gear = engine = None
    if args.emission_class:
        grid = sumo_map.Grid(*_grids(args))
        samples = sumo_map.emissions_map(args.emission_class, density, grid)
        v = samples.v_mps
        a_t = samples.a_mps2 + resistance.acceleration(v, samples.slope_rad)
        rate, idle = samples.rate_mlps, samples.idle_mlps
        cuts_fuel = bool(np.any((rate == 0) & (v > 0) & (a_t < 0)))
        source = f"SUMO emissionsMap {args.emission_class}"
    else:
        engine = engine_map.read_engine_map(args.engine_map, density)
        driveline = engine_map.Driveline(tuple(args.gear_ratios), args.final_drive, args.wheel_radius_m, args.efficiency, args.mass_kg)
        v_axis, a_axis = (_axis(*grid) for grid in _grids(args))
        v, a_t = (grid.ravel() for grid in np.meshgrid(v_axis, a_axis))
        gear, rate = engine_map.eco_gear(engine, driveline, v, a_t)
        served = gear >= 0
        v, a_t, rate, gear = v[served], a_t[served], rate[served], gear[served]
        idle = engine.idle_mlps
        cuts_fuel = False  # an engine map says nothing about motoring
        source = f"engine map {args.engine_map.name} (ECO gear policy, {len(args.gear_ratios)} gears)"
    try:
        result = polynomial.fit(v, a_t, rate, idle)
    except ValueError as exc:  # too few usable points
        raise InputError(str(exc), key="--v-grid/--a-grid") from None
    braking = args.braking or ("fuel_cut" if cuts_fuel else "idle_clamp")
    model = fitted_vehicle(args.name or args.output.stem, physical, result, sumo, limits, source, braking)
    write_vehicle(model, args.output)
    print(f"{source}: accuracy {result.accuracy_pct:.3f} % over {result.points} points (100 % - MAPE, idle and fuel-cut points excluded)")
    print(f"o = {list(result.o)}\nc = {list(result.c)}\nidle = {result.idle_mlps:.6g} mL/s, braking accounting: {braking}")
    if args.emission_class:  # how the accounting's braking branch matches the class where the fit does not reach
        braking_points = (v > 0) & (a_t < 0)
        accounted = model.executed_fuel_rate(v, samples.a_mps2, samples.slope_rad)[braking_points]
        print(f"braking points ({int(braking_points.sum())}, a_t < 0): mean |error| of the {braking} accounting "
              f"{np.mean(np.abs(accounted - rate[braking_points])):.4f} mL/s (mean rate {np.mean(rate[braking_points]):.4f} mL/s)")
    for region in result.worst_regions:
        print(f"  worst: v {region['v_mps']} m/s, a_t {region['a_traction_mps2']} m/s^2: {region['mean_abs_error_pct']:.3f} % ({region['points']} points)")
    if args.plot:
        fitted = polynomial.fitted_points(v, a_t, rate, idle)
        plot_fit(args.plot, v[fitted], a_t[fitted], rate[fitted], result, engine, None if gear is None else gear[fitted])
        print(f"figure: {args.plot}")
    print(f"vehicle file: {args.output}")
    return 0
