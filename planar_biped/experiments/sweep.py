"""The maximum recoverable push per strategy (section 5.1), its trials run through any executor.

The search (``docs/protocols.md``): scan the force upward on a ``PushProtocol.grid`` grid to
the first failure, try ``lookahead`` grid forces beyond it (a recovery there is reported as
non-monotone), then bisect between the last success and the first failure to
``PushProtocol.resolution``. Trials are plain picklable ``TrialSpec`` objects, so any
``concurrent.futures.Executor`` (a process pool, a Dask client...) can run them.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import STRATEGIES, check_strategy
from ..errors import ParameterError
from ..model.biped import Biped
from ..reference.protocol import ReferenceFamily
from ..sim.loop import LoopState
from .closed_loop import check_engine, make_plant, walk_until
from .push import check_push_args, protocol_push, push_run
from .setup import load_setup

#: The paper's maximum recoverable pushes (section 5.1) [N].
PAPER_MAX_PUSH = {"none": 55.0, "p1": 235.0, "p2": 450.0, "both": 750.0}
#: Above this force the search gives up bracketing the maximum [N].
_FORCE_CEILING = 1e5


@dataclass(frozen=True)
class TrialSpec:
    """One push trial, picklable so that any executor can run it.

    Attributes:
        force: push magnitude [N].
        strategy: the controller's strategy.
        direction: 'forward', 'backward' or an angle from forward [deg].
        phase: start of the push as a fraction of T* into the step [-].
        duration: push duration [s].
        config: every setting (the robot's, ``Biped.configure``).
        robot, family_path: the robot (a built-in name, a description or a URDF) and its
            family file ('' for the robot's own), loaded once per worker.
        engine: the plant's name (``closed_loop.PLANTS``).
        verdict: 'commanded' or 'physical' (``verdict.VERDICTS``).
    """

    force: float
    strategy: str
    direction: str | float
    phase: float
    duration: float
    config: Config
    robot: str
    family_path: str
    engine: str = "rigid"
    verdict: str = "commanded"


class Trial(NamedTuple):
    """One push trial's outcome.

    Attributes:
        force: push magnitude [N].
        recovered: the verdict of the trial's spec (``docs/protocols.md``).
        reason: why not, or 'recovered'.
        physical_violation: worst violation of (11) by the simulated wrench, push included [N or N m].
        joint_limit_excursion: how far a simulated joint went past its URDF position limit [rad]
            (<= 0: every joint stayed inside its range).
        foot_tilt: largest |pitch| of the stance foot [rad] (NaN on the rigid plant).
        slip: largest |slide| of the stance foot [m] (NaN on the rigid plant).
    """

    force: float
    recovered: bool
    reason: str
    physical_violation: float
    joint_limit_excursion: float = float("-inf")
    foot_tilt: float = float("nan")
    slip: float = float("nan")


def run_trial(spec: TrialSpec) -> Trial:
    """Run one trial in this process (or a worker).

    The walk up to the push is the same for every force and direction, so it is simulated
    once per process and setting (``walk_to_push``) and each trial resumes from it; the
    result is the one a run from rest gives.
    """
    biped, family = load_setup(spec.robot, spec.family_path or None, spec.config)
    start = walk_to_push(spec.robot, spec.family_path, spec.config, spec.engine, spec.strategy, spec.phase)
    return trial_from(spec, biped, family, start)


def trial_from(spec: TrialSpec, biped: Biped, family: ReferenceFamily, start: LoopState) -> Trial:
    """The trial ``spec`` on ``biped`` and ``family``, resumed from the saved walk ``start``."""
    res = push_run(spec.force, spec.strategy, spec.direction, spec.phase, spec.duration, spec.config,
                   biped, family, keep_log=False, plant=make_plant(spec.engine, biped, spec.config), start=start,
                   verdict=spec.verdict)
    return Trial(res.force, res.recovered, res.reason, res.physical_violation, res.joint_limit_excursion,
                 res.foot_tilt, res.slip)


@lru_cache(maxsize=64)
def walk_to_push(robot: str, family_path: str, config: Config, engine: str, strategy: str, phase: float) -> LoopState:
    """The nominal walk saved where the protocol's push at ``phase`` starts (cached per process)."""
    biped, family = load_setup(robot, family_path or None, config)
    t = protocol_push(0.0, family.T_star, "forward", phase, None, config).start
    return walk_until(biped, family, strategy, config, t, plant=make_plant(engine, biped, config))


@dataclass
class MaxPush:
    """Largest recoverable push of one strategy.

    Attributes:
        strategy: the strategy.
        max_push_N: largest recovered force [N] (``PushProtocol.resolution``).
        impulse_Ns: the same as an impulse [N s].
        first_failure_N: smallest grid force that failed [N].
        failure_reason: why it failed.
        non_monotone: grid forces above the first failure that recover again [N].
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
    def at_max(self) -> Trial | None:
        """The trial at the maximum push (None when even the first grid force failed)."""
        return next((t for t in self.trials if t.force == self.max_push_N), None)

    @property
    def physical_violation(self) -> float:
        """The physical check at the maximum push: how far the simulated wrench left (11) (NaN without one)."""
        return float("nan") if self.at_max is None else self.at_max.physical_violation

    @property
    def foot_tilt(self) -> float:
        """The stance foot's largest |pitch| at the maximum push [rad] (NaN on the rigid plant)."""
        return float("nan") if self.at_max is None else self.at_max.foot_tilt

    @property
    def slip(self) -> float:
        """The stance foot's largest slide at the maximum push [m] (NaN on the rigid plant)."""
        return float("nan") if self.at_max is None else self.at_max.slip

    @property
    def joint_limit_excursion(self) -> float:
        """At the maximum push, how far a simulated joint went past its URDF range [rad] (<= 0: inside)."""
        return next(t.joint_limit_excursion for t in self.trials if t.force == self.max_push_N)


#: The search as a coroutine: yields lists of forces [N], receives their trials, returns
#: (max recovered, first failure, its reason, non-monotone forces, every trial).
Search = Generator[list[float], list[Trial], tuple[float, float, str, list[float], list[Trial]]]


def max_push_search(config: Config, batch: int, lookahead: int, seed: float | None = None) -> Search:
    """The maximum-push protocol as a coroutine, independent of how the trials are run.

    With ``seed``, a force [N] expected near the maximum (a neighbouring cell's maximum in a
    robustness map), the first round tries at once every grid force up to the seed's grid
    bracket and ``lookahead`` beyond it; if none fails, the scan goes on in rounds of
    ``batch``, 2 ``batch``, 4 ``batch``... grid forces (without a seed: ``batch`` each
    round). Every grid force below the first failure is still tried, so the grid bracket,
    the bisection and the maximum are the unseeded scan's whatever the seed, also where the
    response is not monotone (a failure below recoveries is never skipped). The seed saves
    rounds, not trials: one round of grid forces when the maximum has not risen above the
    seed's bracket, a few more when it has, instead of one per grid force, at the cost of
    the grid forces it overshoots.

    Args:
        config: its ``push`` protocol gives the force grid and the bisection resolution [N].
        batch: grid forces tried per round of the upward scan.
        lookahead: grid forces tried above the first failure.
        seed: where the maximum is expected [N] (None: no expectation).

    Raises:
        ParameterError: no failure below 100 kN, or a negative or non-finite seed.
    """
    proto = config.push
    grid = proto.grid
    first, growth = batch, 1
    if seed is not None:
        if not (np.isfinite(seed) and seed >= 0):
            raise ParameterError(f"the search's seed must be a finite non-negative force [N], got {seed}")
        # The seed's grid bracket ends at the first grid force above it.
        first, growth = max(batch, int(np.floor(seed / grid)) + 1 + lookahead), 2
    trials: list[Trial] = []
    last_ok, failed, reason = 0.0, None, ""
    k, size, step = 1, first, batch
    while failed is None:
        if (k + size - 1) * grid > _FORCE_CEILING:
            raise ParameterError("no failure below 100 kN: the push sweep cannot bracket the maximum")
        forces = [grid * (k + i) for i in range(size)]
        results = yield forces
        trials += results
        for trial in results:
            if failed is None:
                if trial.recovered:
                    last_ok = trial.force
                else:
                    failed, reason = trial.force, trial.reason
        k, size, step = k + size, step, step * growth
    # Look past the first failure for recoveries (non-monotone behaviour).
    known = {t.force for t in trials}
    beyond = [f for f in (failed + grid * (i + 1) for i in range(lookahead)) if f not in known]
    if beyond:
        trials += yield beyond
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


class _Searches:
    """The searches of several strategies, each turned into trial specs and ``MaxPush`` results."""

    def __init__(self, strategies: list[str], spec: TrialSpec, config: Config, batch: int, lookahead: int):
        self.spec = spec
        self.searches = {s: max_push_search(config, batch, lookahead) for s in strategies}
        self.done: dict[str, MaxPush] = {}

    def advance(self, s: str, results: list[Trial] | None) -> list[TrialSpec] | None:
        """Feed strategy ``s``'s search its trials; the next specs to run, or None when it is done."""
        try:
            forces = next(self.searches[s]) if results is None else self.searches[s].send(results)
        except StopIteration as stop:
            best, failed, reason, non_monotone, trials = stop.value
            self.done[s] = MaxPush(s, best, best * self.spec.duration, failed, reason, non_monotone, trials)
            return None
        return [replace(self.spec, force=f, strategy=s) for f in forces]


def push_sweep(strategies: Iterable[str] = STRATEGIES, direction: str | float = "forward",
               phase: float | None = None, duration: float | None = None, executor: Executor | None = None,
               workers: int = 1, config: Config = DEFAULT, robot: str | Path = "biped7",
               family_path: str | Path | None = None, progress: Callable[[int], None] | None = None,
               lookahead: int = 2, engine: str = "rigid", verdict: str = "commanded") -> dict[str, MaxPush]:
    """Maximum recoverable push per strategy, by the protocol of ``docs/protocols.md``.

    Trials of all strategies are interleaved and submitted to ``executor`` (any
    ``concurrent.futures.Executor``, e.g. a process pool or a distributed one); with no
    executor they run here, one by one.

    Args:
        strategies: the strategies to search, each of ``control.STRATEGIES``.
        direction: 'forward', 'backward', or an angle from forward [deg] in the x-z plane.
        phase: start of the push as a fraction of T* into the step (``PushProtocol.phase``).
        duration: push duration [s] (``PushProtocol.duration``).
        executor: runs the trials (None: here, one by one).
        workers: how many grid forces each strategy's upward scan tries at once.
        config: gains, step size and the push protocol (the robot's, ``Biped.configure``).
        robot: the robot each trial loads: a built-in name, a description (.toml) or a URDF.
        family_path: the reference family file each trial loads (default: the robot's own).
        progress: called with the number of trials finished, after each batch.
        lookahead: grid forces tried above the first failure to detect non-monotone results.
        engine: the plant (``closed_loop.PLANTS``).
        verdict: 'commanded' (the paper's) or 'physical' (``verdict.VERDICTS``).

    Returns:
        The ``MaxPush`` result of each strategy.

    Raises:
        ParameterError: an unknown strategy, engine or verdict, or a non-physical push.
    """
    strategies = [check_strategy(s) for s in strategies]
    phase = config.push.phase if phase is None else phase
    duration = config.push.duration if duration is None else duration
    check_push_args(0.0, direction, phase, duration, strategies[0] if strategies else "none", verdict)
    check_engine(engine)
    spec = TrialSpec(0.0, "none", direction, phase, duration, config, str(robot),
                     "" if family_path is None else str(family_path), engine, verdict)
    searches = _Searches(strategies, spec, config, max(1, workers), lookahead)
    finished = 0

    def report(n: int) -> None:
        nonlocal finished
        finished += n
        if progress is not None:
            progress(finished)

    if executor is None:
        _run_here(searches, strategies, report)
    else:
        _run_on(executor, searches, strategies, report)
    return {s: searches.done[s] for s in strategies}


def _run_here(searches: _Searches, strategies: list[str], report: Callable[[int], None]) -> None:
    for s in strategies:
        jobs = searches.advance(s, None)
        while jobs is not None:
            results = [run_trial(j) for j in jobs]
            report(len(results))
            jobs = searches.advance(s, results)


def _run_on(executor: Executor, searches: _Searches, strategies: list[str], report: Callable[[int], None]) -> None:
    # Each strategy's next batch is submitted as soon as its previous one is back, so the
    # executor stays busy while the searches take different numbers of rounds.
    batches: dict[str, list[Future]] = {}
    for s in strategies:
        jobs = searches.advance(s, None)
        if jobs is not None:
            batches[s] = [executor.submit(run_trial, j) for j in jobs]
    while batches:
        wait([f for fs in batches.values() for f in fs], return_when=FIRST_COMPLETED)
        for s in [s for s, fs in batches.items() if all(f.done() for f in fs)]:
            results = [f.result() for f in batches.pop(s)]
            report(len(results))
            jobs = searches.advance(s, results)
            if jobs is not None:
                batches[s] = [executor.submit(run_trial, j) for j in jobs]
