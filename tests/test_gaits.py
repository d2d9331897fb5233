"""Optimal gaits: the CasADi dynamics equal Pinocchio's, and every gait is physical and periodic.

The constraint checks recompute everything with Pinocchio (``StanceModel``) and the
library's impact law, independently of the CasADi expressions the optimiser used.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from planar_biped.config import DEFAULT
from planar_biped.errors import OptimisationError, ParameterError, RobotModelError
from planar_biped.model import STANCE_SIGN, Biped, relabel_positions
from planar_biped.model.casadi_twin import PlanarTree, StanceFunctions
from planar_biped.model.impact import impact
from planar_biped.reference import load_family
from planar_biped.reference.optimize import optimize_fixed

TOL = 1e-8


@pytest.fixture(scope="module")
def family(biped):
    return load_family(biped=biped)


@pytest.fixture(scope="module", params=["biped7", "g1"])
def robot(request):
    """Each shipped robot: (biped, its settings, its committed family); G1 has massive feet."""
    biped = Biped(request.param)
    config = biped.configure(DEFAULT)
    return biped, config, load_family(biped=biped, config=config.gait)


@pytest.fixture(scope="module")
def functions(robot):
    biped = robot[0]
    return StanceFunctions(biped.stance["left"], STANCE_SIGN, biped.foot.ankle_height)


def _states(rng, n=6):
    for _ in range(n):
        yield rng.uniform(-0.8, 0.8, 5), rng.uniform(-3.0, 3.0, 5), rng.uniform(-20.0, 20.0, 5)


def test_planar_rnea_equals_pinocchio_rnea(robot, rng):
    model = robot[0].stance["left"].floating
    data = model.createData()
    tree = PlanarTree(model)
    q, v, a = (ca.SX.sym(n, model.nv) for n in "qva")
    rnea = ca.Function("rnea", [q, v, a], [tree.rnea(q, v, a)])
    for _ in range(8):  # a moving base too: the composite PX-PZ-RY joint is exercised
        qn, vn, an = rng.uniform(-1, 1, model.nq), rng.uniform(-3, 3, model.nv), rng.uniform(-20, 20, model.nv)
        np.testing.assert_allclose(np.array(rnea(qn, vn, an)).ravel(), pin.rnea(model, data, qn, vn, an),
                                   rtol=0, atol=1e-9)


def test_casadi_torques_and_wrench_equal_stance_model(robot, functions, rng):
    stance = robot[0].stance["left"]
    for q1, dq1, ddq1 in _states(rng):
        u, lam = stance.inverse_dynamics(q1, dq1, ddq1)
        uc, lamc = functions.inverse_dynamics(q1, dq1, ddq1)
        np.testing.assert_allclose(np.array(uc).ravel(), u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(lamc).ravel(), lam, rtol=0, atol=1e-9)
        pos, vel = stance.swing_foot(q1, dq1)
        posc, velc = functions.swing_sole(q1, dq1)
        np.testing.assert_allclose(np.array(posc).ravel(), pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(velc).ravel(), vel, rtol=0, atol=1e-12)


def test_casadi_impact_equals_impact_law(robot, functions, rng):
    stance = robot[0].stance["left"]
    for q1, dq1, _ in _states(rng):
        ref = impact(stance, q1, dq1)
        _, impulse, lift, mu = functions.impact(q1, dq1)
        np.testing.assert_allclose(functions.impact_velocity(q1, dq1), ref.dq1, rtol=0, atol=1e-9)
        np.testing.assert_allclose(impulse[:2], ref.impulse, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lift, ref.liftoff_velocity, rtol=0, atol=1e-9)
        assert mu == pytest.approx(ref.ankle_impulse, abs=1e-9)
        if stance.massive_feet:
            assert impulse[2] == pytest.approx(ref.impulse_moment, abs=1e-9)


def test_mass_matrix_is_pinocchio_crba(robot, functions, rng):
    stance = robot[0].stance["left"]
    for q1, _, _ in _states(rng, 3):
        stance.set_state(q1)
        M = pin.crba(stance.floating, stance.floating.createData(), stance.q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(np.array(functions.impact_terms(q1)[0]), M, rtol=0, atol=1e-9)


def test_non_planar_model_is_refused():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "roll")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(RobotModelError, match="not planar|only support"):
        PlanarTree(model)
    tilted = pin.Model()
    placement = pin.SE3(pin.utils.rpyToMatrix(0.3, 0.0, 0.0), np.zeros(3))
    tilted.addJoint(0, pin.JointModelRY(), placement, "tilted")
    with pytest.raises(RobotModelError, match="not planar"):
        PlanarTree(tilted)


def _dense_times(gait, cfg):
    """10x the optimiser's check grid, over the step and its overrun (``GaitConfig.overrun``)."""
    n = cfg.check_factor * cfg.n_nodes * 10
    end = gait.duration + cfg.overrun
    return np.linspace(0.0, end, int(np.ceil(n * end / gait.duration)) + 1)


