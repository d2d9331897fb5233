"""Measurement helpers behind ``scripts/bench.py`` (kept here so that they can be tested)."""

from __future__ import annotations

import itertools
import platform
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .config import DEFAULT, Config
from .control import AccelerationQP, AdaptiveController
from .experiments import initial_state, push_run


def time_calls(fn: Callable, number: int = 1):
    """(last result, wall seconds per call) of ``number`` calls of ``fn``."""
    start = time.perf_counter()
    for _ in range(number):
        out = fn()
    return out, (time.perf_counter() - start) / number


def _micro(fn: Callable, repeat: int, number: int) -> list[float]:
    fn()  # warm up
    return [time_calls(fn, number)[1] * 1e6 for _ in range(repeat)]


def _walk_states(family, n: int = 50):
    """States along the preferred gait, for realistic micro-benchmarks."""
    times = np.linspace(0.0, family.T_star, n)
    out = []
    for t in times:
        qd, J, _ = family.evaluate(np.array([family.p1_star, t]), np.array([0.0, 1.0]))
        out.append((qd, J @ np.array([0.0, 1.0])))
    return out


def time_model(biped, family, repeat: int = 30, number: int = 2000) -> tuple[list[float], list[float]]:
    """Microseconds per reduced-dynamics evaluation at states along the preferred gait.

    Returns:
        (the tick's path: ``crba`` + ``rnea`` on the stance model, which give (7)-(8) as
        affine maps of q1_ddot; the convenience API ``StanceModel.reduced_dynamics``,
        which also symmetrises and splits the matrices).
    """
    stance = biped.stance["left"]
    model, data = stance.floating, stance.data
    configurations = []
    for q, dq in _walk_states(family):
        stance.set_state(q, dq)
        configurations.append((stance.q.copy(), stance.v.copy()))
    zero = np.zeros(model.nv)
    rooted = itertools.cycle(configurations)
    states = itertools.cycle(_walk_states(family))

    def tick_path():
        q, v = next(rooted)
        pin.crba(model, data, q)
        pin.rnea(model, data, q, v, zero)

    def api():
        stance.reduced_dynamics(*next(states))

    return _micro(tick_path, repeat, number), _micro(api, repeat, number)


def record_push_qps(biped, family, force: float = 600.0,
                    config: Config = DEFAULT) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The QPs (17) solved during a real push run under 'both' (with the robot's ``config``)."""
    recorded: list = []

    def recording_controller(biped, family, strategy: str, config: Config) -> AdaptiveController:
        ctrl = AdaptiveController(biped, family, strategy, config.control, config.sim.dt)
        ctrl.qp_recorder = recorded
        return ctrl

    push_run(force, "both", config=config, biped=biped, family=family, keep_log=False,
             controller_factory=recording_controller)
    return recorded


def time_qp(qps, repeat: int = 30) -> list[float]:
    """Microseconds per warm-started ProxSuite update + solve, replaying recorded QPs in order."""
    samples = []
    for _ in range(repeat):
        qp = AccelerationQP(len(qps[0][0]), len(qps[0][2]))
        qp.solve(*qps[0])
        start = time.perf_counter()
        for x_ref, C, d in qps:
            qp.solve(x_ref, C, d)
        samples.append((time.perf_counter() - start) / len(qps) * 1e6)
    return samples


def exact_qp(x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """Solve min ||x - x_ref||^2 s.t. C x <= d by enumerating active sets: exact for n <= 2.

    Returns:
        The minimiser x, or None when the QP is infeasible.
    """
    n = len(x_ref)
    best = None
    for k in range(n + 1):
        for active in itertools.combinations(range(len(d)), k):
            rows = list(active)
            A = C[rows]
            if k:
                if np.linalg.matrix_rank(A) < k:
                    continue
                lam = np.linalg.solve(A @ A.T, A @ x_ref - d[rows])
                if np.any(lam < -1e-12):
                    continue
                x = x_ref - A.T @ lam
            else:
                x = x_ref.copy()
            if np.all(C @ x <= d + 1e-9 * (1.0 + np.abs(d))):
                cost = float(np.sum((x - x_ref) ** 2))
                if best is None or cost < best[0] - 1e-15:
                    best = (cost, x)
    return None if best is None else best[1]


def compare_qp_solvers(qps) -> dict[str, dict]:
    """Solve the same recorded QPs with ProxSuite, daqp (if installed) and the exact solver."""
    exact = [exact_qp(*qp) for qp in qps]
    keep = [i for i, x in enumerate(exact) if x is not None]
    rows: dict[str, dict] = {}

    def run(name, solve):
        times, errors = [], []
        for i in keep:
            start = time.perf_counter()
            x = solve(*qps[i])
            times.append((time.perf_counter() - start) * 1e6)
            errors.append(float(np.max(np.abs(x - exact[i]))))
        rows[name] = {"median_us": float(np.median(times)), "max_error": float(np.max(errors)),
                      "n": len(keep)}

    qp = AccelerationQP(len(qps[0][0]), len(qps[0][2]))
    run("proxsuite", lambda x_ref, C, d: qp.solve(x_ref, C, d).x)
    try:
        import daqp
    except ImportError:
        rows["daqp"] = {"skipped": "daqp is not installed (pip install daqp)"}
    else:
        def solve_daqp(x_ref, C, d):
            n = len(x_ref)
            return daqp.solve(np.eye(n), -x_ref, C, d, np.full(len(d), -1e30), np.zeros(len(d), dtype=np.int32))[0]

        run("daqp", solve_daqp)
    run("exact", lambda x_ref, C, d: exact_qp(x_ref, C, d))
    rows["exact"]["infeasible_skipped"] = len(qps) - len(keep)
    return rows


def time_controller_tick(biped, family, repeat: int = 30, number: int = 1000,
                         config: Config = DEFAULT) -> list[float]:
    """Microseconds per ``AdaptiveController.torque`` ('both'): family, model, QP, torques."""
    ctrl = AdaptiveController(biped, family, "both", config.control, config.sim.dt)
    state = initial_state(family)
    # Ticks at the same instant replay the same work without advancing p.
    return _micro(lambda: ctrl.torque(0.0, state), repeat, number)


def machine_description() -> dict:
    """Platform and CPU model (from /proc/cpuinfo where there is one), to record beside timings."""
    info = {"platform": platform.platform(), "processor": platform.processor() or platform.machine()}
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info
