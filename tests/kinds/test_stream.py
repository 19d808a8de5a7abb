"""The highway stream's departures, its insertion bound and its validation (no SUMO)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from emato_sumo.cli.main import EXIT_INPUT, main
from emato_sumo.errors import InputError
from emato_sumo.kinds.frenet import stream_automated, stream_section
from emato_sumo.kinds.penetration import automated_count
from emato_sumo.kinds.stream import Inflow, departures, insertion_capacity_vph
from emato_sumo.study import scenario

STREAM = {"kind": "frenet", "vehicle": "truck", "slope": "flat", "stop": {"time_s": 60},
          "traffic": {"inflow": {"vehicles_per_hour_per_lane": 1200, "duration_s": 60, "leave_at_m": 800}},
          "frenet": {"penetration": {"share": 0.25}}}


def load(**changes) -> scenario.Scenario:
    data = {**STREAM, **changes}
    return scenario.load_mapping(data).runs[0].scenario


def test_even_headways_give_each_lane_its_rate_staggered() -> None:
    inflow = Inflow(vehicles_per_hour_per_lane=1200, duration_s=60)
    entering = departures(inflow, 3, "human", seed=1)
    assert len(entering) == 3 * 20  # 3 s headway on each lane, 60 s
    assert [v.vehicle_id for v in entering] == [f"veh{i}" for i in range(60)]
    times = np.array([v.depart_s for v in entering])
    np.testing.assert_allclose(times, np.arange(60) * 1.0, atol=1e-12)  # lanes staggered by a third of the headway
    assert [v.depart_lane for v in entering[:6]] == ["0", "1", "2", "0", "1", "2"]
    assert {v.depart_speed for v in entering} == {"max"} and {v.type_id for v in entering} == {"human"}


def test_a_lane_rule_is_one_stream_of_all_lanes() -> None:
    inflow = Inflow(vehicles_per_hour_per_lane=600, duration_s=30, depart_lane="free", depart_speed=15.0)
    entering = departures(inflow, 3, "human", seed=1)
    assert len(entering) == 15 and {v.depart_lane for v in entering} == {"free"}
    np.testing.assert_allclose([v.depart_s for v in entering], np.arange(15) * 2.0)
    assert entering[0].depart_speed == "15.000000"


def test_random_headways_are_poisson_by_the_seed() -> None:
    inflow = Inflow(vehicles_per_hour_per_lane=1200, duration_s=3600, headways="random")
    first, again, other = (departures(inflow, 3, "human", seed=s) for s in (42, 42, 43))
    assert first == again and first != other
    times = np.array([v.depart_s for v in first])
    assert np.all(np.diff(times) >= 0) and times.max() < 3600
    assert len(first) == pytest.approx(3600, rel=0.05)  # 3 x 1200 per hour
    for lane in "012":
        gaps = np.diff([v.depart_s for v in first if v.depart_lane == lane])
        assert gaps.mean() == pytest.approx(3.0, rel=0.06) and gaps.std() == pytest.approx(3.0, rel=0.1)  # exponential: std = mean


def test_the_insertion_bound_is_one_vehicle_per_length_gap_and_safe_distance() -> None:
    assert insertion_capacity_vph(20.0, 7.5, 2.5, 1.0) == pytest.approx(3600 * 20 / 30)
    assert insertion_capacity_vph(0.0, 7.5, 2.5, 1.0) == 0.0


def test_order_of_entry_follows_the_placement_rule() -> None:
    run = load()
    flags = stream_automated(run, 60)
    assert sum(flags) == automated_count(0.25, 60) == 15
    assert flags[:8] == (False, True, False, False, False, True, False, False)  # every fourth, from vehicle 1
    assert stream_automated(load(frenet={}), 7) == (True,) * 7  # no block: every vehicle the algorithm's
    section = stream_section(run)
    assert (section.upstream_m, section.downstream_m, section.free_speed_mps, section.inflow_s) == (500.0, 750.0, run.frenet.v_desired_mps, 60)
    assert run.resolved()["sumo_driver"]["car_follow_model"] == "Krauss"  # the stream's drivers are written out


def test_a_share_sweep_on_the_highway_includes_the_baseline() -> None:
    runs = scenario.load_mapping({**STREAM, "sweep": {"frenet.penetration.share": [0.25, 0.5]}}).runs
    assert [r.scenario.frenet.penetration.share for r in runs] == [0.0, 0.25, 0.5]


@pytest.mark.parametrize(("changes", "key", "words"), [
    ({"frenet": {"penetration": {"share": 1.5}}}, "frenet.penetration.share", "in [0, 1] (got 1.5)"),
    ({"frenet": {"penetration": {"share": -0.1}}}, "frenet.penetration.share", "in [0, 1] (got -0.1)"),
    ({"traffic": {"inflow": {"vehicles_per_hour_per_lane": 2500, "duration_s": 60}}}, "traffic.inflow.vehicles_per_hour_per_lane",
     "3600 v / (length + min_gap + v tau) = 3600 x 19.4444 / (7.5 + 2.5 + 19.4444 x 1) = 2377 veh/h per lane"),
    ({"traffic": {"inflow": {"vehicles_per_hour_per_lane": 600, "duration_s": 60, "depart_speed": 25.0}}}, "traffic.inflow.depart_speed",
     "above the drivers' desired speed"),
    ({"traffic": {"inflow": {"vehicles_per_hour_per_lane": 600, "duration_s": 60, "leave_at_m": 9000}}}, "traffic.inflow.leave_at_m",
     "beyond"),
    ({"traffic": {"inflow": {"vehicles_per_hour_per_lane": 600, "duration_s": 60, "upstream_m": 900, "leave_at_m": 800}}},
     "traffic.inflow.upstream_m", "in order"),
    ({"traffic": {"inflow": {"vehicles_per_hour_per_lane": 600, "duration_s": 60}, "model": "sumo"}}, "traffic.model", "leave traffic.model out"),
    ({"stop": {"distance_m": 500}}, "stop.distance_m", "runs for a time"),
    ({"algorithm": "SUMO"}, "algorithm", "SUMO already"),
    ({"traffic": {}}, "frenet.penetration", "set traffic.inflow"),
])
def test_bad_stream_input_is_an_error_naming_the_key(changes: dict, key: str, words: str) -> None:
    with pytest.raises(InputError) as raised:
        load(**changes)
    assert raised.value.key == key and words in str(raised.value)


def test_bad_stream_input_exits_2_before_anything_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "stream.yaml"
    bad.write_text("kind: frenet\nvehicle: truck\nstop: {time_s: 60}\nfrenet: {penetration: {share: 0.5}}\n"
                   "traffic: {inflow: {vehicles_per_hour_per_lane: 5000, duration_s: 60}}\n")
    assert main([str(bad), "--out", str(tmp_path / "results")]) == EXIT_INPUT
    assert "traffic.inflow.vehicles_per_hour_per_lane" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()
