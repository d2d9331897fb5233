"""Edges of the model the main model tests leave open, each checked against an independent reference.

The report summary and the limits against the URDF's own numbers (read with ElementTree), the
visual geometry against the URDF's visual elements, ``full_state`` on a robot whose hips are
offset from the trunk's root (the shipped robots have them at the root), the trunk COM's
Jacobian against finite differences on the full model, the massive swing foot's constraint
torque against the full model's inverse dynamics, the impact's centre of pressure from the
geometry of its line of action, the validity checks at their boundaries, the messages that
name a bad argument or state the offending number, and a robot built inside a test (the
shared fixtures are built once, so only a test that builds its own exercises the
construction) checked end to end against its full model.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from full_model import full_acceleration, vidx

from planar_biped.errors import RobotModelError, StateError
from planar_biped.model import SWING_ANKLE_ROW, Biped, check_vector, impact, other_side
from planar_biped.model.impact import ImpactResult, impact_solve
from planar_biped.model.urdf import FootGeometry, q1_joint_names
from planar_biped.robots import BIPED7_URDF

SIDES = ("left", "right")
LWA = pin.LOCAL_WORLD_ALIGNED
STANCE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0, 1.0])  # the stance leg walked from the sole up


@pytest.fixture(scope="module")
def g1() -> Biped:
    """Unitree G1, reduced to its sagittal plane: the shipped robot with massive feet."""
    return Biped("g1")


def postures(rng, n):
    """Walking postures (knees flexed) with brisk velocities and accelerations."""
    lo = np.array([-0.4, 0.05, -0.6, -0.6, 0.05])
    hi = np.array([0.4, 1.0, 0.6, 0.6, 1.2])
    return [(rng.uniform(lo, hi), rng.normal(0.0, 2.0, 5), rng.normal(0.0, 10.0, 5)) for _ in range(n)]


def urdf_elements(path):
    """The URDF's links and joints by name, read with ElementTree (no Pinocchio involved)."""
    root = ET.parse(path).getroot()
    return ({e.get("name"): e for e in root.iter("link")}, {e.get("name"): e for e in root.iter("joint")})


def link_mass(link):
    mass = link.find("inertial/mass")
    return 0.0 if mass is None else float(mass.get("value"))


def joint_offset(joint):
    return np.array([float(x) for x in joint.find("origin").get("xyz").split()])


def trunk_com_from_sole(biped, side, q1):
    """(x, z) of the trunk's COM relative to the stance sole, on the full model."""
    model, data = biped.full, biped.full.createData()
    q, _ = biped.full_state(side, 0.0, q1)
    pin.framesForwardKinematics(model, data, q)
    com = data.oMi[1].act(model.inertias[1].lever)
    sole = data.oMf[model.getFrameId(biped.spec.foot_frame(side, "sole"))].translation
    return (com - sole)[[0, 2]]


# -- the report -----------------------------------------------------------------------------
def test_summary_reports_the_urdf_masses_and_lengths(biped):
    """Every entry of ``summary`` is the number the URDF itself states (masses, joint offsets)."""
    links, joints = urdf_elements(BIPED7_URDF)
    thigh = np.linalg.norm(joint_offset(joints["left_knee"])[[0, 2]])
    shank = np.linalg.norm(joint_offset(joints["left_ankle"])[[0, 2]])
    sole = -joint_offset(joints["left_sole_joint"])[2]
    expected = {"name": "biped7", "total_mass_kg": sum(link_mass(link) for link in links.values()),
                "link_masses_kg": {part: link_mass(links[name]) for part, name in
                                   (("trunk", "trunk"), ("thigh", "left_thigh"), ("shank", "left_shank"),
                                    ("foot", "left_foot"))},
                "thigh_m": thigh, "shank_m": shank, "leg_m": thigh + shank + sole, "massive_feet": False}
    assert expected["link_masses_kg"] == {"trunk": 20.0, "thigh": 6.8, "shank": 3.2, "foot": 0.0}
    summary = biped.summary()
    assert summary.keys() == expected.keys()
    assert summary["link_masses_kg"] == pytest.approx(expected.pop("link_masses_kg"), abs=1e-12)
    for key, value in expected.items():
        assert summary[key] == pytest.approx(value, abs=1e-12), key


