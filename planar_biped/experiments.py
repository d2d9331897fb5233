"""The paper's experiments (section 5), returning plain data.

* ``steady_walk``: the nominal walk, p1 = p1*, p2_dot = 1, from the preferred gait.
* ``push_run``: one push (DESIGN.md's protocol) and its verdict, recovered or not, and why.
* ``push_sweep``: the maximum recoverable push per strategy (scan on a grid, then bisect),
  its trials run through any ``concurrent.futures`` executor.
* ``hole_run``: the reference of (16) moves from p1* to p1* + delta at a step's start
  (section 5.2), or, for comparison, p1 itself is switched instantaneously.

Scripts print and plot; these functions only compute.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .config import DEFAULT, DEFAULT_FAMILY, DEFAULT_URDF, Config
from .control import STRATEGIES, AdaptiveController, check_strategy
from .errors import ParameterError
from .model import _STANCE_SIGN, Biped
from .simulate import Push, SimLog, Simulator, State

#: The paper's maximum recoverable pushes (section 5.1) [N].
PAPER_MAX_PUSH = {"none": 55.0, "p1": 235.0, "p2": 450.0, "both": 750.0}
#: Tolerance on "complies with (11)" for commanded torques/wrenches [N, N m]: round-off only.
COMPLIANCE_TOL = 1e-6


@lru_cache(maxsize=4)
def load_setup(urdf: str = str(DEFAULT_URDF), family_path: str = str(DEFAULT_FAMILY),
               config: Config = DEFAULT):
    """(biped, family) built once per process, for scripts and worker processes."""
    from .family import load_family

    biped = Biped(urdf, config.contact)
    return biped, load_family(family_path, biped, config.gait)


def tracking_error(log: SimLog, family) -> np.ndarray:
    """Per-tick tracking error max_i |q1_i - q1d_i(p)| [rad], p as the controller held it."""
    return np.max(np.abs(log.q1 - family.positions_along(log.controller["p"])), axis=1)


def commanded(log: SimLog) -> tuple[np.ndarray, np.ndarray]:
    """(wrench (n, 3), torques u (n, 5)) that the control law commanded at each tick."""
    rows = log.controller["commanded"]
    return rows[:, :3], rows[:, 3:] * _STANCE_SIGN


def commanded_violation(log: SimLog, biped: Biped) -> np.ndarray:
    """Per-tick worst violation of (11), no margin, by the commanded u and wrench [N or N m]."""
    wrench, u = commanded(log)
    G, g = biped.constraint_rows(0.0)
    return np.max(np.hstack([u, wrench]) @ G.T - g, axis=1)


def initial_state(family) -> State:
    """The preferred gait's initial state, left foot on the ground at x = 0."""
    q, dq = family.initial_state()
    return State("left", 0.0, q, dq)


@dataclass
class WalkResult:
    """A walk and what it measured.

    Attributes:
        log: the simulation log.
        touchdown_states: (q1, dq1) right after each impact.
        tracking_error: largest |q1 - q1d(p)| over the run [rad].
        commanded_violation: worst violation of (11) by the commanded u and wrench [N or N m].
        relaxed_ticks: ticks where the QP fell back to its least-violating solution.
    """

    log: SimLog
    touchdown_states: list[tuple[np.ndarray, np.ndarray]]
    tracking_error: float
    commanded_violation: float
    relaxed_ticks: int


def _simulate(biped, family, strategy, config: Config, duration, pushes=(), stop=None,
              on_touchdown: Callable | None = None, stop_on_fall: bool = False, qp_recorder: list | None = None
              ) -> tuple[SimLog, AdaptiveController, list]:
    controller = AdaptiveController(biped, family, strategy, config.control, config.sim.dt)
    controller.qp_recorder = qp_recorder
    touchdowns: list = []
    base_on_impact = controller.on_impact

    def on_impact(t, state, result):
        touchdowns.append((t, state.q1.copy(), state.dq1.copy()))
        base_on_impact(t, state, result)
        if on_touchdown is not None:
            on_touchdown(controller, len(touchdowns))

    controller.on_impact = on_impact
    sim = Simulator(biped, controller, pushes, config.sim)
    log = sim.run(initial_state(family), duration, stop_on_fall=stop_on_fall,
                  stop=(lambda t, n: stop(controller, t, n)) if stop else None)
    return log, controller, touchdowns


