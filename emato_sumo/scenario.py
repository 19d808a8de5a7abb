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
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import Field, TypeAdapter, ValidationError, create_model, field_validator, model_validator
from pydantic import with_config

from emato_sumo import cycles, road, vehicles
from emato_sumo.config import KeyedValueError, StrictModel, read_yaml, validation_error
from emato_sumo.errors import InputError
from emato_sumo.kinds import KINDS
from emato_sumo.planning.settings import SETTINGS_CONFIG
from emato_sumo.planning.solver_settings import SolverSettings
from emato_sumo.planning.types import Horizon
from emato_sumo.planning.weights import PRESETS as WEIGHT_PRESETS
from emato_sumo.planning.weights import WEIGHT_NAMES, ObjectiveWeights
from emato_sumo.planning.weights import preset as weight_preset
from emato_sumo.run_ids import check_distinct_runs, check_distinct_values, run_id
from emato_sumo.vehicles import VehicleModel

DEFAULT_VEHICLE = "truck"


@with_config(SETTINGS_CONFIG)
@dataclass(frozen=True)
class Weights(ObjectiveWeights):
    """The ``weights:`` block: the objective weights and the preset they came from."""

    preset: Optional[str] = None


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

    time_s: Optional[float] = Field(default=None, gt=0, le=1e6, description="simulated time [s]")
    distance_m: Optional[float] = Field(default=None, gt=0, le=1e6, description="distance along the road [m]")


class Output(StrictModel):
    """Where results go: ``<dir>/<scenario name>/<run id>/``."""

    dir: str = Field(default="results", description="results folder")
    timeseries: bool = Field(default=True, description="write timeseries.csv")
    traffic: bool = Field(default=False, description="highway: also record every traffic vehicle's rows in the timeseries")


class ScenarioBase(StrictModel):
    """The keys every kind shares; :data:`Scenario` adds each kind's blocks (see the module doc)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="the results folder's name (default: the file name)")
    kind: Literal[tuple(KINDS)]  # type: ignore[valid-type]
    vehicle: str = Field(description="sedan | truck | path of a vehicle YAML file")
    slope: str = Field(description=f"{' | '.join(road.PROFILE_NAMES)} | path of a profile CSV")
    algorithm: str = Field(description="one of the kind's algorithms")
    cycle: Optional[str | tuple[str, ...]] = Field(default=None, description="acc: a drive cycle (name or .mat/.csv path) or a list of them")
    window: Optional[Literal["paper", "full"] | tuple[float, float]] = Field(
        default=None, description="acc: paper (the paper's window per cycle) | full | [start_s, end_s]")
    horizon_s: float = Field(gt=0, le=60, description="planning horizon [s]: from the present to the plan's last sample")
    dt_s: float = Field(default=0.1, ge=0.001, le=1.0, description="simulation and planning step [s]")
    solver: SolverSettings = Field(default_factory=SolverSettings, description="the EMATO NLP solver: sqp | ipopt | a mapping of settings")
    weights: Weights = Field(description="a preset name or a mapping {preset, w_v, w_a, w_b, w_j, w_f}")
    network: Optional[str] = Field(default=None, description="a SUMO network with elevation; default: the standard one")
    stop: Stop = Stop()
    output: Output = Output()
    sweep: dict[str, tuple[Any, ...]] = Field(default_factory=dict, description="dotted scenario keys -> lists of values")

    @field_validator("solver", mode="before")
    @classmethod
    def _solver_shorthand(cls, value: Any) -> Any:
        return {"method": value} if isinstance(value, str) else value

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict) or data.get("kind") not in KINDS:
            return data
        kind = KINDS[data["kind"]]
        data = dict(data)
        for key, value in {**kind.defaults, **kind.top_level}.items():
            if key not in ("weights", "stop"):
                data.setdefault(key, value)
        for section in (kind.name, *kind.extra_sections):
            data.setdefault(section, {})
        data.setdefault("vehicle", DEFAULT_VEHICLE)
        stop = data.setdefault("stop", {})
        if isinstance(stop, dict) and not stop:
            data["stop"] = dict(kind.defaults["stop"])
        try:
            vehicle_name = vehicles.load(data["vehicle"]).name
        except InputError as exc:
            raise KeyedValueError("vehicle", exc.reason if exc.source is None else str(exc)) from None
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
        for other in KINDS.values():
            if other is kind:
                continue
            for key in (other.name, *other.extra_sections, *other.top_level):
                if key not in (kind.name, *kind.extra_sections, *kind.top_level) and getattr(self, key) is not None:
                    raise KeyedValueError(key, f"applies to kind {other.name} only; this scenario is kind {self.kind}")
        steps = self.horizon_s / self.dt_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 2:
            raise KeyedValueError("horizon_s", f"{self.horizon_s:g} s must be a multiple (at least 2) of dt_s = {self.dt_s:g} s")
        if isinstance(self.window, tuple) and not 0 <= self.window[0] < self.window[1]:
            raise KeyedValueError("window", f"need 0 <= start < end, got [{self.window[0]:g}, {self.window[1]:g}] s")
        for name in self.cycle_names:
            if name.upper() not in cycles.CYCLE_NAMES and Path(name).suffix.lower() not in (".mat", ".csv"):
                raise KeyedValueError("cycle", f"unknown drive cycle {name!r}: allowed {', '.join(cycles.CYCLE_NAMES)} or a .mat/.csv path")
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

        Blocks and keys that do not apply to the scenario's kind (all ``None``) are left out.
        """
        data = self.model_dump(mode="json")
        return {key: value for key, value in data.items() if value is not None or key not in _KIND_SPECIFIC}


