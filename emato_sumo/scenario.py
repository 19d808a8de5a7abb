"""Scenario files: YAML -> validated, fully resolved :class:`Scenario` objects and sweeps.

A scenario file describes one study: its kind (``acc`` car following behind a drive-cycle
leader, ``png`` pulse-and-glide cruise, ``frenet`` three-lane highway with traffic), the
vehicle, the slope profile, the algorithm and its settings. A ``sweep:`` block maps scenario
keys (dotted paths such as ``acc.d_min_m``) to lists of values; the scenario then stands for
the Cartesian product of those values, one run each. Values may be named presets (a vehicle,
a slope profile, a weight set).

Every key is checked: unknown keys are errors, and errors name the file, the key path and
what is allowed. :func:`load` applies ``--set key.path=value`` overrides (the value parsed as
YAML) before validation; :meth:`Scenario.resolved` writes every default out.
"""

from __future__ import annotations

import hashlib
import itertools
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import Field, ValidationError, field_validator, model_validator

from emato_sumo import cycles, road, vehicles
from emato_sumo.config import KeyedValueError, StrictModel, read_yaml, validation_error
from emato_sumo.errors import InputError
from emato_sumo.planning.weights import PRESETS as WEIGHT_PRESETS
from emato_sumo.planning.weights import WEIGHT_NAMES
from emato_sumo.planning.weights import preset as weight_preset

KINDS = ("acc", "png", "frenet")
ALGORITHMS: dict[str, tuple[str, ...]] = {
    "acc": ("Quintic", "EMATO-B", "EMATO-R", "EMATO-V", "SUMO-IDM", "SUMO-ACC"),
    "png": ("CC", "Quintic-E", "EMATO"),
    "frenet": ("QF-V", "QF-M", "QF-E", "EMATO-FV", "EMATO-FM", "EMATO-FE"),
}
DEFAULT_ALGORITHM = {"acc": "EMATO-R", "png": "EMATO", "frenet": "EMATO-FM"}
DEFAULT_STOP_DISTANCE_M = {"acc": None, "png": 900.0, "frenet": 2200.0}

DEFAULT_WEIGHTS = {"acc": "acc_2024", "png": "png", "frenet": "holistic"}


class Weights(StrictModel):
    """Objective weights: speed tracking, acceleration, brake, jerk, fuel efficiency."""

    preset: str | None = Field(default=None, description="the named set the values came from")
    w_v: float = Field(default=0.0, ge=0)
    w_a: float = Field(default=0.0, ge=0)
    w_b: float = Field(default=0.0, ge=0)
    w_j: float = Field(default=0.0, ge=0)
    w_f: float = Field(default=0.0, ge=0)

    def values(self) -> tuple[float, float, float, float, float]:
        """``(w_v, w_a, w_b, w_j, w_f)``."""
        return (self.w_v, self.w_a, self.w_b, self.w_j, self.w_f)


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


class AccSettings(StrictModel):
    """Car following behind a drive-cycle leader (docs/method.md, decision 9)."""

    d_min_m: float = Field(default=30.0, gt=0, description="minimum gap, also the ACC spacing offset")
    d_max_m: float = Field(default=200.0, gt=0, description="the gap stays below d_min + d_max")
    time_headway_s: float = Field(default=1.5, ge=0)
    end_relax_m: float = Field(default=30.0, ge=0, description="EMATO-R end-position tolerance")
    initial_gap_m: float | Literal["paper"] = Field(
        default="paper", description="gap at the start; 'paper' = the reference's effective gap per cycle"
    )
    speed_tracking_weight: float | None = Field(
        default=None, ge=0, description="EMATO-V's w_v; null = 0.01 w_j as the reference"
    )
    platoon_size: int = Field(default=1, ge=1, le=50, description="egos in a row behind the leader")

    @field_validator("initial_gap_m")
    @classmethod
    def _positive_gap(cls, value: float | str) -> float | str:
        if not isinstance(value, str) and value <= 0:
            raise ValueError("must be positive or 'paper'")
        return value


