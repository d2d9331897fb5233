"""The robustness map: the maximum recoverable push over phase x direction x strategy, and random pushes.

The paper reports one maximum push per strategy (a forward push at mid-step, section 5.1).
``robustness_map`` runs that search (``sweep.max_push_search``, the same 25 N grid and 1 N
bisection) for every cell of a grid of push phases in the step, push directions in the
x-z plane and strategies, for one engine, verdict, push duration and robot.

What keeps it cheap:

* every trial resumes from the nominal walk saved where its push starts, simulated once
  per process, strategy and phase (``sweep.walk_to_push``), not from rest;
* along each (direction, strategy) line the cell at the protocol's phase (or the phase
  nearest it) is searched first, exactly as ``push_sweep`` does, and every other cell's
  search is seeded with its neighbour's maximum (the neighbour towards that cell): its
  first round asks at once for every grid force up to the neighbour's bracket, then rounds
  of 1, 2, 4... grid forces if the maximum has risen. A cell then takes a few rounds of
  trials instead of one per grid force, which is what lets many workers share a map. It
  still tries every grid force below its own first failure (the maximum can jump between
  neighbouring phases, and the response need not be monotone: at phase 0.4, forward,
  under p1, 350-400 N fail while 475-600 N recover), so each cell is exactly the
  unseeded search's. The seeds follow a fixed plan, so a map comes out the same however
  its cells are scheduled, interrupted and resumed.

What keeps it safe (``docs/protocols.md``, "The robustness map"):

* trials are picklable ``TrialSpec`` objects run through a ``concurrent.futures.Executor``:
  this process (one worker), a local process pool, or a Dask cluster
  (``cluster_executor``); the cells do not depend on which;
* every finished cell is written at once to the map file, atomically (a temporary file,
  then ``os.replace``), so an interrupted or killed run leaves a valid file, and
  ``resume=True`` continues it, re-running only the unfinished cells;
* a local worker process that dies takes its pool down (``BrokenProcessPool``): the pool is
  rebuilt and the trials in flight are run again, up to ``MAX_WORKER_DEATHS`` times each
  (Dask re-runs a dead worker's tasks elsewhere by itself);
* a trial that raises is reported with its parameters and the error
  (``RobustnessMap.errors``); its cell is left out and the rest of the map goes on.

``random_pushes`` draws pushes far outside the protocol's (``config.RandomPushes``) and
checks that every run ends in a verdict, with no exception and no NaN in its log.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import signal
import threading
import time
import traceback
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple
from urllib.parse import urlsplit

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import STRATEGIES, check_strategy
from ..errors import ParameterError
from ..model.spec import load_spec
from .closed_loop import PLANTS, make_plant
from .push import DIRECTIONS, PushResult, check_push_args, direction_angle, push_run
from .setup import load_setup
from .sweep import PAPER_MAX_PUSH, Search, Trial, TrialSpec, max_push_search, run_trial, walk_to_push
from .verdict import check_verdict

#: Phases of the default map: 10, evenly spaced in [0, 1) [-].
MAP_PHASES = tuple(k / 10 for k in range(10))
#: Directions of the default map: forward and backward [deg].
MAP_DIRECTIONS = (0.0, 180.0)
#: A trial whose worker process died this many times is reported as an error instead of being
#: run again (Dask's default ``distributed.scheduler.allowed-failures`` is the same).
MAX_WORKER_DEATHS = 3
#: How often a local worker checks that the map's process is still there [s].
WATCH_PERIOD = 1.0
#: How long to wait for a Dask scheduler to answer [s].
CONNECT_TIMEOUT = 30.0
#: The map file's format name and version.
MAP_FORMAT = "planar_biped robustness map"
MAP_VERSION = 1

#: A cell of the map: (phase [-], direction [deg], strategy).
CellKey = tuple[float, float, str]


def phase_grid(n: int) -> tuple[float, ...]:
    """``n`` phases evenly spaced in [0, 1), each exactly k / n (so 0.5 is one of them when n is even).

    Raises:
        ParameterError: ``n`` < 1.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"the number of phases must be a positive integer, got {n!r}")
    return tuple(k / n for k in range(n))


