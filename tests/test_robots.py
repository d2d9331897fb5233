"""Robot descriptions, the sagittal reduction of a 3D URDF, and massive feet, on Unitree G1.

G1 comes from ``example-robot-data``: its URDF is read independently here (yourdfpy) to
check what the reduction lumps together, and the trunk-rooted full model (Pinocchio's
reduction, rooted at the pelvis) is the reference the stance models with a slaved,
massive swing foot must satisfy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from full_model import full_acceleration, vidx

from planar_biped.config import DEFAULT, REFERENCE_LEG_LENGTH
from planar_biped.errors import RobotModelError
from planar_biped.model import Biped, impact, load_spec, other_side
from planar_biped.model.spec import package_share
from planar_biped.model.urdf import q1_joint_names
from planar_biped.robots import BIPED7_URDF, resource

SIDES = ("left", "right")
LWA = pin.LOCAL_WORLD_ALIGNED
#: G1's leg links by the part of the sagittal biped they are lumped into.
G1_PARTS = {"thigh": ("hip_pitch_link", "hip_roll_link", "hip_yaw_link"), "shank": ("knee_link",),
            "foot": ("ankle_pitch_link", "ankle_roll_link")}


@pytest.fixture(scope="module")
def g1() -> Biped:
    return Biped("g1")


@pytest.fixture(scope="module")
def urdf(g1) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(g1.urdf_path), build_scene_graph=False, load_meshes=False)


def random_state(rng, n=1):
    """Walking postures (knees flexed) with brisk velocities and accelerations."""
    lo = np.array([-0.4, 0.05, -0.6, -0.6, 0.05])
    hi = np.array([0.4, 1.0, 0.6, 0.6, 1.2])
    return [(rng.uniform(lo, hi), rng.normal(0.0, 2.0, 5), rng.normal(0.0, 10.0, 5)) for _ in range(n)]


def trunk_com_jacobian(model, q):
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    J = pin.computeJointJacobian(model, data, q, 1)
    Jp = J[:3] - pin.skew(model.inertias[1].lever) @ J[3:]
    return (data.oMi[1].rotation @ Jp)[[0, 2]]


def touchdown_state(biped, rng):
    """A pre-impact state: the swing sole on the ground, falling forward, with random joint rates.

    A stance pose is drawn, the swing leg mirrors it, then the swing hip and knee are corrected
    (least-norm Newton steps) to put the swing sole on the ground: the legs need not be equally long.
    """
    stance = biped.stance["left"]
    phi_t = rng.uniform(0.15, 0.3)
    phi_s = phi_t + rng.uniform(0.05, 0.3)
    theta = rng.uniform(-0.15, 0.15)
    q1 = np.array([-phi_s, phi_s - phi_t, phi_t - theta, -phi_s - theta, phi_s - phi_t])
    for _ in range(50):
        height = stance.swing_foot(q1, np.zeros(5))[0][1]
        if abs(height) < 1e-14:
            break
        grad = np.array([(stance.swing_foot(q1 + 1e-7 * e, np.zeros(5))[0][1] - height) / 1e-7
                         for e in np.eye(5)[3:]])
        q1[3:] -= grad * height / (grad @ grad)
    assert np.abs(stance.swing_foot(q1, np.zeros(5))[0][1]) < 1e-12
    return q1, np.array([-1.5, 0.0, 0.0, 0.0, 0.0]) + rng.normal(0.0, 1.0, 5)


# -- the description and the reduction ------------------------------------------------------
def test_g1_is_found_where_example_robot_data_is_installed(g1):
    share = package_share("example-robot-data")
    assert g1.urdf_path.is_file() and share in g1.urdf_path.parents
    assert g1.spec.package_dirs == (share.parent,)
    assert load_spec("g1") == g1.spec and g1.spec.family_path == resource("g1_family.npz")


def test_the_reduction_lumps_the_urdf_links_by_part(g1, urdf):
    """Trunk, thigh, shank and foot masses, inertia-weighted COMs: the URDF's links summed (yourdfpy)."""
    masses = {name: link.inertial.mass for name, link in urdf.link_map.items() if link.inertial is not None}
    legs = {f"{s}_{link}" for s in SIDES for links in G1_PARTS.values() for link in links}
    full = g1.full
    assert g1.mass == pytest.approx(sum(masses.values()), abs=1e-9)
    assert full.inertias[1].mass == pytest.approx(sum(m for n, m in masses.items() if n not in legs), abs=1e-9)
    for part, role in (("thigh", "hip"), ("shank", "knee"), ("foot", "ankle")):
        for side in SIDES:
            expected = sum(masses[f"{side}_{link}"] for link in G1_PARTS[part])
            assert full.inertias[full.getJointId(g1.spec.joint(side, role))].mass == pytest.approx(expected, abs=1e-12)
    summary = g1.summary()
    assert summary["link_masses_kg"]["foot"] == pytest.approx(0.682, abs=1e-9)
    assert g1.massive_feet and g1.nj == 6
    # Hip to knee through the locked roll and yaw joints, knee to ankle: the URDF's joint origins.
    o = {n: urdf.joint_map[n].origin[:3, 3] for n in ("left_hip_roll_joint", "left_hip_yaw_joint",
                                                      "left_knee_joint", "left_ankle_pitch_joint")}
    roll = urdf.joint_map["left_hip_roll_joint"].origin[:3, :3]  # the yaw frame is the roll frame at zero
    hip_to_knee = (o["left_hip_roll_joint"] + roll @ (o["left_hip_yaw_joint"] + o["left_knee_joint"]))[[0, 2]]
    assert summary["thigh_m"] == pytest.approx(np.linalg.norm(hip_to_knee), abs=1e-9)
    assert summary["shank_m"] == pytest.approx(np.linalg.norm(o["left_ankle_pitch_joint"][[0, 2]]), abs=1e-12)


