"""The biped: its URDF, its Pinocchio models and the constraint rows of (9)-(11).

``Biped`` is what the rest of the library is given: the trunk-rooted full model (for
display and cross-checks), one ``StanceModel`` per stance side (for the dynamics (7)-(8)),
the feet, the torque limits, and the rows of (9)-(11) built from them and a
``ContactConfig``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..config import DEFAULT, ContactConfig
from ..errors import RobotModelError
from ..robots import BIPED7_URDF
from .constraints import centre_of_pressure, constraint_rows, to_rnea_order
from .coordinates import NQ1, SIDES, SWING_ANKLE_ROW, check_side, check_vector, other_side
from .stance import StanceModel
from .urdf import joint_array, load_full_model


class Biped:
    """The 7-link planar biped: URDF, Pinocchio models and the constraint rows of (9)-(11).

    Args:
        urdf_path: robot description; the project's by default.
        contact: friction and torque limits (``ContactConfig``).

    Attributes:
        full: the trunk-rooted full model (``urdf.load_full_model``); ``full_data`` its data.
        stance: the two stance models, by stance side.
        mass: total mass [kg].
        foot: the feet's geometry (both feet are identical).
        torque_limit: |u_i| bound per joint of q1 [N m] (the URDF's effort unless overridden).
        knee_min: the knees' lower position limit [rad] (no hyperextension).
        gravity: gravitational acceleration [m/s^2].
    """

    def __init__(self, urdf_path: str | Path = BIPED7_URDF, contact: ContactConfig = DEFAULT.contact):
        self.urdf_path = Path(urdf_path)
        self.full = load_full_model(self.urdf_path)
        self.full_data = self.full.createData()
        self.contact = contact
        self.stance = {side: StanceModel(self.full, side) for side in SIDES}
        self.mass = self.stance["left"].mass
        self.foot = self.stance["left"].foot
        if self.stance["right"].foot != self.foot:
            raise RobotModelError("the two feet differ: the flat-foot model needs identical feet")
        effort = joint_array(self.full, "left", "effortLimit")
        if not np.array_equal(effort, joint_array(self.full, "right", "effortLimit")):
            raise RobotModelError("the legs' effort limits differ: the family assumes identical legs")
        self.torque_limit = (np.full(NQ1, contact.torque_limit) if contact.torque_limit is not None
                             else effort)
        if not np.all(np.isfinite(self.torque_limit)) or np.any(self.torque_limit <= 0):
            raise RobotModelError(f"torque limits must be positive and finite, got {self.torque_limit}")
        knee = self.full.joints[self.full.getJointId("left_knee")].idx_q
        self.knee_min = float(self.full.lowerPositionLimit[knee])
        self.gravity = float(-self.full.gravity.linear[2])

    def urdf_hash(self) -> str:
        """SHA-256 of the URDF file, recorded in the family file to detect another robot."""
        return hashlib.sha256(self.urdf_path.read_bytes()).hexdigest()

    # -- the inequalities (9)-(11) -------------------------------------------------
    def constraint_rows(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Rows G, g with G [u; lambda] <= g: (9)-(10) with the CoP ``cop_margin`` [m] inside the foot.

        See ``constraints.constraint_rows`` for the order of the rows; a margin of 0 gives (11).
        """
        c = self.contact
        return constraint_rows(self.foot, c.mu, self.torque_limit, c.min_normal_force, cop_margin)

    def constraint_rows_rnea(self, cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """``constraint_rows`` acting on the stance model's ``rnea`` output [lambda; u'] (u = S u')."""
        G, g = self.constraint_rows(cop_margin)
        return to_rnea_order(G), g

    def cop(self, wrench: np.ndarray) -> float:
        """Centre of pressure [m] relative to the sole frame, from lambda = (f_t, f_n, m_y)."""
        return centre_of_pressure(wrench)

    # -- the full model, for display and for cross-checks --------------------------
    def full_state(self, side: str, x_sole: float, q1: object,
                   dq1: object | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Configuration and velocity of the trunk-rooted full model for a single-support state.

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
        q[:3] = (hip[0] + x_sole, hip[2], pitch)
        v[:3] = (hip_vel[0], hip_vel[2], -(dq1[0] + dq1[1] + dq1[2]))
        values = {f"{side}_ankle": 0, f"{side}_knee": 1, f"{side}_hip": 2, f"{swing}_hip": 3, f"{swing}_knee": 4}
        for name, k in values.items():
            idx = self.full.joints[self.full.getJointId(name)].idx_q
            q[idx], v[idx] = q1[k], dq1[k]
        idx = self.full.joints[self.full.getJointId(f"{swing}_ankle")].idx_q
        q[idx], v[idx] = SWING_ANKLE_ROW @ q1, SWING_ANKLE_ROW @ dq1
        return q, v
