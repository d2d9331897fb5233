"""The biped: its description, its Pinocchio models and the constraint rows of (9)-(11).

``Biped`` is what the rest of the library is given: the robot's description
(``spec.RobotSpec``), the trunk-rooted full model (for display and cross-checks), one
``StanceModel`` per stance side (for the dynamics (7)-(8)), the feet, the torque and
position limits, and the rows of (9)-(11) built from them and a ``ContactConfig``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..config import DEFAULT, Config, ContactConfig
from ..errors import RobotModelError
from .constraints import centre_of_pressure, constraint_rows, to_rnea_order
from .coordinates import NQ1, SIDES, SWING_ANKLE_ROW, check_side, check_vector, other_side
from .spec import RobotSpec, leg_length_of, load_spec, visual_model
from .stance import StanceModel
from .urdf import joint_array, load_full_model, q1_joint_names

#: Names of the six joints whose position limits the gaits enforce: q1, then the slaved swing ankle.
LIMITED_JOINTS = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee", "swing_ankle")


class Biped:
    """The planar biped: description, Pinocchio models and the constraint rows of (9)-(11).

    Args:
        robot: a ``RobotSpec``, a built-in robot's name ('biped7', 'g1'), a description
            (.toml) or a URDF using the project's names (``spec.load_spec``); biped7 by default.
        contact: friction and torque limits (``ContactConfig``).

    Attributes:
        spec: the robot's description.
        urdf_path: its URDF.
        full: the trunk-rooted full model (``spec.load_full_model``); ``full_data`` its data.
        stance: the two stance models, by stance side.
        mass: total mass [kg].
        foot: the feet's geometry (both feet are identical).
        massive_feet: whether the feet have mass (the swing ankle's torque then joins u).
        nj: number of torques of (7) (5; 6 with massive feet).
        torque_limit: |u_i| bound per torque (nj,) [N m] (the URDF's effort unless overridden).
        position_limits: (6, 2) [rad] lower and upper position of ``LIMITED_JOINTS`` (the URDF's).
        knee_min: the knees' lower position limit [rad] (no hyperextension).
        leg_length: hip axis to sole at the zero pose [m].
        gravity: gravitational acceleration [m/s^2].
    """

    def __init__(self, robot: str | Path | RobotSpec = "biped7", contact: ContactConfig = DEFAULT.contact):
        self.spec = load_spec(robot)
        self.urdf_path = self.spec.urdf
        self.full = load_full_model(self.spec)
        self.full_data = self.full.createData()
        self.contact = contact
        self.stance = {side: StanceModel(self.full, self.spec, side) for side in SIDES}
        left = self.stance["left"]
        self.mass = left.mass
        self.foot = left.foot
        self.massive_feet = left.massive_feet
        self.nj = left.nj
        if not self.stance["right"].foot.agrees(self.foot):
            raise RobotModelError("the two feet differ: the flat-foot model needs identical feet")
        effort = joint_array(self.full, self.spec, "left", "effortLimit", swing_ankle=self.massive_feet)
        self.torque_limit = (np.full(self.nj, contact.torque_limit) if contact.torque_limit is not None
                             else effort)
        if not np.all(np.isfinite(self.torque_limit)) or np.any(self.torque_limit <= 0):
            raise RobotModelError(f"torque limits must be positive and finite, got {self.torque_limit}")
        self.position_limits = np.column_stack([
            joint_array(self.full, self.spec, "left", name, swing_ankle=True)
            for name in ("lowerPositionLimit", "upperPositionLimit")])
        knee = self.full.joints[self.full.getJointId(self.spec.joint("left", "knee"))].idx_q
        self.knee_min = float(self.full.lowerPositionLimit[knee])
        self.leg_length = leg_length_of(self.full, self.spec)
        self.gravity = float(-self.full.gravity.linear[2])
        self._visual: pin.GeometryModel | None = None

    @property
    def name(self) -> str:
        """The robot's name."""
        return self.spec.name

    def urdf_hash(self) -> str:
        """SHA-256 of the URDF file, recorded in the family file to detect another robot."""
        return hashlib.sha256(self.urdf_path.read_bytes()).hexdigest()

    def description_hash(self) -> str:
        """SHA-256 of what of the description shapes the model (``RobotSpec.record``), also recorded."""
        return hashlib.sha256(json.dumps(self.spec.record(), sort_keys=True).encode()).hexdigest()

    def configure(self, base: Config = DEFAULT) -> Config:
        """``base`` with the settings that depend on the robot's size scaled to its leg (``RobotSpec.configure``)."""
        return self.spec.configure(base, self.leg_length)

    def visual_model(self) -> pin.GeometryModel:
        """The URDF's visual geometry on ``full`` (reduced like it), built once."""
        if self._visual is None:
            self._visual = visual_model(self.full, self.spec)
        return self._visual

    def summary(self) -> dict[str, Any]:
        """Name, masses [kg] and segment lengths [m], for reports."""
        jid = self.full.getJointId
        placement = {r: self.full.jointPlacements[jid(self.spec.joint("left", r))].translation[[0, 2]]
                     for r in ("knee", "ankle")}
        masses = {"trunk": self.full.inertias[1].mass}
        for part, role in (("thigh", "hip"), ("shank", "knee"), ("foot", "ankle")):
            masses[part] = self.full.inertias[jid(self.spec.joint("left", role))].mass
        return {"name": self.name, "total_mass_kg": self.mass, "link_masses_kg": masses,
                "thigh_m": float(np.linalg.norm(placement["knee"])),
                "shank_m": float(np.linalg.norm(placement["ankle"])),
                "leg_m": self.leg_length, "massive_feet": self.massive_feet}

    # -- the inequalities (9)-(11) -------------------------------------------------
    def constraint_rows(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows G, g with G [u; lambda] <= g: (9)-(10) with the CoP ``cop_margin`` [m] inside the foot.

        See ``constraints.constraint_rows`` for the order of the rows; a margin of 0 gives (11).
        u has ``nj`` torques (the swing ankle's last, with massive feet).
        """
        c = self.contact
        return constraint_rows(self.foot, c.mu, self.torque_limit, c.min_normal_force, cop_margin)

    def constraint_rows_rnea(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """``constraint_rows`` acting on the stance model's ``rnea`` output [lambda; u'] (u = joint_sign * u')."""
        G, g = self.constraint_rows(cop_margin)
        return to_rnea_order(G), g

    def cop(self, wrench: np.ndarray) -> float:
        """Centre of pressure [m] relative to the sole frame, from lambda = (f_t, f_n, m_y)."""
        return centre_of_pressure(wrench)

    def joint_positions(self, q1: np.ndarray) -> np.ndarray:
        """The six ``LIMITED_JOINTS`` angles [rad]: q1 and the slaved swing ankle (n, 6) or (6,)."""
        q1 = np.asarray(q1, dtype=float)
        return np.concatenate([q1, (q1 @ SWING_ANKLE_ROW)[..., None]], axis=-1)

    # -- the full model, for display and for cross-checks --------------------------
    def full_state(self, side: str, x_sole: float, q1: object,
                   dq1: object | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Configuration and velocity of the trunk-rooted full model for a single-support state.

        The root is the URDF's root link (the trunk), wherever it sits above the hips.

        Args:
            side: stance side.
            x_sole: world x of the stance sole [m].
            q1: reduced coordinates [rad].
            dq1: their rates [rad/s] (zero if not given).

        Returns:
            (q, v) of ``full``.
        """
        check_side(side)
        q1 = check_vector("q1", q1, NQ1)
        dq1 = np.zeros(NQ1) if dq1 is None else check_vector("dq1", dq1, NQ1)
        stance = self.stance[side]
        stance.set_state(q1, dq1)
        m, d = stance.floating, stance.data
        pin.forwardKinematics(m, d, stance.q, stance.v)
        pin.updateFramePlacement(m, d, stance.hip_frame)
        hip = d.oMf[stance.hip_frame].translation
        hip_vel = pin.getFrameVelocity(m, d, stance.hip_frame, pin.LOCAL_WORLD_ALIGNED).linear
        swing = other_side(side)
        q = pin.neutral(self.full)
        v = np.zeros(self.full.nv)
        pitch = stance.trunk_pitch(q1)
        rate = -(dq1[0] + dq1[1] + dq1[2])
        # The root sits where the hip joint's placement in the trunk says: r = R(pitch) p.
        p = self.full.jointPlacements[self.full.getJointId(self.spec.joint(side, "hip"))].translation
        c, s = np.cos(pitch), np.sin(pitch)
        rx, rz = c * p[0] + s * p[2], -s * p[0] + c * p[2]
        q[:3] = (hip[0] + x_sole - rx, hip[2] - rz, pitch)
        v[:3] = (hip_vel[0] - rate * rz, hip_vel[2] + rate * rx, rate)
        for name, k in zip(q1_joint_names(self.spec, side), range(NQ1), strict=True):
            idx = self.full.joints[self.full.getJointId(name)].idx_q
            q[idx], v[idx] = q1[k], dq1[k]
        idx = self.full.joints[self.full.getJointId(self.spec.joint(swing, "ankle"))].idx_q
        q[idx], v[idx] = SWING_ANKLE_ROW @ q1, SWING_ANKLE_ROW @ dq1
        return q, v
