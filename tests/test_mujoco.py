"""MuJoCo as an independent engine: its model against Pinocchio's, standing, walking, pushes, resuming, the QP."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from proxsuite import proxqp

from planar_biped.config import DEFAULT
from planar_biped.control.qp import AccelerationQP, QPStatus
from planar_biped.errors import ParameterError
from planar_biped.experiments import (
    adaptive_controller,
    initial_state,
    load_setup,
    make_plant,
    push_run,
    run_trial,
    steady_walk,
    tracking_error,
)
from planar_biped.experiments.closed_loop import walk_until
from planar_biped.experiments.push import protocol_push
from planar_biped.experiments.sweep import TrialSpec
from planar_biped.model import State
from planar_biped.model.impact import impact
from planar_biped.robots import BIPED7_FAMILY, BIPED7_URDF
from planar_biped.sim import ConstantTorque, simulate
from planar_biped.sim.mujoco import MuJoCoPlant, StanceProjection, build_model
from planar_biped.viz import resample

#: The model's feet are massless; MuJoCo needs some mass: this one is negligible.
NEGLIGIBLE = replace(DEFAULT.mujoco, foot_mass=1e-9)


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def mass_matrix_and_bias(model, q, v):
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, v
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M, data.qfrc_bias.copy()


@pytest.mark.parametrize("config, tol", [(NEGLIGIBLE, (1e-8, 1e-8)), (DEFAULT.mujoco, (3e-3, 1e-2))])
def test_mass_matrix_and_bias_forces_match_pinocchio(biped, rng, config, tol):
    """The generated model is the URDF's: to 1e-8 with negligible feet; 0.05 kg feet cost 0.25 % of M, 0.6 % of h."""
    model = build_model(biped, config)
    data = biped.full.createData()
    worst = np.zeros(2)
    for _ in range(20):
        q, v = rng.uniform(-1.0, 1.0, biped.full.nq), rng.uniform(-3.0, 3.0, biped.full.nv)
        M, bias = mass_matrix_and_bias(model, q, v)
        M_pin = pin.crba(biped.full, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        bias_pin = pin.rnea(biped.full, data, q, v, np.zeros(biped.full.nv))
        worst = np.maximum(worst, [np.max(np.abs(M - M_pin)) / np.max(np.abs(M_pin)),
                                   np.max(np.abs(bias - bias_pin)) / np.max(np.abs(bias_pin))])
    assert np.all(worst < tol), worst
    if config.foot_mass > 1e-6:  # the error really is the feet's mass
        assert np.all(worst > 0.1 * np.array(tol)), worst


@pytest.mark.parametrize("config, tol", [(NEGLIGIBLE, 1e-4), (DEFAULT.mujoco, 1e-3)])
def test_standing_on_one_flat_foot_carries_the_weight(biped, config, tol):
    """Held by the rigid model's own gravity torques, the robot stands: the floor carries its weight."""
    q1 = np.array([-0.05, 0.1, -0.05, 0.25, 0.3])  # the centre of mass 1.8 cm behind the sole, over the foot
    u, wrench = biped.stance["left"].inverse_dynamics(q1, np.zeros(5), np.zeros(5))
    plant = MuJoCoPlant(biped, config)
    log = simulate(biped, plant, ConstantTorque(u), State("left", 0.0, q1, np.zeros(5)), 0.1)
    weight = plant.total_mass * -biped.full.gravity.linear[2]
    settled = log.t >= 0.05  # the contact settles from its initial depth within tens of milliseconds
    assert abs(plant.total_mass - biped.mass - 2 * config.foot_mass) < 1e-9
    np.testing.assert_allclose(log.wrench[settled, 1], weight, rtol=tol)
    np.testing.assert_allclose(log.wrench[settled, 2], wrench[2], rtol=10 * tol)  # the same centre of pressure
    assert np.max(np.abs(log.wrench[settled, 0])) < tol * weight
    assert np.max(np.abs(log.plant["foot_pitch"])) < 1e-4 and np.max(np.abs(log.q1[-1] - q1)) < 1e-3


def test_the_stance_projection_is_the_impact_law(biped, setup):
    """Projecting the pre-impact velocity with the landing ankle held still gives (6)'s post-impact velocity."""
    _, family = setup
    q1, J, _ = family.evaluate((family.p1_star, family.T_star), (0.0, 1.0))  # the end of a left step
    dq1 = J @ np.array([0.0, 1.0])
    expected = impact(biped.stance["left"], q1, dq1)  # the stance model's KKT solve, relabelled
    q, v = biped.full_state("left", 0.0, q1, dq1)
    p = StanceProjection(biped)("right", q, v)  # the full model's projection, the right ankle held
    index = {name: biped.full.joints[biped.full.getJointId(name)].idx_v
             for name in ("right_hip", "right_knee", "left_hip", "left_knee")}
    # The relabelled q1 rates, the right foot now the stance foot, from the heavy links as the plant reads them.
    dq1_plus = np.array([-(p[2] + p[index["right_hip"]] + p[index["right_knee"]]), p[index["right_knee"]],
                         p[index["right_hip"]], p[index["left_hip"]], p[index["left_knee"]]])
    assert np.max(np.abs(expected.dq1 - expected.dq1.mean())) > 0.5  # a real impact
    np.testing.assert_allclose(dq1_plus, expected.dq1, atol=1e-9)
    # A velocity the model can represent (the stance ankle still) is left as it is.
    np.testing.assert_allclose(StanceProjection(biped)("left", q, v), v, atol=1e-12)


def test_bad_settings_are_one_clear_error(biped):
    with pytest.raises(ParameterError, match="integrator"):
        MuJoCoPlant(biped, replace(DEFAULT.mujoco, integrator="verlet"))
    with pytest.raises(ParameterError, match="whole multiple"):
        MuJoCoPlant(biped, replace(DEFAULT.mujoco, timestep=3e-4))
    with pytest.raises(ParameterError, match="velocity_estimate"):
        MuJoCoPlant(biped, replace(DEFAULT.mujoco, velocity_estimate="guess"))
    with pytest.raises(ParameterError, match="engine"):
        make_plant("bullet", biped, DEFAULT)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["none", "p1", "p2", "both"])