def steady_walk(n_steps: int = 20, strategy: str = "both", config: Config = DEFAULT,
                biped: Biped | None = None, family=None) -> WalkResult:
    """Walk ``n_steps`` steps of the preferred gait."""
    if not (isinstance(n_steps, int) and n_steps >= 1):
        raise ParameterError(f"n_steps must be a positive integer, got {n_steps!r}")
    check_strategy(strategy)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    duration = (n_steps + 0.5) * family.T_star
    log, _, touchdowns = _simulate(biped, family, strategy, config, duration,
                                   stop=lambda c, t, n: n >= n_steps)
    return WalkResult(log=log, touchdown_states=[(q, dq) for _, q, dq in touchdowns],
                      tracking_error=float(np.max(tracking_error(log, family))),
                      commanded_violation=float(np.max(commanded_violation(log, biped))),
                      relaxed_ticks=int(np.sum(log.controller["qp_status"] == 2)))


@dataclass
class PushResult:
    """Verdict of one push (DESIGN.md: "Recovered").

    Attributes:
        force: push magnitude [N]; impulse = force * duration [N s].
        strategy: the strategy used.
        recovered: the verdict.
        reason: why not, or 'recovered'.
        steps_after_push: touchdowns after the push ended.
        p1_final, pace_final: p1 [m] and p2_dot at the end.
        physical_violation: worst violation of (11) by the *simulated* wrench, push included.
        log: the simulation log.
    """

    force: float
    strategy: str
    direction: str
    recovered: bool
    reason: str
    steps_after_push: int
    p1_final: float
    pace_final: float
    commanded_violation: float
    physical_violation: float
    duration: float
    log: SimLog | None = field(default=None, repr=False)

    @property
    def impulse(self) -> float:
        return self.force * self.duration


