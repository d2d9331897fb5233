"""The stance model against the trunk-rooted floating-base model, statics, and the constraints (9)-(11).

The full model (trunk root, planar PX-PZ-RY base, the URDF's joints) is the independent
reference: every quantity of the re-rooted stance model must satisfy its equations.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.errors import RobotModelError, StateError
from planar_biped.model import SWING_ANKLE_ROW, Biped, check_side, check_vector, other_side
from planar_biped.robots import BIPED7_URDF

SIDES = ("left", "right")
LWA = pin.LOCAL_WORLD_ALIGNED
WEIGHT = 40.0 * 9.81  # 392.4 N: the paper's 40 kg robot
HEEL, TOE = -0.07, 0.15  # foot edges relative to the sole frame under the ankle [m] (docs/modelling.md)
MU, U_MAX = 0.7, 150.0


def random_state(rng, n=1):
    """Plausible walking postures (knees flexed), with brisk velocities and accelerations."""
    lo = np.array([-0.4, 0.05, -0.6, -0.6, 0.05])
    hi = np.array([0.4, 1.0, 0.6, 0.6, 1.2])
    return [(rng.uniform(lo, hi), rng.normal(0.0, 2.0, 5), rng.normal(0.0, 10.0, 5)) for _ in range(n)]


def full_index(biped, name):
    return biped.full.joints[biped.full.getJointId(name)].idx_v


def leg_joints(side):
    swing = other_side(side)
    return [f"{side}_ankle", f"{side}_knee", f"{side}_hip", f"{swing}_hip", f"{swing}_knee"]


def full_acceleration(biped, side, q, v, ddq1):
    """Full-model acceleration for the stance model's ddq1.

    The joints' from ddq1 (swing ankle slaved), the base's from the stance sole's zero
    classical acceleration (x, z, pitch).
    """
    model, data = biped.full, biped.full.createData()
    sole = model.getFrameId(f"{side}_sole")
    a = np.zeros(model.nv)
    for k, name in enumerate(leg_joints(side)):
        a[full_index(biped, name)] = ddq1[k]
    a[full_index(biped, f"{other_side(side)}_ankle")] = SWING_ANKLE_ROW @ ddq1
    J = pin.computeFrameJacobian(model, data, q, sole, LWA)[[0, 2, 4]]
    pin.forwardKinematics(model, data, q, v, a)
    drift = pin.getFrameClassicalAcceleration(model, data, sole, LWA).vector[[0, 2, 4]]
    a[:3] = np.linalg.solve(J[:, :3], -drift)
    pin.forwardKinematics(model, data, q, v, a)
    np.testing.assert_allclose(pin.getFrameClassicalAcceleration(model, data, sole, LWA).vector, 0, atol=1e-10)
    return a, J


def trunk_com_jacobian(biped, q):
    """(x, z) rows of the Jacobian of the trunk's centre of mass in the full model."""
    model, data = biped.full, biped.full.createData()
    pin.forwardKinematics(model, data, q)
    J = pin.computeJointJacobian(model, data, q, 1)  # LOCAL: twist of the trunk frame in trunk axes
    lever = model.inertias[1].lever
    Jp = J[:3] - pin.skew(lever) @ J[3:]  # velocity of the COM point, trunk axes
    return (data.oMi[1].rotation @ Jp)[[0, 2]]


