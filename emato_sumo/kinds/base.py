"""What every scenario kind is made of: its registry entry, its algorithms, its road.

A :class:`Kind` names what a scenario of that kind adds to the schema (its settings block
and top-level keys, with their defaults), which algorithms it offers (:class:`Algorithm`:
name -> planner factory), what it inserts into SUMO and how its run goes
(``simulate``), and the checks that need no simulation (``check``, run by ``validate`` and
``run`` alike). Adding an algorithm is one entry in its kind's table plus its planner;
adding a kind is one module and one entry in :data:`emato_sumo.kinds.KINDS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from emato_sumo.core.callbacks import Progress
from emato_sumo.cosim.loop import Simulation, SimulationResult
from emato_sumo.cosim.session import VehicleType
from emato_sumo.errors import InputError
from emato_sumo.kinds.drivers import SumoDriver, driver_type
from emato_sumo.planning.types import Horizon, SlopeLookup
from emato_sumo.world import network, road
from emato_sumo.world.geometry import RoadGeometry
from emato_sumo.world.vehicles import MAX_SPEED_MPS, VehicleModel

if TYPE_CHECKING:
    import pandas as pd

    from emato_sumo.study.scenario import Scenario

DEFAULT_SEED = 42  # SUMO's random seed where the scenario sets none (no random draws without SUMO's drivers)


@dataclass(frozen=True)
class RoadContext:
    """The network of a run, its edges along the reference lane (the vehicles' route), the
    slope read back from it (by position along them) and, on the multi-lane highway, the road
    geometry the planner works in."""

    network: Path
    edges: network.EdgeChain
    slope: SlopeLookup
    geometry: RoadGeometry | None = None


@dataclass(frozen=True)
class RunSetup:
    """What a kind's planners and simulation are built from: the scenario, its vehicle and
    road, whether SUMO shows its GUI and the run's folder (for SUMO's own output files)."""

    scenario: Scenario
    vehicle: VehicleModel
    road: RoadContext
    gui: bool = False
    run_dir: Path | None = None

    def sumo_outputs(self, part: str = "") -> dict[str, Path]:
        """SUMO's output files the scenario asks for (``output.sumo``) of the simulation ``part``
        of the run (a cycle's name; "" when the run is one simulation): name -> ``<run
        folder>/<name>.xml`` or ``<name>_<part>.xml``. Empty without a run folder."""
        if self.run_dir is None:
            return {}
        suffix = f"_{part}" if part else ""
        return {name: self.run_dir / f"{name}{suffix}.xml" for name in self.scenario.output.sumo}

    @property
    def horizon(self) -> Horizon:
        """The planning horizon of the scenario."""
        return self.scenario.horizon

    @property
    def seed(self) -> int:
        """SUMO's random seed: the traffic's on the highway, else the scenario's ``seed`` or
        :data:`DEFAULT_SEED`."""
        if self.scenario.traffic is not None:
            return self.scenario.traffic.seed
        return DEFAULT_SEED if self.scenario.seed is None else self.scenario.seed


def seed_key(kind: Kind) -> str:
    """The dotted scenario key of SUMO's random seed in scenarios of ``kind``: ``traffic.seed``
    for a kind with a traffic block (the highway), else ``seed`` (:attr:`RunSetup.seed`)."""
    return "traffic.seed" if "traffic" in kind.extra_sections else "seed"


@dataclass(frozen=True)
class KindResult:
    """A kind's simulation output: the timeseries rows, the collisions SUMO reported per
    vehicle (steps) and SUMO's version."""

    timeseries: pd.DataFrame
    collisions: dict[str, int]
    sumo_version: str
    sumo_only_collisions: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, setup: RunSetup, simulation: Simulation, result: SimulationResult, cycle: str = "none") -> KindResult:
        """The rows (labelled ``cycle``) and collisions of one co-simulation of the run."""
        from emato_sumo.metrics.records import timeseries_frame  # pandas, only where a run needs it

        frame = timeseries_frame(result.observations, result.controllers or simulation.controllers, setup.vehicle, setup.road.slope, cycle)
        return cls(frame, result.collisions, result.sumo_version, result.sumo_only_collisions)

    @classmethod
    def combined(cls, parts: Sequence[KindResult]) -> KindResult:
        """The rows of all ``parts`` (one co-simulation each) in order, their collisions summed per vehicle."""
        import pandas as pd

        collisions: dict[str, int] = {}
        sumo_only: dict[str, int] = {}
        for part in parts:
            for counts, found in ((collisions, part.collisions), (sumo_only, part.sumo_only_collisions)):
                for vid, count in found.items():
                    counts[vid] = counts.get(vid, 0) + count
        return cls(pd.concat([part.timeseries for part in parts], ignore_index=True), collisions, parts[-1].sumo_version, sumo_only)


@dataclass(frozen=True)
class Algorithm:
    """An algorithm a user names in a scenario: a one-line summary and how its ego is driven:
    ``planner(setup)`` builds the planner, or, when ``planner`` is ``None``, SUMO drives the
    ego with the models of ``driver(scenario)``."""

    summary: str
    planner: Callable[[RunSetup], Any] | None = None
    driver: Callable[[Scenario], SumoDriver] | None = None

    def ego_type(self, setup: RunSetup, max_speed_mps: float) -> VehicleType:
        """The vType of the egos: externally driven (:func:`vehicle_type`), or SUMO's driver
        at most at ``max_speed_mps`` [m/s]."""
        if self.planner is not None:
            return vehicle_type(setup.vehicle, "ego")
        return driver_type(setup.vehicle, self.driver(setup.scenario), "ego", max_speed_mps)


