"""The QP step on a predicted active set against qrqp on small QPs with known active sets, for
both implementations: CasADi's QR step and its ``L D L'`` twin in C."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emato_sumo.planning.solver.active_set_step import active_set_step
from emato_sumo.planning.solver.kkt_step import KktPattern, KktStep, kkt_library
from emato_sumo.planning.solver.newton_sqp import HOMOTOPY_VISITS, qp_options

INF = np.inf


def random_qp(seed: int) -> dict:
    """min d'Hd/2 + q'd over 6 variables, H positive definite, 4 constraint rows: one equality,
    two one-sided rows and one two-sided row; box bounds [-1, 1] but variable 0 fixed at 0.2."""
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(6, 6))
    h = m @ m.T + 0.5 * np.eye(6)
    a = rng.normal(size=(4, 6))
    return {"h": h, "q": 3.0 * rng.normal(size=6), "a": a,
            "lba": np.array([0.3, -INF, -0.5, -0.4]), "uba": np.array([0.3, 0.2, INF, 0.4]),
            "lbx": np.array([0.2, -1, -1, -1, -1, -1.0]), "ubx": np.array([0.2, 1, 1, 1, 1, 1.0])}


def qrqp_solution(qp: dict) -> dict:
    solver = ca.conic("reference", "qrqp", {"h": ca.DM(qp["h"]).sparsity(), "a": ca.DM(qp["a"]).sparsity()}, qp_options(100))
    r = solver(h=qp["h"], g=qp["q"], a=qp["a"], lba=qp["lba"], uba=qp["uba"], lbx=qp["lbx"], ubx=qp["ubx"])
    assert solver.stats()["success"]
    return {k: np.asarray(r[k]).ravel() for k in ("x", "lam_a", "lam_x")}


OUTPUTS = ("accepted", "d", "lam_a_step", "lam_x_step", "next_lam_x", "next_lam_a")


def qr_step(qp: dict, lam_x: np.ndarray, lam_a: np.ndarray) -> dict:
    f = active_set_step("test_step", ca.DM(qp["h"]).sparsity(), ca.DM(qp["a"]).sparsity())
    r = f(h=qp["h"], q=qp["q"], a=qp["a"], lba=qp["lba"], uba=qp["uba"], lbd=qp["lbx"], ubd=qp["ubx"], lam_x=lam_x, lam_a=lam_a)
    return {k: np.asarray(v).ravel() for k, v in r.items()}


def ldl_kkt(qp: dict, lam_x: np.ndarray, lam_a: np.ndarray) -> KktStep:
    """The LDL' step on the QP ``qp`` with these marks (its own copies of the data)."""
    h, a = ca.DM(qp["h"]), ca.DM(qp["a"])
    inputs = (np.array(h.nonzeros()), qp["q"], np.array(a.nonzeros()), qp["lba"], qp["uba"], qp["lbx"], qp["ubx"], lam_x, lam_a)
    return KktStep(kkt_library(), KktPattern.of(h.sparsity(), a.sparsity()), tuple(np.array(v, dtype=float) for v in inputs))


def ldl_step(qp: dict, lam_x: np.ndarray, lam_a: np.ndarray) -> dict:
    return {k: v.copy() for k, v in zip(OUTPUTS, ldl_kkt(qp, lam_x, lam_a)(), strict=True)}


needs_compiler = pytest.mark.skipif(kkt_library() is None, reason="the LDL' step needs a C compiler")


@pytest.fixture(params=[qr_step, pytest.param(ldl_step, marks=needs_compiler)], ids=["qr", "ldl"])
def step(request):
    """The step of each implementation: ``step(qp, lam_x, lam_a) -> {output: array}``."""
    return request.param


