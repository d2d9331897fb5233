"""Edges of the controller and its QP: the Pinocchio path, custom families, domain bounds, exact skips.

The expected values come from the closed forms of (14) and (16) with the configuration's
gains, from the stance model's own forward dynamics (Pinocchio), or from hand-built QPs
whose solutions are known; never from the controller's own numbers.
"""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

from planar_biped.bench import exact_qp
from planar_biped.config import ControlConfig
from planar_biped.control import AccelerationQP, AdaptiveController, QPStatus
from planar_biped.control.qp import merge_parallel_rows
from planar_biped.errors import ParameterError
from planar_biped.model import State
from planar_biped.reference import load_family
from planar_biped.reference.protocol import ReferenceFamily
from planar_biped.robots import BIPED7_FAMILY

#: The law evaluated at the start of the hold interval, so (14) holds at the state given.
START = ControlConfig(zoh_midpoint=False)
#: A constant shift of every joint's reference [rad]: makes a family that is not the built-in one.
OFFSET = np.array([0.02, -0.01, 0.015, -0.005, 0.01])


@pytest.fixture(scope="module")
def family(biped):
    """The robot's built-in polynomial family (12)."""
    return load_family(BIPED7_FAMILY, biped)


class OffsetFamily:
    """A ``ReferenceFamily`` that is not a ``Family``: the built-in references shifted by ``OFFSET``.

    The controller cannot evaluate it inside its compiled call and must use ``evaluate``.
    """

    def __init__(self, base):
        self.base = base
        self.p1_star, self.T_star, self.domain = base.p1_star, base.T_star, base.domain

    def evaluate(self, p, dp):
        qd, J, n = self.base.evaluate(p, dp)
        return qd + OFFSET, J, n

    def initial_state(self):
        q, dq = self.base.initial_state()
        return q + OFFSET, dq

    def positions_along(self, p):
        return self.base.positions_along(p) + OFFSET


def _regulation(config: ControlConfig, p1: float, p1_ref: float, dp: np.ndarray) -> np.ndarray:
    """(16) in closed form: p1_ddot = -k1 (p1 - p1_ref) - k2 p1_dot, p2_ddot = -k3 (p2_dot - 1)."""
    return np.array([-config.k1 * (p1 - p1_ref) - config.k2 * dp[0], -config.k3 * (dp[1] - 1.0)])


def _commanded_acceleration(config, fam, p, dp, ddp, q, dq):
    """(14) in closed form (K = omega_n^2, Lambda = 2 omega_n): J p_ddot + n - K e - Lambda e_dot, e = q1 - q1d."""
    qd, J, n = fam.evaluate(p, dp)
    kp, kd = config.omega_n**2, 2.0 * config.omega_n
    return J @ ddp + n - kp * (q - qd) - kd * (dq - J @ dp)


@pytest.mark.parametrize(("kind", "compiled"), [("builtin", True), ("builtin", False), ("custom", True),
                                                ("custom", False)])