def _check_number(name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a number, got {value!r}")


def _check_push_args(force, direction, phase, duration, strategy):
    check_strategy(strategy)
    for name, value in (("push force", force), ("push phase", phase), ("push duration", duration)):
        _check_number(name, value)
    if not (np.isfinite(force) and force >= 0):
        raise ParameterError(f"push force must be a finite non-negative number of newtons, got {force}")
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(f"push duration must be a positive number of seconds, got {duration}")
    if not (np.isfinite(phase) and 0.0 <= phase < 1.0):
        raise ParameterError(f"push phase must be in [0, 1), got {phase}")
    if direction not in ("forward", "backward"):
        raise ParameterError(f"push direction must be 'forward' or 'backward', got {direction!r}")


def push_run(force: float, strategy: str = "both", direction: str = "forward", phase: float | None = None,
             duration: float | None = None, config: Config = DEFAULT, biped: Biped | None = None,
             family=None, keep_log: bool = True, qp_recorder: list | None = None) -> PushResult:
    """One push during the 3rd step and DESIGN.md's verdict.

    Args:
        force: magnitude [N], horizontal, at the trunk's centre of mass.
        strategy: 'none', 'p1', 'p2' or 'both'.
        direction: 'forward' or 'backward'.
        phase: start of the push as a fraction of T* into the step (default 0.5).
        duration: push duration [s] (default 0.025).
        keep_log: keep the simulation log in the result.
        qp_recorder: a list to which every QP (x_ref, C, d) solved is appended.
    """
    proto = config.push
    phase = proto.phase if phase is None else phase
    duration = proto.duration if duration is None else duration
    _check_push_args(force, direction, phase, duration, strategy)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    T = family.T_star
    # Before the push the walk is nominal, so p2 = t - (start of the step) and the push
    # starting "when p2 = phase T* of step k" starts at t = (k - 1 + phase) T*.
    start = (proto.step - 1 + phase) * T
    sign = 1.0 if direction == "forward" else -1.0
    push = Push(force=float(force), start=start, duration=duration, direction=(sign, 0.0))
    monitor = _PushMonitor(biped, family.p1_star, proto, push.end)
    horizon = push.end + (proto.max_steps_after + 1) * 2.0 * T
    log, ctrl, _ = _simulate(biped, family, strategy, config, horizon, pushes=(push,), stop=monitor.stop,
                             on_touchdown=monitor.on_touchdown, stop_on_fall=True, qp_recorder=qp_recorder)
    reason = monitor.reason
    fell = log.fell()
    if reason is None and fell is not None:
        reason = f"{fell.kind} at t={fell.t:.3f} s: {fell.info.get('why', fell.info)}"
    if reason is None and not monitor.nominal(ctrl):
        reason = (f"not back to nominal after {monitor.steps_after} steps: p1 - p1* = "
                  f"{ctrl.p[0] - family.p1_star:+.4f} m, p2_dot = {ctrl.dp[1]:.3f}")
    G, g = biped.constraint_rows(0.0)
    physical = float(np.max(np.concatenate([log.u, log.wrench], axis=1) @ G.T - g))
    return PushResult(force=float(force), strategy=strategy, direction=direction, recovered=reason is None,
                      reason=reason or "recovered", steps_after_push=monitor.steps_after,
                      p1_final=float(ctrl.p[0]), pace_final=float(ctrl.dp[1]),
                      commanded_violation=float(np.max(commanded_violation(log, biped))),
                      physical_violation=physical, duration=duration, log=log if keep_log else None)


class _PushMonitor:
    """Ends a push run as DESIGN.md says: at the first failure, after two consecutive
    nominal touchdowns following the push, or ``max_steps_after`` steps after it."""

    def __init__(self, biped: Biped, p1_star: float, proto, push_end: float):
        self.p1_star, self.proto, self.push_end = p1_star, proto, push_end
        # (11) without margin, acting on the controller's commanded [lambda; u'].
        self._G, self._g = biped.constraint_rows_rnea(0.0)
        self.reason: str | None = None
        self.steps_after = 0
        self.streak = 0
        self.done = False

    def nominal(self, ctrl: AdaptiveController) -> bool:
        return (abs(ctrl.p[0] - self.p1_star) < self.proto.p1_tol
                and abs(ctrl.dp[1] - 1.0) < self.proto.pace_tol)

    def on_touchdown(self, ctrl: AdaptiveController, n: int) -> None:
        if ctrl._t_last <= self.push_end:
            return
        self.steps_after += 1
        self.streak = self.streak + 1 if self.nominal(ctrl) else 0
        self.done = self.streak >= 2 or self.steps_after >= self.proto.max_steps_after

    def stop(self, ctrl: AdaptiveController, t: float, n: int) -> bool:
        _, _, _, status, command = ctrl.info()
        worst = float(np.max(self._G @ command - self._g))
        if status == 2:
            self.reason = (f"QP (17) infeasible at t={t:.3f} s: the least-violating p_ddot breaks (11) "
                           f"by {max(worst, 0.0):.3g}")
        elif worst > COMPLIANCE_TOL:
            self.reason = f"commanded u/wrench violate (11) by {worst:.3g} at t={t:.3f} s"
        return self.done or self.reason is not None


# -- maximum recoverable push ----------------------------------------------------------------
@dataclass(frozen=True)
class TrialSpec:
    """One push trial, picklable so that any executor can run it."""

    force: float
    strategy: str
    direction: str
    phase: float
    duration: float
    config: Config
    urdf: str
    family_path: str


class Trial(NamedTuple):
    """One push trial's outcome.

    Attributes:
        force: push magnitude [N].
        recovered: DESIGN.md's verdict (on the commanded torques and wrench).
        reason: why not, or 'recovered'.
        physical_violation: worst violation of (11) by the simulated wrench, push included [N or N m].
    """

    force: float
    recovered: bool
    reason: str
    physical_violation: float


def run_trial(spec: TrialSpec) -> Trial:
    """Run one trial in this process (or a worker)."""
    biped, family = load_setup(spec.urdf, spec.family_path, spec.config)
    res = push_run(spec.force, spec.strategy, spec.direction, spec.phase, spec.duration, spec.config,
                   biped, family, keep_log=False)
    return Trial(res.force, res.recovered, res.reason, res.physical_violation)


@dataclass
class MaxPush:
    """Largest recoverable push of one strategy.

    Attributes:
        max_push_N: largest recovered force [N] (1 N resolution).
        impulse_Ns: the same as an impulse [N s].
        first_failure_N: smallest grid force that failed [N].
        failure_reason: why it failed.
        non_monotone: grid forces above the first failure that recover again.
        trials: every trial, in the order run.
    """

    strategy: str
    max_push_N: float
    impulse_Ns: float
    first_failure_N: float
    failure_reason: str
    non_monotone: list[float]
    trials: list[Trial]

    @property
    def physical_violation(self) -> float:
        """The physical check at the maximum push: how far the simulated wrench left (11)."""
        return next(t.physical_violation for t in self.trials if t.force == self.max_push_N)


def _search(config: Config, batch: int, lookahead: int):
    """The protocol as a coroutine: yields lists of forces, receives their verdicts."""
    proto = config.push
    grid = proto.grid
    trials: list = []
    last_ok, failed, reason = 0.0, None, ""
    k = 1
    while failed is None:
        forces = [grid * (k + i) for i in range(batch)]
        results = yield forces
        trials += results
        for trial in results:
            if failed is None:
                if trial.recovered:
                    last_ok = trial.force
                else:
                    failed, reason = trial.force, trial.reason
        k += batch
        if k * grid > 1e5:
            raise ParameterError("no failure below 100 kN: the push sweep cannot bracket the maximum")
    # Look past the first failure for recoveries (non-monotone behaviour).
    beyond = [failed + grid * (i + 1) for i in range(lookahead)]
    known = {t.force for t in trials}
    results = (yield [f for f in beyond if f not in known]) if any(f not in known for f in beyond) else []
    trials += results
    non_monotone = sorted(t.force for t in trials if t.recovered and t.force > failed)
    lo, hi = last_ok, failed
    while hi - lo > proto.resolution:
        mid = round(0.5 * (lo + hi), 6)
        (trial,) = yield [mid]
        trials.append(trial)
        if trial.recovered:
            lo = mid
        else:
            hi, reason = mid, trial.reason
    return lo, failed, reason, non_monotone, trials


def push_sweep(strategies: Iterable[str] = STRATEGIES, direction: str = "forward", phase: float | None = None,
               duration: float | None = None, executor: Executor | None = None, workers: int = 1,
               config: Config = DEFAULT, urdf: str | Path = DEFAULT_URDF, family_path: str | Path = DEFAULT_FAMILY,
               progress: Callable[[int], None] | None = None, lookahead: int = 2) -> dict[str, MaxPush]:
    """Maximum recoverable push per strategy, by DESIGN.md's protocol.

    Trials of all strategies are interleaved and submitted to ``executor`` (any
    ``concurrent.futures.Executor``, e.g. a process pool or a distributed one); with no
    executor they run here, one by one.

    Args:
        workers: how many grid forces each strategy's upward scan tries at once.
        progress: called with the number of trials finished, after each trial.
        lookahead: grid forces tried above the first failure to detect non-monotone results.
    """
    strategies = [check_strategy(s) for s in strategies]
    phase = config.push.phase if phase is None else phase
    duration = config.push.duration if duration is None else duration
    _check_push_args(0.0, direction, phase, duration, strategies[0] if strategies else "none")
    spec = TrialSpec(0.0, "none", direction, phase, duration, config, str(urdf), str(family_path))
    searches = {s: _search(config, max(1, workers), lookahead) for s in strategies}
    done: dict[str, MaxPush] = {}
    finished = 0

    def advance(s: str, results: list[Trial] | None) -> list[TrialSpec] | None:
        """Feed a strategy's search its verdicts; the next forces to try, or None when it is done."""
        try:
            forces = next(searches[s]) if results is None else searches[s].send(results)
        except StopIteration as stop:
            best, failed, reason, non_monotone, trials = stop.value
            done[s] = MaxPush(s, best, best * duration, failed, reason, non_monotone, trials)
            return None
        return [replace(spec, force=f, strategy=s) for f in forces]

    def report(n: int) -> None:
        nonlocal finished
        finished += n
        if progress is not None:
            progress(finished)

    if executor is None:
        for s in strategies:
            jobs = advance(s, None)
            while jobs is not None:
                results = [run_trial(j) for j in jobs]
                report(len(results))
                jobs = advance(s, results)
        return {s: done[s] for s in strategies}
    # Each strategy's next batch is submitted as soon as its previous one is back, so the
    # executor stays busy while the searches take different numbers of rounds.
    batches = {}
    for s in strategies:
        jobs = advance(s, None)
        if jobs is not None:
            batches[s] = [executor.submit(run_trial, j) for j in jobs]
    while batches:
        wait([f for fs in batches.values() for f in fs], return_when=FIRST_COMPLETED)
        for s in [s for s, fs in batches.items() if all(f.done() for f in fs)]:
            results = [f.result() for f in batches.pop(s)]
            report(len(results))
            jobs = advance(s, results)
            if jobs is not None:
                batches[s] = [executor.submit(run_trial, j) for j in jobs]
    return {s: done[s] for s in strategies}


# -- the hole ---------------------------------------------------------------------------------
@dataclass
class HoleResult:
    """Section 5.2: lengthen the step by ``delta`` at the start of a step.

    Attributes:
        p1_target: p1* + delta [m].
        p1_final: p1 at the end [m].
        convergence_seconds: from the switch until |p1 - target| < 2 mm for good [s] (nan if never).
        violations: ticks where the commanded u/wrench broke (11) or the QP was relaxed.
        tracking_error_rad: max |q1 - q1d| 'between_impacts' and 'at_impacts' (within
            ControlConfig.impact_window after a touchdown) [rad].
        fell: why it fell, or None.
    """

    mode: str
    delta: float
    p1_target: float
    p1_final: float
    convergence_seconds: float
    violations: int
    tracking_error_rad: dict[str, float]
    switch_time: float
    fell: str | None
    log: SimLog = field(repr=False)


def hole_run(delta: float = 0.10, mode: str = "reference", n_steps: int = 8, strategy: str = "both",
             config: Config = DEFAULT, biped: Biped | None = None, family=None) -> HoleResult:
    """Lengthen the step by ``delta`` [m] from the start of the 3rd step.

    Args:
        mode: 'reference' moves the reference of (16) (the paper's choice); 'instant'
            also switches p1 itself at once (the alternative the paper argues against).
    """
    if mode not in ("reference", "instant"):
        raise ParameterError(f"mode must be 'reference' or 'instant', got {mode!r}")
    _check_number("delta", delta)
    if not (isinstance(n_steps, int) and n_steps > config.push.step):
        raise ParameterError(f"n_steps must be an integer above {config.push.step}: the step lengthens "
                             f"from step {config.push.step} on, got {n_steps!r}")
    check_strategy(strategy)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    lo, hi = config.control.p1_domain
    target = family.p1_star + delta
    if not (np.isfinite(delta) and lo <= target <= hi):
        raise ParameterError(f"delta {delta} m takes p1 to {target:.3f} m, outside the family's domain "
                             f"[{lo}, {hi}] m")
    switch = config.push.step - 1
    switched: dict = {}

    def at_touchdown(ctrl: AdaptiveController, n: int) -> None:
        if n == switch:
            ctrl.set_reference(target)
            if mode == "instant":
                ctrl.set_p1(target)  # the switch the paper argues against (section 5.2)
            switched["t"] = ctrl._t_last

    log, ctrl, touchdowns = _simulate(biped, family, strategy, config, (n_steps + 0.5) * family.T_star * 1.5,
                                      stop=lambda c, t, n: n >= n_steps, on_touchdown=at_touchdown)
    c = log.controller
    t_switch = switched.get("t", float("nan"))
    p1 = c["p"][:, 0]
    off = np.abs(p1 - target) >= config.push.p1_tol
    after = log.t >= t_switch
    bad = np.nonzero(off & after)[0]
    converged = not off[-1]
    conv = float(log.t[bad[-1] + 1] - t_switch) if converged and len(bad) else (0.0 if converged else float("nan"))
    impact_times = np.array([t for t, _, _ in touchdowns])
    near = np.zeros(len(log.t), dtype=bool)
    for ti in impact_times:
        near |= (log.t >= ti) & (log.t < ti + config.control.impact_window)
    err = tracking_error(log, family)
    violations = int(np.sum((commanded_violation(log, biped) > COMPLIANCE_TOL) | (c["qp_status"] == 2)))
    fell = log.fell()
    return HoleResult(mode=mode, delta=delta, p1_target=target, p1_final=float(p1[-1]), convergence_seconds=conv,
                      violations=violations,
                      tracking_error_rad={"between_impacts": float(np.max(err[~near], initial=0.0)),
                                          "at_impacts": float(np.max(err[near], initial=0.0))},
                      switch_time=t_switch, fell=None if fell is None else f"{fell.kind}: {fell.info}", log=log)
