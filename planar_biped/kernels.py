"""Compiled inner loops of the control tick and of the integrator (numba).

Each control tick strings together a few dozen operations on vectors of five joints.
As separate numpy calls each costs about a microsecond of interpreter overhead, far more
than the arithmetic, so the loop-heavy glue between Pinocchio and ProxSuite calls is
compiled here instead.  Nothing here models the dynamics: M, N, G and the Jacobians come
from Pinocchio; these functions only combine them.

Every function is a plain numerical function of its arguments; ``f.py_func`` is the
uncompiled Python version (tests use it to check the compiled one).
"""

from __future__ import annotations

import numpy as np
from numba import njit

NQ1 = 5
NCOEF = 5


@njit(cache=True)
def _power_rows(x: float) -> np.ndarray:
    """[x^k; d/dx x^k; d2/dx2 x^k] for k = 0..4, shape (3, 5)."""
    out = np.zeros((3, NCOEF))
    x2 = x * x
    out[0, 0], out[0, 1], out[0, 2], out[0, 3], out[0, 4] = 1.0, x, x2, x2 * x, x2 * x2
    out[1, 1], out[1, 2], out[1, 3], out[1, 4] = 1.0, 2.0 * x, 3.0 * x2, 4.0 * x2 * x
    out[2, 2], out[2, 3], out[2, 4] = 2.0, 6.0 * x, 12.0 * x2
    return out


@njit(cache=True)
def family_eval(a: np.ndarray, p1: float, p2: float, d1: float, d2: float):
    """q1d, J = dq1d/dp and n = (dJ/dt) dp of the family (12) with coefficients a[i, k, j].

    Returns:
        (q1d (5,) [rad], J (5, 2), n (5,)).
    """
    X = _power_rows(p1)
    Z = _power_rows(p2)
    # Y[a, b, i] = d^(a+b) q1d_i / dp1^a dp2^b, only the six entries (a + b <= 2) needed.
    q = np.zeros(NQ1)
    J = np.zeros((NQ1, 2))
    n = np.zeros(NQ1)
    for i in range(NQ1):
        y00 = y10 = y01 = y20 = y11 = y02 = 0.0
        for k in range(NCOEF):
            for j in range(NCOEF):
                c = a[i, k, j]
                y00 += c * X[0, k] * Z[0, j]
                y10 += c * X[1, k] * Z[0, j]
                y01 += c * X[0, k] * Z[1, j]
                y20 += c * X[2, k] * Z[0, j]
                y11 += c * X[1, k] * Z[1, j]
                y02 += c * X[0, k] * Z[2, j]
        q[i] = y00
        J[i, 0] = y10
        J[i, 1] = y01
        n[i] = y20 * d1 * d1 + 2.0 * y11 * d1 * d2 + y02 * d2 * d2
    return q, J, n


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


@njit(cache=True)
def rk4_stage(q, v, v_prev, k_prev, c):
    """An RK4 stage of q_ddot = f(q, q_dot): (q + c v_prev, v + c k_prev)."""
    qs = np.empty_like(q)
    vs = np.empty_like(v)
    for i in range(q.shape[0]):
        qs[i] = q[i] + c * v_prev[i]
        vs[i] = v[i] + c * k_prev[i]
    return qs, vs


@njit(cache=True)
def rk4_combine(q, v, v2, v3, v4, k1, k2, k3, k4, h):
    """The RK4 step from the four stages' velocities and accelerations."""
    qn = np.empty_like(q)
    vn = np.empty_like(v)
    w = h / 6.0
    for i in range(q.shape[0]):
        qn[i] = q[i] + w * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        vn[i] = v[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return qn, vn
