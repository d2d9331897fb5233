"""Quantities read off a ``SimLog``: tracking error, commanded torques and wrench, their violation of (11)."""

from __future__ import annotations

import numpy as np

from ..model.biped import LIMITED_JOINTS, Biped
from ..model.stance import joint_signs
from ..model.state import State
from ..reference.protocol import ReferenceFamily
from ..sim.types import SimLog

#: Tolerance on "complies with (11)" for commanded torques/wrenches [N, N m]: round-off only.
COMPLIANCE_TOL = 1e-6


def tracking_error(log: SimLog, family: ReferenceFamily) -> np.ndarray:
    """Per-tick tracking error max_i |q1_i - q1d_i(p)| [rad], p as the controller held it."""
    return np.max(np.abs(log.q1 - family.positions_along(log.controller["p"])), axis=1)


def commanded(log: SimLog) -> tuple[np.ndarray, np.ndarray]:
    """(wrench (n, 3), torques u (n, nj)) that the control law commanded at each tick.

    nj is 5, or 6 with a massive swing foot's ankle.
    """
    rows = log.controller["commanded"]
    return rows[:, :3], rows[:, 3:] * joint_signs(rows.shape[1] - 3)


def commanded_violation(log: SimLog, biped: Biped) -> np.ndarray:
    """Per-tick worst violation of (11), no margin, by the commanded u and wrench [N or N m]."""
    wrench, u = commanded(log)
    G, g = biped.constraint_rows(0.0)
    return np.max(np.hstack([u, wrench]) @ G.T - g, axis=1)


def simulated_violation(log: SimLog, biped: Biped) -> float:
    """Worst violation of (11), no margin, by the simulated torques and wrench, push included [N or N m]."""
    G, g = biped.constraint_rows(0.0)
    return float(np.max(np.concatenate([log.torques(biped.nj), log.wrench], axis=1) @ G.T - g))


def joint_limit_excursion(log: SimLog, biped: Biped) -> tuple[float, str]:
    """How far the simulated joints went past the URDF's position limits [rad] (<= 0: inside), and which joint.

    The six joints are q1's five and the slaved swing ankle (``LIMITED_JOINTS``).
    """
    angles = biped.joint_positions(log.q1)
    lo, hi = biped.position_limits[:, 0], biped.position_limits[:, 1]
    excess = np.maximum(lo - angles, angles - hi)
    if excess.size == 0:
        return float("-inf"), ""
    worst = np.unravel_index(int(np.argmax(excess)), excess.shape)
    return float(excess[worst]), LIMITED_JOINTS[int(worst[1])]


def initial_state(family: ReferenceFamily) -> State:
    """The preferred gait's initial state, left foot on the ground at x = 0."""
    q, dq = family.initial_state()
    return State("left", 0.0, q, dq)
