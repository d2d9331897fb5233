"""The robustness map: the maximum recoverable push over phase x direction x strategy.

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
  (``executors.cluster_executor``); the cells do not depend on which;
* every finished cell is written at once to the map file, atomically (a temporary file,
  then ``os.replace``), so an interrupted or killed run leaves a valid file, and
  ``resume=True`` continues it, re-running only the unfinished cells;
* a local worker process that dies takes its pool down (``BrokenProcessPool``): the pool is
  rebuilt and the trials in flight are run again, up to ``MAX_WORKER_DEATHS`` times each
  (Dask re-runs a dead worker's tasks elsewhere by itself);
* a trial that raises is reported with its parameters and the error
  (``RobustnessMap.errors``); its cell is left out and the rest of the map goes on.

The executors and the trial runner are in ``executors``; random pushes, far outside the
protocol's, in ``random_pushes``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

from ..config import DEFAULT, Config
from ..control.controller import STRATEGIES, check_strategy
from ..errors import ParameterError
from ..model.spec import load_spec
from .closed_loop import PLANTS
from .executors import TrialError, TrialRunner, family_file, file_sha256, write_atomic
from .push import DIRECTIONS, check_push_args, normalise_angle
from .sweep import PAPER_MAX_PUSH, Search, Trial, TrialSpec, max_push_search, run_trial
from .verdict import check_verdict

#: Phases of the default map: 10, evenly spaced in [0, 1) [-].
MAP_PHASES = tuple(k / 10 for k in range(10))
#: Directions of the default map: forward and backward [deg].
MAP_DIRECTIONS = (0.0, 180.0)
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


# -- the map file ---------------------------------------------------------------------------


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


# -- a Dask cluster -------------------------------------------------------------------------
