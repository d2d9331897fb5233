"""Measurement helpers behind ``scripts/bench.py`` (kept here so that they can be tested).

This machine's speed drifts by 2-3x from day to day, so the targets (``TARGETS``) are ratios
of timings taken in one run, against yardsticks measured in the same run: one ``pin.aba``
call from Python, the tick's own model and ProxSuite calls, MuJoCo on the same closed loop.
"""

from __future__ import annotations

import contextlib
import itertools
import platform
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit

from .config import DEFAULT, Config
from .control import AccelerationQP, AdaptiveController
from .experiments import initial_state, push_run
from .model.compiled import CompiledStance, crba_columns, frames, rnea

#: The targets of issue 12, as (key of the report, comparison, bound), all measured in one run:
#: a simulated millisecond in ``pin.aba`` calls, the built-in plant against MuJoCo on the same
#: closed loop, a tick that reaches ProxSuite against its model and ProxSuite calls, and the
#: nine gaits' regeneration [s].
TARGETS = (("sim_tick_in_aba", "<=", 15.0), ("realtime_vs_mujoco", ">=", 1.5), ("overhead_ratio", "<=", 1.5),
           ("gaits_seconds", "<", 10.0))
#: The fixed small robustness map that ``map_seconds`` times: pushes at a quarter and three
#: quarters of the step [-], forward [deg], under two adapting strategies, on 2 workers.
MAP_PHASES, MAP_DIRECTIONS, MAP_STRATEGIES, MAP_WORKERS = (0.25, 0.75), (0.0,), ("p1", "both"), 2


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
    """The QPs (17) solved during a real push run under 'both' with the settings ``config``."""
    recorded: list = []

    def recording_controller(biped, family, strategy: str, config: Config) -> AdaptiveController:
        ctrl = AdaptiveController(biped, family, strategy, config.control, config.sim.dt)
        ctrl.qp_recorder = recorded
        return ctrl

    push_run(force, "both", config=config, biped=biped, family=family, keep_log=False,
             controller_factory=recording_controller)
    return recorded


def time_qp(qps, repeat: int = 30) -> list[float]:
    """Microseconds of the median ``AccelerationQP.solve`` (ProxSuite warm-started, its checks), replaying QPs."""
    samples = []
    clock = time.perf_counter
    for _ in range(repeat):
        qp = AccelerationQP(len(qps[0][0]), len(qps[0][2]))
        each = []
        for x_ref, C, d in qps:
            start = clock()
            qp.solve(x_ref, C, d)
            each.append(clock() - start)
        samples.append(float(np.median(each)) * 1e6)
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
                # A degenerate active set (dependent rows) is never needed: a subset of it
                # with independent rows gives the same point.
                if np.linalg.matrix_rank(A) < k or np.linalg.cond(A @ A.T) > 1e12:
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
    """Microseconds per ``AdaptiveController.torque`` ('both') repeated at the gait's initial state (QP skipped).

    A micro-benchmark (the same tick again and again, warm caches); ``time_closed_loop``
    measures the ticks of real runs.
    """
    ctrl = AdaptiveController(biped, family, "both", config.control, config.sim.dt)
    state = initial_state(family)
    # Ticks at the same instant replay the same work without advancing p.
    return _micro(lambda: ctrl.torque(0.0, state), repeat, number)


def time_aba(biped, family, repeat: int = 30, number: int = 2000) -> list[float]:
    """Microseconds per ``pin.aba`` on the stance model's fixed-base twin, from Python: the machine's yardstick.

    At states along the preferred gait (biped7's five joints; G1's six, the slaved ankle included).
    """
    stance = biped.stance["left"]
    model, data = stance.fixed, stance.fixed_data
    states = []
    for q, dq in _walk_states(family):
        q6, v6 = stance.joints(stance.S[:5] @ q), stance.joints(stance.S[:5] @ dq)
        states.append((q6, v6, np.zeros(stance.nj)))
    cycle = itertools.cycle(states)

    def one():
        q, v, tau = next(cycle)
        pin.aba(model, data, q, v, tau)

    return _micro(one, repeat, number)


class _Timed:
    """Wraps a callable and records the wall time of each call [us]."""

    def __init__(self, fn: Callable):
        self.fn = fn
        self.us: list[float] = []

    def __call__(self, *args):
        start = time.perf_counter()
        out = self.fn(*args)
        self.us.append((time.perf_counter() - start) * 1e6)
        return out


