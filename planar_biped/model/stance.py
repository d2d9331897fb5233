"""Single support: the stance models rooted at the stance sole, and the reduced dynamics (7)-(8).

For each stance side a **stance model** is built from the trunk-rooted full model
(``urdf.load_full_model``), re-rooted at the stance sole. Its base joint is the stance
foot's planar pose, so that with the foot flat and still one ``rnea`` gives the joint
torques u *and* the contact wrench lambda = C2^{-T}(...) of (7)-(8) with C2 = I: the base's
generalised force *is* the wrench (tangential force, normal force, moment about y at the
sole). A fixed-base twin of it (base welded to the ground) serves ``aba`` for forward
dynamics.

The massless swing foot is kept flat by slaving its ankle
(``coordinates.swing_ankle_angle``), so it needs no torque and does not enter the dynamics.
Positions are relative to the stance sole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import StateError
from .coordinates import NQ1, STANCE_SIGN, check_side, other_side, trunk_pitch
from .urdf import foot_geometry, joint_array, planar_root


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

    Args:
        full: the trunk-rooted full model (``urdf.load_full_model``).
        side: the stance side, 'left' or 'right'.

    Attributes:
        floating: the model rooted at the stance sole with a planar base (x, z, pitch) there;
            its coordinates are [base (3); STANCE_SIGN * q1].
        fixed: the same with the base welded to the ground (coordinates STANCE_SIGN * q1).
        data, fixed_data: their ``pin.Data``.
        q, v, a: work configuration, velocity and acceleration of ``floating``, written by
            ``set_state`` (the base stays at rest and ``a`` at zero).
        foot: the stance foot's geometry.
        mass: total mass of the massive links [kg].
        swing_ankle_frame, stance_ankle_frame, trunk_com_frame, hip_frame: frame ids in ``floating``.
        hip_joint, stance_knee_joint, swing_knee_joint: joint ids in ``floating``.
    """

    def __init__(self, full: pin.Model, side: str):
        check_side(side)
        self.side = side
        self.swing_side = other_side(side)
        self.floating = build_stance_model(full, side, floating=True)
        self.fixed = build_stance_model(full, side, floating=False)
        self.data = self.floating.createData()
        self.fixed_data = self.fixed.createData()
        self.q = pin.neutral(self.floating)
        self.v = np.zeros(self.floating.nv)
        self.a = np.zeros(self.floating.nv)
        fid = self.floating.getFrameId
        self.swing_ankle_frame = fid("swing_ankle")
        self.stance_ankle_frame = fid("stance_ankle_frame")
        self.trunk_com_frame = fid("trunk_com")
        self.hip_frame = fid("hip")
        jid = self.floating.getJointId
        self.hip_joint = jid("stance_hip")
        self.stance_knee_joint, self.swing_knee_joint = jid("stance_knee"), jid("swing_knee")
        self.foot = foot_geometry(full, side)
        self.swing_ankle_to_sole = np.array([0.0, -self.foot.ankle_height])
        self.mass = float(sum(inertia.mass for inertia in self.fixed.inertias))

    # -- state plumbing -----------------------------------------------------------
    def set_state(self, q1: np.ndarray, dq1: np.ndarray | None = None) -> None:
        """Write q1 (and dq1) into the work buffers ``q`` (and ``v``) of the floating model."""
        # A shape check is all the hot path can afford; finiteness is checked at the API edges.
        if q1.shape != (NQ1,) or (dq1 is not None and dq1.shape != (NQ1,)):
            raise StateError(f"q1 and dq1 must have shape ({NQ1},), got {q1.shape} and "
                             f"{None if dq1 is None else dq1.shape}")
        self.q[3:] = STANCE_SIGN * q1
        if dq1 is not None:
            self.v[3:] = STANCE_SIGN * dq1

    # -- dynamics (7)-(8) ---------------------------------------------------------
    def reduced_dynamics(self, q1: np.ndarray, dq1: np.ndarray) -> ReducedDynamics:
        """The affine maps u(q1dd) and lambda(q1dd) of (7)-(8) at (q1, dq1)."""
        self.set_state(q1, dq1)
        M = symmetrise(pin.crba(self.floating, self.data, self.q))
        h = pin.rnea(self.floating, self.data, self.q, self.v, self.a)
        s = STANCE_SIGN
        return ReducedDynamics(M1=s[:, None] * M[3:, 3:] * s, h1=s * h[3:],
                               M2=M[:3, 3:] * s, h2=h[:3].copy())

    def inverse_dynamics(self, q1: np.ndarray, dq1: np.ndarray, ddq1: np.ndarray,
                         push: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Torques u [N m] and contact wrench lambda for a motion with the stance foot still.

        Args:
            q1: joint angles [rad].
            dq1: joint velocities [rad/s].
            ddq1: joint accelerations [rad/s^2].
            push: optional horizontal/vertical force (fx, fz) [N] at the trunk's COM.

        Returns:
            (u, lambda) with lambda = (tangential [N], normal [N], moment about y at the sole [N m]).
        """
        self.set_state(q1, dq1)
        a = self.a.copy()
        a[3:] = STANCE_SIGN * ddq1
        tau = pin.rnea(self.floating, self.data, self.q, self.v, a)
        if push is not None:
            tau = tau - self.push_jacobian_floating(push)
        return STANCE_SIGN * tau[3:], tau[:3].copy()

    def forward_dynamics(self, q1: np.ndarray, dq1: np.ndarray, u: np.ndarray,
                         push: np.ndarray | None = None) -> np.ndarray:
        """q1dd [rad/s^2] under torques u [N m] and an optional push (fx, fz) [N] at the trunk COM."""
        s = STANCE_SIGN
        tau = s * u
        if push is not None:
            tau = tau + s * (self.push_jacobian(q1).T @ push)
        return s * pin.aba(self.fixed, self.fixed_data, s * q1, s * dq1, tau)

    def push_jacobian(self, q1: np.ndarray) -> np.ndarray:
        """2x5 Jacobian of the trunk COM's (x, z) w.r.t. q1 [m/rad]."""
        self.set_state(q1)
        return self.trunk_com_jacobian()[:, 3:] * STANCE_SIGN

    def push_jacobian_floating(self, push: np.ndarray) -> np.ndarray:
        """Generalised force [N, N m] of a push (fx, fz) on ``floating`` at the state last set."""
        return self.trunk_com_jacobian().T @ push

    def trunk_com_jacobian(self) -> np.ndarray:
        """(x, z) rows of the trunk COM's Jacobian at the configuration in ``q`` (2x8) [m/rad]."""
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
        kinetic = pin.computeKineticEnergy(self.fixed, self.fixed_data, s * q1, s * dq1)
        potential = pin.computePotentialEnergy(self.fixed, self.fixed_data, s * q1)
        return float(kinetic), float(potential)

    def mass_matrix(self, q1: np.ndarray) -> np.ndarray:
        """M'_1(q1) [kg m^2] in the URDF sign convention."""
        s = STANCE_SIGN
        M = symmetrise(pin.crba(self.fixed, self.fixed_data, s * q1))
        return s[:, None] * M * s


def build_stance_model(full: pin.Model, side: str, floating: bool) -> pin.Model:
    """Re-root the trunk-rooted model at ``side``'s sole.

    Every body keeps its URDF inertia, moved into the frame of the joint through which it
    now hangs; joint placements are the URDF's, read at the zero pose.  The stance leg's
    joints are walked from the foot up, which flips their sign (``STANCE_SIGN``).  The
    massless swing foot is left out: its ankle is slaved and carries no load.
    """
    swing = other_side(side)
    data = full.createData()
    q0 = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q0)
    jid = full.getJointId
    oM = {name: data.oMi[jid(name)] for name in full.names[1:]}
    oM_sole = data.oMf[full.getFrameId(f"{side}_sole")]
    inertia = {name: full.inertias[jid(name)] for name in full.names[1:]}

    model = pin.Model()
    model.name = f"biped7_stance_{side}"
    parent, parent_frame = 0, oM_sole
    if floating:
        parent = model.addJoint(0, planar_root(), pin.SE3.Identity(), "stance_foot")
    # (joint in the new tree, its URDF joint, the body hanging from it, that body's URDF frame)
    chain = [("stance_ankle", f"{side}_ankle", f"{side}_knee"),
             ("stance_knee", f"{side}_knee", f"{side}_hip"),
             ("stance_hip", f"{side}_hip", "root_joint")]
    for new_name, urdf_joint, body in chain:
        placement = parent_frame.actInv(oM[urdf_joint])
        parent = model.addJoint(parent, pin.JointModelRY(), placement, new_name)
        model.appendBodyToJoint(parent, oM[urdf_joint].actInv(oM[body]).act(inertia[body]), pin.SE3.Identity())
        parent_frame = oM[urdf_joint]
    hip = parent
    model.addFrame(pin.Frame("hip", hip, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    trunk_com = pin.SE3(np.eye(3), parent_frame.actInv(oM["root_joint"]).act(inertia["root_joint"].lever))
    model.addFrame(pin.Frame("trunk_com", hip, 0, trunk_com, pin.FrameType.OP_FRAME))
    for new_name, urdf_joint in (("swing_hip", f"{swing}_hip"), ("swing_knee", f"{swing}_knee")):
        placement = parent_frame.actInv(oM[urdf_joint])
        parent = model.addJoint(parent, pin.JointModelRY(), placement, new_name)
        model.appendBodyToJoint(parent, inertia[urdf_joint], pin.SE3.Identity())
        parent_frame = oM[urdf_joint]
    ankle = pin.SE3(full.jointPlacements[jid(f"{swing}_ankle")])
    model.addFrame(pin.Frame("swing_ankle", parent, 0, ankle, pin.FrameType.OP_FRAME))
    if floating:
        model.addFrame(pin.Frame("stance_ankle_frame", 1, 0, oM_sole.actInv(oM[f"{side}_ankle"]),
                                 pin.FrameType.OP_FRAME))
    model.effortLimit = np.concatenate([np.full(model.nv - NQ1, np.inf), joint_array(full, side, "effortLimit")])
    return model


