"""Fitting the gains to the paper's maximum pushes, and how each maximum depends on each gain.

The paper gives its maximum recoverable pushes (section 5.1: 55 / 235 / 450 / 750 N under
``none`` / ``p1`` / ``p2`` / ``both``) but not its gains: omega_n of the tracking law (14)
and k1, k2, k3 of the regulation (16). ``fit_gains`` looks for the gains whose push table
is closest to the paper's, by the objective of ``config.Calibration``:

    J(g) = sum_s w_s log(F_s(g) / F_s_paper)^2 + prior_weight sum_i log(g_i / g_i_default)^2

Relative errors, so that 55 N and 750 N weigh alike; the prior only chooses, among gains
that fit as well, the nearest to the defaults. The search (``docs/protocols.md``,
"Calibrating the gains"):

1. a grid over omega_n, the other gains at their defaults (``Calibration.omega_n_grid``);
2. from its best point, a compass search in log-gain space: each gain in turn is multiplied
   and divided by the step, the first poll that lowers J is taken (the direction that
   succeeded last is polled first), and when no poll does the step is halved in log; it
   stops once the step is below ``Calibration.min_step`` or after ``Calibration.max_tables``
   gain sets. Polled gains are rounded to three significant digits.

Every push table is a robustness map (``robustness.robustness_map``) of one phase and one
direction, the protocol's, whose cells are ``push_sweep``'s numbers; its trials run through
the map's executor: here, on local worker processes, or on a Dask cluster.

What keeps it cheap, exactly (no approximation):

* a strategy's maximum depends on fewer settings than the whole configuration
  (``IGNORED``). Under ``none`` there is no QP, so k1, k2, k3 and the QP's CoP margin do
  nothing. Under ``p1``, p2_ddot = -k3 (p2_dot - 1) with p2_dot = 1 exactly, so k3 does
  nothing (and the pace barrier is not a row); under ``p2``, p1_ddot = -k1 (p1 - p1*) - k2
  p1_dot with p1 = p1* and p1_dot = 0 exactly, so k1 and k2 do nothing (nor the domain
  barrier's rate). Cells are keyed (``Tables.key``) by what they depend on: a poll of k3
  measures ``p2`` alone, and ``none`` is measured once per omega_n;
* the fit measures only the strategies it weighs (``Calibration.weight_both = 0``: not ``both``);
* each cell's search is seeded with the same strategy's maximum where the poll started, so
  that one cell alone asks for many grid forces at once (a seed changes the rounds of a
  search, never its cell);
* no cell is measured twice: the calibration file keeps them all.

What makes it resumable: the calibration file holds every cell measured, rewritten
atomically (``executors.write_atomic``) as soon as its table is finished, and the table in
progress is itself a map file (the calibration file's name + ``.table``) that the map
rewrites after each of its cells. Continued (``resume=True``), the search, which is
deterministic, replays its path from the file's cells and goes on where it stopped: the
result is the uninterrupted run's.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..config import Calibration, Config, ControlConfig
from ..config_io import assignments_for
from ..control.controller import STRATEGIES, check_strategy
from ..errors import CalibrationError, ParameterError
from .executors import local_pool, write_atomic
from .robustness import MapSettings, robustness_map
from .sweep import PAPER_MAX_PUSH, Trial, TrialSpec, run_trial

#: The settings of ``ControlConfig`` a calibration can fit, in the order they are polled.
PARAMETERS = ("omega_n", "k1", "k2", "k3", "cop_margin")
#: Their units.
UNITS = {"omega_n": "rad/s", "k1": "1/s^2", "k2": "1/s", "k3": "1/s", "cop_margin": "m"}
#: The ``ControlConfig`` fields that cannot change each strategy's maximum push (module docstring).
IGNORED = {"none": ("k1", "k2", "k3", "cop_margin", "domain_rate", "min_pace"),
           "p1": ("k3", "min_pace"), "p2": ("k1", "k2", "domain_rate"), "both": ()}
#: The calibration file's format name and version.
CALIBRATION_FORMAT = "planar_biped gain calibration"
CALIBRATION_VERSION = 1
#: Significant digits of the gains the search polls.
GAIN_DIGITS = 3

#: Gains by ``ControlConfig`` field name [rad/s, 1/s^2, 1/s, 1/s, m].
Gains = dict[str, float]
#: Measures the maxima [N] of some strategies at some gains, seeded with forces [N] near them.
Measure = Callable[[Gains, Mapping[str, float] | None], dict[str, float]]


def fitted_parameters(calib: Calibration) -> tuple[str, ...]:
    """The gains a calibration fits: omega_n, k1, k2, k3, and the QP's CoP margin if asked."""
    return PARAMETERS if calib.fit_cop_margin else PARAMETERS[:4]


