"""The push verdict and the rule that ends a push run, pinned down unit by unit.

Stub controllers expose exactly what ``PushMonitor`` reads (``p``, ``dp``, ``info()``), so each
rule of docs/protocols.md is tested on its own; the end-to-end tests check the same rules on
real runs. Tolerances come from the protocol's configuration, never from the code under test.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planar_biped.config import DEFAULT
from planar_biped.control import QPStatus, TickInfo
from planar_biped.experiments import COMPLIANCE_TOL, PhysicalMonitor, PushMonitor, is_nominal, load_setup, push_run
from planar_biped.model import STANCE_SIGN
from planar_biped.model.state import State
from planar_biped.sim import Touchdown
from planar_biped.sim.types import Event, PlantStep

PROTO = DEFAULT.push
P1_STAR = 0.42
PUSH_END = 1.0


@pytest.fixture(scope="module")
def biped():
    return load_setup()[0]


class StubController:
    """What the monitor reads of a controller: p, dp and this tick's TickInfo."""

    def __init__(self, p1: float = P1_STAR, pace: float = 1.0, status: int = QPStatus.SOLVED,
                 commanded: np.ndarray | None = None):
        self.p = np.array([p1, 0.1])
        self.dp = np.array([0.0, pace])
        self.status = status
        self.commanded = commanded

    def info(self) -> TickInfo:
        return TickInfo((self.p[0], self.p[1]), (0.0, self.dp[1]), (0.0, 0.0), self.status, self.commanded)


def standing_command(biped) -> np.ndarray:
    """A commanded [lambda; u'] well inside (11): the robot's weight on mid-foot, no torque."""
    weight = biped.mass * biped.gravity
    mid = 0.5 * (biped.foot.heel_x + biped.foot.toe_x)
    return np.concatenate([[0.0, weight, -mid * weight], np.zeros(5) * STANCE_SIGN])


def touchdown(t: float) -> Touchdown:
    return Touchdown(t, "left", P1_STAR)


# -- back at nominal: two-sided in p1 and in the pace -----------------------------------------
@pytest.mark.parametrize("offset", [-0.5, 0.5])
def test_nominal_within_the_tolerances_on_either_side(offset):
    assert is_nominal(P1_STAR + offset * PROTO.p1_tol, 1.0, P1_STAR, PROTO)
    assert is_nominal(P1_STAR, 1.0 + offset * PROTO.pace_tol, P1_STAR, PROTO)


@pytest.mark.parametrize("offset", [-1.5, 1.5])
def test_not_nominal_beyond_the_tolerances_on_either_side(offset):
    assert not is_nominal(P1_STAR + offset * PROTO.p1_tol, 1.0, P1_STAR, PROTO)
    assert not is_nominal(P1_STAR, 1.0 + offset * PROTO.pace_tol, P1_STAR, PROTO)
    assert not is_nominal(P1_STAR + offset * PROTO.p1_tol, 1.0 + offset * PROTO.pace_tol, P1_STAR, PROTO)


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_exactly_at_a_tolerance_is_not_nominal(sign):
    """The bounds are strict. Tolerances of 1/8 m and 1/4 make the offsets exact in binary."""
    proto = replace(PROTO, p1_tol=0.125, pace_tol=0.25)
    assert not is_nominal(0.5 + sign * 0.125, 1.0, 0.5, proto)
    assert not is_nominal(0.5, 1.0 + sign * 0.25, 0.5, proto)
    assert is_nominal(0.5 + sign * 0.1249, 1.0 + sign * 0.2499, 0.5, proto)


# -- when a run ends ----------------------------------------------------------------------------
def test_a_run_ends_at_exactly_the_second_consecutive_nominal_touchdown_after_the_push(biped):
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    ctrl = StubController(commanded=standing_command(biped))
    for t in (0.5, PUSH_END):  # before the push ends (and at its very end): they do not count
        monitor.on_touchdown(ctrl, touchdown(t), 1)
        assert monitor.steps_after == 0 and not monitor.stop(ctrl, t, 1)
    monitor.on_touchdown(ctrl, touchdown(1.2), 2)
    assert monitor.steps_after == 1 and not monitor.stop(ctrl, 1.2, 2)
    monitor.on_touchdown(ctrl, touchdown(1.6), 3)
    assert monitor.steps_after == 2 and monitor.stop(ctrl, 1.6, 3)
    assert monitor.reason is None  # ended because it recovered, not because it failed


