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
def tracking_terms(q, dq, qd, J, n, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign, extra):
    """The PD law (14) at the middle of the hold interval, v = Je p_ddot + ce, in closed form.

    The mid-interval state q + h dq + h^2/2 v, dq + h v depends on v itself; (14) is
    linear in it, so v = (J p_ddot + c0) / (1 + kp h^2/2 + kd h) with
    c0 = n + kd (J dp - dq) - kp (q + h dq - q1d).  The dynamics are evaluated at the
    mid-interval state predicted with last tick's p_ddot.

    Args:
        q: joint angles q1 (5,) [rad] at the start of the interval.
        dq: joint velocities (5,) [rad/s] at the start of the interval.
        qd: the reference q1d (5,) [rad] at the mid-interval p.
        J: dq1d/dp (5, 2) at the mid-interval p.
        n: (dJ/dt) dp (5,) at the mid-interval p and p_dot.
        dpm0: mid-interval p1_dot [m/s].
        dpm1: mid-interval p2_dot [-].
        ddp0: last tick's p1_ddot [m/s^2], for the predicted state.
        ddp1: last tick's p2_ddot [1/s], for the predicted state.
        h: half the hold interval [s]; 0 evaluates the law at the start.
        kp: stiffness K of (14) [1/s^2].
        kd: damping Lambda of (14) [1/s].
        sign: (5,) signs from q1 to the stance model's joint coordinates.
        extra: (e, 5) rows of the stance model's further joints in the signed five
            (e = 1 for a massive swing foot's slaved ankle, 0 otherwise).

    Returns:
        (S Je (5 + e, 2), S ce (5 + e,), S q_mid (5 + e,), S dq_mid (5 + e,)): all in the
        stance model's coordinates (S = ``sign``, then ``extra``), ready for Pinocchio.
    """
    hh = 0.5 * h * h
    scale = 1.0 / (1.0 + kp * hh + kd * h)
    nj = NQ1 + extra.shape[0]
    sje = np.empty((nj, 2))
    sce = np.empty(nj)
    qm = np.empty(nj)
    dqm = np.empty(nj)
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
    for r in range(extra.shape[0]):
        k = NQ1 + r
        sje[k, 0] = sje[k, 1] = sce[k] = qm[k] = dqm[k] = 0.0
        for i in range(NQ1):
            c = extra[r, i]
            sje[k, 0] += c * sje[i, 0]
            sje[k, 1] += c * sje[i, 1]
            sce[k] += c * sce[i]
            qm[k] += c * qm[i]
            dqm[k] += c * dqm[i]
    return sje, sce, qm, dqm


@njit(cache=True)
def affine_wrench_torque(M, rnea0, sje, sce):
    """[lambda; u'] = W (S J p_ddot + S c) + rnea(q, dq, 0) as (WJ (nv, 2), base (nv,)), (7)-(8).

    Args:
        M: the stance model's mass matrix (nv, nv) from crba (nv = 3 + nj: 8, or 9 with a
            massive swing foot), of which only the upper triangle is filled; W = M[:, 3:].
        rnea0: rnea(q, dq, 0) (nv,), the wrench and torques at zero acceleration.
        sje: S Je (nj, 2) from ``tracking_terms``.
        sce: S ce (nj,) from ``tracking_terms``.

    Returns:
        (WJ (nv, 2), base (nv,)).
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

    Args:
        G: constraint rows (m, nv) of (9)-(10), with the QP's CoP margin, acting on [lambda; u'].
        g: their bounds (m,).
        WJ: d[lambda; u']/dp_ddot (nv, 2) from ``affine_wrench_torque``.
        base: [lambda; u'] at p_ddot = 0 (nv,).
        free0: index (0 or 1) of the first free p_ddot entry.
        free1: index of the second free entry, or < 0 for one free entry (``free0``); the
            other entry is then held at ``fixed_value`` and moved to the right-hand side.
        fixed_value: the held p_ddot entry when ``free1`` < 0 ([m/s^2] or [1/s]).
        C: output, its first m rows receive the constraint matrix (one column per free entry).
        d: output, its first m entries receive the right-hand side.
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
    """The commanded [lambda; u'] = WJ p_ddot + base and the torques u = sign * u' [N m].

    Args:
        WJ: d[lambda; u']/dp_ddot (nv, 2).
        base: [lambda; u'] at p_ddot = 0 (nv,).
        ddp0: the chosen p1_ddot [m/s^2].
        ddp1: the chosen p2_ddot [1/s].
        sign: (nv - 3,) signs from the stance model's joint torques to the URDF's.

    Returns:
        ([lambda; u'] (nv,), u (nv - 3,) [N m]: the five of q1, then a massive swing foot's ankle).
    """
    nv = base.shape[0]
    out = np.empty(nv)
    for r in range(nv):
        out[r] = base[r] + WJ[r, 0] * ddp0 + WJ[r, 1] * ddp1
    u = np.empty(nv - 3)
    for i in range(nv - 3):
        u[i] = sign[i] * out[3 + i]
    return out, u
