"""The compiled plant and tick (``model.compiled``, ``control.tracking.tick``) against Pinocchio.

Kernel by kernel, then tick by tick, then whole runs. The kernels are generated from the
stance model's own Pinocchio tree, so they must agree with ``pin.rnea``, ``pin.crba`` and
``StanceModel.accelerations`` to round-off (1e-9 asked; about 1e-12 seen) at any state, for
biped7's massless feet (5 joints) and G1's massive ones (6, the swing ankle slaved). Whole
runs then go through ``RigidPlant(compiled=True)`` / ``AdaptiveController(compiled=True)`` and
the Pinocchio reference paths (``compiled=False``).

Tolerances on whole runs: the two paths differ by ~1e-15 per operation, and each touchdown
is located to ``SimConfig.event_tol`` = 1e-12 s by an Illinois iteration whose last bracket
can end on either side of that tolerance; a shift of a touchdown by 1e-9 s (the former
tolerance) moves the post-impact state by (joint rates ~3 rad/s) x 1e-9 s ~ 3e-9 rad and the
rates by (accelerations ~30 rad/s^2) x 1e-9 s ~ 3e-8 rad/s, which the walk carries on. The
bounds below are 30x those, 1e-7 rad and 1e-6 rad/s, touchdown times within 10 event_tol;
torques and wrenches, whose accelerations reach 1e3 rad/s^2, within 1e-3 N or N m (2.5e-6
of the robot's weight).
"""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.config import DEFAULT
from planar_biped.control import QPStatus
from planar_biped.errors import StateError
from planar_biped.experiments import load_setup, push_run, steady_walk
from planar_biped.model import SIDES, Biped
from planar_biped.model.compiled import CompiledStance
from planar_biped.sim import Push, State
from planar_biped.sim.rigid import RigidPlant

#: Kernels against Pinocchio, per entry [N, N m, kg m^2, rad/s^2, m].
KERNEL_TOL = 1e-9
#: Whole runs, compiled against Pinocchio (module docstring): angles [rad], rates [rad/s],
#: torques and wrench [N, N m], touchdown times [s].
RUN_TOL = {"q1": 1e-7, "dq1": 1e-6, "u": 1e-3, "wrench": 1e-3, "t": 10 * DEFAULT.sim.event_tol}


@pytest.fixture(scope="module", params=["biped7", "g1"])
def robot(request):
    biped = Biped(request.param)
    config = biped.configure()
    return (request.param, *load_setup(request.param, None, config), config)


def random_joint_state(rng, nj):
    q = np.concatenate([np.zeros(3), rng.uniform(-1.0, 1.0, nj)])
    v = np.concatenate([np.zeros(3), rng.normal(0.0, 3.0, nj)])
    return q, v