def test_every_kept_joint_pitches_about_the_world_y_axis(g1):
    data = g1.full.createData()
    pin.forwardKinematics(g1.full, data, pin.neutral(g1.full))
    for name in g1.spec.joint_names():
        jid = g1.full.getJointId(name)
        assert g1.full.joints[jid].shortname() == "JointModelRY"
        np.testing.assert_allclose(data.oMi[jid].rotation, np.eye(3), atol=1e-12)
    assert g1.full.nq == 3 + 6  # the planar root and the six pitch joints: every other joint is locked


def test_the_foot_is_read_from_its_collision_spheres(g1, urdf):
    roll = urdf.joint_map["left_ankle_roll_joint"].origin[2, 3]
    collisions = urdf.link_map["left_ankle_roll_link"].collisions
    spheres = [(c.origin[:3, 3], c.geometry.sphere.radius) for c in collisions if c.geometry.sphere is not None]
    assert len(spheres) == 4
    assert g1.foot.ankle_height == pytest.approx(-(roll + min(p[2] - r for p, r in spheres)), abs=1e-12)
    assert g1.foot.heel_x == pytest.approx(min(p[0] for p, _ in spheres), abs=1e-12)
    assert g1.foot.toe_x == pytest.approx(max(p[0] for p, _ in spheres), abs=1e-12)
    assert (g1.foot.ankle_height, g1.foot.heel_x, g1.foot.toe_x) == pytest.approx((0.052558, -0.05, 0.12), abs=1e-9)


def test_limits_come_from_the_urdf(g1, urdf):
    def limit(joint):
        return urdf.joint_map[joint].limit

    order = [("ankle_pitch", "left"), ("knee", "left"), ("hip_pitch", "left"), ("hip_pitch", "right"),
             ("knee", "right")]
    names = [f"{side}_{j}_joint" for j, side in order]
    np.testing.assert_allclose(g1.torque_limit, [limit(n).effort for n in names] + [limit("right_ankle_pitch_joint")
                                                                                     .effort])
    np.testing.assert_allclose(g1.position_limits[:5], [[limit(n).lower, limit(n).upper] for n in names])
    np.testing.assert_allclose(g1.position_limits[5], [limit("right_ankle_pitch_joint").lower,
                                                      limit("right_ankle_pitch_joint").upper])


