"""The seam between the closed loop and a physics engine: the ``Plant`` protocol.

A plant holds the torques it is given for one control period and reports where the robot
got to. The built-in rigid simulator (``rigid.RigidPlant``) implements it; so can any
other engine, which the experiments then accept unchanged (``experiments.closed_loop``).

The torques are the five of q1 (stance ankle, knee, hip, swing hip, knee). The swing foot
is the plant's to keep flat (``coordinates.swing_ankle_angle``): massless, it needs no
torque; massive, its ankle must produce the torque that holds it flat, the sixth torque of
(13) that the controller commands and bounds but does not send. ``RigidPlant`` does it as an
ideal constraint (a perfectly stiff servo), another engine with a position servo; a plant
may report the torque it took in ``PlantStep.swing_ankle_torque`` (checked against its bound
with the simulated wrench), or leave it NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ..model.state import State
from .types import PlantStep, Push


class Plant(Protocol):
    """A physics engine driven by joint torques, one control period at a time."""

    #: Control period [s]: the closed loop asks for torques every ``dt``.
    dt: float

    def reset(self, state: State, pushes: Sequence[Push] = ()) -> None:
        """Start at ``state`` at t = 0, with ``pushes`` to apply (unknown to the controller)."""
        ...

    def step(self, u: np.ndarray, t_end: float) -> PlantStep:
        """Hold the five torques ``u`` [N m] of q1 from the current time until ``t_end`` [s] or a touchdown.

        Returns:
            Where the robot got to; on a touchdown, ``PlantStep.t`` is the impact time and
            the state is the relabelled post-impact one.
        """
        ...
