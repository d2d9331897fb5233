"""The seam between the closed loop and a physics engine: the ``Plant`` protocol.

A plant holds the torques it is given for one control period and reports where the robot
got to. The built-in rigid simulator (``rigid.RigidPlant``) implements it; so can any
other engine, which the experiments then accept unchanged (``experiments.closed_loop``).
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
        """Hold torques ``u`` [N m] from the current time until ``t_end`` [s] or a touchdown.

        Returns:
            Where the robot got to; on a touchdown, ``PlantStep.t`` is the impact time and
            the state is the relabelled post-impact one.
        """
        ...