@pytest.mark.parametrize("side", SIDES)
def test_rnea_and_crba_are_pinocchios(robot, side, rng):
    _, biped, _, _ = robot
    stance = biped.stance[side]
    kernels = CompiledStance(stance)
    data = stance.floating.createData()
    for _ in range(20):
        q, v = random_joint_state(rng, stance.nj)
        a = rng.normal(0.0, 30.0, stance.floating.nv)  # the base's too: the wrench of a moving foot
        np.testing.assert_allclose(kernels.rnea(q, v, a), pin.rnea(stance.floating, data, q, v, a),
                                   rtol=0, atol=KERNEL_TOL)
        M = pin.crba(stance.floating, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(kernels.crba(q), M[3:, 3:], rtol=0, atol=KERNEL_TOL)
        # The controller's affine maps (7)-(8) read the base's rows too.
        np.testing.assert_allclose(kernels.crba_columns(q), M[:, 3:], rtol=0, atol=KERNEL_TOL)


@pytest.mark.parametrize("side", SIDES)
def test_accelerations_are_pinocchios_aba_with_the_slaved_ankle_and_a_push(robot, side, rng):
    _, biped, _, _ = robot
    stance = biped.stance[side]
    kernels = CompiledStance(stance)
    for k in range(20):
        q, v = rng.uniform(-1.0, 1.0, 5), rng.normal(0.0, 3.0, 5)
        tau = np.append(rng.normal(0.0, 60.0, 5), np.zeros(stance.nj - 5))
        push = rng.normal(0.0, 300.0, 2) if k % 2 else None
        a, ankle = kernels.accelerations(q, v, tau, push)
        if push is not None:
            stance.q[3:] = stance.joints(q)
            tau = tau + stance.trunk_com_jacobian()[:, 3:].T @ push
        a_ref, ankle_ref = stance.accelerations(q, v, tau)
        np.testing.assert_allclose(a, a_ref, rtol=0, atol=KERNEL_TOL)
        assert ankle == pytest.approx(ankle_ref, abs=KERNEL_TOL)
        if stance.nj == 5:
            np.testing.assert_allclose(a, pin.aba(stance.fixed, stance.fixed.createData(), q, v, tau),
                                       rtol=0, atol=KERNEL_TOL)
            assert ankle == 0.0
        else:
            assert abs(ankle) > 1e-3  # the foot really needs its ankle


def one_step(biped, compiled, state, u, pushes, t_end):
    plant = RigidPlant(biped, DEFAULT.sim, compiled=compiled)
    plant.reset(state, pushes)
    return plant.step(u, t_end)


@pytest.mark.parametrize("side", SIDES)
def test_one_step_gives_pinocchios_state_wrench_and_heights(robot, side, rng):
    """A hold interval cut by a push's start, from random states: the same motion, wrench, ankle torque, heights."""
    _, biped, family, _ = robot
    q0, dq0 = family.initial_state()
    for _ in range(5):
        state = State(side, 0.0, q0 + rng.normal(0.0, 0.05, 5), dq0 + rng.normal(0.0, 0.3, 5))
        u = rng.normal(0.0, 40.0, 5)
        pushes = [Push(400.0, 4e-4, 0.01, (0.6, 0.8))]
        for t_end in (3e-4, 1e-3):  # before the push, then across its start
            fast, ref = (one_step(biped, c, state, u, pushes, t_end) for c in (True, False))
            assert fast.touchdown is None and ref.touchdown is None and fast.t == ref.t == t_end
            np.testing.assert_allclose(fast.state.q1, ref.state.q1, rtol=0, atol=1e-13)
            np.testing.assert_allclose(fast.state.dq1, ref.state.dq1, rtol=0, atol=1e-11)
            np.testing.assert_allclose(fast.wrench, ref.wrench, rtol=0, atol=KERNEL_TOL)
            assert fast.swing_ankle_torque == pytest.approx(ref.swing_ankle_torque, abs=KERNEL_TOL)
            np.testing.assert_array_equal(fast.push, ref.push)


def test_one_step_rejects_non_finite_torques(biped):
    plant = RigidPlant(biped, DEFAULT.sim)
    _, family = load_setup()
    plant.reset(State("left", 0.0, *family.initial_state()))
    with pytest.raises(StateError, match="invalid torques"):
        plant.step(np.array([0.0, np.nan, 0.0, 0.0, 0.0]), 1e-3)
    with pytest.raises(StateError, match="invalid torques"):
        plant.step(np.zeros(4), 1e-3)


def compare_logs(fast, ref):
    assert len(fast.t) == len(ref.t)
    np.testing.assert_allclose(fast.t, ref.t, rtol=0, atol=RUN_TOL["t"])
    assert list(fast.side) == list(ref.side)
    for key in ("q1", "dq1", "u", "wrench"):
        np.testing.assert_allclose(getattr(fast, key), getattr(ref, key), rtol=0, atol=RUN_TOL[key], err_msg=key)
    np.testing.assert_allclose([e.t for e in fast.touchdowns()], [e.t for e in ref.touchdowns()],
                               rtol=0, atol=RUN_TOL["t"])
    assert [e.kind for e in fast.events] == [e.kind for e in ref.events]


@pytest.mark.slow
def test_a_walk_is_pinocchios_walk(robot):
    """Six steps under 'both', compiled and Pinocchio: same ticks, events, states within RUN_TOL."""
    _, biped, family, config = robot
    runs = [steady_walk(6, "both", config=config, biped=biped, family=family,
                        plant=RigidPlant(biped, config.sim, compiled=c)) for c in (True, False)]
    compare_logs(runs[0].log, runs[1].log)
    assert runs[0].tracking_error == pytest.approx(runs[1].tracking_error, rel=1e-3)


@pytest.mark.slow
def test_a_push_is_pinocchios_push(robot):
    """The same recovered push (biped7 600 N, G1 300 N) through both paths: same verdict and run."""
    name, biped, family, config = robot
    force = 600.0 if name == "biped7" else 300.0
    runs = [push_run(force, "both", config=config, biped=biped, family=family,
                     plant=RigidPlant(biped, config.sim, compiled=c)) for c in (True, False)]
    assert runs[0].recovered and runs[1].recovered
    assert runs[0].steps_after_push == runs[1].steps_after_push
    assert runs[0].physical_violation == pytest.approx(runs[1].physical_violation, abs=RUN_TOL["wrench"])
    compare_logs(runs[0].log, runs[1].log)


def _walk_bytes(robot: str) -> bytes:
    """A short walk on the compiled plant, as bytes (run here or in a worker process)."""
    biped = Biped(robot)
    config = biped.configure()
    b, family = load_setup(robot, None, config)
    log = steady_walk(2, "both", config=config, biped=b, family=family).log
    return pickle.dumps((log.t, log.q1, log.dq1, log.u, log.wrench))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["biped7", "g1"])