SUMO = Algorithm("SUMO's own driver: the car-following and lane-change models of the sumo_driver block (scored the same way)",
                 driver=lambda scenario: scenario.sumo_driver)
"""Algorithm :data:`~emato_sumo.kinds.drivers.SUMO_ALGORITHM` of every kind."""


@dataclass(frozen=True)
class Kind:
    """One scenario kind (see the module doc).

    ``section`` is the dataclass of the scenario block named like the kind (``acc:``...);
    ``extra_sections`` the other blocks only this kind has (``traffic:``); ``top_level`` the
    top-level keys only this kind has, with their defaults (``cycle``, ``window``);
    ``defaults`` the kind's defaults of shared keys (algorithm, weights, slope, stop, horizon);
    ``derived_horizon_s(section, dt_s)``, when given, is the only horizon the kind plans with
    (PnG plans whole segments), computed from the block's ``derived_horizon_keys``;
    ``adapt_defaults(data)``, when given, returns the scenario mapping with the defaults that
    depend on other keys filled in (``acc``: the window and start gap of a user's cycle).
    ``road`` names the road it runs on (:data:`~emato_sumo.world.network.ROAD_NAMES`), or
    ``road_of(scenario)``, when given, that of a scenario (the highway's stream: the longer road);
    ``needs_geometry``: its planners work in that road's geometry (the highway's Frenet
    frame), which the run then builds; ``gap_opening_m(scenario)``, when given, is the gap [m]
    the egos open a shorter start gap to (the summary's ``gap_open_s`` and the jerk after it).
    ``adapt_sweep(base, sweep)``, when given, returns the sweep (dotted key -> values) with the
    values the kind adds (``acc``: the baseline share 0 of a penetration sweep).
    ``simulate(setup, progress)`` runs it; ``expected_steps(scenario)`` is the number of steps
    when known in advance (progress bars); ``check(scenario)`` raises
    :class:`~emato_sumo.errors.InputError` on what cannot run. ``refused_keys``: shared keys
    (dotted) that a scenario of this kind may not set, each with the reason (a study-wide
    ``--set`` of one skips the kind's files).
    """

    name: str
    summary: str
    road: str
    section: type
    algorithms: Mapping[str, Algorithm]
    defaults: Mapping[str, Any]
    simulate: Callable[[RunSetup, Progress | None], KindResult]
    expected_steps: Callable[[Scenario], int | None]
    check: Callable[[Scenario], None]
    extra_sections: Mapping[str, type] = field(default_factory=dict)
    top_level: Mapping[str, Any] = field(default_factory=dict)
    custom_network: bool = True  # whether `network:` may name another SUMO network
    derived_horizon_s: Callable[[Any, float], float] | None = None
    derived_horizon_keys: tuple[str, ...] = ()  # the keys of the kind's block the derived horizon follows from
    adapt_defaults: Callable[[dict[str, Any]], dict[str, Any]] | None = None
    needs_geometry: bool = False
    gap_opening_m: Callable[[Scenario], float] | None = None
    refused_keys: Mapping[str, str] = field(default_factory=dict)
    adapt_sweep: Callable[[Scenario, dict[str, tuple]], dict[str, tuple]] | None = None
    road_of: Callable[[Scenario], str] | None = None


def road_context(scenario: Scenario, kind: Kind) -> RoadContext:
    """The network of a run of ``kind`` (standard, custom, or built for a CSV profile), its
    slope look-up and, when the kind needs it, the road's geometry."""
    road_name = kind.road if kind.road_of is None else kind.road_of(scenario)
    if scenario.network is not None:
        net = Path(scenario.network)
    elif scenario.slope in road.PROFILE_NAMES:
        net = network.network_path(road_name, scenario.slope)
        if not net.is_file():
            net = network.build_network(network.road_geometry(road_name, road.named(scenario.slope)), net)
    else:
        net = network.cached_network(road_name, road.load(scenario.slope))
    lane_id = network.reference_lane_id(road_name)
    geometry = network.road_geometry(road_name, road.load(scenario.slope)) if kind.needs_geometry else None
    return RoadContext(net, network.road_edges(net, lane_id), network.lane_slope_profile(net, lane_id).slope_rad_held, geometry)


def road_length_m(scenario: Scenario, road_name: str) -> float:
    """Length [m] of the run's road, without building a network: a custom network's
    reference lane, else the standard road of ``road_name`` for the scenario's slope."""
    if scenario.network is not None:
        return network.lane_slope_profile(scenario.network, network.reference_lane_id(road_name)).length_m
    return network.road_length_m(road_name, road.load(scenario.slope))


def check_desired_speed(scenario: Scenario, section: str) -> None:
    """Raise :class:`InputError` unless the ``v_desired_mps`` of block ``section`` lies within
    the speed bounds of the scenario's vehicle (``limits.v_mps``)."""
    v_desired = getattr(scenario, section).v_desired_mps
    low, high = scenario.vehicle_model.limits.v_mps
    if not low <= v_desired <= high:
        raise InputError(f"{v_desired:g} m/s is outside the speed bounds of vehicle {scenario.vehicle_model.name}, "
                         f"[{low:g}, {high:g}] m/s (its limits.v_mps): choose a speed within them", key=f"{section}.v_desired_mps")


def vehicle_type(model: VehicleModel, type_id: str) -> VehicleType:
    """The SUMO vType of an externally driven vehicle of ``model`` (speed mode 0: SUMO's
    limits do not apply; its maximum speed is the highest any vehicle file allows)."""
    return VehicleType(type_id, model.sumo.length_m, model.sumo.width_m, model.sumo.emission_class, MAX_SPEED_MPS)
