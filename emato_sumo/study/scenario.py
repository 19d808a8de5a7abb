"""Scenario files: YAML -> validated, fully resolved :class:`Scenario` objects and sweeps.

A scenario file describes one study: its kind (a :data:`~emato_sumo.kinds.KINDS` entry:
``acc`` car following behind a drive-cycle leader, ``png`` pulse-and-glide cruise,
``frenet`` three-lane highway with traffic), the vehicle, the slope profile, the algorithm
and its settings. The schema derives from the registry: each kind contributes its settings
block (``acc:``, ``png:``, ``frenet:``: the planners' settings dataclasses, which own the
defaults), its other blocks (``traffic:``), its top-level keys (``cycle``, ``window``) and its
defaults. A ``sweep:`` block maps scenario keys (dotted paths such as ``acc.d_min_m``) to
lists of values; the scenario then stands for the Cartesian product of those values, one run
each. Values may be named presets (a vehicle, a slope profile, a weight set).

Every key is checked: unknown keys are errors, and errors name the file, the key path and
what is allowed. :func:`load` applies ``--set key.path=value`` overrides (the value parsed as
YAML) before validation and runs every check that needs no simulation (the kind's own
included), so ``validate`` and ``run`` reject the same inputs; :meth:`Scenario.resolved`
writes every default out.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal, Optional

import yaml
from pydantic import Field, TypeAdapter, ValidationError, create_model, field_validator, model_validator, with_config

from emato_sumo.core.config import (
    NO_DEFAULT,
    KeyedValueError,
    SchemaNode,
    StrictModel,
    key_path,
    load_yaml_text,
    nested_validation_error,
    read_yaml,
    schema_root,
    validation_error,
)
from emato_sumo.cosim.session import SUMO_OUTPUTS
from emato_sumo.energy import sumo_map
from emato_sumo.errors import InputError
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import DEFAULT_SEED, seed_key
from emato_sumo.kinds.drivers import SUMO_ALGORITHM, SumoDriver, check_driver, with_vehicle_bounds
from emato_sumo.planning.settings import SETTINGS_CONFIG
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import Horizon
from emato_sumo.planning.weights import PRESETS as WEIGHT_PRESETS
from emato_sumo.planning.weights import WEIGHT_NAMES, ObjectiveWeights
from emato_sumo.planning.weights import preset as weight_preset
from emato_sumo.study.run_ids import check_distinct_runs, check_distinct_values, run_id, scenario_hash
from emato_sumo.world import cycles, network, road, vehicles
from emato_sumo.world.vehicles import VehicleModel

DEFAULT_VEHICLE = "truck"
SUMO_TIME_RESOLUTION_S = 0.001  # SUMO counts time in whole milliseconds
MAX_HORIZON_S = 60.0
MAX_HORIZON_STEPS = 600  # samples of a plan beyond the first: 60 s at the default 0.1 s step
MAX_REPLICATIONS = 1000
REPLICATION_KEY = "replication"  # the run-id part and summary column of a replication (replications > 1)
SHORTHANDS = {"weights": "preset", "solver": "method"}  # blocks that a single name stands for ({preset: name})


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class Weights(ObjectiveWeights):
    """The ``weights:`` block: the objective weights and the preset they came from."""

    preset: Annotated[Optional[str], Field(description="the preset the weights start from (null: all zero)")] = None


def resolve_weights(value: Any, vehicle_name: str, default_preset: str) -> dict[str, Any]:
    """Turn a preset name, or a mapping of weights, into the five weights and their preset.

    A mapping starts from ``preset`` (the scenario kind's default preset when the key is
    absent, all zeros when it is ``null``) and overrides the weights it names.
    """
    if isinstance(value, str):
        value = {"preset": value}
    if not isinstance(value, dict):
        raise KeyedValueError("weights", f"give a preset name ({', '.join(WEIGHT_PRESETS)}) or a mapping of {', '.join(WEIGHT_NAMES)}")
    preset = value.get("preset", default_preset)
    if preset is None:
        return value
    name = str(preset).lower()
    try:
        table = weight_preset(name, vehicle_name)
    except KeyError as exc:
        raise KeyedValueError("weights.preset", exc.args[0]) from None
    return {**asdict(table), **value, "preset": name}


class Stop(StrictModel):
    """When a run ends: after ``time_s`` simulated, or once the ego travelled ``distance_m``."""

    time_s: Optional[float] = Field(default=None, gt=0, le=1e6, description="simulated time [s]; in car following per drive "
                                    "cycle (a run of 7 cycles with time_s: 4 simulates 7 x 4 s)")
    distance_m: Optional[float] = Field(default=None, gt=0, le=1e6, description="distance along the road [m]")

    def steps(self, dt_s: float) -> int | None:
        """Steps of ``dt_s`` [s] in ``time_s`` (``None`` without a time limit)."""
        return None if self.time_s is None else int(round(self.time_s / dt_s))

    def steps_within(self, steps: int, dt_s: float) -> int:
        """``steps``, or fewer when ``time_s`` ends the run first."""
        limit = self.steps(dt_s)
        return steps if limit is None else min(steps, limit)


class Output(StrictModel):
    """Where results go: ``<dir>/<scenario name>/<run id>/``, and what is written there."""

    dir: str = Field(default="results", description="results folder; a relative one is relative to the current folder "
                     "(not to the scenario file), like --out")
    timeseries: bool = Field(default=True, description="write timeseries.csv")
    traffic: bool = Field(default=False, description="highway: also record every traffic vehicle's rows in the timeseries")
    sumo: tuple[Literal[tuple(SUMO_OUTPUTS)], ...] = Field(  # type: ignore[valid-type]
        default=(), description=f"SUMO's own output files to write into the run folder, any of {', '.join(SUMO_OUTPUTS)} "
        "(--fcd-output, --emission-output, --collision-output): <name>.xml, one per cycle (<name>_<cycle>.xml) in car following")


NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$"  # a scenario's name: its results folder
NAME_MAX_LENGTH = 100


def _name_from_file(path: Path, overrides: Sequence[str] | Mapping[str, Any]) -> str:
    """A scenario file's default name, its file name without the suffix; unless ``overrides``
    set the name, an :class:`InputError` saying so, and how to fix it, when that is not a valid name."""
    stem = path.stem
    named = "name" in overrides if isinstance(overrides, Mapping) else any(parse_override(text)[0] == "name" for text in overrides)
    if named or (re.match(NAME_PATTERN, stem) and len(stem) <= NAME_MAX_LENGTH):
        return stem
    suggestion = (re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("_").lstrip(".-") or "scenario")[:NAME_MAX_LENGTH]
    raise InputError(f"the file has no `name:`, so the scenario's name (the name of its results folder) defaults to the file "
                     f"name, {stem!r}, which is not a valid name (letters, digits, '_', '.', '-', at most {NAME_MAX_LENGTH} "
                     f"characters, not starting with '.' or '-'): add e.g. `name: {suggestion}` to the file, or rename the file",
                     source=path, key="name")


class ScenarioBase(StrictModel):
    """The keys every kind shares; :data:`Scenario` adds each kind's blocks (see the module doc)."""

    name: str = Field(pattern=NAME_PATTERN, max_length=NAME_MAX_LENGTH,
                      description="the results folder's name (default: the file name): letters, digits, '_', '.', '-'")
    kind: Literal[tuple(KINDS)] = Field(description="what the scenario simulates (one section per kind below)")  # type: ignore[valid-type]
    vehicle: str = Field(description="sedan | truck | path of a vehicle YAML file")
    slope: str = Field(description=f"{' | '.join(road.PROFILE_NAMES)} | path of a profile CSV")
    algorithm: str = Field(description="one of the kind's algorithms")
    cycle: Optional[str | Annotated[tuple[str, ...], Field(min_length=1)]] = Field(
        default=None, description="acc: a drive cycle (name or .mat/.csv path) or a list of them")
    window: Optional[Literal["paper", "full"] | tuple[float, float]] = Field(
        default=None, description="acc: paper (the paper's window per cycle) | full | [start_s, end_s]")
    seed: Optional[int] = Field(default=None, ge=0, le=2**31 - 1, description="acc, png: SUMO's random seed (the draws of SUMO's "
                                "drivers, sumo_driver.sigma; null: 42, recorded in the run's record); frenet: traffic.seed")
    sumo_driver: Optional[SumoDriver] = Field(default=None, description=f"SUMO's own driver, of algorithm {SUMO_ALGORITHM} (every kind): "
                                              "its car-following and lane-change models and their parameters")
    horizon_s: float = Field(gt=0, le=MAX_HORIZON_S, description=f"planning horizon [s]: from the present to the plan's last sample "
                             f"(N = horizon_s / dt_s + 1 samples), at most {MAX_HORIZON_STEPS} steps")
    dt_s: float = Field(default=0.1, ge=SUMO_TIME_RESOLUTION_S, le=1.0, description="simulation and planning step [s], whole milliseconds")
    solver: SolverSettings = Field(default_factory=SolverSettings, description="the EMATO NLP solver: sqp | ipopt | a mapping of settings")
    weights: Weights = Field(description="a preset name or a mapping {preset, w_v, w_a, w_b, w_j, w_f}")
    network: Optional[str] = Field(default=None, description="a SUMO network with elevation; default: the standard one")
    stop: Stop = Field(default=Stop(), description="when a run ends (the kind's default when the block is absent or empty)")
    output: Output = Field(default=Output(), description="where the results go and which files are written")
    sweep: dict[str, tuple[Any, ...]] = Field(default_factory=dict, description="dotted scenario keys -> lists of values")
    replications: int = Field(default=1, ge=1, le=MAX_REPLICATIONS, strict=True, description=(
        "runs per cell (per combination of sweep values), with SUMO's random seed seed + k (frenet: traffic.seed + k) in "
        "replication k = 0 ... N-1; when N > 1 run ids end in __replication-k and the summary has a column replication"))

    @field_validator("solver", mode="before")
    @classmethod
    def _solver_shorthand(cls, value: Any) -> Any:
        return {"method": value} if isinstance(value, str) else value

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        if data.get("kind") not in KINDS:  # reported alone: every other default depends on the kind
            given = f"{data['kind']!r} is not a kind; allowed" if "kind" in data else "required key is missing: give one of"
            raise KeyedValueError("kind", f"{given} {', '.join(KINDS)}")
        kind = KINDS[data["kind"]]
        data = kind.adapt_defaults(dict(data)) if kind.adapt_defaults is not None else dict(data)
        for key, value in {**kind.defaults, **kind.top_level}.items():
            if key not in ("weights", "stop"):
                data.setdefault(key, value)
        for section in (kind.name, *kind.extra_sections, "output"):
            if data.get(section) is None:  # an empty block (`acc:` with nothing below) keeps the defaults
                data[section] = {}
        data.setdefault("vehicle", DEFAULT_VEHICLE)
        if data.get("stop") is None or data["stop"] == {}:
            data["stop"] = dict(kind.defaults["stop"])
        if not isinstance(data["vehicle"], str):
            raise KeyedValueError("vehicle", f"must be {' or '.join(vehicles.PRESETS)} or the path of a vehicle YAML file "
                                  f"(got {data['vehicle']!r})")
        try:
            vehicle_name = vehicles.load(data["vehicle"]).name
        except InputError as exc:
            raise KeyedValueError("vehicle", exc.reason if exc.source is None else str(exc)) from None
        driver = data.get("sumo_driver")
        if driver is None and (data.get("algorithm") == SUMO_ALGORITHM or _mixed(data)):
            driver = {}
        if isinstance(driver, dict):
            data["sumo_driver"] = with_vehicle_bounds(driver, vehicles.load(data["vehicle"]))
        default_weights = kind.defaults["weights"]
        data["weights"] = resolve_weights(data.get("weights", default_weights), vehicle_name, default_weights)
        if kind.derived_horizon_s is not None:
            data["horizon_s"] = _derived_horizon(kind, data)
        return data

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioBase:
        kind = KINDS[self.kind]
        if self.algorithm not in kind.algorithms:
            raise KeyedValueError("algorithm", f"{self.algorithm!r} is not an algorithm of kind {self.kind}: allowed {', '.join(kind.algorithms)}")
        for key, other in foreign_keys(kind).items():
            if getattr(self, key) is not None:
                raise KeyedValueError(key, f"applies to kind {other} only; this scenario is kind {self.kind}")
        if not _whole(self.dt_s / SUMO_TIME_RESOLUTION_S):
            raise KeyedValueError("dt_s", f"SUMO counts time in whole milliseconds: {self.dt_s:g} s is not a multiple of 0.001 s")
        if self.sumo_driver is not None:
            check_driver(self.sumo_driver, self.vehicle_model, self.dt_s)
        steps = self.horizon_s / self.dt_s
        if not _whole(steps) or round(steps) < 2:
            raise KeyedValueError("horizon_s", f"{self.horizon_s:g} s must be a multiple (at least 2) of dt_s = {self.dt_s:g} s")
        if round(steps) > MAX_HORIZON_STEPS:
            raise KeyedValueError("horizon_s", f"{self.horizon_s:g} s is {round(steps)} steps of dt_s = {self.dt_s:g} s; a plan has at most "
                                  f"{MAX_HORIZON_STEPS} steps: shorten horizon_s or lengthen dt_s")
        if self.stop.time_s is not None and self.stop.time_s < 2 * self.dt_s - 1e-12:
            raise KeyedValueError("stop.time_s", f"{self.stop.time_s:g} s is shorter than two steps of dt_s = {self.dt_s:g} s")
        if len(set(self.cycle_names)) < len(self.cycle_names):
            repeated = next(name for name in self.cycle_names if self.cycle_names.count(name) > 1)
            raise KeyedValueError("cycle", f"{repeated} is listed twice; list each drive cycle once")
        if isinstance(self.window, tuple) and not 0 <= self.window[0] < self.window[1]:
            raise KeyedValueError("window", f"need 0 <= start < end, got [{self.window[0]:g}, {self.window[1]:g}] s")
        for name in self.cycle_names:
            if name.upper() not in cycles.CYCLE_NAMES and Path(name).suffix.lower() not in (".mat", ".csv"):
                raise KeyedValueError("cycle", f"unknown drive cycle {name!r}: allowed {', '.join(cycles.CYCLE_NAMES)} or the path of a .mat/.csv file")
        if self.network is not None and not kind.custom_network:
            raise KeyedValueError("network", f"kind {self.kind} runs on the standard {kind.road.replace('_', '-')} road (its planner "
                                  "needs the road's geometry); remove `network` and choose the slope with `slope` (a profile name or CSV)")
        return self

    @property
    def horizon(self) -> Horizon:
        """The planning horizon: ``horizon_s / dt_s + 1`` samples of ``dt_s``."""
        return Horizon.spanning(self.horizon_s, self.dt_s)

    @property
    def vehicle_model(self) -> VehicleModel:
        """The vehicle model the scenario names."""
        return vehicles.load(self.vehicle)

    @property
    def cycle_names(self) -> tuple[str, ...]:
        """The drive cycles (names or paths) as a tuple; empty for kinds without cycles."""
        if self.cycle is None:
            return ()
        return (self.cycle,) if isinstance(self.cycle, str) else self.cycle

    def resolved(self) -> dict[str, Any]:
        """Every value of the scenario, defaults included, as plain YAML-able data.

        Blocks and keys that do not apply to the scenario's kind (all ``None``) are left out, and
        so are ``sumo_driver`` when no vehicle of the scenario is SUMO's driver and ``seed`` when
        not given (the run's record holds the seed it ran with), and ``replications`` when 1
        (a run's scenario always: it is one replication, its seed written out), so that runs
        made before these keys existed keep their scenario hash.
        """
        data = self.model_dump(mode="json")
        return {key: value for key, value in data.items()
                if (value is not None or key not in _KIND_SPECIFIC) and not (key == "replications" and value == 1)}


