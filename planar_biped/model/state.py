"""A single-support state of the biped: which foot stands where, q1 and its rates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .coordinates import NQ1, check_side, check_vector


@dataclass(frozen=True)
class State:
    """A single-support state; the constructor checks sizes and finiteness.

    Attributes:
        side: stance side, 'left' or 'right'.
        x_sole: world x of the stance sole [m].
        q1: reduced coordinates [rad] (see ``coordinates.Q1_NAMES``).
        dq1: their rates [rad/s].
    """

    side: str
    x_sole: float
    q1: np.ndarray
    dq1: np.ndarray

    def __post_init__(self) -> None:
        check_side(self.side)
        object.__setattr__(self, "q1", check_vector("q1", self.q1, NQ1))
        object.__setattr__(self, "dq1", check_vector("dq1", self.dq1, NQ1))
        if not np.isfinite(self.x_sole):
            raise ParameterError(f"x_sole must be finite, got {self.x_sole}")

    @classmethod
    def unchecked(cls, side: str, x_sole: float, q1: np.ndarray, dq1: np.ndarray) -> State:
        """A state built without the checks, for a simulator whose own states are valid by construction."""
        state = object.__new__(cls)
        # Straight into the instance's dict: a frozen dataclass's four __setattr__ detours
        # cost more than a tick of the compiled simulator.
        state.__dict__.update(side=side, x_sole=x_sole, q1=q1, dq1=dq1)
        return state
