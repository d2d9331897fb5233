"""The paper's experiments (section 5) as docs/protocols.md defines them.

Every bound below is physics or a protocol number (docs/protocols.md), never a number produced by the
code under test.  Runs are deterministic; the expensive ones are shared through module fixtures.
Measured values (1 kHz unless said) are printed (``pytest -s``) and quoted in the docstrings.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planar_biped.config import DEFAULT, Config
from planar_biped.errors import ParameterError
from planar_biped.experiments import (
    commanded_violation,
    hole_run,
    load_setup,
    push_run,
    push_sweep,
    steady_walk,
    tracking_error,
)

#: The protocol's "back at nominal" tolerances.
P1_TOL, PACE_TOL = DEFAULT.push.p1_tol, DEFAULT.push.pace_tol


@pytest.fixture(scope="module")
def setup():
    return load_setup()


@pytest.fixture(scope="module")
def walk(setup):
    """20 steps of the preferred gait under 'both', 1 kHz (~5 s)."""
    biped, family = setup
    return steady_walk(20, "both", biped=biped, family=family)


@pytest.fixture(scope="module")
def push600(setup):
    """The paper's figure 7: a 600 N forward push with 'both' (~1 s)."""
    biped, family = setup
    return push_run(600.0, "both", biped=biped, family=family)


def _push_window(family):
    start = (DEFAULT.push.step - 1 + DEFAULT.push.phase) * family.T_star
    return start, start + DEFAULT.push.duration


# -- steady walking --------------------------------------------------------------------------
@pytest.mark.slow
def test_steady_walk_complies_and_never_adapts(walk, setup):
    """On the preferred gait the QP never acts: p = (p1*, t) exactly, (11) holds with room."""
    biped, family = setup
    log, c = walk.log, walk.log.controller
    assert len(walk.touchdown_states) == 20
    assert log.fell() is None
    assert walk.commanded_violation < 0.0  # measured -3.53 (the QP's 1 cm CoP margin)
    assert walk.relaxed_ticks == 0
    assert np.all(c["qp_status"] == 1)  # solved, never relaxed
    assert not log.violation.any()  # the simulated u and wrench comply too
    np.testing.assert_allclose(c["p"][:, 0], family.p1_star, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c["dp"][:, 0], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c["dp"][:, 1], 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c["ddp"], 0.0, rtol=0, atol=1e-9)
    assert np.max(commanded_violation(log, biped)) == pytest.approx(walk.commanded_violation)


@pytest.mark.slow
def test_steady_walk_is_periodic(walk, setup):
    """The post-impact state repeats every step, equals the gait's initial state; a step lasts T*.

    Measured: q spread 5.7e-9 rad, dq spread 1.5e-5 rad/s; vs the optimiser's initial state
    2.8e-6 rad, 3.3e-5 rad/s; step time T* + 7e-7 s (p2_dot = 1).
    """
    _, family = setup
    Q = np.array([q for q, _ in walk.touchdown_states])
    D = np.array([dq for _, dq in walk.touchdown_states])
    q_spread, dq_spread = np.max(np.abs(Q - Q[0])), np.max(np.abs(D - D[0]))
    q0, dq0 = family.initial_state()
    q_off, dq_off = np.max(np.abs(Q - q0)), np.max(np.abs(D - dq0))
    steps = np.diff([e.t for e in walk.log.touchdowns()])
    print(f"\npost-impact spread: q {q_spread:.2e} rad, dq {dq_spread:.2e} rad/s; vs gait: q {q_off:.2e} rad, "
          f"dq {dq_off:.2e} rad/s; step time - T* in [{steps.min() - family.T_star:+.2e}, "
          f"{steps.max() - family.T_star:+.2e}] s")
    assert q_spread < 1e-7
    assert dq_spread < 5e-5
    assert q_off < 1e-5 and dq_off < 1e-4
    np.testing.assert_allclose(steps, family.T_star, rtol=0, atol=1e-5)