def foreign_keys(kind: Any) -> dict[str, str]:
    """The top-level keys of the other kinds that ``kind`` lacks (blocks, top-level keys), each
    with the kind it belongs to."""
    own = (kind.name, *kind.extra_sections, *kind.top_level)
    return {key: other.name for other in KINDS.values() if other is not kind
            for key in (other.name, *other.extra_sections, *other.top_level) if key not in own}


def not_accepted(kind_name: Any, key: str, value: Any) -> str | None:
    """Why a scenario of kind ``kind_name`` cannot take the override ``key`` = ``value`` (below
    ``sweep.``, of the key swept, each value), or ``None`` when it can (or the kind is not
    known: validation reports that): the key belongs to another kind, the kind refuses it or
    derives it, or no value is one of the kind's algorithms."""
    if kind_name not in KINDS:
        return None
    kind = KINDS[kind_name]
    swept = key.startswith("sweep.")
    key = key.removeprefix("sweep.")
    top = key.split(".", 1)[0].split("[", 1)[0]
    if top in foreign_keys(kind):
        return f"{top} applies to kind {foreign_keys(kind)[top]} only"
    for refused, reason in kind.refused_keys.items():
        if key == refused or refused.startswith(key + "."):
            return reason
    if key == "horizon_s" and kind.derived_horizon_s is not None:
        return f"kind {kind.name} derives its horizon from {' and '.join(f'{kind.name}.{k}' for k in kind.derived_horizon_keys)}"
    values = value if swept and isinstance(value, (list, tuple)) else [value]
    if key == "algorithm" and not any(isinstance(v, str) and v in kind.algorithms for v in values):
        return f"kind {kind.name} has none of these algorithms (its algorithms: {', '.join(kind.algorithms)})"
    return None