# -- statics -------------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_static_equilibrium_on_one_flat_foot(biped, rng, side):
    model, data = biped.full, biped.full.createData()
    for q1, _, _ in random_state(rng, 6):
        u, wrench = biped.stance[side].inverse_dynamics(q1, np.zeros(5), np.zeros(5))
        assert wrench[1] == pytest.approx(WEIGHT, abs=1e-9)  # the normal force carries the weight
        assert wrench[0] == pytest.approx(0.0, abs=1e-9)     # nothing pushes sideways
        q, _ = biped.full_state(side, 0.0, q1)
        com = pin.centerOfMass(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        sole = data.oMf[model.getFrameId(f"{side}_sole")].translation
        assert biped.cop(wrench) == pytest.approx(com[0] - sole[0], abs=1e-10)  # CoP under the COM
        # Static torques balance gravity alone: the full model's gravity torques on the joints.
        g_full = pin.computeGeneralizedGravity(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, model.getFrameId(f"{side}_sole"), LWA)[[0, 2, 4]]
        expected = (g_full - J.T @ wrench)[[full_index(biped, n) for n in leg_joints(side)]]
        np.testing.assert_allclose(u, expected, atol=1e-9)


# -- dynamics against the full floating-base model -----------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_stance_model_satisfies_the_full_floating_base_equations(biped, rng, side):
    """M q'' + h = S^T u + J^T lambda (+ J_com^T f_push) on the trunk-rooted model."""
    model, data = biped.full, biped.full.createData()
    sole = model.getFrameId(f"{side}_sole")
    worst = 0.0
    for k, (q1, dq1, ddq1) in enumerate(random_state(rng, 8)):
        push = np.array([rng.normal(0, 300.0), rng.normal(0, 100.0)]) if k % 2 else None
        q, v = biped.full_state(side, rng.uniform(-1, 1), q1, dq1)
        pin.forwardKinematics(model, data, q, v)
        np.testing.assert_allclose(pin.getFrameVelocity(model, data, sole, LWA).vector, 0, atol=1e-12)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[sole].translation[2], 0, atol=1e-12)  # sole on the ground
        np.testing.assert_allclose(data.oMf[sole].rotation, np.eye(3), atol=1e-12)  # and flat
        a, J = full_acceleration(biped, side, q, v, ddq1)
        u, wrench = biped.stance[side].inverse_dynamics(q1, dq1, ddq1, push=push)
        lhs = pin.rnea(model, data, q, v, a)  # M a + h
        rhs = J.T @ wrench
        for i, name in enumerate(leg_joints(side)):
            rhs[full_index(biped, name)] += u[i]
        if push is not None:
            rhs += trunk_com_jacobian(biped, q).T @ push
        worst = max(worst, np.abs(lhs - rhs).max())
    print(f"full floating-base residual ({side}): {worst:.2e}")
    assert worst < 1e-9


@pytest.mark.parametrize("side", SIDES)
def test_kinematics_and_energy_agree_with_the_full_model(biped, rng, side):
    model, data = biped.full, biped.full.createData()
    stance = biped.stance[side]
    swing = other_side(side)
    for q1, dq1, _ in random_state(rng, 5):
        q, v = biped.full_state(side, 0.0, q1, dq1)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        origin = data.oMf[model.getFrameId(f"{side}_sole")].translation
        swing_sole = model.getFrameId(f"{swing}_sole")
        np.testing.assert_allclose(data.oMf[swing_sole].rotation, np.eye(3), atol=1e-12)  # flat swing foot
        pos, vel = stance.swing_foot(q1, dq1)
        np.testing.assert_allclose(pos, (data.oMf[swing_sole].translation - origin)[[0, 2]], atol=1e-12)
        np.testing.assert_allclose(vel, pin.getFrameVelocity(model, data, swing_sole, LWA).linear[[0, 2]],
                                   atol=1e-12)
        knee_z = min(data.oMi[model.getJointId(f"{s}_knee")].translation[2] - origin[2] for s in SIDES)
        np.testing.assert_allclose(stance.heights(q1), (pos[1], data.oMi[1].translation[2] - origin[2], knee_z),
                                   atol=1e-12)
        points = stance.points(q1)
        expected = {"hip": data.oMi[1].translation, "com": pin.centerOfMass(model, data, q),
                    "trunk_com": data.oMi[1].act(model.inertias[1].lever),
                    "swing_ankle": data.oMi[model.getJointId(f"{swing}_ankle")].translation,
                    "stance_ankle": data.oMi[model.getJointId(f"{side}_ankle")].translation}
        for name, value in expected.items():
            np.testing.assert_allclose(points[name], (value - origin)[[0, 2]], atol=1e-12, err_msg=name)
        kinetic, potential = stance.energy(q1, dq1)
        assert kinetic == pytest.approx(pin.computeKineticEnergy(model, data, q, v), abs=1e-9)
        assert potential == pytest.approx(pin.computePotentialEnergy(model, data, q), abs=1e-9)
        # Pitch 0 is upright, positive leans forward (the trunk's +z axis tilts toward +x).
        assert stance.trunk_pitch(q1) == pytest.approx(q[2], abs=1e-12)
        pin.framesForwardKinematics(model, data, q)
        assert np.sign(data.oMf[model.getFrameId("trunk")].rotation[0, 2]) == np.sign(q[2])


@pytest.mark.parametrize("side", SIDES)
def test_forward_dynamics_inverts_inverse_dynamics(biped, rng, side):
    stance = biped.stance[side]
    for k, (q1, dq1, ddq1) in enumerate(random_state(rng, 6)):
        push = np.array([250.0, -40.0]) if k % 2 else None
        u, _ = stance.inverse_dynamics(q1, dq1, ddq1, push=push)
        np.testing.assert_allclose(stance.forward_dynamics(q1, dq1, u, push=push), ddq1, atol=1e-9)
        # and the mass matrix is the sensitivity of u to the accelerations
        u0, _ = stance.inverse_dynamics(q1, dq1, np.zeros(5), push=push)
        np.testing.assert_allclose(stance.mass_matrix(q1) @ ddq1, u - u0, atol=1e-9)