def test_a_non_nominal_touchdown_restarts_the_count(biped):
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    nominal = StubController(commanded=standing_command(biped))
    off = StubController(p1=P1_STAR + 2 * PROTO.p1_tol, commanded=standing_command(biped))
    for k, ctrl in enumerate((nominal, off, nominal), start=1):
        monitor.on_touchdown(ctrl, touchdown(PUSH_END + 0.4 * k), k)
        assert not monitor.stop(ctrl, PUSH_END + 0.4 * k, k)
    monitor.on_touchdown(nominal, touchdown(PUSH_END + 1.6), 4)
    assert monitor.stop(nominal, PUSH_END + 1.6, 4) and monitor.streak == 2


def test_a_run_ends_at_the_step_limit_if_never_nominal(biped):
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    off = StubController(pace=1.0 + 2 * PROTO.pace_tol, commanded=standing_command(biped))
    for k in range(1, PROTO.max_steps_after):
        monitor.on_touchdown(off, touchdown(PUSH_END + 0.4 * k), k)
        assert not monitor.stop(off, PUSH_END + 0.4 * k, k)
    monitor.on_touchdown(off, touchdown(PUSH_END + 0.4 * PROTO.max_steps_after), PROTO.max_steps_after)
    assert monitor.stop(off, 9.9, PROTO.max_steps_after) and monitor.steps_after == PROTO.max_steps_after
    assert monitor.reason is None  # the run ends; push_run then reports "not back to nominal"


# -- what fails a run ---------------------------------------------------------------------------
def test_a_relaxed_qp_ends_the_run_with_its_own_reason(biped):
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    assert monitor.stop(StubController(status=QPStatus.RELAXED, commanded=standing_command(biped)), 1.1, 2)
    # A command inside (11) breaks it by nothing: the excess is clipped at 0, never at more.
    assert monitor.reason == "QP (17) infeasible at t=1.100 s: the least-violating p_ddot breaks (11) by 0"


def test_a_commanded_violation_ends_the_run_with_its_own_reason(biped):
    G, g = biped.constraint_rows_rnea(0.0)
    command = standing_command(biped)
    row = 12  # unilaterality: -f_n <= -f_min
    for excess, fails in ((0.5 * COMPLIANCE_TOL, False), (2.0 * COMPLIANCE_TOL, True)):
        c = command.copy()
        c[1] = DEFAULT.contact.min_normal_force - excess  # f_n just below its bound
        c[2] = -0.5 * (biped.foot.heel_x + biped.foot.toe_x) * c[1]  # the CoP stays mid-foot
        assert G[row] @ c - g[row] == pytest.approx(excess)
        monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
        assert monitor.stop(StubController(commanded=c), 1.1, 2) is fails
        assert (monitor.reason is not None) is fails
    assert monitor.reason.startswith("commanded u/wrench violate (11)")
    # Exactly at the round-off tolerance is still compliant (min_normal_force is 0: exact in floats).
    c = command.copy()
    c[1], c[2] = DEFAULT.contact.min_normal_force - COMPLIANCE_TOL, 0.0
    assert np.max(G @ c - g) == COMPLIANCE_TOL
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    assert not monitor.stop(StubController(commanded=c), 1.1, 2) and monitor.reason is None


def test_a_relaxed_qp_is_reported_before_the_violation_it_leads_to(biped):
    bad = standing_command(biped)
    bad[1] = -1.0  # pulling on the ground
    monitor = PushMonitor(biped, P1_STAR, PROTO, PUSH_END)
    assert monitor.stop(StubController(status=QPStatus.RELAXED, commanded=bad), 1.1, 2)
    assert monitor.reason.startswith("QP (17) infeasible") and "breaks (11) by" in monitor.reason


# -- the physical verdict: what the simulated robot did ---------------------------------------
CRITERIA = DEFAULT.physical
T_STAR = 0.5  # [s]: step gaps of exactly representable lengths


def upright(pitch: float = 0.0) -> State:
    """A state whose trunk leans ``pitch`` [rad] forward (the stance ankle carries it)."""
    return State("left", 0.0, np.array([-pitch, 0.0, 0.0, 0.0, 0.0]), np.zeros(5))


def simulated(biped) -> np.ndarray:
    """A simulated [u; lambda] well inside (11): no torque, the weight on mid-foot."""
    weight = biped.mass * biped.gravity
    mid = 0.5 * (biped.foot.heel_x + biped.foot.toe_x)
    return np.array([0.0, weight, -mid * weight])


