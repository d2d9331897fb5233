"""The compiled (numba) kernels equal the plain linear algebra they stand for."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planar_biped.control import tracking
from planar_biped.model import STANCE_SIGN
from planar_biped.reference.family import family_eval
from planar_biped.sim import rigid


def test_family_eval_matches_the_polynomial_and_its_derivatives(rng):
    a = rng.normal(size=(5, 5, 5))
    p1, p2, d1, d2 = 0.43, 0.17, 0.3, 1.2
    q, J, n = family_eval(a, p1, p2, d1, d2)

    def value(x1, x2):
        return np.einsum("ikj,k,j->i", a, x1 ** np.arange(5), x2 ** np.arange(5))

    np.testing.assert_allclose(q, value(p1, p2), rtol=1e-13)
    eps = 1e-6
    J_fd = np.column_stack([(value(p1 + eps, p2) - value(p1 - eps, p2)) / (2 * eps),
                            (value(p1, p2 + eps) - value(p1, p2 - eps)) / (2 * eps)])
    np.testing.assert_allclose(J, J_fd, rtol=1e-7, atol=1e-8)
    # n = d/dt(J) dp along p(t) = p + dp t: the second derivative of q1d(p + dp t) at t = 0.
    along = [value(p1 + d1 * t, p2 + d2 * t) for t in (-1e-4, 0.0, 1e-4)]
    np.testing.assert_allclose(n, (along[0] - 2 * along[1] + along[2]) / 1e-8, rtol=1e-5, atol=1e-5)


def test_tracking_terms_solve_the_mid_interval_law(rng):
    q, dq, qd, n = (rng.normal(size=5) for _ in range(4))
    J = rng.normal(size=(5, 2))
    dpm, ddp = rng.normal(size=2), rng.normal(size=2)
    h, kp, kd = 5e-4, 400.0, 40.0
    row = rng.normal(size=(1, 5))  # a further joint, a fixed combination of the five (a slaved ankle)
    sje, sce, qm, dqm = tracking.tracking_terms(q, dq, qd, J, n, *dpm, *ddp, h, kp, kd, STANCE_SIGN, row)
    s = STANCE_SIGN
    v = (sje[:5] @ ddp + sce[:5]) * s
    # v satisfies (14) at the mid-interval state it produces itself.
    q_mid, dq_mid = q + h * dq + 0.5 * h * h * v, dq + h * v
    law = J @ ddp + n - kp * (q_mid - qd) - kd * (dq_mid - J @ dpm)
    np.testing.assert_allclose(v, law, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(qm[:5] * s, q_mid, atol=1e-15)
    np.testing.assert_allclose(dqm[:5] * s, dq_mid, atol=1e-15)
    # The further joint follows its row in the signed coordinates.
    for got, signed in ((sje[5], sje[:5]), (sce[5], sce[:5]), (qm[5], qm[:5]), (dqm[5], dqm[:5])):
        np.testing.assert_allclose(got, row[0] @ signed, rtol=1e-13, atol=1e-15)
    # Without a further joint, the five are the same numbers.
    plain = tracking.tracking_terms(q, dq, qd, J, n, *dpm, *ddp, h, kp, kd, STANCE_SIGN, np.zeros((0, 5)))
    for a, b in zip(plain, (sje[:5], sce[:5], qm[:5], dqm[:5]), strict=True):
        np.testing.assert_array_equal(a, b)


def test_affine_map_uses_the_symmetric_mass_matrix(biped, rng):
    stance = biped.stance["left"]
    q = np.concatenate([np.zeros(3), rng.normal(size=5)])
    M = pin.crba(stance.floating, stance.data, q).copy()
    full = np.triu(M) + np.triu(M, 1).T
    rnea0, sje, sce = rng.normal(size=8), rng.normal(size=(5, 2)), rng.normal(size=5)
    WJ, base = tracking.affine_wrench_torque(M, rnea0, sje, sce)
    np.testing.assert_allclose(WJ, full[:, 3:] @ sje, rtol=1e-13)
    np.testing.assert_allclose(base, full[:, 3:] @ sce + rnea0, rtol=1e-13)


def test_qp_rows_and_command(rng):
    G, g = rng.normal(size=(15, 8)), rng.normal(size=15)
    WJ, base = rng.normal(size=(8, 2)), rng.normal(size=8)
    C, d = np.zeros((15, 2)), np.zeros(15)
    tracking.qp_rows(G, g, WJ, base, 0, 1, 0.0, C, d)
    np.testing.assert_allclose(C, G @ WJ, rtol=1e-13)
    np.testing.assert_allclose(d, g - G @ base, rtol=1e-12)
    C1, d1 = np.zeros((15, 1)), np.zeros(15)
    tracking.qp_rows(G, g, WJ, base, 1, -1, 0.7, C1, d1)  # p2_ddot free, p1_ddot held at 0.7
    np.testing.assert_allclose(C1[:, 0], (G @ WJ)[:, 1], rtol=1e-13)
    np.testing.assert_allclose(d1, g - G @ base - (G @ WJ)[:, 0] * 0.7, rtol=1e-12)
    out, u = tracking.command(WJ, base, 0.3, -0.2, STANCE_SIGN)
    np.testing.assert_allclose(out, WJ @ [0.3, -0.2] + base, rtol=1e-13)
    np.testing.assert_allclose(u, STANCE_SIGN * out[3:], rtol=1e-13)


def test_rk4_kernels_integrate_a_harmonic_oscillator():
    # q'' = -q from (1, 0): exact solution cos t; RK4's error over 1 s at h = 1e-2 is ~1e-10.
    q, v, h = np.array([1.0]), np.array([0.0]), 1e-2
    for _ in range(100):
        k1 = -q
        q2, v2 = rigid.rk4_stage(q, v, v, k1, 0.5 * h)
        q3, v3 = rigid.rk4_stage(q, v, v2, -q2, 0.5 * h)
        q4, v4 = rigid.rk4_stage(q, v, v3, -q3, h)
        q, v = rigid.rk4_combine(q, v, v2, v3, v4, k1, -q2, -q3, -q4, h)
    assert abs(q[0] - np.cos(1.0)) < 1e-9
    assert abs(v[0] + np.sin(1.0)) < 1e-9


def test_constraint_rows_on_rnea_output_are_the_same_rows(biped, rng):
    G, g = biped.constraint_rows(0.01)
    G_rnea, g_rnea = biped.constraint_rows_rnea(0.01)
    u, wrench = rng.normal(0, 50, 5), rng.normal(0, 100, 3)
    rnea_output = np.concatenate([wrench, STANCE_SIGN * u])  # [lambda; u'] with u = S u'
    np.testing.assert_allclose(G_rnea @ rnea_output, G @ np.concatenate([u, wrench]), rtol=1e-14)
    np.testing.assert_array_equal(g_rnea, g)


def test_fused_reference_kernel_is_the_family_then_the_law(rng):
    """reference_into = family_eval then tracking_terms, written into the tick's buffers: the same numbers, bitwise."""
    a = rng.normal(size=(5, 5, 5))
    q, dq = rng.normal(size=5), rng.normal(size=5)
    p1, p2, dpm, ddp, h = 0.43, 0.17, rng.normal(size=2), rng.normal(size=2), 5e-4
    for extra in (np.zeros((0, 5)), rng.normal(size=(1, 5))):
        nj = 5 + extra.shape[0]
        qs, vs, sje, sce = np.zeros(3 + nj), np.zeros(3 + nj), np.zeros((nj, 2)), np.zeros(nj)
        tracking.reference_into(a, p1, p2, q, dq, *dpm, *ddp, h, 400.0, 40.0, STANCE_SIGN, extra, qs, vs, sje, sce)
        qd, J, n = family_eval(a, p1, p2, *dpm)
        expected = tracking.tracking_terms(q, dq, qd, J, n, *dpm, *ddp, h, 400.0, 40.0, STANCE_SIGN, extra)
        for got, want in zip((sje, sce, qs[3:], vs[3:]), expected, strict=True):
            np.testing.assert_array_equal(got, want)
        assert not qs[:3].any() and not vs[:3].any()  # the base stays at rest


