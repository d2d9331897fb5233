"""The flat-foot impact law (6) and the relabelling, checked on the trunk-rooted full model.

Pre-impact states are built at touchdown: both feet flat on the ground.  With absolute pitches
(stance thigh phi_t, stance shank phi_s, trunk theta) and the swing leg the mirror image with
thigh and shank swapped (thigh -phi_s, shank -phi_t), both ankles are at the same height and
both knees flexed by phi_s - phi_t.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.errors import StateError
from planar_biped.model import other_side, relabel_positions
from planar_biped.model.impact import RELABEL_VELOCITY, ImpactResult, impact, impact_solve

SIDES = ("left", "right")
LWA = pin.LOCAL_WORLD_ALIGNED
STANCE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0, 1.0])  # stance leg walked from the sole up
ANKLE_HEIGHT = 0.05
MU = 0.7


def touchdown_q1(phi_t, phi_s, theta):
    """q1 (URDF signs) with the swing foot flat on the ground, ahead of the stance foot."""
    return np.array([-phi_s, phi_s - phi_t, phi_t - theta, -phi_s - theta, phi_s - phi_t])


def forward_fall(q1, rate):
    """dq1 of the whole robot rotating rigidly forward about the stance ankle at ``rate`` [rad/s]."""
    return np.array([-rate, 0.0, 0.0, 0.0, 0.0])


def touchdown_states(rng, n):
    states = []
    for _ in range(n):
        phi_t = rng.uniform(0.15, 0.35)
        q1 = touchdown_q1(phi_t, phi_t + rng.uniform(0.05, 0.4), rng.uniform(-0.2, 0.2))
        states.append((q1, forward_fall(q1, 1.5) + rng.normal(0.0, 1.0, 5)))
    return states


def vidx(model, name):
    return model.joints[model.getJointId(name)].idx_v


def massive_indices(model):
    """Base (trunk x, z, pitch) and the four massive joints: what impulseDynamics must reproduce."""
    return [0, 1, 2] + [vidx(model, f"{s}_{j}") for s in SIDES for j in ("hip", "knee")]


def momentum_about(model, q, v, point):
    """Linear momentum and y angular momentum about ``point``, summed body by body."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    total = pin.Force.Zero()
    for i in range(1, model.njoints):
        total += data.oMi[i].act(model.inertias[i] * data.v[i])  # world frame, about the origin
    angular = total.angular - np.cross(point, total.linear)
    return total.linear[[0, 2]], angular[1]


def frame_velocity(model, q, v, frame):
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    return data.oMf[model.getFrameId(frame)].translation, pin.getFrameVelocity(
        model, data, model.getFrameId(frame), LWA).vector


@pytest.mark.parametrize("side", SIDES)
def test_touchdown_construction_puts_both_feet_flat_on_the_ground(biped, rng, side):
    model = biped.full
    for q1, dq1 in touchdown_states(rng, 4):
        q, _ = biped.full_state(side, 0.0, q1, dq1)
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        for s in SIDES:
            sole = data.oMf[model.getFrameId(f"{s}_sole")]
            assert sole.translation[2] == pytest.approx(0.0, abs=1e-12)
            np.testing.assert_allclose(sole.rotation, np.eye(3), atol=1e-12)
        assert data.oMf[model.getFrameId(f"{other_side(side)}_sole")].translation[0] > 0.1