def plant_step(biped, t: float, pitch: float = 0.0, events: tuple = (), measured: dict | None = None,
               wrench: np.ndarray | None = None) -> PlantStep:
    return PlantStep(t, upright(pitch), simulated(biped) if wrench is None else wrench, np.zeros(2),
                     events=events, plant=measured if measured is not None else {})


def physical(biped) -> PhysicalMonitor:
    return PhysicalMonitor(biped, P1_STAR, T_STAR, PROTO, CRITERIA, PUSH_END)


def test_the_physical_verdict_passes_a_quiet_tick_and_ignores_what_is_commanded(biped):
    monitor = physical(biped)
    bad = standing_command(biped)
    bad[1] = -1.0  # the controller commands a pull on the ground and its QP relaxed: not the robot's fault
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101))
    assert not monitor.stop(StubController(status=QPStatus.RELAXED, commanded=bad), 1.1, 2)
    assert monitor.reason is None


@pytest.mark.parametrize("side", [-1.0, 1.0])
@pytest.mark.parametrize(("measure", "limit", "reason"), [("foot_pitch", CRITERIA.foot_tilt, "tipped"),
                                                        ("slip", CRITERIA.slip, "slipped")])
def test_a_foot_tipped_or_slipped_past_the_threshold_fails_on_either_side(biped, side, measure, limit, reason):
    for value, fails in ((0.99 * limit, False), (1.01 * limit, True)):
        monitor = physical(biped)
        measured = {"foot_pitch": 0.0, "slip": 0.0} | {measure: side * value}
        monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, measured=measured))
        assert (monitor.reason is not None) is fails
    assert monitor.reason.startswith(f"stance foot {reason} at t=1.101 s")


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_a_trunk_pitched_past_the_threshold_is_a_fall_on_either_side(biped, side):
    for pitch, fails in ((0.99 * CRITERIA.trunk_pitch, False), (1.01 * CRITERIA.trunk_pitch, True)):
        monitor = physical(biped)
        monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, pitch=side * pitch))
        assert (monitor.reason is not None) is fails
    assert monitor.reason.startswith("fall at t=1.101 s: trunk pitch")


def test_a_fall_event_from_the_plant_fails_the_run(biped):
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, events=(Event(1.1004, "fall", {"why": "hip low"}),)))
    assert monitor.reason == "fall at t=1.100 s: hip low"
    assert monitor.stop(StubController(), 1.1, 2)
    monitor = physical(biped)  # an event without a stated cause reports what it holds
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, events=(Event(1.1004, "scuff", {"depth": 0.01}),)))
    assert monitor.reason == "scuff at t=1.100 s: {'depth': 0.01}"


@pytest.mark.parametrize("name", ["trunk_pitch", "foot_tilt", "slip"])
def test_exactly_at_a_threshold_is_not_beyond_it(biped, name):
    at = getattr(CRITERIA, name)
    monitor = physical(biped)
    if name == "trunk_pitch":
        step = plant_step(biped, 1.101, pitch=at)
    else:
        step = plant_step(biped, 1.101, measured={"foot_pitch": at if name == "foot_tilt" else 0.0,
                                                  "slip": at if name == "slip" else 0.0})
    monitor.on_step(1.1, np.zeros(5), step)
    assert monitor.reason is None


def test_the_physical_reasons_say_by_how_much(biped):
    c = CRITERIA
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, measured={"foot_pitch": 0.0, "slip": -0.0604}))
    assert monitor.reason == f"stance foot slipped at t=1.101 s: -60.4 mm beyond {c.slip * 1000:g} mm"
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, measured={"foot_pitch": 0.25, "slip": 0.0}))
    assert monitor.reason == f"stance foot tipped at t=1.101 s: pitch +0.250 rad beyond {c.foot_tilt:g} rad"
    monitor = physical(biped)
    monitor.on_touchdown(StubController(), touchdown(1.25), 1)
    monitor.on_step(1.0, np.zeros(5), plant_step(biped, 2.5))
    assert monitor.reason == f"no touchdown for 1.250 s at t=2.500 s (more than {c.step_gap:g} T*): the walk stopped"


def test_a_plant_measuring_only_part_of_the_foot_is_judged_by_its_wrench(biped):
    for measured in ({"foot_pitch": 0.0}, {"slip": 0.0}):
        w = simulated(biped)
        w[1] = -1.0  # pulling on the ground
        monitor = physical(biped)
        monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, wrench=w, measured=measured))
        assert monitor.reason is not None and monitor.reason.startswith("simulated u/wrench violate (11)")