def visual_joints(biped):
    """Each URDF visual's name and the joint of the full model that carries it, from the URDF alone.

    A link hangs from the nearest joint up its chain that the sagittal model keeps (hip,
    knee, ankle); a link with none, the trunk and whatever the reduction lumps into it, on
    the root joint.
    """
    links, joints = urdf_elements(biped.urdf_path)
    kept = {biped.spec.joint(side, role) for side in SIDES for role in ("hip", "knee", "ankle")}
    up = {j.find("child").get("link"): (name, j.find("parent").get("link")) for name, j in joints.items()}
    carried = {}
    for name, link in links.items():
        for k in range(len(link.findall("visual"))):
            at = name
            while at in up and up[at][0] not in kept:
                at = up[at][1]
            carried[f"{name}_{k}"] = biped.full.getJointId(up[at][0]) if at in up else 1
    return carried


@pytest.mark.parametrize(("robot", "n_visuals"), [("biped7", 7), ("g1", 35)])
def test_visual_model_has_the_urdfs_visuals_on_their_links_joints(robot, n_visuals):
    """One geometry per URDF <visual>, each on the joint that moves its link; built once and reused.

    G1's visuals go through the reduction of its 3D model (the locked joints' links lumped).
    """
    biped = Biped(robot)  # a fresh one: a geometry cached by another test would hide the first build
    expected = visual_joints(biped)
    assert len(expected) == n_visuals
    geom = biped.visual_model()
    assert isinstance(geom, pin.GeometryModel)
    assert {g.name: g.parentJoint for g in geom.geometryObjects} == expected
    assert biped.visual_model() is geom


# -- full_state -----------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["q1", "dq1"])
def test_full_state_names_the_bad_argument(biped, which):
    """A bad q1 or dq1 is reported under its own name, not the other's nor a garbled one."""
    good = np.array([0.0, 0.3, -0.2, 0.2, 0.4])
    args = {"q1": good, "dq1": good.copy()}
    for bad in (good[:4], np.array([0.0, np.nan, 0.0, 0.0, 0.0])):
        args[which] = bad
        with pytest.raises(StateError, match=rf"^{which}\b"):
            biped.full_state("left", 0.0, args["q1"], args["dq1"])


