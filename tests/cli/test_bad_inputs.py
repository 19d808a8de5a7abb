"""Every bad input is one clear error before anything runs (issue 13).

One table of bad inputs of every kind (scenario keys at every level, vehicle, cycle and slope
files, ``--set``, command-line options, the environment). Each runs through the command line
in this process: it must exit 2 with one ``error:`` line on stderr naming where the input
came from, the key and what is allowed, no traceback, and nothing written under ``--out``;
a scenario case must also be refused by ``validate`` with the same message (one code path).
No case starts a simulation.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from emato_sumo.cli.main import EXIT_INPUT, main

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
WAVE = "time_s,speed_mps\n0,12\n40,16\n80,9\n120,14\n"  # a short synthetic drive cycle (no paper cycles needed)
SEDAN = yaml.safe_load((ROOT / "emato_sumo" / "world" / "data" / "vehicles" / "sedan.yaml").read_text())
FIT = ["fit", "--mass-kg", "1500", "--frontal-area-m2", "2.2", "--cd", "0.3", "--rolling-coeff", "0.01", "-o", "{tmp}/car.yaml"]
LANE = "{{lane: {lane}, speed_kmh: 50, first_s_m: {first}, spacing_m: {spacing}, count: {count}}}"


def vehicle(**changes: object) -> str:
    """The sedan's vehicle file with ``section.key`` values changed (``None`` removes one)."""
    data = yaml.safe_load(yaml.safe_dump(SEDAN))
    for dotted, value in changes.items():
        section, key = dotted.split("__") if "__" in dotted else (None, dotted)
        target = data[section] if section else data
        target.pop(key) if value is None else target.__setitem__(key, value)
    return yaml.safe_dump(data)


def lanes(*entries: tuple[int, float, float, int]) -> str:
    return "[" + ", ".join(LANE.format(lane=a, first=b, spacing=c, count=d) for a, b, c, d in entries) + "]"


@dataclass(frozen=True)
class Case:
    """A bad input: the files to write (``{tmp}`` is the case's folder), the command line (a
    scenario case runs as ``SCENARIO --out`` and as ``validate``), the environment, and what
    the message must contain: the key and the allowed values (or the problem)."""

    key: str
    says: str
    scenario: str | bytes | None = None  # text of case.yaml
    files: dict[str, str | bytes] = field(default_factory=dict)
    argv: tuple[str, ...] = ()  # another command line, or the options after a scenario
    env: dict[str, str | None] = field(default_factory=dict)
    validate: bool = True  # whether `validate` takes the same input (argv has no run-only option)
    out: bool = True  # whether a scenario case runs with --out (else into its output.dir)

    def command(self, tmp: Path) -> list[str]:
        args = [here(a, tmp) for a in self.argv]
        if self.scenario is None:
            return args
        return [str(tmp / "case.yaml"), *args] + (["--out", str(tmp / "out")] if self.out and "--out" not in args else [])


def here(text: str, tmp: Path) -> str:
    """``text`` with ``{tmp}`` replaced by the case's folder."""
    return text.replace("{tmp}", str(tmp))


ACC = "kind: acc\ncycle: wave.csv\n"
PNG = "kind: png\n"
FRENET = "kind: frenet\n"
VEHICLE_SCENARIO = "kind: png\nvehicle: car.yaml\n"