def normalise_angle(direction: str | float) -> float:
    """A direction ('forward', 'backward' or an angle from forward [deg]) as an angle in (-180, 180] [deg].

    Raises:
        ParameterError: an unknown name or a non-finite angle.
    """
    angle = direction_angle(direction)
    angle = float(np.fmod(angle, 360.0))
    if angle > 180.0:
        angle -= 360.0
    elif angle <= -180.0:
        angle += 360.0
    return angle + 0.0  # -0.0 -> 0.0


def family_file(robot: str, family_path: str | Path | None) -> str:
    """The family file of a map's trials: ``family_path``, or the robot's own (``RobotSpec.family_path``)."""
    return str(family_path) if family_path else str(load_spec(robot).family_path)


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 of a file's bytes, or None if it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


@dataclass(frozen=True)
class MapSettings:
    """What a robustness map is made of: its cells, and what every trial of it shares.

    Attributes:
        phases: push starts, as fractions of T* into the protocol's step, each in [0, 1) [-].
        directions: push directions, angles from forward in the x-z plane [deg]; given as
            names or angles, kept in (-180, 180] (forward 0, backward 180, upward 90).
        strategies: each of ``control.STRATEGIES``.
        duration: push duration [s] (None: ``PushProtocol.duration``).
        engine: the plant (``closed_loop.PLANTS``).
        verdict: how a trial is judged (``verdict.VERDICTS``).
        config: every setting, the push protocol's grid and resolution included (the
            robot's: ``Biped.configure``).
        robot: the robot every trial loads (a built-in name, a description or a URDF).
        family_path: its reference family ('' or None: the robot's own).
        lookahead: grid forces tried above each cell's first failure (non-monotone recoveries).
        seeded: seed each cell's search with its neighbour's maximum (False: every cell
            asks for one grid force a round, as ``push_sweep`` does); the cells are the same.

    Raises:
        ParameterError: an empty or out-of-range list, a repeated cell, an unknown strategy,
            engine or verdict, or a non-physical push duration.
    """

    phases: tuple[float, ...] = MAP_PHASES
    directions: tuple[float, ...] = MAP_DIRECTIONS
    strategies: tuple[str, ...] = STRATEGIES
    duration: float | None = None
    engine: str = "rigid"
    verdict: str = "commanded"
    config: Config = DEFAULT
    robot: str = "biped7"
    family_path: str | None = None
    lookahead: int = 2
    seeded: bool = True

    def __post_init__(self) -> None:
        phases = tuple(sorted(float(p) for p in self.phases))
        directions = tuple(normalise_angle(d) for d in self.directions)
        strategies = tuple(check_strategy(s) for s in self.strategies)
        for name, values in (("phases", phases), ("directions", directions), ("strategies", strategies)):
            if not values:
                raise ParameterError(f"a robustness map needs at least one of its {name}")
            if len(set(values)) != len(values):
                raise ParameterError(f"the map's {name} repeat a value: {', '.join(map(str, values))}")
        duration = self.config.push.duration if self.duration is None else self.duration
        for phase in phases:
            check_push_args(0.0, 0.0, phase, duration, strategies[0])
        if self.engine not in PLANTS:
            raise ParameterError(f"unknown engine {self.engine!r}: choose one of {', '.join(PLANTS)}")
        check_verdict(self.verdict)
        if isinstance(self.lookahead, bool) or not isinstance(self.lookahead, int) or self.lookahead < 0:
            raise ParameterError(f"lookahead must be a non-negative integer, got {self.lookahead!r}")
        for name, value in (("phases", phases), ("directions", directions), ("strategies", strategies),
                            ("duration", float(duration)), ("robot", str(self.robot)),
                            ("family_path", family_file(str(self.robot), self.family_path))):
            object.__setattr__(self, name, value)

    @property
    def push_duration(self) -> float:
        """The push duration [s] (the field, resolved against the protocol's default)."""
        assert self.duration is not None  # resolved in __post_init__
        return self.duration

    def cells(self) -> list[CellKey]:
        """Every cell, by direction, then strategy, then phase (the map file's order)."""
        return [(p, d, s) for d in self.directions for s in self.strategies for p in self.phases]

    def root_phase(self) -> float:
        """The phase scanned from the bottom of the grid: the protocol's, or the nearest to it (the lower on a tie)."""
        target = self.config.push.phase
        return min(self.phases, key=lambda p: (abs(p - target), p))

    def seeds(self) -> dict[CellKey, CellKey | None]:
        """Each cell's seeding neighbour: the next phase towards the root phase, on the same line (None: the root)."""
        i0 = self.phases.index(self.root_phase())
        plan: dict[CellKey, CellKey | None] = {}
        for p, d, s in self.cells():
            i = self.phases.index(p)
            neighbour = None if i == i0 or not self.seeded else self.phases[i + 1 if i < i0 else i - 1]
            plan[(p, d, s)] = None if neighbour is None else (neighbour, d, s)
        return plan

    def spec(self, cell: CellKey, force: float) -> TrialSpec:
        """The trial of ``force`` [N] in ``cell``."""
        phase, angle, strategy = cell
        # The named directions are the ones push_sweep uses: the same specs, the same trials.
        names = {a: n for n, a in DIRECTIONS.items()}
        direction: str | float = names.get(angle, angle)
        return TrialSpec(force, strategy, direction, phase, self.push_duration, self.config, self.robot,
                         str(self.family_path), self.engine, self.verdict)

    @cached_property
    def record(self) -> dict[str, Any]:
        """The settings as JSON values, the robot files' SHA-256 included: a resumed map must match them."""
        return _json_values({
            "phases": self.phases, "directions_deg": self.directions, "strategies": self.strategies,
            "duration_s": self.push_duration, "engine": self.engine, "verdict": self.verdict,
            "config": asdict(self.config), "robot": self.robot,
            "urdf_sha256": file_sha256(load_spec(self.robot).urdf),
            "family_path": self.family_path, "family_sha256": file_sha256(str(self.family_path)),
            "lookahead": self.lookahead, "seeded": self.seeded,
        })