def test_the_adaptive_controller_walks_20_steps_on_mujoco(setup, strategy):
    biped, family = setup
    walk = steady_walk(20, strategy, DEFAULT, biped, family, plant=make_plant("mujoco", biped, DEFAULT))
    log = walk.log
    touchdowns = log.touchdowns()
    assert len(touchdowns) == 20 and log.fell() is None
    step_times = np.diff([e.t for e in touchdowns])
    steps = np.array([e.info["step"] for e in touchdowns])
    # Within 1 % of the model's gait, tracked to a centimetre-radian, the foot flat and put.
    np.testing.assert_allclose(step_times, family.T_star, rtol=0.01)
    np.testing.assert_allclose(steps, family.p1_star, rtol=0.01)
    assert 1e-4 < walk.tracking_error < 1e-2  # far from the rigid plant's 3e-6: another engine
    assert np.max(np.abs(log.plant["foot_pitch"])) < 0.05 and np.max(np.abs(log.plant["slip"])) < 0.01
    landings = [e for e in log.events if e.kind == "landing"]
    assert len(landings) == 19  # the run ends at the 20th touchdown, before that landing settles
    rigid = np.array(family.gaits[0].impulse)  # the impact law (6) at the preferred gait's landing
    for e in landings:  # a soft impact of a few milliseconds, inside the cone, carrying (6)'s normal impulse
        assert 0.0 < e.info["duration"] <= DEFAULT.mujoco.settle_time
        assert e.info["friction_ratio"] < DEFAULT.contact.mu
        assert abs(e.info["impulse"][1] / rigid[1] - 1.0) < 0.15
    assert abs(np.mean([e.info["impulse"][1] for e in landings]) / rigid[1] - 1.0) < 0.05


