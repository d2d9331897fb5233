"""The per-tick algebra of the tracking law (14) and of (7)-(8), (15) as affine maps of p_ddot.

Each control tick strings together a few dozen operations on vectors of five joints. As
separate numpy calls each costs about a microsecond of interpreter overhead, far more than
the arithmetic, so this glue between the Pinocchio and ProxSuite calls is compiled with
numba. Nothing here models the dynamics: M, N, G come from Pinocchio; these functions only
combine them. ``f.py_func`` is the uncompiled Python version of each (the tests check both).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.coordinates import NQ1


@njit(cache=True)
def tracking_terms(q, dq, qd, J, n, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign):
    """The PD law (14) at the middle of the hold interval, v = Je p_ddot + ce, in closed form.

    The mid-interval state q + h dq + h^2/2 v, dq + h v depends on v itself; (14) is
    linear in it, so v = (J p_ddot + c0) / (1 + kp h^2/2 + kd h) with
    c0 = n + kd (J dp - dq) - kp (q + h dq - q1d).  The dynamics are evaluated at the
    mid-interval state predicted with last tick's p_ddot.

    Returns:
        (S Je (5, 2), S ce (5,), S q_mid (5,), S dq_mid (5,)): all in the stance model's
        coordinates (S = ``sign``), ready for Pinocchio.
    """
    hh = 0.5 * h * h
    scale = 1.0 / (1.0 + kp * hh + kd * h)
    sje = np.empty((NQ1, 2))
    sce = np.empty(NQ1)
    qm = np.empty(NQ1)
    dqm = np.empty(NQ1)
    for i in range(NQ1):
        jdp = J[i, 0] * dpm0 + J[i, 1] * dpm1
        ce = (n[i] + kd * (jdp - dq[i]) - kp * (q[i] + h * dq[i] - qd[i])) * scale
        je0 = J[i, 0] * scale
        je1 = J[i, 1] * scale
        v_guess = je0 * ddp0 + je1 * ddp1 + ce
        s = sign[i]
        sje[i, 0] = s * je0
        sje[i, 1] = s * je1
        sce[i] = s * ce
        qm[i] = s * (q[i] + h * dq[i] + hh * v_guess)
        dqm[i] = s * (dq[i] + h * v_guess)
    return sje, sce, qm, dqm


@njit(cache=True)
def affine_wrench_torque(M, rnea0, sje, sce):
    """[lambda; u'] = W (S J p_ddot + S c) + rnea(q, dq, 0) as (WJ (8, 2), base (8,)), (7)-(8).

    ``M`` is crba's output, of which only the upper triangle is filled; W = M[:, 3:].
    """
    nv = M.shape[0]
    WJ = np.zeros((nv, 2))
    base = rnea0.copy()
    for r in range(nv):
        for c in range(3, nv):
            m = M[r, c] if r <= c else M[c, r]
            k = c - 3
            WJ[r, 0] += m * sje[k, 0]
            WJ[r, 1] += m * sje[k, 1]
            base[r] += m * sce[k]
    return WJ, base


@njit(cache=True)
def qp_rows(G, g, WJ, base, free0, free1, fixed_value, C, d):
    """Fill the first rows of the QP (17): G (WJ x + base) <= g over the free p_ddot entries.

    ``free1`` < 0 means one free entry (``free0``); the other entry is held at
    ``fixed_value`` and moved to the right-hand side.
    """
    m = G.shape[0]
    other = 1 - free0
    for r in range(m):
        a0 = 0.0
        a1 = 0.0
        rhs = g[r]
        for c in range(G.shape[1]):
            gc = G[r, c]
            a0 += gc * WJ[c, 0]
            a1 += gc * WJ[c, 1]
            rhs -= gc * base[c]
        if free1 < 0:
            C[r, 0] = a0 if free0 == 0 else a1
            rhs -= (a1 if other == 1 else a0) * fixed_value
        else:
            C[r, 0] = a0
            C[r, 1] = a1
        d[r] = rhs


@njit(cache=True)
def command(WJ, base, ddp0, ddp1, sign):
    """The commanded [lambda; u'] = WJ p_ddot + base and the torques u = S u' [N m]."""
    nv = base.shape[0]
    out = np.empty(nv)
    for r in range(nv):
        out[r] = base[r] + WJ[r, 0] * ddp0 + WJ[r, 1] * ddp1
    u = np.empty(nv - 3)
    for i in range(nv - 3):
        u[i] = sign[i] * out[3 + i]
    return out, u
