"""Loading and validating the biped's URDF into a trunk-rooted Pinocchio model.

The **full model** is rooted at the trunk with a planar floating base (x, z, pitch)
composed of PX, PZ and RY joints. It is the model a user recognises (the URDF's joints and
signs) and the independent reference the tests check the stance models against.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from ..robots import BIPED7_URDF
from .coordinates import SIDES, other_side

#: Points of each foot, as URDF frames ``{side}_{point}``.
FOOT_POINTS = ("sole", "heel", "toe")


def planar_root() -> pin.JointModelComposite:
    """A planar joint in the x-z plane: PX, PZ, then RY (``JointModelPlanar`` is the x-y plane)."""
    root = pin.JointModelComposite(3)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


def load_full_model(urdf_path: str | Path = BIPED7_URDF) -> pin.Model:
    """Load the URDF into Pinocchio, trunk-rooted with a planar floating base.

    Args:
        urdf_path: the robot description.

    Returns:
        The trunk-rooted model; its joints keep the URDF's names and signs.

    Raises:
        RobotModelError: the file is missing, is not a valid URDF, or lacks a link, joint
            or frame the biped needs.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise RobotModelError(f"URDF not found: {path}. Pass the path of a biped URDF "
                              f"(the project's is {BIPED7_URDF}).")
    try:
        model = pin.buildModelFromUrdf(str(path), planar_root())
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"could not parse URDF {path}: {exc}") from exc
    missing = [f"{side}_{name}" for side in SIDES for name in ("hip", "knee", "ankle")
               if not model.existJointName(f"{side}_{name}")]
    missing += [f"{side}_{name}" for side in SIDES for name in ("foot", *FOOT_POINTS)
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
    """The foot, read from the URDF frames, relative to the sole frame [m].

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


def foot_geometry(full: pin.Model, side: str) -> FootGeometry:
    """``side``'s foot geometry from the full model's frames at the zero pose.

    Raises:
        RobotModelError: the sole, heel and toe are not on one horizontal line, the sole
            is not straight below the ankle, or the heel is not behind the toe.
    """
    data = full.createData()
    q = pin.neutral(full)
    pin.framesForwardKinematics(full, data, q)
    pos = {p: data.oMf[full.getFrameId(f"{side}_{p}")].translation for p in ("foot", *FOOT_POINTS)}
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


def joint_array(full: pin.Model, side: str, attribute: str) -> np.ndarray:
    """A per-joint attribute of the full model (e.g. ``effortLimit``) in the order of q1 for ``side``'s stance."""
    swing = other_side(side)
    names = (f"{side}_ankle", f"{side}_knee", f"{side}_hip", f"{swing}_hip", f"{swing}_knee")
    values = getattr(full, attribute)
    return np.array([values[full.joints[full.getJointId(n)].idx_v] for n in names])