@pytest.mark.parametrize("side", SIDES)
def test_impact_on_the_full_model(biped, rng, side):
    """Landing foot stopped, momentum about the landing ankle kept, energy lost, not gained."""
    model = biped.full
    new = other_side(side)
    worst_L, worst_v, losses = 0.0, 0.0, []
    for q1, dq1 in touchdown_states(rng, 6):
        result = impact(biped.stance[side], q1, dq1)
        q_minus, v_minus = biped.full_state(side, 0.0, q1, dq1)
        q_plus, v_plus = biped.full_state(new, result.step, result.q1, result.dq1)
        # The relabelled configuration is the same robot in the same place.
        np.testing.assert_allclose(q_plus, q_minus, atol=1e-12)
        landing_sole, _ = frame_velocity(model, q_minus, v_minus, f"{new}_sole")
        assert result.step == pytest.approx(landing_sole[0], abs=1e-12)
        # The landing foot is at rest after the impact (x, z and pitch)...
        _, v_land = frame_velocity(model, q_plus, v_plus, f"{new}_sole")
        worst_v = max(worst_v, np.abs(v_land).max())
        # ... and the old stance foot leaves with the reported lift-off velocity, still flat.
        _, v_old = frame_velocity(model, q_plus, v_plus, f"{side}_sole")
        np.testing.assert_allclose(v_old[[0, 2]], result.liftoff_velocity, atol=1e-10)
        assert v_old[4] == pytest.approx(0.0, abs=1e-12)
        # Angular momentum about the landing ankle is conserved; linear momentum jumps by the impulse.
        ankle = landing_sole + np.array([0.0, 0.0, ANKLE_HEIGHT])
        P_minus, L_minus = momentum_about(model, q_minus, v_minus, ankle)
        P_plus, L_plus = momentum_about(model, q_plus, v_plus, ankle)
        worst_L = max(worst_L, abs(L_plus - L_minus))
        np.testing.assert_allclose(P_plus - P_minus, result.impulse, atol=1e-9)
        # Kinetic energy does not increase, and the reported loss is the full model's.
        data = model.createData()
        ke_minus = pin.computeKineticEnergy(model, data, q_minus, v_minus)
        ke_plus = pin.computeKineticEnergy(model, data, q_plus, v_plus)
        assert ke_plus <= ke_minus + 1e-12
        assert result.energy_loss == pytest.approx(ke_minus - ke_plus, abs=1e-9)
        assert result.energy_loss > 0.0
        losses.append((ke_minus - ke_plus, ke_minus))
    print(f"impact ({side}): |dL_ankle| {worst_L:.2e} N m s, landing sole speed {worst_v:.2e} m/s, "
          f"KE lost {min(x for x, _ in losses):.3g}..{max(x for x, _ in losses):.3g} J "
          f"of {min(k for _, k in losses):.3g}..{max(k for _, k in losses):.3g} J")
    assert worst_L < 1e-9
    assert worst_v < 1e-10


@pytest.mark.parametrize("side", SIDES)
def test_impact_through_the_stance_models(biped, rng, side):
    stance, new_stance = biped.stance[side], biped.stance[other_side(side)]
    for q1, dq1 in touchdown_states(rng, 4):
        result = impact(stance, q1, dq1)
        _, v_plus, *_ = impact_solve(stance, q1, dq1)
        data = stance.floating.createData()
        pin.forwardKinematics(stance.floating, data, stance.q, v_plus)
        fid = stance.floating.getFrameId("swing_ankle")
        np.testing.assert_allclose(pin.getFrameVelocity(stance.floating, data, fid, LWA).linear, 0, atol=1e-10)
        # In the new labels the old stance foot is the swing foot, moving at the lift-off velocity.
        pos, vel = new_stance.swing_foot(result.q1, result.dq1)
        np.testing.assert_allclose(pos, [-result.step, 0.0], atol=1e-12)
        np.testing.assert_allclose(vel, result.liftoff_velocity, atol=1e-10)
        kinetic_minus, _ = stance.energy(q1, dq1)
        kinetic_plus, _ = new_stance.energy(result.q1, result.dq1)
        assert kinetic_minus - kinetic_plus == pytest.approx(result.energy_loss, abs=1e-9)


def _impulse_dynamics(biped, side, q1, dq1, armature):
    """Post-impact full-model velocity from Pinocchio's impulseDynamics, landing sole fully constrained."""
    model = biped.full.copy()
    for s in SIDES:
        model.armature[vidx(model, f"{s}_ankle")] = armature  # else the KKT matrix is singular
    data = model.createData()
    q, v = biped.full_state(side, 0.0, q1, dq1)
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId(f"{other_side(side)}_sole"), LWA)[[0, 2, 4]]
    v_after = pin.impulseDynamics(model, data, q, v, J, 0.0, 0.0).copy()
    return v_after, data.impulse_c.copy()


