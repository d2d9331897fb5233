"""The controller: computed torque (13)-(14), regulation (16) and the QP (17)."""

from __future__ import annotations

import numpy as np
import pytest

from planar_biped.bench import exact_qp
from planar_biped.config import ControlConfig
from planar_biped.control import AccelerationQP, AdaptiveController, QPStatus
from planar_biped.errors import ParameterError
from planar_biped.model import State
from planar_biped.reference import load_family
from planar_biped.robots import BIPED7_FAMILY


@pytest.fixture(scope="module")
def family(biped):
    return load_family(BIPED7_FAMILY, biped)


@pytest.mark.parametrize("n", [1, 2])
def test_qp_matches_exact_solution_and_kkt(n, rng):
    qp = AccelerationQP(n, 18)
    checked = 0
    for _ in range(60):
        C = rng.normal(size=(18, n))
        d = rng.uniform(0.2, 2.0, 18)  # x = 0 is feasible
        x_ref = rng.normal(0.0, 3.0, n)
        result = qp.solve(x_ref, C, d)
        assert result.status == QPStatus.SOLVED
        exact = exact_qp(x_ref, C, d)
        np.testing.assert_allclose(result.x, exact, atol=1e-7)
        kkt = qp.kkt_residual(result.x, x_ref, C, d)
        assert kkt["stationarity"] < 1e-7 and kkt["primal"] < 1e-8
        assert kkt["dual_sign"] < 1e-8 and kkt["complementarity"] < 1e-7
        checked += bool(np.any(C @ exact > d - 1e-9))
    assert checked > 10  # many of the draws had active constraints


def test_infeasible_qp_returns_least_violating_point():
    qp = AccelerationQP(1, 2)
    # x <= -1 and -x <= -1 (x >= 1): infeasible; the least-violating x is 0.
    result = qp.solve(np.array([3.0]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert result.status == QPStatus.RELAXED
    assert result.x[0] == pytest.approx(0.0, abs=1e-5)
    assert result.violation == pytest.approx(1.0, abs=1e-5)


def test_unconstrained_qp_gives_the_regulation_exactly(biped, family):
    ctrl = AdaptiveController(biped, family, "both")
    ctrl.p = np.array([family.p1_star + 0.01, 0.05])
    ctrl.dp = np.array([0.02, 1.1])
    qd, J, _ = family.evaluate(ctrl.p, ctrl.dp)
    ctrl.torque(0.0, State("left", 0.0, qd, J @ ctrl.dp))  # on the reference: a gentle, feasible tick
    cfg = ControlConfig()
    expected = np.array([-cfg.k1 * 0.01 - cfg.k2 * 0.02, -cfg.k3 * 0.1])
    assert ctrl.info().qp_status == QPStatus.SOLVED
    np.testing.assert_allclose(ctrl.ddp, expected, atol=1e-9)


def test_computed_torque_gives_the_commanded_acceleration(biped, family):
    """(13) inverts the reduced model: the simulated acceleration equals v of (14)."""
    ctrl = AdaptiveController(biped, family, "none", ControlConfig(zoh_midpoint=False))
    q, dq = family.initial_state()
    q = q + np.array([0.01, -0.02, 0.015, 0.0, 0.01])
    state = State("left", 0.0, q, dq)
    u = ctrl.torque(0.0, state)
    qd, J, n = family.evaluate(ctrl.p, ctrl.dp)
    v = n - ctrl.kp * (q - qd) - ctrl.kd * (dq - J @ ctrl.dp)
    np.testing.assert_allclose(biped.stance["left"].forward_dynamics(q, dq, u), v, atol=1e-8)


def test_strategy_none_is_pure_tracking(biped, family):
    ctrl = AdaptiveController(biped, family, "none")
    ctrl.p = np.array([family.p1_star + 0.03, 0.1])
    ctrl.dp = np.array([0.5, 1.5])
    q, dq = family.initial_state()
    ctrl.torque(0.0, State("left", 0.0, q, dq))
    np.testing.assert_array_equal(ctrl.ddp, 0.0)


def test_bad_input(biped, family):
    with pytest.raises(ParameterError, match="unknown strategy"):
        AdaptiveController(biped, family, "sideways")
    ctrl = AdaptiveController(biped, family, "both")
    with pytest.raises(ParameterError, match="outside the family's domain"):
        ctrl.set_reference(0.9)
    with pytest.raises(ParameterError):
        ctrl.set_reference(float("nan"))


def test_a_feasible_reference_is_the_exact_solution_without_calling_proxsuite(rng):
    """The skip is exact: min ||x - x_ref|| over a convex set containing x_ref is x_ref."""
    qp = AccelerationQP(2, 18)
    for _ in range(30):
        C = rng.normal(size=(18, 2))
        x_ref = rng.normal(0.0, 0.1, 2)
        d = C @ x_ref + rng.uniform(0.0, 1.0, 18)  # x_ref inside, some rows nearly active
        result = qp.solve(x_ref, C, d)
        assert result.status == QPStatus.SOLVED and result.iterations == 0
        np.testing.assert_array_equal(result.x, x_ref)
        np.testing.assert_allclose(exact_qp(x_ref, C, d), x_ref, atol=1e-12)
        assert qp.kkt_residual(result.x, x_ref, C, d)["stationarity"] == 0.0


def test_the_fallback_is_finite_even_when_the_slack_qp_fails():
    """A slack QP that cannot converge (one iteration allowed) is retried cold, then falls back to x_ref."""
    qp = AccelerationQP(1, 2)
    qp.slack.settings.max_iter = 1
    C, d = np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])  # infeasible
    result = qp.solve(np.array([3.0]), C, d)
    assert result.status == QPStatus.RELAXED and not result.converged
    assert np.all(np.isfinite(result.x)) and result.x[0] == 3.0
    assert result.violation == pytest.approx(4.0)