def _json_values(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists), for comparisons with a file's."""
    return json.loads(json.dumps(value))


@dataclass
class CellResult:
    """The maximum recoverable push of one cell.

    Attributes:
        phase: push start, as a fraction of T* into the step [-].
        direction_deg: push direction from forward [deg].
        strategy: the strategy.
        max_push_N: largest recovered force [N] (to ``PushProtocol.resolution``).
        impulse_Ns: the same as an impulse, force x duration [N s].
        first_failure_N: the grid force that bracketed it from above [N].
        failure_reason: why the smallest failing force tried failed.
        non_monotone_N: forces above the first failure that recovered [N].
        seed_N: the neighbour's maximum this cell's search was seeded with [N] (None: not seeded).
        trials: every trial of the cell's search, in the order run.
    """

    phase: float
    direction_deg: float
    strategy: str
    max_push_N: float
    impulse_Ns: float
    first_failure_N: float
    failure_reason: str
    non_monotone_N: list[float]
    seed_N: float | None
    trials: list[Trial] = field(repr=False)

    @property
    def key(self) -> CellKey:
        """(phase, direction_deg, strategy)."""
        return (self.phase, self.direction_deg, self.strategy)

    @property
    def physical_violation_at_max(self) -> float | None:
        """How far the simulated wrench left (11) at the maximum push [N or N m] (None: 0 N, no trial)."""
        return next((t.physical_violation for t in self.trials if t.force == self.max_push_N), None)

    def to_json(self) -> dict[str, Any]:
        """The cell as JSON values; ``trials`` is their number, ``trial_log`` the trials themselves."""
        return {"phase": self.phase, "direction_deg": self.direction_deg, "strategy": self.strategy,
                "max_push_N": self.max_push_N, "impulse_Ns": self.impulse_Ns,
                "first_failure_N": self.first_failure_N, "failure_reason": self.failure_reason,
                "non_monotone_N": self.non_monotone_N, "seed_N": self.seed_N,
                "physical_violation_at_max": self.physical_violation_at_max, "trials": len(self.trials),
                "trial_log": [{k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                               for k, v in t._asdict().items()} for t in self.trials]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CellResult:
        """The cell ``to_json`` wrote."""
        return cls(float(data["phase"]), float(data["direction_deg"]), str(data["strategy"]),
                   float(data["max_push_N"]), float(data["impulse_Ns"]), float(data["first_failure_N"]),
                   str(data["failure_reason"]), [float(f) for f in data["non_monotone_N"]],
                   None if data["seed_N"] is None else float(data["seed_N"]),
                   [_trial(t) for t in data["trial_log"]])


def _trial(data: dict[str, Any]) -> Trial:
    """A trial as ``CellResult.to_json`` wrote it (null for a number the engine does not measure)."""
    values: dict[str, Any] = {k: float("nan") if v is None else v for k, v in data.items()}
    return Trial(**values)


@dataclass
class TrialError:
    """A trial (or a cell's search) that raised instead of giving a verdict.

    Attributes:
        phase: push start, as a fraction of T* into the step [-].
        direction_deg: push direction from forward [deg].
        strategy: the strategy.
        force_N: the push force [N] (None: the search itself raised).
        duration_s: push duration [s].
        error: the exception's type and message.
        traceback: where it was raised (the worker's traceback when it has one).
    """

    phase: float
    direction_deg: float
    strategy: str
    force_N: float | None
    duration_s: float
    error: str
    traceback: str = field(repr=False)

    @classmethod
    def of(cls, spec: TrialSpec, exc: BaseException, force: float | None = None) -> TrialError:
        """The error ``exc`` of the trial ``spec`` (``force`` None: of its search)."""
        return cls(spec.phase, normalise_angle(spec.direction), spec.strategy, force, spec.duration,
                   f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc)))

    def to_json(self) -> dict[str, Any]:
        """The error as JSON values."""
        return asdict(self)


