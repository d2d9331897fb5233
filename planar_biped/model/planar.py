"""A planar Pinocchio model's kinematic tree, flattened into elementary joints (no CasADi, no numba).

Both generated twins of the stance model read the Pinocchio model through this one walk of
its ``parents``, ``jointPlacements``, ``inertias`` and joint types: ``casadi_twin`` (symbolic
dynamics for the gait optimiser) and ``compiled`` (numba kernels for the simulator). Only
prismatic-x, prismatic-z and revolute-y joints (possibly composed) are accepted, with every
placement rotating about y only; anything else raises ``RobotModelError``, since the planar
algebra would silently be wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError

#: Off-plane entries of a rotation below this count as zero [-].
PLANAR_TOL = 1e-12
#: Elementary joint kinds, by Pinocchio's short name.
KINDS = {"JointModelPX": "PX", "JointModelPZ": "PZ", "JointModelRY": "RY"}


@dataclass(frozen=True)
class Placement:
    """A planar SE(2) offset: translation (x, z) [m] then rotation ``angle`` about y [rad]."""

    x: float
    z: float
    angle: float


@dataclass(frozen=True)
class Elementary:
    """One elementary joint of the tree (a composite joint contributes several).

    Attributes:
        kind: "PX", "PZ" or "RY".
        parent: index of the parent elementary joint, -1 for the world.
        placement: its placement in the parent's output frame.
        iv: its velocity index in the Pinocchio model.
        body: Pinocchio joint id whose inertia hangs here, or 0 for none.
    """

    kind: str
    parent: int
    placement: Placement
    iv: int
    body: int


def planar_placement(M: pin.SE3, what: str) -> Placement:
    """The planar part of an SE(3) placement; ``RobotModelError`` if it rotates about another axis than y."""
    R = M.rotation
    if (abs(R[1, 1] - 1.0) > PLANAR_TOL or abs(R[0, 1]) > PLANAR_TOL or abs(R[1, 0]) > PLANAR_TOL
            or abs(R[1, 2]) > PLANAR_TOL or abs(R[2, 1]) > PLANAR_TOL):
        raise RobotModelError(f"{what} rotates about an axis other than y: the model is not planar "
                              "(x-z plane, joints about y); the planar dynamics cannot represent it")
    # A y offset moves nothing in the x-z plane, so it is dropped.
    return Placement(float(M.translation[0]), float(M.translation[2]), float(np.arctan2(R[0, 2], R[0, 0])))


def compose(a: Placement, b: Placement) -> Placement:
    """The placement ``b`` expressed in the frame ``a`` is expressed in."""
    c, s = np.cos(a.angle), np.sin(a.angle)
    return Placement(a.x + c * b.x + s * b.z, a.z - s * b.x + c * b.z, a.angle + b.angle)


def _kind(joint, what: str) -> str:
    name = joint.shortname()
    if name not in KINDS:
        raise RobotModelError(f"{what} is a {name}: the planar dynamics only support "
                              "JointModelPX, JointModelPZ, JointModelRY and composites of them")
    return KINDS[name]


class PlanarElements:
    """The kinematic tree of a planar ``pin.Model``, flattened into elementary joints.

    Args:
        model: a Pinocchio model whose joints are PX, PZ, RY or composites of them, all
            placements rotating about y only, and gravity in the x-z plane.

    Attributes:
        model: the model.
        nv: its number of velocities.
        gravity: (g_x, g_z) [m/s^2].
        elements: the elementary joints, parents before children.
        joint_end: elementary index of each Pinocchio joint's output frame (-1 for the universe).

    Raises:
        RobotModelError: the model is not planar in that sense.
    """

    def __init__(self, model: pin.Model):
        self.model = model
        self.nv = model.nv
        if model.nq != model.nv:
            raise RobotModelError("the planar dynamics need nq == nv (no quaternions, no SO(2) joints)")
        g = model.gravity
        if abs(g.linear[1]) > PLANAR_TOL or np.any(np.abs(g.angular) > PLANAR_TOL):
            raise RobotModelError(f"gravity {g.linear} leaves the x-z plane: the model is not planar")
        self.gravity = (float(g.linear[0]), float(g.linear[2]))
        self.elements: list[Elementary] = []
        self.joint_end = [-1] * model.njoints
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            what = f"joint {model.names[jid]!r}"
            parent = self.joint_end[model.parents[jid]]
            outer = planar_placement(model.jointPlacements[jid], f"the placement of {what}")
            if joint.shortname() == "JointModelComposite":
                comp = joint.extract()
                subs = [(_kind(j, f"a part of {what}"),
                         planar_placement(p, f"a part of {what}")) for j, p in zip(comp.joints, comp.jointPlacements,
                                                                                 strict=True)]
            else:
                subs = [(_kind(joint, what), Placement(0.0, 0.0, 0.0))]
            for k, (kind, inner) in enumerate(subs):
                # The composite's own placement precedes its first part.
                placement = compose(outer, inner) if k == 0 else inner
                last = k == len(subs) - 1
                self.elements.append(Elementary(kind, parent, placement, joint.idx_v + k, jid if last else 0))
                parent = len(self.elements) - 1
            self.joint_end[jid] = parent

    def frame(self, frame_name: str) -> tuple[int, Placement]:
        """(elementary index the frame hangs from (-1: the world), its placement there) of a Pinocchio frame.

        Raises:
            RobotModelError: no such frame, or one that rotates about another axis than y.
        """
        if not self.model.existFrame(frame_name):
            raise RobotModelError(f"the model has no frame {frame_name!r}")
        frame = self.model.frames[self.model.getFrameId(frame_name)]
        return self.joint_end[frame.parentJoint], planar_placement(frame.placement, f"frame {frame_name!r}")