def time_closed_loop(biped, family, config: Config = DEFAULT, steps: int = 20, force: float = 600.0) -> dict:
    """Per-call times in real closed-loop runs under 'both' on the built-in plant: a steady walk and a push.

    Calls are timed one by one (``time.perf_counter``, ~0.1 us of its own) inside the runs,
    with the caches as the loop leaves them: the controller's ``torque`` and the plant's
    ``step`` in the walk; in the push run, first which ticks reach ProxSuite and how long
    ``AccelerationQP.solve_proxsuite`` takes there, then, in the same (deterministic) run
    again without that timer, the ticks themselves.

    Args:
        biped: the robot.
        family: its family.
        config: the settings.
        steps: steps of the steady walk.
        force: the push [N] (the protocol's, under 'both').

    Returns:
        Lists of microseconds: 'tick_steady' (every tick of the walk: the QP is skipped
        exactly), 'plant_steady' (the walk's plant steps), 'tick_push' (the push run's ticks
        that reached ProxSuite), 'tick_push_skipped' (its other ticks), 'qp_loop' (those
        ProxSuite calls, with the retries and checks of ``solve_proxsuite``).
    """
    from .experiments import steady_walk
    from .sim.rigid import RigidPlant

    timers: dict[str, _Timed] = {}

    def controller(what: str):
        def build(biped, family, strategy, config):
            ctrl = AdaptiveController(biped, family, strategy, config.control, config.sim.dt)
            if what == "tick":
                timers["tick"] = ctrl.torque = _Timed(ctrl.torque)  # type: ignore[method-assign]
            else:
                assert ctrl.qp is not None
                qp = timers["qp"] = ctrl.qp.solve_proxsuite = _Timed(ctrl.qp.solve_proxsuite)  # type: ignore
                torque = ctrl.torque
                reached: list[bool] = []
                timers["reached"] = reached  # type: ignore[assignment]

                def flagged(t, state):
                    n = len(qp.us)
                    u = torque(t, state)
                    reached.append(len(qp.us) > n)
                    return u

                ctrl.torque = flagged  # type: ignore[method-assign]
            return ctrl
        return build

    plant = RigidPlant(biped, config.sim)
    plant_step = plant.step = _Timed(plant.step)  # type: ignore[method-assign]
    steady_walk(steps, "both", config=config, biped=biped, family=family, controller_factory=controller("tick"),
                plant=plant)
    out = {"tick_steady": timers["tick"].us, "plant_steady": plant_step.us}
    push_run(force, "both", config=config, biped=biped, family=family, keep_log=False,
             controller_factory=controller("qp"))
    push_run(force, "both", config=config, biped=biped, family=family, keep_log=False,
             controller_factory=controller("tick"))
    reached = np.asarray(timers["reached"], dtype=bool)
    ticks = np.asarray(timers["tick"].us)
    out["tick_push"] = ticks[reached].tolist()
    out["tick_push_skipped"] = ticks[~reached].tolist()
    out["qp_loop"] = timers["qp"].us
    return out


