"""The simulator: energy and momentum balances, exact push windows, located touchdowns, falls."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.config import SimConfig
from planar_biped.errors import ParameterError, StateError
from planar_biped.sim import ConstantTorque, Push, Simulator, State

# A crouched single-support posture: the robot sags under gravity but stays up for a while.
POSE = np.array([-0.1, 0.3, -0.2, 0.35, 0.6])


def total_energy(biped, log):
    return np.array([sum(biped.stance[s].energy(q, dq)) for s, q, dq in zip(log.side, log.q1, log.dq1, strict=True)])


def test_passive_motion_conserves_energy_but_for_impact_losses(biped):
    # Swing leg raised high: the robot topples forward and the swing foot lands once.
    pose = np.array([0.0, 0.2, -0.1, 0.8, 1.6])
    log = Simulator(biped, ConstantTorque()).run(State("left", 0.0, pose, np.zeros(5)), 1.0)
    touchdowns = log.touchdowns()
    assert len(touchdowns) >= 1
    energy = total_energy(biped, log)
    lost = np.zeros_like(energy)
    for event in touchdowns:
        assert event.info["energy_loss"] > 0.0
        lost[log.t >= event.t] += event.info["energy_loss"]
    drift = np.max(np.abs(energy + lost - energy[0])) / abs(energy[0])
    assert drift < 1e-6
    assert np.max(np.abs(log.dq1)) > 5.0  # it really moved


def test_work_of_held_torques_equals_energy_change(biped):
    # With torques held constant over each tick, the work of a tick is exactly u . (q(t+dt) - q(t)).
    u = np.array([5.0, -20.0, 10.0, 8.0, -6.0])
    log = Simulator(biped, ConstantTorque(u)).run(State("right", 0.3, POSE, np.zeros(5)), 0.3)
    assert not log.touchdowns()
    energy = total_energy(biped, log)
    work = np.concatenate([[0.0], np.cumsum(np.einsum("ij,ij->i", log.u[:-1], np.diff(log.q1, axis=0)))])
    assert abs(work[-1]) > 1.0
    np.testing.assert_allclose(energy - energy[0], work, atol=1e-7 * abs(energy[0]))


def test_push_changes_generalised_momentum_by_its_impulse(biped):
    """d(M qd)/dt = u - g + C^T qd + J^T F (Pinocchio's C, with dM/dt = C + C^T): integrate along the run.

    The momentum change splits into the push's generalised impulse int J^T F dt and the
    smooth rest; both are integrated with Simpson's rule on the logged states.
    """
    stance = biped.stance["left"]
    dt = 2.5e-4
    push = Push(force=300.0, start=40 * dt, duration=100 * dt, direction=(0.6, 0.8))
    log = Simulator(biped, ConstantTorque(), (push,), SimConfig(dt=dt)).run(
        State("left", 0.0, POSE, np.zeros(5)), 200 * dt)
    times = np.append(log.t, 200 * dt)
    states = [*zip(log.q1, log.dq1, strict=True), (log.final.q1, log.final.dq1)]
    model, data = stance.fixed, stance.fixed.createData()
    sign = np.array([-1.0, -1.0, -1.0, 1.0, 1.0])  # the stance model's coordinates
    momentum, smooth, impulse_rate = [], [], []
    for q, dq in states:
        qs, vs = sign * q, sign * dq
        M = pin.crba(model, data, qs)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, qs, vs)
        momentum.append(M @ vs)
        smooth.append(C.T @ vs - pin.computeGeneralizedGravity(model, data, qs))
        impulse_rate.append(sign * (stance.push_jacobian(q).T @ push.vector))
    momentum, smooth, impulse_rate = map(np.array, (momentum, smooth, impulse_rate))
    pieces = [(0, 40), (40, 140), (140, 200)]
    rest = sum(_simpson(times[i:j + 1], smooth[i:j + 1]) for i, j in pieces)
    impulse = _simpson(times[40:141], impulse_rate[40:141])
    assert np.linalg.norm(impulse) > 1.0
    np.testing.assert_allclose(momentum[-1] - momentum[0], impulse + rest, atol=1e-6 * np.linalg.norm(impulse))
    # The push matters: without its impulse the balance is far off.
    assert np.linalg.norm(momentum[-1] - momentum[0] - rest) > 0.5 * np.linalg.norm(impulse)


def _simpson(t, y):
    """Composite Simpson's rule on an even number of equal intervals."""
    n = len(t) - 1
    assert n % 2 == 0
    h = (t[-1] - t[0]) / n
    return h / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum(axis=0) + 2.0 * y[2:-1:2].sum(axis=0))


def landing_state(biped, height=0.02, down_speed=0.4):
    """A state whose swing foot is ``height`` above the ground, ahead of the stance foot, moving down."""
    stance = biped.stance["left"]
    q = np.array([0.2, 0.05, -0.1, -0.3, 0.1])
    # Swing the swing hip back until the foot is at the requested height (bisection):
    # between -0.4 and -0.15 rad the foot height falls monotonically from 8 cm to 0.6 cm.
    lo, hi = -0.4, -0.15
    for _ in range(80):
        q[3] = 0.5 * (lo + hi)
        if stance.heights(q)[0] > height:
            lo = q[3]
        else:
            hi = q[3]
    _, vel = stance.swing_foot(q, np.array([0, 0, 0, 1.0, 0]))
    dq = np.zeros(5)
    dq[3] = -down_speed / vel[1]
    return State("left", 0.0, q, dq)