@pytest.mark.parametrize("seed", range(8))
def test_the_solution_active_set_gives_qrqps_solution(step, seed: int) -> None:
    qp = random_qp(seed)
    reference = qrqp_solution(qp)
    # Only the multipliers' signs matter: the step recomputes their values.
    result = step(qp, np.sign(reference["lam_x"]), np.sign(reference["lam_a"]))
    assert result["accepted"][0] == 1
    np.testing.assert_allclose(result["d"], reference["x"], atol=1e-10)
    np.testing.assert_allclose(result["lam_a_step"], reference["lam_a"], atol=1e-9)
    np.testing.assert_allclose(result["lam_x_step"], reference["lam_x"], atol=1e-9)
    assert result["d"][0] == pytest.approx(0.2, abs=1e-14), "the fixed variable is held"
    inactive = reference["lam_a"] == 0
    assert np.all(result["lam_a_step"][inactive] == 0), "multipliers off the active set are exact zeros"


def test_a_missing_active_bound_is_rejected(step) -> None:
    qp = random_qp(0)
    qp["lbx"][3:], qp["ubx"][3:] = -0.1, 0.1  # tight boxes: variables 3..5 sit on a bound
    reference = qrqp_solution(qp)
    lam_x = np.sign(reference["lam_x"])
    dropped = int(np.flatnonzero(lam_x[1:])[0]) + 1
    lam_x[dropped] = 0.0  # predict that bound inactive: the step then violates it
    assert step(qp, lam_x, np.sign(reference["lam_a"]))["accepted"][0] == 0


def test_a_multiplier_of_the_wrong_sign_is_rejected(step) -> None:
    qp = random_qp(1)
    qp["lbx"][3:], qp["ubx"][3:] = -0.1, 0.1
    reference = qrqp_solution(qp)
    lam_x = np.sign(reference["lam_x"])
    released = int(np.flatnonzero(lam_x[1:])[0]) + 1
    lam_x[released] = -lam_x[released]  # hold the opposite bound of that variable
    assert step(qp, lam_x, np.sign(reference["lam_a"]))["accepted"][0] == 0


def test_holding_an_infinite_bound_is_rejected_not_returned_as_nan(step) -> None:
    qp = random_qp(2)
    reference = qrqp_solution(qp)
    lam_a = np.sign(reference["lam_a"])
    lam_a[1] = -1.0  # row 1 has no lower bound
    result = step(qp, np.sign(reference["lam_x"]), lam_a)
    assert result["accepted"][0] == 0


def updated_until_accepted(step, qp: dict, lam_x: np.ndarray, lam_a: np.ndarray, updates: int = 4) -> tuple[dict, int]:
    """The step after at most ``updates`` active-set updates, and how many were made."""
    for made in range(updates + 1):
        result = step(qp, lam_x, lam_a)
        if result["accepted"][0]:
            return result, made
        lam_x, lam_a = result["next_lam_x"], result["next_lam_a"]
    return result, updates


def test_the_updates_reach_the_solution_from_a_wrong_active_set(step) -> None:
    qp = random_qp(0)
    qp["lbx"][3:], qp["ubx"][3:] = -0.1, 0.1  # tight boxes: variables 3..5 sit on a bound
    reference = qrqp_solution(qp)
    lam_x, lam_a = np.sign(reference["lam_x"]), np.sign(reference["lam_a"])
    dropped = int(np.flatnonzero(lam_x[1:])[0]) + 1
    lam_x[dropped] = 0.0  # one active bound missed
    first = step(qp, lam_x, lam_a)
    assert first["accepted"][0] == 0
    assert first["next_lam_x"][dropped] == np.sign(reference["lam_x"][dropped]), "the violated bound is held on its side"
    result, updates = updated_until_accepted(step, qp, lam_x, lam_a)
    assert result["accepted"][0] == 1 and 1 <= updates <= 3
    np.testing.assert_allclose(result["d"], reference["x"], atol=1e-10)
    np.testing.assert_allclose(result["lam_x_step"], reference["lam_x"], atol=1e-9)


def test_a_wrong_sign_multiplier_is_released_by_the_update(step) -> None:
    qp = random_qp(3)
    reference = qrqp_solution(qp)
    lam_x, lam_a = np.sign(reference["lam_x"]), np.sign(reference["lam_a"])
    inactive = np.flatnonzero((lam_x == 0) & (qp["lbx"] < qp["ubx"]))
    lam_x[inactive[0]] = 1.0  # hold an upper bound the solution is not on
    first = step(qp, lam_x, lam_a)
    assert first["accepted"][0] == 0 and first["next_lam_x"][inactive[0]] == 0.0, "released"
    result, updates = updated_until_accepted(step, qp, lam_x, lam_a)
    assert result["accepted"][0] == 1 and 1 <= updates <= 3
    np.testing.assert_allclose(result["d"], reference["x"], atol=1e-10)