@pytest.mark.parametrize("side", SIDES)
def test_full_state_with_hips_offset_from_the_trunk_root(tmp_path, rng, side):
    """With the hips ahead of and below the trunk's root, the stance sole still stands still, flat, at x_sole.

    The root's place follows from the hip's through the pitched trunk, r = R(pitch) p: both
    components of p matter once p has an x part (biped7's hips sit at the root, p = 0).
    """
    root = ET.parse(BIPED7_URDF).getroot()
    for joint in root.iter("joint"):
        if joint.get("name") in ("left_hip", "right_hip"):
            joint.find("origin").set("xyz", "0.03 0 -0.06")
    path = tmp_path / "offset_hips.urdf"
    ET.ElementTree(root).write(path)
    biped = Biped(path)
    model, data = biped.full, biped.full.createData()
    np.testing.assert_allclose(model.jointPlacements[model.getJointId(f"{side}_hip")].translation, [0.03, 0, -0.06])
    sole = model.getFrameId(f"{side}_sole")
    for q1, dq1, _ in postures(rng, 4):
        x_sole = rng.uniform(-1.0, 1.0)
        q, v = biped.full_state(side, x_sole, q1, dq1)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(data.oMf[sole].translation, [x_sole, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(data.oMf[sole].rotation, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(pin.getFrameVelocity(model, data, sole, LWA).vector, 0.0, atol=1e-12)


# -- the push's Jacobian --------------------------------------------------------------------
@pytest.mark.parametrize("robot", ["biped7", "g1"])
@pytest.mark.parametrize("side", SIDES)
def test_push_jacobian_is_the_trunk_coms_sensitivity_to_q1(biped, g1, rng, robot, side):
    """d(trunk COM)/d(q1) by central differences on the full model, for massless (5 joints) and massive (6) feet."""
    robot_model = biped if robot == "biped7" else g1
    stance = robot_model.stance[side]
    h = 1e-6
    for q1, _, _ in postures(rng, 3):
        J = stance.push_jacobian(q1)
        assert J.shape == (2, 5)
        fd = np.column_stack([(trunk_com_from_sole(robot_model, side, q1 + h * e)
                               - trunk_com_from_sole(robot_model, side, q1 - h * e)) / (2 * h)
                              for e in np.eye(5)])
        np.testing.assert_allclose(J, fd, atol=1e-7)


# -- the massive swing foot's constraint ----------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_an_external_swing_ankle_torque_is_absorbed_by_the_foot_flat_constraint(g1, rng, side):
    """An ideal constraint holds the swing foot flat whatever else acts on its ankle.

    With the five torques of q1 that produce ddq1, adding any external torque tau_ext on the
    swing ankle changes neither the motion nor the ankle's total torque (the constraint's plus
    tau_ext): that total is what the motion needs, the full model's generalised force on the
    swing ankle.
    """
    stance = g1.stance[side]
    model, data = g1.full, g1.full.createData()
    ankle = vidx(model, g1.spec.joint(other_side(side), "ankle"))
    for q1, dq1, ddq1 in postures(rng, 3):
        q, v = g1.full_state(side, 0.0, q1, dq1)
        needed = pin.rnea(model, data, q, v, full_acceleration(g1, side, q, v, ddq1)[0])[ankle]
        u, _ = stance.inverse_dynamics(q1, dq1, ddq1)
        for external in (0.0, 7.5, -30.0):
            acc, total = stance.accelerations(STANCE_SIGN * q1, STANCE_SIGN * dq1,
                                              np.append(STANCE_SIGN * u[:5], external))
            np.testing.assert_allclose(STANCE_SIGN * acc, ddq1, atol=1e-9)
            assert total == pytest.approx(needed, abs=1e-9)


# -- the inequalities' helpers --------------------------------------------------------------
def test_check_vector_returns_floats_for_integer_input():
    """Integer input comes back as float64 (the dynamics write it into float buffers and divide by it)."""
    out = check_vector("q1", [1, 2, 3, 4, 5], 5)
    assert out.dtype == np.float64
    assert check_vector("dq1", np.arange(5), 5).dtype == np.float64


def test_a_bad_cop_margin_is_reported_with_the_bound_it_breaks(biped):
    """The message states the margin given and the half foot length it must stay below (from the URDF)."""
    _, joints = urdf_elements(BIPED7_URDF)
    half = (joint_offset(joints["left_toe_joint"])[0] - joint_offset(joints["left_heel_joint"])[0]) / 2
    with pytest.raises(ValueError, match=r"cop_margin 0\.2 m must be in \[0, ([0-9.e-]+)\) m") as err:
        biped.constraint_rows(0.2)
    bound = float(re.search(r"\[0, ([0-9.e-]+)\)", str(err.value)).group(1))
    assert bound == pytest.approx(half, abs=1e-12)


def test_the_contact_rows_take_any_margin_below_half_the_foot_and_the_minimum_normal_force():
    """A margin just under half the foot still leaves room for the CoP; f_n >= f_min is its own row's bound.

    Foot [-0.1, 0.2] m (0.3 m long): a 0.14 m margin is accepted, 0.16 m is refused. With
    f_min = 5 N the unilaterality row -f_n <= -5 is the only one whose bound is -5.
    """
    from planar_biped.model.constraints import constraint_rows

    foot, limits = FootGeometry(0.05, -0.1, 0.2), np.full(5, 150.0)
    G, g = constraint_rows(foot, 0.7, limits, 5.0, 0.14)
    np.testing.assert_allclose(g, [150.0] * 10 + [0.0, 0.0, -5.0, 0.0, 0.0], rtol=0, atol=0)
    np.testing.assert_array_equal(G[12], [0.0] * 5 + [0.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="must be in"):
        constraint_rows(foot, 0.7, limits, 5.0, 0.16)


@pytest.mark.parametrize("robot", ["biped7", "g1"])
def test_the_rnea_ordered_rows_act_on_rneas_output(biped, g1, rng, robot):
    """``constraint_rows_rnea`` on [lambda; u'] straight from ``pin.rnea`` equals ``constraint_rows`` on [u; lambda].

    G1's rows have a sixth torque (the swing ankle's, whose sign the stance model does not flip).
    """
    robot_model = biped if robot == "biped7" else g1
    stance = robot_model.stance["left"]
    G, g = robot_model.constraint_rows(0.01)
    G_rnea, g_rnea = robot_model.constraint_rows_rnea(0.01)
    np.testing.assert_array_equal(g_rnea, g)
    data = stance.floating.createData()
    for q1, dq1, ddq1 in postures(rng, 3):
        u, wrench = stance.inverse_dynamics(q1, dq1, ddq1)
        assert u.shape == (robot_model.nj,)
        a = np.zeros(stance.floating.nv)
        a[3:3 + 5] = STANCE_SIGN * ddq1
        if robot_model.nj == 6:
            a[-1] = SWING_ANKLE_ROW @ ddq1
        tau = pin.rnea(stance.floating, data, stance.q, stance.v, a)  # [lambda; u'] in the model's signs
        np.testing.assert_allclose(tau[:3], wrench, atol=1e-9)
        np.testing.assert_allclose(G_rnea @ tau, G @ np.concatenate([u, wrench]), atol=1e-8)


# -- the impact -----------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["q1", "dq1"])
def test_impact_names_the_bad_argument(biped, which):
    """A bad q1 or dq1 given to the impact law is reported under its own name."""
    good = np.array([-0.4, 0.2, 0.1, -0.45, 0.2])
    args = {"q1": good, "dq1": np.zeros(5)}
    for bad in (good[:4], np.array([0.0, np.inf, 0.0, 0.0, 0.0])):
        args[which] = bad
        with pytest.raises(StateError, match=rf"^{which}\b"):
            impact(biped.stance["left"], args["q1"], args["dq1"])


@pytest.mark.parametrize("side", SIDES)
def test_massless_impact_is_a_force_through_the_landing_ankle(biped, rng, side):
    """With massless feet the impulse has no moment and no ankle impulse; it acts at the landing ankle.

    So its line of action, through the ankle h above the sole, meets the ground at
    x = -h Lambda_x / Lambda_z from the point below the ankle (h from the URDF).
    """
    _, joints = urdf_elements(BIPED7_URDF)
    h = -joint_offset(joints[f"{other_side(side)}_sole_joint"])[2]
    for _ in range(3):
        phi_t = rng.uniform(0.15, 0.35)
        phi_s = phi_t + rng.uniform(0.05, 0.4)
        theta = rng.uniform(-0.2, 0.2)
        q1 = np.array([-phi_s, phi_s - phi_t, phi_t - theta, -phi_s - theta, phi_s - phi_t])  # both feet down
        dq1 = np.array([-1.5, 0.0, 0.0, 0.0, 0.0]) + rng.normal(0.0, 0.5, 5)
        hit = impact(biped.stance[side], q1, dq1)
        assert hit.impulse.shape == (2,)
        assert hit.impulse_moment == 0.0 and hit.ankle_impulse == 0.0
        lx, lz = hit.impulse
        assert lz > 0.0
        assert hit.impulse_cop == pytest.approx(-h * lx / lz, abs=1e-12)


def test_an_impact_at_rest_has_no_impulse_and_no_centre_of_pressure(biped):
    """A foot that touches down without speed receives no impulse, so no centre of pressure exists."""
    q1 = np.array([-0.4, 0.2, 0.1, -0.45, 0.2])
    hit = impact(biped.stance["left"], q1, np.zeros(5))
    np.testing.assert_array_equal(hit.impulse, 0.0)
    assert np.isnan(hit.impulse_cop)
    assert hit.energy_loss == 0.0
    np.testing.assert_array_equal(hit.dq1, 0.0)


FOOT = FootGeometry(ankle_height=0.05, heel_x=-0.07, toe_x=0.15)


def impact_result(impulse, liftoff, cop=0.0):
    return ImpactResult(q1=np.zeros(5), dq1=np.zeros(5), impulse=np.array(impulse, dtype=float),
                        liftoff_velocity=np.array(liftoff, dtype=float), step=0.4, energy_loss=1.0,
                        impulse_cop=cop)


def test_impact_violations_at_their_boundaries():
    """Each test is a closed inequality on the valid side: a cone edge, the heel, the toe and a small push are valid."""
    assert impact_result([5.0, 10.0], [0.0, 0.1]).violations(0.5, FOOT) == []  # |Lx| = mu Lz exactly
    assert impact_result([0.0, 0.5], [0.0, 0.1]).violations(0.7, FOOT) == []   # a push of 0.5 N s still pushes
    for edge in (FOOT.heel_x, FOOT.toe_x):
        assert impact_result([0.0, 10.0], [0.0, 0.1], cop=edge).violations(0.7, FOOT) == []
    # Off the foot: flagged with a foot, not without one; even under a small push.
    for lz in (10.0, 0.5):
        off = impact_result([0.0, lz], [0.0, 0.1], cop=FOOT.toe_x + 0.01)
        assert len(off.violations(0.7, FOOT)) == 1 and "centre of pressure" in off.violations(0.7, FOOT)[0]
        assert off.violations(0.7) == []
    # A pull has no centre of pressure worth checking: only the pull is reported.
    for lz, cop in ((-2.0, 0.5), (0.0, float("nan"))):
        issues = impact_result([0.0, lz], [0.0, 0.1], cop=cop).violations(0.7, FOOT)
        assert len(issues) == 1 and "pulls" in issues[0]


def test_impact_violations_state_the_offending_numbers():
    """Each message gives the measured value and the bound it breaks."""
    (pull,) = impact_result([0.0, -0.25], [0.0, 0.1]).violations(0.7)
    assert "Lambda_z = -0.25 N s" in pull
    (cone,) = impact_result([8.0, 10.0], [0.0, 0.1]).violations(0.7)
    assert "|Lx|/Lz = 0.800 > 0.7" in cone
    (off,) = impact_result([0.0, 10.0], [0.0, 0.1], cop=0.2).violations(0.7, FOOT)
    assert "0.2000 m" in off and "[-0.07, 0.15] m" in off
    (still,) = impact_result([0.0, 10.0], [0.0, -0.125]).violations(0.7)
    assert "vz = -0.125 m/s" in still


# -- limits and plumbing of the robot -------------------------------------------------------
#: Per-role (lower, upper, effort) written into a copy of biped7, each role different, both legs alike.
DISTINCT_LIMITS = {"hip": (-1.1, 1.2, 101.0), "knee": (0.05, 2.5, 102.0), "ankle": (-0.9, 0.8, 103.0)}


def write_urdf(tmp_path, name, limits=None, effort=None):
    """A copy of biped7 with the joints' limits replaced: per role, or one effort for the knees."""
    root = ET.parse(BIPED7_URDF).getroot()
    for joint in root.iter("joint"):
        side_role = joint.get("name").split("_")
        if len(side_role) != 2 or side_role[1] not in DISTINCT_LIMITS:
            continue
        limit = joint.find("limit")
        if limits is not None:
            lower, upper, eff = limits[side_role[1]]
            limit.set("lower", str(lower))
            limit.set("upper", str(upper))
            limit.set("effort", str(eff))
        if effort is not None and side_role[1] == "knee":
            limit.set("effort", effort)
    path = tmp_path / name
    ET.ElementTree(root).write(path)
    return path


@pytest.fixture(scope="module")
def distinct(tmp_path_factory) -> Biped:
    """biped7 with different limits on hips, knees and ankles, so that a mix-up of joints shows."""
    return Biped(write_urdf(tmp_path_factory.mktemp("urdf"), "distinct.urdf", limits=DISTINCT_LIMITS))


def test_limits_are_the_urdfs_in_the_order_of_q1(distinct):
    """Torque bounds in q1's order, position bounds of LIMITED_JOINTS (q1, then the swing ankle), the knee's floor."""
    q1_roles = ("ankle", "knee", "hip", "hip", "knee")
    np.testing.assert_array_equal(distinct.torque_limit, [DISTINCT_LIMITS[r][2] for r in q1_roles])
    np.testing.assert_array_equal(distinct.position_limits,
                                  [DISTINCT_LIMITS[r][:2] for r in (*q1_roles, "ankle")])
    assert distinct.knee_min == DISTINCT_LIMITS["knee"][0]
    # The stance models carry the same efforts on their joints, none on the free base.
    for side in SIDES:
        stance = distinct.stance[side]
        np.testing.assert_array_equal(stance.fixed.effortLimit, distinct.torque_limit)
        np.testing.assert_array_equal(stance.floating.effortLimit, [np.inf] * 3 + list(distinct.torque_limit))


def test_massive_stance_models_carry_the_swing_ankles_effort():
    """With massive feet the sixth joint, the swing ankle, has its URDF effort too.

    The robot is built here, not taken from the module's fixture, so that a mutation tool that
    links a constructor to the tests that call it links this one.
    """
    g1 = Biped("g1")
    for side in SIDES:
        stance = g1.stance[side]
        ankle = g1.full.joints[g1.full.getJointId(g1.spec.joint(other_side(side), "ankle"))].idx_v
        assert stance.fixed.effortLimit[-1] == g1.full.effortLimit[ankle]
        np.testing.assert_array_equal(stance.fixed.effortLimit, g1.torque_limit)
        np.testing.assert_array_equal(stance.floating.effortLimit[3:], g1.torque_limit)
        assert np.all(np.isinf(stance.floating.effortLimit[:3]))


def test_a_configured_torque_limit_overrides_the_urdfs():
    """``ContactConfig.torque_limit`` bounds every torque, however small (it need only be positive)."""
    from planar_biped.config import ContactConfig

    for limit in (120.0, 0.5):
        np.testing.assert_array_equal(Biped(contact=ContactConfig(torque_limit=limit)).torque_limit, np.full(5, limit))
    np.testing.assert_array_equal(Biped().torque_limit, np.full(5, 150.0))  # the URDF's effort


def test_a_urdf_torque_limit_of_zero_is_refused(tmp_path):
    """A knee that may deliver no torque cannot satisfy (10): the robot is refused, the message shows the limits.

    (Negative and non-finite limits cannot get this far: the URDF parser and ``ContactConfig``
    refuse them.)
    """
    path = write_urdf(tmp_path, "effort_0.urdf", effort="0")
    with pytest.raises(RobotModelError, match=r"^torque limits must be positive and finite, got \[150\."):
        Biped(path)


def test_different_feet_are_refused_with_a_message_saying_so(tmp_path):
    """The message says what is wrong, in words a user can act on."""
    text = BIPED7_URDF.read_text()
    toe = '<child link="right_toe"/>\n    <origin xyz="0.15 0 -0.05"'
    path = tmp_path / "long_right_foot.urdf"
    path.write_text(text.replace(toe, toe.replace("0.15", "0.18")))
    with pytest.raises(RobotModelError, match=r"^the two feet differ: the flat-foot model needs identical feet$"):
        Biped(path)


def test_joint_positions_append_the_flat_swing_foots_ankle(biped, rng):
    """Absolute pitches add along the chain: a flat swing foot needs ankle = q0 + q1 + q2 - q3 - q4.

    One posture (5,) gives (6,), a trajectory (n, 5) gives (n, 6), as floats whatever the input.
    """
    q = rng.uniform(-0.5, 0.5, (4, 5))
    expected = np.column_stack([q, q[:, 0] + q[:, 1] + q[:, 2] - q[:, 3] - q[:, 4]])
    np.testing.assert_allclose(biped.joint_positions(q), expected, atol=1e-15)
    np.testing.assert_allclose(biped.joint_positions(q[1]), expected[1], atol=1e-15)
    assert biped.joint_positions([0, 1, 0, 0, 0]).dtype == np.float64


@pytest.mark.parametrize("robot", ["biped7", "g1"])
def test_S_maps_q1_to_the_stance_models_joint_coordinates(rng, robot):
    """The map S gives the joint coordinates q' = S q1.

    The stance leg's signs are flipped and, with massive feet, the slaved swing ankle is appended.
    The robot is built here (not shared by a fixture) so that the constructors are linked to this test.
    """
    robot_model = Biped(robot)
    stance = robot_model.stance["right"]
    q1, dq1, _ = postures(rng, 1)[0]
    stance.set_state(q1, dq1)
    assert stance.S.shape == (robot_model.nj, 5)
    np.testing.assert_allclose(stance.S @ q1, stance.q[3:], atol=1e-15)
    np.testing.assert_allclose(stance.S @ dq1, stance.v[3:], atol=1e-15)
    expected = np.diag(STANCE_SIGN)
    if robot_model.nj == 6:
        expected = np.vstack([expected, SWING_ANKLE_ROW])
    np.testing.assert_array_equal(stance.S, expected)


def test_set_state_refuses_a_wrong_shape_and_says_which(biped):
    """The stance model's own shape check (the hot path's only one) reports both shapes."""
    stance = biped.stance["left"]
    with pytest.raises(StateError, match=r"got \(4,\) and None$"):
        stance.set_state(np.zeros(4))
    with pytest.raises(StateError, match=r"got \(5,\) and \(4,\)$"):
        stance.set_state(np.zeros(5), np.zeros(4))
    with pytest.raises(StateError, match=r"got \(1, 5\) and \(5,\)$"):
        stance.set_state(np.zeros((1, 5)), np.zeros(5))


# -- a freshly built robot against its full model -------------------------------------------
def stance_model_joint_names(massive):
    names = ["universe", "stance_foot", "stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee"]
    return names + ["swing_ankle"] if massive else names


@pytest.mark.parametrize("robot", ["biped7", "g1"])
def test_a_freshly_built_robot_agrees_with_its_full_model(rng, robot):
    """Build the robot here (the shared fixtures are built once) and check its stance models end to end.

    Against the trunk-rooted full model: the named points, the swing sole's position and
    velocity, the heights, the energies and the floating-base equations of motion; then the
    impact: the landing foot stops and the lifting foot leaves at the reported velocity.
    """
    built = Biped(robot)
    model, data = built.full, built.full.createData()
    assert built.gravity == pytest.approx(9.81) and built.mass == pytest.approx(pin.computeTotalMass(model))
    assert isinstance(built.full_data, pin.Data) and len(built.full_data.oMi) == model.njoints  # for the figures
    for side in SIDES:
        swing = other_side(side)
        stance = built.stance[side]
        assert list(stance.floating.names) == stance_model_joint_names(built.massive_feet)
        assert (stance.side, stance.swing_side) == (side, swing)
        assert stance.gravity == pytest.approx(9.81) and stance.mass == pytest.approx(built.mass)
        joint = {(s, r): model.getJointId(built.spec.joint(s, r)) for s in SIDES for r in ("hip", "ankle")}
        sole, swing_sole = (model.getFrameId(built.spec.foot_frame(s, "sole")) for s in (side, swing))
        for q1, dq1, ddq1 in postures(rng, 2):
            q, v = built.full_state(side, 0.0, q1, dq1)
            pin.forwardKinematics(model, data, q, v)
            pin.updateFramePlacements(model, data)
            origin = data.oMf[sole].translation
            expected = {"hip": data.oMi[joint[side, "hip"]].translation, "com": pin.centerOfMass(model, data, q),
                        "trunk_com": data.oMi[1].act(model.inertias[1].lever),
                        "swing_ankle": data.oMi[joint[swing, "ankle"]].translation,
                        "stance_ankle": data.oMi[joint[side, "ankle"]].translation}
            points = stance.points(q1)
            for name, value in expected.items():
                np.testing.assert_allclose(points[name], (value - origin)[[0, 2]], atol=1e-12, err_msg=name)
            pos, vel = stance.swing_foot(q1, dq1)
            np.testing.assert_allclose(pos, (data.oMf[swing_sole].translation - origin)[[0, 2]], atol=1e-12)
            np.testing.assert_allclose(vel, pin.getFrameVelocity(model, data, swing_sole, LWA).linear[[0, 2]],
                                       atol=1e-12)
            assert stance.heights(q1)[:2] == pytest.approx((pos[1], expected["hip"][2] - origin[2]), abs=1e-12)
            kinetic, potential = stance.energy(q1, dq1)
            assert kinetic == pytest.approx(pin.computeKineticEnergy(model, data, q, v), abs=1e-9)
            assert potential == pytest.approx(pin.computePotentialEnergy(model, data, q), abs=1e-9)
            # M a + h = S^T u + J^T lambda on the full model.
            a, _ = full_acceleration(built, side, q, v, ddq1)
            u, wrench = stance.inverse_dynamics(q1, dq1, ddq1)
            J = pin.computeFrameJacobian(model, data, q, sole, LWA)[[0, 2, 4]]
            rhs = J.T @ wrench
            names = [*q1_joint_names(built.spec, side)] + ([built.spec.joint(swing, "ankle")] if built.nj == 6 else [])
            for k, name in enumerate(names):
                rhs[vidx(model, name)] += u[k]
            np.testing.assert_allclose(pin.rnea(model, data, q, v, a), rhs, atol=1e-8)
        # The impact: the landing foot stops (its ankle, and with massive feet its pitch too).
        q1, dq1, _ = postures(rng, 1)[0]
        hit = impact(stance, q1, dq1)
        _, v_plus, *_ = impact_solve(stance, q1, dq1)
        floating = stance.floating
        fdata = floating.createData()
        pin.forwardKinematics(floating, fdata, stance.q, v_plus)
        landing = floating.getFrameId("swing_foot" if built.massive_feet else "swing_ankle")
        twist = pin.getFrameVelocity(floating, fdata, landing, LWA)
        np.testing.assert_allclose(twist.linear[[0, 2]], 0.0, atol=1e-10)
        if built.massive_feet:
            assert twist.angular[1] == pytest.approx(0.0, abs=1e-10)
        new_pos, new_vel = built.stance[swing].swing_foot(hit.q1, hit.dq1)
        np.testing.assert_allclose(new_vel, hit.liftoff_velocity, atol=1e-10)
        np.testing.assert_allclose(new_pos[0], -hit.step, atol=1e-10)