def reaching_proxsuite(qps) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The recorded QPs whose x_ref violates a row: those that reach ProxSuite."""
    return [(x, C, d) for x, C, d in qps if not np.all(C @ x <= d)]


class _TimedSolver:
    """A ProxSuite solver whose ``init``, ``update`` and ``solve`` calls are timed; everything else passes through."""

    def __init__(self, solver: Any):
        object.__setattr__(self, "_solver", solver)
        object.__setattr__(self, "seconds", 0.0)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._solver, name)

    def _timed(self, method: str, *args, **kwargs) -> Any:
        start = time.perf_counter()
        out = getattr(self._solver, method)(*args, **kwargs)
        object.__setattr__(self, "seconds", self.seconds + time.perf_counter() - start)
        return out

    def init(self, *args, **kwargs) -> Any:
        return self._timed("init", *args, **kwargs)

    def update(self, *args, **kwargs) -> Any:
        return self._timed("update", *args, **kwargs)

    def solve(self, *args, **kwargs) -> Any:
        return self._timed("solve", *args, **kwargs)


def time_qp_raw(qps, repeat: int = 30) -> list[float]:
    """Microseconds of the median QP inside ProxSuite's own ``init``/``update``/``solve`` calls, replaying recorded QPs.

    The QPs go through ``AccelerationQP.solve_proxsuite`` in order, as in the loop (warm
    starts, and the cold restart, merged rows or slack QP when a warm start stalls), and
    only the time spent inside ProxSuite's calls is counted: the denominator of the overhead
    ratio, so that everything around those calls counts as overhead.
    """
    n, m = len(qps[0][0]), len(qps[0][2])
    samples = []
    for _ in range(repeat):
        qp = AccelerationQP(n, m)
        solvers = qp.qp, qp.slack = _TimedSolver(qp.qp), _TimedSolver(qp.slack)
        each = []
        for x_ref, C, d in qps:
            before = sum(s.seconds for s in solvers)
            qp.solve_proxsuite(x_ref, C, d)
            each.append(sum(s.seconds for s in solvers) - before)
        # The median QP, as tick_us is the median tick: a few QPs whose warm start stalls
        # cost a hundred times the others, and would make a mean of either meaningless.
        samples.append(float(np.median(each)) * 1e6)
    return samples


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


def time_walk(biped, family, config: Config = DEFAULT, steps: int = 20, plant=None) -> tuple[float, float, int]:
    """(wall time [s], simulated time [s], ticks) of a steady walk under 'both' at ``config.sim.dt``.

    ``plant``: the engine (default: the built-in plant).
    """
    from .experiments import steady_walk

    start = time.perf_counter()
    walk = steady_walk(steps, "both", config=config, biped=biped, family=family, plant=plant)
    wall = time.perf_counter() - start
    return wall, float(walk.log.t[-1] + config.sim.dt), len(walk.log.t)


def time_plant_kernel(biped, family, repeat: int = 30, number: int = 2000) -> list[float]:
    """Microseconds per compiled plant call (``model.compiled.plant_step``), a whole hold interval, alone."""
    from .model.compiled import CompiledStance, plant_step

    k = CompiledStance(biped.stance["left"])
    states = itertools.cycle(_walk_states(family))
    u, hs, forces, push0 = np.zeros(5), np.array([DEFAULT.sim.dt]), np.zeros((1, 3)), np.zeros(3)

    def one():
        q, dq = next(states)
        plant_step(k.tree, k.geometry, k.meta, k.consts, k.ws, k.vecs, k.mats, q, dq, u, hs, forces, push0, True,
                   np.empty(5), np.empty(5), np.empty(3))

    return _micro(one, repeat, number)


# -- the model as the compiled tick calls it ------------------------------------------------------
@njit(cache=True)
def _model_loop(number, tree, geometry, consts, ws, nb, qs, vs, M, out):
    """``number`` evaluations of the stance model's crba and rnea(q, dq, 0) as ``tracking.tick`` makes them."""
    zero = np.zeros(vs.shape[1])
    for k in range(number):
        i = k % qs.shape[0]
        frames(tree, geometry, qs[i], ws)
        crba_columns(tree, geometry, nb, ws, M)
        rnea(tree, geometry, consts, ws, vs[i], zero, out)


def time_model_compiled(biped, family, repeat: int = 30, number: int = 20000) -> list[float]:
    """Microseconds per crba + rnea(q, dq, 0) on the stance model as the compiled tick makes them.

    Inside one compiled loop over states along the preferred gait (no call from Python per
    evaluation, as inside ``tracking.tick``).
    """
    stance = biped.stance["left"]
    k = CompiledStance(stance)
    qs, vs = [], []
    for q, dq in _walk_states(family):
        stance.set_state(q, dq)
        qs.append(stance.q.copy())
        vs.append(stance.v.copy())
    Q, V = np.array(qs), np.array(vs)
    M, out = np.zeros((k.nv, k.nv)), np.zeros(k.nv)
    _model_loop(1, k.tree, k.geometry, k.consts, k.ws, k.nb, Q, V, M, out)  # compiled (or loaded) once
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        _model_loop(number, k.tree, k.geometry, k.consts, k.ws, k.nb, Q, V, M, out)
        samples.append((time.perf_counter() - start) / number * 1e6)
    return samples


