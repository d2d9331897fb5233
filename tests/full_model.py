"""Helpers on the trunk-rooted full model shared by the robot tests (an independent reference for the stance models)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planar_biped.model import SWING_ANKLE_ROW, other_side
from planar_biped.model.urdf import q1_joint_names

LWA = pin.LOCAL_WORLD_ALIGNED


def vidx(model, name):
    """Index in the velocity vector of the joint ``name``."""
    return model.joints[model.getJointId(name)].idx_v


def full_acceleration(biped, side, q, v, ddq1):
    """Full-model acceleration and the sole's (x, z, pitch) Jacobian rows.

    The joints' acceleration from ddq1 (swing ankle slaved), the base's from a still stance sole.
    """
    model, data = biped.full, biped.full.createData()
    sole = model.getFrameId(biped.spec.foot_frame(side, "sole"))
    a = np.zeros(model.nv)
    for k, name in enumerate(q1_joint_names(biped.spec, side)):
        a[vidx(model, name)] = ddq1[k]
    a[vidx(model, biped.spec.joint(other_side(side), "ankle"))] = SWING_ANKLE_ROW @ ddq1
    J = pin.computeFrameJacobian(model, data, q, sole, LWA)[[0, 2, 4]]
    pin.forwardKinematics(model, data, q, v, a)
    drift = pin.getFrameClassicalAcceleration(model, data, sole, LWA).vector[[0, 2, 4]]
    a[:3] = np.linalg.solve(J[:, :3], -drift)
    return a, J