def _whole(value: float) -> bool:
    """Whether ``value`` is a whole number up to rounding error."""
    return abs(value - round(value)) <= 1e-9 * max(1.0, abs(value))


def _derived_horizon(kind: Any, data: dict[str, Any]) -> Any:
    """The horizon the kind plans with; a different ``horizon_s`` in ``data`` is an error, and
    so is a derived horizon beyond the limits (blamed on the block's keys it derives from).
    Left as given when ``dt_s`` is invalid (the model reports it)."""
    try:
        section = TypeAdapter(kind.section).validate_python(data[kind.name])
    except ValidationError as exc:
        raise nested_validation_error(exc, (kind.name,)) from None
    try:
        dt = float(data.get("dt_s", ScenarioBase.model_fields["dt_s"].default))
    except (TypeError, ValueError):
        return data.get("horizon_s")
    derived = kind.derived_horizon_s(section, dt)
    if dt > 0 and (derived > MAX_HORIZON_S or derived / dt > MAX_HORIZON_STEPS + 1e-9):
        raise KeyedValueError(f"{kind.name}.{kind.derived_horizon_keys[0]}", f"the horizon derived from {' and '.join(f'{kind.name}.{k}' for k in kind.derived_horizon_keys)} "
                              f"is {derived:g} s ({derived / dt:.0f} steps of {dt:g} s); a plan spans at most {MAX_HORIZON_S:g} s and "
                              f"{MAX_HORIZON_STEPS} steps")
    given = data.get("horizon_s")
    if given is not None and not (isinstance(given, (int, float)) and math.isclose(given, derived, rel_tol=1e-9)):
        raise KeyedValueError("horizon_s", f"kind {kind.name} plans each segment in one piece: its horizon is the segment's cruise "
                              f"time, {derived:g} s; leave horizon_s out and set {kind.name}.segment_m or {kind.name}.v_desired_mps")
    return derived