def test_a_row_whose_variables_are_all_held_does_not_make_the_system_singular(step) -> None:
    """min |d - 1|^2 over d0, d1 in [0, 0.5] with the row d0 + d1 = 1: at the solution both
    bounds hold and so would the row, which the bounds already fix."""
    qp = {"h": 2.0 * np.eye(2), "q": np.array([-2.0, -2.0]), "a": np.array([[1.0, 1.0]]),
          "lba": np.array([1.0]), "uba": np.array([1.0]), "lbx": np.zeros(2), "ubx": np.full(2, 0.5)}
    result = step(qp, np.array([1.0, 1.0]), np.array([-1.0]))
    assert result["accepted"][0] == 1
    np.testing.assert_allclose(result["d"], [0.5, 0.5], atol=1e-12)
    assert result["lam_a_step"][0] == 0.0 and np.all(result["lam_x_step"] > 0), "the bounds carry the multipliers"


def ldl_homotopy(qp: dict, lam_x: np.ndarray, lam_a: np.ndarray) -> tuple[dict, int]:
    """The QP by the homotopy of the LDL' step alone (no updates first) from these multipliers:
    outputs and steps taken."""
    outputs, steps = ldl_kkt(qp, lam_x, lam_a).solve(0, 25, HOMOTOPY_VISITS)
    return {k: v.copy() for k, v in zip(OUTPUTS, outputs, strict=True)}, steps


def nearly_linear_qp(seed: int) -> dict:
    """min 1e-4 |d|^2 / 2 + q'd over 12 variables in [-1, 1] with two rows: a vertex solution,
    as the QPs of the fuel-only weights, on which primal-dual updates overshoot."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(2, 12))
    return {"h": 1e-4 * np.eye(12), "q": rng.normal(size=12), "a": a, "lba": np.array([-1.0, -INF]), "uba": np.array([1.0, 0.5]),
            "lbx": -np.ones(12), "ubx": np.ones(12)}


def ipopt_solution(qp: dict) -> np.ndarray:
    """The QP's solution by IPOPT at a tight tolerance (qrqp fails some of these from a cold start)."""
    d = ca.SX.sym("d", qp["q"].size)
    problem = {"x": d, "f": 0.5 * ca.bilin(ca.DM(qp["h"]), d, d) + ca.dot(ca.DM(qp["q"]), d), "g": ca.mtimes(ca.DM(qp["a"]), d)}
    solver = ca.nlpsol("reference", "ipopt", problem, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12})
    result = solver(lbx=qp["lbx"], ubx=qp["ubx"], lbg=qp["lba"], ubg=qp["uba"])
    assert solver.stats()["success"]
    return np.asarray(result["x"]).ravel()


@needs_compiler
@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("make", [random_qp, nearly_linear_qp], ids=["convex", "nearly_linear"])
def test_the_homotopy_reaches_the_solution_from_nothing_held(make, seed: int) -> None:
    qp = make(seed)
    if make is random_qp:
        qp["lbx"][3:], qp["ubx"][3:] = -0.1, 0.1  # tight boxes: several bounds hold at the solution
    result, steps = ldl_homotopy(qp, np.zeros(qp["q"].size), np.zeros(qp["lba"].size))
    assert result["accepted"][0] == 1 and steps <= 25
    np.testing.assert_allclose(result["d"], ipopt_solution(qp), atol=1e-6)


@needs_compiler
def test_the_homotopy_takes_one_step_from_the_solutions_active_set() -> None:
    qp = random_qp(5)
    reference = qrqp_solution(qp)
    result, steps = ldl_homotopy(qp, reference["lam_x"], reference["lam_a"])
    assert result["accepted"][0] == 1 and steps == 1
    np.testing.assert_allclose(result["d"], reference["x"], atol=1e-10)
