"""The inequalities (9)-(11): torque bounds, friction, unilaterality and the centre of pressure.

The rows act on the stacked vector [u; lambda] of the joint torques u [N m] (the five of
q1, then the swing ankle's when the feet have mass) and the contact wrench lambda =
(tangential force f_t [N], normal force f_n [N], moment about y at the sole m_y [N m]).
(11) is (9)-(10) with no margin; the gaits use a CoP margin of ``GaitConfig.cop_margin``
and the QP (15) one of ``ControlConfig.cop_margin``.
"""

from __future__ import annotations

import numpy as np

from .coordinates import NQ1, STANCE_SIGN
from .urdf import FootGeometry

#: Rows of the contact part of (9): 2 friction, 1 unilaterality, 2 CoP.
N_CONTACT_ROWS = 5
#: Number of rows of (9)-(10) with the five torques of q1: 2 x 5 torque bounds and the contact's.
N_ROWS = 2 * NQ1 + N_CONTACT_ROWS


def constraint_rows(foot: FootGeometry, mu: float, torque_limit: np.ndarray, min_normal_force: float,
                    cop_margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows G, g with G [u; lambda] <= g for the torque bounds (10) and the contact (9).

    Rows, in order: u <= u_max (n), -u <= u_max (n), friction |f_t| <= mu f_n (2),
    unilaterality f_n >= f_min (1), CoP >= heel + margin (1), CoP <= toe - margin (1),
    with n = len(torque_limit) torques (5, or 6 with the swing ankle's).
    The CoP is x_cop = -m_y / f_n relative to the sole, so its bounds are linear in lambda.

    Args:
        foot: the stance foot (heel and toe relative to the sole frame).
        mu: friction coefficient [-].
        torque_limit: bound on |u_i| per torque, in the order of q1 (then the swing ankle) [N m].
        min_normal_force: smallest admissible normal force [N].
        cop_margin: distance the CoP must keep from the heel and toe [m]; 0 for (11).

    Raises:
        ValueError: the margin leaves no room between heel and toe.
    """
    if not 0.0 <= cop_margin < foot.length / 2:
        raise ValueError(f"cop_margin {cop_margin} m must be in [0, {foot.length / 2}) m")
    heel = foot.heel_x + cop_margin
    toe = foot.toe_x - cop_margin
    n = len(torque_limit)
    G = np.zeros((2 * n + N_CONTACT_ROWS, n + 3))
    g = np.zeros(G.shape[0])
    G[:n, :n] = np.eye(n)
    G[n:2 * n, :n] = -np.eye(n)
    g[:2 * n] = np.concatenate([torque_limit, torque_limit])
    r, c = 2 * n, n  # first contact row; column of f_t
    G[r, c:c + 2] = (1.0, -mu)
    G[r + 1, c:c + 2] = (-1.0, -mu)
    G[r + 2, c + 1] = -1.0
    g[r + 2] = -min_normal_force
    G[r + 3, c + 1:c + 3] = (heel, 1.0)  # m_y + heel f_n <= 0  <=>  cop >= heel
    G[r + 4, c + 1:c + 3] = (-toe, -1.0)  # -m_y - toe f_n <= 0  <=>  cop <= toe
    return G, g


def to_rnea_order(G: np.ndarray) -> np.ndarray:
    """Rows G acting on [u; lambda] rewritten to act on the stance model's ``rnea`` output [lambda; u'].

    The tick and the simulator get torques and wrench from one ``rnea`` in that order, with
    u = joint_sign * u' (``STANCE_SIGN``, then +1 for a swing ankle); permuting the columns
    once spares them the conversion every tick.
    """
    n = G.shape[1] - 3
    sign = STANCE_SIGN if n == NQ1 else np.append(STANCE_SIGN, np.ones(n - NQ1))
    return np.hstack([G[:, n:], G[:, :n] * sign])


def centre_of_pressure(wrench: np.ndarray) -> float:
    """Centre of pressure [m] relative to the sole frame, from lambda = (f_t, f_n, m_y); NaN if unloaded."""
    return float(-wrench[2] / wrench[1]) if wrench[1] > 0 else float("nan")