def test_the_compiled_plant_is_deterministic_here_and_in_workers(name):
    here = [_walk_bytes(name) for _ in range(2)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        there = list(pool.map(_walk_bytes, [name, name]))
    assert here[0] == here[1] == there[0] == there[1]


def _controllers(biped, family, config, strategy):
    from planar_biped.control import AdaptiveController

    return [AdaptiveController(biped, family, strategy, config.control, config.sim.dt, compiled=c)
            for c in (True, False)]


@pytest.mark.parametrize("strategy", ["none", "p1", "p2", "both"])
def test_the_compiled_tick_is_the_pinocchio_tick(robot, strategy, rng):
    """The controller's one compiled call against its Pinocchio path (``pin.crba`` + ``pin.rnea``).

    Tick by tick from the same p, p_dot, p_ddot and state: the same rows of (15) and skip
    decisions, then the same p_ddot and torques whenever (17) is feasible (a relaxed QP's
    least-violating point is not continuous in its rows: only its rows are compared).
    """
    _, biped, family, config = robot
    statuses = set()
    for k in range(30):
        fast, ref = _controllers(biped, family, config, strategy)
        assert fast.compiled and not ref.compiled
        p = (family.p1_star + rng.normal(0.0, 0.01), rng.uniform(0.0, family.T_star))
        dp, ddp, t0 = (rng.normal(0.0, 0.05), 1.0 + rng.normal(0.0, 0.05)), tuple(rng.normal(0.0, 1.0, 2)), 0.2
        qd, J, _ = family.evaluate(p, dp)
        scale = 0.0 if k < 10 else 0.1 if k < 20 else 1.0  # some far enough from the reference for (15) to bind
        state = State(SIDES[k % 2], 0.0, qd + rng.normal(0.0, 0.02 * scale, 5), J @ dp + rng.normal(0.0, scale, 5))
        t = t0 + (3e-4 if k % 3 == 0 else 1e-3)  # some ticks start mid-interval, as after an impact
        for c in (fast, ref):
            c.reset(np.array(p), np.array(dp), t=t0)
            c.ddp = np.array(ddp)
        u_fast, u_ref = fast.torque(t, state), ref.torque(t, state)
        info_fast, info_ref = fast.info(), ref.info()
        assert info_fast.qp_status == info_ref.qp_status
        statuses.add((int(info_fast.qp_status), fast.free != () and not fast.qp.pristine))
        np.testing.assert_allclose(fast.p, ref.p, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fast.dp, ref.dp, rtol=0, atol=1e-15)
        if fast.free:
            np.testing.assert_allclose(fast._C, ref._C, rtol=1e-12, atol=KERNEL_TOL)
            np.testing.assert_allclose(fast._d, ref._d, rtol=1e-12, atol=KERNEL_TOL)
            np.testing.assert_array_equal(fast._x_ref, ref._x_ref)
            assert fast.qp.pristine == ref.qp.pristine  # the same skip decision
        if info_fast.qp_status != QPStatus.RELAXED:
            np.testing.assert_allclose(fast.ddp, ref.ddp, rtol=0, atol=1e-7)
            np.testing.assert_allclose(u_fast, u_ref, rtol=0, atol=1e-5)
            np.testing.assert_allclose(info_fast.commanded, info_ref.commanded, rtol=0, atol=1e-5)
    if strategy != "none":  # skipped, solved by ProxSuite, relaxed: every branch was taken
        assert statuses == {(QPStatus.SOLVED, False), (QPStatus.SOLVED, True), (QPStatus.RELAXED, True)}


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["none", "both"])
def test_a_push_through_the_compiled_controller_is_the_pinocchio_controllers(robot, strategy):
    """Whole pushes (biped7 600 N, G1 300 N) with each controller path on the Pinocchio plant: same run."""
    name, biped, family, config = robot
    force = (600.0 if name == "biped7" else 300.0) if strategy == "both" else 50.0

    def factory(compiled):
        def build(biped, family, strategy, config):
            from planar_biped.control import AdaptiveController

            return AdaptiveController(biped, family, strategy, config.control, config.sim.dt, compiled=compiled)
        return build

    runs = [push_run(force, strategy, config=config, biped=biped, family=family, controller_factory=factory(c),
                     plant=RigidPlant(biped, config.sim, compiled=False)) for c in (True, False)]
    assert runs[0].recovered == runs[1].recovered
    compare_logs(runs[0].log, runs[1].log)
    np.testing.assert_array_equal(runs[0].log.controller["qp_status"], runs[1].log.controller["qp_status"])


@pytest.mark.slow
def test_steady_walking_prints_the_same_tracking_error_on_every_path():
    """20 steps under 'both': 2.9438e-06 rad whichever of the controller and the plant is compiled.

    With touchdowns located to ``SimConfig.event_tol`` = 1e-12 s the paths differ by ~1e-12 rad;
    the former 1e-9 s left ~1.5e-9 rad of touchdown-location noise in this number's 4th digit
    (2.9454e-06 on the Pinocchio path, 2.9467e-06 on the compiled one).
    """
    biped, family = load_setup()
    config = DEFAULT
    printed = set()
    for controller_compiled, plant_compiled in ((True, True), (False, False), (True, False), (False, True)):
        from planar_biped.control import AdaptiveController

        def build(biped, family, strategy, config, c=controller_compiled):
            return AdaptiveController(biped, family, strategy, config.control, config.sim.dt, compiled=c)

        walk = steady_walk(20, "both", config=config, biped=biped, family=family, controller_factory=build,
                           plant=RigidPlant(biped, config.sim, compiled=plant_compiled))
        printed.add(f"{walk.tracking_error:.4e}")
    assert printed == {"2.9438e-06"}