def parameter_bounds(calib: Calibration, name: str) -> tuple[float, float]:
    """The range searched for gain ``name`` (``Calibration.<name>_bounds``)."""
    bounds: tuple[float, float] = getattr(calib, f"{name}_bounds")
    return bounds


def weights(calib: Calibration) -> dict[str, float]:
    """The weight of each strategy in the objective."""
    return {s: float(getattr(calib, f"weight_{s}")) for s in STRATEGIES}


def weighted(calib: Calibration) -> tuple[str, ...]:
    """The strategies the fit measures: those of nonzero weight.

    Raises:
        ParameterError: every weight is zero.
    """
    out = tuple(s for s, w in weights(calib).items() if w > 0)
    if not out:
        raise ParameterError("the calibration weighs no strategy: give at least one weight > 0")
    return out


def gains_of(config: Config, names: Sequence[str] = PARAMETERS) -> Gains:
    """The gains ``names`` of ``config.control``."""
    return {n: float(getattr(config.control, n)) for n in names}


def with_gains(config: Config, gains: Mapping[str, float]) -> Config:
    """``config`` with these ``ControlConfig`` fields replaced."""
    changes: dict[str, Any] = dict(gains)
    return replace(config, control=replace(config.control, **changes))


def round_gain(value: float) -> float:
    """``value`` to ``GAIN_DIGITS`` significant digits (the gains the search polls read as they are set)."""
    return float(f"{value:.{GAIN_DIGITS}g}")


def relative_errors(max_push: Mapping[str, float]) -> dict[str, float]:
    """The relative error of each strategy's maximum, ours / paper - 1 [-]."""
    return {s: f / PAPER_MAX_PUSH[s] - 1.0 for s, f in max_push.items()}


def objective(max_push: Mapping[str, float], gains: Mapping[str, float], defaults: Mapping[str, float],
              calib: Calibration, resolution: float) -> float:
    """J of the module docstring for the maxima ``max_push`` [N] measured at ``gains``.

    Args:
        max_push: maximum push of (at least) each weighted strategy [N].
        gains: the gains it was measured at.
        defaults: the default of each gain in ``gains`` (the prior's centre).
        calib: the weights.
        resolution: a maximum of 0 N (even the first grid force failed) counts as this [N],
            the search's resolution, so that J stays finite.
    """
    data = sum(w * math.log(max(max_push[s], resolution) / PAPER_MAX_PUSH[s]) ** 2
               for s, w in weights(calib).items() if w > 0)
    prior = sum(math.log(gains[n] / defaults[n]) ** 2 for n in gains)
    return data + calib.prior_weight * prior


# -- the push tables ----------------------------------------------------------------------------
@dataclass(frozen=True)
class TableSetup:
    """What every push table of a calibration shares besides its settings.

    Attributes:
        robot: the robot the trials load (a built-in name, a description or a URDF).
        family_path: its reference family (None: the robot's own).
        engine: the plant (``closed_loop.PLANTS``).
        verdict: how a trial is judged (``verdict.VERDICTS``).
        direction: the push direction, an angle from forward [deg] (the paper's: forward).
    """

    robot: str = "biped7"
    family_path: str | None = None
    engine: str = "rigid"
    verdict: str = "commanded"
    direction: float = 0.0

    def map_settings(self, config: Config, strategies: Sequence[str], family_path: str | None = None) -> MapSettings:
        """The one-phase, one-direction robustness map that measures ``strategies`` under ``config``.

        The phase is the protocol's (``config.push.phase``) and the duration too, so its
        cells are ``push_sweep``'s numbers.
        """
        return MapSettings(phases=(config.push.phase,), directions=(self.direction,), strategies=tuple(strategies),
                           config=config, robot=self.robot, family_path=family_path or self.family_path,
                           engine=self.engine, verdict=self.verdict)