@pytest.mark.parametrize("side", ["left", "right"])
def test_a_tick_gives_the_commanded_acceleration_of_any_family(biped, family, kind, compiled, side):
    """Law at the tick's start: the stance dynamics under u accelerate exactly as (14) says.

    With q1d(p) from the tracked family (its own ``evaluate`` for a custom one, which the
    compiled call cannot evaluate), p_ddot the regulation (16) (a gentle tick on which no
    row of (15) is active) and the gains from the configuration, (13) must give
    q1_ddot = J p_ddot + n - K (q1 - q1d) - Lambda (q1_dot - J p_dot); the tick's log shows
    that p, p_dot and p_ddot.
    """
    fam = family if kind == "builtin" else OffsetFamily(family)
    assert isinstance(fam, ReferenceFamily)
    ctrl = AdaptiveController(biped, fam, "both", START, compiled=compiled)
    assert ctrl.compiled == (compiled and kind == "builtin")
    p, dp = np.array([fam.p1_star + 0.01, 0.05]), np.array([0.02, 1.1])
    ctrl.reset(p, dp)
    qd, J, n = fam.evaluate(p, dp)
    q = qd + np.array([0.004, -0.003, 0.002, 0.0, -0.002])
    dq = J @ dp + np.array([0.01, 0.0, -0.02, 0.01, 0.0])
    u = ctrl.torque(0.0, State(side, 0.0, q, dq))
    ddp = _regulation(START, p[0], fam.p1_star, dp)
    info = ctrl.info()
    assert info.qp_status == QPStatus.SOLVED and ctrl.qp.pristine  # the exact skip
    np.testing.assert_allclose(ctrl.ddp, ddp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(info.p, p, rtol=0, atol=0)
    np.testing.assert_allclose(info.dp, dp, rtol=0, atol=0)
    np.testing.assert_allclose(info.ddp, ddp, rtol=0, atol=1e-12)
    assert u.shape == (5,) and info.commanded.shape == (biped.stance[side].nj + 3,)
    v = _commanded_acceleration(START, fam, p, dp, ddp, q, dq)
    np.testing.assert_allclose(biped.stance[side].forward_dynamics(q, dq, u), v, rtol=0, atol=1e-7)


#: A tick on which the regulation (16) violates a row of (15), so ProxSuite chooses p_ddot.
P_HARD, DP_HARD = (-0.02, 0.1), (-0.01, 0.95)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("strategy", ["p1", "p2", "both"])
def test_a_tick_the_qp_decides_projects_the_regulation_and_commands_its_choice(biped, family, strategy, compiled):
    """With ``qp_recorder`` set a tick logs its (x_ref, C, d); the p_ddot it takes is that QP's exact solution.

    x_ref is the regulation (16) of the free components, the fixed one keeps its regulation;
    the free ones are the projection of x_ref onto C x <= d (an active-set enumeration,
    ``bench.exact_qp``), and the torques are those of (13) at the p_ddot chosen, not at the
    regulation (the stance dynamics' acceleration is (14)'s at that p_ddot).
    """
    free = {"p1": [0], "p2": [1], "both": [0, 1]}[strategy]
    ctrl = AdaptiveController(biped, family, strategy, START, compiled=compiled)
    p = np.array([family.p1_star + P_HARD[0], P_HARD[1]])
    dp = np.array(DP_HARD)
    ctrl.reset(p, dp)
    ctrl.qp_recorder = []
    qd, J, _ = family.evaluate(p, dp)
    u = ctrl.torque(0.0, State("left", 0.0, qd, J @ dp))
    assert len(ctrl.qp_recorder) == 1
    x_ref, C, d = ctrl.qp_recorder[0]
    regulation = _regulation(START, p[0], family.p1_star, dp)
    np.testing.assert_allclose(x_ref, regulation[free], rtol=0, atol=1e-12)
    assert C.shape == (len(d), len(free)) and len(d) > 3  # (15)'s rows and the domain and pace barriers
    assert not np.all(C @ x_ref <= d)  # the regulation violates a row: ProxSuite decides
    assert ctrl.info().qp_status == QPStatus.SOLVED and not ctrl.qp.pristine
    ddp = ctrl.ddp
    np.testing.assert_allclose(ddp[free], exact_qp(x_ref, C, d), rtol=0, atol=1e-6)
    fixed = [i for i in (0, 1) if i not in free]
    np.testing.assert_array_equal(ddp[fixed], regulation[fixed])
    np.testing.assert_array_equal(ctrl.info().ddp, ddp)
    v = _commanded_acceleration(START, family, p, dp, ddp, qd, J @ dp)
    np.testing.assert_allclose(biped.stance["left"].forward_dynamics(qd, J @ dp, u), v, rtol=0, atol=1e-7)


def test_the_domain_bounds_themselves_are_accepted(biped, family):
    """p1 and its reference may sit exactly on either end of ``p1_domain`` (a closed interval)."""
    ctrl = AdaptiveController(biped, family, "both")
    lo, hi = ctrl.config.p1_domain
    p2, dp = 0.123, np.array([0.04, 0.9])
    ctrl.reset(np.array([family.p1_star, p2]), dp)
    for bound in (lo, hi):
        ctrl.set_reference(bound)
        assert ctrl.p1_ref == bound
        ctrl.set_p1(bound)
        np.testing.assert_array_equal(ctrl.p, [bound, p2])  # only p1 switches
        np.testing.assert_array_equal(ctrl.dp, dp)
    assert ctrl.p1_ref == hi


def test_set_p1_switches_the_step_length_the_next_tick_regulates(biped, family):
    """After the instantaneous switch (5.2) the regulation (16) acts on the new p1."""
    ctrl = AdaptiveController(biped, family, "both")
    ctrl.set_p1(0.5)
    assert ctrl.p[0] == 0.5
    cfg = ctrl.config
    assert ctrl.regulation() == pytest.approx((-cfg.k1 * (0.5 - family.p1_star), 0.0), abs=1e-12)


@pytest.mark.parametrize(("method", "name"), [("set_p1", "p1"), ("set_reference", "p1 reference")])
@pytest.mark.parametrize("value", [0.9, 0.1])
def test_an_out_of_domain_value_is_refused_naming_the_parameter(biped, family, method, name, value):
    """The error names the parameter that was set and states its value; nothing changes."""
    ctrl = AdaptiveController(biped, family, "both")
    before = (ctrl.p.copy(), ctrl.p1_ref)
    with pytest.raises(ParameterError, match=rf"^{name} = {value} m is outside"):
        getattr(ctrl, method)(value)
    np.testing.assert_array_equal(ctrl.p, before[0])
    assert ctrl.p1_ref == before[1]


def test_a_reference_on_a_row_boundary_is_the_solution_without_proxsuite():
    """x_ref with C x_ref = d on one row is feasible: the exact skip returns it, ProxSuite never runs."""
    qp = AccelerationQP(2, 3)
    C = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    x_ref = np.array([1.0, 0.5])
    d = np.array([1.0, 2.0, 1.5])  # rows 0 and 2 exactly active
    result = qp.solve(x_ref, C, d)
    assert result.status == QPStatus.SOLVED and result.iterations == 0 and result.violation == 0.0
    np.testing.assert_array_equal(result.x, x_ref)
    assert qp.pristine


def test_kkt_primal_residual_is_zero_inside_the_feasible_set():
    """The primal residual is max(C x - d)_+: exactly 0, not negative, when every row is slack."""
    qp = AccelerationQP(1, 2)
    C, d = np.array([[1.0], [-1.0]]), np.array([2.0, 3.0])  # -3 <= x <= 2
    x_ref = np.array([0.5])
    result = qp.solve(x_ref, C, d)
    kkt = qp.kkt_residual(result.x, x_ref, C, d)
    assert kkt["primal"] == 0.0
    assert kkt["stationarity"] == 0.0 and kkt["dual_sign"] == 0.0 and kkt["complementarity"] == 0.0


def test_the_controller_domain_must_lie_inside_the_family(biped, family):
    """``p1_domain`` may equal the family's own domain (to round-off) but not leave it on either side."""
    (f_lo, f_hi), _ = family.domain
    AdaptiveController(biped, family, "both", ControlConfig(p1_domain=(f_lo, f_hi)))
    AdaptiveController(biped, family, "both", ControlConfig(p1_domain=(f_lo - 1e-13, f_hi + 1e-13)))
    for domain in ((f_lo - 0.01, f_hi), (f_lo, f_hi + 0.01)):
        with pytest.raises(ParameterError, match=r"^p1_domain \(.*\) must lie inside the family's \[0\.3, 0\.65\] m"):
            AdaptiveController(biped, family, "both", ControlConfig(p1_domain=domain))


@pytest.mark.parametrize("strategy", ["sideways", "P1", ""])
def test_an_unknown_strategy_is_refused_listing_the_choices(biped, family, strategy):
    """The error quotes the strategy given and lists the four that exist."""
    with pytest.raises(ParameterError, match=rf"^unknown strategy '{strategy}': choose one of none, p1, p2, both$"):
        AdaptiveController(biped, family, strategy)


def test_the_parameters_are_shown_as_read_only_copies(biped, family):
    """``ctrl.p[0] = x`` fails loudly; whole vectors assign; a shown copy does not follow later changes."""
    ctrl = AdaptiveController(biped, family, "both")
    for name in ("p", "dp", "ddp"):
        shown = getattr(ctrl, name)
        with pytest.raises(ValueError, match="read-only"):
            shown[0] = 0.5
        setattr(ctrl, name, (0.4, 0.2))
        np.testing.assert_array_equal(getattr(ctrl, name), [0.4, 0.2])
        assert not np.array_equal(shown, [0.4, 0.2])


def test_reset_starts_on_the_preferred_motion(biped, family):
    """Without arguments: p = (p1*, 0), p_dot = (0, 1), p_ddot = 0 at t = 0, and a log of that state."""
    ctrl = AdaptiveController(biped, family, "both")
    ctrl.reset(np.array([0.5, 0.2]), np.array([0.1, 0.8]), t=1.5)
    ctrl.ddp = (1.0, 2.0)
    assert ctrl.t == 1.5
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.p, [family.p1_star, 0.0])
    np.testing.assert_array_equal(ctrl.dp, [0.0, 1.0])
    np.testing.assert_array_equal(ctrl.ddp, [0.0, 0.0])
    assert ctrl.t == 0.0 and ctrl.p1_ref == family.p1_star
    info = ctrl.info()
    assert info.p == (family.p1_star, 0.0) and info.dp == (0.0, 1.0) and info.ddp == (0.0, 0.0)
    assert info.qp_status == QPStatus.NONE
    np.testing.assert_array_equal(info.commanded, np.zeros(biped.stance["left"].nj + 3))
    ctrl.reset(np.array([0.5, 0.2]), np.array([0.1, 0.8]), t=2.5)
    assert ctrl.info().p == (0.5, 0.2) and ctrl.info().dp == (0.1, 0.8) and ctrl.t == 2.5