def test_the_root_is_where_the_urdf_puts_it(g1, urdf, rng):
    """The pelvis sits 0.1027 m above the hip axis: the full model's root is there, the soles on the ground."""
    hip = urdf.joint_map["left_hip_pitch_joint"].origin[:3, 3]
    model, data = g1.full, g1.full.createData()
    for side in SIDES:
        for q1, dq1, _ in random_state(rng, 3):
            q, v = g1.full_state(side, 0.4, q1, dq1)
            pin.forwardKinematics(model, data, q, v)
            pin.updateFramePlacements(model, data)
            sole = model.getFrameId(g1.spec.foot_frame(side, "sole"))
            np.testing.assert_allclose(data.oMf[sole].translation[[0, 2]], [0.4, 0.0], atol=1e-12)
            np.testing.assert_allclose(data.oMf[sole].rotation, np.eye(3), atol=1e-12)
            np.testing.assert_allclose(pin.getFrameVelocity(model, data, sole, LWA).vector, 0.0, atol=1e-12)
            hip_world = data.oMi[model.getJointId(g1.spec.joint(side, "hip"))].translation
            np.testing.assert_allclose(data.oMi[1].actInv(hip_world)[[0, 2]], hip[[0, 2]], atol=1e-12)
        q, _ = g1.full_state(side, 0.0, np.array([0.0, 0.0, 0.0, 0.0, 0.0]))
        assert q[1] == pytest.approx(g1.leg_length - hip[2], abs=1e-12)  # standing straight: pelvis above the hips


def test_settings_scale_with_the_leg(g1):
    r = round(g1.leg_length, 9) / REFERENCE_LEG_LENGTH
    scaled_only = dataclasses.replace(g1.spec, settings=())  # without the description's own settings
    config = scaled_only.configure(DEFAULT, g1.leg_length)
    assert config.gait.speed == pytest.approx(np.sqrt(r), rel=1e-12)  # Froude: v^2 / (g l) kept
    assert config.gait.speed == pytest.approx(0.90, abs=0.005)
    np.testing.assert_allclose(config.gait.step_lengths, np.array(DEFAULT.gait.step_lengths) * r, rtol=1e-12)
    np.testing.assert_allclose(config.control.p1_domain, np.array(DEFAULT.control.p1_domain) * r, rtol=1e-12)
    assert config.sim.hip_min_height == pytest.approx(DEFAULT.sim.hip_min_height * r, rel=1e-12)
    assert config.push == DEFAULT.push and config.contact == DEFAULT.contact
    assert Biped().configure(DEFAULT) == DEFAULT  # biped7 is the reference: its settings are the defaults
    # The description's [settings] come last: G1 stops its gaits (and so its domain) at 0.44 m.
    own = g1.configure(DEFAULT)
    assert own.gait.step_lengths == (0.24, 0.27, 0.30, 0.33, 0.36, 0.39, 0.42, 0.44)
    assert own.control.p1_domain == (0.24, 0.44) and own.gait.overrun == 0.001
    assert own.gait.speed == config.gait.speed and own.sim == config.sim


def test_description_settings_are_checked(tmp_path):
    text = resource("g1.toml").read_text()
    for bad, message in (("[settings.gaits]\nspeed = 1.0\n", "not a group"),
                         ("[settings.gait]\nsped = 1.0\n", "not a setting of GaitConfig"),
                         ("[settings.gait]\nspeed = 'fast'\n", "must be a number"),
                         ("[settings.gait]\nstep_lengths = ['long']\n", "list of numbers")):
        path = tmp_path / "g1_bad.toml"
        path.write_text(text.split("[settings.gait]")[0] + bad)
        with pytest.raises(RobotModelError, match=message):
            load_spec(path)


# -- massive feet: the stance model against the full model -----------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_massive_feet_satisfy_the_full_floating_base_equations(g1, rng, side):
    """M a + h = S^T u + J^T lambda (+ push) on the pelvis-rooted model, u with the swing ankle's torque."""
    model, data = g1.full, g1.full.createData()
    names = [*q1_joint_names(g1.spec, side), g1.spec.joint(other_side(side), "ankle")]
    worst, peak_ankle = 0.0, 0.0
    for k, (q1, dq1, ddq1) in enumerate(random_state(rng, 8)):
        push = np.array([rng.normal(0, 300.0), rng.normal(0, 100.0)]) if k % 2 else None
        q, v = g1.full_state(side, rng.uniform(-1, 1), q1, dq1)
        a, J = full_acceleration(g1, side, q, v, ddq1)
        u, wrench = g1.stance[side].inverse_dynamics(q1, dq1, ddq1, push=push)
        assert u.shape == (6,)
        rhs = J.T @ wrench
        for i, name in enumerate(names):
            rhs[vidx(model, name)] += u[i]
        if push is not None:
            rhs += trunk_com_jacobian(model, q).T @ push
        worst = max(worst, np.abs(pin.rnea(model, data, q, v, a) - rhs).max())
        peak_ankle = max(peak_ankle, abs(u[5]))
    print(f"G1 full floating-base residual ({side}): {worst:.2e}; swing-ankle torque up to {peak_ankle:.2f} N m")
    assert worst < 1e-9
    assert peak_ankle > 0.1  # the swing foot's mass needs a torque: it is not dropped


