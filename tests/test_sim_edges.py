"""The simulator's edges: the built-in plant against physics, the closed loop and the push protocol around it.

The plant (both paths, ``RigidPlant(compiled=True)`` and the Pinocchio reference
``compiled=False``) is checked against balances computed here: the wrench by Newton-Euler
from Pinocchio's centroidal dynamics, RK4's order, a push's window and its work. The closed
loop, its log and the push runs' verdicts are checked on a scripted plant and controller
(touchdowns, falls and wrenches at chosen times), with every expected value worked out by
hand from the documented rules.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.config import DEFAULT, SimConfig
from planar_biped.control import QPStatus
from planar_biped.errors import ParameterError, StateError
from planar_biped.experiments import push as push_module
from planar_biped.experiments.analysis import (
    commanded,
    commanded_violation,
    initial_state,
    joint_limit_excursion,
    simulated_violation,
)
from planar_biped.experiments.push import (
    check_push_args,
    direction_angle,
    normalise_angle,
    protocol_push,
    push_run,
    pushes_run,
)
from planar_biped.model import Biped
from planar_biped.model.coordinates import STANCE_SIGN
from planar_biped.sim import ConstantTorque, Event, PlantStep, Push, State, Touchdown
from planar_biped.sim.loop import run_until, simulate
from planar_biped.sim.rigid import RigidPlant

#: A crouched single-support posture with the joints moving (no touchdown within a few ms).
POSE = np.array([-0.1, 0.3, -0.2, 0.35, 0.6])
RATES = np.array([0.3, -0.5, 0.2, 1.0, -0.7])
#: Held torques [N m], large enough that every joint accelerates.
U = np.array([5.0, -20.0, 10.0, 8.0, -6.0])
#: A push up and forward at the trunk's centre of mass, acting from t = 0 [N, s].
PUSH = Push(300.0, 0.0, 0.05, (0.6, 0.8))
#: Swing leg raised high, no torques: the robot topples forward and the swing foot lands.
TOPPLE = np.array([0.0, 0.2, -0.1, 0.8, 1.6])


def hold(biped, compiled, state, pushes, t_end, u=U):
    """A fresh plant at ``state`` holding ``u`` until ``t_end``: (the plant, its step)."""
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(state, pushes)
    return plant, plant.step(u, t_end)


def topple_to_touchdown(biped, x_sole=0.0):
    """The compiled plant, unpowered from TOPPLE, up to the tick whose hold ends in the touchdown.

    Returns (the snapshot at that tick's start, the landing step, the tick's index k).
    """
    fast = RigidPlant(biped, DEFAULT.sim)
    fast.reset(State("left", x_sole, TOPPLE, np.zeros(5)))
    for k in range(2000):
        before = fast.snapshot()
        step = fast.step(np.zeros(5), (k + 1) * DEFAULT.sim.dt)
        if step.touchdown is not None:
            return before, step, k
    raise AssertionError("no touchdown within 2 s of toppling")


def newton_euler_wrench(stance, q1, dq1, ddq1, push):
    """The ground's wrench (f_t, f_n, m_y about the sole) that Newton-Euler demands of the motion.

    Sum of external forces = m a_G and sum of moments about the (fixed) sole = dL_O/dt, with
    gravity at the centre of mass and the push at the trunk's; everything from Pinocchio's
    centroidal dynamics on a fresh ``Data``.
    """
    model = stance.floating
    data = model.createData()
    q = pin.neutral(model)
    v, a = np.zeros(model.nv), np.zeros(model.nv)
    q[3:], v[3:], a[3:] = STANCE_SIGN * q1, STANCE_SIGN * dq1, STANCE_SIGN * ddq1
    pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
    pin.framesForwardKinematics(model, data, q)
    mass = sum(inertia.mass for inertia in model.inertias)
    g = -model.gravity.linear[2]
    com, acc = data.com[0][[0, 2]], data.dhg.linear[[0, 2]] / mass
    trunk = data.oMf[stance.trunk_com_frame].translation[[0, 2]]
    f = mass * acc - np.array([0.0, -mass * g]) - push
    # (r x F)_y = z F_x - x F_z for a point r = (x, z).
    dL_O = data.dhg.angular[1] + mass * (com[1] * acc[0] - com[0] * acc[1])
    m = dL_O - (com[1] * 0.0 - com[0] * (-mass * g)) - (trunk[1] * push[0] - trunk[0] * push[1])
    return np.array([f[0], f[1], m])


def start_acceleration(biped, compiled, state, pushes):
    """q1_ddot at the start from the plant's own motion: Richardson on (dq1(h) - dq1(0)) / h."""
    def slope(h):
        return (hold(biped, compiled, state, pushes, h)[1].state.dq1 - state.dq1) / h
    return 2.0 * slope(1e-4) - slope(2e-4)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("pushed", [False, True])
def test_the_wrench_is_the_newton_euler_balance_of_the_motion(biped, compiled, pushed):
    """The reported contact wrench balances gravity, the push and the momentum's rate at the interval's start.

    The push (300 N up and forward at the trunk's COM, acting from t = 0) enters with its own
    sign: the ground carries what the push does not.
    """
    state = State("left", 0.0, POSE, RATES)
    pushes = (PUSH,) if pushed else ()
    _, step = hold(biped, compiled, state, pushes, 1e-3)
    ddq1 = start_acceleration(biped, compiled, state, pushes)
    push = PUSH.vector if pushed else np.zeros(2)
    expected = newton_euler_wrench(biped.stance["left"], POSE, RATES, ddq1, push)
    np.testing.assert_allclose(step.wrench, expected, rtol=0, atol=1e-3)
    np.testing.assert_array_equal(step.push, push)