def test_a_skipped_solve_returns_its_own_copy_of_the_reference():
    """The skip's x is a copy: changing x_ref afterwards leaves the solution alone."""
    qp = AccelerationQP(1, 1)
    x_ref = np.array([0.25])
    result = qp.solve(x_ref, np.array([[1.0]]), np.array([1.0]))
    x_ref[0] = 9.0
    assert result.x[0] == 0.25


@pytest.mark.parametrize("compiled", [True, False])
def test_strategy_none_tracks_the_nominal_course_without_a_qp(biped, family, compiled):
    """'none': no QP, p_ddot = 0 (logged as such, status NONE) and (13) commands (14) at p_ddot = 0."""
    ctrl = AdaptiveController(biped, family, "none", START, compiled=compiled)
    assert ctrl.qp is None
    p, dp = np.array([family.p1_star + 0.03, 0.1]), np.array([0.5, 1.5])
    ctrl.reset(p, dp)
    ctrl.qp_recorder = []
    qd, J, _ = family.evaluate(p, dp)
    q, dq = qd + 0.003, J @ dp - 0.01
    u = ctrl.torque(0.0, State("right", 0.0, q, dq))
    info = ctrl.info()
    assert info.qp_status == QPStatus.NONE and info.ddp == (0.0, 0.0) and ctrl.qp_recorder == []
    np.testing.assert_array_equal(ctrl.ddp, [0.0, 0.0])
    v = _commanded_acceleration(START, family, p, dp, np.zeros(2), q, dq)
    np.testing.assert_allclose(biped.stance["right"].forward_dynamics(q, dq, u), v, rtol=0, atol=1e-7)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_least_violating_point_keeps_the_other_components_at_the_reference(n):
    """Infeasible x1 <= -1, x1 >= 1: the slack QP's minimiser in closed form.

    min (x1 + 1)^2 + (x1 - 1)^2 (both rows violated) + eps |x - x_ref|^2 gives
    x1 = eps x_ref1 / (2 + eps) and every other component at its reference, which only the
    regularisation reaches (three components are beyond the exact polish: ProxSuite's own
    answer, to its tolerance).
    """
    eps = AccelerationQP.SLACK_REG
    qp = AccelerationQP(n, 2)
    x_ref = np.array([3.0, 2.0, -1.0][:n])
    C = np.zeros((2, n))
    C[:, 0] = (1.0, -1.0)
    result = qp.solve(x_ref, C, np.array([-1.0, -1.0]))
    assert result.status == QPStatus.RELAXED and result.converged
    x1 = eps * x_ref[0] / (2.0 + eps)
    np.testing.assert_allclose(result.x, [x1, *x_ref[1:]], rtol=0, atol=1e-12 if n < 3 else 1e-7)
    assert result.violation == pytest.approx(1.0 + x1, rel=0, abs=1e-9)