@pytest.mark.parametrize("side", SIDES)
def test_reduced_dynamics_affine_maps_equal_inverse_dynamics(biped, rng, side):
    stance = biped.stance[side]
    for q1, dq1, ddq1 in random_state(rng, 6):
        rd = stance.reduced_dynamics(q1, dq1)
        u, wrench = stance.inverse_dynamics(q1, dq1, ddq1)
        np.testing.assert_allclose(rd.M1 @ ddq1 + rd.h1, u, atol=1e-9)
        np.testing.assert_allclose(rd.M2 @ ddq1 + rd.h2, wrench, atol=1e-9)
        np.testing.assert_allclose(rd.M1, rd.M1.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(rd.M1) > 0.0)
        np.testing.assert_allclose(rd.M1, stance.mass_matrix(q1), atol=1e-12)


def test_both_stance_models_agree_under_mirrored_labels(biped, rng):
    """The legs are identical, so standing on the left or on the right is the same robot."""
    left, right = biped.stance["left"], biped.stance["right"]
    for q1, dq1, ddq1 in random_state(rng, 5):
        for a, b in zip(left.inverse_dynamics(q1, dq1, ddq1), right.inverse_dynamics(q1, dq1, ddq1),
                        strict=True):
            np.testing.assert_allclose(a, b, atol=1e-10)
        rl, rr = left.reduced_dynamics(q1, dq1), right.reduced_dynamics(q1, dq1)
        for name in ("M1", "h1", "M2", "h2"):
            np.testing.assert_allclose(getattr(rl, name), getattr(rr, name), atol=1e-10)
        np.testing.assert_allclose(left.energy(q1, dq1), right.energy(q1, dq1), atol=1e-10)
        for a, b in zip(left.swing_foot(q1, dq1), right.swing_foot(q1, dq1), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
    assert left.foot == right.foot


# -- the inequalities (9)-(11) --------------------------------------------------------------
def violated(G, g, u, wrench):
    return set(np.flatnonzero(G @ np.concatenate([u, wrench]) > g + 1e-12).tolist())


def wrench_at(f_t, f_n, cop):
    return np.array([f_t, f_n, -cop * f_n])  # m_y at the sole = -x_cop f_n


@pytest.mark.parametrize("margin", [0.0, 0.01, 0.02])
def test_constraint_rows_encode_the_bounds(biped, margin):
    G, g = biped.constraint_rows(margin)
    assert G.shape == (15, 8) and g.shape == (15,)
    eps = 1e-6
    u_ok, ok = np.full(5, 100.0), wrench_at(0.0, 400.0, 0.0)
    assert violated(G, g, u_ok, ok) == set()
    # torque bounds (10): rows 0-4 for +u_max, 5-9 for -u_max
    for i in range(5):
        u = u_ok.copy()
        u[i] = U_MAX - eps
        assert violated(G, g, u, ok) == set()
        u[i] = U_MAX + eps
        assert violated(G, g, u, ok) == {i}
        u[i] = -U_MAX + eps
        assert violated(G, g, u, ok) == set()
        u[i] = -U_MAX - eps
        assert violated(G, g, u, ok) == {5 + i}
    # friction cone: |f_t| <= 0.7 f_n, rows 10 (forward) and 11 (backward)
    f_n = 300.0
    assert violated(G, g, u_ok, wrench_at(MU * f_n - eps, f_n, 0.0)) == set()
    assert violated(G, g, u_ok, wrench_at(MU * f_n + eps, f_n, 0.0)) == {10}
    assert violated(G, g, u_ok, wrench_at(-MU * f_n + eps, f_n, 0.0)) == set()
    assert violated(G, g, u_ok, wrench_at(-MU * f_n - eps, f_n, 0.0)) == {11}
    # unilaterality: the ground pushes (row 12)
    assert violated(G, g, u_ok, np.array([0.0, eps, 0.0])) == set()
    assert 12 in violated(G, g, u_ok, np.array([0.0, -eps, 0.0]))
    # CoP inside [heel + margin, toe - margin] (rows 13, 14)
    heel, toe = HEEL + margin, TOE - margin
    assert violated(G, g, u_ok, wrench_at(0.0, f_n, heel + eps)) == set()
    assert violated(G, g, u_ok, wrench_at(0.0, f_n, heel - eps)) == {13}
    assert violated(G, g, u_ok, wrench_at(0.0, f_n, toe - eps)) == set()
    assert violated(G, g, u_ok, wrench_at(0.0, f_n, toe + eps)) == {14}
    assert biped.cop(wrench_at(0.0, f_n, toe - eps)) == pytest.approx(toe - eps)


def test_cop_and_constraint_rows_reject_nonsense(biped):
    assert np.isnan(biped.cop(np.array([0.0, -1.0, 0.0])))
    assert np.isnan(biped.cop(np.array([0.0, 0.0, 1.0])))
    for margin in (-0.001, 0.11, 0.2):
        with pytest.raises(ValueError, match="cop_margin"):
            biped.constraint_rows(margin)


# -- bad input -------------------------------------------------------------------------------
def _write_without(tmp_path, names, filename="robot.urdf"):
    """A copy of the URDF with the links named ``names`` removed, and the joints that reach them."""
    root = ET.parse(BIPED7_URDF).getroot()
    for element in list(root):
        if element.tag == "link" and element.get("name") in names:
            root.remove(element)
        elif element.tag == "joint" and element.find("child").get("link") in names:
            root.remove(element)
    path = tmp_path / filename
    ET.ElementTree(root).write(path)
    return path


def test_the_urdf_copy_helper_roundtrips(tmp_path):
    # Sanity of the helper used below: removing nothing gives a loadable, identical robot.
    copy = Biped(_write_without(tmp_path, set()))
    assert copy.mass == pytest.approx(40.0)


def test_missing_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(RobotModelError, match="not found"):
        Biped(tmp_path / "nowhere.urdf")


def test_malformed_urdf_is_a_clear_error(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text(BIPED7_URDF.read_text()[:1500])  # cut mid-file: not well-formed XML
    with pytest.raises(RobotModelError, match="broken.urdf"):
        Biped(path)
    path.write_text("this is not xml at all")
    with pytest.raises(RobotModelError):
        Biped(path)


@pytest.mark.parametrize("missing", ["left_toe", "right_sole", "right_heel"])
def test_urdf_lacking_a_foot_frame_is_a_clear_error(tmp_path, missing):
    with pytest.raises(RobotModelError, match=missing):
        Biped(_write_without(tmp_path, {missing}))


def test_urdf_lacking_a_leg_link_is_a_clear_error(tmp_path):
    # Without the right foot, the right ankle and the right sole/heel/toe frames are gone.
    path = _write_without(tmp_path, {"right_foot", "right_sole", "right_heel", "right_toe"})
    with pytest.raises(RobotModelError, match="right_ankle"):
        Biped(path)


@pytest.mark.parametrize("side", SIDES)
def test_bad_state_is_a_clear_error(biped, side):
    q1 = np.array([0.0, 0.3, -0.2, 0.2, 0.4])
    for bad in (q1[:4], np.append(q1, 0.0), q1.reshape(1, 5), np.array([0.0, np.nan, 0, 0, 0]),
                np.array([0.0, 0.0, np.inf, 0, 0])):
        with pytest.raises(StateError, match="q1"):
            biped.full_state(side, 0.0, bad)
        with pytest.raises(StateError, match="dq1"):
            biped.full_state(side, 0.0, q1, bad)
    with pytest.raises(StateError, match="stance side"):
        biped.full_state("middle", 0.0, q1)
    with pytest.raises(StateError):
        check_side("Left")
    with pytest.raises(StateError, match="shape"):
        check_vector("q1", [1.0, 2.0], 5)
    np.testing.assert_array_equal(check_vector("q1", [1, 2, 3, 4, 5], 5), [1.0, 2.0, 3.0, 4.0, 5.0])
    assert issubclass(StateError, ValueError)


def test_urdf_without_a_trunk_is_a_clear_error(tmp_path):
    path = tmp_path / "torso.urdf"
    path.write_text(BIPED7_URDF.read_text().replace('"trunk"', '"torso"'))
    with pytest.raises(RobotModelError, match="trunk"):
        Biped(path)


def test_urdf_with_different_feet_is_a_clear_error(tmp_path):
    text = BIPED7_URDF.read_text()
    toe = '<child link="right_toe"/>\n    <origin xyz="0.15 0 -0.05"'
    assert toe in text
    path = tmp_path / "long_right_foot.urdf"
    path.write_text(text.replace(toe, toe.replace("0.15", "0.18")))
    with pytest.raises(RobotModelError, match="feet differ"):
        Biped(path)