@dataclass(frozen=True)
class Cell:
    """The maximum recoverable push of one strategy under one set of settings.

    Attributes:
        key: what it depends on, hashed (``Tables.key``).
        strategy: the strategy.
        settings: the ``--set`` assignments that differ from the calibration's base settings,
            and ``family=PATH`` if it used another family (for reading; the key decides).
        max_push_N: largest recovered force [N].
        failed_above_N: smallest force that failed above it [N] (the bisection's upper end).
        failure_reason: why the smallest failing force tried failed.
        trials: trials its search took.
    """

    key: str
    strategy: str
    settings: tuple[str, ...]
    max_push_N: float
    failed_above_N: float
    failure_reason: str
    trials: int

    def to_json(self) -> dict[str, Any]:
        """The cell as JSON values."""
        return {**asdict(self), "settings": list(self.settings)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Cell:
        """The cell ``to_json`` wrote."""
        return cls(str(data["key"]), str(data["strategy"]), tuple(str(s) for s in data["settings"]),
                   float(data["max_push_N"]), float(data["failed_above_N"]), str(data["failure_reason"]),
                   int(data["trials"]))


def _normalised(config: Config, strategy: str) -> Config:
    """``config`` with the settings ``strategy``'s maximum cannot depend on at their defaults (``IGNORED``)."""
    control = ControlConfig()
    ignored = {name: getattr(control, name) for name in IGNORED[check_strategy(strategy)]}
    return replace(config, control=replace(config.control, **ignored))


class Tables:
    """Measures push tables through the robustness map and keeps every cell in the calibration file.

    Use it as a context manager: with ``workers`` > 1 and no ``executor`` it starts one pool
    of local worker processes (``executors.local_pool``) for all its tables, and ends it.

    Args:
        setup: what every table shares.
        base: the calibration's base settings (cells record how theirs differ).
        workers: local worker processes when ``executor`` is None (1: run here).
        executor: runs the trials instead (e.g. ``executors.cluster_executor``'s).
        out: the calibration file (None: cells are kept in memory only).
        resume: continue the file ``out``: its cells are not measured again.
        overwrite: replace an existing ``out`` (otherwise that is an error).
        trial: runs one trial (the map's seam; default ``sweep.run_trial``).
        progress: called with a line of text after each table measured.

    Raises:
        ParameterError: ``out`` exists and neither ``resume`` nor ``overwrite`` is set.
        CalibrationError: ``out`` is not a calibration file.
    """

    def __init__(self, setup: TableSetup, base: Config, workers: int = 1, executor: Executor | None = None,
                 out: str | Path | None = None, resume: bool = False, overwrite: bool = False,
                 trial: Callable[[TrialSpec], Trial] = run_trial, progress: Callable[[str], None] | None = None):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError(f"workers must be a positive integer, got {workers!r}")
        self.setup, self.base, self.workers, self.trial, self.progress = setup, base, workers, trial, progress
        self.executor, self._owned = executor, False
        self.out = None if out is None else Path(out)
        self.table_path = None if self.out is None else self.out.with_name(self.out.name + ".table")
        self.cells: dict[str, Cell] = {}
        self.results: dict[str, Any] = {}
        self.measured = 0
        self.wall_before = 0.0
        self._started = time.perf_counter()
        if self.out is not None and self.out.exists():
            if resume:
                self._load(self.out)
            elif not overwrite:
                raise ParameterError(f"{self.out} already holds a calibration: resume it or overwrite it "
                                     "(--resume, --overwrite)")

    def __enter__(self) -> Tables:
        if self.executor is None and self.workers > 1:
            self.executor, self._owned = local_pool(self.workers), True
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the worker pool this object started, if any, and write the file once more."""
        if self._owned and self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor, self._owned = None, False
        self.save()

    # -- the file ---------------------------------------------------------------------
    def _load(self, path: Path) -> None:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise CalibrationError(f"cannot resume {path}: not a readable calibration file ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format") != CALIBRATION_FORMAT \
                or doc.get("version") != CALIBRATION_VERSION:
            raise CalibrationError(f"cannot resume {path}: not a {CALIBRATION_FORMAT} (version "
                                   f"{CALIBRATION_VERSION}) file")
        # A cell's key holds everything its number depends on, so any file's cells can be reused.
        self.cells = {c.key: c for c in map(Cell.from_json, doc.get("cells", []))}
        self.wall_before = float(doc.get("wall_seconds", 0.0))

    @property
    def wall_seconds(self) -> float:
        """Wall time over every session of the file [s]."""
        return self.wall_before + time.perf_counter() - self._started

    @property
    def trials(self) -> int:
        """Trials the searches of every cell kept took."""
        return sum(c.trials for c in self.cells.values())

    def save(self) -> None:
        """Rewrite the calibration file (atomically): its cells, sorted by key, and ``results``."""
        if self.out is None:
            return
        doc = {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION,
               "setup": asdict(self.setup), "base": assignments_for(self.base),
               "cells": [self.cells[k].to_json() for k in sorted(self.cells)], "trials": self.trials,
               "wall_seconds": self.wall_seconds, "results": self.results}
        write_atomic(self.out, json.dumps(doc, indent=1) + "\n")

    # -- the cells ----------------------------------------------------------------------
    def key(self, config: Config, strategy: str, family_path: str | None = None,
            trial: Callable[[TrialSpec], Trial] | None = None) -> str:
        """What a cell depends on, hashed: the map record of ``strategy`` alone under ``config``.

        The record holds every setting but the calibration's own (those of ``IGNORED`` at
        their defaults), the robot, the engine, the verdict, the push, the SHA-256 of the
        URDF and of the family (not its path, so that a file stays valid where the package
        moves), and the trial function if it is not the calibration's own.
        """
        record = dict(self.setup.map_settings(_normalised(config, strategy), (strategy,), family_path).record)
        record.pop("family_path")
        # The calibration's own settings say how to search, not what a cell is.
        record["config"] = {k: v for k, v in record["config"].items() if k != "calibration"}
        if trial is not None and trial is not self.trial:
            record["trial"] = f"{trial.__module__}.{trial.__qualname__}"
        text = json.dumps(record, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def table(self, config: Config, strategies: Sequence[str], seeds: Mapping[str, float] | None = None,
              family_path: str | None = None, trial: Callable[[TrialSpec], Trial] | None = None,
              label: str = "") -> dict[str, Cell]:
        """The cells of ``strategies`` under ``config``, measured unless the file has them.

        Args:
            config: every setting.
            strategies: the strategies wanted.
            seeds: a force [N] near each strategy's maximum (it speeds the search up only).
            family_path: another family than the setup's.
            trial: another trial function than the calibration's (picklable by reference).
            label: names the table in the progress line.

        Raises:
            CalibrationError: a trial raised (the file keeps every finished cell: resume).
        """
        keys = {s: self.key(config, s, family_path, trial) for s in strategies}
        missing = [s for s in strategies if keys[s] not in self.cells]
        if missing:
            started = time.perf_counter()
            settings = self.setup.map_settings(config, missing, family_path)
            resume, overwrite = self._table_file(settings)
            cell_seeds = {k: float(seeds[k[2]]) for k in settings.cells() if seeds and k[2] in seeds}
            result = robustness_map(settings, workers=1 if self.executor is not None else self.workers,
                                    executor=self.executor, out=self.table_path, resume=resume, overwrite=overwrite,
                                    trial=trial or self.trial, root_seeds=cell_seeds)
            if not result.complete:
                err = result.errors[0]
                raise CalibrationError(f"a trial of {err.strategy} at {err.force_N} N raised {err.error}; the "
                                       "cells measured so far are kept: continue with --resume")
            changed = assignments_for(config, self.base)
            if family_path and family_path != self.setup.family_path:
                changed.append(f"family={family_path}")
            if trial is not None and trial is not self.trial:
                changed.append(f"trial={trial.__module__}.{trial.__qualname__}")
            for c in result.cells.values():
                above = [t.force for t in c.trials if not t.recovered and t.force > c.max_push_N]
                self.cells[keys[c.strategy]] = Cell(keys[c.strategy], c.strategy, tuple(changed), c.max_push_N,
                                                    min(above, default=c.first_failure_N), c.failure_reason,
                                                    len(c.trials))
            self.measured += 1
            self.save()
            if self.progress is not None:
                shown = ", ".join(f"{s} {self.cells[keys[s]].max_push_N:.0f} N" for s in missing)
                self.progress(f"{label or 'table'}: {shown} ({sum(len(c.trials) for c in result.cells.values())} "
                              f"trials, {time.perf_counter() - started:.0f} s)")
        return {s: self.cells[keys[s]] for s in strategies}

    def _table_file(self, settings: MapSettings) -> tuple[bool, bool]:
        """(resume, overwrite) for the table in progress: resume it if it is this table's map, else replace it."""
        if self.table_path is None or not self.table_path.exists():
            return False, False
        try:
            doc = json.loads(self.table_path.read_text(encoding="utf-8"))
            same = isinstance(doc, dict) and doc.get("settings") == settings.record
        except (OSError, ValueError):
            same = False
        return same, not same

    def remove_table_file(self) -> None:
        """Delete the table-in-progress file (once every table is measured)."""
        if self.table_path is not None and self.table_path.exists():
            self.table_path.unlink()

    def measure(self, base: Config, strategies: Sequence[str], label: str = "") -> Measure:
        """A ``Measure`` of ``strategies`` at gains applied to ``base``."""
        def measure(gains: Gains, seeds: Mapping[str, float] | None) -> dict[str, float]:
            text = label or " ".join(f"{n}={v:g}" for n, v in gains.items())
            cells = self.table(with_gains(base, gains), strategies, seeds, label=text)
            return {s: c.max_push_N for s, c in cells.items()}
        return measure


