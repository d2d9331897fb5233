"""Single support: the stance models rooted at the stance sole, and the reduced dynamics (7)-(8).

For each stance side a **stance model** is built from the trunk-rooted full model
(``urdf.load_full_model``), re-rooted at the stance sole. Its base joint is the stance
foot's planar pose, so that with the foot flat and still one ``rnea`` gives the joint
torques u *and* the contact wrench lambda = C2^{-T}(...) of (7)-(8) with C2 = I: the base's
generalised force *is* the wrench (tangential force, normal force, moment about y at the
sole). A fixed-base twin of it (base welded to the ground) serves ``aba`` for forward
dynamics.

The swing foot is kept flat by slaving its ankle (``coordinates.swing_ankle_angle``), a
holonomic constraint of q1. A massless foot (the paper's) then needs no torque and does
not enter the dynamics; a massive one hangs from a sixth joint of the stance model, so its
mass enters (7)-(8) and the swing ankle's torque joins u (``StanceModel``). Positions are
relative to the stance sole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import StateError
from .coordinates import NQ1, SIDES, STANCE_SIGN, SWING_ANKLE_ROW, check_side, other_side, trunk_pitch
from .spec import RobotSpec, planar_root
from .urdf import foot_geometry, joint_array


def symmetrise(M: np.ndarray) -> np.ndarray:
    """The full mass matrix from ``pin.crba``'s output, whose upper triangle only is filled."""
    return np.triu(M) + np.triu(M, 1).T


@dataclass
class ReducedDynamics:
    """The reduced model (7)-(8) at one state, as affine maps of q1_ddot.

    u = M1 q1dd + h1   (7)        lambda = M2 q1dd + h2   (8), C2 = I

    Attributes:
        M1: M'_1(q1), the 5x5 mass matrix of the massive joints [kg m^2].
        h1: N'_1 q1d + G'_1, torques at zero acceleration [N m].
        M2: M'_2(q1), contact-wrench sensitivity, 3x5.
        h2: N'_2 q1d + G'_2, contact wrench at zero acceleration [N, N, N m].
    """

    M1: np.ndarray
    h1: np.ndarray
    M2: np.ndarray
    h2: np.ndarray