@pytest.mark.parametrize("dt", [2e-3, 1e-3, 3e-4])
def test_touchdown_time_does_not_depend_on_step_size(biped, dt):
    state = landing_state(biped)
    reference = Simulator(biped, ConstantTorque(), config=SimConfig(dt=1e-5)).run(state, 0.1).touchdowns()[0]
    found = Simulator(biped, ConstantTorque(), config=SimConfig(dt=dt)).run(state, 0.1).touchdowns()[0]
    assert 0.01 < reference.t < 0.1
    assert abs(found.t - reference.t) < 1e-6


def test_touchdown_relabels_and_lands_flat(biped):
    state = landing_state(biped)
    log = Simulator(biped, ConstantTorque()).run(state, 0.1, stop=lambda t, n: n >= 1)
    event = log.touchdowns()[0]
    assert log.final.side == "right"
    assert log.final.x_sole == pytest.approx(event.info["step"])
    # The new stance foot stays put: the new swing foot is the old stance foot, at x = -step.
    pos, vel = biped.stance["right"].swing_foot(log.final.q1, log.final.dq1)
    np.testing.assert_allclose(pos, [-event.info["step"], 0.0], atol=1e-9)
    assert event.info["impulse"][1] > 0


def test_scuff_is_flagged(biped):
    # The swing foot starts on the ground and is driven down before it ever rose 1 cm.
    state = landing_state(biped, height=0.001, down_speed=0.3)
    log = Simulator(biped, ConstantTorque()).run(state, 0.05)
    assert not log.touchdowns()
    assert log.fell() is not None and log.fell().kind == "scuff"


def test_fall_is_flagged_and_can_stop_the_run(biped):
    log = Simulator(biped, ConstantTorque()).run(State("left", 0.0, POSE, np.zeros(5)), 3.0, stop_on_fall=True)
    fall = log.fell()
    assert fall is not None
    assert log.t[-1] < 3.0 - 1e-3
    assert log.t[-1] <= fall.t + 1e-12


def test_violations_of_11_are_flagged(biped):
    u = np.array([200.0, 0.0, 0.0, 0.0, 0.0])  # beyond the 150 N m bound
    log = Simulator(biped, ConstantTorque(u)).run(State("left", 0.0, POSE, np.zeros(5)), 0.01)
    assert log.violation.all()
    assert [e.kind for e in log.events].count("violation") == 1


def test_bad_input_is_rejected(biped):
    with pytest.raises(StateError):
        State("left", 0.0, np.zeros(4), np.zeros(5))
    with pytest.raises(StateError):
        State("left", 0.0, np.full(5, np.nan), np.zeros(5))
    with pytest.raises(StateError):
        State("middle", 0.0, np.zeros(5), np.zeros(5))
    with pytest.raises(ParameterError):
        Push(force=-1.0, start=0.0, duration=0.1)
    with pytest.raises(ParameterError):
        Push(force=1.0, start=0.0, duration=0.0)
    with pytest.raises(ParameterError):
        Push(force=float("inf"), start=0.0, duration=0.1)
    with pytest.raises(ParameterError):
        Simulator(biped, ConstantTorque()).run(State("left", 0.0, POSE, np.zeros(5)), -1.0)


def test_unchecked_constructors_build_the_same_objects():
    """``State.unchecked`` and ``PlantStep.unchecked`` (a plant's every tick) equal the dataclasses' own."""
    import dataclasses

    from planar_biped.sim.types import PlantStep

    q, dq = np.arange(5.0), -np.arange(5.0)
    state = State("right", 0.3, q, dq)
    fast = State.unchecked("right", 0.3, q, dq)
    assert type(fast) is State and fast.side == "right" and fast.x_sole == 0.3 and fast.q1 is q and fast.dq1 is dq
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.side = "left"  # type: ignore[misc]
    wrench, push = np.array([1.0, 2.0, 3.0]), np.zeros(2)
    for args in ((0.1, state, wrench, push), (0.1, state, wrench, push, None, (), 0.5)):
        a, b = PlantStep(*args), PlantStep.unchecked(*args)
        for f in dataclasses.fields(PlantStep):
            assert getattr(a, f.name) is getattr(b, f.name) or getattr(a, f.name) == getattr(b, f.name) or (
                np.isnan(getattr(a, f.name)) and np.isnan(getattr(b, f.name))), f.name
        with pytest.raises(dataclasses.FrozenInstanceError):
            b.t = 0.0  # type: ignore[misc]


def test_the_loops_finiteness_checks_are_numpys():
    """The closed loop's per-tick checks (a sum of Python floats) flag exactly what ``np.isfinite`` does."""
    from planar_biped.sim.loop import _finite, _finite_vector
    from planar_biped.sim.types import PlantStep

    q, w = np.linspace(-3.0, 3.0, 5), np.array([10.0, 300.0, -2.0])
    good = State.unchecked("left", 0.1, q, q)
    assert _finite_vector(q) and _finite(PlantStep.unchecked(0.0, good, w, np.zeros(2)))
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(5):
            x = q.copy()
            x[i] = bad
            assert not _finite_vector(x)
            assert not _finite(PlantStep.unchecked(0.0, State.unchecked("left", 0.1, x, q), w, np.zeros(2)))
            assert not _finite(PlantStep.unchecked(0.0, State.unchecked("left", 0.1, q, x), w, np.zeros(2)))
        assert not _finite(PlantStep.unchecked(0.0, good, np.array([0.0, bad, 0.0]), np.zeros(2)))
    assert not _finite_vector(np.array([np.inf, -np.inf, 0.0, 0.0, 0.0]))  # inf - inf is NaN, still flagged
    assert _finite_vector([1.0, 2.0]) and not _finite_vector([1.0, np.nan])  # not an array: numpy's own test