@pytest.mark.parametrize("free", [(), (0,), (1,), (0, 1)])
def test_tick_rows_are_the_rows_of_15_and_17_and_its_exact_skip(rng, free):
    """tick_rows = affine_wrench_torque, qp_rows, the barrier rows, the skip test and command, bitwise."""
    m = 15
    G, g = rng.normal(size=(m, 8)), rng.normal(size=m) + 30.0
    M = rng.normal(size=(8, 8))
    rnea0, sje, sce = rng.normal(size=8), rng.normal(size=(5, 2)), rng.normal(size=5)
    x0, x1 = 0.3, -0.2
    barrier = np.array([0.42, 0.05, 1.1, 0.30, 0.65, 20.0, 0.2])
    n_extra = 2 * (0 in free) + (1 in free)
    C, d = np.zeros((m + n_extra, len(free))), np.zeros(m + n_extra)
    WJ, base, x_ref = np.zeros((8, 2)), np.zeros(8), np.zeros(max(len(free), 1))
    commanded, u = np.zeros(8), np.zeros(5)
    codes = (free + (-1, -1))[:2]
    feasible = tracking.tick_rows(M, rnea0, sje, sce, G, g, codes[0], codes[1], x0, x1, barrier, WJ, base, C, d, x_ref,
                                  STANCE_SIGN, commanded, u)
    WJ_ref, base_ref = tracking.affine_wrench_torque(M, rnea0, sje, sce)
    np.testing.assert_array_equal(WJ, WJ_ref)
    np.testing.assert_array_equal(base, base_ref)
    ddp = (x0, x1) if free else (0.0, 0.0)
    out_ref, u_ref = tracking.command(WJ_ref, base_ref, *ddp, STANCE_SIGN)
    np.testing.assert_array_equal(commanded, out_ref)
    np.testing.assert_array_equal(u, u_ref)
    if not free:
        assert feasible
        return
    C_ref, d_ref = np.zeros((m, len(free))), np.zeros(m)
    if len(free) == 2:
        tracking.qp_rows(G, g, WJ_ref, base_ref, 0, 1, 0.0, C_ref, d_ref)
    else:
        tracking.qp_rows(G, g, WJ_ref, base_ref, free[0], -1, (x0, x1)[1 - free[0]], C_ref, d_ref)
    np.testing.assert_array_equal(C[:m], C_ref)
    np.testing.assert_array_equal(d[:m], d_ref)
    p1, dp1, dp2, lo, hi, k, pace = barrier
    rows = []
    if 0 in free:
        rows += [(np.eye(len(free))[0], k * k * (hi - p1) - 2.0 * k * dp1),
                 (-np.eye(len(free))[0], -(k * k * (lo - p1) - 2.0 * k * dp1))]
    if 1 in free:
        rows.append((-np.eye(len(free))[free.index(1)], -k * (pace - dp2)))
    for r, (c, b) in enumerate(rows):
        np.testing.assert_array_equal(C[m + r], c)
        assert d[m + r] == b
    np.testing.assert_array_equal(x_ref, [(x0, x1)[i] for i in free])
    assert feasible == bool(np.all(C @ x_ref <= d))
    # And a regulation that breaks a row of (15) is not skipped.
    assert not tracking.tick_rows(M, rnea0, sje, sce, G, g - 1e6, codes[0], codes[1], x0, x1, barrier, WJ, base, C, d,
                                  x_ref, STANCE_SIGN, commanded, u)