# -- the fit ------------------------------------------------------------------------------------
@dataclass
class Evaluation:
    """One gain set the fit measured.

    Attributes:
        gains: the gains [rad/s, 1/s^2, 1/s, 1/s, m].
        max_push_N: the maximum push of each weighted strategy [N].
        objective: J there.
        stage: 'grid' or 'poll'.
        step: the pattern search's step when it was polled, a factor [-] (1 on the grid).
    """

    gains: Gains
    max_push_N: dict[str, float]
    objective: float
    stage: str
    step: float

    def to_json(self) -> dict[str, Any]:
        """The evaluation as JSON values."""
        return asdict(self)


@dataclass
class Fit:
    """The result of ``fit_gains``.

    Attributes:
        parameters: the gains fitted.
        defaults: their defaults.
        evaluations: every gain set measured, in order (tables: their number).
        best: the one of least J.
        stop: why the search stopped.
    """

    parameters: tuple[str, ...]
    defaults: Gains
    evaluations: list[Evaluation]
    best: Evaluation
    stop: str

    @property
    def tables(self) -> int:
        """Gain sets measured."""
        return len(self.evaluations)


def fit_gains(measure: Measure, defaults: Gains, calib: Calibration, resolution: float,
              progress: Callable[[Evaluation], None] | None = None) -> Fit:
    """The gains of least J (module docstring), by a grid over omega_n, then a compass search.

    Args:
        measure: the maxima [N] of the weighted strategies at given gains (``Tables.measure``,
            or any function of the gains: the search only calls it).
        defaults: the default of every gain of ``fitted_parameters(calib)``; the search starts there.
        calib: objective, grid, steps, bounds and budget.
        resolution: the max-push search's resolution [N] (``objective``).
        progress: called after each gain set measured.

    Raises:
        ParameterError: no strategy weighed, or a default outside its bounds.
    """
    names = fitted_parameters(calib)
    weighted(calib)
    centre = {n: float(defaults[n]) for n in names}
    for n in names:
        lo, hi = parameter_bounds(calib, n)
        if not lo <= centre[n] <= hi:
            raise ParameterError(f"the default {n} = {centre[n]:g} {UNITS[n]} is outside the calibration's "
                                 f"bounds [{lo:g}, {hi:g}]")
    done: dict[tuple[float, ...], Evaluation] = {}
    order: list[Evaluation] = []

    def evaluate(gains: Gains, seeds: Mapping[str, float] | None, stage: str, step: float) -> Evaluation:
        key = tuple(gains[n] for n in names)
        if key not in done:
            values = measure(dict(gains), seeds)
            done[key] = Evaluation(dict(gains), values, objective(values, gains, centre, calib, resolution),
                                   stage, step)
            order.append(done[key])
            if progress is not None:
                progress(done[key])
        return done[key]

    # 1. omega_n alone, the others at their defaults: it sets `none`, the others follow.
    lo, hi = parameter_bounds(calib, "omega_n")
    seeds: Mapping[str, float] | None = None
    best: Evaluation | None = None
    for w in calib.omega_n_grid:
        if len(done) >= calib.max_tables:
            break
        e = evaluate({**centre, "omega_n": min(max(float(w), lo), hi)}, seeds, "grid", 1.0)
        seeds = e.max_push_N
        if best is None or e.objective < best.objective:
            best = e
    assert best is not None  # max_tables >= 1 and the grid has a value
    # 2. The compass search in log-gain space.
    polls = [(n, sign) for n in names for sign in (1, -1)]

    def poll(start: Evaluation, h: float) -> Evaluation | str:
        """The first poll around ``start`` that lowers J, 'none' if none does, 'budget' if the budget ran out."""
        for n, sign in list(polls):
            lo, hi = parameter_bounds(calib, n)
            value = round_gain(start.gains[n] * math.exp(sign * h))
            if not lo <= value <= hi or value == start.gains[n]:
                continue
            candidate = {**start.gains, n: value}
            if tuple(candidate[m] for m in names) not in done and len(done) >= calib.max_tables:
                return "budget"
            e = evaluate(candidate, start.max_push_N, "poll", math.exp(h))
            if e.objective < start.objective:
                polls.remove((n, sign))
                polls.insert(0, (n, sign))  # the direction that worked is polled first next time
                return e
        return "none"

    h = math.log(calib.initial_step)
    stop = f"step below x{calib.min_step:g}"
    while h >= math.log(calib.min_step) - 1e-12:
        outcome = poll(best, h)
        if outcome == "budget":
            stop = f"budget of {calib.max_tables} tables"
            break
        if outcome == "none":
            h /= 2.0
        else:
            assert isinstance(outcome, Evaluation)
            best = outcome
    return Fit(names, centre, order, best, stop)