def _derived_horizon(kind: Any, data: dict[str, Any]) -> Any:
    """The horizon the kind plans with; a different ``horizon_s`` in ``data`` is an error.
    Left as given when the kind's block or ``dt_s`` is invalid (the model reports those)."""
    try:
        section = TypeAdapter(kind.section).validate_python(data[kind.name])
        dt = float(data.get("dt_s", ScenarioBase.model_fields["dt_s"].default))
    except (ValidationError, TypeError, ValueError):
        return data.get("horizon_s")
    derived = kind.derived_horizon_s(section, dt)
    given = data.get("horizon_s")
    if given is not None and not (isinstance(given, (int, float)) and math.isclose(given, derived, rel_tol=1e-9)):
        raise KeyedValueError("horizon_s", f"kind {kind.name} plans each segment in one piece: its horizon is the segment's cruise "
                              f"time, {derived:g} s; leave horizon_s out and set {kind.name}.segment_m or {kind.name}.v_desired_mps")
    return derived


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
    key for kind in KINDS.values() for key in kind.top_level)


@dataclass(frozen=True)
class Run:
    """One run of a scenario: its id, the sweep values that define it and the scenario."""

    run_id: str
    sweep_values: dict[str, Any]
    scenario: Scenario


@dataclass(frozen=True)
class ScenarioFile:
    """A loaded scenario file: the base scenario and the runs its sweep expands to."""

    path: Path
    base: Scenario
    runs: tuple[Run, ...]


def parse_override(text: str) -> tuple[str, Any]:
    """Split a ``key.path=value`` override; the value is parsed as YAML."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise InputError(f"expected key.path=value, got {text!r}", source="--set")
    try:
        return key, yaml.safe_load(value) if value.strip() else None
    except yaml.YAMLError as exc:
        raise InputError(f"value {value!r} is not valid YAML: {exc}", source="--set", key=key) from None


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

    Missing mappings are created; a preset name met on the way becomes ``{preset: name}``
    so that one of its values can be refined (``weights.w_f=1``).
    """
    parts = _split_key(key, source)
    out = dict(data)
    node: Any = out
    for depth, part in enumerate(parts[:-1]):
        where = key if depth == len(parts) - 2 else ".".join(str(p) for p in parts[: depth + 1])
        child = _child(node, part, where, source)
        if child is None:
            child = {}
        elif isinstance(child, str):
            child = {"preset": child}
        elif isinstance(child, (list, tuple)):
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
        if not isinstance(node, list) or part >= len(node):
            raise InputError(f"no list entry [{part}] here", source=source, key=where)
        return node[part]
    if not isinstance(node, dict):
        raise InputError("expected a list index here", source=source, key=where)
    return node.get(part)


