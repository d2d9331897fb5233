"""Random pushes: any force, phase, direction and duration, each run checked to end in a verdict.

``random_specs`` draws pushes far outside the protocol's (``config.RandomPushes``: force,
phase, direction angle, duration, strategy), ``random_pushes`` runs them through the same
executors as the robustness map (``executors``), and the report counts how they ended, per
verdict and reason. Every run must end in a verdict: no exception, no NaN in its log
(``nan_fields``).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import STRATEGIES, check_strategy
from ..errors import ParameterError
from .closed_loop import make_plant
from .executors import TrialError, TrialRunner, family_file
from .push import PushResult, push_run
from .setup import load_setup
from .sweep import TrialSpec, walk_to_push
from .verdict import check_verdict


def reason_kind(reason: str) -> str:
    """The kind of a verdict's reason, without its numbers: 'recovered', 'QP (17) infeasible', 'fall'...

    Reasons read "<kind> at t=...", "<kind> by ...", "<kind> after ..." or "<kind>: ...".
    """
    cuts = [i for i in (reason.find(sep) for sep in (" at t=", " by ", " after ", ":")) if i > 0]
    return reason[:min(cuts)] if cuts else reason


def random_specs(n: int, seed: int, strategies: Sequence[str] = STRATEGIES, engine: str = "rigid",
                 config: Config = DEFAULT, robot: str = "biped7", family_path: str | Path | None = None,
                 verdict: str = "commanded") -> list[TrialSpec]:
    """``n`` pushes drawn as ``config.random`` says, the same for the same ``seed``.

    Push i is the same for every ``n`` > i (each push draws its five numbers in turn).

    Raises:
        ParameterError: a negative ``n``, no strategy or an unknown one.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ParameterError(f"the number of random pushes must be a non-negative integer, got {n!r}")
    strategies = [check_strategy(s) for s in strategies]
    if not strategies:
        raise ParameterError("random pushes need at least one strategy")
    check_verdict(verdict)
    family = family_file(robot, family_path)
    proto = config.random
    rng = np.random.default_rng(seed)
    specs = []
    for _ in range(n):
        force = float(rng.uniform(0.0, proto.max_force))
        phase = float(rng.uniform(0.0, 1.0))
        angle = float(rng.uniform(-180.0, 180.0))
        duration = float(rng.uniform(proto.min_duration, proto.max_duration))
        strategy = strategies[int(rng.integers(len(strategies)))]
        specs.append(TrialSpec(force, strategy, angle, phase, duration, config, robot, family, engine, verdict))
    return specs


class RandomOutcome(NamedTuple):
    """How one random push ended.

    Attributes:
        recovered: the verdict.
        reason: why not, or 'recovered'.
        nan_fields: the log's entries that hold a NaN or an infinity (empty: none).
    """

    recovered: bool
    reason: str
    nan_fields: tuple[str, ...]


def nan_fields(result: PushResult) -> tuple[str, ...]:
    """The entries of a push run's log and summary that are not finite.

    Every per-tick array, the controller's logged values, every number in the events, and
    the result's own numbers. The CoP is checked where it is defined, f_n > 0 (it is NaN
    by definition where the foot carries no load).
    """
    log = result.log
    if log is None:
        raise ParameterError("nan_fields needs a push run that kept its log (keep_log=True)")
    arrays: dict[str, Any] = {"t": log.t, "x_sole": log.x_sole, "q1": log.q1, "dq1": log.dq1, "u": log.u,
                              "wrench": log.wrench, "push": log.push, "cop": log.cop[log.wrench[:, 1] > 0],
                              "final": np.concatenate([[log.final.x_sole], log.final.q1, log.final.dq1])}
    arrays.update({f"controller.{k}": v for k, v in log.controller.items()})
    for e in log.events:
        arrays.update({f"events.{e.kind}.{k}": v for k, v in e.info.items()} | {f"events.{e.kind}.t": e.t})
    arrays.update({name: getattr(result, name) for name in ("p1_final", "pace_final", "commanded_violation",
                                                            "physical_violation")})
    bad = []
    for name, value in arrays.items():
        a = np.asarray(value)
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            bad.append(name)
    return tuple(sorted(set(bad)))