@pytest.mark.parametrize("strategy", ["none", "both"])
def test_a_restored_controller_continues_from_the_snapshot(biped, family, strategy):
    """``restore(snapshot())`` brings back p, its rates, the time, the reference and the last tick's log.

    For 'both' the QP's history comes back too: a twin restored after a tick that reached
    ProxSuite decides the next tick exactly as the original.
    """
    ctrl = AdaptiveController(biped, family, strategy, START)
    p = np.array([family.p1_star + P_HARD[0], P_HARD[1]])
    dp = np.array(DP_HARD)
    ctrl.reset(p, dp, t=0.25)
    ctrl.set_reference(0.45)
    qd, J, _ = family.evaluate(p, dp)
    state = State("left", 0.25, qd, J @ dp)
    ctrl.torque(0.25, state)
    assert (ctrl.qp is None) == (strategy == "none")
    twin = AdaptiveController(biped, family, strategy, START)
    twin.restore(ctrl.snapshot())
    for name in ("p", "dp", "ddp"):
        np.testing.assert_array_equal(getattr(twin, name), getattr(ctrl, name))
    assert (twin.t, twin.p1_ref) == (ctrl.t, 0.45)
    a, b = twin.info(), ctrl.info()
    assert (a.p, a.dp, a.ddp, a.qp_status) == (b.p, b.dp, b.ddp, b.qp_status)
    np.testing.assert_array_equal(a.commanded, b.commanded)
    if strategy == "both":
        assert not twin.qp.pristine and len(twin.qp.snapshot()) == 1  # the tick that reached ProxSuite
    later = State("left", 0.251, qd + 0.001, J @ dp)
    np.testing.assert_array_equal(twin.torque(0.251, later), ctrl.torque(0.251, later))
    np.testing.assert_array_equal(twin.ddp, ctrl.ddp)