class _Patched:
    """Times every call of ``owner.name`` while active (a module's function or a class's method) [us]."""

    def __init__(self, owner: Any, name: str):
        self.owner, self.name = owner, name
        self.original = getattr(owner, name)
        self.seconds, self.calls = 0.0, 0

    def __enter__(self) -> _Patched:
        original, clock = self.original, time.perf_counter

        def timed(*args, **kwargs):
            start = clock()
            out = original(*args, **kwargs)
            self.seconds += clock() - start
            self.calls += 1
            return out

        setattr(self.owner, self.name, timed)
        return self

    def __exit__(self, *exc) -> None:
        setattr(self.owner, self.name, self.original)


def sim_tick_stages(biped, family, config: Config = DEFAULT, steps: int = 20) -> dict[str, float]:
    """Where a simulated millisecond goes: a steady walk ('both', built-in plant) with its stages timed.

    Every call of each stage is timed (``time.perf_counter`` around it, whose own cost,
    'timer_us', is in the totals once per timed call); the stages nest as the keys say.

    Returns:
        Microseconds per tick: 'total' (the walk's wall time, setup and analysis included),
        'controller' (``AdaptiveController.torque``) and of it 'controller_kernel'
        (``tracking.tick``), 'plant' (``RigidPlant.step``) and of it 'plant_kernel'
        (``model.compiled.plant_step``, touchdown location included), 'info' (the controller's
        ``info()``), 'loop' (the rest of ``sim.loop.simulate``: the periods' bookkeeping and
        checks, the log's rows, then its arrays), 'outside' (building the controller and
        plant, the walk's analysis); then 'ticks' and 'timer_us'.
    """
    from .control import controller as controller_module
    from .control import tracking
    from .experiments import closed_loop as closed_loop_module
    from .experiments import steady_walk
    from .sim import rigid as rigid_module

    steady_walk(1, "both", config=config, biped=biped, family=family)  # every kernel compiled or loaded
    probes = {"controller": (controller_module.AdaptiveController, "torque"),
              "controller_kernel": (tracking, "tick"),
              "plant": (rigid_module.RigidPlant, "step"),
              "plant_kernel": (rigid_module, "plant_step"),
              "info": (controller_module.AdaptiveController, "info"),
              "simulate": (closed_loop_module, "simulate")}
    with contextlib.ExitStack() as stack:
        timers = {key: stack.enter_context(_Patched(*where)) for key, where in probes.items()}
        start = time.perf_counter()
        walk = steady_walk(steps, "both", config=config, biped=biped, family=family)
        total = time.perf_counter() - start
    n = len(walk.log.t)
    probe = types.SimpleNamespace(noop=lambda: None)
    with _Patched(probe, "noop") as calibration:  # a timed no-op: the timer's own cost
        for _ in range(10000):
            probe.noop()
    us = {key: timer.seconds / n * 1e6 for key, timer in timers.items()}
    return {"total": total / n * 1e6, "controller": us["controller"], "controller_kernel": us["controller_kernel"],
            "plant": us["plant"], "plant_kernel": us["plant_kernel"], "info": us["info"],
            "loop": us["simulate"] - us["controller"] - us["plant"] - us["info"],
            "outside": (total - timers["simulate"].seconds) / n * 1e6, "ticks": n,
            "timer_us": calibration.seconds / calibration.calls * 1e6}


def time_map(config: Config = DEFAULT, robot: str | Path = "biped7", family_path: str | Path | None = None,
             workers: int = MAP_WORKERS) -> tuple[float, dict[str, float]]:
    """(wall time [s], each cell's maximum push [N]) of the fixed small robustness map (``MAP_PHASES`` ...)."""
    from .experiments.robustness import MapSettings, robustness_map

    settings = MapSettings(phases=MAP_PHASES, directions=MAP_DIRECTIONS, strategies=MAP_STRATEGIES, config=config,
                           robot=str(robot), family_path=None if family_path is None else str(family_path))
    start = time.perf_counter()
    result = robustness_map(settings, workers=workers)
    wall = time.perf_counter() - start
    return wall, {f"{c.strategy} phase {c.phase:g} at {c.direction_deg:g} deg": c.max_push_N
                  for c in result.cells.values()}


def family_position_change(new, old, n: int = 21) -> float:
    """Largest |q1d| difference [rad] between two families on a grid of their (common) domain and a step's time."""
    t = np.linspace(0.0, old.T_star, n)
    lo, hi = old.domain[0]
    return float(max(np.max(np.abs(new.positions(p1, t) - old.positions(p1, t))) for p1 in np.linspace(lo, hi, 5)))