# -- sensitivity ----------------------------------------------------------------------------------
@dataclass
class SensitivityPoint:
    """The maxima with one gain moved away from a centre.

    Attributes:
        centre: which centre ('fit' or 'default').
        parameter: the gain moved.
        factor: by what factor [-] (1: the centre itself).
        value: its value there [rad/s, 1/s^2, 1/s or m].
        max_push_N: the maximum of every strategy [N].
    """

    centre: str
    parameter: str
    factor: float
    value: float
    max_push_N: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        """The point as JSON values."""
        return asdict(self)


def sensitivity(measure: Measure, centres: Mapping[str, tuple[Gains, dict[str, float]]],
                parameters: Sequence[str], factors: Sequence[float]) -> list[SensitivityPoint]:
    """Each maximum against each gain, one gain at a time, around each centre.

    Args:
        measure: the maxima of every strategy at given gains.
        centres: by name, (gains, the maxima measured there).
        parameters: the gains to move.
        factors: multiply each by these, one at a time (1 is the centre, not measured again).
    """
    points = []
    for name, (gains, values) in centres.items():
        for p in parameters:
            for f in factors:
                value = round_gain(gains[p] * f)
                got = values if value == gains[p] else measure({**gains, p: value}, values)
                points.append(SensitivityPoint(name, p, float(f), value, dict(got)))
    return points


