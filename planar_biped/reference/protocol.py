"""What the controller needs of a reference family: the ``ReferenceFamily`` protocol.

``Family`` (the paper's polynomial family (12)) implements it; any other parametrised
reference (splines, a learned model...) that does can be tracked by ``AdaptiveController``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ReferenceFamily(Protocol):
    """A two-parameter family of reference trajectories q1d(p), p = (step length p1, virtual time p2).

    Attributes:
        p1_star: the preferred step length [m], the regulation target of (16).
        T_star: the preferred step duration [s]; p2 runs over [0, T*] in a nominal step.
        domain: ((p1_min, p1_max) [m], (p2_min, p2_max) [s]).
    """

    p1_star: float
    T_star: float
    domain: tuple[tuple[float, float], tuple[float, float]]

    def evaluate(self, p: Any, dp: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q1d(p) [rad], J(p) = dq1d/dp (5x2) and n(p, dp) = (dJ/dt) dp (5,), as in (14)."""
        ...

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q1, dq1) at the start of the nominal walk: p = (p1*, 0), dp = (0, 1)."""
        ...

    def positions_along(self, p: np.ndarray) -> np.ndarray:
        """q1d at many parameter points p (n, 2) [rad], shape (n, 5) (for analysing a log)."""
        ...
