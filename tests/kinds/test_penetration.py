"""The placement rule of a mixed platoon and the baseline of a penetration sweep (no SUMO)."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

from emato_sumo.kinds.penetration import automated_count, automated_positions
from emato_sumo.study import scenario

SHARES = [i / 100 for i in range(101)] + [1 / 3, 2 / 3, 1 / 7, 0.125, 0.375]


@pytest.mark.parametrize("n", range(1, 51))
def test_interleaving_automates_exactly_p_n_rounded(n: int) -> None:
    """For every platoon size of the schema and many shares: exactly round(p n) automated
    vehicles (half up where p n ends in .5, where Python's round would go to even)."""
    for p in SHARES:
        placed = automated_positions(p, n)
        assert len(placed) == n
        expected = math.floor(Fraction(p).limit_denominator(10**6) * n + Fraction(1, 2))
        assert sum(placed) == expected == automated_count(p, n), (p, n)
        if abs(p * n - round(p * n) - 0.5) > 1e-9 and abs(p * n - round(p * n) + 0.5) > 1e-9:
            assert sum(placed) == round(p * n), (p, n)


def test_interleaving_is_the_issues_rule_with_offset_p_plus_half() -> None:
    """Vehicle i is automated when (p i + c) mod 1 < p, c = (p + 1/2) mod 1, in exact arithmetic."""
    for n in (3, 7, 10, 24, 50):
        for k in range(41):
            p = Fraction(k, 40)
            c = (p + Fraction(1, 2)) % 1
            exact = tuple((p * i + c) % 1 < p for i in range(n))
            assert automated_positions(float(p), n) == exact, (p, n)


def test_the_studys_shares_of_ten_vehicles() -> None:
    pattern = {p: "".join("A" if a else "." for a in automated_positions(p, 10)) for p in (0, 0.1, 0.2, 0.25, 0.5, 1)}
    assert pattern == {0: "..........", 0.1: "....A.....", 0.2: "..A....A..", 0.25: ".A...A...A", 0.5: "A.A.A.A.A.", 1: "AAAAAAAAAA"}


def test_random_placement_draws_as_many_positions_by_its_seed() -> None:
    for n in (1, 5, 10, 33):
        for p in (0.0, 0.1, 0.25, 0.5, 0.9, 1.0):
            drawn = automated_positions(p, n, "random", seed=3)
            assert sum(drawn) == automated_count(p, n) and drawn == automated_positions(p, n, "random", seed=3)
    assert len({automated_positions(0.3, 10, "random", seed=s) for s in range(10)}) > 3  # the seed moves them


BASE = {"kind": "acc", "cycle": "HWFET", "acc": {"platoon_size": 10, "initial_gap_m": "target", "penetration": {}}}


@pytest.mark.parametrize(("penetration", "expected"), [
    ({}, [0.0, 0.2, 1.0]),
    ({"baseline": False}, [0.2, 1.0]),
])
def test_a_share_sweep_includes_the_baseline_unless_told_otherwise(penetration: dict, expected: list[float]) -> None:
    data = {**BASE, "acc": {**BASE["acc"], "penetration": penetration}, "sweep": {"acc.penetration.share": [0.2, 1.0]}}
    runs = scenario.load_mapping(data).runs
    assert [run.scenario.acc.penetration.share for run in runs] == expected
    assert [run.run_id for run in runs][-1] == "share-1.0"


def test_a_listed_baseline_is_not_repeated_and_the_driver_is_written_out() -> None:
    data = {**BASE, "sweep": {"acc.penetration.share": [0.5, 0], "algorithm": ["EMATO-R", "SUMO-ACC"]}}
    runs = scenario.load_mapping(data).runs
    assert sorted({run.scenario.acc.penetration.share for run in runs}) == [0, 0.5] and len(runs) == 4
    resolved = runs[0].scenario.resolved()
    assert resolved["sumo_driver"]["car_follow_model"] == "Krauss" and resolved["sumo_driver"]["sigma"] == 0.5
    assert resolved["acc"]["penetration"] == {"share": 0.5, "placement": "interleaved", "seed": 0, "baseline": True}