def _mixed(data: dict[str, Any]) -> bool:
    """Whether the scenario mapping has a mixed platoon (``acc.penetration``) or a highway stream
    (``traffic.inflow``), whose SUMO-driven vehicles need the ``sumo_driver`` block."""
    platoon, traffic = data.get("acc"), data.get("traffic")
    return ((isinstance(platoon, dict) and platoon.get("penetration") is not None)
            or (isinstance(traffic, dict) and traffic.get("inflow") is not None))


def _kind_blocks() -> dict[str, Any]:
    blocks: dict[str, Any] = {}
    for kind in KINDS.values():
        blocks[kind.name] = (Optional[kind.section], Field(default=None, description=f"kind {kind.name} only: {kind.summary}"))
        for key, section in kind.extra_sections.items():
            blocks[key] = (Optional[section], Field(default=None, description=f"kind {kind.name} only"))
    return blocks


Scenario = create_model("Scenario", __base__=ScenarioBase, __module__=__name__, __doc__=(
    "One fully validated scenario (one run, once any sweep is expanded): the shared keys of "
    ":class:`ScenarioBase` and each kind's blocks (``acc``, ``png``, ``frenet``, ``traffic``)."), **_kind_blocks())

_KIND_SPECIFIC = tuple(Scenario.model_fields.keys() - ScenarioBase.model_fields.keys()) + tuple(
    key for kind in KINDS.values() for key in kind.top_level) + ("seed", "sumo_driver")  # keys left out of resolved() while None