CASES: dict[str, Case] = {
    # -- infinite and out-of-range values, at every level of a scenario -------------------------------------------------
    "horizon inf": Case("horizon_s", "must be a finite number in (0, 60] (got .inf)", ACC + "horizon_s: .inf\n"),
    "horizon 1e500": Case("horizon_s", "in (0, 60]", ACC + "horizon_s: 1e500\n"),
    "horizon too many steps": Case("horizon_s", "at most 600 steps", ACC + "horizon_s: 10\ndt_s: 0.01\n"),
    "dt below SUMO's": Case("dt_s", "[0.001, 1] (got 0.0005)", ACC + "dt_s: 0.0005\nhorizon_s: 0.01\n"),
    "dt not whole ms": Case("dt_s", "whole milliseconds", ACC + "dt_s: 0.0015\nhorizon_s: 0.03\n"),
    "dt nan": Case("dt_s", "finite number in [0.001, 1] (got .nan)", ACC + "dt_s: .nan\n"),
    "stop time inf": Case("stop.time_s", "(0, 1000000] or null (got .inf)", ACC + "stop: {time_s: .inf}\n"),
    "stop time below two steps": Case("stop.time_s", "shorter than two steps", ACC + "stop: {time_s: 0.05}\n"),
    "acc d_min inf": Case("acc.d_min_m", "(0, 1000] (got .inf)", ACC + "acc: {d_min_m: .inf}\n"),
    "acc headway 1e500": Case("acc.time_headway_s", "[0, 10]", ACC + "acc: {time_headway_s: 1e500}\n"),
    "acc gap inf": Case("acc.initial_gap_m", "a finite number in (0, 1000] or 'paper' or 'target' (got .inf)", ACC + "acc: {initial_gap_m: .inf}\n"),
    "acc platoon 0": Case("acc.platoon_size", "whole number in [1, 50]", ACC + "acc: {platoon_size: 0}\n"),
    "weights inf": Case("weights.w_f", "finite number >= 0 (got .inf)", ACC + "weights: {w_f: .inf}\n"),
    "solver penalty inf": Case("solver.gap_penalty", "finite number > 0", ACC + "solver: {gap_penalty: .inf}\n"),
    "window inf": Case("window", "a list of 2 values (each a finite number)", ACC + "window: [0, .inf]\n"),
    "png segment inf": Case("png.segment_m", "(0, 10000] (got .inf)", PNG + "png: {segment_m: .inf}\n"),
    "png factors inf": Case("png.duration_factors[1]", "finite number", PNG + "png: {duration_factors: [0.9, .inf]}\n"),
    "png horizon derived too long": Case("png.segment_m", "at most 60 s", PNG + "png: {segment_m: 2000}\nstop: {distance_m: 5000}\n"),
    "png end times too many": Case("png.duration_step_s", "end times per segment", PNG + "png: {duration_step_s: 0.0001}\n"),
    "frenet speed inf": Case("frenet.v_desired_mps", "(0, 40] (got .inf)", FRENET + "frenet: {v_desired_mps: .inf}\n"),
    "frenet start inf": Case("frenet.start_s_m", "[0, 10000] (got .inf)", FRENET + "frenet: {start_s_m: .inf}\n"),
    "frenet start lane 5": Case("frenet.start_lane", "whole number in [0, 2] (got 5)", FRENET + "frenet: {start_lane: 5}\n"),
    "frenet offset nan": Case("frenet.lateral_offsets_m[0]", "[-6, 6] (got .nan)", FRENET + "frenet: {lateral_offsets_m: [.nan]}\n"),
    "traffic speed above the road's": Case("traffic.lanes[0].speed_kmh", "(0, 144]", FRENET + "traffic: {lanes: [{lane: 0, speed_kmh: 149, first_s_m: 10, spacing_m: 70, count: 2}]}\n"),
    "traffic count 1e6": Case("traffic.lanes[0].count", "[0, 1000] (got 1000000)", FRENET + f"traffic: {{lanes: {lanes((0, 10, 10, 1000000))}}}\n"),
    "traffic seed": Case("traffic.seed", "[0, 2147483647]", FRENET + "traffic: {seed: -1}\n"),
    "seed negative": Case("seed", "[0, 2147483647]", ACC + "seed: -1\n"),
    "seed on the highway": Case("seed", "on the highway SUMO's random seed is traffic.seed: set traffic: {seed: 3} instead", FRENET + "seed: 3\n"),
    "replications 0": Case("replications", "must be a whole number in [1, 1000] (got 0)", ACC + "replications: 0\n"),
    "replications fractional": Case("replications", "must be a whole number in [1, 1000] (got 2.5)", ACC + "replications: 2.5\n"),
    "replications text": Case("replications", "must be a whole number in [1, 1000] (got 'three')", ACC + "replications: three\n"),
    "replications swept": Case("sweep.replications", "replications is not a key to sweep over", ACC + "sweep: {replications: [1, 2]}\n"),
    "replicated seeds overlap": Case("sweep.seed", "the swept seeds 5 and 6 would share a seed: space the swept seeds at least 3 apart",
                                     ACC + "replications: 3\nsweep: {seed: [5, 6]}\n"),
    "replicated seed beyond the range": Case("seed", "(got 2147483648) (in sweep run replication=1)", ACC + "seed: 2147483647\nreplications: 2\n"),
    # -- mixed platoons (acc.penetration) --------------------------------------------------------------------------------
    "penetration share above 1": Case("acc.penetration.share", "[0, 1] (got 1.5)", ACC + "acc: {platoon_size: 10, penetration: {share: 1.5}}\n"),
    "penetration share negative": Case("acc.penetration.share", "[0, 1] (got -0.1)", ACC + "acc: {penetration: {share: -0.1}}\n"),
    "penetration share swept above 1": Case("acc.penetration.share", "[0, 1] (got 2)",
                                            ACC + "acc: {platoon_size: 4, penetration: {}}\nsweep: {acc.penetration.share: [0.5, 2]}\n"),
    "penetration placement unknown": Case("acc.penetration.placement", "must be 'interleaved' or 'random' (got 'first')",
                                          ACC + "acc: {penetration: {share: 0.5, placement: first}}\n"),
    "penetration platoon 0": Case("acc.platoon_size", "whole number in [1, 50]", ACC + "acc: {platoon_size: 0, penetration: {share: 0.5}}\n"),
    "penetration algorithm unknown": Case("algorithm", "'EMATO-X' is not an algorithm of kind acc: allowed Quintic, EMATO-B",
                                          ACC + "algorithm: EMATO-X\nacc: {penetration: {share: 0.5}}\n"),
    "penetration algorithm SUMO": Case("algorithm", "a mixed platoon's SUMO-driven vehicles are algorithm SUMO already",
                                       ACC + "algorithm: SUMO\nacc: {penetration: {share: 0.5}}\n"),
    "penetration driver model unknown": Case("sumo_driver.car_follow_model", "must be 'Krauss' or 'IDM' or 'EIDM' or 'ACC' or 'CACC' (got 'W99')",
                                             ACC + "acc: {penetration: {share: 0.5}}\nsumo_driver: {car_follow_model: W99}\n"),
    # -- SUMO's driver (algorithm SUMO) ----------------------------------------------------------------------------------
    "driver model unknown": Case("sumo_driver.car_follow_model", "must be 'Krauss' or 'IDM' or 'EIDM' or 'ACC' or 'CACC' (got 'Human')",
                                 ACC + "algorithm: SUMO\nsumo_driver: {car_follow_model: Human}\n"),
    "driver lane change unknown": Case("sumo_driver.lane_change_model", "must be 'LC2013' or 'SL2015' (got 'LC2025')",
                                       FRENET + "algorithm: SUMO\nsumo_driver: {lane_change_model: LC2025}\n"),
    "driver key unknown": Case("sumo_driver.speed_factor", "unknown key; allowed here: car_follow_model, tau_s, accel_mps2",
                               PNG + "algorithm: SUMO\nsumo_driver: {speed_factor: 1.1}\n"),
    "driver accel above the vehicle's": Case("sumo_driver.accel_mps2", "above the 2 m/s^2 vehicle sedan can accelerate at (its limits.a_mps2)",
                                             PNG + "vehicle: sedan\nalgorithm: SUMO\nsumo_driver: {accel_mps2: 2.6}\n"),
    "driver decel beyond the vehicle's": Case("sumo_driver.decel_mps2", "beyond the 3 m/s^2 vehicle truck decelerates at",
                                              ACC + "algorithm: SUMO\nsumo_driver: {decel_mps2: 4.5}\n"),
    "driver decel zero": Case("sumo_driver.decel_mps2", "(0, 20]", ACC + "algorithm: SUMO\nsumo_driver: {decel_mps2: 0}\n"),
    "driver tau below a step": Case("sumo_driver.tau_s", "shorter than one step (dt_s = 0.1 s)", FRENET + "sumo_driver: {tau_s: 0.05}\n"),
    "driver sigma above 1": Case("sumo_driver.sigma", "[0, 1] or null (got 1.5)", ACC + "algorithm: SUMO\nsumo_driver: {sigma: 1.5}\n"),
    "driver sigma for IDM": Case("sumo_driver.sigma", "SUMO's IDM model has no driver imperfection (only Krauss has one)",
                                 ACC + "algorithm: SUMO\nsumo_driver: {car_follow_model: IDM, sigma: 0.3}\n"),
    "driver min gap negative": Case("sumo_driver.min_gap_m", "[0, 1000] (got -1)", PNG + "algorithm: SUMO\nsumo_driver: {min_gap_m: -1}\n"),
    "driver model by --set": Case("sumo_driver.car_follow_model", "(got 'W99')", ACC + "algorithm: SUMO\n",
                                  argv=("--set", "sumo_driver.car_follow_model=W99")),
    # -- accepted nonsense -----------------------------------------------------------------------------------------------
    "traffic stacked": Case("traffic.lanes[0].spacing_m", "at least 2.5 m apart", FRENET + f"traffic: {{lanes: {lanes((0, 10, 0.001, 26))}}}\n"),
    "traffic lanes overlap": Case("traffic.lanes[0]", "overlapping", FRENET + f"traffic: {{lanes: {lanes((0, 10, 70, 20), (0, 12, 70, 1))}}}\n"),
    "traffic on the ego": Case("traffic.lanes[0]", "ego (front at 100 m", FRENET + f"traffic: {{lanes: {lanes((1, 98, 70, 2))}}}\n"),
    "egos stacked": Case("frenet.ego_spacing_m", "at least 2.5 m apart", FRENET + "frenet: {egos: 3, ego_spacing_m: 5}\n"),
    "frenet time beyond the road": Case("stop.time_s", "beyond the", FRENET + "stop: {time_s: 400}\n"),
    "frenet distance beyond the road": Case("stop.distance_m", "beyond the", FRENET + "stop: {distance_m: 3600}\n"),
    "acc stop distance": Case("stop.distance_m", "no distance to drive", ACC + "stop: {distance_m: 500}\n"),
    "acc gap inside the leader": Case("acc.initial_gap_m", "the vehicle's length, 7.5 m", ACC + "acc: {initial_gap_m: 5}\n"),
    "cycle twice": Case("cycle", "listed twice", "kind: acc\ncycle: [wave.csv, wave.csv]\n"),
    "duplicate key": Case("kind", "appears twice in one mapping (lines 1 and 2)", "kind: png\nkind: acc\n"),
    "duplicate nested key": Case("distance_m", "appears twice", "kind: png\nstop:\n  distance_m: 900\n  distance_m: 800\n"),
    "name escapes the folder": Case("name", "matching", PNG + "name: ..\n"),
    "png without distance": Case("stop.distance_m", "set stop.distance_m", PNG + "stop: {distance_m: null}\n"),
    "frenet without an end": Case("stop", "stop.distance_m along the road or after stop.time_s: set one", FRENET + "stop: {distance_m: null}\n"),
    "png faster than the vehicle": Case("png.v_desired_mps", "35 m/s is outside the speed bounds of vehicle truck, [0, 27] m/s",
                                        PNG + "png: {v_desired_mps: 35}\n"),
    "frenet faster than the vehicle": Case("frenet.v_desired_mps", "30 m/s is outside the speed bounds of vehicle sedan, [0, 27] m/s",
                                           FRENET + "vehicle: sedan\nfrenet: {v_desired_mps: 30}\n"),
    # -- structure --------------------------------------------------------------------------------------------------------
    "binary scenario": Case("case.yaml", "not a text file", b"\x89PNG\r\n\x1a\n\xff\xfe\x00kind: acc"),
    "kind bogus": Case("kind", "'bogus' is not a kind; allowed acc, png, frenet", "kind: bogus\n"),
    "kind missing": Case("kind", "required key is missing: give one of acc, png, frenet", "vehicle: truck\n"),
    "cycle empty": Case("cycle", "a non-empty list", "kind: acc\ncycle: []\n"),
    "cycle 42": Case("cycle", "must be a text, a non-empty list (each a text) or null (got 42)", "kind: acc\ncycle: 42\n"),
    "top-level list": Case("case.yaml", "expected a mapping", "- kind: acc\n"),
    "empty file": Case("case.yaml", "found nothing (an empty file)", ""),
    "vehicle a list": Case("vehicle", "must be sedan or truck or the path", PNG + "vehicle: [truck]\n"),
    "block not a mapping": Case("png", "must be a mapping of v_desired_mps, segment_m", PNG + "png: 3\n"),
    "window word": Case("window", "'paper' or 'full'", ACC + "window: half\n"),
    "solver word": Case("solver.method", "'sqp' or 'ipopt' (got 'fast')", ACC + "solver: fast\n"),
    "boolean word": Case("output.timeseries", "true or false (got 'maybe')", PNG + "output: {timeseries: maybe}\n"),
    # -- unknown keys list the allowed keys of their level ------------------------------------------------------------
    "unknown top-level key": Case("horizon", "unknown key; allowed here: name, kind, vehicle", PNG + "horizon: 5\n"),
    "unknown acc key": Case("acc.gap_m", "allowed here: d_min_m, d_max_m", ACC + "acc: {gap_m: 3}\n"),
    "unknown traffic lane key": Case("traffic.lanes[0].speed", "allowed here: lane, speed_kmh",
                                     FRENET + "traffic: {lanes: [{lane: 0, speed: 50, speed_kmh: 50, first_s_m: 0, spacing_m: 70, count: 1}]}\n"),
    "unknown weights key": Case("weights.w_x", "allowed here: w_v, w_a", ACC + "weights: {w_x: 1}\n"),
    "unknown solver key": Case("solver.tol", "allowed here: method", ACC + "solver: {tol: 1}\n"),
    "unknown stop key": Case("stop.time", "allowed here: time_s, distance_m", PNG + "stop: {time: 3}\n"),
    "unknown sweep key": Case("sweep.png.segment", "allowed are the keys of png: v_desired_mps", PNG + "sweep: {png.segment: [100]}\n"),
    "sweep value not a list": Case("sweep.algorithm", "must be a list (got 'CC')", PNG + "sweep: {algorithm: CC}\n"),
    "other kind's block": Case("traffic", "applies to kind frenet only", PNG + "traffic: {}\n"),
    # -- vehicle files --------------------------------------------------------------------------------------------------
    "vehicle k1 inf": Case("resistance.k1_per_m", "[0, 0.01] (got .inf)", VEHICLE_SCENARIO, {"car.yaml": vehicle(resistance__k1_per_m=float("inf"))}),
    "vehicle polynomial nan": Case("fuel.o[0]", "finite number (got .nan)", VEHICLE_SCENARIO, {"car.yaml": vehicle(fuel__o=[float("nan"), 0, 0, 0, 0])}),
    "vehicle emission class": Case("sumo.emission_class", "not one of SUMO's", VEHICLE_SCENARIO,
                                   {"car.yaml": vehicle(sumo__emission_class="HBEFA4/PC_petrol_Euro4")}),
    "vehicle speed bound": Case("limits.v_mps[1]", "[0, 60] (got 500)", VEHICLE_SCENARIO, {"car.yaml": vehicle(limits__v_mps=[0, 500])}),
    "vehicle length": Case("sumo.length_m", "(0, 30]", VEHICLE_SCENARIO, {"car.yaml": vehicle(sumo__length_m=1e6)}),
    "vehicle mass inf": Case("physical.mass_kg", "(0, 100000] (got .inf)", VEHICLE_SCENARIO,
                             {"car.yaml": vehicle(resistance=None, physical={"mass_kg": float("inf"), "frontal_area_m2": 2, "drag_coefficient": 0.3,
                                                                              "rolling_coefficient": 0.01})}),
    "vehicle unknown key": Case("sumo.colour", "allowed here: emission_class, fuel", VEHICLE_SCENARIO, {"car.yaml": vehicle(sumo__colour="red")}),
    "vehicle missing key": Case("fuel", "required key is missing", VEHICLE_SCENARIO, {"car.yaml": vehicle(fuel=None)}),
    "vehicle binary": Case("car.yaml", "not a text file", VEHICLE_SCENARIO, {"car.yaml": b"\xff\xfe\x00\x01"}),
    "vehicle duplicate key": Case("name", "appears twice", VEHICLE_SCENARIO, {"car.yaml": "name: a\n" + vehicle()}),
    "vehicle missing": Case("vehicle", "vehicle file not found", PNG + "vehicle: nowhere.yaml\n"),
    "vehicle is a folder": Case("vehicle", "is a folder, not a vehicle file", PNG + "vehicle: folder.yaml\n", {"folder.yaml/x": "x"}),
    # -- drive cycle files ----------------------------------------------------------------------------------------------
    "cycle speed inf": Case("column speed_mps", "not a finite number", ACC, {"wave.csv": "time_s,speed_mps\n0,12\n30,inf\n"}),
    "cycle speed negative": Case("column speed_mps", "speed must be >= 0", ACC, {"wave.csv": "time_s,speed_mps\n0,12\n30,-1\n"}),
    "cycle faster than the road": Case("cycle", "the road allows at most 40 m/s", ACC, {"wave.csv": "time_s,speed_mps\n0,12\n30,100\n60,10\n"}),
    "cycle lasting 1e9 s": Case("column time_s", "at most 100000 s", ACC, {"wave.csv": "time_s,speed_mps\n0,12\n1e9,12\n"}),
    "cycle binary": Case("cycle", "cannot read as a CSV text file", ACC, {"wave.csv": b"\xff\xfe\x00\x01"}),
    "cycle unit unknown": Case("column speed", "cannot determine the speed unit", ACC, {"wave.csv": "time_s,speed\n0,1\n9,2\n"}),
    "cycle missing": Case("cycle", "nowhere.csv not found", "kind: acc\ncycle: nowhere.csv\n"),
    "custom cycle, paper window": Case("window", "set window: full", ACC + "window: paper\n"),
    "custom cycle, paper gap": Case("acc.initial_gap_m", "set a gap in metres or 'target'", ACC + "acc: {initial_gap_m: paper}\n"),
    "window beyond the cycle": Case("window", "lies outside the cycle", ACC + "window: [10, 500]\n"),
    "window beyond the road": Case("window", "beyond the 25000 m road", ACC,
                                   {"wave.csv": "time_s,speed_mps\n0,30\n1000,30\n"}, argv=("--set", "acc.platoon_size=50", "--set", "acc.initial_gap_m=400")),
    # -- slope profiles ------------------------------------------------------------------------------------------------
    "slope inf": Case("slope", "is not finite", PNG + "slope: hill.csv\n", {"hill.csv": "distance_m,slope_rad\n0,0\ninf,0.01\n"}),
    "slope binary": Case("slope", "cannot read as a CSV text file", PNG + "slope: hill.csv\n", {"hill.csv": b"\xff\xfe\x00\x01"}),
    "slope grade": Case("slope", "exceeds the allowed +-30 %", PNG + "slope: hill.csv\n", {"hill.csv": "distance_m,slope_rad\n0,0\n2000,0.5\n"}),
    "slope 1e12 m": Case("slope", "at most 100000 m", PNG + "slope: hill.csv\n", {"hill.csv": "distance_m,slope_rad\n0,0\n1e12,0.01\n"}),
    "slope too short": Case("stop.distance_m", "beyond the 200 m road", PNG + "slope: hill.csv\n", {"hill.csv": "distance_m,slope_rad\n0,0\n200,0.01\n"}),
    "slope missing": Case("slope", "slope profile file not found", PNG + "slope: nowhere.csv\n"),
    "network not a network": Case("network", "not a SUMO network", ACC + "network: road.net.xml\n", {"road.net.xml": "<routes/>\n"}),
    # -- --set -------------------------------------------------------------------------------------------------------------
    "set names itself": Case("acc.d_min_m", "(--set acc.d_min_m=.inf)", ACC, argv=("--set", "acc.d_min_m=.inf")),
    "set defaulted list, bad value": Case("traffic.lanes[0].count", "(--set traffic.lanes[0].count=-1)", FRENET, argv=("--set", "traffic.lanes[0].count=-1")),
    "set beyond a list": Case("traffic.lanes[5]", "the list has 3 entries", FRENET, argv=("--set", "traffic.lanes[5].count=1")),
    "set through a value": Case("kind.x", "not a mapping or list", PNG, argv=("--set", "kind.x=1")),
    "set bad YAML": Case("horizon_s", "not valid YAML", PNG, argv=("--set", "horizon_s=[1")),
    "set without =": Case("--set", "expected key.path=value", PNG, argv=("--set", "horizon_s")),
    "set dotted sweep, bad key": Case("sweep.acc.d_min", "allowed are the keys of acc", ACC, argv=("--set", "sweep.acc.d_min=[20,30]")),
    "set duplicate key": Case("a", "appears twice", PNG, argv=("--set", "sweep={a: [1], a: [2]}")),
    # -- command-line options and the output folder -----------------------------------------------------------------------
    "out is a file": Case("--out", "is a file, not a folder", PNG, {"out": "x"}, validate=False),
    "out below a file": Case("--out", "is a file, not a folder", PNG, {"file": "x"}, argv=("--out", "{tmp}/file/results"), validate=False),
    "output.dir is a file": Case("output.dir", "is a file, not a folder", PNG + "output: {dir: '{tmp}/taken'}\n", {"taken": "x"}, out=False),
    "gui without X server": Case("--gui", "no X server answers on DISPLAY=:93", PNG, argv=("--gui",), env={"DISPLAY": ":93"}, validate=False),
    "gui without DISPLAY": Case("--gui", "DISPLAY is not set", PNG, argv=("--gui",), env={"DISPLAY": None}, validate=False),
    "scenario is a folder": Case("{tmp}", "is a folder, not a scenario file", argv=("validate", "{tmp}")),
    "scenario missing": Case("nowhere.yaml", "scenario file not found", argv=("validate", "{tmp}/nowhere.yaml")),
    "fit engine map missing": Case("--engine-map", "engine map file not found", argv=(*FIT, "--engine-map", "{tmp}/missing.csv")),
    "fit engine map binary": Case("map.csv", "cannot read the engine map", files={"map.csv": b"\xff\xfe\x00,\x01"},
                                  argv=(*FIT, "--engine-map", "{tmp}/map.csv", "--gear-ratios", "3,2,1", "--final-drive", "4",
                                        "--wheel-radius-m", "0.3", "--sumo-emission-class", "HBEFA4/PC_petrol_Euro-4")),
    "fit engine map options": Case("--gear-ratios", "an engine-map fit needs --gear-ratios", files={"map.csv": "speed_rpm,torque_nm,fuel_gps\n"},
                                   argv=(*FIT, "--engine-map", "{tmp}/map.csv")),
    "fit mass inf": Case("--mass-kg", "not a finite number", argv=(*FIT[:2], "inf", *FIT[3:], "--emission-class", "HBEFA4/PC_petrol_Euro-4")),
    "fit mass range": Case("--mass-kg", "(0, 100000] (got -5.0)", argv=(*FIT[:2], "-5", *FIT[3:], "--emission-class", "HBEFA4/PC_petrol_Euro-4")),
    "fit emission class": Case("--emission-class", "did you mean HBEFA4/PC_petrol_Euro-4", argv=(*FIT, "--emission-class", "HBEFA4/PC_petrol_Euro4")),
    "fit scoring class": Case("--sumo-emission-class", "not one of SUMO's",
                              argv=(*FIT, "--emission-class", "HBEFA4/PC_petrol_Euro-4", "--sumo-emission-class", "bogus")),
    "fit grid inf": Case("--v-grid", "not a finite number", argv=(*FIT, "--emission-class", "HBEFA4/PC_petrol_Euro-4", "--v-grid=0,inf,1")),
    "fit grid huge": Case("--v-grid/--a-grid/--slope-grid", "at most 1000000", argv=(*FIT, "--emission-class", "HBEFA4/PC_petrol_Euro-4", "--v-grid=0,1e9,1e-3")),
    "fit output below a file": Case("-o", "is a file, not a folder", files={"file": "x"},
                                    argv=(*FIT[:-1], "{tmp}/file/car.yaml", "--emission-class", "HBEFA4/PC_petrol_Euro-4")),
    "fit plot below a file": Case("--plot", "is a file, not a folder", files={"file": "x"},
                                  argv=(*FIT, "--emission-class", "HBEFA4/PC_petrol_Euro-4", "--plot", "{tmp}/file/fit.png")),
    "networks out is a file": Case("--out", "is a file, not a folder", files={"file": "x"}, argv=("networks", "build", "--out", "{tmp}/file")),
    # -- the environment ------------------------------------------------------------------------------------------------
    "EMATO_CYCLES bad file": Case("cycle", "HWFET.csv: column speed: cannot determine the speed unit", "kind: acc\ncycle: HWFET\n",
                                  {"cycles/HWFET.csv": "time_s,speed\n0,1\n1,2\n"}, env={"EMATO_CYCLES": "{tmp}/cycles"}),
    "EMATO_CYCLES empty folder": Case("cycle", "is not in EMATO_CYCLES=", "kind: acc\ncycle: EUDC\n", {"cycles/x": ""}, env={"EMATO_CYCLES": "{tmp}/cycles"}),
    "EMATO_CACHE a file": Case("EMATO_CACHE", "is a file, not a folder", PNG, {"cachefile": "x"}, env={"EMATO_CACHE": "{tmp}/cachefile"}),
}


