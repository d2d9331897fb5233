"""The per-tick algebra of the tracking law (14) and of (7)-(8), (15) as affine maps of p_ddot.

Each control tick strings together a few dozen operations on vectors of five joints. As
separate numpy calls each costs about a microsecond of interpreter overhead, far more than
the arithmetic, so this glue between the Pinocchio and ProxSuite calls is compiled with
numba. Nothing here models the dynamics: M, N, G come from Pinocchio; these functions only
combine them. ``f.py_func`` is the uncompiled Python version of each (the tests check both).

On the Pinocchio path a tick makes two compiled calls around Pinocchio's crba and rnea:
``reference_into`` (the family (12) and the law (14), into the tick's buffers) and
``tick_rows`` (the affine maps, the rows of (15), the exact skip of (17) and the command at
the regulation). The default path is one call, ``tick``, which does the same with the stance
model's crba and rnea from ``model.compiled`` (generated from its Pinocchio tree, tested equal
to ``pin.crba``/``pin.rnea``): each call from Python costs about a microsecond plus ~0.2 us
per argument before any arithmetic, more than these few hundred flops. In both, a third call,
``command_into``, only when ProxSuite had to move p_ddot.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.compiled import crba_columns, frames, rnea
from ..model.coordinates import NQ1, STANCE_SIGN
from ..reference.family import family_eval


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


@njit(cache=True)
def tracking_into(q, dq, qd, J, n, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign, extra, qs, vs, sje, sce):
    """``tracking_terms`` written into the tick's buffers: S q_mid, S dq_mid into the joints of ``qs``, ``vs``.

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
        extra: (e, 5) rows of the stance model's further joints in the signed five.
        qs: the stance model's configuration (nv,): its last nj entries receive S q_mid [rad].
        vs: its velocity (nv,): the last nj entries receive S dq_mid [rad/s].
        sje: (nj, 2) receives S Je.
        sce: (nj,) receives S ce.
    """
    a, b, qm, dqm = tracking_terms(q, dq, qd, J, n, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign, extra)
    off = qs.shape[0] - a.shape[0]
    for i in range(a.shape[0]):
        sje[i, 0] = a[i, 0]
        sje[i, 1] = a[i, 1]
        sce[i] = b[i]
        qs[off + i] = qm[i]
        vs[off + i] = dqm[i]


@njit(cache=True)
def reference_into(coefficients, p1, p2, q, dq, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign, extra, qs, vs, sje, sce):
    """The family (12) at the mid-interval p (``reference.family.family_eval``), then ``tracking_into``.

    One compiled call instead of two for a ``Family`` of coefficients ``coefficients``; the
    numbers are those of ``Family.evaluate`` followed by ``tracking_into``.

    Args:
        coefficients: the family's a[i, k, j] (5, 5, 5).
        p1: mid-interval step length [m].
        p2: mid-interval virtual time [s].
        q: joint angles q1 (5,) [rad] at the start of the interval.
        dq: joint velocities (5,) [rad/s] at the start of the interval.
        dpm0: mid-interval p1_dot [m/s].
        dpm1: mid-interval p2_dot [-].
        ddp0: last tick's p1_ddot [m/s^2], for the predicted state.
        ddp1: last tick's p2_ddot [1/s], for the predicted state.
        h: half the hold interval [s].
        kp: stiffness K of (14) [1/s^2].
        kd: damping Lambda of (14) [1/s].
        sign: (5,) signs from q1 to the stance model's joint coordinates.
        extra: (e, 5) rows of the stance model's further joints in the signed five.
        qs: receives S q_mid in its last nj entries [rad].
        vs: receives S dq_mid in its last nj entries [rad/s].
        sje: (nj, 2) receives S Je.
        sce: (nj,) receives S ce.
    """
    qd, J, n = family_eval(coefficients, p1, p2, dpm0, dpm1)
    tracking_into(q, dq, qd, J, n, dpm0, dpm1, ddp0, ddp1, h, kp, kd, sign, extra, qs, vs, sje, sce)


@njit(cache=True)
def command_into(WJ, base, ddp0, ddp1, sign, commanded, u):
    """``command`` written into ``commanded`` (nv,) and ``u`` (nv - 3,) (see there)."""
    nv = base.shape[0]
    for r in range(nv):
        commanded[r] = base[r] + WJ[r, 0] * ddp0 + WJ[r, 1] * ddp1
    for i in range(nv - 3):
        u[i] = sign[i] * commanded[3 + i]


@njit(cache=True)
def tick_rows(M, rnea0, sje, sce, G, g, free0, free1, x0, x1, barrier, WJ, base, C, d, x_ref, sign, commanded, u):
    """(7)-(8) as affine maps of p_ddot, the rows (15) of the QP (17), its exact skip, the command at x_ref.

    ``affine_wrench_torque``, then ``qp_rows`` and the barrier rows into C, d, then whether
    the regulation x_ref satisfies every row (then it is the QP's solution: the projection of
    a feasible point is the point), then ``command`` at p_ddot = (x0, x1), or (0, 0) when no
    entry is free.

    Args:
        M: the stance model's mass matrix from crba (upper triangle filled).
        rnea0: rnea(q, dq, 0).
        sje: S Je (nj, 2).
        sce: S ce (nj,).
        G: the rows (9)-(10) with the QP's margin, acting on [lambda; u'].
        g: their bounds.
        free0: the first free p_ddot entry (0 or 1), < 0 for none (strategy 'none').
        free1: the second free entry, < 0 for one.
        x0: the regulation's p1_ddot (16) [m/s^2] (held when p1 is not free).
        x1: the regulation's p2_ddot (16) [1/s] (held when p2 is not free).
        barrier: (p1 [m], p1_dot [m/s], p2_dot [-], lo [m], hi [m], rate [1/s], min_pace [-]):
            the second-order barrier keeping p1 in its domain (rows when p1 is free) and the
            smallest pace (a row when p2 is free).
        WJ: (nv, 2) receives d[lambda; u']/dp_ddot.
        base: (nv,) receives [lambda; u'] at p_ddot = 0.
        C: (m + extra, n free) receives the rows.
        d: receives their right-hand sides.
        x_ref: (n free,) receives the regulation of the free entries.
        sign: signs from the stance model's joint torques to the URDF's.
        commanded: (nv,) receives the commanded [lambda; u'] at the regulation.
        u: (nv - 3,) receives the torques [N m] there.

    Returns:
        Whether x_ref satisfies every row.
    """
    a, b = affine_wrench_torque(M, rnea0, sje, sce)
    WJ[:, :] = a
    base[:] = b
    feasible = True
    if free0 >= 0:
        xr = (x0, x1)
        if free1 < 0:
            qp_rows(G, g, WJ, base, free0, -1, xr[1 - free0], C, d)
            x_ref[0] = xr[free0]
        else:
            qp_rows(G, g, WJ, base, 0, 1, 0.0, C, d)
            x_ref[0], x_ref[1] = x0, x1
        row = G.shape[0]
        p1, dp1, dp2, lo, hi, k, min_pace = barrier[0], barrier[1], barrier[2], barrier[3], barrier[4], \
            barrier[5], barrier[6]
        if free0 == 0:
            # Second-order barrier: p1 approaches a domain edge at most critically damped.
            damping = 2.0 * k * dp1
            C[row, 0], d[row] = 1.0, k * k * (hi - p1) - damping
            C[row + 1, 0], d[row + 1] = -1.0, -(k * k * (lo - p1) - damping)
            for c in range(1, C.shape[1]):
                C[row, c] = C[row + 1, c] = 0.0
            row += 2
        if free0 == 1 or free1 == 1:
            j = 0 if free0 == 1 else 1
            for c in range(C.shape[1]):
                C[row, c] = 0.0
            C[row, j], d[row] = -1.0, -k * (min_pace - dp2)
        for r in range(C.shape[0]):
            s = 0.0
            for c in range(C.shape[1]):
                s += C[r, c] * x_ref[c]
            if not s <= d[r]:
                feasible = False
        command_into(WJ, base, x0, x1, sign, commanded, u)
    else:
        command_into(WJ, base, 0.0, 0.0, sign, commanded, u)
    return feasible


# -- the whole tick in one call ------------------------------------------------------------
# Entries of the controller's parameter state ``pv``: p, its rates and accelerations, the time
# p was last advanced to, the reference of (16), then this tick's regulation (16).
P1, P2, DP1, DP2, DDP1, DDP2, T_LAST, P1_REF, X0, X1, N_PV = range(11)
# Entries of the controller's constants ``cfg``: the gains of (14) and (16), the domain and
# pace barriers, the control period and whether the law is evaluated at mid-interval.
KP, KD, LO, HI, RATE, MIN_PACE, K1, K2, K3, DT, MIDPOINT, N_CFG = range(12)
# Entries of the integer constants ``ints``: the stance model's base coordinates, the free
# p_ddot entries (-1: none), as ``tick_rows`` takes them.
NB, FREE0, FREE1, N_INTS = range(4)


@njit(cache=True)
def advance(pv, cfg, t):
    """``AdaptiveController``'s p integrated to ``t`` [s] with the p_ddot held since (exact for constant p_ddot).

    Then p1 clamped into its domain (only a relaxed QP lets it run into the edge).
    """
    h = t - pv[T_LAST]
    if h > 0.0:
        hh = 0.5 * h * h
        pv[P1] += h * pv[DP1] + hh * pv[DDP1]
        pv[P2] += h * pv[DP2] + hh * pv[DDP2]
        pv[DP1] += h * pv[DDP1]
        pv[DP2] += h * pv[DDP2]
        pv[T_LAST] = t
    lo, hi = cfg[LO], cfg[HI]
    if not lo <= pv[P1] <= hi:
        pv[P1] = min(max(pv[P1], lo), hi)


@njit(cache=True)
def work_layout(nv, rows, cols):
    """Offsets into the tick's work array: M, rnea0, qs, vs, zero, WJ, base, C, d, x_ref, then its length."""
    o_M = 0
    o_rnea = o_M + nv * nv
    o_qs = o_rnea + nv
    o_vs = o_qs + nv
    o_zero = o_vs + nv
    o_WJ = o_zero + nv
    o_base = o_WJ + 2 * nv
    o_C = o_base + nv
    o_d = o_C + rows * cols
    o_x = o_d + rows
    return o_M, o_rnea, o_qs, o_vs, o_zero, o_WJ, o_base, o_C, o_d, o_x, o_x + max(cols, 1)


@njit(cache=True)
def tick(tree, geometry, consts, ws, coefficients, G, g, sign, extra, cfg, ints, pv, work, t, q, dq):
    """One controller tick up to the QP, in one call: ``advance``, (12), (14), (7)-(8), (15), (16), the skip test.

    What ``AdaptiveController.torque`` does on its Pinocchio path (``advance``, the mid-interval
    p, ``reference_into``, ``pin.crba`` + ``pin.rnea``, ``regulation``, ``tick_rows``),
    operation for operation, except that M and rnea(q, dq, 0) come from the stance model's
    compiled kernels (``model.compiled``, generated from its Pinocchio tree and tested equal
    to ``pin.crba``/``pin.rnea``): the same numbers to round-off.

    Args:
        tree: ``CompiledStance.tree`` of the stance side.
        geometry: ``CompiledStance.geometry``.
        consts: ``CompiledStance.consts``.
        ws: ``CompiledStance.ws`` (overwritten).
        coefficients: the family's a[i, k, j] (5, 5, 5).
        G: the rows (9)-(10) with the QP's margin, acting on [lambda; u'].
        g: their bounds.
        sign: signs from the stance model's joint torques to the URDF's (nj,).
        extra: (e, 5) rows of the stance model's further joints in the signed five.
        cfg: the constants (``KP`` ... ``MIDPOINT``).
        ints: ``NB``, ``FREE0``, ``FREE1``.
        pv: the parameter state (``P1`` ... ``X1``), advanced to ``t``; receives the
            regulation in ``X0``, ``X1`` and p_ddot at it in ``DDP1``, ``DDP2`` ((0, 0) when no
            entry is free).
        work: the work array (``work_layout``); receives WJ, base, C, d and x_ref there.
        t: the tick's time [s].
        q: joint angles q1 (5,) [rad].
        dq: their rates (5,) [rad/s].

    Returns:
        (whether the regulation satisfies every row of (15), so that it is the QP's exact
        solution; the commanded [lambda; u'] (nv,) and the torques u (nj,) [N m] at it).
    """
    advance(pv, cfg, t)
    p1, p2, dp1, dp2, ddp1, ddp2 = pv[P1], pv[P2], pv[DP1], pv[DP2], pv[DDP1], pv[DDP2]
    # The law at the middle of the hold interval (``controller`` module docstring).
    h = 0.0
    if cfg[MIDPOINT] != 0.0:
        dt = cfg[DT]
        h = 0.5 * ((np.floor(t / dt + 1e-9) + 1.0) * dt - t)
    hh = 0.5 * h * h
    dpm1, dpm2 = dp1 + h * ddp1, dp2 + h * ddp2
    # Clamped into the domain as p1 itself is (``advance``): after an infeasible QP the
    # least-violating p1_ddot may point out of it, and the family exists only inside.
    lo, hi = cfg[LO], cfg[HI]
    p1m = min(max(p1 + h * dp1 + hh * ddp1, lo), hi)
    p2m = p2 + h * dp2 + hh * ddp2
    nb, free0, free1 = ints[NB], ints[FREE0], ints[FREE1]
    nv = G.shape[1]
    rows, cols = G.shape[0], 0
    if free0 >= 0:
        cols = 1 if free1 < 0 else 2
        rows += 2 * (free0 == 0) + (free0 == 1 or free1 == 1)
    o_M, o_rnea, o_qs, o_vs, o_zero, o_WJ, o_base, o_C, o_d, o_x, _ = work_layout(nv, rows, cols)
    M = work[o_M:o_rnea].reshape((nv, nv))
    rnea0, qs, vs, zero = work[o_rnea:o_qs], work[o_qs:o_vs], work[o_vs:o_zero], work[o_zero:o_WJ]
    WJ, base = work[o_WJ:o_base].reshape((nv, 2)), work[o_base:o_C]
    C, d, x_ref = work[o_C:o_d].reshape((rows, cols)), work[o_d:o_x], work[o_x:o_x + max(cols, 1)]
    qd, J, n = family_eval(coefficients, p1m, p2m, dpm1, dpm2)
    sje, sce, qm, dqm = tracking_terms(q, dq, qd, J, n, dpm1, dpm2, ddp1, ddp2, h, cfg[KP], cfg[KD], STANCE_SIGN,
                                      extra)
    for i in range(nv):
        qs[i] = vs[i] = zero[i] = 0.0
    for i in range(qm.shape[0]):
        qs[nb + i] = qm[i]
        vs[nb + i] = dqm[i]
    frames(tree, geometry, qs, ws)
    crba_columns(tree, geometry, nb, ws, M)
    rnea(tree, geometry, consts, ws, vs, zero, rnea0)
    # (16)
    x0 = -cfg[K1] * (p1 - pv[P1_REF]) - cfg[K2] * dp1
    x1 = -cfg[K3] * (dp2 - 1.0)
    pv[X0], pv[X1] = x0, x1
    barrier = np.array([p1, dp1, dp2, lo, hi, cfg[RATE], cfg[MIN_PACE]])
    commanded, u = np.empty(nv), np.empty(nv - nb)
    feasible = tick_rows(M, rnea0, sje, sce, G, g, free0, free1, x0, x1, barrier, WJ, base, C, d, x_ref, sign,
                         commanded, u)
    if free0 >= 0:
        pv[DDP1], pv[DDP2] = x0, x1
    else:
        pv[DDP1], pv[DDP2] = 0.0, 0.0
    return feasible, commanded, u
