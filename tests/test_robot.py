"""The robot description: the committed URDF, its numbers against the paper, and its kinematics.

Expected numbers are typed from the paper (Wieber & Chevallereau, section 4.1), from the
RABBIT data of Westervelt, Grizzle & Koditschek (IEEE TAC 2003) for the centres of mass, and
from the project's foot geometry (docs/modelling.md) -- never read back from the generator,
``planar_biped/robots/make_biped7.py``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from planar_biped.robots import BIPED7_URDF

ROBOTS = Path(__file__).resolve().parent.parent / "planar_biped" / "robots"
SIDES = ("left", "right")
G = 9.81

# segment: (length [m], mass [kg], inertia about the COM about y [kg m^2], COM from the upper joint [m])
PAPER = {
    "trunk": (0.625, 20.0, 2.22, 0.20),   # COM 0.20 m *above* the hip
    "thigh": (0.4, 6.8, 1.08, 0.163),     # COM 0.163 m below the hip
    "shank": (0.4, 3.2, 0.93, 0.128),     # COM 0.128 m below the knee
}
FOOT_LENGTH, ANKLE_HEIGHT, HEEL_BEHIND_ANKLE = 0.22, 0.05, 0.07
TOTAL_MASS = 40.0  # 20 + 2 * (6.8 + 3.2)


def _load_generator():
    spec = importlib.util.spec_from_file_location("make_biped7", ROBOTS / "make_biped7.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _inertia(model: pin.Model, joint: str) -> pin.Inertia:
    return model.inertias[model.getJointId(joint)]


def test_committed_urdf_is_what_the_generator_writes():
    assert BIPED7_URDF == ROBOTS / "biped7.urdf"
    assert BIPED7_URDF.read_text() == _load_generator().urdf_text(), (
        "planar_biped/robots/biped7.urdf is stale: run python -m planar_biped.robots.make_biped7")


@pytest.mark.parametrize("segment, joint", [("trunk", "root_joint"), ("thigh", "hip"), ("shank", "knee")])
@pytest.mark.parametrize("side", SIDES)
def test_masses_and_inertias_are_the_papers(biped, segment, joint, side):
    name = joint if segment == "trunk" else f"{side}_{joint}"
    inertia = _inertia(biped.full, name)
    _, mass, iyy, _ = PAPER[segment]
    assert inertia.mass == pytest.approx(mass, abs=1e-12)
    # Pinocchio's .inertia is the rotational inertia about the COM, in the body frame.
    assert inertia.inertia[1, 1] == pytest.approx(iyy, abs=1e-12)
    assert np.all(np.linalg.eigvalsh(inertia.inertia) > 0.0)


def test_centres_of_mass_and_lengths_are_the_papers(biped):
    model, data = biped.full, biped.full.createData()
    q = pin.neutral(model)  # trunk upright at the origin, legs straight down
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)

    def joint_pos(name):
        return data.oMi[model.getJointId(name)].translation

    def com(name):
        return data.oMi[model.getJointId(name)].act(_inertia(model, name).lever)

    hip = joint_pos("root_joint")
    np.testing.assert_allclose(com("root_joint") - hip, [0, 0, PAPER["trunk"][3]], atol=1e-12)
    for side in SIDES:
        hip, knee, ankle = (joint_pos(f"{side}_{j}") for j in ("hip", "knee", "ankle"))
        np.testing.assert_allclose(hip, joint_pos("root_joint"), atol=1e-12)  # both hips at the trunk's base
        np.testing.assert_allclose(knee - hip, [0, 0, -PAPER["thigh"][0]], atol=1e-12)
        np.testing.assert_allclose(ankle - knee, [0, 0, -PAPER["shank"][0]], atol=1e-12)
        np.testing.assert_allclose(com(f"{side}_hip") - hip, [0, 0, -PAPER["thigh"][3]], atol=1e-12)
        np.testing.assert_allclose(com(f"{side}_knee") - knee, [0, 0, -PAPER["shank"][3]], atol=1e-12)
        frame = {p: data.oMf[model.getFrameId(f"{side}_{p}")].translation for p in ("sole", "heel", "toe")}
        np.testing.assert_allclose(frame["sole"] - ankle, [0, 0, -ANKLE_HEIGHT], atol=1e-12)
        np.testing.assert_allclose(frame["heel"] - ankle, [-HEEL_BEHIND_ANKLE, 0, -ANKLE_HEIGHT], atol=1e-12)
        np.testing.assert_allclose(frame["toe"] - frame["heel"], [FOOT_LENGTH, 0, 0], atol=1e-12)
    # The trunk's length is only drawn (nothing hangs at its top): the visual spans 0.625 m above the hip.
    urdf = yourdfpy.URDF.load(str(BIPED7_URDF), build_scene_graph=False, load_meshes=False)
    visual = urdf.link_map["trunk"].visuals[0]
    assert visual.geometry.box.size[2] == pytest.approx(PAPER["trunk"][0])
    assert visual.origin[2, 3] == pytest.approx(PAPER["trunk"][0] / 2)


def test_feet_are_massless_and_total_mass_is_40kg(biped):
    model = biped.full
    for side in SIDES:
        foot = _inertia(model, f"{side}_ankle")  # the foot and its sole/heel/toe frames
        assert foot.mass == 0.0
        np.testing.assert_array_equal(foot.inertia, np.zeros((3, 3)))
    assert pin.computeTotalMass(model) == pytest.approx(TOTAL_MASS, abs=1e-12)
    assert biped.mass == pytest.approx(TOTAL_MASS, abs=1e-12)
    assert biped.gravity == pytest.approx(G)
    assert biped.foot.ankle_height == pytest.approx(ANKLE_HEIGHT, abs=1e-12)
    assert biped.foot.heel_x == pytest.approx(-HEEL_BEHIND_ANKLE, abs=1e-12)
    assert biped.foot.length == pytest.approx(FOOT_LENGTH, abs=1e-12)


def test_legs_are_identical(biped):
    model = biped.full
    for joint in ("hip", "knee", "ankle"):
        left, right = (model.getJointId(f"{s}_{joint}") for s in SIDES)
        assert model.inertias[left].isApprox(model.inertias[right], 1e-14)
        assert model.jointPlacements[left].isApprox(model.jointPlacements[right], 1e-14)
        il, ir = model.joints[left].idx_q, model.joints[right].idx_q
        for limits in (model.lowerPositionLimit, model.upperPositionLimit, model.effortLimit):
            assert limits[il] == limits[ir]
    for point in ("sole", "heel", "toe"):
        left, right = (model.frames[model.getFrameId(f"{s}_{point}")] for s in SIDES)
        assert left.placement.isApprox(right.placement, 1e-14)


def test_joint_limits_forbid_knee_hyperextension_and_bound_torques(biped):
    model = biped.full
    for side in SIDES:
        knee = model.joints[model.getJointId(f"{side}_knee")].idx_q
        assert model.lowerPositionLimit[knee] == 0.0
        for joint in ("hip", "knee", "ankle"):
            assert model.effortLimit[model.joints[model.getJointId(f"{side}_{joint}")].idx_v] == 150.0
    np.testing.assert_array_equal(biped.torque_limit, np.full(5, 150.0))


def _planar_pose(x: float, z: float, pitch: float) -> np.ndarray:
    c, s = np.cos(pitch), np.sin(pitch)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]  # rotation about +y
    T[0, 3], T[2, 3] = x, z
    return T


def test_pinocchio_forward_kinematics_agrees_with_yourdfpy(biped, rng):
    model, data = biped.full, biped.full.createData()
    urdf = yourdfpy.URDF.load(str(BIPED7_URDF), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)
    # URDF link -> the Pinocchio frame at the same place.
    links = {f"{s}_{link}": f"{s}_{link}" for s in SIDES for link in ("thigh", "shank", "foot",
                                                                      "heel", "toe", "sole")}
    worst = 0.0
    for _ in range(10):
        base = rng.uniform([-1.0, 0.5, -0.8], [1.0, 1.2, 0.8])
        joints = rng.uniform(-1.5, 1.5, size=6)
        q = np.concatenate([base, joints])
        pin.framesForwardKinematics(model, data, q)
        urdf.update_cfg(dict(zip(urdf.actuated_joint_names, joints, strict=True)))
        # yourdfpy's actuated joints are in URDF order, the same as Pinocchio's.
        assert list(urdf.actuated_joint_names) == list(model.names[2:])
        world_trunk = _planar_pose(*base)
        for link, frame in links.items():
            expected = world_trunk @ urdf.get_transform(link, "trunk")
            got = data.oMf[model.getFrameId(frame)].homogeneous
            worst = max(worst, np.abs(got - expected).max())
    # hips = thigh frames, knees = shank frames, ankles = foot frames.
    print(f"FK Pinocchio vs yourdfpy: worst {worst:.2e}")
    assert worst < 1e-9