class WorkerDied(RuntimeError):
    """A trial's worker process died ``MAX_WORKER_DEATHS`` times while it ran."""


@dataclass
class RobustnessMap:
    """A robustness map, finished or not.

    Attributes:
        settings: what it is a map of.
        cells: the finished cells, by (phase, direction_deg, strategy).
        errors: the trials that raised (their cells are not in ``cells``).
        trials_run: trial results received, over every session of the map (interrupted
            cells' trials and re-runs after a worker died included).
        worker_restarts: how many times a dead local worker pool was rebuilt.
        wall_seconds: wall time over every session [s].
        complete: every cell is finished.
    """

    settings: MapSettings
    cells: dict[CellKey, CellResult]
    errors: list[TrialError]
    trials_run: int = 0
    worker_restarts: int = 0
    wall_seconds: float = 0.0
    complete: bool = False

    @property
    def trials(self) -> int:
        """Trials the finished cells' searches took (the same for an interrupted and resumed map)."""
        return sum(len(c.trials) for c in self.cells.values())

    def cell(self, phase: float, direction: str | float, strategy: str) -> CellResult:
        """The cell at ``phase``, ``direction`` (a name or an angle [deg]) and ``strategy``.

        Raises:
            ParameterError: no such finished cell.
        """
        key = (float(phase), normalise_angle(direction), strategy)
        if key not in self.cells:
            raise ParameterError(f"the map has no finished cell at phase {phase}, direction {direction}, {strategy}")
        return self.cells[key]

    def to_json(self) -> dict[str, Any]:
        """The map file's document (``docs/protocols.md``)."""
        order = {k: i for i, k in enumerate(self.settings.cells())}
        cells = sorted(self.cells.values(), key=lambda c: order[c.key])
        return {"format": MAP_FORMAT, "version": MAP_VERSION, "complete": self.complete,
                "settings": self.settings.record, "paper_max_push_N": PAPER_MAX_PUSH,
                "cells": [c.to_json() for c in cells], "errors": [e.to_json() for e in self.errors],
                "trials": self.trials, "trials_run": self.trials_run, "worker_restarts": self.worker_restarts,
                "wall_seconds": self.wall_seconds}


# -- executors ------------------------------------------------------------------------------
class SerialExecutor(Executor):
    """Runs each call at once, in this process: the executor of a one-worker map."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Call ``fn(*args, **kwargs)`` now; the returned future holds its result or its exception."""
        future: Future = Future()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # reported through the future, as any executor does
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future