def test_the_pinocchio_plant_leaves_the_stance_models_acceleration_buffer_at_zero(biped):
    """After a Pinocchio step the shared stance model still gives (7)-(8) at zero acceleration.

    The controller reads ``StanceModel.reduced_dynamics`` on the same model objects: its h1,
    h2 must be the torques and wrench of zero joint accelerations, as a fresh ``pin.rnea`` gives.
    """
    stance = biped.stance["left"]
    hold(biped, False, State("left", 0.0, POSE, RATES), (), 1e-3)
    np.testing.assert_array_equal(stance.a, np.zeros(stance.floating.nv))
    q1, dq1 = POSE + 0.05, RATES - 0.2
    model = stance.floating
    q, v = pin.neutral(model), np.zeros(model.nv)
    q[3:], v[3:] = STANCE_SIGN * q1, STANCE_SIGN * dq1
    h = pin.rnea(model, model.createData(), q, v, np.zeros(model.nv))
    reduced = stance.reduced_dynamics(q1, dq1)
    np.testing.assert_allclose(reduced.h2, h[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(reduced.h1, stance.joint_sign * h[3:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("compiled", [False, True])
def test_a_zero_length_hold_moves_nothing_and_reports_the_start_wrench(biped, compiled):
    """Holding until the current time: the same state and time, and the wrench a longer hold reports at its start."""
    state = State("left", 0.0, POSE, RATES)
    plant, step = hold(biped, compiled, state, (), 0.0)
    assert step.t == 0.0 and plant.t == 0.0 and step.touchdown is None
    np.testing.assert_array_equal(step.state.q1, POSE)
    np.testing.assert_array_equal(step.state.dq1, RATES)
    ddq1 = start_acceleration(biped, compiled, state, ())
    expected = newton_euler_wrench(biped.stance["left"], POSE, RATES, ddq1, np.zeros(2))
    np.testing.assert_allclose(step.wrench, expected, rtol=0, atol=1e-3)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("u", [[np.nan, 0.0, 0.0, 0.0, 0.0], [0.0, np.inf, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0]])
def test_non_finite_or_too_few_torques_are_refused_by_either_path(biped, compiled, u):
    """A NaN or infinite torque, or four torques: ``StateError`` naming them, before the plant moves."""
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(State("left", 0.0, POSE, RATES))
    with pytest.raises(StateError, match="invalid torques"):
        plant.step(np.array(u), DEFAULT.sim.dt)
    assert plant.t == 0.0


def test_the_built_in_plant_runs_on_the_compiled_kernels_by_default(biped):
    """``RigidPlant(biped)`` is the fast plant; the Pinocchio reference is asked for by name."""
    assert RigidPlant(biped).compiled is True and RigidPlant(biped, compiled=False).compiled is False


@pytest.mark.parametrize("compiled", [False, True])
def test_a_restored_plant_applies_the_pushes_it_is_given(biped, compiled):
    """``restore(snapshot, pushes)``: the pushes act from then on, exactly as on the plant that had them all along."""
    pushes = (PUSH,)
    along = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    along.reset(State("left", 0.0, POSE, RATES), pushes)
    resumed = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    resumed.restore(along.snapshot(), pushes)
    a, b = along.step(U, DEFAULT.sim.dt), resumed.step(U, DEFAULT.sim.dt)
    np.testing.assert_array_equal(b.push, PUSH.vector)
    np.testing.assert_array_equal(a.state.q1, b.state.q1)
    np.testing.assert_array_equal(a.wrench, b.wrench)


@pytest.mark.parametrize("compiled", [False, True])
def test_torques_as_a_list_or_integers_are_the_same_torques(biped, compiled):
    """A plant takes any five numbers as torques: a list, or an integer array, holds what the float array holds."""
    steps = [hold(biped, compiled, State("left", 0.0, POSE, RATES), (), DEFAULT.sim.dt, u)[1]
             for u in ([5, -20, 10, 8, -6], np.array([5, -20, 10, 8, -6]), U)]
    for step in steps[:2]:
        np.testing.assert_array_equal(step.state.q1, steps[2].state.q1)
        np.testing.assert_array_equal(step.wrench, steps[2].wrench)


def test_a_touchdown_carries_the_impact_laws_impulse_and_its_checks_with_the_foot(biped, monkeypatch):
    """The touchdown reports the impact law's impulse, both components, and its checks *with* the landing foot.

    The impact law is wrapped to move its impulse's centre of pressure 5 cm past the toe:
    only the check that is given the foot can see it, so the step must report one
    'impact_invalid' event whose reasons are the law's own, that one among them.
    """
    from planar_biped.sim import rigid

    seen = []

    def off_the_toe(stance, q1, dq1):
        seen.append(replace(rigid_impact(stance, q1, dq1), impulse_cop=biped.foot.toe_x + 0.05))
        return seen[-1]

    rigid_impact = rigid.impact
    monkeypatch.setattr(rigid, "impact", off_the_toe)
    zero, dt = np.zeros(5), DEFAULT.sim.dt
    before, step, k = topple_to_touchdown(biped, x_sole=0.3)  # the stance sole 0.3 m along
    reference = RigidPlant(biped, DEFAULT.sim, compiled=False)
    reference.restore(before)
    for landed in (step, reference.step(zero, (k + 1) * dt)):
        result = seen.pop(0)
        assert landed.touchdown.impulse == (float(result.impulse[0]), float(result.impulse[1]))
        assert result.impulse[0] != result.impulse[1]
        (event,) = landed.events
        why = result.violations(biped.contact.mu, biped.foot)
        assert event.kind == "impact_invalid" and event.info == {"why": why}
        assert any("leaves the foot" in w for w in why)
        assert landed.state.x_sole == 0.3 + result.step and landed.touchdown.step == result.step
        assert landed.t == landed.touchdown.t < (k + 1) * dt  # the step ends at the touchdown
    assert not seen


def test_the_pinocchio_plant_lands_a_toppling_robot_like_the_compiled_one(biped):
    """A passive topple's touchdown through the Pinocchio path: the same instant, and energy lost only in the impact.

    The compiled plant walks the robot to the tick whose hold ends in the touchdown; the
    Pinocchio plant restarts from there (its snapshot) and must locate the same touchdown
    (to 10 event_tol) and lose exactly the impact's energy loss (no torques do work).
    """
    zero, dt = np.zeros(5), DEFAULT.sim.dt
    before, step, k = topple_to_touchdown(biped)
    assert step.touchdown.side == "right"
    ref = RigidPlant(biped, DEFAULT.sim, compiled=False)
    ref.restore(before)
    t, side, _, q1, dq1, _, _ = before
    landed = ref.step(zero, (k + 1) * dt)
    assert landed.touchdown is not None and landed.touchdown.side == "right"
    assert landed.touchdown.t == pytest.approx(step.touchdown.t, abs=10 * DEFAULT.sim.event_tol)
    assert t < landed.touchdown.t < (k + 1) * dt
    assert landed.touchdown.energy_loss > 0.0
    energy_before = sum(biped.stance[side].energy(q1, dq1))
    energy_after = sum(biped.stance["right"].energy(landed.state.q1, landed.state.dq1))
    assert energy_after == pytest.approx(energy_before - landed.touchdown.energy_loss, abs=1e-9 * abs(energy_before))
    assert landed.state.side == "right" and ref.side == "right" and ref.t == landed.touchdown.t
    # The wrench at the interval's start and the (absent) push are reported on the landing step too.
    np.testing.assert_allclose(landed.wrench, step.wrench, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(landed.push, np.zeros(2))
    np.testing.assert_array_equal(step.push, np.zeros(2))
    assert landed.swing_ankle_torque == step.swing_ankle_torque == 0.0  # massless feet
    # The impact's own checks travel with the step on both paths: this landing passes them all, so no event.
    assert landed.events == () and step.events == ()


@pytest.mark.parametrize("bad", [np.zeros(4), np.array([0.0, np.nan, 0.0, 0.0, 0.0])])
def test_constant_torque_rejects_bad_torques_naming_u(bad):
    """Torques of the wrong size or not finite: a StateError whose message names the parameter ``u``."""
    with pytest.raises(StateError, match=r"^u (must|has)\b"):
        ConstantTorque(bad)


def hold_from_rest_of_tick(biped, compiled, pushes, ends):
    """One plant at (POSE, RATES) holding U through the successive ``ends`` [s]: the final (q1, dq1) and the steps."""
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(State("left", 0.0, POSE, RATES), pushes)
    steps = [plant.step(U, t) for t in ends]
    return np.concatenate([plant.q1, plant.dq1]), steps


@pytest.mark.parametrize("compiled", [False, True])
def test_rk4_one_step_error_falls_as_h_to_the_fifth(biped, compiled):
    """RK4's local error is O(h^5): halving one hold's length divides its error by 2^5 = 32.

    The error is taken against the same hold cut into 64 (error 64^4 times smaller), with and
    without a push acting throughout.
    """
    for pushes in ((), (Push(300.0, 0.0, 1.0, (0.6, 0.8)),)):
        errors = []
        for h in (8e-3, 4e-3):
            one, _ = hold_from_rest_of_tick(biped, compiled, pushes, [h])
            fine, _ = hold_from_rest_of_tick(biped, compiled, pushes, h * np.arange(1, 65) / 64)
            errors.append(np.max(np.abs(one - fine)))
        assert 1e-10 < errors[1] and 28.0 < errors[0] / errors[1] < 37.0


@pytest.mark.parametrize("compiled", [False, True])
def test_a_push_inside_a_tick_acts_over_its_window_only(biped, compiled):
    """A push that starts and ends inside one hold acts exactly over [start, end).

    The hold must equal three holds cut at the push's ends (the middle one pushed all
    through, the others not at all), and differ from the unpushed hold; the push reported
    is the one acting at each hold's start. Pushes outside the hold do nothing.
    """
    dt = DEFAULT.sim.dt
    start, end = 0.37 * dt, 0.63 * dt
    pushes = (Push(300.0, start, end - start, (0.6, 0.8)),)
    whole, (step,) = hold_from_rest_of_tick(biped, compiled, pushes, [dt])
    cut, steps = hold_from_rest_of_tick(biped, compiled, pushes, [start, end, dt])
    np.testing.assert_allclose(whole, cut, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(step.push, np.zeros(2))
    np.testing.assert_array_equal([s.push for s in steps], [np.zeros(2), pushes[0].vector, np.zeros(2)])
    free, _ = hold_from_rest_of_tick(biped, compiled, (), [dt])
    assert np.max(np.abs(whole - free)) > 1e-4  # the push did act
    # One push ending where the second hold starts, one starting where it ends: neither acts on it.
    outside = (Push(300.0, 0.0, start, (0.6, 0.8)), Push(300.0, dt, 0.01))
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(State("left", 0.0, POSE, RATES), outside)
    np.testing.assert_array_equal(plant.step(U, start).push, outside[0].vector)
    bare = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    bare.restore(plant.snapshot())
    pushed_step, bare_step = plant.step(U, dt), bare.step(U, dt)
    np.testing.assert_array_equal(pushed_step.push, np.zeros(2))
    np.testing.assert_array_equal(plant.q1, bare.q1)
    np.testing.assert_array_equal(plant.dq1, bare.dq1)
    np.testing.assert_array_equal(pushed_step.wrench, bare_step.wrench)


def simpson(values, h):
    """Composite Simpson's rule on an even number of equal intervals of length ``h``."""
    return h / 3.0 * (values[0] + values[-1] + 4.0 * np.sum(values[1:-1:2]) + 2.0 * np.sum(values[2:-1:2]))


@pytest.mark.parametrize("compiled", [False, True])
def test_a_push_changes_the_energy_by_its_work(biped, compiled):
    """Energy balance under a push: dE = (held torques' work) + int F . v_trunk dt.

    With u held, its work is exactly u . (q1(T) - q1(0)); the push's power is F times the
    trunk COM's velocity (Pinocchio's frame Jacobian), integrated with Simpson's rule over
    the logged holds. A force applied with a wrong component would do other work.
    """
    h, n = 5e-4, 80
    push = Push(300.0, 0.0, 1.0, (0.6, 0.8))
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(State("left", 0.0, POSE, RATES), (push,))
    states = [(plant.q1, plant.dq1)]
    for k in range(1, n + 1):
        plant.step(U, k * h)
        states.append((plant.q1, plant.dq1))
    assert plant.side == "left" and not plant.fallen
    stance = biped.stance["left"]
    power = np.array([push.vector @ (stance.push_jacobian(q1) @ dq1) for q1, dq1 in states])
    work = U @ (states[-1][0] - states[0][0]) + simpson(power, h)
    energy = [sum(stance.energy(q1, dq1)) for q1, dq1 in (states[0], states[-1])]
    assert abs(simpson(power, h)) > 1.0  # the push did real work
    assert energy[1] - energy[0] == pytest.approx(work, abs=1e-8)


class CountingTorque:
    """A controller with a state: its torques grow with the number of times it was asked (resumable)."""

    def __init__(self, u=U):
        self.u = u
        self.calls = 0

    def torque(self, t, state):
        """``u`` scaled up by 1 % per earlier call."""
        self.calls += 1
        return self.u * (1.0 + 0.01 * self.calls)

    def on_impact(self, t, state):
        """Nothing to do."""

    def snapshot(self):
        """The call count."""
        return self.calls

    def restore(self, snapshot):
        """Continue from a call count."""
        self.calls = snapshot


@pytest.mark.parametrize("t_until", [-0.1, float("inf"), float("nan")])
def test_run_until_rejects_a_time_that_is_not_a_non_negative_number(biped, t_until):
    """A negative or non-finite pause time: a ParameterError naming ``t_until`` and its value."""
    with pytest.raises(ParameterError, match=rf"\bt_until\b.*{t_until}"):
        run_until(RigidPlant(biped), CountingTorque(), State("left", 0.0, POSE, RATES), t_until)


@pytest.mark.parametrize(("t_until", "ticks"), [(0.0, 0), (0.5e-3, 0), (1.0e-3, 1), (10.5e-3, 10)])
def test_run_until_stops_before_the_period_that_contains_the_pause(biped, t_until, ticks):
    """The loop is saved at the start of the control period containing ``t_until`` (t = 0 included)."""
    controller = CountingTorque()
    plant = RigidPlant(biped)
    at = run_until(plant, controller, State("left", 0.0, POSE, RATES), t_until)
    dt = DEFAULT.sim.dt
    assert at.k == ticks and at.t == pytest.approx(ticks * dt, abs=1e-15) and plant.t == at.t
    assert controller.calls == ticks and at.controller == ticks and at.touchdowns == 0 and at.fallen is False
    if ticks == 0:
        np.testing.assert_array_equal(at.state.q1, POSE)


def test_a_resumed_run_is_the_uninterrupted_run(biped):
    """A run resumed from ``run_until`` with a push starting at the pause repeats the uninterrupted run exactly.

    The controller's state (its call count) and the plant's come back from the saved point;
    the log starts at the period the pause falls in.
    """
    state = State("left", 0.0, POSE, RATES)
    pause, duration = 10.5e-3, 20e-3
    pushes = (Push(300.0, pause, 4e-3, (0.6, 0.8)),)
    whole = simulate(biped, RigidPlant(biped), CountingTorque(), state, duration, pushes)
    at = run_until(RigidPlant(biped), CountingTorque(), state, pause)
    resumed = simulate(biped, RigidPlant(biped), CountingTorque(), state, duration, pushes, resume=at)
    first = int(np.flatnonzero(whole.t == resumed.t[0])[0])
    assert resumed.t[0] == pytest.approx(0.010, abs=1e-15) and len(resumed.t) == len(whole.t) - first
    for key in ("t", "q1", "dq1", "u", "wrench", "push"):
        np.testing.assert_array_equal(getattr(resumed, key), getattr(whole, key)[first:], err_msg=key)
    np.testing.assert_array_equal(resumed.final.q1, whole.final.q1)
    assert np.any(resumed.push[:, 0] > 0.0)


def test_run_until_goes_on_past_a_fall_and_saves_it(biped):
    """A scuff (swing foot below the ground before it ever rose) does not end ``run_until``: the save records it.

    Saving a walk for later pushes is no place to stop at a fall: the loop reaches the
    pause and the saved point says the robot is down.
    """
    q1 = np.array([0.2, 0.05, -0.1, -0.05, 0.1])
    assert biped.stance["left"].heights(q1)[0] < -0.005  # the swing sole is in the ground
    at = run_until(RigidPlant(biped), CountingTorque(np.zeros(5)), State("left", 0.0, q1, np.zeros(5)), 5.5e-3)
    assert at.k == 5 and at.fallen is True and at.touchdowns == 0


# -- the push protocol's arguments ----------------------------------------------------------------
@pytest.mark.parametrize(("direction", "expected"), [
    ("forward", 0.0), ("backward", 180.0), (45, 45.0), (180.0, 180.0), (-180.0, 180.0), (540.0, 180.0),
    (180.5, -179.5), (190.0, -170.0), (-190.0, 170.0), (-179.5, -179.5), (359.5, -0.5), (720.0, 0.0),
    (-360.0, 0.0), (-0.0, 0.0),
])
def test_normalise_angle_maps_into_minus_180_exclusive_to_180(direction, expected):
    """Directions as angles in (-180, 180] [deg], by hand: 180 stays, -180 becomes 180, and zero is +0.0."""
    angle = normalise_angle(direction)
    assert type(angle) is float and angle == expected
    assert math.copysign(1.0, angle) == math.copysign(1.0, expected)


@pytest.mark.parametrize(("direction", "message"), [
    ("up", "push direction must be 'forward', 'backward' or an angle in degrees, got 'up'"),
    (True, "push direction must be a number, got True"),
    (None, "push direction must be a number, got None"),
    (float("inf"), "push direction angle must be finite, got inf"),
    (float("nan"), "push direction angle must be finite, got nan"),
])
def test_direction_angle_rejects_what_is_no_direction_saying_why(direction, message):
    """An unknown name, a non-number (a bool included) or a non-finite angle: a ParameterError that says which."""
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        direction_angle(direction)
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        normalise_angle(direction)


GOOD_PUSH = {"force": 100.0, "direction": "forward", "phase": 0.5, "duration": 0.025, "strategy": "both"}


@pytest.mark.parametrize(("bad", "message"), [
    ({"force": True}, "push force must be a number, got True"),
    ({"phase": "0.5"}, "push phase must be a number, got '0.5'"),
    ({"duration": None}, "push duration must be a number, got None"),
    ({"force": -1.0}, "push force must be a finite non-negative number of newtons, got -1.0"),
    ({"force": float("inf")}, "push force must be a finite non-negative number of newtons, got inf"),
    ({"duration": 0.0}, "push duration must be a positive number of seconds, got 0.0"),
    ({"duration": float("nan")}, "push duration must be a positive number of seconds, got nan"),
    ({"phase": 1.0}, "push phase must be in [0, 1), got 1.0"),
    ({"phase": -0.1}, "push phase must be in [0, 1), got -0.1"),
    ({"phase": float("inf")}, "push phase must be in [0, 1), got inf"),
    ({"direction": float("nan")}, "push direction angle must be finite, got nan"),
    ({"verdict": "felt"}, "unknown verdict 'felt': choose one of commanded, physical"),
])
def test_check_push_args_names_the_bad_argument_and_its_value(bad, message):
    """Each non-physical push argument is rejected with its own name and value in the message."""
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        check_push_args(**(GOOD_PUSH | bad))


def test_push_run_refuses_an_unknown_verdict_before_loading_the_robot(monkeypatch):
    """The arguments are checked first: a bad verdict costs no setup (robot and family) to report."""
    def load_setup(**_):
        raise AssertionError("the setup was loaded before the arguments were checked")

    monkeypatch.setattr(push_module, "load_setup", load_setup)
    with pytest.raises(ParameterError, match="^unknown verdict 'felt': choose one of commanded, physical$"):
        push_run(100.0, "both", verdict="felt")


def test_push_run_pushes_in_the_step_its_configuration_names():
    """``PushProtocol.step`` = 2: the push starts at (2 - 1 + phase) T*, not in the default third step."""
    from planar_biped.experiments.setup import load_setup

    biped, family = load_setup()
    config = replace(DEFAULT, push=replace(DEFAULT.push, step=2))
    result = push_run(50.0, "both", config=config, biped=biped, family=family, keep_log=False)
    (push,) = result.pushes
    assert push.start == pytest.approx((1.0 + DEFAULT.push.phase) * family.T_star, rel=0, abs=1e-12)


@pytest.mark.parametrize("edge", [{"force": 0.0}, {"force": 7}, {"phase": 0.0}, {"phase": 0.999}, {"duration": 1e-9},
                                  {"direction": 250.0}, {"direction": "backward"}, {"verdict": "physical"}])
def test_check_push_args_accepts_the_edges_of_the_physical_range(edge):
    """No force, a push at the step's very start, an instant push, any angle: all valid."""
    check_push_args(**(GOOD_PUSH | edge))


def test_the_protocol_push_starts_at_phase_t_star_into_its_step():
    """The push starts at (step - 1 + phase) T* (step 3, phase 0.5 by default), lasts 25 ms; named directions exact."""
    T = 0.8
    push = protocol_push(100, T)
    assert push.start == pytest.approx(2.5 * T, abs=1e-15) and push.duration == 0.025
    assert type(push.force) is float and push.force == 100.0 and push.direction == (1.0, 0.0)
    later = protocol_push(50.0, T, "backward", phase=0.2, duration=0.05)
    assert later.start == pytest.approx(2.2 * T, abs=1e-15) and later.duration == 0.05
    assert later.direction == (-1.0, 0.0)
    assert protocol_push(50.0, T, 180.0).direction == (-1.0, 0.0)
    assert protocol_push(50.0, T, 0.0).direction == (1.0, 0.0)
    np.testing.assert_allclose(protocol_push(50.0, T, 90.0).direction, (0.0, 1.0), rtol=0, atol=1e-15)
    one_degree = math.pi / 180.0
    np.testing.assert_allclose(protocol_push(50.0, T, 1.0).direction, (math.cos(one_degree), math.sin(one_degree)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(protocol_push(50.0, T, -135.0).direction, (-0.5**0.5, -0.5**0.5), rtol=0, atol=1e-15)


@pytest.mark.parametrize(("plant", "expected"), [
    ({"slip": np.array([-0.3, 0.2]), "foot_pitch": np.array([0.1])}, 0.3), ({}, math.nan),
    ({"slip": np.zeros(0)}, math.nan), ({"foot_pitch": np.array([0.5])}, math.nan),
])
def test_the_largest_slip_is_the_largest_magnitude_or_nan_if_unmeasured(plant, expected):
    """``PushResult.slip``: max |slip| over the log, NaN on a plant that does not measure it."""
    value = push_module._largest(SimpleNamespace(plant=plant), "slip")
    assert value == expected or (math.isnan(expected) and math.isnan(value))


# -- the closed loop's ends: aborted runs, what the controller is told, what is logged -------------
class Ticks(NamedTuple):
    """What ``Recording.info`` reports per tick."""

    calls: int
    t: float


class Recording:
    """A controller that records what it is asked and returns ``bad`` torques from call ``n_bad`` on."""

    def __init__(self, n_bad=None, bad=None):
        self.asked, self.n_bad, self.bad = [], n_bad, bad

    def torque(self, t, state):
        """U, or ``bad`` once ``n_bad`` calls were made."""
        self.asked.append((t, state))
        return self.bad if self.n_bad is not None and len(self.asked) > self.n_bad else U

    def on_impact(self, t, state):
        """Nothing to do."""

    def info(self):
        """The number of calls so far and the time of the last."""
        return Ticks(len(self.asked), self.asked[-1][0])


def held_for(biped, state, ticks):
    """q1 after holding U for ``ticks`` control periods from ``state`` (one plant step per period)."""
    plant = RigidPlant(biped)
    plant.reset(state)
    for k in range(ticks):
        plant.step(U, (k + 1) * DEFAULT.sim.dt)
    return plant.q1


class FailingPlant(RigidPlant):
    """The built-in plant, but from ``t_bad`` [s] on it raises ``StateError`` or reports a NaN wrench."""

    def __init__(self, biped, t_bad, how):
        super().__init__(biped)
        self.t_bad, self.how = t_bad, how

    def step(self, u, t_end):
        """The plant's step, broken from ``t_bad`` on."""
        out = super().step(u, t_end)
        if t_end < self.t_bad:
            return out
        if self.how == "raise":
            raise StateError("the pre-impact state is not finite")
        return replace(out, wrench=out.wrench * np.nan)


def test_the_loop_asks_the_controller_at_each_tick_with_the_state_and_logs_its_info(biped):
    """Each tick the controller gets t = k dt and the state at t; its ``info()`` is logged by field name."""
    controller = Recording()
    log = simulate(biped, RigidPlant(biped), controller, State("left", 0.0, POSE, RATES), 5e-3)
    dt = DEFAULT.sim.dt
    np.testing.assert_allclose([t for t, _ in controller.asked], dt * np.arange(5), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(log.t, [t for t, _ in controller.asked])
    np.testing.assert_array_equal(np.array([s.q1 for _, s in controller.asked]), log.q1)
    np.testing.assert_array_equal(controller.asked[0][1].q1, POSE)
    np.testing.assert_array_equal(log.controller["calls"], np.arange(1, 6))
    np.testing.assert_array_equal(log.controller["t"], log.t)


@pytest.mark.parametrize("bad", [np.array([0.0, np.nan, 0.0, 0.0, 0.0]), np.array([np.inf, 0.0, 0.0, 0.0, 0.0])])
def test_non_finite_torques_end_the_run_with_an_invalid_torque_event(biped, bad):
    """Non-finite torques at tick 3: the run ends there, 3 finite ticks logged, the event says why; saved as down."""
    dt = DEFAULT.sim.dt
    state = State("left", 0.0, POSE, RATES)
    log = simulate(biped, RigidPlant(biped), Recording(3, bad), state, 10e-3)
    assert len(log.t) == 3 and log.t[-1] == pytest.approx(2 * dt, abs=1e-15)
    fell = log.fell()
    assert fell is log.events[-1] and fell.kind == "invalid_torque" and fell.t == pytest.approx(3 * dt, abs=1e-15)
    assert fell.info["why"] == f"the controller returned torques {bad!r}"
    q1 = held_for(biped, state, 3)
    np.testing.assert_array_equal(log.final.q1, q1)
    at = run_until(RigidPlant(biped), ResumableRecording(3, bad), state, 6.5e-3)
    assert at.fallen is True and at.k == 3 and at.t == pytest.approx(3 * dt, abs=1e-15)
    np.testing.assert_array_equal(at.state.q1, q1)


class ResumableRecording(Recording):
    """``Recording`` with ``snapshot``/``restore`` (for ``run_until``)."""

    def snapshot(self):
        """The calls so far."""
        return len(self.asked)

    def restore(self, snapshot):
        """Not needed here."""


@pytest.mark.parametrize("how", ["raise", "nan"])
def test_a_diverging_plant_ends_the_run_with_a_diverged_event(biped, how):
    """A plant that raises ``StateError`` or reports a NaN wrench at tick 4: 'diverged', the 4 good ticks logged."""
    dt = DEFAULT.sim.dt
    state = State("left", 0.0, POSE, RATES)
    log = simulate(biped, FailingPlant(biped, 4.5 * dt, how), Recording(), state, 10e-3)
    assert len(log.t) == 4 and np.all(np.isfinite(log.wrench))
    fell = log.fell()
    assert fell is log.events[-1] and fell.kind == "diverged" and fell.t == pytest.approx(4 * dt, abs=1e-15)
    if how == "raise":
        assert fell.info["why"] == "the pre-impact state is not finite"
    else:
        assert fell.info["why"].startswith("the plant's state or wrench became non-finite holding u = ")
        assert fell.info["why"].endswith(f"until t = {5 * dt:.4f} s")
    np.testing.assert_array_equal(log.final.q1, held_for(biped, state, 4))
    at = run_until(FailingPlant(biped, 4.5 * dt, how), ResumableRecording(), state, 8.5e-3)
    assert at.fallen is True and at.k == 4 and at.t == pytest.approx(4 * dt, abs=1e-15)


def test_torques_of_the_wrong_size_are_the_controllers_bug_and_raise(biped):
    """Four torques make the plant raise ``StateError``: the loop re-raises it instead of calling the plant diverged."""
    with pytest.raises(StateError, match="invalid torques"):
        simulate(biped, RigidPlant(biped), Recording(2, np.zeros(4)), State("left", 0.0, POSE, RATES), 10e-3)


@pytest.mark.parametrize("compiled", [False, True])
def test_a_knee_in_the_ground_is_a_fall_that_gives_the_knees_height(biped, compiled):
    """Hip above its limit (lowered to 0 here), swing sole above the ground, a knee below it: one 'fall' saying so."""
    q1 = np.array([2.5, -2.76, 0.17, -0.24, -2.63])  # folded up: the stance knee is under the ground
    plant = RigidPlant(biped, SimConfig(hip_min_height=0.0), compiled=compiled)
    plant.reset(State("left", 0.3, q1, np.zeros(5)))
    assert plant.fallen is False
    step = plant.step(np.zeros(5), DEFAULT.sim.dt)
    sole, hip, knee = biped.stance["left"].heights(step.state.q1)
    assert sole > 0.0 and hip > 0.0 and knee < -0.1 and step.touchdown is None
    (fall,) = step.events
    assert fall.kind == "fall" and fall.t == DEFAULT.sim.dt and plant.fallen is True
    assert fall.info == {"why": f"a knee touches the ground (z = {knee:.3f} m)"}
    assert step.state.side == "left" and step.state.x_sole == 0.3 and step.swing_ankle_torque == 0.0
    state = plant.state()
    assert (state.side, state.x_sole) == ("left", 0.3)
    np.testing.assert_array_equal(state.q1, step.state.q1)
    # Down is down: the next periods report no further fall.
    later = plant.step(np.zeros(5), 2 * DEFAULT.sim.dt)
    assert later.events == () and plant.fallen is True


def test_the_fall_checks_are_strict_and_say_what_they_saw(biped):
    """Each check fires strictly past its limit: a sole, a knee at z = 0 and a hip at its limit are not down yet.

    The first failing check is the one reported, in the order scuff, hip, knee, with the value it saw.
    """
    plant = RigidPlant(biped)
    h_min = DEFAULT.sim.hip_min_height
    assert plant._fall_check(0.1, 0.0, h_min, 0.0) is None
    scuff = plant._fall_check(0.1, -1e-15, h_min - 1.0, -1.0)
    assert (scuff.t, scuff.kind, scuff.info) == (0.1, "scuff", {"height": -1e-15})
    low = plant._fall_check(0.2, 0.0, h_min - 1e-12, -1.0)
    assert (low.kind, low.info) == ("fall", {"why": f"hip at {h_min - 1e-12:.3f} m, below {h_min} m"})
    knee = plant._fall_check(0.3, 0.0, h_min, -1e-15)
    assert (knee.kind, knee.info) == ("fall", {"why": "a knee touches the ground (z = -0.000 m)"})


#: The scripted plant's wrench: 500 N down on the sole, CoP 1 cm behind it (m_y = 5 N m) [N, N, N m].
GOOD_WRENCH = np.array([10.0, 500.0, 5.0])


class ScriptedPlant:
    """A plant of scripted events: touchdowns at given times, a pulling (negative) normal force, a scuff.

    Its state never moves; each touchdown swaps the stance side and steps 0.3 m forward.
    Each step reports ``slip`` = its start time (a plant's own measurement); with ``foot``
    it measures the stance foot: slip 0.01 m/s and pitch -0.02 rad/s times that time.
    """

    dt = 1e-3

    def __init__(self, touchdowns=(), pulling=(), scuff=None, foot=False, fall=("scuff", {"height": -0.01}),
                 wrenches=None):
        self.touchdowns, self.pulling, self.scuff, self.foot, self.fall = touchdowns, pulling, scuff, foot, fall
        self.wrenches = wrenches
        self.calls = []

    def reset(self, state, pushes=()):
        """Start at ``state`` at t = 0 (the pushes are only remembered)."""
        self.t, self.state, self.pushes = 0.0, state, tuple(pushes)

    def snapshot(self):
        """Where it stands (for ``run_until``)."""
        return self.t, self.state

    def restore(self, snapshot, pushes=()):
        """Continue from a ``snapshot()``."""
        self.t, self.state = snapshot

    def step(self, u, t_end):
        """Hold until ``t_end`` or the next scripted touchdown."""
        t0 = self.t
        self.calls.append((t0, t_end))
        wrench = np.array([0.0, -10.0, 0.0]) if any(a <= t0 < b for a, b in self.pulling) else GOOD_WRENCH
        if self.wrenches is not None:  # one scripted wrench per tick
            wrench = np.array(self.wrenches[len(self.calls) - 1], dtype=float)
        events = (Event(t_end, *self.fall),) if self.scuff is not None and t0 >= self.scuff else ()
        plant = {"slip": 0.01 * t0, "foot_pitch": -0.02 * t0} if self.foot else {"slip": t0}
        landing = next((t for t in self.touchdowns if t0 < t <= t_end), None)
        if landing is None:
            self.t = t_end
            return PlantStep(t_end, self.state, wrench, np.zeros(2), None, events, 0.0, plant)
        side = "right" if self.state.side == "left" else "left"
        self.t, self.state = landing, State(side, self.state.x_sole + 0.3, self.state.q1, self.state.dq1)
        touchdown = Touchdown(landing, side, 0.3, (1.5, 20.0), 4.0)
        return PlantStep(landing, self.state, wrench, np.zeros(2), touchdown,
                         (Event(landing, "impact_invalid", {"why": "scripted"}),), 0.0, plant)


class Hooks:
    """Records what the closed loop tells its controller and its hooks."""

    def __init__(self, stop_after=None):
        self.asked, self.impacts, self.touchdowns, self.steps, self.stops = [], [], [], [], []
        self.stop_after = stop_after

    def torque(self, t, state):
        """U, and remember when."""
        self.asked.append((t, state.side))
        return U

    def on_impact(self, t, state):
        """Remember the impact."""
        self.impacts.append((t, state))

    def on_touchdown(self, touchdown, state, n):
        """Remember the touchdown hook's arguments."""
        self.touchdowns.append((touchdown, state, n))

    def on_step(self, t, u, step):
        """Remember the step hook's arguments."""
        self.steps.append((t, u, step))

    def snapshot(self):
        """Nothing to save: the records are only read."""

    def restore(self, snapshot):
        """Nothing to restore."""

    def stop(self, t, n):
        """Remember the stop rule's arguments; stop once ``stop_after`` touchdowns happened."""
        self.stops.append((t, n))
        return self.stop_after is not None and n >= self.stop_after


def test_the_loop_around_touchdowns_re_asks_at_the_impact_and_keeps_the_tick_grid(biped):
    """A touchdown mid-period: the controller is asked again at the impact instant, then on the grid k dt.

    A touchdown within 1e-12 s of a period's end moves on to the next period (no sliver).
    The controller, the touchdown hook, the step hook and the stop rule get what happened.
    """
    landings = (2.4e-3, 4e-3 - 5e-13)
    plant, hooks = ScriptedPlant(landings), Hooks()
    state = State("left", 0.0, POSE, RATES)
    log = simulate(biped, plant, hooks, state, 6e-3, stop=hooks.stop, on_touchdown=hooks.on_touchdown,
                   on_step=hooks.on_step)
    expected_t = [0.0, 1e-3, 2e-3, 2.4e-3, 3e-3, 4e-3, 5e-3]
    np.testing.assert_allclose(log.t, expected_t, rtol=0, atol=1e-15)
    np.testing.assert_allclose([end for _, end in plant.calls], [1e-3, 2e-3, 3e-3, 3e-3, 4e-3, 5e-3, 6e-3], rtol=0,
                               atol=1e-15)
    assert [t for t, _ in hooks.asked] == list(log.t)
    assert [side for _, side in hooks.asked] == ["left"] * 3 + ["right"] * 2 + ["left"] * 2
    assert [t for t, _ in hooks.impacts] == list(landings)
    assert [s.side for _, s in hooks.impacts] == ["right", "left"]
    assert [(td.t, s.side, n) for td, s, n in hooks.touchdowns] == [(landings[0], "right", 1), (landings[1], "left", 2)]
    assert [s is hooks.impacts[i][1] for i, (_, s, _) in enumerate(hooks.touchdowns)] == [True, True]
    assert [t for t, _, _ in hooks.steps] == list(log.t)
    assert all(u is U for _, u, _ in hooks.steps)
    np.testing.assert_allclose([step.t for _, _, step in hooks.steps], [1e-3, 2e-3, 2.4e-3, 3e-3, landings[1], 5e-3,
                                                                        6e-3], rtol=0, atol=1e-15)
    assert hooks.stops == [(step.t, n) for (_, _, step), n in zip(hooks.steps, [0, 0, 1, 1, 2, 2, 2], strict=True)]
    touchdowns = log.touchdowns()
    assert [e.t for e in touchdowns] == list(landings)
    for event in touchdowns:
        assert set(event.info) == {"side", "step", "impulse", "energy_loss"}
        assert event.info["step"] == 0.3 and event.info["energy_loss"] == 4.0
        np.testing.assert_array_equal(event.info["impulse"], [1.5, 20.0])
    assert [e.info["side"] for e in touchdowns] == ["right", "left"]
    # Each touchdown's event comes before what its step reported (here an invalid impact).
    assert [e.kind for e in log.events] == ["touchdown", "impact_invalid"] * 2
    assert log.final.side == "left" and log.final.x_sole == pytest.approx(0.6)
    np.testing.assert_array_equal(log.side, ["left"] * 3 + ["right"] * 2 + ["left"] * 2)
    np.testing.assert_allclose(log.x_sole, [0.0] * 3 + [0.3] * 2 + [0.6] * 2, rtol=0, atol=1e-15)


def test_a_stop_rule_ends_the_run_after_the_step_it_judged(biped):
    """The stop rule that returns True after the first touchdown: the run ends with that step logged."""
    plant, hooks = ScriptedPlant((2.4e-3,)), Hooks(stop_after=1)
    log = simulate(biped, plant, hooks, State("left", 0.0, POSE, RATES), 6e-3, stop=hooks.stop)
    np.testing.assert_allclose(log.t, [0.0, 1e-3, 2e-3], rtol=0, atol=1e-15)
    assert log.final.side == "right" and hooks.stops[-1] == (2.4e-3, 1)


@pytest.mark.parametrize("stop_on_fall", [None, False, True])
def test_a_scuff_ends_the_run_only_when_asked(biped, stop_on_fall):
    """A scuff reported by the step from 3 ms: with ``stop_on_fall`` the run ends with that tick, else (default) not."""
    plant, hooks = ScriptedPlant(scuff=3e-3), Hooks()
    kwargs = {} if stop_on_fall is None else {"stop_on_fall": stop_on_fall}
    log = simulate(biped, plant, hooks, State("left", 0.0, POSE, RATES), 6e-3, **kwargs)
    assert len(log.t) == (4 if stop_on_fall else 6)
    assert log.fell().kind == "scuff" and log.fell().t == pytest.approx(4e-3, abs=1e-15)


def test_the_log_has_the_cop_the_violations_and_the_plants_measurements(biped):
    """CoP = -m_y / f_n where the foot presses (NaN where it pulls); one 'violation' event per violating stretch.

    The normal force pulls (-10 N, which (11) forbids) over [1, 3) ms and [4, 5) ms: two
    stretches, two events at their first ticks, sorted among the other events by time. The
    plant's own measurement is logged by name.
    """
    plant = ScriptedPlant(touchdowns=(2.4e-3,), pulling=((1e-3, 3e-3), (4e-3, 5e-3)))
    log = simulate(biped, plant, Hooks(), State("left", 0.0, POSE, RATES), 6e-3)
    pulling = np.array([False, True, True, True, False, True, False])
    np.testing.assert_array_equal(log.violation, pulling)
    np.testing.assert_array_equal(np.isnan(log.cop), pulling)
    np.testing.assert_allclose(log.cop[~pulling], -GOOD_WRENCH[2] / GOOD_WRENCH[1], rtol=0, atol=1e-15)
    violations = [e for e in log.events if e.kind == "violation"]
    assert [e.t for e in violations] == [1e-3, 4e-3]
    np.testing.assert_array_equal(violations[0].info["wrench"], [0.0, -10.0, 0.0])
    np.testing.assert_array_equal(violations[0].info["u"], U)
    assert [e.kind for e in log.events] == ["violation", "touchdown", "impact_invalid", "violation"]
    assert list(log.plant) == ["slip"]
    np.testing.assert_array_equal(log.plant["slip"], log.t)
    np.testing.assert_array_equal(log.swing_ankle_torque, np.zeros(7))
    np.testing.assert_array_equal(log.u, np.tile(U, (7, 1)))
    np.testing.assert_array_equal(log.push, np.zeros((7, 2)))


@pytest.mark.parametrize("duration", [0.0, -1e-3, float("inf"), float("nan")])
def test_simulate_rejects_a_duration_that_is_not_positive(biped, duration):
    """A run of no, negative or non-finite length: a ParameterError naming ``duration`` and its value."""
    with pytest.raises(ParameterError, match=rf"^duration must be positive, got {duration}$"):
        simulate(biped, ScriptedPlant(), Hooks(), State("left", 0.0, POSE, RATES), duration)


@pytest.mark.parametrize(("duration", "ticks"), [(1e-3, 1), (2.6e-3, 3), (2.4e-3, 2), (0.4e-3, 0)])
def test_simulate_runs_the_duration_rounded_to_whole_periods(biped, duration, ticks):
    """The run covers round(duration / dt) control periods of the plant's dt."""
    plant = ScriptedPlant()
    log = simulate(biped, plant, Hooks(), State("left", 0.0, POSE, RATES), duration)
    assert len(log.t) == ticks == len(plant.calls)
    assert log.violation.shape == (ticks,) and log.violation.dtype == bool and not log.violation.any()
    np.testing.assert_allclose(log.t, 1e-3 * np.arange(ticks), rtol=0, atol=1e-15)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("inf"), float("nan")])
def test_the_plant_rejects_a_step_size_that_is_not_positive(biped, dt):
    """A configuration object whose dt is not a positive number (SimConfig checks its own): a ParameterError."""
    config = SimpleNamespace(**{**vars(DEFAULT.sim), "dt": dt})
    with pytest.raises(ParameterError, match=rf"^dt must be positive, got {dt}$"):
        RigidPlant(biped, config)


# -- quantities read off a log -------------------------------------------------------------------
@pytest.mark.parametrize(("rows", "expected"), [
    ([[0.0, 1.0, 0.0, 1.7, 0.3]], (0.1, "swing_hip")),
    ([[0.0, 1.0, 0.0, 1.7, 0.3], [0.0, -0.2, 0.0, 0.0, 0.5], [0.0, 1.0, 0.0, 0.0, 0.5]], (0.2, "stance_knee")),
    ([[1.5, 1.0, 0.0, 0.0, 0.5]], (0.4, "swing_ankle")),  # the slaved ankle: 1.5 + 1.0 - 0.5 = 2.0 > 1.6
    ([[0.0, 1.0, 0.0, 0.0, 1.0], [0.0, 1.3, 0.0, 1.5, 1.3]], (-0.1, "swing_hip")),  # inside: the closest joint
    (np.zeros((0, 5)), (-math.inf, "")),
])
def test_joint_limit_excursion_is_the_worst_overshoot_and_its_joint(biped, rows, expected):
    """By hand from biped7's limits (knees [0, 2.6] rad, the others [-1.6, 1.6]): how far and which joint."""
    np.testing.assert_array_equal(biped.position_limits, [[-1.6, 1.6], [0.0, 2.6], [-1.6, 1.6], [-1.6, 1.6],
                                                         [0.0, 2.6], [-1.6, 1.6]])
    excess, joint = joint_limit_excursion(SimpleNamespace(q1=np.array(rows, dtype=float).reshape(-1, 5)), biped)
    assert type(excess) is float and excess == pytest.approx(expected[0], abs=1e-12) and joint == expected[1]


def test_commanded_torques_are_turned_into_urdf_signs_and_judged_by_11(biped):
    """The controller's [lambda; u'] rows: wrench first, u = STANCE_SIGN * u'; the worst excess per tick, by hand.

    Tick 0 asks 160 N m of the stance ankle (limit 150: 10 over); tick 1 puts the CoP
    -m_y / f_n = -10 cm behind the sole frame under 100 N, where the foot reaches back 7 cm
    (m_y <= 0.07 f_n: 3 N m over); tick 2 is inside (worst row: that one, 35 N m of margin).
    """
    rows = np.array([[0.0, 500.0, 0.0, 160.0, 0.0, 0.0, 20.0, 0.0],
                     [0.0, 100.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                     [0.0, 500.0, 0.0, 20.0, -30.0, 10.0, 5.0, -5.0]])
    log = SimpleNamespace(controller={"commanded": rows})
    wrench, u = commanded(log)
    np.testing.assert_array_equal(wrench, rows[:, :3])
    np.testing.assert_array_equal(u, rows[:, 3:] * np.array([-1.0, -1.0, -1.0, 1.0, 1.0]))
    np.testing.assert_allclose(commanded_violation(log, biped), [10.0, 3.0, -35.0], rtol=0, atol=1e-12)


def test_the_simulated_violation_is_the_worst_over_the_run(biped):
    """Simulated torques and wrench, push included: the single worst excess over (11) of the whole run."""
    u = np.array([[10.0, -20.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, -156.0], [0.0] * 5])
    wrench = np.array([[0.0, 500.0, 0.0], [0.0, 500.0, 0.0], [360.0, 500.0, 0.0]])  # tick 2: f_t > 0.7 f_n by 10 N
    log = SimpleNamespace(torques=lambda n: u if n == 5 else None, wrench=wrench)
    value = simulated_violation(log, biped)
    assert type(value) is float and value == pytest.approx(10.0, abs=1e-12)
    log.wrench = wrench[:2]
    log.torques = lambda n: u[:2]
    assert simulated_violation(log, biped) == pytest.approx(6.0, abs=1e-12)


def test_the_initial_state_is_the_familys_with_the_left_foot_at_the_origin():
    """``initial_state``: the family's (q1, dq1), left stance, sole at x = 0."""
    q, dq = POSE.copy(), RATES.copy()
    state = initial_state(SimpleNamespace(initial_state=lambda: (q, dq)))
    assert state.side == "left" and state.x_sole == 0.0
    np.testing.assert_array_equal(state.q1, POSE)
    np.testing.assert_array_equal(state.dq1, RATES)


# -- a push run's verdict on a scripted walk ------------------------------------------------------
#: The scripted walk's preferred step length [m] and duration [s] (a touchdown every 0.2 s).
P1_STAR, T_STAR = 0.4, 0.2
#: The scripted walk's touchdowns [s], each half a period after a tick.
LANDINGS = tuple(T_STAR * np.arange(1, 40) + 0.5e-3)
FAMILY = SimpleNamespace(p1_star=P1_STAR, T_star=T_STAR, initial_state=lambda: (POSE.copy(), RATES.copy()))


class Info(NamedTuple):
    """What the scripted controller reports per tick."""

    commanded: np.ndarray
    qp_status: QPStatus


#: The scripted controller's commanded [lambda; u'] (500 N on a flat foot, no torque).
QUIET = np.array([0.0, 500.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


class WalkingController:
    """A controller whose phase variables sit at (p1, pace) all along, commanding ``commanded`` every tick."""

    def __init__(self, p1=P1_STAR, pace=1.0, commanded=QUIET):
        self.p, self.dp = np.array([p1, 0.0]), np.array([0.0, pace])
        self.commanded = commanded

    def snapshot(self):
        """Nothing changes."""

    def restore(self, snapshot):
        """Nothing to restore."""

    def torque(self, t, state):
        """U."""
        return U

    def on_impact(self, t, state):
        """Nothing to do."""

    def info(self):
        """What it commands, the QP solved."""
        return Info(self.commanded, QPStatus.SOLVED)


def scripted_run(biped, pushes, p1=P1_STAR, scuff=None, config=DEFAULT, commanded=QUIET, foot=False, plant=None,
                 **kwargs):
    """``pushes_run`` on the scripted plant (touchdowns every T_STAR) and controller."""
    plant = plant or ScriptedPlant(touchdowns=LANDINGS, scuff=scuff, foot=foot)
    return pushes_run(pushes, "both", config, biped, FAMILY, plant=plant,
                      controller_factory=lambda *args: WalkingController(p1, commanded=commanded), **kwargs)


@pytest.mark.parametrize("verdict", ["commanded", "physical"])
def test_a_push_run_reports_the_first_push_and_the_whole_runs_numbers(biped, verdict):
    """Two pushes, a walk back at nominal at once: recovered two touchdowns after the last push ended.

    The touchdown at 0.2 s comes before the second push ends (0.25 s) and does not count:
    the run ends in the period from 0.6 s. Force, direction (30 deg) and duration are the first push's; the
    violations are by hand (commanded: the heel row, -0.07 * 500 = -35 N m; simulated,
    m_y = 5 N m on it: -30 N m); the joints' worst is the stance knee, 0.3 rad inside.
    """
    pushes = [Push.at_angle(120.0, 0.05, 0.02, 30.0), Push(80.0, 0.1, 0.15)]
    result = scripted_run(biped, pushes, verdict=verdict)
    assert result.recovered and result.reason == "recovered" and result.verdict == verdict
    assert result.steps_after_push == 2 and result.log.t[-1] == pytest.approx(0.6, abs=1e-12)
    assert result.force == 120.0 and result.duration == 0.02 and result.pushes == tuple(pushes)
    assert result.direction == pytest.approx(30.0, abs=1e-12) and result.strategy == "both"
    assert result.p1_final == P1_STAR and result.pace_final == 1.0
    assert result.commanded_violation == pytest.approx(-35.0, abs=1e-12)
    assert result.physical_violation == pytest.approx(-30.0, abs=1e-12)
    assert result.joint_limit_excursion == pytest.approx(-0.3, abs=1e-12)
    assert math.isnan(result.foot_tilt) and result.slip == result.log.t[-1]  # the scripted "slip" is t
    assert result.impulse == pytest.approx(120.0 * 0.02)
    assert scripted_run(biped, pushes, verdict=verdict, keep_log=False).log is None


def test_a_walk_not_back_at_nominal_is_not_recovered_and_says_how_far(biped):
    """p1 5 cm long at every touchdown: the run ends after ``max_steps_after`` steps with the offset in the reason."""
    config = replace(DEFAULT, push=replace(DEFAULT.push, max_steps_after=3))
    result = scripted_run(biped, [Push(100.0, 0.05, 0.02)], p1=P1_STAR + 0.05, config=config)
    assert not result.recovered and result.steps_after_push == 3
    assert result.reason == "not back to nominal after 3 steps: p1 - p1* = +0.0500 m, p2_dot = 1.000"
    assert result.log.t[-1] == pytest.approx(0.6, abs=1e-12)


def test_a_fall_is_the_reason_of_a_failed_push_run(biped):
    """A scuff at the tick ending 0.301 s: the run stops there and the reason is the scuff's."""
    result = scripted_run(biped, [Push(100.0, 0.05, 0.02)], scuff=0.3)
    assert not result.recovered and result.reason == "scuff at t=0.301 s: {'height': -0.01}"
    assert result.log.t[-1] == pytest.approx(0.3, abs=1e-12)


def test_pushes_run_rejects_no_push_and_a_start_after_the_first_push(biped):
    """No push, or a saved walk to resume from that is already past the first push's start: ParameterError."""
    with pytest.raises(ParameterError, match=r"^pushes_run needs at least one Push$"):
        scripted_run(biped, [])
    late = SimpleNamespace(t=0.06)
    message = "the walk to resume from is at t = 0.0600 s, after the first push starts"
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        scripted_run(biped, [Push(100.0, 0.1, 0.02), Push(100.0, 0.05, 0.02)], start=late)


def test_push_run_pushes_by_the_protocol_and_reports_the_direction_as_given(biped):
    """The protocol's push at (3 - 1 + phase) T* = 0.5 s, backward: recovered, direction reported as 'backward'."""
    plant = ScriptedPlant(touchdowns=LANDINGS)
    result = push_run(100.0, "both", "backward", biped=biped, family=FAMILY, plant=plant,
                      controller_factory=lambda *args: WalkingController())
    (push,) = result.pushes
    assert push.start == pytest.approx(2.5 * T_STAR) and push.duration == 0.025 and push.direction == (-1.0, 0.0)
    assert result.direction == "backward" and result.recovered and result.force == 100.0
    assert result.log.t[-1] == pytest.approx(0.8, abs=1e-12)
    late = push_run(100.0, "p1", 45.0, phase=0.75, duration=0.05, biped=biped, family=FAMILY,
                    plant=ScriptedPlant(touchdowns=LANDINGS),
                    controller_factory=lambda *args: WalkingController())
    (push,) = late.pushes
    assert push.start == pytest.approx(2.75 * T_STAR) and push.duration == 0.05 and late.direction == 45.0
    assert late.strategy == "p1"


def test_push_runs_default_to_the_papers_strategy_direction_and_verdict(biped):
    """Without them: strategy 'both' (the one the controller is built for), forward, the commanded verdict, a log."""
    built = []

    def factory(b, family, strategy, config):
        built.append((strategy, config))
        return WalkingController()

    one = pushes_run([Push(100.0, 0.05, 0.02)], biped=biped, family=FAMILY, plant=ScriptedPlant(touchdowns=LANDINGS),
                     controller_factory=factory)
    protocol = push_run(100.0, biped=biped, family=FAMILY, plant=ScriptedPlant(touchdowns=LANDINGS),
                        controller_factory=factory)
    assert built == [("both", DEFAULT), ("both", DEFAULT)]
    for result in (one, protocol):
        assert result.strategy == "both" and result.verdict == "commanded" and result.log is not None
    assert protocol.direction == "forward" and protocol.pushes[0].direction == (1.0, 0.0)


def test_a_resumed_run_counts_touchdowns_on_from_the_saved_count(biped):
    """Saved after one touchdown, a resumed run numbers the next touchdown 2 and its stop rule sees 2."""
    state, hooks = State("left", 0.0, POSE, RATES), Hooks()
    at = run_until(ScriptedPlant(touchdowns=(1.4e-3, 3.4e-3)), WalkingController(), state, 2.5e-3)
    assert at.touchdowns == 1 and at.k == 2 and at.fallen is False
    log = simulate(biped, ScriptedPlant(touchdowns=(1.4e-3, 3.4e-3)), hooks, state, 5e-3, resume=at,
                   on_touchdown=hooks.on_touchdown, stop=hooks.stop)
    assert [n for _, _, n in hooks.touchdowns] == [2] and hooks.stops[-1][1] == 2
    np.testing.assert_allclose(log.t, [2e-3, 3e-3, 3.4e-3, 4e-3], rtol=0, atol=1e-15)


def test_a_run_resumed_from_a_fall_stops_at_once_when_asked(biped):
    """Saved after a scuff, a resumed run with ``stop_on_fall`` ends after its first period."""
    state = State("left", 0.0, POSE, RATES)
    at = run_until(ScriptedPlant(scuff=1e-3), WalkingController(), state, 3.5e-3)
    assert at.fallen is True and at.k == 3
    log = simulate(biped, ScriptedPlant(), Hooks(), state, 8e-3, resume=at, stop_on_fall=True)
    np.testing.assert_allclose(log.t, [3e-3], rtol=0, atol=1e-15)


def test_a_push_run_may_resume_from_the_very_start_of_its_push(biped):
    """A saved walk at exactly the push's start is early enough; the verdict is the one from rest."""
    plant = ScriptedPlant(touchdowns=LANDINGS)
    at = run_until(plant, WalkingController(), State("left", 0.0, POSE, RATES), 0.05)
    assert at.t == pytest.approx(0.05, abs=1e-15)
    push = Push(100.0, at.t, 0.02)
    resumed = scripted_run(biped, [push], start=at)
    assert resumed.recovered and resumed.log.t[0] == at.t and resumed.steps_after_push == 2


@pytest.mark.parametrize("verdict", ["commanded", "physical"])
def test_the_commanded_verdict_judges_the_command_and_the_physical_one_the_simulation(biped, verdict):
    """A controller that commands 160 N m of the stance ankle (10 over) while the plant's torques are in bounds.

    The commanded verdict fails at the end of the first tick; the physical one recovers.
    """
    over = QUIET.copy()
    over[3] = 160.0
    result = scripted_run(biped, [Push(100.0, 0.05, 0.02)], commanded=over, verdict=verdict)
    if verdict == "commanded":
        assert not result.recovered and result.reason == "commanded u/wrench violate (11) by 10 at t=0.001 s"
        assert len(result.log.t) == 1
    else:
        assert result.recovered and result.commanded_violation == pytest.approx(10.0, abs=1e-12)


def test_a_push_run_lasts_at_most_two_step_times_per_step_it_may_take(biped):
    """A walk that never steps again: the run is cut at end + (max_steps_after + 1) 2 T* (here 0.07 + 2 * 0.4 s)."""
    config = replace(DEFAULT, push=replace(DEFAULT.push, max_steps_after=1))
    result = pushes_run([Push(100.0, 0.05, 0.02)], "both", config, biped, FAMILY, plant=ScriptedPlant(),
                        controller_factory=lambda *args: WalkingController())
    assert result.steps_after_push == 0 and len(result.log.t) == 870
    assert result.log.t[-1] == pytest.approx(0.869, abs=1e-12)


@pytest.mark.parametrize("verdict", ["commanded", "physical"])
def test_a_push_run_reports_the_largest_foot_tilt_and_slip_a_plant_measured(biped, verdict):
    """On a plant that measures its foot: the largest |pitch| and |slip| over the run (here at its last tick)."""
    result = scripted_run(biped, [Push(100.0, 0.05, 0.02)], foot=True, verdict=verdict)
    assert result.recovered
    assert result.foot_tilt == pytest.approx(0.02 * result.log.t[-1], abs=1e-15)
    assert result.slip == pytest.approx(0.01 * result.log.t[-1], abs=1e-15)


def test_a_touchdown_within_1e_12_s_of_the_ticks_end_ends_the_tick(biped):
    """No sliver period: a touchdown 1e-12 s (exactly, in floats) before the tick's end finishes that tick.

    A period of 2e-12 s makes the remainder exactly 1e-12 s: the next hold runs to the next
    tick's end, so the plant steps twice, not three times.
    """
    class Tiny(ScriptedPlant):
        dt = 2e-12

    plant = Tiny(touchdowns=(1e-12,))
    assert plant.dt - 1e-12 == 1e-12
    log = simulate(biped, plant, ConstantTorque(np.zeros(5)), State("left", 0.0, POSE, RATES), 4e-12)
    assert plant.calls == [(0.0, 2e-12), (1e-12, 4e-12)] and len(log.t) == 2


def test_a_measurement_a_plant_stops_reporting_is_logged_as_nan(biped):
    """The log's plant measurements are named by the first step; a later step that lacks one logs NaN, as floats."""
    class Partial(ScriptedPlant):
        def step(self, u, t_end):
            step = super().step(u, t_end)
            extra = {"foot_pitch": 0.5} if len(self.calls) == 1 else {}
            return replace(step, plant={**step.plant, **extra})

    log = simulate(biped, Partial(), ConstantTorque(np.zeros(5)), State("left", 0.0, POSE, RATES), 3e-3)
    assert set(log.plant) == {"slip", "foot_pitch"} and log.plant["foot_pitch"].dtype == np.float64
    np.testing.assert_array_equal(log.plant["foot_pitch"], [0.5, np.nan, np.nan])
    np.testing.assert_allclose(log.plant["slip"], [0.0, 1e-3, 2e-3], rtol=0, atol=1e-15)


@pytest.mark.parametrize(("torque", "violates"), [(150.0, False), (-150.0, False), (150.0 + 1e-9, False),
                                                 (150.0 + 1e-6, True)])
def test_a_torque_exactly_at_its_limit_is_no_violation(biped, torque, violates):
    """(11) allows |u| = 150 N m exactly, and 1e-9 N m of round-off slack beyond; 1e-6 N m more breaks it."""
    u = np.array([0.0, 0.0, torque, 0.0, 0.0])
    log = simulate(biped, ScriptedPlant(), ConstantTorque(u), State("left", 0.0, POSE, RATES), 3e-3)
    np.testing.assert_array_equal(log.violation, [violates] * 3)
    assert [e.kind for e in log.events] == (["violation"] if violates else [])


def test_a_push_run_hands_its_pushes_to_the_plant_and_its_steps_to_the_physical_verdict(biped):
    """The plant gets the pushes; the physical verdict sees each step: a pulling foot over [0.1, 0.2) s fails it.

    A normal force of -10 N breaks f_n >= 0 by 10 N at the first pulling tick, which only the
    step hook can see (the controller commands a quiet 500 N).
    """
    pushes = [Push(100.0, 0.05, 0.02), Push(50.0, 0.3, 0.02)]
    plant = ScriptedPlant(touchdowns=LANDINGS)
    assert scripted_run(biped, pushes, plant=plant).recovered and plant.pushes == tuple(pushes)
    pulling = ScriptedPlant(touchdowns=LANDINGS, pulling=((0.1, 0.2),))
    result = scripted_run(biped, pushes, plant=pulling, verdict="physical")
    assert not result.recovered and result.reason == "simulated u/wrench violate (11) by 10 at t=0.100 s"


def test_a_fall_that_says_why_is_reported_by_its_why(biped):
    """A fall event with a 'why': the reason quotes it, not the whole info."""
    plant = ScriptedPlant(touchdowns=LANDINGS, scuff=0.3, fall=("fall", {"why": "hip at 0.400 m, below 0.5 m"}))
    result = scripted_run(biped, [Push(100.0, 0.05, 0.02)], plant=plant)
    assert result.reason == "fall at t=0.301 s: hip at 0.400 m, below 0.5 m"


def test_a_push_run_given_only_the_robot_loads_the_robot_and_family_together(biped):
    """Without a family, ``pushes_run`` loads both (``load_setup`` on its config) and judges by that family's p1*."""
    from planar_biped.experiments import load_setup

    config = replace(DEFAULT, push=replace(DEFAULT.push, max_steps_after=1))
    seen = []

    def factory(b, family, strategy, c):
        seen.append((b, family, c))
        return WalkingController()

    result = pushes_run([Push(100.0, 0.05, 0.02)], "both", config, biped, None,
                        plant=ScriptedPlant(touchdowns=LANDINGS), controller_factory=factory)
    loaded_biped, family = load_setup(config=config)
    assert seen == [(loaded_biped, family, config)]
    assert result.reason == (f"not back to nominal after 1 steps: p1 - p1* = {P1_STAR - family.p1_star:+.4f} m, "
                             "p2_dot = 1.000")


def test_the_cop_is_taken_wherever_the_foot_presses_and_nan_elsewhere_without_warnings(biped):
    """CoP = -m_y / f_n for any f_n > 0 (0.5 N included, either sign of m_y); NaN for f_n <= 0, silently."""
    import warnings

    wrenches = [(0.0, 500.0, -5.0), (0.0, 0.5, -0.01), (0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, -3.0, 1.0)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = simulate(biped, ScriptedPlant(wrenches=wrenches), Hooks(), State("left", 0.0, POSE, RATES), 5e-3)
    np.testing.assert_allclose(log.cop[:2], [0.01, 0.02], rtol=0, atol=1e-15)
    assert np.isnan(log.cop[2:]).all()


def test_a_massive_swing_foots_ankle_torque_is_logged_and_judged_with_the_others():
    """G1's sixth torque (the swing ankle's, limit 35 N m) joins u in the log's check of (11)."""
    g1 = Biped("g1")
    torques = [0.0, 20.0, 35.0, -36.0, float("nan")]  # NaN: not reported, read as 0

    class AnklePlant(ScriptedPlant):
        def step(self, u, t_end):
            out = super().step(u, t_end)
            return replace(out, swing_ankle_torque=torques[len(self.calls) - 1])

    log = simulate(g1, AnklePlant(), Hooks(), State("left", 0.0, POSE, RATES), 5e-3)
    np.testing.assert_array_equal(log.swing_ankle_torque, torques)
    np.testing.assert_array_equal(log.violation, [False, False, False, True, False])


class PlainInfo(Recording):
    """A controller whose ``info()`` is not a NamedTuple (no field names to log)."""

    def info(self):
        """A plain tuple."""
        return (len(self.asked), 0.0)


@pytest.mark.parametrize(("make", "fields"), [(PlainInfo, set()), (Recording, {"calls", "t"})])
def test_one_tick_logs_a_named_info_by_field_and_an_unnamed_one_not_at_all(biped, make, fields):
    """The log's ``controller`` columns come from the first tick's info field names; a plain tuple gives none."""
    # A fresh controller per run: it counts its calls, and a test may run twice in one process.
    log = simulate(biped, ScriptedPlant(), make(), State("left", 0.0, POSE, RATES), 1e-3)
    assert len(log.t) == 1 and set(log.controller) == fields
    if fields:
        np.testing.assert_array_equal(log.controller["calls"], [1])


def test_a_bracket_already_within_the_event_tolerance_is_the_touchdown_at_its_end(biped):
    """The touchdown search returns the bracket's end, where the sole is on the ground, when the bracket is tiny."""
    plant = RigidPlant(biped, DEFAULT.sim)
    t1 = 0.5 * DEFAULT.sim.event_tol
    # The height is negative at t1 (the sole has landed) and positive at 0: t1 is the answer.
    found = plant._locate_touchdown(0.0, t1, lambda c: ("motion at", c), lambda m: -1.0, 1.0)
    assert found == (t1, ("motion at", t1))


@pytest.mark.parametrize("root", [0.3, 0.5])
def test_the_touchdown_search_finds_the_root_of_a_linear_height(biped, root):
    """Illinois on h(t) = root - t, bracketed by (0, 1]: the root to the event tolerance, from below ground.

    For 0.5 the first secant step lands on the root exactly (h = 0 is on the ground); from
    there the search halves its bracket (about 40 evaluations over (0, 1] to 1e-12 s), never
    re-evaluating the same end and never leaving the bracket.
    """
    plant = RigidPlant(biped, DEFAULT.sim)
    calls = []
    t, motion = plant._locate_touchdown(0.0, 1.0, lambda c: calls.append(c) or c, lambda m: root - m, root)
    assert motion == t and root <= t <= root + DEFAULT.sim.event_tol
    assert len(calls) <= 45 and all(0.0 < c <= 1.0 for c in calls)


@pytest.mark.parametrize(("height", "root", "most"), [
    (lambda t: math.cos(3.0 * t) - 0.5, math.pi / 9.0, 10),
    (lambda t: 0.3 - math.sqrt(t), 0.09, 12),  # steep at 0: the upper end would stick without Illinois
    (lambda t: 0.5 - t**4, 0.5**0.25, 14),  # steep at 1: the lower end would stick without Illinois
])
def test_the_touchdown_search_converges_superlinearly_on_a_curved_height(biped, height, root, most):
    """Illinois on a curved height bracketed by (0, 1]: to the event tolerance in a dozen evaluations at most.

    Bisection would need about 40, and so would a secant step that left the bracket or were
    mis-formed; plain regula falsi, halving neither end's height, stalls on the sticking end.
    """
    plant = RigidPlant(biped, DEFAULT.sim)
    calls = []
    t, motion = plant._locate_touchdown(0.0, 1.0, lambda c: calls.append(c) or c, height, height(0.0))
    assert motion == t and height(t) <= 0.0 and abs(t - root) <= DEFAULT.sim.event_tol
    assert len(calls) <= most


def test_push_run_loads_the_setup_when_only_the_robot_is_given(biped):
    """``push_run(biped=...)`` without a family loads the robot's own: the same run as with both given."""
    from planar_biped.experiments.setup import load_setup

    robot, family = load_setup()
    alone = push_run(50.0, "none", biped=robot)
    both = push_run(50.0, "none", biped=robot, family=family)
    what = ("recovered", "reason", "steps_after_push")
    assert [getattr(alone, k) for k in what] == [getattr(both, k) for k in what]
    assert alone.p1_final == both.p1_final and alone.commanded_violation == both.commanded_violation


@pytest.mark.parametrize("verdict", ["commanded", "physical"])
def test_push_run_judges_by_the_verdict_it_is_given(verdict):
    """The verdict named reaches the run: the result says which one judged it."""
    assert push_run(50.0, "none", verdict=verdict).verdict == verdict