def test_the_multipliers_of_merged_parallel_rows_satisfy_the_kkt_conditions():
    """Rows x >= 0.99999988, x >= 1, x <= 5 from x_ref = 0 (solved by merging the parallel rows).

    The solution x = 1 is held by the row x >= 1 alone, with multiplier 1 (stationarity
    x - x_ref - z = 0); the multipliers reported for the original rows must satisfy all KKT
    conditions.
    """
    qp = AccelerationQP(1, 3)
    C, d = np.array([[-1.0], [-1.0], [1.0]]), np.array([-0.99999988, -1.0, 5.0])
    x_ref = np.array([0.0])
    result = qp.solve(x_ref, C, d)
    np.testing.assert_allclose(result.x, [1.0], atol=1e-8)
    kkt = qp.kkt_residual(result.x, x_ref, C, d)
    assert kkt["stationarity"] < 1e-7 and kkt["primal"] < 1e-8
    assert kkt["dual_sign"] < 1e-8 and kkt["complementarity"] < 1e-7


def test_the_builtin_family_takes_the_compiled_tick_by_default(biped, family):
    """Without ``compiled=...`` a ``Family`` is tracked through the compiled call; a custom family cannot be."""
    assert AdaptiveController(biped, family, "both").compiled
    assert not AdaptiveController(biped, OffsetFamily(family), "both").compiled


def test_an_empty_p1_domain_is_refused_even_from_an_unvalidated_config(biped, family):
    """p1_domain = (0.4, 0.4) leaves the QP no room: refused, whatever object carries the settings.

    ``ControlConfig`` itself refuses it; a duck-typed configuration with the same fields
    (e.g. built by other code) must meet the controller's own check.
    """
    fields = {f.name: getattr(ControlConfig(), f.name) for f in dataclasses.fields(ControlConfig)}
    config = types.SimpleNamespace(**{**fields, "p1_domain": (0.4, 0.4)})
    with pytest.raises(ParameterError, match=r"^p1_domain \(0\.4, 0\.4\) must lie inside"):
        AdaptiveController(biped, family, "both", config)
    AdaptiveController(biped, family, "both", types.SimpleNamespace(**{**fields, "p1_domain": (0.4, 0.41)}))