def local_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` fresh local worker processes, which end when this process does, however it ends.

    They are started by a fork server, not forked from this process, which may run threads
    (a progress bar, a broken pool's manager) when a pool is rebuilt. Each watches this
    process (``exit_with``), so that a ``kill -9`` of the map leaves no worker behind.
    """
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("forkserver"),
                               initializer=exit_with, initargs=(os.getpid(),))


def exit_with(pid: int) -> None:
    """In a worker process: exit as soon as process ``pid`` (the map's) is gone, checked every ``WATCH_PERIOD``."""
    def watch() -> None:
        while True:
            time.sleep(WATCH_PERIOD)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:  # the pid now belongs to another user's process: ours is gone
                break
        os.kill(os.getpid(), signal.SIGKILL)  # nobody is left to receive this worker's trials

    threading.Thread(target=watch, name="exit-with-the-map", daemon=True).start()


class _Pending(NamedTuple):
    tag: Any
    spec: TrialSpec
    deaths: int


class TrialRunner:
    """Submits trials to an executor and hands back their outcomes, re-running those a dead worker lost.

    With ``executor`` None it owns its executor: this process for one worker, else a local
    pool (``local_pool``) that it rebuilds when a worker process dies, running the trials
    that were in flight again (each at most ``MAX_WORKER_DEATHS`` times). A given executor
    (a Dask client's, say) is used as it is.

    Args:
        trial: the function that runs one ``TrialSpec`` (picklable by reference).
        workers: local worker processes when ``executor`` is None.
        executor: any ``concurrent.futures.Executor``.
    """

    def __init__(self, trial: Callable[[TrialSpec], Any], workers: int = 1, executor: Executor | None = None):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError(f"workers must be a positive integer, got {workers!r}")
        self.trial, self.workers, self.owned = trial, workers, executor is None
        self.executor: Executor = executor if executor is not None else self._new()
        self.pending: dict[Future, _Pending] = {}
        self.restarts = 0

    def _new(self) -> Executor:
        return SerialExecutor() if self.workers == 1 else local_pool(self.workers)

    def submit(self, tag: Any, spec: TrialSpec, deaths: int = 0) -> None:
        """Run ``spec``; its outcome comes back from ``collect`` with ``tag``."""
        try:
            future = self.executor.submit(self.trial, spec)
        except BrokenExecutor:
            if not self.owned:
                raise
            self._rebuild()
            future = self.executor.submit(self.trial, spec)
        self.pending[future] = _Pending(tag, spec, deaths)

    def collect(self) -> list[tuple[Any, TrialSpec, Any]]:
        """Wait for at least one trial; (tag, spec, its result or the exception it raised) of each finished."""
        if not self.pending:
            return []
        done, _ = wait(list(self.pending), return_when=FIRST_COMPLETED)
        out, lost = [], []
        for future in done:
            job = self.pending.pop(future)
            exc = future.exception()
            if isinstance(exc, KeyboardInterrupt):  # a worker was interrupted with us: stop
                raise exc
            if isinstance(exc, BrokenExecutor) and self.owned:
                lost.append(job)
            else:
                out.append((job.tag, job.spec, future.result() if exc is None else exc))
        if lost:
            # The whole pool is gone: whatever it had not finished is lost with it.
            for future, job in list(self.pending.items()):
                if future.done() and future.exception() is None:
                    out.append((job.tag, job.spec, future.result()))
                else:
                    lost.append(job)
            self.pending.clear()
            self._rebuild()
            for job in lost:
                if job.deaths + 1 >= MAX_WORKER_DEATHS:
                    out.append((job.tag, job.spec, WorkerDied(
                        f"a worker process died {job.deaths + 1} times while running this trial")))
                else:
                    self.submit(job.tag, job.spec, job.deaths + 1)
        return out

    def _rebuild(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()
        self.restarts += 1

    def cancel(self) -> None:
        """Cancel every trial not started yet (those running finish, their outcomes dropped)."""
        for future in self.pending:
            future.cancel()
        self.pending.clear()

    def close(self) -> None:
        """Cancel what is queued and, if the executor is ours, shut it down."""
        self.cancel()
        if self.owned:
            self.executor.shutdown(wait=True, cancel_futures=True)


# -- the map file ---------------------------------------------------------------------------
def write_atomic(path: str | Path, text: str) -> None:
    """Replace ``path``'s content by ``text`` in one step: a reader (or a crash) sees the old file or the new one.

    The text goes to a temporary file in the same directory, is flushed to disk, then
    renamed over ``path`` (``os.replace``, atomic on POSIX and Windows).
    """
    path = Path(path)
    # An ordinary exclusive create (not mkstemp's 0600), so the file gets the umask's permissions.
    tmp = path.resolve().parent / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp"
    try:
        with open(tmp, "x", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise


def save_map(result: RobustnessMap, path: str | Path) -> None:
    """Write the map file (atomically, ``write_atomic``)."""
    write_atomic(path, json.dumps(result.to_json(), indent=1) + "\n")


def load_map(path: str | Path, settings: MapSettings) -> RobustnessMap:
    """The map in ``path``, to be continued with ``settings``: its finished cells; its errors are dropped (re-run).

    Raises:
        ParameterError: the file is not a robustness map, or was made with other settings.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot resume {path}: not a readable robustness map ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != MAP_FORMAT or doc.get("version") != MAP_VERSION:
        raise ParameterError(f"cannot resume {path}: not a {MAP_FORMAT} (version {MAP_VERSION}) file")
    ours, theirs = settings.record, doc.get("settings", {})
    differ = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
    if differ:
        raise ParameterError(f"cannot resume {path}: it was made with other settings ({', '.join(differ)} differ); "
                             "give the same options, or another output file")
    cells = {c.key: c for c in map(CellResult.from_json, doc["cells"])}
    return RobustnessMap(settings, cells, [], int(doc["trials_run"]), int(doc["worker_restarts"]),
                         float(doc["wall_seconds"]))


# -- the map --------------------------------------------------------------------------------
@dataclass
class _Search:
    """A cell's search in progress: the coroutine and the slots of the batch it asked for."""

    seed: float | None
    search: Search
    specs: list[TrialSpec] = field(default_factory=list)
    results: list[Trial | None] = field(default_factory=list)


class MapProgress(NamedTuple):
    """Where a map stands, for progress reports.

    Attributes:
        cells_done: finished cells (errors included).
        cells: cells in the map.
        trials_run: trial results received in this session.
    """

    cells_done: int
    cells: int
    trials_run: int


def robustness_map(settings: MapSettings | None = None, workers: int = 1, executor: Executor | None = None,
                   out: str | Path | None = None, resume: bool = False, overwrite: bool = False,
                   progress: Callable[[MapProgress], None] | None = None,
                   trial: Callable[[TrialSpec], Trial] = run_trial,
                   root_seeds: Mapping[CellKey, float] | None = None) -> RobustnessMap:
    """The maximum recoverable push of every cell of ``settings`` (the module's docstring says how).

    Args:
        settings: phases, directions, strategies, engine, verdict, duration, robot (default: the default map).
        workers: local worker processes when ``executor`` is None (1: run here).
        executor: runs the trials instead (e.g. ``cluster_executor``'s).
        out: the map file, rewritten atomically after every finished cell (None: none).
        resume: continue the map in ``out`` (made with the same settings): its finished cells
            are kept, the others run; a missing file starts a new map.
        overwrite: replace an existing ``out`` by a new map (otherwise that is an error).
        progress: called after every finished cell and every batch of trials.
        trial: runs one trial (picklable by reference; default ``sweep.run_trial``).
        root_seeds: forces [N] expected near the maxima of the cells searched first (those with no
            neighbour to seed them, ``MapSettings.seeds``), e.g. the same cell's maximum under
            nearby settings. Like a neighbour's seed, one changes the rounds of a search, not
            its cell: a single cell's search can then ask for many grid forces at once.

    Returns:
        The map; ``complete`` unless some trials raised (``errors``).

    Raises:
        ParameterError: bad settings, or ``out`` exists and neither ``resume`` nor
            ``overwrite`` is set, or it cannot be resumed with these settings.
    """
    settings = settings or MapSettings()
    started = time.perf_counter()
    result = RobustnessMap(settings, {}, [])
    if out is not None and Path(out).exists():
        if resume:
            result = load_map(out, settings)
        elif not overwrite:
            raise ParameterError(f"{out} already holds a map: resume it or overwrite it (--resume, --overwrite)")
    before, trials_before, restarts_before = result.wall_seconds, result.trials_run, result.worker_restarts
    seeds = settings.seeds()
    waiting = [k for k in settings.cells() if k not in result.cells]
    errored: set[CellKey] = set()
    running: dict[CellKey, _Search] = {}
    runner = TrialRunner(trial, workers, executor)
    received = 0

    def save() -> None:
        result.wall_seconds = before + time.perf_counter() - started
        result.trials_run = trials_before + received
        result.worker_restarts = restarts_before + runner.restarts
        if out is not None:
            save_map(result, out)

    def report() -> None:
        if progress is not None:
            progress(MapProgress(len(result.cells) + len(errored), len(seeds), received))

    def fail(key: CellKey, error: TrialError) -> None:
        result.errors.append(error)
        errored.add(key)
        running.pop(key, None)
        save()

    def advance(key: CellKey, job: _Search, results: list[Trial] | None) -> None:
        """Feed a search its batch; submit the next, or record the finished cell."""
        try:
            forces = next(job.search) if results is None else job.search.send(results)
        except StopIteration as stop:
            best, failed, reason, non_monotone, trials = stop.value
            del running[key]
            result.cells[key] = CellResult(key[0], key[1], key[2], best, best * settings.push_duration, failed,
                                           reason, non_monotone, job.seed, trials)
            save()
            return
        except Exception as exc:  # the search itself gave up (no failure below 100 kN): report it, go on
            fail(key, TrialError.of(settings.spec(key, 0.0), exc))
            return
        job.specs = [settings.spec(key, f) for f in forces]
        job.results = [None] * len(forces)
        for slot, spec in enumerate(job.specs):
            runner.submit((key, slot), spec)

    try:
        while waiting or running:
            for key in list(waiting):
                neighbour = seeds[key]
                if neighbour is None or neighbour in result.cells or neighbour in errored:
                    waiting.remove(key)
                    if neighbour is None:
                        seed = None if root_seeds is None else root_seeds.get(key)
                    else:
                        seed = result.cells[neighbour].max_push_N if neighbour in result.cells else None
                    running[key] = job = _Search(seed, max_push_search(settings.config, 1, settings.lookahead, seed))
                    advance(key, job, None)
            for (key, slot), spec, outcome in runner.collect():
                received += 1
                search = running.get(key)
                if search is None:  # its cell has failed already
                    continue
                if isinstance(outcome, BaseException):
                    fail(key, TrialError.of(spec, outcome, spec.force))
                    continue
                search.results[slot] = outcome
                if all(r is not None for r in search.results):
                    advance(key, search, [r for r in search.results if r is not None])
            report()
        result.complete = not errored
    finally:
        runner.close()
        save()
    return result


# -- random pushes --------------------------------------------------------------------------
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


# -- a Dask cluster -------------------------------------------------------------------------
def check_scheduler_address(address: str) -> str:
    """``address`` if it reads tcp://HOST:PORT.

    Raises:
        ParameterError: another form.
    """
    parts = urlsplit(address)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "tcp" or not parts.hostname or port is None or parts.path not in ("", "/"):
        raise ParameterError(f"a scheduler address reads tcp://HOST:PORT, got {address!r}")
    return address


def worker_identity(robot: str, family_path: str) -> dict[str, Any]:
    """What a worker would run the trials with: the package's version and the robot files' SHA-256."""
    import planar_biped

    spec = load_spec(robot)
    return {"version": planar_biped.__version__, "urdf_sha256": file_sha256(spec.urdf),
            "description_sha256": None if spec.source is None else file_sha256(spec.source),
            "family_sha256": file_sha256(family_file(robot, family_path))}


@contextmanager
def cluster_executor(address: str, robot: str = "biped7",
                     family_path: str | Path | None = None) -> Iterator[Executor]:
    """An executor that runs trials on the Dask cluster whose scheduler is at ``address`` (tcp://HOST:PORT).

    Before any trial, every connected worker is checked: one thread per worker process (the
    robot's models are per process, not per thread), and the same package version and
    robot files as here, at the same paths (the trials name them by path).

    Raises:
        ParameterError: a bad address, no worker, or a worker that cannot run the trials.
        OSError: the scheduler does not answer within ``CONNECT_TIMEOUT``.
    """
    from distributed import Client

    check_scheduler_address(address)
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except OSError as exc:
        raise OSError(f"no Dask scheduler answers at {address} ({exc}): start one (dask scheduler), "
                      "or check the address") from None
    try:
        threads = client.nthreads()
        if not threads:
            raise ParameterError(f"no worker is connected to the scheduler at {address}: start some "
                                 f"(dask worker {address} --nthreads 1)")
        many = sorted(w for w, n in threads.items() if n != 1)
        if many:
            raise ParameterError(f"worker {many[0]} runs {threads[many[0]]} threads: trials share the robot's "
                                 "models within a process, so start workers with --nthreads 1")
        family = family_file(robot, family_path)
        here = worker_identity(robot, family)
        for worker, identity in sorted(client.run(worker_identity, robot, family).items()):
            differ = [k for k in here if identity.get(k) != here[k]]
            if differ:
                raise ParameterError(f"worker {worker} cannot run these trials: its {', '.join(differ)} differ "
                                     f"({identity}); install the same planar_biped, with the robot "
                                     f"{robot} and its family {family} at the same paths, on every worker")
        executor = client.get_executor()
        try:
            yield executor
        finally:
            executor.shutdown(wait=False)
    finally:
        client.close()