@pytest.mark.slow
def test_a_resumed_mujoco_run_is_bitwise_a_run_from_rest(setup):
    """The sweep's saved walk to the push, on MuJoCo (the QP was active on the way: its solvers are replayed)."""
    biped, family = setup
    t_push = protocol_push(900.0, family.T_star).start
    start = walk_until(biped, family, "both", DEFAULT, t_push, plant=make_plant("mujoco", biped, DEFAULT))
    full = push_run(900.0, "both", biped=biped, family=family, plant=make_plant("mujoco", biped, DEFAULT),
                    verdict="physical")
    resumed = push_run(900.0, "both", biped=biped, family=family, plant=make_plant("mujoco", biped, DEFAULT),
                       verdict="physical", start=start)
    i0 = int(np.searchsorted(full.log.t, start.t))
    assert resumed.log.t[0] == full.log.t[i0] == start.t
    for name in ("q1", "dq1", "u", "wrench"):
        np.testing.assert_array_equal(getattr(resumed.log, name), getattr(full.log, name)[i0:])
    for name, values in full.log.plant.items():
        np.testing.assert_array_equal(resumed.log.plant[name], values[i0:])
    np.testing.assert_array_equal(resumed.log.controller["p"], full.log.controller["p"][i0:])
    assert (resumed.recovered, resumed.reason) == (full.recovered, full.reason)


@pytest.mark.slow
def test_mujoco_trials_are_deterministic_in_any_worker(setup):
    spec = TrialSpec(1200.0, "both", "forward", DEFAULT.push.phase, DEFAULT.push.duration, DEFAULT,
                     str(BIPED7_URDF), str(BIPED7_FAMILY), engine="mujoco", verdict="physical")
    here = run_trial(spec)
    with ProcessPoolExecutor(max_workers=1) as pool:
        there = pool.submit(run_trial, spec).result()
    assert here == there and here.foot_tilt > 0


@pytest.mark.slow
def test_the_physical_verdict_judges_the_foot_on_mujoco(setup):
    """The same run, judged with a tilt threshold just below and just above the tilt it measured."""
    biped, family = setup
    base = push_run(600.0, "both", biped=biped, family=family, plant=make_plant("mujoco", biped, DEFAULT),
                    verdict="physical")
    assert base.recovered and base.commanded_violation < 0 and 0 < base.foot_tilt < DEFAULT.physical.foot_tilt
    strict = replace(DEFAULT, physical=replace(DEFAULT.physical, foot_tilt=0.9 * base.foot_tilt))
    tipped = push_run(600.0, "both", config=strict, biped=biped, family=family,
                      plant=make_plant("mujoco", biped, strict), verdict="physical")
    assert not tipped.recovered and "tipped" in tipped.reason
    slippery = replace(DEFAULT, physical=replace(DEFAULT.physical, slip=0.9 * base.slip))
    slid = push_run(600.0, "both", config=slippery, biped=biped, family=family,
                    plant=make_plant("mujoco", biped, slippery), verdict="physical")
    assert not slid.recovered and "slipped" in slid.reason


def test_the_physical_verdict_on_the_rigid_plant_is_its_simulated_wrench(setup):
    """Recovered by the paper's verdict, but the simulated wrench left (11) during the push: physically not."""
    biped, family = setup
    commanded = push_run(600.0, "both", biped=biped, family=family)
    physical = push_run(600.0, "both", biped=biped, family=family, verdict="physical")
    assert commanded.recovered and commanded.physical_violation > 1e-3
    assert not physical.recovered and "simulated u/wrench violate (11)" in physical.reason
    # It stops at the first tick the log's own check flags (the run is the same up to there).
    G, g = biped.constraint_rows(0.0)
    rows = np.concatenate([commanded.log.u, commanded.log.wrench], axis=1) @ G.T - g
    first = int(np.argmax(np.max(rows, axis=1) > 1e-6))
    assert f"at t={commanded.log.t[first]:.3f} s" in physical.reason
    assert f"by {np.max(rows[first]):.3g}" in physical.reason
    gentle = push_run(300.0, "both", biped=biped, family=family, verdict="physical")
    assert gentle.recovered and gentle.physical_violation < 0


def least_violating_gradient(x, x_ref, C, d):
    """Gradient of sum (c_i x - d_i)_+^2 + eps |x - x_ref|^2, the slack problem with the slacks eliminated."""
    violation = np.maximum(C @ x - d, 0.0)
    return 2.0 * C.T @ violation + 2.0 * AccelerationQP.SLACK_REG * (x - x_ref)