@pytest.mark.slow
def test_tracking_error_scales_as_dt_squared(walk, setup):
    """Zero-order hold compensated to second order: the tracking error scales as dt^2.

    Error ~3e-6 rad at 1 kHz, < 1e-6 at 4 kHz, ratio ~16 = 4^2. Measured: 2.94e-6 rad,
    1.84e-7 rad, ratio 16.0.
    """
    biped, family = setup
    fine = replace(DEFAULT, sim=replace(DEFAULT.sim, dt=2.5e-4))
    walk4k = steady_walk(6, "both", config=fine, biped=biped, family=family)
    assert walk4k.commanded_violation < 0.0 and walk4k.relaxed_ticks == 0
    # Compare over the same stretch of walking.
    err1k = float(np.max(tracking_error(walk.log, family)[walk.log.t <= walk4k.log.t[-1]]))
    ratio = err1k / walk4k.tracking_error
    print(f"\ntracking error: 1 kHz {walk.tracking_error:.3e} rad (20 steps), {err1k:.3e} (6 steps); "
          f"4 kHz {walk4k.tracking_error:.3e} rad (6 steps); ratio {ratio:.2f}")
    assert walk.tracking_error < 5e-6
    assert walk4k.tracking_error < 1e-6
    assert ratio >= 8.0


# -- pure tracking ----------------------------------------------------------------------------
def test_none_is_pure_tracking_through_a_push(setup):
    """'none' never moves p: p1 = p1*, p2_dot = 1, p_ddot = 0 every tick.

    Even through a push it recovers from (50 N; the paper's limit is 55 N).
    """
    biped, family = setup
    res = push_run(50.0, "none", biped=biped, family=family)
    c = res.log.controller
    assert res.recovered, res.reason
    assert np.max(res.log.push[:, 0]) == 50.0  # the push did act
    np.testing.assert_array_equal(c["ddp"], 0.0)
    np.testing.assert_array_equal(c["p"][:, 0], family.p1_star)
    np.testing.assert_array_equal(c["dp"][:, 0], 0.0)
    np.testing.assert_array_equal(c["dp"][:, 1], 1.0)
    np.testing.assert_array_equal(c["qp_status"], 0)  # no QP at all


def test_adaptation_saves_a_push_pure_tracking_cannot(setup):
    """200 N: 'none' breaks (11); 'both' recovers (the commanded verdict)."""
    biped, family = setup
    none = push_run(200.0, "none", biped=biped, family=family, keep_log=False)
    both = push_run(200.0, "both", biped=biped, family=family, keep_log=False)
    print(f"\n200 N: none -> {none.reason}; both -> {both.reason}")
    assert not none.recovered and none.commanded_violation > 0.0
    assert both.recovered, both.reason
    assert both.commanded_violation < 0.0


# -- coarse push sweep ------------------------------------------------------------------------
@pytest.mark.slow
def test_coarse_push_sweep_orders_the_strategies():
    """Coarse sweep (100 N grid, 25 N bisection, ~35 s): the paper's order of strategies.

    Measured [N]: none 75, p1 475, p2 550, both 1425 (paper: 55, 235, 450, 750).
    """
    cfg = Config(push=replace(DEFAULT.push, grid=100.0, resolution=25.0))
    res = push_sweep(config=cfg, lookahead=0)
    print("\nstrategy  max_N  first_failure_N  impulse_Ns  reason")
    for s, m in res.items():
        print(f"{s:8s} {m.max_push_N:6.0f} {m.first_failure_N:8.0f} {m.impulse_Ns:11.3f}  {m.failure_reason}")
    order = "p2 > p1" if res["p2"].max_push_N > res["p1"].max_push_N else "p1 >= p2"
    print(f"p1 vs p2: {order} (paper: p2 > p1)")
    for m in res.values():
        assert m.max_push_N < m.first_failure_N <= m.max_push_N + cfg.push.grid
        assert m.impulse_Ns == pytest.approx(m.max_push_N * DEFAULT.push.duration)
        assert all(t.recovered for t in m.trials if t.force <= m.max_push_N)
    assert res["none"].max_push_N < res["both"].max_push_N
    assert res["none"].max_push_N <= res["p1"].max_push_N
    assert res["none"].max_push_N <= res["p2"].max_push_N