@pytest.mark.parametrize("side", SIDES)
def test_the_swing_ankle_constraint_produces_the_commanded_torque(g1, rng, side):
    """Under the five torques of q1 the plant's foot-flat constraint reproduces the motion and the sixth torque."""
    stance = g1.stance[side]
    for k, (q1, dq1, ddq1) in enumerate(random_state(rng, 6)):
        push = np.array([250.0, -40.0]) if k % 2 else None
        u, wrench = stance.inverse_dynamics(q1, dq1, ddq1, push=push)
        np.testing.assert_allclose(stance.forward_dynamics(q1, dq1, u[:5], push=push), ddq1, atol=1e-9)
        s = stance.joint_sign[:5]
        tau = np.append(s * u[:5], 0.0)
        if push is not None:
            stance.set_state(q1)
            tau += stance.trunk_com_jacobian()[:, 3:].T @ push
        _, ankle = stance.accelerations(s * q1, s * dq1, tau)
        assert ankle == pytest.approx(u[5], abs=1e-9)
        u0, _ = stance.inverse_dynamics(q1, dq1, np.zeros(5), push=push)
        np.testing.assert_allclose(stance.mass_matrix(q1) @ ddq1, u - u0, atol=1e-9)
        rd = stance.reduced_dynamics(q1, dq1)
        u_free, wrench_free = stance.inverse_dynamics(q1, dq1, ddq1)
        np.testing.assert_allclose(rd.M1 @ ddq1 + rd.h1, u_free, atol=1e-9)
        np.testing.assert_allclose(rd.M2 @ ddq1 + rd.h2, wrench_free, atol=1e-9)


def test_energy_counts_both_feet(g1, rng):
    model, data = g1.full, g1.full.createData()
    for side in SIDES:
        for q1, dq1, _ in random_state(rng, 3):
            q, v = g1.full_state(side, 0.0, q1, dq1)
            kinetic, potential = g1.stance[side].energy(q1, dq1)
            assert kinetic == pytest.approx(pin.computeKineticEnergy(model, data, q, v), abs=1e-10)
            assert potential == pytest.approx(pin.computePotentialEnergy(model, data, q), abs=1e-10)


