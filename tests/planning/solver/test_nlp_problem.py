"""One NLP problem per process and key, shared by every ego; one solver state per ego."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.planning.acc import EmatoAcc
from emato_sumo.planning.emato import EmatoPlanner
from emato_sumo.planning.longitudinal import execute_first_step
from emato_sumo.planning.settings import AccSettings
from emato_sumo.planning.solver.nlp import (
    FIELDS,
    GAP_ROWS,
    STAGE_ROWS,
    TRANSITION_ROWS,
    StageLayout,
    Variant,
    nlp_problem,
    problems_built,
)
from emato_sumo.planning.solver.solver_settings import SolverSettings
from emato_sumo.planning.types import EgoState, Horizon, constant_acceleration_prediction
from emato_sumo.planning.weights import PRESETS
from emato_sumo.study import scenario
from emato_sumo.world import road, vehicles

DT = 0.1
SLOPE = road.named("rolling").slope_rad


def test_planners_with_the_same_key_share_one_problem(truck) -> None:
    first = EmatoPlanner(truck, Variant.R, 50, DT)
    second = EmatoPlanner(vehicles.load("truck"), Variant.R, 50, DT, SolverSettings())  # equal, not the same objects
    explicit = EmatoPlanner(truck, Variant.R, 50, DT, accel_bounds_mps2=truck.limits.a_mps2, jerk_max_mps3=truck.limits.jerk_max_mps3)
    assert first.nlp.problem is second.nlp.problem is explicit.nlp.problem
    assert first.nlp is not second.nlp, "each ego has its own solver state"
    for other in (EmatoPlanner(truck, Variant.R, 40, DT), EmatoPlanner(truck, Variant.B, 50, DT),
                  EmatoPlanner(truck, Variant.R, 50, DT, SolverSettings(gap_penalty=2e4)),
                  EmatoPlanner(truck, Variant.R, 50, DT, jerk_max_mps3=2.0)):
        assert other.nlp.problem is not first.nlp.problem


def test_egos_on_a_shared_problem_keep_their_own_warm_starts(truck) -> None:
    """Two egos solving in turn on one problem plan exactly what each plans alone."""
    def planner() -> EmatoAcc:
        return EmatoAcc(truck, Variant.R, AccSettings(), PRESETS["acc_2024"], Horizon(50, DT))

    def leader(step: int, offset: float):
        return constant_acceleration_prediction(100.0 + offset + 15.0 * step * DT, 15.0, 0.3 * np.sin(step / 7), 51, DT)

    def drive(egos_driven: list[int], steps: int) -> dict[int, list[float]]:
        planners = {i: planner() for i in egos_driven}
        egos = {i: [EgoState(48.0, 15.0, 0.0), EgoState(40.0, 16.0, 0.2)][i] for i in egos_driven}
        applied = {i: egos[i].a_mps2 for i in egos_driven}
        accels: dict[int, list[float]] = {i: [] for i in egos_driven}
        for step in range(steps):
            for i in egos_driven:
                plan = planners[i].plan(egos[i], leader(step, 10.0 * i), SLOPE)
                assert not plan.fallback
                accels[i].append(float(plan.a_mps2[1]))
                egos[i], applied[i] = execute_first_step(egos[i], plan, applied[i], truck.limits.jerk_max_mps3, DT)
        assert planners[egos_driven[0]].emato.nlp.problem is planners[egos_driven[-1]].emato.nlp.problem
        return accels

    together = drive([0, 1], 15)
    assert together[0] == drive([0], 15)[0] and together[1] == drive([1], 15)[1]
    assert together[0] != together[1]


def test_the_stage_layout_names_every_row(truck) -> None:
    layout = StageLayout(5, has_gap=True)
    assert layout.fields == FIELDS + ("slack",) and layout.nx == 8
    assert list(layout.rows(0)) == [0, 1, 2, 3]
    assert layout.row_names(1) == TRANSITION_ROWS + STAGE_ROWS + GAP_ROWS and list(layout.rows(1)) == list(range(4, 11))
    assert layout.n_rows == 4 + 4 * 7
    shifted = layout.shifted_rows()
    assert len(shifted) == layout.n_rows and shifted[:4] == [7, 8, 9, 10], "stage 1's stage rows become stage 0's"
    assert shifted[4:11] == list(layout.rows(2)) and shifted[-14:] == list(layout.rows(3)) + list(layout.rows(4))
    problem = nlp_problem(truck, Variant.R, 10, DT, SolverSettings())
    assert problem.lbg.numel() == problem.layout.n_rows
    frenet = nlp_problem(truck, Variant.FRENET, 10, DT, SolverSettings())
    assert frenet.layout == StageLayout(10, has_gap=False) and frenet.layout.n_rows == frenet.lbg.numel()
    emato_b = nlp_problem(truck, Variant.B, 10, DT, SolverSettings()).layout
    assert emato_b == StageLayout(10, has_gap=True, ends=("s", "v", "a"))
    assert emato_b.n_rows == StageLayout(10, has_gap=True).n_rows + 3 and emato_b.end_row("v") == emato_b.n_stage_rows + 1
    assert emato_b.n_variables == 80 + 6 and emato_b.end_slack("a") == 84 and emato_b.end_offset("a") == 85
    assert emato_b.shifted_rows()[-3:] == list(range(emato_b.n_stage_rows, emato_b.n_rows)), "end rows keep theirs"


def run_acc(tmp_path: Path, cycles: list[Path], **acc: object) -> pd.DataFrame:
    names = ", ".join(str(c) for c in cycles)
    extra = ", ".join(f"{k}: {v}" for k, v in acc.items())
    # horizon 4.7 s: a key no other test uses, so the count starts from zero
    text = (f"kind: acc\nvehicle: truck\nslope: flat\ncycle: [{names}]\nwindow: full\nalgorithm: EMATO-R\nhorizon_s: 4.7\n"
            f"stop: {{time_s: 8}}\nacc: {{initial_gap_m: 40{', ' + extra if extra else ''}}}\n")
    path = tmp_path / "share.yaml"
    path.write_text(text)
    from emato_sumo.study.sweep import run_sweep

    return run_sweep(scenario.load(path), tmp_path / "results", jobs=1).raise_failures().summary  # in this process


@pytest.fixture(scope="module")
def two_cycles(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("cycles")
    paths = []
    for name, speeds in (("rise", [12, 12, 16, 16]), ("fall", [15, 15, 10, 12])):
        path = folder / f"{name}.csv"
        pd.DataFrame({"time_s": [0, 5, 15, 30], "speed_mps": speeds}).to_csv(path, index=False)
        paths.append(path)
    return paths


@pytest.mark.sumo
@pytest.mark.slow
def test_a_two_cycle_run_of_a_two_ego_platoon_builds_its_problem_once(tmp_path, two_cycles) -> None:
    before = problems_built()
    summary = run_acc(tmp_path, two_cycles, platoon_size=2)
    assert len(summary) == 2 and (summary["n_solves"] == 2 * 80).all() and (summary["n_fallbacks"] == 0).all()
    assert problems_built() - before == 1, "one problem for two cycles and two egos"