# -- the 600 N push (figure 7) ----------------------------------------------------------------
def test_600N_push_is_recovered_by_a_faster_pace(push600, setup):
    """Paper: pace +40 %, step length +5 mm, back to nominal a step later.

    Measured: max pace 1.256 (+26 %), max p1 - p1* = +11.3 mm, nominal at the 2nd touchdown
    after the push.
    """
    _, family = setup
    res, log = push600, push600.log
    c = log.controller
    start, end = _push_window(family)
    assert res.recovered, res.reason
    assert res.commanded_violation < 0.0
    pace = c["dp"][:, 1]
    dp1 = c["p"][:, 0] - family.p1_star
    after = log.t >= start
    tds = [e.t for e in log.touchdowns() if e.t > end]
    # Nominal at the ticks following each touchdown after the push.
    nominal = (np.abs(dp1) < P1_TOL) & (np.abs(pace - 1.0) < PACE_TOL)
    first_nominal_td = next(k for k, t in enumerate(tds, 1) if nominal[log.t >= t].all())
    err = tracking_error(log, family)
    print(f"\n600 N: max pace {pace.max():.4f}, min pace {pace.min():.4f}, max |p1 - p1*| "
          f"{1e3 * np.max(np.abs(dp1)):.2f} mm (signed max {1e3 * dp1.max():+.2f} mm), nominal for good from "
          f"touchdown {first_nominal_td} after the push, max tracking error {err.max():.3e} rad, "
          f"physical (11) violation {res.physical_violation:.3g}")
    np.testing.assert_array_equal(pace[~after], 1.0)  # untouched before the push
    assert pace.max() > 1.05  # pushed forward, the walk speeds up
    assert pace.min() > 1.0 - PACE_TOL  # ... and never slows down
    assert np.max(np.abs(dp1)) < 0.02
    assert first_nominal_td <= 2
    assert abs(res.p1_final - family.p1_star) < P1_TOL and abs(res.pace_final - 1.0) < PACE_TOL


def test_push_runs_are_deterministic(push600, setup):
    biped, family = setup
    again = push_run(600.0, "both", biped=biped, family=family)
    assert np.array_equal(again.log.q1, push600.log.q1)
    assert np.array_equal(again.log.controller["p"], push600.log.controller["p"])
    assert again.reason == push600.reason


# -- the hole (figure 8) ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def holes(setup):
    biped, family = setup
    return {mode: hole_run(0.10, mode, biped=biped, family=family) for mode in ("reference", "instant")}


def _switch_step_error(h, family):
    log = h.log
    nxt = min(e.t for e in log.touchdowns() if e.t > h.switch_time + 1e-9)
    window = (log.t >= h.switch_time) & (log.t < nxt)
    return float(np.max(tracking_error(log, family)[window]))


@pytest.mark.slow
def test_hole_step_length_converges_smoothly(holes, setup):
    """The step length converges exponentially to its new reference with little tracking error.

    Measured: converges in 0.80 s, p1 ends 0.08 mm short of p1* + 0.10; tracking error 1.3e-5 rad
    during the step that adapts, 3.3e-3 rad between impacts (the tail of the impact mismatch at
    p1 != p1*, paper section 5.2), 1.3e-2 rad at impacts.
    """
    _, family = setup
    h = holes["reference"]
    switch_err = _switch_step_error(h, family)
    print(f"\nhole (reference): converged in {h.convergence_seconds:.3f} s, p1_final - target "
          f"{1e3 * (h.p1_final - h.p1_target):+.3f} mm, tracking error {h.tracking_error_rad}, "
          f"during the adapting step {switch_err:.2e} rad")
    assert h.fell is None
    assert h.violations == 0
    assert h.p1_target == pytest.approx(family.p1_star + 0.10)
    assert abs(h.p1_final - h.p1_target) < 2e-3
    assert np.isfinite(h.convergence_seconds) and 0.0 < h.convergence_seconds < 2.0
    assert f"{h.convergence_seconds:.2f}" == "0.80"  # the README's, to its last printed digit (compiled paths)
    p1 = h.log.controller["p"][:, 0]
    assert np.max(p1) < h.p1_target + 2e-3  # no overshoot past the tolerance
    # "Virtually no tracking error": the step that adapts p1 tracks at the ZOH level (~1e-5 rad).
    assert switch_err < 1e-4
    assert h.tracking_error_rad["between_impacts"] < 1e-2


