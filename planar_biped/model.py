"""The biped's dynamics, all of it computed by Pinocchio from the URDF.

Two Pinocchio models are built from the one URDF:

* the **full model**, rooted at the trunk with a planar floating base (x, z, pitch)
  composed of PX, PZ and RY joints.  It is the model a user recognises (the URDF's
  joints and signs) and the independent reference the tests check everything against;
* for each stance side, a **stance model** re-rooted at the stance sole.  Its base
  joint is the stance foot's planar pose q2, so that with the foot flat and still
  (q2 = const) one ``rnea`` gives the joint torques u *and* the contact wrench
  lambda = C2^{-T}(...) of (7)-(8) with C2 = I: the base's generalised force *is* the
  wrench (tangential force, normal force, moment about y at the sole).  A fixed-base
  twin of it (base welded to the ground) serves ``aba`` for forward dynamics.

The reduced coordinates q1 of the paper are the five *massive* joints
``[stance ankle, stance knee, stance hip, swing hip, swing knee]`` in the URDF's sign
convention (rotation about +y; knee flexion positive).  The massless swing foot is kept
flat by slaving its ankle (``swing_ankle_angle``), so it needs no torque and does not
enter the dynamics.  x is forward, z up; positions are relative to the stance sole.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .config import DEFAULT, DEFAULT_URDF, ContactConfig
from .errors import RobotModelError, StateError

SIDES = ("left", "right")
#: Names of the reduced coordinates q1, in order.
Q1_NAMES = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")
NQ1 = len(Q1_NAMES)
#: The stance model's joint coordinates are the URDF's with the stance leg reversed:
#: walking the chain from the sole up flips the sign of each stance joint.
_STANCE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0, 1.0])
#: d(swing ankle)/d(q1): the swing foot stays parallel to the ground (section 4.1).
SWING_ANKLE_ROW = np.array([1.0, 1.0, 1.0, -1.0, -1.0])
_POINTS = ("sole", "heel", "toe")


def other_side(side: str) -> str:
    """The side that is not ``side``."""
    check_side(side)
    return SIDES[1 - SIDES.index(side)]


def check_side(side: str) -> None:
    if side not in SIDES:
        raise StateError(f"stance side must be 'left' or 'right', not {side!r}")


def check_vector(name: str, value, size: int) -> np.ndarray:
    """Return ``value`` as a float array of shape (size,), or raise a clear StateError."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise StateError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} has a non-finite entry: {arr}")
    return arr


def symmetrise(M: np.ndarray) -> np.ndarray:
    """The full mass matrix from ``pin.crba``'s output, whose upper triangle only is filled."""
    return np.triu(M) + np.triu(M, 1).T


def swing_ankle_angle(q1: np.ndarray) -> float:
    """Swing ankle angle [rad] that keeps the swing foot flat (the stance foot being flat)."""
    return float(SWING_ANKLE_ROW @ q1)


def relabel_positions(q1: np.ndarray) -> np.ndarray:
    """Swap the roles of the legs at an impact: the landed swing foot becomes the stance.

    Both feet are flat, so the new stance ankle is the old swing ankle.  The map is an
    involution: relabelling twice is the identity.
    """
    return np.array([swing_ankle_angle(q1), q1[4], q1[3], q1[2], q1[1]])


def _planar_root() -> pin.JointModelComposite:
    # JointModelPlanar is the x-y plane; the x-z plane needs PX, PZ, RY composed.
    root = pin.JointModelComposite(3)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