def _resolve_relative(data: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """Make file-valued entries (vehicle, slope, cycle, network) absolute, relative to the file."""

    def fix(value: Any, is_path: Any) -> Any:
        if isinstance(value, str) and is_path(value) and not Path(value).is_absolute():
            return str((base_dir / value).resolve())
        return value

    def looks_like_file(value: str) -> bool:
        return Path(value).suffix != "" or "/" in value

    out = dict(data)
    for key, is_path in (
        ("vehicle", lambda v: v not in vehicles.PRESETS and looks_like_file(v)),
        ("slope", lambda v: v not in road.PROFILE_NAMES and looks_like_file(v)),
        ("network", looks_like_file),
        ("cycle", lambda v: v.upper() not in cycles.CYCLE_NAMES and looks_like_file(v)),
    ):
        if key in out:
            value = out[key]
            out[key] = [fix(v, is_path) for v in value] if isinstance(value, list) else fix(value, is_path)
    return out


def _check_references(scenario: Scenario, source: Path) -> None:
    """Load what the scenario names (slope profile, cycle and network files) to catch errors early."""
    try:
        road.load(scenario.slope)
    except InputError as exc:
        raise InputError(exc.reason, source=exc.source or source, key=exc.key or "slope") from None
    for name in scenario.cycle_names:
        if name.upper() not in cycles.CYCLE_NAMES and not Path(name).is_file():
            raise InputError(f"drive cycle file {name} not found", source=source, key="cycle")
    if scenario.network is not None and not Path(scenario.network).is_file():
        raise InputError(f"network file {scenario.network} not found", source=source, key="network")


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
        raise _in_run(validation_error(exc, source), source, context) from None
    except InputError as exc:
        raise _in_run(exc, source, context) from None
    return scenario


def expand(data: dict[str, Any], source: Path) -> tuple[Scenario, tuple[Run, ...]]:
    """Validate ``data`` (a scenario mapping) and expand its sweep into runs.

    Relative file paths, also those among the sweep values, are resolved against the folder
    of ``source``; run ids are made from the sweep values as written.
    """
    base_dir = Path(source).resolve().parent
    data = _resolve_relative(data, base_dir)
    base = _validate(data, source, runnable=False)
    keys = list(base.sweep)
    for key in keys:
        if key.split(".")[0] not in Scenario.model_fields or key.split(".")[0] in ("sweep", "name"):
            allowed = ", ".join(f for f in Scenario.model_fields if f not in ("sweep", "name"))
            raise InputError(f"unknown scenario key to sweep over; allowed keys start with one of {allowed}", source=source, key=f"sweep.{key}")
        if not base.sweep[key]:
            raise InputError("needs at least one value", source=source, key=f"sweep.{key}")
    check_distinct_values(base.sweep, source)
    runs = []
    for combination in itertools.product(*(base.sweep[key] for key in keys)):
        values = dict(zip(keys, combination))
        run_data = {k: v for k, v in data.items() if k != "sweep"}
        for key, value in values.items():
            run_data = set_path(run_data, key, value, source=str(source))
        context = ", ".join(f"{k}={v}" for k, v in values.items())
        runs.append(Run(run_id(values), values, _validate(_resolve_relative(run_data, base_dir), source, context)))
    check_distinct_runs([(run.sweep_values, run.scenario.resolved()) for run in runs], source)
    return base, tuple(runs)


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> ScenarioFile:
    """Read, override (``key.path=value`` strings), validate and expand a scenario file."""
    path = Path(path)
    data = read_yaml(path)
    data.setdefault("name", path.stem)
    for text in overrides:
        key, value = parse_override(text)
        data = set_path(data, key, value, source="--set")
    base, runs = expand(data, path)
    return ScenarioFile(path=path, base=base, runs=runs)


def dump_resolved(scenario_file: ScenarioFile) -> str:
    """YAML text of the fully resolved base scenario, then (as comments) the algorithms of its
    kind and the list of its runs."""
    base = scenario_file.base
    kind = KINDS[base.kind]
    text = yaml.safe_dump(base.resolved(), sort_keys=False, default_flow_style=None)
    width = max(map(len, kind.algorithms))
    lines = [text.rstrip(), f"# kind {kind.name}: {kind.summary}; its algorithms:"]
    lines += [f"#   {name:<{width}}  {algorithm.summary}" for name, algorithm in kind.algorithms.items()]
    lines += [f"# {len(scenario_file.runs)} run(s):"] + [f"#   {run.run_id}" for run in scenario_file.runs]
    return "\n".join(lines) + "\n"