def test_a_qp_proxsuite_solves_reports_its_iterations_and_the_projection():
    """x_ref = (2, 2) outside x1 + x2 <= 1: the projection is (0.5, 0.5), found by ProxSuite in >= 1 iteration."""
    qp = AccelerationQP(2, 2)
    C, d = np.array([[1.0, 1.0], [-1.0, 0.0]]), np.array([1.0, 5.0])
    result = qp.solve(np.array([2.0, 2.0]), C, d)
    assert result.status == QPStatus.SOLVED and not qp.pristine
    np.testing.assert_allclose(result.x, [0.5, 0.5], rtol=0, atol=1e-7)
    assert isinstance(result.iterations, int) and result.iterations >= 1


def test_a_qp_solved_by_proxsuite_reports_no_violation():
    """x_ref = 2 against x <= 1: ProxSuite's answer x = 1 is feasible, so the result's violation is exactly 0."""
    qp = AccelerationQP(1, 1)
    result = qp.solve(np.array([2.0]), np.array([[1.0]]), np.array([1.0]))
    assert result.status is QPStatus.SOLVED and result.iterations > 0
    assert result.x[0] == pytest.approx(1.0, abs=1e-8) and result.violation == 0.0


def test_the_least_violating_point_is_exact_to_round_off():
    """Rows x <= -1 and x >= 1: the least-violating x minimises (x + 1)^2 + (1 - x)^2 + eps (x - x_ref)^2.

    Its closed form is x = (eps x_ref - 1 + 1) / (eps + 1 + 1). The answer is that closed form
    to the last bit, summed in the rows' order, whatever ProxSuite's round-off: it depends on
    the problem only, so identical runs give identical numbers.
    """
    eps, x_ref = AccelerationQP.SLACK_REG, 0.3
    result = AccelerationQP(1, 2).solve(np.array([x_ref]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert result.status is QPStatus.RELAXED and result.converged
    assert result.x[0] == (eps * x_ref + 1.0 * -1.0 + -1.0 * -1.0) / (eps + 1.0 * 1.0 + -1.0 * -1.0)
    assert abs(result.x[0] - eps * x_ref / (2.0 + eps)) <= 1e-15


def test_the_p1_domain_may_reach_the_familys_ends_within_1e_12_m(biped, family):
    """``p1_domain`` must lie inside the family's domain, up to 1e-12 m of round-off on either end, not more."""
    (f_lo, f_hi), _ = family.domain
    edge = ControlConfig(p1_domain=(f_lo - 1e-12, f_hi + 1e-12))
    assert AdaptiveController(biped, family, "both", edge).config.p1_domain == (f_lo - 1e-12, f_hi + 1e-12)
    for beyond in ((f_lo - 2e-12, f_hi), (f_lo, f_hi + 2e-12)):
        with pytest.raises(ParameterError, match="must lie inside the family's"):
            AdaptiveController(biped, family, "both", ControlConfig(p1_domain=beyond))


def test_proxsuites_answers_are_complementary_not_just_feasible():
    """On 200 seeded random QPs (17) that ProxSuite solves, x sits on its active rows: |z (C x - d)| < 1e-7.

    Primal and dual residuals alone let x stop slightly inside an active row (seen: 1.6e-4
    here); the duality-gap test in ``AccelerationQP``'s settings closes it (worst 1.6e-9).
    """
    rng = np.random.default_rng(1)
    solved = 0
    for _ in range(200):
        C, d, x_ref = rng.normal(size=(4, 2)), rng.uniform(-1.0, 1.0, 4), 3.0 * rng.normal(size=2)
        qp = AccelerationQP(2, 4)
        result = qp.solve(x_ref, C, d)
        if result.status is not QPStatus.SOLVED or result.iterations == 0:
            continue
        solved += 1
        assert qp.kkt_residual(result.x, x_ref, C, d)["complementarity"] < 1e-7
    assert solved > 50


def test_solving_prints_nothing(capfd):
    """ProxSuite runs silent: a solved and an infeasible QP write nothing (a control loop solves 1000 a second)."""
    qp = AccelerationQP(1, 2)
    qp.solve(np.array([2.0]), np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]))
    qp.solve(np.array([0.3]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert capfd.readouterr() == ("", "")


def test_the_controller_adapts_both_parameters_unless_told_otherwise(biped, family):
    """``AdaptiveController(biped, family)`` is the paper's full strategy: p1 and p2 both free."""
    ctrl = AdaptiveController(biped, family)
    assert ctrl.strategy == "both" and ctrl.free == (0, 1)
    assert ctrl.biped is biped and ctrl.family is family


def test_a_relaxed_result_counts_its_iterations_and_measures_a_small_violation():
    """Rows x <= -0.1 and x >= 0.1: the least-violating x is eps x_ref / (2 + eps), violating by 0.1 + x.

    A violation below 1 shows the worst row's excess is reported as it is, not clipped to a floor.
    """
    eps, x_ref = AccelerationQP.SLACK_REG, 0.3
    result = AccelerationQP(1, 2).solve(np.array([x_ref]), np.array([[1.0], [-1.0]]), np.array([-0.1, -0.1]))
    x = eps * x_ref / (2.0 + eps)
    assert result.status is QPStatus.RELAXED and result.converged
    assert isinstance(result.iterations, int) and result.iterations >= 1
    assert result.x[0] == pytest.approx(x, rel=0, abs=1e-15)
    assert result.violation == pytest.approx(0.1 + x, rel=0, abs=1e-12)


def test_a_repeated_infeasible_qp_is_warm_started_from_the_last_answer():
    """The slack QP, solved again on the same rows, starts at its last answer: fewer iterations, the same x.

    A cold start is kept for the case the warm one fails (a non-finite or unsolved answer).
    """
    qp = AccelerationQP(1, 2)
    problem = (np.array([0.3]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    first, second = qp.solve(*problem), qp.solve(*problem)
    assert first.status is second.status is QPStatus.RELAXED
    assert second.iterations < first.iterations
    np.testing.assert_array_equal(second.x, first.x)


def test_a_repeated_feasible_qp_is_warm_started_from_the_last_answer():
    """Solved again, (17) starts at its last answer: one iteration instead of a cold start's several."""
    qp = AccelerationQP(2, 3)
    problem = (np.array([2.0, 2.0]), np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), np.array([1.0, 1.0, 1.5]))
    first, second = qp.solve(*problem), qp.solve(*problem)
    assert first.status is second.status is QPStatus.SOLVED
    assert second.iterations < first.iterations
    np.testing.assert_allclose(second.x, [0.75, 0.75], rtol=0, atol=1e-9)


@pytest.mark.parametrize(("C", "d", "multipliers"), [
    ([[-2.0], [-1.0], [1.0]], [-2.0, -0.99999988, 5.0], [0.5, 0.0, 0.0]),  # the first row kept, of norm 2
    ([[-1.0], [-1.0], [1.0]], [-0.99999988, -1.0, 5.0], [0.0, 1.0, 0.0]),  # the second row kept
])
def test_merged_parallel_rows_give_multipliers_of_the_original_rows(C, d, multipliers):
    """The row x >= 1 twice (ProxSuite alone calls it infeasible): solved on merged rows, with KKT on the original ones.

    The kept row's multiplier is the merged row's over the kept row's norm (z c = z' c / |c|),
    whichever row of the group is kept; the others get none.
    """
    qp = AccelerationQP(1, 3)
    C, d, x_ref = np.array(C), np.array(d), np.array([0.0])
    result = qp.solve(x_ref, C, d)
    assert result.status is QPStatus.SOLVED and result.x[0] == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(qp._multipliers, multipliers, rtol=0, atol=1e-8)
    assert max(qp.kkt_residual(result.x, x_ref, C, d).values()) < 1e-8


def test_a_solved_status_with_a_non_finite_answer_is_not_accepted():
    """ProxSuite's status is not trusted alone: a 'solved' NaN is refused, a finite answer is taken with its count."""
    import proxsuite

    qp = AccelerationQP(1, 1)
    info = types.SimpleNamespace(status=proxsuite.proxqp.PROXQP_SOLVED, pri_res=0.0, iter=3)
    qp.qp = types.SimpleNamespace(results=types.SimpleNamespace(info=info, x=np.array([np.nan])))
    assert qp._accepted() is None
    qp.qp.results.x = np.array([0.25])
    assert qp._accepted()[0] == 0.25 and qp._iterations == 3


def test_the_polish_from_a_far_start_settles_on_the_least_violating_point():
    """From x0 = 10 the violated rows change twice ({x <= -1, x <= 5}, {x <= -1}, {x <= -1, x >= 1}) before settling.

    The answer is the closed form of the last set, to the last bit, as from a start near it.
    """
    eps, x_ref = AccelerationQP.SLACK_REG, 0.3
    qp = AccelerationQP(1, 3)
    C, d = np.array([[1.0], [-1.0], [1.0]]), np.array([-1.0, -1.0, 5.0])
    x = (eps * x_ref + 1.0 * -1.0 + -1.0 * -1.0) / (eps + 1.0 * 1.0 + -1.0 * -1.0)
    assert qp._polish(np.array([10.0]), np.array([x_ref]), C, d)[0] == x
    assert qp._polish(np.array([x]), np.array([x_ref]), C, d)[0] == x


def test_short_rows_are_merged_and_scaled_to_unit_norm_and_a_zero_row_warns_nothing():
    """Rows shorter than 1 are parallel to their longer twins and come out of unit norm; a zero row is set aside.

    0.5 x1 <= 0.25 is x1 <= 0.5, the same direction as 2 x1 <= 2 (x1 <= 1): merged into x1 <= 0.5.
    0.1 x2 <= -0.02 is x2 <= -0.2 on its own. No division by a zero norm is attempted (no warning).
    """
    import warnings

    C = np.array([[0.5, 0.0], [2.0, 0.0], [0.0, 0.0], [0.0, 0.1]])
    d = np.array([0.25, 2.0, 1.0, -0.02])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Cm, dm, source = merge_parallel_rows(C, d)
    np.testing.assert_array_equal(source, [0, 3, -1, -1])
    np.testing.assert_allclose(Cm, [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(dm[:2], [0.5, -0.2], rtol=0, atol=1e-15)
    assert np.all(dm[2:] == dm.max()) and dm.max() >= 1e20  # "0 x <= INF": no constraint


def test_rows_whose_directions_differ_by_exactly_the_tolerance_are_not_parallel():
    """``tol`` is strict: unit rows (1, 0) and (1, 1e-12) differ by exactly 1e-12 and stay two rows."""
    C, d = np.array([[1.0, 0.0], [1.0, 1e-12]]), np.array([1.0, 2.0])
    assert np.linalg.norm(C[1]) == 1.0  # so the scaled rows differ by exactly tol
    np.testing.assert_array_equal(merge_parallel_rows(C, d, tol=1e-12)[2], [0, 1])
    np.testing.assert_array_equal(merge_parallel_rows(C, d, tol=1.5e-12)[2], [0, -1])


def test_a_second_infeasible_qp_is_solved_with_its_own_rows():
    """The slack QP is warm-started across ticks but must see each tick's rows and bounds.

    Three free components (so ``_polish``, which handles one or two, does not recompute
    the answer): two infeasible problems in turn on one ``AccelerationQP`` give each the
    answer a fresh one gives it alone. Unpolished, the components no row constrains are only as
    accurate as ProxSuite's tolerance over the slack problem's small regularisation weight
    (1e-9 / 1e-6: ~1e-3), so the tolerance here is 1e-2; stale rows or bounds move them by 1.
    """
    first = (np.zeros(3), np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]), np.array([-1.0, -1.0]))
    second = (np.ones(3), np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]), np.array([-3.0, -1.0]))
    qp = AccelerationQP(3, 2)
    assert qp.solve(*first).status is QPStatus.RELAXED
    again = qp.solve(*second)
    alone = AccelerationQP(3, 2).solve(*second)
    assert again.status is alone.status is QPStatus.RELAXED
    np.testing.assert_allclose(again.x, alone.x, atol=1e-2)
    # Rows x2 <= -3 and x2 >= 1: the least-violating x2 is -1 (up to the regulation's pull), x1, x3 stay at 1.
    np.testing.assert_allclose(again.x, [1.0, -1.0, 1.0], atol=1e-2)