@pytest.mark.parametrize("side", SIDES)
def test_massive_impact_conserves_momentum(g1, rng, side):
    """On the full model: the impulse acts through the landing foot and the lifting foot's ankle only.

    Linear momentum jumps by (Lambda_x, Lambda_z); angular momentum about the impulse's centre
    of pressure is conserved; the landing foot stops flat, the lifting foot stays flat.
    """
    model, data = g1.full, g1.full.createData()
    new = other_side(side)
    landing = model.getFrameId(g1.spec.foot_frame(new, "sole"))
    lifting = model.getFrameId(g1.spec.foot_frame(side, "sole"))
    old_ankle = vidx(model, g1.spec.joint(side, "ankle"))
    worst = {"momentum": 0.0, "angular": 0.0, "foot": 0.0}
    for _ in range(6):
        q1, dq1 = touchdown_state(g1, rng)
        hit = impact(g1.stance[side], q1, dq1)
        q_minus, v_minus = g1.full_state(side, 0.0, q1, dq1)
        q_plus, v_plus = g1.full_state(new, hit.step, hit.q1, hit.dq1)
        np.testing.assert_allclose(q_plus, q_minus, atol=1e-12)  # the same robot in the same place
        pin.forwardKinematics(model, data, q_plus, v_plus)
        pin.updateFramePlacements(model, data)
        worst["foot"] = max(worst["foot"], np.abs(pin.getFrameVelocity(model, data, landing, LWA).vector).max())
        old = pin.getFrameVelocity(model, data, lifting, LWA).vector
        assert old[4] == pytest.approx(0.0, abs=1e-10)  # still flat
        np.testing.assert_allclose(old[[0, 2]], hit.liftoff_velocity, atol=1e-10)
        # Generalised momentum: M dv = J_land^T Lambda + e_ankle * (impulse of the lifting ankle).
        M = pin.crba(model, data, q_minus)
        M = np.triu(M) + np.triu(M, 1).T
        pin.framesForwardKinematics(model, data, q_minus)
        ankle = model.getFrameId(g1.spec.foot_frame(new, "sole"))
        J = pin.computeFrameJacobian(model, data, q_minus, ankle, LWA)[[0, 2, 4]]
        B = np.zeros(model.nv)
        B[old_ankle] = 1.0
        A = np.column_stack([J.T, B])
        x, *_ = np.linalg.lstsq(A, M @ (v_plus - v_minus), rcond=None)
        worst["momentum"] = max(worst["momentum"], np.abs(A @ x - M @ (v_plus - v_minus)).max())
        np.testing.assert_allclose(x[:2], hit.impulse, atol=1e-9)
        # At the landing sole the impulse's moment is that about the ankle plus h Lambda_x.
        assert x[2] == pytest.approx(hit.impulse_moment + g1.foot.ankle_height * hit.impulse[0], abs=1e-9)
        # The lifting ankle's impulse mu acts on the stance model's q'_1 = -q_ankle (URDF): -mu here.
        assert x[3] == pytest.approx(-hit.ankle_impulse, abs=1e-9)
        # Centroidal check: linear momentum jumps by the impulse, angular momentum about its CoP is kept.
        cop = data.oMf[landing].translation + np.array([hit.impulse_cop, 0.0, 0.0])
        P, L = [], []
        for v in (v_minus, v_plus):
            pin.computeCentroidalMomentum(model, data, q_minus, v)
            h = data.hg
            com = data.com[0]
            P.append(h.linear[[0, 2]])
            L.append(h.angular[1] + np.cross(com - cop, h.linear)[1])
        np.testing.assert_allclose(P[1] - P[0], hit.impulse, atol=1e-9)
        worst["angular"] = max(worst["angular"], abs(L[1] - L[0]))
        ke = [pin.computeKineticEnergy(model, data, q_minus, v) for v in (v_minus, v_plus)]
        assert hit.energy_loss == pytest.approx(ke[0] - ke[1], abs=1e-9) and hit.energy_loss > 0.0
    print(f"G1 impact ({side}): {worst}")
    assert worst["momentum"] < 1e-9 and worst["angular"] < 1e-9 and worst["foot"] < 1e-10


def test_feet_of_vanishing_mass_give_the_massless_numbers(tmp_path, rng):
    """The sixth joint with a 1 mg foot approaches the paper's massless-foot model (the two code paths agree)."""
    text = BIPED7_URDF.read_text()
    for side in SIDES:
        link = f'<link name="{side}_foot">\n'
        assert link in text
        text = text.replace(link, link + '    <inertial><origin xyz="0.04 0 -0.025" rpy="0 0 0"/><mass value="1e-6"/>'
                            '<inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>\n')
    path = tmp_path / "biped7_light_feet.urdf"
    path.write_text(text)
    light, plain = Biped(path), Biped()
    assert light.nj == 6 and plain.nj == 5
    for side in SIDES:
        for q1, dq1, ddq1 in random_state(rng, 4):
            u6, w6 = light.stance[side].inverse_dynamics(q1, dq1, ddq1)
            u5, w5 = plain.stance[side].inverse_dynamics(q1, dq1, ddq1)
            np.testing.assert_allclose(u6[:5], u5, atol=1e-4)
            np.testing.assert_allclose(w6, w5, atol=1e-4)
            assert abs(u6[5]) < 1e-4
            np.testing.assert_allclose(light.stance[side].forward_dynamics(q1, dq1, u5),
                                       plain.stance[side].forward_dynamics(q1, dq1, u5), atol=1e-3)
    for _ in range(4):
        q1, dq1 = touchdown_state(plain, rng)
        a, b = impact(light.stance["left"], q1, dq1), impact(plain.stance["left"], q1, dq1)
        np.testing.assert_allclose(a.dq1, b.dq1, atol=1e-4)
        np.testing.assert_allclose(a.impulse, b.impulse, atol=1e-4)
        assert abs(a.impulse_moment) < 1e-4 and abs(a.ankle_impulse) < 1e-4