class StanceModel:
    """Pinocchio model of single support, rooted at the sole of ``side``'s foot.

    Build once, then call the methods each tick: every call reuses the same
    ``pin.Data``. Methods taking ``q1``/``dq1`` expect validated float arrays of
    shape (5,) in the URDF sign convention (see ``coordinates.check_vector``).

    With massive feet (``massive_feet``) the stance foot's inertia rides on the base (it
    is still: only the contact wrench carries its weight) and the swing foot hangs from a
    sixth joint, the swing ankle, held at ``coordinates.swing_ankle_angle(q1)`` by a
    holonomic constraint: the stance-model joint coordinates are q' = S q1, with S the 5x5
    ``diag(STANCE_SIGN)`` stacked on the swing-ankle row. The six joint torques of (7) then
    include the swing ankle's, the torque that keeps the foot flat. Massless feet (the
    paper's) have no sixth joint and S = ``diag(STANCE_SIGN)``.

    Args:
        full: the trunk-rooted full model (``spec.load_full_model``).
        spec: the robot description it was built from (its joint and frame names).
        side: the stance side, 'left' or 'right'.

    Attributes:
        floating: the model rooted at the stance sole with a planar base (x, z, pitch) there;
            its coordinates are [base (3); q'] with q' = S q1.
        fixed: the same with the base welded to the ground (coordinates q').
        data, fixed_data: their ``pin.Data``.
        q, v, a: work configuration, velocity and acceleration of ``floating``, written by
            ``set_state`` (the base stays at rest and ``a`` at zero).
        massive_feet: whether the feet have mass (then the swing ankle is a joint of the model).
        nj: number of joints of the model and of torques of (7): 5, or 6 with massive feet.
        S: (nj, 5) map from q1 to the joint coordinates q' [-].
        joint_sign: (nj,) signs from the joint coordinates' torques u' to the URDF's, u = joint_sign * u'.
        swing_row: (5,) the slaved swing ankle in the signed coordinates: q'_6 = swing_row @ q'_1..5.
        foot: the stance foot's geometry.
        mass: total mass [kg] (the stance foot's included).
        swing_ankle_frame, stance_ankle_frame, trunk_com_frame, hip_frame: frame ids in ``floating``.
        swing_foot_frame: frame id of the swing foot's body (at its ankle) in ``floating``, if massive.
        hip_joint, stance_knee_joint, swing_knee_joint: joint ids in ``floating``.
    """

    def __init__(self, full: pin.Model, spec: RobotSpec, side: str):
        check_side(side)
        self.side = side
        self.swing_side = other_side(side)
        self.massive_feet = bool(full.inertias[full.getJointId(spec.joint(side, "ankle"))].mass > 0.0)
        self.floating = build_stance_model(full, spec, side, floating=True)
        self.fixed = build_stance_model(full, spec, side, floating=False)
        self.nj = self.fixed.nv
        self.data = self.floating.createData()
        self.fixed_data = self.fixed.createData()
        self.q = pin.neutral(self.floating)
        self.v = np.zeros(self.floating.nv)
        self.a = np.zeros(self.floating.nv)
        self.S = q1_to_joints(self.nj)
        self.joint_sign = joint_signs(self.nj)
        self.swing_row = SWING_ANKLE_ROW * STANCE_SIGN
        fid = self.floating.getFrameId
        self.swing_ankle_frame = fid("swing_ankle")
        self.stance_ankle_frame = fid("stance_ankle_frame")
        self.trunk_com_frame = fid("trunk_com")
        self.hip_frame = fid("hip")
        self.swing_foot_frame = fid("swing_foot") if self.massive_feet else None
        jid = self.floating.getJointId
        self.hip_joint = jid("stance_hip")
        self.stance_knee_joint, self.swing_knee_joint = jid("stance_knee"), jid("swing_knee")
        self.foot = foot_geometry(full, spec, side)
        self.swing_ankle_to_sole = np.array([0.0, -self.foot.ankle_height])
        self.mass = float(sum(inertia.mass for inertia in self.floating.inertias))
        base = self.floating.inertias[1]  # the stance foot, if massive, rides on the base
        self.stance_foot_mass, self.stance_foot_height = float(base.mass), float(base.lever[2])
        self.gravity = float(-self.floating.gravity.linear[2])

    # -- state plumbing -----------------------------------------------------------
    def joints(self, signed: np.ndarray) -> np.ndarray:
        """The joint coordinates q' (nj,) from the signed five q'_1..5 = STANCE_SIGN * q1 (the same array if nj = 5)."""
        if self.nj == NQ1:
            return signed
        return np.append(signed, self.swing_row @ signed)

    def set_state(self, q1: np.ndarray, dq1: np.ndarray | None = None) -> None:
        """Write q1 (and dq1) into the work buffers ``q`` (and ``v``) of the floating model."""
        # A shape check is all the hot path can afford; finiteness is checked at the API edges.
        if q1.shape != (NQ1,) or (dq1 is not None and dq1.shape != (NQ1,)):
            raise StateError(f"q1 and dq1 must have shape ({NQ1},), got {q1.shape} and "
                             f"{None if dq1 is None else dq1.shape}")
        self.q[3:] = self.joints(STANCE_SIGN * q1)
        if dq1 is not None:
            self.v[3:] = self.joints(STANCE_SIGN * dq1)

    # -- dynamics (7)-(8) ---------------------------------------------------------
    def reduced_dynamics(self, q1: np.ndarray, dq1: np.ndarray) -> ReducedDynamics:
        """The affine maps u(q1dd) and lambda(q1dd) of (7)-(8) at (q1, dq1)."""
        self.set_state(q1, dq1)
        M = symmetrise(pin.crba(self.floating, self.data, self.q))
        h = pin.rnea(self.floating, self.data, self.q, self.v, self.a)
        s, d = STANCE_SIGN, self.joint_sign
        MS = M[:, 3:3 + NQ1] * s  # M S, the swing ankle's column folded in below
        if self.nj > NQ1:
            MS = MS + np.outer(M[:, -1], SWING_ANKLE_ROW)
        return ReducedDynamics(M1=d[:, None] * MS[3:], h1=d * h[3:], M2=MS[:3], h2=h[:3].copy())

    def inverse_dynamics(self, q1: np.ndarray, dq1: np.ndarray, ddq1: np.ndarray,
                         push: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Torques u [N m] and contact wrench lambda for a motion with the stance foot still.

        Args:
            q1: joint angles [rad].
            dq1: joint velocities [rad/s].
            ddq1: joint accelerations [rad/s^2].
            push: optional horizontal/vertical force (fx, fz) [N] at the trunk's COM.

        Returns:
            (u (nj,), lambda) with lambda = (tangential [N], normal [N], moment about y at the
            sole [N m]); with massive feet u ends with the swing ankle's torque.
        """
        self.set_state(q1, dq1)
        a = self.a.copy()
        a[3:] = self.joints(STANCE_SIGN * ddq1)
        tau = pin.rnea(self.floating, self.data, self.q, self.v, a)
        if push is not None:
            tau = tau - self.push_jacobian_floating(push)
        return self.joint_sign * tau[3:], tau[:3].copy()

    def forward_dynamics(self, q1: np.ndarray, dq1: np.ndarray, u: np.ndarray,
                         push: np.ndarray | None = None) -> np.ndarray:
        """q1dd [rad/s^2] under the five torques u [N m] of q1 and an optional push (fx, fz) [N] at the trunk COM.

        With massive feet the swing ankle delivers whatever torque keeps its foot flat
        (``accelerations``).
        """
        s = STANCE_SIGN
        tau = self.joints(s * u) if self.nj == NQ1 else np.append(s * u, 0.0)
        if push is not None:
            self.set_state(q1)
            tau = tau + self.trunk_com_jacobian()[:, 3:].T @ push
        return s * self.accelerations(s * q1, s * dq1, tau)[0]

    def accelerations(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, float]:
        """Signed accelerations q'_1..5 [rad/s^2] and the swing ankle's torque [N m] under joint torques ``tau``.

        Args:
            q: signed positions q'_1..5 = STANCE_SIGN * q1 [rad].
            v: their rates [rad/s].
            tau: generalised forces on the joints (nj,) in the model's signs [N m]; with
                massive feet ``tau[5]`` is an external torque on the swing ankle on top of
                the constraint's (0 for a plain step).

        Returns:
            (q'_1..5 accelerations, the swing ankle's total torque [N m]: the foot-flat
            constraint's plus ``tau[5]``, so the same whatever ``tau[5]`` is; 0 if massless).

        The massless swing foot needs no torque: one ``pin.aba``. A massive one is held flat
        by an ideal constraint q'_6 = swing_row @ q'_1..5 whose reaction is a torque tau_a on
        the swing ankle alone (a stiff servo): the accelerations are affine in it,
        a = aba(tau) + tau_a M^-1 e_6, and tau_a makes a_6 = swing_row @ a_1..5.
        """
        if self.nj == NQ1:
            return pin.aba(self.fixed, self.fixed_data, q, v, tau), 0.0
        model, data = self.fixed, self.fixed_data
        q6, v6 = self.joints(q), self.joints(v)
        a0 = pin.aba(model, data, q6, v6, tau)
        b = pin.computeMinverse(model, data, q6)[:, -1]  # the last column is filled (upper triangle)
        r = self.swing_row
        tau_a = (r @ a0[:NQ1] - a0[-1]) / (b[-1] - r @ b[:NQ1])
        return a0[:NQ1] + tau_a * b[:NQ1], float(tau_a + tau[-1])

    def push_jacobian(self, q1: np.ndarray) -> np.ndarray:
        """2x5 Jacobian of the trunk COM's (x, z) w.r.t. q1 [m/rad] (the swing ankle does not move the trunk)."""
        self.set_state(q1)
        return self.trunk_com_jacobian()[:, 3:3 + NQ1] * STANCE_SIGN

    def push_jacobian_floating(self, push: np.ndarray) -> np.ndarray:
        """Generalised force [N, N m] of a push (fx, fz) on ``floating`` at the state last set."""
        return self.trunk_com_jacobian().T @ push

    def trunk_com_jacobian(self) -> np.ndarray:
        """(x, z) rows of the trunk COM's Jacobian at the configuration in ``q`` (2 x (3 + nj)) [m/rad]."""
        J = pin.computeFrameJacobian(self.floating, self.data, self.q, self.trunk_com_frame,
                                     pin.LOCAL_WORLD_ALIGNED)
        return J[[0, 2], :]

    # -- kinematics ---------------------------------------------------------------
    def swing_foot(self, q1: np.ndarray, dq1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Swing sole position (x, z) relative to the stance sole [m] and its velocity [m/s].

        The swing foot is flat, so every point of it moves with the swing ankle.
        """
        self.set_state(q1, dq1)
        pin.forwardKinematics(self.floating, self.data, self.q, self.v)
        pin.updateFramePlacement(self.floating, self.data, self.swing_ankle_frame)
        pos = self.data.oMf[self.swing_ankle_frame].translation[[0, 2]] + self.swing_ankle_to_sole
        vel = pin.getFrameVelocity(self.floating, self.data, self.swing_ankle_frame,
                                   pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        return pos, vel

    def heights(self, q1: np.ndarray) -> tuple[float, float, float]:
        """(swing sole, hip, lower knee) heights above the ground [m], from one FK pass."""
        self.set_state(q1)
        pin.forwardKinematics(self.floating, self.data, self.q)
        oMi = self.data.oMi
        sole = pin.updateFramePlacement(self.floating, self.data, self.swing_ankle_frame).translation[2]
        knee = min(oMi[self.stance_knee_joint].translation[2], oMi[self.swing_knee_joint].translation[2])
        return (float(sole + self.swing_ankle_to_sole[1]), float(oMi[self.hip_joint].translation[2]),
                float(knee))

    def points(self, q1: np.ndarray) -> dict[str, np.ndarray]:
        """(x, z) of the hip, trunk COM, whole-body COM and both ankles, relative to the stance sole [m]."""
        self.set_state(q1)
        pin.forwardKinematics(self.floating, self.data, self.q)
        pin.updateFramePlacements(self.floating, self.data)
        com = pin.centerOfMass(self.floating, self.data, self.q)
        out = {name: self.data.oMf[fid].translation[[0, 2]].copy()
               for name, fid in (("hip", self.hip_frame), ("trunk_com", self.trunk_com_frame),
                                 ("swing_ankle", self.swing_ankle_frame), ("stance_ankle", self.stance_ankle_frame))}
        out["com"] = com[[0, 2]].copy()
        return out

    def trunk_pitch(self, q1: np.ndarray) -> float:
        """Trunk pitch [rad] with the stance foot flat (0 = upright, positive leaning forward)."""
        return trunk_pitch(q1)

    def energy(self, q1: np.ndarray, dq1: np.ndarray) -> tuple[float, float]:
        """(kinetic [J], potential [J]) of the single-support system, the sole at height 0."""
        s = STANCE_SIGN
        q, v = self.joints(s * q1), self.joints(s * dq1)
        kinetic = pin.computeKineticEnergy(self.fixed, self.fixed_data, q, v)
        potential = pin.computePotentialEnergy(self.fixed, self.fixed_data, q)
        # The still stance foot rides on the base, which the fixed model welds to the world.
        potential += self.stance_foot_mass * self.gravity * self.stance_foot_height
        return float(kinetic), float(potential)

    def mass_matrix(self, q1: np.ndarray) -> np.ndarray:
        """M'_1(q1) (nj x 5) [kg m^2] of (7) in the URDF sign convention: u = M'_1 q1dd + h1."""
        s = STANCE_SIGN
        M = symmetrise(pin.crba(self.fixed, self.fixed_data, self.joints(s * q1)))
        if self.nj == NQ1:
            return s[:, None] * M * s
        return self.joint_sign[:, None] * (M[:, :NQ1] * s + np.outer(M[:, -1], SWING_ANKLE_ROW))


def q1_to_joints(nj: int) -> np.ndarray:
    """S (nj x 5): the stance model's joint coordinates q' = S q1 (5 joints, or 6 with the slaved swing ankle)."""
    S = np.diag(STANCE_SIGN)
    return S if nj == NQ1 else np.vstack([S, SWING_ANKLE_ROW])


def joint_signs(nj: int) -> np.ndarray:
    """Signs (nj,) from the stance model's joint torques to the URDF's (the stance leg's flip, not the swing leg's)."""
    return STANCE_SIGN if nj == NQ1 else np.append(STANCE_SIGN, 1.0)


def build_stance_model(full: pin.Model, spec: RobotSpec, side: str, floating: bool) -> pin.Model:
    """Re-root the trunk-rooted model at ``side``'s sole.

    Every body keeps its URDF inertia, moved into the frame of the joint through which it
    now hangs; joint placements are the URDF's, read at the zero pose.  The stance leg's
    joints are walked from the foot up, which flips their sign (``STANCE_SIGN``).  A
    massless swing foot is left out (its ankle is slaved and carries no load); a massive
    one hangs from a sixth joint, the swing ankle, and the massive stance foot rides on the
    floating base.
    """
    swing = other_side(side)
    data = full.createData()
    q0 = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q0)
    jid = full.getJointId
    joint = {(sd, role): spec.joint(sd, role) for sd in SIDES for role in ("hip", "knee", "ankle")}
    oM = {name: data.oMi[jid(name)] for name in full.names[1:]}
    oM_sole = data.oMf[full.getFrameId(spec.foot_frame(side, "sole"))]
    inertia = {name: full.inertias[jid(name)] for name in full.names[1:]}
    massive = inertia[joint[side, "ankle"]].mass > 0.0

    model = pin.Model()
    model.name = f"{spec.name}_stance_{side}"
    parent, parent_frame = 0, oM_sole
    if floating:
        parent = model.addJoint(0, planar_root(), pin.SE3.Identity(), "stance_foot")
        if massive:
            model.appendBodyToJoint(parent, oM_sole.actInv(oM[joint[side, "ankle"]]).act(inertia[joint[side, "ankle"]]),
                                    pin.SE3.Identity())
    # (joint in the new tree, its URDF joint, the body hanging from it, that body's URDF frame)
    chain = [("stance_ankle", joint[side, "ankle"], joint[side, "knee"]),
             ("stance_knee", joint[side, "knee"], joint[side, "hip"]),
             ("stance_hip", joint[side, "hip"], "root_joint")]
    for new_name, urdf_joint, body in chain:
        placement = parent_frame.actInv(oM[urdf_joint])
        parent = model.addJoint(parent, pin.JointModelRY(), placement, new_name)
        model.appendBodyToJoint(parent, oM[urdf_joint].actInv(oM[body]).act(inertia[body]), pin.SE3.Identity())
        parent_frame = oM[urdf_joint]
    hip = parent
    model.addFrame(pin.Frame("hip", hip, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    trunk_com = pin.SE3(np.eye(3), parent_frame.actInv(oM["root_joint"]).act(inertia["root_joint"].lever))
    model.addFrame(pin.Frame("trunk_com", hip, 0, trunk_com, pin.FrameType.OP_FRAME))
    for new_name, urdf_joint in (("swing_hip", joint[swing, "hip"]), ("swing_knee", joint[swing, "knee"])):
        placement = parent_frame.actInv(oM[urdf_joint])
        parent = model.addJoint(parent, pin.JointModelRY(), placement, new_name)
        model.appendBodyToJoint(parent, inertia[urdf_joint], pin.SE3.Identity())
        parent_frame = oM[urdf_joint]
    ankle = pin.SE3(full.jointPlacements[jid(joint[swing, "ankle"])])
    model.addFrame(pin.Frame("swing_ankle", parent, 0, ankle, pin.FrameType.OP_FRAME))
    if massive:
        foot = model.addJoint(parent, pin.JointModelRY(), ankle, "swing_ankle")
        model.appendBodyToJoint(foot, inertia[joint[swing, "ankle"]], pin.SE3.Identity())
        model.addFrame(pin.Frame("swing_foot", foot, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    if floating:
        model.addFrame(pin.Frame("stance_ankle_frame", 1, 0, oM_sole.actInv(oM[joint[side, "ankle"]]),
                                 pin.FrameType.OP_FRAME))
    model.effortLimit = np.concatenate([np.full(model.nv - (NQ1 + massive), np.inf),
                                        joint_array(full, spec, side, "effortLimit", swing_ankle=massive)])
    return model