@dataclass(frozen=True)
class Run:
    """One run of a scenario: its id, the sweep values that define it and the scenario."""

    run_id: str
    sweep_values: dict[str, Any]
    scenario: Scenario

    @cached_property
    def scenario_hash(self) -> str:
        """:func:`~emato_sumo.study.run_ids.scenario_hash` of the run's scenario, computed once
        (it reads every file the scenario names; a worker receives it with the run)."""
        return scenario_hash(self.scenario)


@dataclass(frozen=True)
class ScenarioFile:
    """A loaded scenario file: the base scenario, the runs its sweep expands to and what the
    console says about its overrides."""

    path: Path
    base: Scenario
    runs: tuple[Run, ...]
    notes: tuple[str, ...] = ()  # how the overrides were applied: a sweep they replaced, a study-wide one not applied here
    skipped: Mapping[str, str] = field(default_factory=dict)  # study-wide overrides (as given) not applied here -> why


def parse_override(text: str) -> tuple[str, Any]:
    """Split a ``key.path=value`` override; the value is parsed as YAML."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise InputError(f"expected key.path=value, got {text!r}", source="--set")
    try:
        return key, load_yaml_text(value, source="--set") if value.strip() else None
    except InputError as exc:
        raise InputError(f"value {value!r}: {exc.key + ': ' if exc.key else ''}{exc.reason}", source="--set", key=key) from None


_INDEXED = re.compile(r"^([^\[\]]+)((?:\[\d+\])*)$")


def _split_key(key: str, source: str) -> list[str | int]:
    parts: list[str | int] = []
    for part in key.split("."):
        match = _INDEXED.match(part)
        if match is None:
            raise InputError(f"malformed key {key!r}: use dotted names with optional [index]", source=source, key=key)
        parts.append(match.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    return parts


def set_path(data: dict[str, Any], key: str, value: Any, source: str) -> dict[str, Any]:
    """A copy of ``data`` with the dotted ``key`` (``a.b[2].c``) set to ``value``.

    Missing mappings are created, and a list or mapping the data leave at its default is first
    filled in with that default (from the schema), so that one entry can be changed
    (``traffic.lanes[0].count=10``). A name given for a block a name stands for becomes that
    block (``weights: holistic`` -> ``{preset: holistic}``) so that one of its values can be
    refined (``weights.w_f=1``). Below ``sweep`` the rest of the key is one dotted scenario key
    (``sweep.acc.d_min_m`` sets the sweep over ``acc.d_min_m``).
    """
    parts = _split_key(key, source)
    if parts[0] == "sweep" and len(parts) > 1:
        sweep = data.get("sweep") or {}
        if not isinstance(sweep, dict):
            raise InputError(f"sweep holds {sweep!r}, not a mapping of scenario keys to lists", source=source, key=key)
        return {**data, "sweep": {**sweep, key.split(".", 1)[1]: value}}
    out = dict(data)
    node: Any = out
    schema: SchemaNode | None = schema_root(Scenario)
    for depth, part in enumerate(parts[:-1]):
        where = key_path(tuple(parts[: depth + 1]))
        schema = schema.child(part) if schema is not None else None
        child = _child(node, part, where, source)
        if child is None:
            default = schema.default if schema is not None else NO_DEFAULT
            child = default if isinstance(default, (dict, list)) else {}
        if isinstance(child, str) and depth == 0 and part in SHORTHANDS:
            child = {SHORTHANDS[part]: child}
        if isinstance(child, (list, tuple)):
            child = list(child)
        elif isinstance(child, dict):
            child = dict(child)
        else:
            raise InputError(f"{where} holds {child!r}, not a mapping or list", source=source, key=key)
        node[part] = child
        node = child
    _child(node, parts[-1], key, source)
    node[parts[-1]] = value
    return out


def _child(node: Any, part: str | int, where: str, source: str) -> Any:
    if isinstance(part, int):
        if not isinstance(node, list):
            raise InputError(f"[{part}] indexes a list, but this is a mapping", source=source, key=where)
        if part >= len(node):
            raise InputError(f"no list entry [{part}]: the list has {len(node)} entries (from [0])", source=source, key=where)
        return node[part]
    if not isinstance(node, dict):
        raise InputError("expected a list index [i] here", source=source, key=where)
    return node.get(part)


def _check_sweep_key(key: str, source: Path) -> None:
    """A sweep key names a scenario key (any depth) other than ``name`` and ``sweep``, and not
    ``replications`` (which multiplies every cell)."""
    if key == "replications":
        raise InputError("replications is not a key to sweep over: it gives every cell of the sweep its number of runs; "
                         "set replications: N at the top level (or sweep seed)", source=source, key="sweep.replications")
    parts = _split_key(key, str(source))
    node = schema_root(Scenario)
    for depth, part in enumerate(parts):
        child = node.child(part) if not (depth == 0 and part in ("name", "sweep")) else None
        if child is None:
            where = key_path(tuple(parts[:depth]))
            keys = [k for k in node.keys() if depth or k not in ("name", "sweep")]
            allowed = f"the keys {('of ' + where) if where else 'at the top level'}: {', '.join(keys)}" if keys else f"{where} has no keys below it"
            raise InputError(f"{key_path(tuple(parts[: depth + 1]))} is not a scenario key to sweep over; allowed are {allowed}",
                             source=source, key=f"sweep.{key}")
        node = child


def _resolve_relative(data: dict[str, Any], base_dir: Path, relative_to: Path | None = None) -> dict[str, Any]:
    """Make relative file-valued entries (vehicle, slope, cycle, network) absolute, resolved
    against ``base_dir`` (the file's folder); with ``relative_to``, relative to that folder instead."""

    def fix(value: Any, is_path: Any) -> Any:
        if isinstance(value, str) and is_path(value) and not Path(value).is_absolute():
            path = (base_dir / value).resolve()
            return str(path) if relative_to is None else os.path.relpath(path, relative_to)
        return value

    out = dict(data)
    for key, is_path in (
        ("vehicle", vehicles.is_vehicle_file),
        ("slope", road.is_profile_file),
        ("network", lambda value: True),  # always a file
        ("cycle", cycles.is_cycle_file),
    ):
        if key in out:
            value = out[key]
            out[key] = [fix(v, is_path) for v in value] if isinstance(value, list) else fix(value, is_path)
    return out


def _check_references(scenario: Scenario, source: Path) -> None:
    """Load what the scenario names (slope profile, cycle and network files; the vehicle's
    emission class) to catch errors early."""
    try:
        road.load(scenario.slope)
    except InputError as exc:
        raise InputError(exc.reason if exc.source is None else str(exc), source=source, key="slope") from None
    for name in scenario.cycle_names:
        if cycles.is_cycle_file(name) and not Path(name).is_file():
            raise InputError(f"drive cycle file {name} not found", source=source, key="cycle")
    if scenario.network is not None:
        if not Path(scenario.network).is_file():
            raise InputError(f"network file {scenario.network} not found", source=source, key="network")
        try:
            network.lane_slope_profile(scenario.network, network.reference_lane_id(KINDS[scenario.kind].road))
        except ValueError as exc:
            raise InputError(str(exc), source=source, key="network") from None
    try:
        sumo_map.check_emission_class(scenario.vehicle_model.sumo.emission_class)
    except InputError as exc:
        raise InputError(f"{scenario.vehicle}: sumo.emission_class: {exc.reason}", source=source, key="vehicle") from None


def _in_run(error: InputError, source: Path, context: str) -> InputError:
    """``error`` attributed to ``source`` (unless it names its own file) and, in a sweep, to the run."""
    reason = f"{error.reason} (in sweep run {context})" if context else error.reason
    return InputError(reason, source=error.source or source, key=error.key)


def _validate(data: dict[str, Any], source: Path, context: str = "", runnable: bool = True) -> Scenario:
    """The validated scenario of ``data``; with ``runnable``, also the checks of its kind
    that need no simulation (a sweep's base scenario is not run itself)."""
    try:
        scenario = Scenario.model_validate(data)
        _check_references(scenario, source)
        if runnable:
            KINDS[scenario.kind].check(scenario)
    except ValidationError as exc:
        raise _in_run(validation_error(exc, source, Scenario), source, context) from None
    except InputError as exc:
        raise _in_run(exc, source, context) from None
    return scenario


def expand(data: dict[str, Any], source: Path) -> tuple[Scenario, tuple[Run, ...]]:
    """Validate ``data`` (a scenario mapping) and expand its sweep into runs.

    Relative file paths, also those among the sweep values, are resolved against the folder
    of ``source``; run ids are made from the sweep values as written.
    """
    for key in data.get("sweep") or {} if isinstance(data.get("sweep"), dict) else {}:
        _check_sweep_key(str(key), source)
    base_dir = Path(source).resolve().parent
    data = _resolve_relative(data, base_dir)
    base = _validate(data, source, runnable=False)
    keys = list(base.sweep)
    for key in keys:
        if not base.sweep[key]:
            raise InputError("needs at least one value", source=source, key=f"sweep.{key}")
    adapt = KINDS[base.kind].adapt_sweep
    sweep = adapt(base, dict(base.sweep)) if adapt is not None else base.sweep
    check_distinct_values(sweep, source)
    _check_replicated_seeds(sweep, seed_key(KINDS[base.kind]), base.replications, source)
    runs = []
    for combination in itertools.product(*(sweep[key] for key in keys)):
        cell = dict(zip(keys, combination))
        run_data = {k: v for k, v in data.items() if k != "sweep"}
        for key, value in cell.items():
            run_data = set_path(run_data, key, value, source=str(source))
        for values, replica_data in _replications(cell, run_data, base.replications, source):
            context = ", ".join(f"{k}={v}" for k, v in values.items())
            runs.append(Run(run_id(values), values, _validate(_resolve_relative(replica_data, base_dir), source, context)))
    check_distinct_runs([(run.sweep_values, run.scenario.resolved()) for run in runs], source)
    return base, tuple(runs)


def _check_replicated_seeds(sweep: Mapping[str, Sequence[Any]], key: str, count: int, source: Path) -> None:
    """Seeds swept over ``key`` lie at least ``count`` apart, so that the replications of two
    cells (seeds ``s ... s + count - 1``) never run with the same seed."""
    whole = sorted(s for s in sweep.get(key, ()) if isinstance(s, int) and not isinstance(s, bool))
    for low, high in itertools.pairwise(whole):
        if high - low < count:
            raise InputError(f"replications: {count} runs each cell with the seeds s ... s + {count - 1}, so the swept seeds {low} and "
                             f"{high} would share a seed: space the swept seeds at least {count} apart", source=source,
                             key=f"sweep.{key}")


def _replications(cell: dict[str, Any], run_data: dict[str, Any], count: int,
                  source: Path) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """The runs of one sweep cell (its sweep values, its scenario mapping): itself when
    ``count`` is 1; else ``count`` replications, replication ``k`` with the sweep value
    ``replication: k`` and SUMO's seed (:func:`~emato_sumo.kinds.base.seed_key`; its default
    when unset) plus ``k`` written out, and without ``replications`` (each run is one replication)."""
    if count == 1:
        return [(cell, run_data)]
    key = seed_key(KINDS[run_data["kind"]])
    node: Any = run_data
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    given = node
    first = DEFAULT_SEED if given is None else given
    single = {k: v for k, v in run_data.items() if k != "replications"}
    whole = isinstance(first, int) and not isinstance(first, bool)  # else the run's validation names the bad seed
    return [({**cell, REPLICATION_KEY: k}, set_path(single, key, first + k if whole else first, source=str(source)))
            for k in range(count)]


@dataclass(frozen=True)
class Overrides:
    """Overrides from one place: ``key.path=value`` strings (the value parsed as YAML) or a
    mapping of dotted keys to values, applied in order. ``source`` names them in messages
    (``--set``, ``overrides``, a study file's entry); relative file paths among their values
    resolve against ``base_dir`` (default: the current folder). ``where_accepted``: a
    study-wide override, not applied (and noted) where the file's kind does not accept its
    key (:func:`not_accepted`)."""

    items: Mapping[str, Any] | Sequence[str] = ()
    source: str = "--set"
    base_dir: Path | None = None
    where_accepted: bool = False

    def pairs(self) -> list[tuple[str, Any, str]]:
        """``(key, value, text)`` of each override; ``text`` as the user wrote it."""
        if isinstance(self.items, Mapping):
            return [(key, value, f"{key}={value}") for key, value in self.items.items()]
        return [(*parse_override(text), text) for text in self.items]


def load(path: str | Path, overrides: Mapping[str, Any] | Sequence[str] = (), overrides_source: str = "--set", *,
         entry: Overrides | None = None, study_wide: bool = False) -> ScenarioFile:
    """Read, override (``key.path=value`` strings, or a mapping of dotted keys to values),
    validate and expand a scenario file. ``entry``: a study file's overrides of this file,
    applied first; ``study_wide``: ``overrides`` apply to every file of a study, so where this
    file's kind does not accept one it is skipped (and noted)."""
    path = Path(path)
    data = read_yaml(path, what="scenario file")
    if "name" not in data:
        data["name"] = _name_from_file(path, overrides)
    return load_mapping(data, overrides, path, overrides_source, entry=entry, study_wide=study_wide)


def load_mapping(data: Mapping[str, Any], overrides: Mapping[str, Any] | Sequence[str] = (), source: str | Path = "<scenario mapping>",
                 overrides_source: str = "--set", *, entry: Overrides | None = None, study_wide: bool = False) -> ScenarioFile:
    """Override, validate and expand a scenario given as a mapping (the content of a scenario
    file). ``overrides``: ``key.path=value`` strings (the value parsed as YAML) or a mapping of
    dotted keys to values, applied in order (``entry`` and ``study_wide`` as in :func:`load`).
    Relative file paths written in the mapping resolve against the folder of ``source`` (the
    current folder for the default, which names no file), those given in ``overrides``
    against the current folder. An override of a key that the sweep sweeps replaces that
    sweep (noted); one of a part of a swept key, or of a block holding one, is an error
    naming the sweep. Errors name ``source``, and the override (``overrides_source``:
    ``--set`` or ``overrides``) that gave the bad key. Without a ``name`` the scenario is
    called ``scenario``."""
    data = {"name": "scenario", **data}
    groups = ([entry] if entry is not None else []) + [Overrides(overrides, overrides_source, where_accepted=study_wide)]
    given: list[tuple[str, str, str]] = []
    notes: list[str] = []
    skipped: dict[str, str] = {}
    for group in groups:
        for key, value, text in group.pairs():
            reason = not_accepted(data.get("kind"), key, value) if group.where_accepted else None
            if reason is not None:
                notes.append(f"{group.source} {text} is not applied to kind {data.get('kind')}: {reason}")
                skipped[text] = reason
                continue
            value = _paths_moved(key, value, (group.base_dir or Path.cwd()).resolve(), Path(source).resolve().parent)
            data, note = _replace_sweep(data, key, text, group.source)
            if note:
                notes.append(note)
            data = set_path(data, key, value, source=group.source)
            given.append((key, text, group.source))
    try:
        base, runs = expand(data, Path(source))
    except InputError as exc:
        raise _blame_override(exc, Path(source), given) from None
    return ScenarioFile(path=Path(source), base=base, runs=runs, notes=tuple(notes), skipped=skipped)


def _paths_moved(key: str, value: Any, given_in: Path, file_dir: Path) -> Any:
    """``value`` of override ``key`` with its relative file paths (vehicle, slope, cycle,
    network; also as sweep values), which are relative to ``given_in``, rewritten relative to
    ``file_dir`` (where the scenario's own paths resolve), so that a sweep value keeps the run
    id it has when the file lists it. Unchanged when the two folders are one."""
    if given_in == file_dir:
        return value
    if key == "sweep" and isinstance(value, dict):
        return {k: _paths_moved(f"sweep.{k}", v, given_in, file_dir) for k, v in value.items()}
    if key.startswith("sweep.") and isinstance(value, (list, tuple)):
        inner = key.removeprefix("sweep.")
        return [_resolve_relative({inner: v}, given_in, file_dir)[inner] for v in value]
    return _resolve_relative({key: value}, given_in, file_dir)[key]


def _replace_sweep(data: dict[str, Any], key: str, text: str, source: str) -> tuple[dict[str, Any], str | None]:
    """``data`` without the sweep over ``key`` when the override ``key`` sets what it sweeps,
    and the note saying so; an :class:`InputError` naming the sweep when the override sets a
    part of a swept key or a block holding one (each run would undo it). Sweep overrides
    (``sweep.*``) pass unchanged."""
    sweep = data.get("sweep")
    if key == "sweep" or key.startswith("sweep.") or not isinstance(sweep, dict):
        return data, None
    if key in sweep:
        values = sweep[key]
        shown = yaml.safe_dump(list(values) if isinstance(values, (list, tuple)) else values, default_flow_style=True).strip()
        rest = {k: v for k, v in sweep.items() if k != key}
        return {**data, "sweep": rest}, f"{source} {text} replaces the sweep over {key} ({shown})"
    for swept in sweep:
        if _below(key, swept) or _below(swept, key):
            raise InputError(f"the file sweeps {swept}, so each run would set {swept} and undo this override: change the sweep "
                             f"instead (--set 'sweep.{swept}=[...]'), or set {swept} itself to replace the sweep",
                             source=f"{source} {text}", key=f"sweep.{swept}")
    return data, None


def _below(key: str, other: str) -> bool:
    """Whether the dotted ``key`` lies below ``other`` (``weights.w_f`` below ``weights``, ``a[0]`` below ``a``)."""
    return key.startswith(other + ".") or key.startswith(other + "[")


def _blame_override(error: InputError, path: Path, overrides: list[tuple[str, str, str]]) -> InputError:
    """``error`` attributed to the override (``key``, ``text``, its source such as ``--set``)
    that gave the bad key, if one did."""
    if error.source != str(path) or not error.key:
        return error
    for key, text, overrides_source in reversed(overrides):
        for given in (key, key.removeprefix("sweep.")):
            if error.key == given or _below(error.key, given) or _below(given, error.key):
                return InputError(error.reason, source=f"{path} ({overrides_source} {text})", key=error.key)
    return error


def dump_resolved(scenario_file: ScenarioFile) -> str:
    """YAML text of the fully resolved base scenario, then (as comments) the algorithms of its
    kind and the list of its runs."""
    base = scenario_file.base
    kind = KINDS[base.kind]
    text = yaml.safe_dump(base.resolved(), sort_keys=False, default_flow_style=None)
    width = max(map(len, kind.algorithms))
    lines = [text.rstrip(), f"# kind {kind.name}: {kind.summary}; its algorithms:"]
    lines += [f"#   {name:<{width}}  {algorithm.summary}" for name, algorithm in kind.algorithms.items()]
    cycles_per_run = {len(run.scenario.cycle_names) for run in scenario_file.runs}
    if base.stop.time_s is not None and max(cycles_per_run, default=0) > 1:
        lines.append(f"# stop.time_s = {base.stop.time_s:g} s applies to each drive cycle: a run of {max(cycles_per_run)} cycles "
                     f"simulates {max(cycles_per_run)} x {base.stop.time_s:g} s")
    lines += [f"# {len(scenario_file.runs)} run(s):"] + [f"#   {run.run_id}" for run in scenario_file.runs]
    return "\n".join(lines) + "\n"