# -- bad descriptions -----------------------------------------------------------------------
def test_a_joint_that_is_not_a_pitch_joint_is_refused(tmp_path):
    spec = load_spec("g1")
    legs = tuple(dataclasses.replace(leg, hip=leg.hip.replace("pitch", "roll")) for leg in spec.legs)
    with pytest.raises(RobotModelError, match="(?i)chain|not about y|sagittal"):
        Biped(dataclasses.replace(spec, legs=legs))


@pytest.mark.parametrize("axis, message", [("0 -1 0", "the world's -y"), ("1 0 0", "not a sagittal")])
def test_a_joint_about_another_axis_is_refused(tmp_path, axis, message):
    path = tmp_path / "axis.urdf"
    path.write_text(BIPED7_URDF.read_text().replace('<axis xyz="0 1 0"/>', f'<axis xyz="{axis}"/>', 1))
    with pytest.raises(RobotModelError, match=message):
        Biped(path)


def test_unknown_names_and_files_are_clear_errors(tmp_path):
    spec = load_spec("g1")
    legs = (dataclasses.replace(spec.legs[0], knee="left_knee_jiont"), spec.legs[1])
    with pytest.raises(RobotModelError, match="left_knee_jiont"):
        Biped(dataclasses.replace(spec, legs=legs))
    with pytest.raises(RobotModelError, match="root link"):
        Biped(dataclasses.replace(spec, trunk="torso_link"))
    with pytest.raises(RobotModelError, match="unknown robot"):
        load_spec("talos")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nurdf = [")
    with pytest.raises(RobotModelError, match="not valid TOML"):
        load_spec(bad)
    bad.write_text("name = 'x'\nurdf = 'x.urdf'\ntrunk = 't'\n")
    with pytest.raises(RobotModelError, match="lacks 'legs'"):
        load_spec(bad)
    bad.write_text(resource("g1.toml").read_text().replace("example-robot-data", "no-such-robot-data"))
    with pytest.raises(RobotModelError, match="pip install no-such-robot-data"):
        load_spec(bad)


def test_a_description_file_beside_its_own_urdf(tmp_path):
    """A user's robot: a TOML naming the parts of a URDF next to it; biped7's names under a new name."""
    (tmp_path / "mine.urdf").write_text(BIPED7_URDF.read_text())
    text = resource("biped7.toml").read_text().replace('name = "biped7"', 'name = "mine"').replace(
        'urdf = "biped7.urdf"', 'urdf = "mine.urdf"')
    (tmp_path / "mine.toml").write_text(text)
    mine = Biped(tmp_path / "mine.toml")
    assert mine.name == "mine" and mine.spec.family_path == tmp_path / "mine_family.npz"
    assert mine.mass == pytest.approx(40.0) and mine.nj == 5


# -- G1 through the pipeline -----------------------------------------------------------------
@pytest.fixture(scope="module")
def g1_setup(g1):
    from planar_biped.reference import load_family

    config = g1.configure(DEFAULT)
    return g1, config, load_family(biped=g1, config=config.gait)


def test_g1_family_is_its_own(g1_setup):
    from planar_biped.errors import FamilyError
    from planar_biped.reference import load_family

    g1, config, family = g1_setup
    assert family.domain[0] == pytest.approx(config.control.p1_domain, abs=1e-12)
    assert family.fit_errors[0] < 1e-9  # exact at p1*
    assert family.gaits[0].step_length == pytest.approx(config.gait.speed * family.T_star, abs=1e-12)
    with pytest.raises(FamilyError, match="another robot"):
        load_family(resource("g1_family.npz"), Biped())
    with pytest.raises(FamilyError, match="other settings"):
        load_family(resource("g1_family.npz"), g1)  # biped7's settings, not G1's
    with pytest.raises(FamilyError, match="another description"):
        mirrored = Biped(dataclasses.replace(g1.spec, legs=tuple(reversed(g1.spec.legs))))  # described otherwise
        load_family(resource("g1_family.npz"), mirrored, config.gait)


def test_g1_walks_steadily_and_its_swing_ankle_holds_the_foot(g1_setup):
    from planar_biped.experiments import steady_walk
    from planar_biped.experiments.analysis import commanded, joint_limit_excursion, simulated_violation

    g1, config, family = g1_setup
    walk = steady_walk(8, "both", config=config, biped=g1, family=family)
    log = walk.log
    assert log.fell() is None and len(walk.touchdown_states) == 8
    assert walk.commanded_violation < 0.0 and walk.relaxed_ticks == 0
    assert simulated_violation(log, g1) < 0.0  # the simulated wrench and six torques comply with (11)
    assert walk.tracking_error < 1e-4
    # Periodic: the state after each impact repeats.
    after = np.array([q for q, _ in walk.touchdown_states[2:]])
    assert np.abs(np.diff(after, axis=0)).max() < 1e-5
    # The plant's swing ankle produces the torque (13) commands for it, inside its 35 N m bound.
    _, u = commanded(log)
    assert u.shape[1] == 6
    swing = ~np.isnan(log.swing_ankle_torque)
    assert swing.all() and np.abs(log.swing_ankle_torque).max() < g1.torque_limit[5]
    assert np.abs(log.swing_ankle_torque - u[:, 5]).max() < 0.05  # mid-interval vs start of interval
    assert np.abs(log.swing_ankle_torque).max() > 0.1
    assert joint_limit_excursion(log, g1)[0] < 1e-4  # the URDF's ranges, to the tracking error


def test_g1_adapting_both_parameters_recovers_several_times_more(g1_setup):
    from planar_biped.experiments import push_run

    g1, config, family = g1_setup
    run = {"config": config, "biped": g1, "family": family, "keep_log": False}
    assert push_run(50.0, "none", **run).recovered
    assert not push_run(75.0, "none", **run).recovered
    both = push_run(500.0, "both", **run)
    assert both.recovered, both.reason  # 10x what pure tracking survives


@pytest.mark.slow
def test_g1_push_sweep_orders_the_strategies(g1_setup):
    from planar_biped.experiments import push_sweep

    _, config, _ = g1_setup
    result = push_sweep(["none", "p1", "both"], config=config, robot="g1")
    none, p1, both = (result[s].max_push_N for s in ("none", "p1", "both"))
    print(f"G1 maximum pushes: none {none:.0f} N, p1 {p1:.0f} N, both {both:.0f} N")
    assert 0.0 < none < p1 < both and both > 5 * none


# -- biped7 keeps its numbers ---------------------------------------------------------------------
def test_massless_feet_keep_the_five_joint_model_exactly(rng):
    """No sixth joint, S = diag(STANCE_SIGN), one plain aba: the code path biped7's results come from."""
    from planar_biped.model import STANCE_SIGN

    biped = Biped()
    assert not biped.massive_feet and biped.nj == 5
    for side in SIDES:
        stance = biped.stance[side]
        assert stance.floating.nv == 8 and stance.fixed.nv == 5
        np.testing.assert_array_equal(stance.S, np.diag(STANCE_SIGN))
        for q1, dq1, _ in random_state(rng, 3):
            q, v, tau = STANCE_SIGN * q1, STANCE_SIGN * dq1, rng.normal(0.0, 50.0, 5)
            assert stance.joints(q) is q
            a, ankle = stance.accelerations(q, v, tau)
            np.testing.assert_array_equal(a, pin.aba(stance.fixed, stance.fixed.createData(), q, v, tau))
            assert ankle == 0.0
            M = pin.crba(stance.floating, stance.floating.createData(), np.concatenate([np.zeros(3), q]))
            M = np.triu(M) + np.triu(M, 1).T
            rd = stance.reduced_dynamics(q1, dq1)
            np.testing.assert_array_equal(rd.M1, STANCE_SIGN[:, None] * M[3:, 3:] * STANCE_SIGN)
            np.testing.assert_array_equal(rd.M2, M[:3, 3:] * STANCE_SIGN)


@pytest.mark.slow
def test_biped7_push_table_is_unchanged(paper_sweep):
    """The README's table, to the bisection's last step: 92 / 493 / 559 / 1430 N (~20 s)."""
    result = paper_sweep
    assert {s: r.max_push_N for s, r in result.items()} == {"none": 92.1875, "p1": 492.96875, "p2": 558.59375,
                                                             "both": 1430.46875}
    assert {s: r.first_failure_N for s, r in result.items()} == {"none": 100.0, "p1": 500.0, "p2": 575.0,
                                                                  "both": 1450.0}