@pytest.mark.parametrize("side", SIDES)
def test_impact_agrees_with_pinocchio_impulse_dynamics(biped, rng, side):
    model = biped.full
    rows = massive_indices(model)
    worst = {1e-6: 0.0, 1e-8: 0.0}
    for q1, dq1 in touchdown_states(rng, 5):
        result = impact(biped.stance[side], q1, dq1)
        _, v_plus = biped.full_state(other_side(side), result.step, result.q1, result.dq1)
        for armature in worst:
            v_pin, impulse = _impulse_dynamics(biped, side, q1, dq1, armature)
            assert np.all(np.isfinite(v_pin))
            worst[armature] = max(worst[armature], np.abs(v_pin[rows] - v_plus[rows]).max())
            np.testing.assert_allclose(impulse[:2], result.impulse, atol=1e-4)
            # A force through the ankle is a moment h * Lambda_x at the sole below it.
            assert impulse[2] == pytest.approx(ANKLE_HEIGHT * result.impulse[0], abs=1e-4)
    print(f"impulseDynamics vs impact ({side}): armature 1e-6: {worst[1e-6]:.2e}, 1e-8: {worst[1e-8]:.2e}")
    assert worst[1e-6] < 1e-4
    assert worst[1e-8] < worst[1e-6] / 10  # the difference is O(armature)


# -- relabelling ---------------------------------------------------------------------------
def test_relabelling_positions_twice_is_the_identity(rng):
    for _ in range(10):
        q1 = rng.uniform(-1.0, 1.0, 5)
        np.testing.assert_allclose(relabel_positions(relabel_positions(q1)), q1, atol=1e-15)
    q1 = touchdown_q1(0.2, 0.4, 0.1)  # legs swap: the new swing leg is the old stance leg
    np.testing.assert_allclose(relabel_positions(q1)[3:], [q1[2], q1[1]], atol=0)


def test_relabel_velocity_is_consistent_with_positions(rng):
    for _ in range(10):
        q1, dq1 = rng.uniform(-1, 1, 5), rng.normal(0, 2, 5)
        # With the stance foot not rotating, the velocity map is the derivative of the position map.
        h = 1e-6
        derivative = (relabel_positions(q1 + h * dq1) - relabel_positions(q1 - h * dq1)) / (2 * h)
        mapped = RELABEL_VELOCITY @ np.concatenate([[0.0], STANCE_SIGN * dq1])
        np.testing.assert_allclose(mapped, derivative, atol=1e-8)
        # ... and relabelling the velocity twice gives it back.
        twice = RELABEL_VELOCITY @ np.concatenate([[0.0], STANCE_SIGN * mapped])
        np.testing.assert_allclose(twice, dq1, atol=1e-12)


@pytest.mark.parametrize("side", SIDES)
def test_relabel_velocity_with_a_rotating_old_foot(biped, rng, side):
    """The relabelled rates are the landing leg's joint rates, whatever the old foot does.

    The old stance foot may rotate after the impact (rate beta): the new q1 rates are then the
    full model's joint rates of the landing leg, its ankle taking the landing foot flat and still.
    """
    model = biped.full
    new = other_side(side)
    for q1, dq1 in touchdown_states(rng, 4):
        beta = rng.normal(0.0, 2.0)
        q, v = biped.full_state(side, 0.0, q1, dq1)
        v[2] += beta  # the whole robot also rotates at beta about the old sole, at the origin
        hip = q[[0, 1]]
        v[0] += beta * hip[1]   # omega_y x r: (r_z, -r_x) in the x-z plane
        v[1] -= beta * hip[0]
        rate = {name: v[vidx(model, name)] for name in model.names[2:]}
        shank = v[2] + rate[f"{new}_hip"] + rate[f"{new}_knee"]  # landing shank's absolute pitch rate
        expected = [-shank, rate[f"{new}_knee"], rate[f"{new}_hip"], rate[f"{side}_hip"], rate[f"{side}_knee"]]
        mapped = RELABEL_VELOCITY @ np.concatenate([[beta], STANCE_SIGN * dq1])
        np.testing.assert_allclose(mapped, expected, atol=1e-12)


