"""The highway's traffic stream: the ``traffic.inflow`` block and the vehicles it inserts.

With ``traffic.inflow`` the highway (kind ``frenet``) runs on the longer ``three_lane_long``
road without the fixed traffic of ``traffic.lanes``: vehicles enter at the road's start for
``duration_s`` seconds, ``vehicles_per_hour_per_lane`` on each of the three lanes, with SUMO's
``departLane`` and ``departSpeed`` rules, and leave the run once they pass ``leave_at_m``. A
share ``frenet.penetration.share`` of them (by order of entry, :mod:`emato_sumo.kinds.penetration`)
are egos of the scenario's algorithm, the rest SUMO's driver of the ``sumo_driver`` block.

Departure times (docs/method.md section 6.8): ``even`` headways give lane ``l`` of ``L`` its
``j``-th vehicle at ``(j + l / L) h``, ``h = 3600 / q`` s for ``q`` vehicles per hour and lane
(the lanes staggered by ``h / L``); ``random`` headways are exponential of mean ``h``, drawn per
lane with ``traffic.seed`` (a Poisson stream), each lane's first vehicle at its staggered start
``l h / L`` (so that a vehicle enters at 0 s, however short the run). With a lane rule (``free``, ``best``, ``random``)
instead of ``each`` the three lanes' vehicles form one stream of ``L q`` per hour that SUMO
spreads over the lanes. Vehicle ``veh<i>`` is the ``i``-th by depart time (ties: lane order), the
index the placement rule counts; SUMO inserts it then, or later while the start is too crowded.

What the road can insert (:func:`insertion_capacity_vph`): a lane's start takes a vehicle at
speed ``v`` once the one before is a vehicle length, the driver's ``minGap`` and its safe
distance ``v tau`` ahead, at most ``3600 v / (length + min_gap + v tau)`` vehicles per hour
(SUMO's Krauss inserts at its safe gap ``v tau`` behind a leader of the same speed).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from emato_sumo.core.config import StrictModel
from emato_sumo.cosim.session import Departure

LANE_RULES = ("each", "free", "best", "random")  # "each": every lane its own stream (departLane = its index); the others SUMO's
SPEED_RULES = ("max", "desired", "avg", "last", "random")  # SUMO's departSpeed rules offered
SECONDS_PER_HOUR = 3600.0


class Inflow(StrictModel):
    """The ``traffic.inflow`` block: a stream of vehicles entering at the road's start."""

    vehicles_per_hour_per_lane: float = Field(gt=0, le=10_000, description="the inflow on each lane [veh/h], at most what the road "
                                              "can insert (3600 v / (length + min_gap + v tau), see docs/method.md section 6.8)")
    duration_s: float = Field(gt=0, le=86_400, description="vehicles enter from 0 to this time [s]; the run lasts stop.time_s")
    depart_lane: Literal[LANE_RULES] = Field(  # type: ignore[valid-type]
        default="each", description="each: every lane its own stream (SUMO's departLane = the lane) | free | best | random: one "
        "stream of three lanes' vehicles, SUMO's departLane rule choosing the lane")
    depart_speed: Literal[SPEED_RULES] | Annotated[float, Field(ge=0, le=40)] = Field(  # type: ignore[valid-type]
        default="max", description="SUMO's departSpeed: a speed [m/s], at most frenet.v_desired_mps | max (the fastest safe "
        "behind the vehicle ahead, at most v_desired) | desired | avg | last | random")
    headways: Literal["even", "random"] = Field(default="even", description="even: a vehicle every 3600 / q s on each lane "
                                                "(lanes staggered) | random: exponential headways of that mean, drawn with traffic.seed")
    leave_at_m: float | None = Field(default=None, gt=0, le=100_000, description="vehicles leave the run when their front "
                                        "bumper passes this point along the road [m] (default: the road's end less the planner's "
                                        "150 m look-ahead margin)")
    upstream_m: float = Field(default=500.0, gt=0, le=100_000, description="the upstream measuring point along the road [m] "
                              "(speed spread)")
    downstream_m: float | None = Field(default=None, gt=0, le=100_000, description="the downstream measuring point [m]: "
                                          "throughput, travel time, speed spread (default: 50 m before leave_at_m)")

    def lanes_per_stream(self, lanes: int) -> int:
        """How many lanes each of the departure streams feeds (1 with ``each``, else all)."""
        return 1 if self.depart_lane == "each" else lanes


def insertion_capacity_vph(speed_mps: float, length_m: float, min_gap_m: float, tau_s: float) -> float:
    """The most vehicles per hour a lane's start can insert at ``speed_mps`` [m/s]: one every
    ``length_m + min_gap_m + speed tau_s`` [m] (see the module doc)."""
    return SECONDS_PER_HOUR * speed_mps / (length_m + min_gap_m + speed_mps * tau_s)


def _lane_times(inflow: Inflow, rate_vph: float, stagger: float, rng: np.random.Generator) -> np.ndarray:
    """Depart times [s] within ``[0, duration_s)`` of one stream of ``rate_vph`` vehicles per hour,
    the first at ``stagger`` headways, then one every headway (even) or exponential headways (random)."""
    headway = SECONDS_PER_HOUR / rate_vph
    if inflow.headways == "even":
        times = (np.arange(int(np.ceil(inflow.duration_s / headway)) + 1) + stagger) * headway
    else:
        draws = rng.exponential(headway, size=int(np.ceil(2 * inflow.duration_s / headway)) + 20)
        times = stagger * headway + np.concatenate(([0.0], np.cumsum(draws)))
        while times[-1] < inflow.duration_s:  # unlikely: more draws
            times = np.concatenate((times, times[-1] + np.cumsum(rng.exponential(headway, size=len(draws)))))
    return times[times < inflow.duration_s]


def departures(inflow: Inflow, lanes: int, type_id: str, seed: int) -> tuple[Departure, ...]:
    """The stream's vehicles ``veh0``, ``veh1``... in order of depart time (see the module doc),
    all of vType ``type_id``; ``seed`` draws random headways."""
    rng = np.random.default_rng(seed)
    speed = inflow.depart_speed if isinstance(inflow.depart_speed, str) else f"{inflow.depart_speed:.6f}"
    streams = lanes // inflow.lanes_per_stream(lanes)
    entries = []
    for stream in range(streams):
        times = _lane_times(inflow, inflow.vehicles_per_hour_per_lane * inflow.lanes_per_stream(lanes), stream / streams, rng)
        lane = str(stream) if inflow.depart_lane == "each" else inflow.depart_lane
        entries += [(float(t), stream, lane) for t in times]
    entries.sort()
    return tuple(Departure(f"veh{i}", type_id, t, lane, speed) for i, (t, _, lane) in enumerate(entries))