@pytest.mark.parametrize("index", range(9))
def test_every_constraint_holds_densely(robot, index):
    """(9)-(10) on every torque (the swing ankle's too), the URDF's position limits of all six joints, the rest."""
    biped, config, family = robot
    gait = family.gaits[index]
    cfg = config.gait
    stance = biped.stance["left"]
    t = _dense_times(gait, cfg)
    s = t / gait.duration
    u, lam = gait.inverse_dynamics(biped, t)
    assert u.shape[1] == biped.nj
    G, g = biped.constraint_rows(cfg.cop_margin)
    rows = np.hstack([u, lam]) @ G.T - g
    assert rows.max() <= TOL, f"(9)-(10) violated by {rows.max():.3g} at t = {t[rows.max(axis=1).argmax()]:.4f} s"
    assert np.all(np.abs(u) <= biped.torque_limit + TOL)
    assert lam[:, 1].min() > 0.0  # unilateral, strictly
    cop = -lam[:, 2] / lam[:, 1]
    assert cop.min() >= biped.foot.heel_x + cfg.cop_margin - TOL
    assert cop.max() <= biped.foot.toe_x - cfg.cop_margin + TOL
    assert np.all(np.abs(lam[:, 0]) <= biped.contact.mu * lam[:, 1] + TOL)
    q = gait.q(t)
    pitch = np.array([stance.trunk_pitch(x) for x in q])
    assert np.abs(pitch).max() <= cfg.trunk_limit + TOL
    joints = biped.joint_positions(q)  # q1 and the slaved swing ankle
    assert np.all(joints >= biped.position_limits[:, 0] - TOL) and np.all(joints <= biped.position_limits[:, 1] + TOL)
    assert q[:, [1, 4]].min() >= biped.knee_min - TOL
    heights = np.array([stance.swing_foot(x, np.zeros(5))[0][1] for x in q])
    inner = (s > 0) & (s < 1)  # past the end the landing foot would be below the ground
    assert np.all(heights[inner] >= cfg.clearance * 4 * s[inner] * (1 - s[inner]) - TOL)
    # Touchdown: on the ground, one step ahead, moving down.
    pos, vel = stance.swing_foot(*gait.end_state())
    assert abs(pos[1]) < TOL and abs(pos[0] - gait.step_length) < TOL
    assert vel[1] < 0.0
    # The impact is physical: pushes, inside the cone, (for massive feet) centred on the foot, lifts off.
    hit = impact(stance, *gait.end_state())
    assert hit.violations(biped.contact.mu, biped.foot) == []
    assert abs(hit.step - gait.step_length) < TOL
    assert gait.max_violation <= TOL


@pytest.mark.parametrize("index", range(9))
def test_periodic_through_the_impact_law(robot, index):
    biped, _, family = robot
    gait = family.gaits[index]
    q_end, dq_end = gait.end_state()
    q0, dq0 = gait.start_state()
    hit = impact(biped.stance["left"], q_end, dq_end)
    np.testing.assert_allclose(q0, relabel_positions(q_end), rtol=0, atol=1e-8)
    np.testing.assert_allclose(hit.q1, q0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(hit.dq1, dq0, rtol=0, atol=1e-8)


def test_duration_of_the_family_is_the_preferred_one(family):
    durations = [g.duration for g in family.gaits]
    assert np.allclose(durations, family.T_star, atol=1e-12)
    assert family.gaits[0].step_length == pytest.approx(DEFAULT.gait.speed * family.T_star, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.95, 1.05])
def test_preferred_is_a_local_optimum(biped, family, factor):
    """At 1 m/s, a step 5 % shorter or longer in time (and length) costs more."""
    preferred = family.gaits[0]
    T = factor * preferred.duration
    other = optimize_fixed(biped, DEFAULT.gait.speed * T, T, init=preferred)
    assert other.max_violation <= TOL
    assert other.cost > preferred.cost + 1e-3


def test_optimize_fixed_rejects_bad_input(biped):
    with pytest.raises(ParameterError, match="duration"):
        optimize_fixed(biped, 0.4, -0.1)
    with pytest.raises(ParameterError, match="step length"):
        optimize_fixed(biped, float("nan"), 0.4)


@pytest.mark.slow
def test_an_infeasible_gait_is_an_error_not_a_result(biped):
    # Legs are 0.85 m long: a 1.8 m step in T* cannot land flat with every constraint met.
    with pytest.raises(OptimisationError, match=r"(?i)ipopt|start|violat"):
        optimize_fixed(biped, 1.8, 0.4223)