def load_full_model(urdf_path: str | Path = DEFAULT_URDF) -> pin.Model:
    """Load the URDF into Pinocchio, trunk-rooted with a planar floating base.

    Raises:
        RobotModelError: the file is missing, is not a valid URDF, or lacks a link, joint
            or frame the biped needs.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise RobotModelError(f"URDF not found: {path}. Pass the path of a biped URDF "
                              f"(the project's is {DEFAULT_URDF}).")
    try:
        model = pin.buildModelFromUrdf(str(path), _planar_root())
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"could not parse URDF {path}: {exc}") from exc
    missing = [f"{side}_{name}" for side in SIDES for name in ("hip", "knee", "ankle")
               if not model.existJointName(f"{side}_{name}")]
    missing += [f"{side}_{name}" for side in SIDES for name in ("foot", *_POINTS)
                if not model.existFrame(f"{side}_{name}")]
    if not model.existFrame("trunk"):
        missing.append("trunk")
    if missing:
        raise RobotModelError(f"URDF {path} lacks {', '.join(missing)}: the biped needs a trunk "
                              "and, per side, hip/knee/ankle joints, a foot link and sole/heel/toe frames.")
    for side in SIDES:
        parents = [model.names[model.parents[model.getJointId(f"{side}_{j}")]]
                   for j in ("hip", "knee", "ankle")]
        if parents != ["root_joint", f"{side}_hip", f"{side}_knee"]:
            raise RobotModelError(f"URDF {path}: the {side} leg must be the chain trunk-hip-knee-ankle, "
                                  f"found parents {parents}")
    massive = [model.inertias[model.getJointId(f"{s}_{j}")].mass for s in SIDES for j in ("hip", "knee")]
    if min(massive) <= 0.0 or model.inertias[1].mass <= 0.0:
        raise RobotModelError(f"URDF {path}: trunk, thighs and shanks need a positive mass")
    return model


@dataclass(frozen=True)
class FootGeometry:
    """The foot, read from the URDF frames, relative to the sole frame [m]."""

    ankle_height: float
    heel_x: float
    toe_x: float

    @property
    def length(self) -> float:
        return self.toe_x - self.heel_x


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
    ``pin.Data``.  Methods taking ``q1``/``dq1`` expect validated float arrays of
    shape (5,) in the URDF sign convention (see ``check_vector``).
    """

    def __init__(self, full: pin.Model, side: str):
        check_side(side)
        self.side = side
        self.swing_side = other_side(side)
        self.floating = _build_stance_model(full, side, floating=True)
        self.fixed = _build_stance_model(full, side, floating=False)
        self.data = self.floating.createData()
        self.fixed_data = self.fixed.createData()
        self._q = pin.neutral(self.floating)
        self._v = np.zeros(self.floating.nv)
        self._a = np.zeros(self.floating.nv)
        fid = self.floating.getFrameId
        self._swing_ankle = fid("swing_ankle")
        self._stance_ankle = fid("stance_ankle_frame")
        self._trunk_com = fid("trunk_com")
        self._hip = fid("hip")
        jid = self.floating.getJointId
        self._hip_joint = jid("stance_hip")
        self._stance_knee_joint, self._swing_knee_joint = jid("stance_knee"), jid("swing_knee")
        self.foot = _foot_geometry(full, side)
        self._swing_ankle_to_sole = np.array([0.0, -self.foot.ankle_height])
        self.mass = float(sum(inertia.mass for inertia in self.fixed.inertias))

    # -- state plumbing -----------------------------------------------------------
    def _set(self, q1: np.ndarray, dq1: np.ndarray | None = None) -> None:
        # A shape check is all the hot path can afford; finiteness is checked at the API edges.
        if q1.shape != (NQ1,) or (dq1 is not None and dq1.shape != (NQ1,)):
            raise StateError(f"q1 and dq1 must have shape ({NQ1},), got {q1.shape} and "
                             f"{None if dq1 is None else dq1.shape}")
        self._q[3:] = _STANCE_SIGN * q1
        if dq1 is not None:
            self._v[3:] = _STANCE_SIGN * dq1

    # -- dynamics (7)-(8) ---------------------------------------------------------
    def reduced_dynamics(self, q1: np.ndarray, dq1: np.ndarray) -> ReducedDynamics:
        """The affine maps u(q1dd) and lambda(q1dd) of (7)-(8) at (q1, dq1)."""
        self._set(q1, dq1)
        M = symmetrise(pin.crba(self.floating, self.data, self._q))
        h = pin.rnea(self.floating, self.data, self._q, self._v, self._a)
        s = _STANCE_SIGN
        return ReducedDynamics(M1=s[:, None] * M[3:, 3:] * s, h1=s * h[3:],
                               M2=M[:3, 3:] * s, h2=h[:3].copy())

    def inverse_dynamics(self, q1: np.ndarray, dq1: np.ndarray, ddq1: np.ndarray,
                         push: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Torques u [N m] and contact wrench lambda for a motion with the stance foot still.

        Args:
            push: optional horizontal/vertical force (fx, fz) [N] at the trunk's COM.

        Returns:
            (u, lambda) with lambda = (tangential [N], normal [N], moment about y at the sole [N m]).
        """
        self._set(q1, dq1)
        a = self._a.copy()
        a[3:] = _STANCE_SIGN * ddq1
        tau = pin.rnea(self.floating, self.data, self._q, self._v, a)
        if push is not None:
            tau = tau - self.push_jacobian_floating(push)
        return _STANCE_SIGN * tau[3:], tau[:3].copy()

    def forward_dynamics(self, q1: np.ndarray, dq1: np.ndarray, u: np.ndarray,
                         push: np.ndarray | None = None) -> np.ndarray:
        """q1dd [rad/s^2] under torques u [N m] and an optional push (fx, fz) [N] at the trunk COM."""
        s = _STANCE_SIGN
        tau = s * u
        if push is not None:
            tau = tau + s * (self.push_jacobian(q1).T @ push)
        return s * pin.aba(self.fixed, self.fixed_data, s * q1, s * dq1, tau)

    def push_jacobian(self, q1: np.ndarray) -> np.ndarray:
        """2x5 Jacobian of the trunk COM's (x, z) w.r.t. q1 [m/rad]."""
        self._set(q1)
        return self._trunk_com_jacobian()[:, 3:] * _STANCE_SIGN

    def push_jacobian_floating(self, push: np.ndarray) -> np.ndarray:
        # Generalised force of a push on the floating stance model (the state must be set).
        return self._trunk_com_jacobian().T @ push

    def _trunk_com_jacobian(self) -> np.ndarray:
        """(x, z) rows of the trunk COM's Jacobian at the configuration in ``self._q`` (2x8)."""
        J = pin.computeFrameJacobian(self.floating, self.data, self._q, self._trunk_com,
                                     pin.LOCAL_WORLD_ALIGNED)
        return J[[0, 2], :]

    # -- kinematics ---------------------------------------------------------------
    def swing_foot(self, q1: np.ndarray, dq1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Swing sole position (x, z) relative to the stance sole [m] and its velocity [m/s].

        The swing foot is flat, so every point of it moves with the swing ankle.
        """
        self._set(q1, dq1)
        pin.forwardKinematics(self.floating, self.data, self._q, self._v)
        pin.updateFramePlacement(self.floating, self.data, self._swing_ankle)
        pos = self.data.oMf[self._swing_ankle].translation[[0, 2]] + self._swing_ankle_to_sole
        vel = pin.getFrameVelocity(self.floating, self.data, self._swing_ankle,
                                   pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        return pos, vel

    def heights(self, q1: np.ndarray) -> tuple[float, float, float]:
        """(swing sole, hip, lower knee) heights above the ground [m], from one FK pass."""
        self._set(q1)
        pin.forwardKinematics(self.floating, self.data, self._q)
        oMi = self.data.oMi
        sole = pin.updateFramePlacement(self.floating, self.data, self._swing_ankle).translation[2]
        knee = min(oMi[self._stance_knee_joint].translation[2], oMi[self._swing_knee_joint].translation[2])
        return (float(sole + self._swing_ankle_to_sole[1]), float(oMi[self._hip_joint].translation[2]),
                float(knee))

    def points(self, q1: np.ndarray) -> dict[str, np.ndarray]:
        """(x, z) of the hip, trunk COM, whole-body COM and both ankles, relative to the stance sole [m]."""
        self._set(q1)
        pin.forwardKinematics(self.floating, self.data, self._q)
        pin.updateFramePlacements(self.floating, self.data)
        com = pin.centerOfMass(self.floating, self.data, self._q)
        out = {name: self.data.oMf[fid].translation[[0, 2]].copy()
               for name, fid in (("hip", self._hip), ("trunk_com", self._trunk_com),
                                 ("swing_ankle", self._swing_ankle), ("stance_ankle", self._stance_ankle))}
        out["com"] = com[[0, 2]].copy()
        return out

    def trunk_pitch(self, q1: np.ndarray) -> float:
        """Trunk pitch [rad] with the stance foot flat (0 = upright, positive leaning forward)."""
        return float(-(q1[0] + q1[1] + q1[2]))

    def energy(self, q1: np.ndarray, dq1: np.ndarray) -> tuple[float, float]:
        """(kinetic [J], potential [J]) of the single-support system, the sole at height 0."""
        s = _STANCE_SIGN
        kinetic = pin.computeKineticEnergy(self.fixed, self.fixed_data, s * q1, s * dq1)
        potential = pin.computePotentialEnergy(self.fixed, self.fixed_data, s * q1)
        return float(kinetic), float(potential)

    def mass_matrix(self, q1: np.ndarray) -> np.ndarray:
        """M'_1(q1) [kg m^2] in the URDF sign convention."""
        s = _STANCE_SIGN
        M = symmetrise(pin.crba(self.fixed, self.fixed_data, s * q1))
        return s[:, None] * M * s


def _foot_geometry(full: pin.Model, side: str) -> FootGeometry:
    data = full.createData()
    q = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q)
    pos = {p: data.oMf[full.getFrameId(f"{side}_{p}")].translation for p in ("foot", *_POINTS)}
    sole = pos["sole"]
    if abs(pos["heel"][2] - sole[2]) > 1e-12 or abs(pos["toe"][2] - sole[2]) > 1e-12:
        raise RobotModelError(f"{side} heel, sole and toe must lie on one horizontal line at zero pose")
    geometry = FootGeometry(ankle_height=float(pos["foot"][2] - sole[2]),
                            heel_x=float(pos["heel"][0] - sole[0]), toe_x=float(pos["toe"][0] - sole[0]))
    if abs(pos["foot"][0] - sole[0]) > 1e-12:
        raise RobotModelError(f"{side}_sole must lie straight below the ankle")
    if not geometry.heel_x < 0.0 < geometry.toe_x:
        raise RobotModelError(f"{side} foot: the heel must be behind and the toe ahead of the sole frame")
    return geometry


def _build_stance_model(full: pin.Model, side: str, floating: bool) -> pin.Model:
    """Re-root the trunk-rooted model at ``side``'s sole.

    Every body keeps its URDF inertia, moved into the frame of the joint through which it
    now hangs; joint placements are the URDF's, read at the zero pose.  The stance leg's
    joints are walked from the foot up, which flips their sign (``_STANCE_SIGN``).  The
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
        parent = model.addJoint(0, _planar_root(), pin.SE3.Identity(), "stance_foot")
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
    model.effortLimit = np.concatenate([np.full(model.nv - NQ1, np.inf), _joint_array(full, side, "effortLimit")])
    return model


def _joint_array(full: pin.Model, side: str, attribute: str) -> np.ndarray:
    swing = other_side(side)
    names = (f"{side}_ankle", f"{side}_knee", f"{side}_hip", f"{swing}_hip", f"{swing}_knee")
    values = getattr(full, attribute)
    return np.array([values[full.joints[full.getJointId(n)].idx_v] for n in names])


class Biped:
    """The 7-link planar biped: URDF, Pinocchio models and the constraint rows of (9)-(11).

    Args:
        urdf_path: robot description; the project's by default.
        contact: friction and torque limits (``ContactConfig``).
    """

    def __init__(self, urdf_path: str | Path = DEFAULT_URDF, contact: ContactConfig = DEFAULT.contact):
        self.urdf_path = Path(urdf_path)
        self.full = load_full_model(self.urdf_path)
        self.full_data = self.full.createData()
        self.contact = contact
        self.stance = {side: StanceModel(self.full, side) for side in SIDES}
        self.mass = self.stance["left"].mass
        self.foot = self.stance["left"].foot
        if self.stance["right"].foot != self.foot:
            raise RobotModelError("the two feet differ: the flat-foot model needs identical feet")
        effort = _joint_array(self.full, "left", "effortLimit")
        if not np.array_equal(effort, _joint_array(self.full, "right", "effortLimit")):
            raise RobotModelError("the legs' effort limits differ: the family assumes identical legs")
        self.torque_limit = (np.full(NQ1, contact.torque_limit) if contact.torque_limit is not None
                             else effort)
        if not np.all(np.isfinite(self.torque_limit)) or np.any(self.torque_limit <= 0):
            raise RobotModelError(f"torque limits must be positive and finite, got {self.torque_limit}")
        self.knee_min = float(self.full.lowerPositionLimit[self.full.joints[self.full.getJointId("left_knee")].idx_q])
        self.gravity = float(-self.full.gravity.linear[2])

    def urdf_hash(self) -> str:
        """SHA-256 of the URDF file, recorded in the family file to detect another robot."""
        import hashlib

        return hashlib.sha256(self.urdf_path.read_bytes()).hexdigest()

    # -- the inequalities (9)-(11) -------------------------------------------------
    def constraint_rows(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows G, g with G [u; lambda] <= g for the torque bounds (10) and the contact (9).

        Rows, in order: u <= u_max (5), -u <= u_max (5), friction |f_t| <= mu f_n (2),
        unilaterality f_n >= f_min (1), CoP >= heel + margin (1), CoP <= toe - margin (1).
        The CoP is x_cop = -m_y / f_n relative to the sole, so its bounds are linear in lambda.

        Args:
            cop_margin: distance the CoP must keep from the heel and toe [m]; 0 for (11).
        """
        if not 0.0 <= cop_margin < self.foot.length / 2:
            raise ValueError(f"cop_margin {cop_margin} m must be in [0, {self.foot.length / 2}) m")
        mu = self.contact.mu
        heel = self.foot.heel_x + cop_margin
        toe = self.foot.toe_x - cop_margin
        G = np.zeros((15, NQ1 + 3))
        g = np.zeros(15)
        G[:5, :5] = np.eye(5)
        G[5:10, :5] = -np.eye(5)
        g[:10] = np.concatenate([self.torque_limit, self.torque_limit])
        G[10, 5:7] = (1.0, -mu)
        G[11, 5:7] = (-1.0, -mu)
        G[12, 6] = -1.0
        g[12] = -self.contact.min_normal_force
        G[13, 6:8] = (heel, 1.0)  # m_y + heel f_n <= 0  <=>  cop >= heel
        G[14, 6:8] = (-toe, -1.0)  # -m_y - toe f_n <= 0  <=>  cop <= toe
        return G, g

    def constraint_rows_rnea(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """``constraint_rows`` acting on the stance model's ``rnea`` output [lambda; u'] (u = S u').

        The tick and the simulator get torques and wrench from one ``rnea`` in that order and
        sign; permuting the columns once spares them the conversion every tick.
        """
        G, g = self.constraint_rows(cop_margin)
        return np.hstack([G[:, NQ1:], G[:, :NQ1] * _STANCE_SIGN]), g

    def cop(self, wrench: np.ndarray) -> float:
        """Centre of pressure [m] relative to the sole frame, from lambda = (f_t, f_n, m_y)."""
        return float(-wrench[2] / wrench[1]) if wrench[1] > 0 else float("nan")

    # -- the full model, for display and for cross-checks --------------------------
    def full_state(self, side: str, x_sole: float, q1, dq1=None) -> tuple[np.ndarray, np.ndarray]:
        """Configuration and velocity of the trunk-rooted full model for a single-support state.

        Args:
            side: stance side.
            x_sole: world x of the stance sole [m].
        """
        check_side(side)
        q1 = check_vector("q1", q1, NQ1)
        dq1 = np.zeros(NQ1) if dq1 is None else check_vector("dq1", dq1, NQ1)
        stance = self.stance[side]
        stance._set(q1, dq1)
        m, d = stance.floating, stance.data
        pin.forwardKinematics(m, d, stance._q, stance._v)
        pin.updateFramePlacement(m, d, stance._hip)
        hip = d.oMf[stance._hip].translation
        hip_vel = pin.getFrameVelocity(m, d, stance._hip, pin.LOCAL_WORLD_ALIGNED).linear
        swing = other_side(side)
        q = pin.neutral(self.full)
        v = np.zeros(self.full.nv)
        pitch = stance.trunk_pitch(q1)
        q[:3] = (hip[0] + x_sole, hip[2], pitch)
        v[:3] = (hip_vel[0], hip_vel[2], -(dq1[0] + dq1[1] + dq1[2]))
        values = {f"{side}_ankle": 0, f"{side}_knee": 1, f"{side}_hip": 2, f"{swing}_hip": 3, f"{swing}_knee": 4}
        for name, k in values.items():
            idx = self.full.joints[self.full.getJointId(name)].idx_q
            q[idx], v[idx] = q1[k], dq1[k]
        idx = self.full.joints[self.full.getJointId(f"{swing}_ankle")].idx_q
        q[idx], v[idx] = SWING_ANKLE_ROW @ q1, SWING_ANKLE_ROW @ dq1
        return q, v
