"""Replications (``replications: N``): each cell runs with SUMO's seeds seed + k, k = 0 ... N-1.

Expansion (run ids, seeds, what each run's scenario records) without SUMO; then short real
SUMO runs of a mixed platoon whose SUMO drivers draw random numbers (Krauss, sigma 0.5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.analysis import load_results
from emato_sumo.cli import console
from emato_sumo.study import scenario
from emato_sumo.study.run_ids import scenario_hash
from emato_sumo.study.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]


def platoon(wave_cycle: Path, extra: str = "") -> str:
    """Four trucks behind the wave cycle, every other one SUMO's ACC, the rest Krauss drivers (sigma 0.5), 15 s."""
    return (f"name: reps\nkind: acc\nvehicle: truck\nslope: flat\ncycle: {wave_cycle}\nwindow: full\nalgorithm: SUMO-ACC\n"
            "acc: {initial_gap_m: target, platoon_size: 4, penetration: {share: 0.5, baseline: false}}\n"
            f"stop: {{time_s: 15}}\n{extra}")


def load(tmp_path: Path, text: str, overrides: tuple[str, ...] = ()) -> scenario.ScenarioFile:
    path = tmp_path / "reps.yaml"
    path.write_text(text)
    return scenario.load(path, overrides)


def test_each_cell_runs_with_consecutive_seeds(tmp_path: Path, wave_cycle: Path) -> None:
    loaded = load(tmp_path, platoon(wave_cycle, "seed: 7\nreplications: 3\nsweep: {acc.penetration.share: [0.25, 0.5]}\n"))
    assert [run.run_id for run in loaded.runs] == [f"share-{p}__replication-{k}" for p in (0.25, 0.5) for k in range(3)]
    assert [run.scenario.seed for run in loaded.runs] == [7, 8, 9, 7, 8, 9]
    assert [run.sweep_values for run in loaded.runs][:2] == [{"acc.penetration.share": 0.25, "replication": 0},
                                                             {"acc.penetration.share": 0.25, "replication": 1}]
    assert loaded.base.replications == 3 and loaded.base.resolved()["replications"] == 3
    assert all(run.scenario.replications == 1 and "replications" not in run.scenario.resolved() for run in loaded.runs)


def test_the_default_seed_is_replicated_and_one_replication_changes_nothing(tmp_path: Path, wave_cycle: Path) -> None:
    replicated = load(tmp_path, platoon(wave_cycle, "replications: 2\n"))
    assert [(run.run_id, run.scenario.seed) for run in replicated.runs] == [("replication-0", 42), ("replication-1", 43)]
    single = load(tmp_path, platoon(wave_cycle))
    explicit = load(tmp_path, platoon(wave_cycle, "replications: 1\n"))
    assert [run.run_id for run in single.runs] == [run.run_id for run in explicit.runs] == ["single"]
    assert single.runs[0].scenario.seed is None and "replications" not in single.base.resolved()
    assert scenario_hash(single.runs[0].scenario) == scenario_hash(explicit.runs[0].scenario)  # runs made before the key keep their hash


def test_the_highway_replicates_the_traffic_seed() -> None:
    loaded = scenario.load(ROOT / "scenarios" / "frenet_3lane.yaml", ("replications=2", "traffic.seed=5"))
    assert [(run.run_id.split("__")[-1], run.scenario.traffic.seed, run.scenario.seed) for run in loaded.runs][:2] == [
        ("replication-0", 5, None), ("replication-1", 6, None)]


def _positions(run_dir: Path) -> pd.DataFrame:
    return pd.read_csv(run_dir / "timeseries.csv", usecols=["time_s", "vehicle_id", "s_m", "v_mps", "fuel_ml", "sumo_fuel_mgps"])


@pytest.mark.sumo
def test_same_seeds_are_bit_identical_and_different_seeds_differ(tmp_path: Path, wave_cycle: Path, capsys) -> None:
    replicated = load(tmp_path, platoon(wave_cycle, "seed: 3\nreplications: 2\n"))
    result = run_sweep(replicated, tmp_path / "a", jobs=1).raise_failures()
    assert list(result.summary["run_id"]) == ["replication-0", "replication-1"]
    assert list(result.summary["replication"]) == [0, 1] and list(result.summary["vehicle_id"]) == ["fleet", "fleet"]
    folder = tmp_path / "a" / "reps"
    table = pd.read_csv(folder / "summary.csv")
    assert list(table["replication"]) == [0, 1]
    first, second = _positions(folder / "replication-0"), _positions(folder / "replication-1")
    # Replication 1 is the run with seed 4: a separate single run with that seed is the same, bit for bit.
    alone = run_sweep(load(tmp_path, platoon(wave_cycle, "seed: 4\n")), tmp_path / "b", jobs=1).raise_failures()
    assert alone.summary["run_id"].tolist() == ["single"]
    pd.testing.assert_frame_equal(_positions(tmp_path / "b" / "reps" / "single"), second, check_exact=True)
    fleet_columns = ["fuel_ml", "sumo_fuel_ml", "fleet_l_per_100km", "fleet_sumo_l_per_100km", "distance_m"]
    np.testing.assert_array_equal(alone.summary[fleet_columns].to_numpy(), result.summary[fleet_columns].iloc[[1]].to_numpy())
    # The two seeds differ where SUMO's drivers move (odd positions), not where SUMO's ACC follows the leader
    # through the first (deterministic) vehicle in front.
    assert first["time_s"].equals(second["time_s"]) and first["vehicle_id"].equals(second["vehicle_id"])
    human = first["vehicle_id"].isin(["veh1", "veh3"])
    assert np.abs(first.loc[human, "s_m"].to_numpy() - second.loc[human, "s_m"].to_numpy()).max() > 0.1
    assert result.summary["fuel_ml"].iloc[0] != result.summary["fuel_ml"].iloc[1]
    # The replications are ordinary runs: a second sweep resumes (skips both), and load_results sees the column.
    again = run_sweep(load(tmp_path, platoon(wave_cycle, "seed: 3\nreplications: 2\n")), tmp_path / "a", jobs=1).raise_failures()
    assert again.executed == () and len(again.skipped) == 2
    loaded = load_results(folder)
    assert list(loaded["replication"]) == [0, 1] and list(loaded["seed"]) == [3, 4]
    # The console table labels its rows by replication.
    console.print_results(result.summary, replicated, folder)
    lines = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["replication", "distance"])
    assert [line.split()[0] for line in lines[header + 2: header + 4]] == ["0", "1"]