# -- the whole calibration ----------------------------------------------------------------------
@dataclass
class CalibrationResult:
    """A fit, the tables at the defaults and at the fit, and the sensitivity study.

    Attributes:
        calib: the calibration's settings.
        fit: the search.
        default_gains: the defaults of the fitted gains.
        default_max_push_N: every strategy's maximum at the defaults [N].
        fit_max_push_N: every strategy's maximum at the fitted gains [N].
        sensitivity: the sensitivity study (empty if not run).
        cells: cells in the calibration file.
        trials: trials their searches took.
        wall_seconds: wall time over every session [s].
    """

    calib: Calibration
    fit: Fit
    default_gains: Gains
    default_max_push_N: dict[str, float]
    fit_max_push_N: dict[str, float]
    sensitivity: list[SensitivityPoint] = field(default_factory=list)
    cells: int = 0
    trials: int = 0
    wall_seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        """``paper``, ``objective``, ``search``, ``default``, ``fit``, ``sensitivity`` (docs/protocols.md)."""
        calib = self.calib
        return {
            "paper": dict(PAPER_MAX_PUSH),
            "objective": {"formula": "sum_s w_s log(F_s / F_s_paper)^2 + prior_weight sum_i log(g_i / g_i_default)^2",
                          "weights": weights(calib), "prior_weight": calib.prior_weight},
            "search": {"parameters": list(self.fit.parameters), "omega_n_grid": list(calib.omega_n_grid),
                       "initial_step": calib.initial_step, "min_step": calib.min_step,
                       "max_tables": calib.max_tables, "tables": self.fit.tables, "stop": self.fit.stop,
                       "evaluations": [e.to_json() for e in self.fit.evaluations]},
            "default": {"gains": self.default_gains, "max_push_N": self.default_max_push_N,
                        "relative_error": relative_errors(self.default_max_push_N)},
            "fit": {"gains": self.fit.best.gains, "objective": self.fit.best.objective,
                    "max_push_N": self.fit_max_push_N, "relative_error": relative_errors(self.fit_max_push_N)},
            "sensitivity": {"factors": list(calib.sensitivity_factors),
                            "points": [p.to_json() for p in self.sensitivity]},
            "cells": self.cells, "trials": self.trials, "wall_seconds": self.wall_seconds,
        }


def calibrate(tables: Tables, base: Config, with_sensitivity: bool = True,
              progress: Callable[[Evaluation], None] | None = None) -> CalibrationResult:
    """Fit the gains (``fit_gains``), measure the whole table at the defaults and at the fit, then the sensitivity.

    Args:
        tables: measures the push tables (and keeps their cells).
        base: the settings; the fit starts from its gains, ``base.calibration`` says how.
        with_sensitivity: also run the sensitivity study (``sensitivity``).
        progress: called after each gain set the fit measured.
    """
    calib = base.calibration
    names = fitted_parameters(calib)
    defaults = gains_of(base, names)
    fit = fit_gains(tables.measure(base, weighted(calib)), defaults, calib, base.push.resolution, progress)
    every = tables.measure(base, STRATEGIES)
    default_table = every(defaults, None)
    fit_table = every(fit.best.gains, default_table)
    points: list[SensitivityPoint] = []
    if with_sensitivity:
        centres = {"fit": (fit.best.gains, fit_table), "default": (defaults, default_table)}
        points = sensitivity(every, centres, names, calib.sensitivity_factors)
    result = CalibrationResult(calib, fit, defaults, default_table, fit_table, points, len(tables.cells),
                               tables.trials, tables.wall_seconds)
    return result
