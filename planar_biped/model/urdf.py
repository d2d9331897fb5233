"""The trunk-rooted full model and what is read off it: the feet, per-joint arrays.

The **full model** is rooted at the trunk with a planar floating base (x, z, pitch)
composed of PX, PZ and RY joints (``spec.load_full_model`` builds it from a robot
description). It is the model a user recognises (the URDF's joints and signs) and the
independent reference the tests check the stance models against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .coordinates import other_side
from .spec import FOOT_POINTS, SYMMETRY_TOL, RobotSpec, load_full_model, planar_root

__all__ = ["FOOT_POINTS", "FootGeometry", "foot_geometry", "joint_array", "load_full_model", "planar_root"]


@dataclass(frozen=True)
class FootGeometry:
    """The foot, read from the full model's frames, relative to the sole frame [m].

    Attributes:
        ankle_height: ankle above the sole [m].
        heel_x: heel relative to the sole frame (negative: behind) [m].
        toe_x: toe relative to the sole frame (positive: ahead) [m].
    """

    ankle_height: float
    heel_x: float
    toe_x: float

    @property
    def length(self) -> float:
        """Heel to toe [m]."""
        return self.toe_x - self.heel_x

    def agrees(self, other: FootGeometry, tol: float = SYMMETRY_TOL) -> bool:
        """Whether ``other`` is the same foot within ``tol`` [m] (mirrored URDFs agree only to rounding)."""
        return all(abs(a - b) <= tol for a, b in ((self.ankle_height, other.ankle_height),
                                                  (self.heel_x, other.heel_x), (self.toe_x, other.toe_x)))


def foot_geometry(full: pin.Model, spec: RobotSpec, side: str) -> FootGeometry:
    """``side``'s foot geometry from the full model's frames at the zero pose.

    Raises:
        RobotModelError: the sole, heel and toe are not on one horizontal line, the sole
            is not straight below the ankle, or the heel is not behind the toe.
    """
    data = full.createData()
    q = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q)
    pos = {p: data.oMf[full.getFrameId(spec.foot_frame(side, p))].translation for p in FOOT_POINTS}
    ankle = data.oMi[full.getJointId(spec.joint(side, "ankle"))].translation
    sole = pos["sole"]
    if abs(pos["heel"][2] - sole[2]) > SYMMETRY_TOL or abs(pos["toe"][2] - sole[2]) > SYMMETRY_TOL:
        raise RobotModelError(f"{side} heel, sole and toe must lie on one horizontal line at zero pose")
    geometry = FootGeometry(ankle_height=float(ankle[2] - sole[2]),
                            heel_x=float(pos["heel"][0] - sole[0]), toe_x=float(pos["toe"][0] - sole[0]))
    if abs(ankle[0] - sole[0]) > SYMMETRY_TOL:
        raise RobotModelError(f"{spec.foot_frame(side, 'sole')} must lie straight below the ankle")
    if not geometry.heel_x < 0.0 < geometry.toe_x:
        raise RobotModelError(f"{side} foot: the heel must be behind and the toe ahead of the sole frame")
    return geometry


def q1_joint_names(spec: RobotSpec, side: str) -> tuple[str, str, str, str, str]:
    """The URDF joints of q1 for ``side``'s stance: stance ankle, knee, hip, swing hip, knee."""
    swing = other_side(side)
    return (spec.joint(side, "ankle"), spec.joint(side, "knee"), spec.joint(side, "hip"),
            spec.joint(swing, "hip"), spec.joint(swing, "knee"))


def joint_array(full: pin.Model, spec: RobotSpec, side: str, attribute: str, swing_ankle: bool = False) -> np.ndarray:
    """A per-joint attribute of the full model (e.g. ``effortLimit``) in the order of q1 for ``side``'s stance.

    With ``swing_ankle``, the swing ankle's value follows the five of q1.
    """
    names = list(q1_joint_names(spec, side))
    if swing_ankle:
        names.append(spec.joint(other_side(side), "ankle"))
    values = getattr(full, attribute)
    index = "idx_q" if attribute.endswith("PositionLimit") else "idx_v"
    return np.array([values[getattr(full.joints[full.getJointId(n)], index)] for n in names])