def test_the_fallback_qp_survives_a_raw_soft_touchdown(setup):
    """The QPs of MuJoCo touchdowns read with raw velocities defeat a warm-started slack QP; ours solves them.

    With the measured (raw) joint rates during a soft landing the QP (17) is infeasible for
    a few ticks after each touchdown. Replayed through the least-violating QP warm-started
    as it was before the fix (no cold retry, no finiteness check, ProxSuite's default
    infeasibility threshold), ProxSuite reports some of
    these always-feasible problems infeasible, or runs out of iterations; ``AccelerationQP``
    returns a finite least-violating p_ddot for each (its gradient vanishes), and the
    controller never emits a non-finite torque.
    """
    biped, family = setup
    config = replace(DEFAULT, mujoco=replace(DEFAULT.mujoco, velocity_estimate="raw"))
    controller = adaptive_controller(biped, family, "both", config)
    controller.qp_recorder = []
    log = simulate(biped, make_plant("mujoco", biped, config), controller, initial_state(family),
                   4.2 * family.T_star)
    assert np.all(np.isfinite(log.u)) and np.all(np.isfinite(log.controller["ddp"]))
    relaxed_t = log.t[log.controller["qp_status"] == QPStatus.RELAXED]
    touchdowns = np.array([e.t for e in log.touchdowns()])
    assert len(relaxed_t) >= 4
    assert all(np.min(t - touchdowns[touchdowns <= t]) < 5e-3 for t in relaxed_t)  # right after touchdowns
    problems = controller.qp_recorder
    n, m = problems[0][0].size, problems[0][1].shape[0]
    ours = AccelerationQP(n, m)
    naive = proxqp.dense.QP(n + m, 0, 2 * m)
    ours._configure(naive)  # the same settings, warm start included...
    naive.settings.eps_primal_inf = 1e-4  # ... but ProxSuite's default infeasibility test, as before the fix
    H = np.diag(np.concatenate([np.full(n, AccelerationQP.SLACK_REG), np.ones(m)]))
    C_slack, d_slack = np.zeros((2 * m, n + m)), np.zeros(2 * m)
    C_slack[:m, n:] = C_slack[m:, n:] = -np.eye(m)
    naive_failures, relaxed = 0, 0
    for x_ref, C, d in problems:
        result = ours.solve(x_ref, C, d)
        assert np.all(np.isfinite(result.x)) and result.converged
        if result.status != QPStatus.RELAXED:
            continue
        relaxed += 1
        assert np.max(np.abs(least_violating_gradient(result.x, x_ref, C, d))) < 1e-6 * (1 + np.abs(d).max())
        g = np.concatenate([-AccelerationQP.SLACK_REG * x_ref, np.zeros(m)])
        C_slack[:m, :n], d_slack[:m] = C, d
        if relaxed == 1:
            naive.init(H, g, None, None, C_slack, np.full(2 * m, -1e20), d_slack)
        else:
            naive.update(g=g, C=C_slack, u=d_slack, update_preconditioner=False)
        naive.solve()
        naive_failures += (naive.results.info.status != proxqp.PROXQP_SOLVED
                           or not np.all(np.isfinite(naive.results.x)))
    assert relaxed == len(relaxed_t) and naive_failures >= 1


def test_the_rigid_path_never_imports_mujoco():
    code = ("import sys; from planar_biped.experiments import push_run; push_run(300.0, 'both'); "
            "assert 'mujoco' not in sys.modules, 'mujoco imported'")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr


def test_a_mujoco_log_tracks_like_a_rigid_one(setup):
    """Logged per tick: the foot's pitch and slip, and MuJoCo's own pose for playback."""
    biped, family = setup
    walk = steady_walk(2, "both", DEFAULT, biped, family, plant=make_plant("mujoco", biped, DEFAULT))
    log = walk.log
    assert set(log.plant) >= {"foot_pitch", "slip", "configuration"}
    assert log.plant["configuration"].shape == (len(log.t), biped.full.nq)
    # The pose the log's q1 and x_sole describe (stance foot flat) is MuJoCo's, to the contact's compliance.
    flat = np.array([biped.full_state(s, x, q)[0] for s, x, q in zip(log.side, log.x_sole, log.q1, strict=True)])
    assert np.max(np.abs(flat - log.plant["configuration"])[:, 2:]) < 0.05
    assert np.max(tracking_error(log, family)) == walk.tracking_error
    # The viewer plays MuJoCo's own pose, and one footprint per stance.
    playback = resample(biped, log, fps=1000.0)
    np.testing.assert_array_equal(playback.q[0], log.plant["configuration"][0])
    assert len(playback.footprints) == 1 + len(log.touchdowns())