class PngSettings(StrictModel):
    """Pulse-and-glide cruise on a flat road (docs/method.md, decision 12)."""

    v_desired_mps: float = Field(default=20.0, gt=0)
    segment_m: float = Field(default=150.0, gt=0, description="replanning interval")
    duration_factors: tuple[float, float] = Field(
        default=(0.9, 1.5), description="Quintic-E end times span these multiples of segment/v_desired"
    )
    duration_step_s: float = Field(default=0.1, gt=0)
    emato_jerk_max_mps3: float = Field(default=2.0, gt=0)
    emato_accel_bounds_mps2: tuple[float, float] = (-5.0, 5.0)


class TrafficLane(StrictModel):
    """A lane of evenly spaced traffic vehicles."""

    lane: int = Field(ge=0)
    speed_kmh: float = Field(gt=0)
    first_s_m: float = Field(ge=0)
    spacing_m: float = Field(gt=0)
    count: int = Field(ge=0)


PAPER_TRAFFIC = (
    TrafficLane(lane=0, speed_kmh=50.0, first_s_m=0.0, spacing_m=70.0, count=26),
    TrafficLane(lane=1, speed_kmh=56.0, first_s_m=30.0, spacing_m=90.0, count=20),
    TrafficLane(lane=2, speed_kmh=60.0, first_s_m=40.0, spacing_m=70.0, count=26),
)


class Traffic(StrictModel):
    """Traffic on the highway: constant speed in lane (the paper) or SUMO's own models."""

    model: Literal["constant", "sumo"] = "constant"
    seed: int = 42
    vehicle_length_m: float = Field(default=4.5, gt=0)
    vehicle_width_m: float = Field(default=2.0, gt=0)
    lanes: tuple[TrafficLane, ...] = PAPER_TRAFFIC


class FrenetSettings(StrictModel):
    """The Frenet highway planner (docs/method.md sections 6.4-6.6 and 7.5, decisions 13-15)."""

    start_s_m: float = Field(default=100.0, ge=0)
    start_lane: int = Field(default=1, ge=0)
    v_desired_mps: float = Field(default=70.0 / 3.6, gt=0)
    lateral_offsets_m: tuple[float, ...] = Field(default=(-5.0, -4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0), min_length=1)
    safety_radius_m: float = Field(default=5.0, gt=0)
    max_curvature_per_m: float = Field(default=0.1, gt=0)
    acc_d_min_m: float = Field(default=50.0, gt=0)
    acc_time_headway_s: float = Field(default=1.5, ge=0)
    acc_min_gap_m: float | None = Field(default=5.0, gt=0, description="ACC candidates down to this bumper gap; null: the reference's set only")
    min_gap_m: float = Field(default=1.0, ge=0, description="footprint test: bumper gap kept where bodies overlap laterally")
    jerk_sum_limit: float | None = Field(default=1000.0, gt=0, description="the reference's hidden rule on the summed squared jerks; null: off")
    look_ahead_m: float = Field(default=100.0, gt=0)
    look_behind_m: float = Field(default=50.0, gt=0)
    egos: int = Field(default=1, ge=1, description="egos on the road, each traffic to the others")
    ego_spacing_m: float = Field(default=60.0, gt=0, description="further egos start this much further ahead each")


class Stop(StrictModel):
    """When a run ends: after ``time_s`` simulated, or once the ego travelled ``distance_m``."""

    time_s: float | None = Field(default=None, gt=0)
    distance_m: float | None = Field(default=None, gt=0)


class Output(StrictModel):
    """Where results go: ``<dir>/<scenario name>/<run id>/``."""

    dir: str = "results"
    timeseries: bool = True