def random_trial(spec: TrialSpec) -> RandomOutcome:
    """Run one random push with its log kept, in this process (or a worker), and check the log for NaN.

    Every push of the protocol's step starts after the step's start, so each trial resumes
    from the nominal walk saved there (``walk_to_push`` at phase 0, once per process and
    strategy); the result is the one a run from rest gives.
    """
    biped, family = load_setup(spec.robot, spec.family_path or None, spec.config)
    start = walk_to_push(spec.robot, spec.family_path, spec.config, spec.engine, spec.strategy, 0.0)
    res = push_run(spec.force, spec.strategy, spec.direction, spec.phase, spec.duration, spec.config, biped, family,
                   keep_log=True, plant=make_plant(spec.engine, biped, spec.config), start=start,
                   verdict=spec.verdict)
    return RandomOutcome(res.recovered, res.reason, nan_fields(res))


@dataclass
class RandomReport:
    """How random pushes ended.

    Attributes:
        seed: the generator's seed.
        verdict: how they were judged (``verdict.VERDICTS``).
        specs: every push.
        outcomes: how each ended (None: it raised, see ``errors``).
        errors: the pushes whose trial raised.
        worker_restarts: how many times a dead local worker pool was rebuilt.
        wall_seconds: wall time [s].
    """

    seed: int
    verdict: str
    specs: list[TrialSpec]
    outcomes: list[RandomOutcome | None]
    errors: list[TrialError]
    worker_restarts: int = 0
    wall_seconds: float = 0.0

    @property
    def nan_trials(self) -> list[int]:
        """Indices of the pushes whose log holds a NaN or an infinity."""
        return [i for i, o in enumerate(self.outcomes) if o is not None and o.nan_fields]

    def verdicts(self) -> dict[str, dict[str, int]]:
        """{verdict: {reason kind: number of pushes}} (``reason_kind``; 'recovered' among them)."""
        kinds = Counter(reason_kind(o.reason) for o in self.outcomes if o is not None)
        return {self.verdict: dict(sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])))}

    def to_json(self) -> dict[str, Any]:
        """The report, with ``trials``, ``exceptions``, ``nan_trials`` and ``verdicts`` (counts)."""
        by_strategy: dict[str, Counter] = {}
        for spec, o in zip(self.specs, self.outcomes, strict=True):
            if o is not None:
                by_strategy.setdefault(spec.strategy, Counter())[reason_kind(o.reason)] += 1
        return {"trials": len(self.specs), "seed": self.seed, "exceptions": len(self.errors),
                "nan_trials": len(self.nan_trials), "verdicts": self.verdicts(),
                "by_strategy": {s: dict(c) for s, c in sorted(by_strategy.items())},
                "errors": [e.to_json() for e in self.errors],
                "nan": [{"force_N": self.specs[i].force, "strategy": self.specs[i].strategy,
                         "direction_deg": self.specs[i].direction, "phase": self.specs[i].phase,
                         "duration_s": self.specs[i].duration, "fields": list(o.nan_fields)}
                        for i in self.nan_trials if (o := self.outcomes[i]) is not None],
                "worker_restarts": self.worker_restarts, "wall_seconds": self.wall_seconds}


def random_pushes(specs: Sequence[TrialSpec], seed: int, verdict: str = "commanded", workers: int = 1,
                  executor: Executor | None = None, progress: Callable[[int], None] | None = None,
                  trial: Callable[[TrialSpec], RandomOutcome] = random_trial) -> RandomReport:
    """Run random pushes (``random_specs``) and report how each ended.

    Args:
        specs: the pushes.
        seed: the seed they were drawn with (recorded in the report).
        verdict: how they are judged (``verdict.VERDICTS``).
        workers: local worker processes when ``executor`` is None (1: run here).
        executor: runs the trials instead (e.g. ``cluster_executor``'s).
        progress: called with the number of pushes finished.
        trial: runs one push (picklable by reference; default ``random_trial``).

    Raises:
        ParameterError: an unknown verdict.
    """
    check_verdict(verdict)
    if any(spec.verdict != verdict for spec in specs):
        raise ParameterError(f"the random pushes were drawn for another verdict than {verdict!r} (random_specs)")
    started = time.perf_counter()
    report = RandomReport(seed, verdict, list(specs), [None] * len(specs), [])
    runner = TrialRunner(trial, workers, executor)
    try:
        for i, spec in enumerate(report.specs):
            runner.submit(i, spec)
        finished = 0
        while runner.pending:
            for i, spec, outcome in runner.collect():
                finished += 1
                if isinstance(outcome, BaseException):
                    report.errors.append(TrialError.of(spec, outcome, spec.force))
                else:
                    report.outcomes[i] = outcome
            if progress is not None:
                progress(finished)
    finally:
        runner.close()
    report.worker_restarts = runner.restarts
    report.wall_seconds = time.perf_counter() - started
    return report