def test_on_impact_restarts_the_virtual_time_and_keeps_p1_and_the_rates(biped, family):
    """At a touchdown p2 restarts at 0; p1 and p_dot carry on, advanced over the held p_ddot."""
    ctrl = AdaptiveController(biped, family, "both")
    p, dp, ddp, t0 = np.array([family.p1_star + 0.01, 0.37]), np.array([0.02, 1.1]), np.array([0.5, -2.0]), 0.8
    ctrl.reset(p, dp, t=t0)
    ctrl.ddp = ddp
    h = 3e-4  # the impact falls inside the hold interval
    ctrl.on_impact(t0 + h, State("right", 0.4, *family.initial_state()))
    np.testing.assert_allclose(ctrl.p, [p[0] + h * dp[0] + 0.5 * h * h * ddp[0], 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(ctrl.dp, dp + h * ddp, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ctrl.ddp, ddp)  # held until the next tick decides again
    assert ctrl.t == t0 + h


def test_parallel_rows_are_not_mistaken_for_infeasibility():
    """Rows x >= 0.99999988 and x >= 1 are feasible, solution 1 (ProxSuite alone reports them infeasible)."""
    qp = AccelerationQP(1, 3)
    C, d = np.array([[-1.0], [-1.0], [1.0]]), np.array([-0.99999988, -1.0, 5.0])
    result = qp.solve(np.array([0.0]), C, d)
    assert result.status == QPStatus.SOLVED
    np.testing.assert_allclose(result.x, [1.0], atol=1e-8)


def test_merging_parallel_rows_keeps_the_feasible_set(rng):
    from planar_biped.control.qp import merge_parallel_rows

    C = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, -1.0], [0.0, -3.0], [1.0, 1.0], [0.0, 0.0]])
    d = np.array([1.0, 1.0, 0.5, 0.3, 4.0, 1.0])
    Cm, dm, source = merge_parallel_rows(C, d)
    assert list(source[:3]) == [1, 3, 4] and np.all(source[3:] == -1)  # the tightest of each group
    assert Cm.shape == C.shape and np.sum(np.any(Cm != 0, axis=1)) == 3  # x1 <= .5, x2 >= -.1, x1 + x2 <= 4
    for x in rng.uniform(-2.0, 2.0, (500, 2)):
        assert np.all(C @ x <= d) == np.all(Cm @ x <= dm)