@pytest.mark.slow
def test_instant_switch_tracks_much_worse(holes, setup):
    """Switching p1 itself at once tracks far worse than moving the reference of (16).

    Measured: instant 0.085 / 0.40 rad (between / at impacts) vs smooth 3.3e-3 / 1.3e-2 rad;
    in the switching step 0.40 rad vs 1.3e-5 rad.
    """
    _, family = setup
    smooth, instant = holes["reference"].tracking_error_rad, holes["instant"].tracking_error_rad
    s_sw, i_sw = _switch_step_error(holes["reference"], family), _switch_step_error(holes["instant"], family)
    print(f"\nhole instant: {instant}, switching step {i_sw:.3e} rad, converged in "
          f"{holes['instant'].convergence_seconds:.3f} s, violations {holes['instant'].violations}, "
          f"fell {holes['instant'].fell}")
    assert instant["between_impacts"] > 10 * smooth["between_impacts"]
    assert max(instant.values()) > 10 * max(smooth.values())
    assert i_sw > 1000 * s_sw


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    ({"strategy": "pid"}, "strategy"),
    ({"force": -1.0}, "force"),
    ({"force": float("nan")}, "force"),
    ({"force": float("inf")}, "force"),
    ({"duration": 0.0}, "duration"),
    ({"duration": -0.01}, "duration"),
    ({"duration": float("nan")}, "duration"),
    ({"duration": float("inf")}, "duration"),
    ({"phase": -0.1}, "phase"),
    ({"phase": 1.0}, "phase"),
    ({"phase": float("nan")}, "phase"),
    ({"direction": "up"}, "direction"),
])
def test_push_run_rejects_bad_input(kwargs, match, setup):
    biped, family = setup
    args = {"force": 100.0, "strategy": "both", "biped": biped, "family": family} | kwargs
    with pytest.raises(ParameterError, match=match):
        push_run(**args)


@pytest.mark.parametrize("kwargs, match", [
    ({"strategies": ["both", "pid"]}, "strategy"),
    ({"duration": 0.0}, "duration"),
    ({"phase": 1.5}, "phase"),
    ({"direction": "sideways"}, "direction"),
])
def test_push_sweep_rejects_bad_input(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        push_sweep(**kwargs)


@pytest.mark.parametrize("delta", [0.30, -0.15, float("nan"), float("inf")])
def test_hole_rejects_step_lengths_outside_the_family(delta, setup):
    biped, family = setup
    assert not 0.30 <= family.p1_star + 0.30 <= 0.65 and not 0.30 <= family.p1_star - 0.15 <= 0.65
    with pytest.raises(ParameterError, match="domain"):
        hole_run(delta, biped=biped, family=family)


def test_other_entry_points_reject_bad_input(setup):
    biped, family = setup
    with pytest.raises(ParameterError, match="strategy"):
        steady_walk(2, "pid", biped=biped, family=family)
    with pytest.raises(ParameterError, match="strategy"):
        hole_run(0.1, strategy="pid", biped=biped, family=family)
    with pytest.raises(ParameterError, match="mode"):
        hole_run(0.1, mode="teleport", biped=biped, family=family)
    with pytest.raises(ParameterError, match="n_steps"):
        steady_walk(0, "both", biped=biped, family=family)