class Scenario(StrictModel):
    """One fully validated scenario (one run, once any sweep is expanded)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    kind: Literal["acc", "png", "frenet"]
    vehicle: str
    slope: str = "flat"
    algorithm: str
    cycle: str | tuple[str, ...] | None = None
    window: Literal["paper", "full"] | tuple[float, float] | None = None
    horizon_s: float = Field(default=5.0, gt=0)
    dt_s: float = Field(default=0.1, gt=0)
    solver: Literal["sqp", "ipopt"] = Field(default="sqp", description="NLP solver of the EMATO algorithms")
    weights: Weights
    network: str | None = Field(default=None, description="SUMO network; default: the standard one")
    acc: AccSettings | None = None
    png: PngSettings | None = None
    frenet: FrenetSettings | None = None
    traffic: Traffic | None = None
    stop: Stop = Stop()
    output: Output = Output()
    sweep: dict[str, tuple[Any, ...]] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict) or data.get("kind") not in KINDS:
            return data
        kind = data["kind"]
        data = dict(data)
        data.setdefault("algorithm", DEFAULT_ALGORITHM[kind])
        data.setdefault(kind, {})
        if kind == "acc":
            data.setdefault("cycle", "HWFET")
            data.setdefault("window", "paper")
        if kind == "frenet":
            data.setdefault("traffic", {})
            data.setdefault("slope", "rolling")
        data.setdefault("vehicle", "truck")
        stop = data.setdefault("stop", {})
        if isinstance(stop, dict) and not stop:
            data["stop"] = {"distance_m": DEFAULT_STOP_DISTANCE_M[kind]}
        try:
            vehicle_name = vehicles.load(data["vehicle"]).name
        except InputError as exc:
            raise KeyedValueError("vehicle", exc.reason if exc.source is None else str(exc)) from None
        weights = data.get("weights", DEFAULT_WEIGHTS[kind])
        data["weights"] = resolve_weights(weights, vehicle_name, DEFAULT_WEIGHTS[kind])
        return data

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        if self.algorithm not in ALGORITHMS[self.kind]:
            raise KeyedValueError("algorithm", f"{self.algorithm!r} is not an algorithm of kind {self.kind}: allowed {', '.join(ALGORITHMS[self.kind])}")
        for other in (*KINDS, "traffic"):
            applies_to = "frenet" if other == "traffic" else other
            if applies_to != self.kind and getattr(self, other) is not None:
                raise KeyedValueError(other, f"applies to kind {applies_to} only; this scenario is kind {self.kind}")
        if self.kind != "acc":
            for key in ("cycle", "window"):
                if getattr(self, key) is not None:
                    raise KeyedValueError(key, f"applies to kind acc only; this scenario is kind {self.kind}")
        steps = self.horizon_s / self.dt_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 2:
            raise KeyedValueError("horizon_s", f"{self.horizon_s:g} s must be a multiple (at least 2) of dt_s = {self.dt_s:g} s")
        if isinstance(self.window, tuple) and not self.window[0] < self.window[1]:
            raise KeyedValueError("window", f"start {self.window[0]:g} s must be before end {self.window[1]:g} s")
        for name in self.cycle_names:
            if name.upper() not in cycles.CYCLE_NAMES and Path(name).suffix.lower() not in (".mat", ".csv"):
                raise KeyedValueError("cycle", f"unknown drive cycle {name!r}: allowed {', '.join(cycles.CYCLE_NAMES)} or a .mat/.csv path")
            if self.acc.initial_gap_m == "paper" and name.upper() not in cycles.PAPER_INITIAL_GAPS_M:
                raise KeyedValueError("acc.initial_gap_m", f"'paper' is known only for the paper's cycles; set a number for cycle {name!r}")
        if self.kind == "frenet" and self.network is not None:
            raise KeyedValueError("network", "kind frenet runs on the standard three-lane highway (its planner needs the road's "
                                  "geometry); remove `network` and choose the slope with `slope` (a profile name or CSV)")
        if self.frenet is not None and self.traffic is not None:
            lanes = {lane.lane for lane in self.traffic.lanes} | {self.frenet.start_lane}
            if max(lanes) > 2:
                raise KeyedValueError("traffic.lanes", "lanes of the three-lane highway are 0, 1 and 2")
        return self

    @property
    def horizon_steps(self) -> int:
        """Number of planning samples ``N = horizon_s / dt_s``."""
        return int(round(self.horizon_s / self.dt_s))

    @property
    def cycle_names(self) -> tuple[str, ...]:
        """The drive cycles (names or paths) as a tuple; empty for kinds other than acc."""
        if self.cycle is None:
            return ()
        return (self.cycle,) if isinstance(self.cycle, str) else self.cycle

    def resolved(self) -> dict[str, Any]:
        """Every value of the scenario, defaults included, as plain YAML-able data.

        Sections that do not apply to the scenario's kind (all ``None``) are left out.
        """
        data = self.model_dump(mode="json")
        return {key: value for key, value in data.items() if value is not None or key not in _KIND_SPECIFIC}


_KIND_SPECIFIC = ("cycle", "window", "acc", "png", "frenet", "traffic")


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


def _id_part(value: Any) -> str:
    if isinstance(value, (dict, list, tuple)):
        text = yaml.safe_dump(value, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:8]
    text = Path(str(value)).stem if isinstance(value, str) and ("/" in value or "\\" in value) else str(value)
    return "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in text)


def run_id(sweep_values: dict[str, Any]) -> str:
    """Deterministic run id from the sweep values (``"single"`` without a sweep)."""
    if not sweep_values:
        return "single"
    return "__".join(f"{key.split('.')[-1]}-{_id_part(value)}" for key, value in sweep_values.items())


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


def _validate(data: dict[str, Any], source: Path, context: str = "") -> Scenario:
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        error = validation_error(exc, source)
        if context:
            raise InputError(f"{error.reason} (in sweep run {context})", source=error.source, key=error.key) from None
        raise error from None
    _check_references(scenario, source)
    return scenario


def expand(data: dict[str, Any], source: Path) -> tuple[Scenario, tuple[Run, ...]]:
    """Validate ``data`` (a scenario mapping) and expand its sweep into runs."""
    base = _validate(data, source)
    keys = list(base.sweep)
    for key in keys:
        if key.split(".")[0] not in Scenario.model_fields or key.split(".")[0] in ("sweep", "name"):
            allowed = ", ".join(f for f in Scenario.model_fields if f not in ("sweep", "name"))
            raise InputError(f"unknown scenario key to sweep over; allowed keys start with one of {allowed}", source=source, key=f"sweep.{key}")
        if not base.sweep[key]:
            raise InputError("needs at least one value", source=source, key=f"sweep.{key}")
    runs = []
    for combination in itertools.product(*(base.sweep[key] for key in keys)):
        values = dict(zip(keys, combination))
        run_data = {k: v for k, v in data.items() if k != "sweep"}
        for key, value in values.items():
            run_data = set_path(run_data, key, value, source=str(source))
        context = ", ".join(f"{k}={v}" for k, v in values.items())
        runs.append(Run(run_id(values), values, _validate(run_data, source, context)))
    return base, tuple(runs)


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> ScenarioFile:
    """Read, override (``key.path=value`` strings), validate and expand a scenario file."""
    path = Path(path)
    data = read_yaml(path)
    data.setdefault("name", path.stem)
    for text in overrides:
        key, value = parse_override(text)
        data = set_path(data, key, value, source="--set")
    data = _resolve_relative(data, path.resolve().parent)
    base, runs = expand(data, path)
    return ScenarioFile(path=path, base=base, runs=runs)


def dump_resolved(scenario_file: ScenarioFile) -> str:
    """YAML text of the fully resolved base scenario, followed by the list of its runs."""
    text = yaml.safe_dump(scenario_file.base.resolved(), sort_keys=False, default_flow_style=None)
    lines = [text.rstrip(), f"# {len(scenario_file.runs)} run(s):"]
    lines += [f"#   {run.run_id}" for run in scenario_file.runs]
    return "\n".join(lines) + "\n"