def test_a_walk_that_stops_stepping_fails_after_the_step_gap(biped):
    gap = CRITERIA.step_gap * T_STAR
    monitor = physical(biped)
    monitor.on_touchdown(StubController(), touchdown(PUSH_END + 0.25), 1)
    monitor.on_step(1.0, np.zeros(5), plant_step(biped, PUSH_END + 0.25 + gap))  # exactly the gap: not beyond
    assert monitor.reason is None
    monitor.on_step(1.0, np.zeros(5), plant_step(biped, PUSH_END + 0.25 + 1.01 * gap))
    assert monitor.reason is not None and monitor.reason.startswith("no touchdown for")


def test_on_a_plant_that_does_not_measure_its_foot_the_simulated_wrench_is_judged(biped):
    G, g = biped.constraint_rows(0.0)
    row = int(np.flatnonzero(G[:, 5 + 1] == -1.0)[0])  # unilaterality: -f_n <= -f_min
    for excess, fails in ((0.5 * COMPLIANCE_TOL, False), (2.0 * COMPLIANCE_TOL, True)):
        w = simulated(biped)
        w[1] = DEFAULT.contact.min_normal_force - excess
        w[2] = -0.5 * (biped.foot.heel_x + biped.foot.toe_x) * w[1]
        assert G[row] @ np.concatenate([np.zeros(5), w]) - g[row] == pytest.approx(excess)
        monitor = physical(biped)
        monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, wrench=w))
        assert (monitor.reason is not None) is fails
    assert monitor.reason.startswith("simulated u/wrench violate (11)")
    # Exactly at the round-off tolerance is still compliant (min_normal_force is 0: exact in floats).
    w = np.array([0.0, DEFAULT.contact.min_normal_force - COMPLIANCE_TOL, 0.0])
    assert np.max(G @ np.concatenate([np.zeros(5), w]) - g) == COMPLIANCE_TOL
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, wrench=w))
    assert monitor.reason is None
    # A plant that measures its foot is judged by the foot instead, whatever its wrench.
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, wrench=w, measured={"foot_pitch": 0.0, "slip": 0.0}))
    assert monitor.reason is None


def test_the_physical_run_ends_by_the_same_rule_as_the_commanded_one(biped):
    monitor = physical(biped)
    ctrl = StubController()
    monitor.on_touchdown(ctrl, touchdown(PUSH_END), 1)  # at the push's end: does not count
    for k, t in enumerate((1.3, 1.7), start=2):
        assert not monitor.stop(ctrl, t, k)
        monitor.on_touchdown(ctrl, touchdown(t), k)
    assert monitor.steps_after == 2 and monitor.stop(ctrl, 1.7, 3) and monitor.reason is None


def test_the_first_physical_failure_is_the_one_reported(biped):
    monitor = physical(biped)
    monitor.on_step(1.1, np.zeros(5), plant_step(biped, 1.101, measured={"foot_pitch": 1.0, "slip": 0.0}))
    monitor.on_step(1.101, np.zeros(5), plant_step(biped, 1.102, measured={"foot_pitch": 0.0, "slip": 1.0}))
    assert monitor.reason.startswith("stance foot tipped at t=1.101 s")


# -- the same rules on real runs ----------------------------------------------------------------
def test_a_small_push_ends_two_nominal_touchdowns_after_it():
    biped, family = load_setup()
    res = push_run(20.0, "both", biped=biped, family=family)
    end = res.pushes[0].end
    after = [e.t for e in res.log.touchdowns() if e.t > end]
    assert res.recovered and res.steps_after_push == 2 == len(after)
    assert res.log.t[-1] < after[-1] <= res.log.t[-1] + DEFAULT.sim.dt  # the run stopped right there


def test_p1_off_nominal_on_either_side_fails_a_real_run():
    """Ended one step after the push, a forward push leaves p1 above p1*, a backward one below.

    Only the step length decides here (the pace tolerance is opened up): both runs must fail,
    which a one-sided check of |p1 - p1*| would not do.
    """
    biped, family = load_setup()
    early = replace(DEFAULT, push=replace(DEFAULT.push, max_steps_after=1, pace_tol=1.0))
    tol = early.push.p1_tol
    forward = push_run(300.0, "both", "forward", config=early, biped=biped, family=family)
    backward = push_run(200.0, "both", "backward", config=early, biped=biped, family=family)
    assert forward.p1_final > family.p1_star + tol and backward.p1_final < family.p1_star - tol
    for res in (forward, backward):
        assert not res.recovered and res.reason.startswith("not back to nominal after 1 steps")