# -- validity checks -----------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_violations_flag_a_pulling_impulse_and_a_foot_that_does_not_lift(biped, side):
    stance = biped.stance[side]
    q1 = touchdown_q1(0.25, 0.4, 0.05)
    # Falling forward about the stance ankle: the swing foot comes straight down and the rear foot lifts.
    falling = forward_fall(q1, 1.5)
    _, foot_velocity = stance.swing_foot(q1, falling)
    assert foot_velocity[1] < 0.0 and abs(foot_velocity[0]) < 1e-12
    good = impact(stance, q1, falling)
    assert good.impulse[1] > 0.0 and good.liftoff_velocity[1] > 0.0
    assert good.violations(MU) == []
    # The same motion backwards: the landing foot is moving up, so holding it down needs a pull,
    # and the rear foot is pressed into the ground.  (6) is linear in the velocity.
    bad = impact(stance, q1, -falling)
    np.testing.assert_allclose(bad.impulse, -good.impulse, atol=1e-12)
    np.testing.assert_allclose(bad.liftoff_velocity, -good.liftoff_velocity, atol=1e-12)
    issues = bad.violations(MU)
    assert len(issues) == 2
    assert "pulls" in issues[0] and "does not lift off" in issues[1]


def _result(impulse, liftoff):
    return ImpactResult(q1=np.zeros(5), dq1=np.zeros(5), impulse=np.array(impulse),
                        liftoff_velocity=np.array(liftoff), step=0.4, energy_loss=1.0)


def test_violations_on_constructed_results():
    assert _result([0.0, 10.0], [0.0, 0.1]).violations(MU) == []
    assert _result([6.9, 10.0], [0.0, 0.1]).violations(MU) == []  # inside the cone
    cone = _result([7.1, 10.0], [0.0, 0.1]).violations(MU)
    assert len(cone) == 1 and "friction cone" in cone[0]
    assert "friction cone" in _result([-7.1, 10.0], [0.0, 0.1]).violations(MU)[0]
    pull = _result([0.0, -1e-3], [0.0, 0.1]).violations(MU)
    assert len(pull) == 1 and "pulls" in pull[0]
    still = _result([0.0, 10.0], [0.5, 0.0]).violations(MU)
    assert len(still) == 1 and "does not lift off" in still[0]
    assert len(_result([0.0, 0.0], [0.0, -0.1]).violations(MU)) == 2


def test_impact_rejects_a_bad_state(biped):
    stance = biped.stance["left"]
    q1 = touchdown_q1(0.25, 0.4, 0.05)
    with pytest.raises(StateError, match="q1"):
        impact(stance, q1[:4], np.zeros(5))
    with pytest.raises(StateError, match="dq1"):
        impact(stance, q1, np.array([0.0, np.nan, 0.0, 0.0, 0.0]))


def test_the_massive_feet_kkt_balances_momentum_coordinate_by_coordinate(rng):
    """(6) with massive feet, checked on random data against the balance it solves, not its own algebra.

    M (v+ - v-) = J^T Lambda + e_a mu, with the landing foot stopped (J v+ = 0, its x, z and pitch)
    and the old stance foot's pitch held (the base's pitch rate 0 after the impact).
    """
    from planar_biped.model.impact import BASE_PITCH, STANCE_ANKLE, solve_impact_kkt_massive

    n = 9
    A = rng.standard_normal((n, n))
    M = A @ A.T + n * np.eye(n)
    J = rng.standard_normal((3, n))
    v_minus = rng.standard_normal(n)
    v_plus, impulse, mu = solve_impact_kkt_massive(M, J, v_minus)
    assert v_plus.shape == (n,) and impulse.shape == (3,) and isinstance(mu, float)
    e_a = np.zeros(n)
    e_a[STANCE_ANKLE] = 1.0
    np.testing.assert_allclose(M @ (v_plus - v_minus), J.T @ impulse + e_a * mu, atol=1e-10)
    np.testing.assert_allclose(J @ v_plus, 0.0, atol=1e-12)
    assert abs(v_plus[BASE_PITCH]) < 1e-12


def test_the_centre_of_pressure_is_defined_for_any_positive_normal_force():
    from planar_biped.model.constraints import centre_of_pressure

    assert centre_of_pressure(np.array([0.0, 0.5, -0.01])) == pytest.approx(0.02)
    assert np.isnan(centre_of_pressure(np.array([0.0, 0.0, -0.01])))
    assert np.isnan(centre_of_pressure(np.array([0.0, -1.0, -0.01])))