def write_case(case: Case, tmp: Path) -> None:
    if case.scenario is not None:
        (tmp / "case.yaml").write_bytes(case.scenario if isinstance(case.scenario, bytes) else here(case.scenario, tmp).encode())
    if "wave.csv" not in case.files:
        (tmp / "wave.csv").write_text(WAVE)
    for name, content in case.files.items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())


def exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse refuses an option value
        return int(exc.code or 0)


def files_under(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()] if folder.is_dir() else []


@pytest.mark.parametrize("name", list(CASES))
def test_a_bad_input_exits_2_naming_the_key_before_anything_runs(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    case = CASES[name]
    write_case(case, tmp_path)
    for variable, value in case.env.items():
        monkeypatch.delenv(variable, raising=False) if value is None else monkeypatch.setenv(variable, here(value, tmp_path))
    out_before = files_under(tmp_path / "out")
    argv = case.command(tmp_path)
    assert exit_code(argv) == EXIT_INPUT, capsys.readouterr().err
    err = capsys.readouterr().err
    message = [line for line in err.splitlines() if line.startswith("error: ") or ": error: argument " in line]
    assert len(message) == 1 and "Traceback" not in err, err  # one message (argparse's follows its usage lines)
    assert here(case.key, tmp_path) in message[0] and case.says in err, err
    assert files_under(tmp_path / "out") == out_before, "something was written under --out"
    if case.scenario is not None and case.validate:
        assert exit_code(["validate", str(tmp_path / "case.yaml"), *[here(a, tmp_path) for a in case.argv]]) == EXIT_INPUT
        assert capsys.readouterr().err == err, "validate refuses it with the same message"


def test_the_table_covers_every_class_of_bad_input() -> None:
    assert len(CASES) >= 60
    scenario_keys = {case.key for case in CASES.values() if case.scenario is not None}
    assert {"horizon_s", "acc.d_min_m", "traffic.lanes[0].count", "frenet.lateral_offsets_m[0]", "sumo.emission_class"} <= scenario_keys
    assert sum("--set" in case.argv for case in CASES.values()) >= 8
    assert sum(bool(case.env) for case in CASES.values()) >= 4


def test_a_read_only_output_folder_is_refused_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    out.chmod(0o555)
    immutable = os.access(out, os.W_OK)  # root writes anyway: make the folder immutable instead
    if immutable and subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode != 0:
        pytest.skip("cannot make a folder read-only here (root without chattr)")
    try:
        assert exit_code([str(SCENARIOS / "png_900m.yaml"), "--out", str(out)]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert f"--out {out}" in err and "cannot write into" in err and "Traceback" not in err
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(out)], check=True)
        out.chmod(0o755)
    assert not any(out.iterdir())


def test_a_paper_cycle_window_beyond_the_cycle_is_refused_by_validate(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["validate", str(SCENARIOS / "acc_hwfet.yaml"), "--set", "window=[10, 800]"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "window: cycle HWFET: " in err and "lies outside the cycle" in err


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed")
def test_the_display_check_passes_once_an_x_server_answers(monkeypatch: pytest.MonkeyPatch) -> None:
    from emato_sumo.cosim.session import check_display
    from emato_sumo.errors import InputError

    monkeypatch.setenv("DISPLAY", ":87")
    with pytest.raises(InputError, match="no X server answers on DISPLAY=:87"):
        check_display()
    server = subprocess.Popen(["Xvfb", ":87", "-nolisten", "tcp"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while True:
            try:
                check_display()
                break
            except InputError:
                assert time.monotonic() < deadline and server.poll() is None, "Xvfb did not start"
                time.sleep(0.1)
    finally:
        server.terminate()
        server.wait(timeout=10)
