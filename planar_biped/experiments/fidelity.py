"""Why `both` does not match the paper: what limits each strategy at its maximum, and what would change it.

``failing_push`` runs the protocol's push just above a strategy's maximum, with the QP (17)
of every tick recorded, and reports how it fails: the tick, whether it is an impact, the
rows of (15) active at the last tick the QP was solved and those its least-violating
p_ddot breaks at the failing tick (by name: a joint's torque bound, friction,
unilaterality, the CoP at the heel or the toe, the p1-domain barrier, the pace barrier;
for ``none``, which has no QP, the rows of (11) the commanded wrench breaks), how p1 and the
pace moved, and how far the family (12) was used from its gaits: p1 against the nine
gaits' range and the fit error of the gaits it passed, p2 at each touchdown against T*
(the impact-time mismatch of the interpolated family).

``HYPOTHESES`` are the changes that could bring `both` to the paper's 750 N;
``measure_hypotheses`` measures the whole push table under each, through the
calibration's ``Tables`` (the same executor, cache and file).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..config_io import resolve
from ..control.controller import AdaptiveController, check_strategy
from ..control.qp import QPStatus
from ..errors import FamilyError, ParameterError
from ..model.biped import Biped
from ..model.coordinates import NQ1, Q1_NAMES
from ..reference.family import Family
from ..reference.fitting import build_family
from ..reference.protocol import ReferenceFamily
from ..reference.storage import load_family
from ..sim.loop import LoopState
from ..sim.types import SimLog
from .analysis import COMPLIANCE_TOL, tracking_error
from .calibration import Cell, Tables
from .closed_loop import make_plant, walk_until
from .push import protocol_push, push_run
from .setup import build_biped, load_setup
from .sweep import Trial, TrialSpec, trial_from

#: Two times closer than this are the same instant (a tick at an impact is logged at its time) [s].
_SAME_INSTANT = 1e-9
#: The contact rows of (9) and (15), in ``model.constraints`` order.
CONTACT_ROWS = ("friction f_t <= mu f_n", "friction -f_t <= mu f_n", "unilateral f_n >= f_min",
                "CoP >= heel + margin", "CoP <= toe - margin")


def row_names(biped: Biped, strategy: str) -> list[str]:
    """The name of every row of the QP (17) of ``strategy``: (15), then the rows the controller adds.

    (15) is the torque bounds (10) of each joint, upper then lower, and the contact rows
    (9); p1's domain adds two barrier rows when p1 is free, the smallest pace one when p2 is.
    """
    joints = list(Q1_NAMES) + (["swing_ankle"] if biped.nj > NQ1 else [])
    names = ([f"torque {j} <= +limit" for j in joints] + [f"torque {j} >= -limit" for j in joints]
             + list(CONTACT_ROWS))
    if check_strategy(strategy) in ("p1", "both"):
        names += ["p1 domain barrier (upper)", "p1 domain barrier (lower)"]
    if strategy in ("p2", "both"):
        names.append("pace barrier (min_pace)")
    return names


@dataclass(frozen=True)
class Row:
    """A row of (15) at one tick.

    Attributes:
        name: which row (``row_names``).
        value: its value minus its bound, C p_ddot - d: 0 active, > 0 broken [N or N m;
            m/s^2 or 1/s for the barriers].
    """

    name: str
    value: float


@dataclass
class FailingPush:
    """How the protocol's push just above a strategy's maximum fails (module docstring).

    Attributes:
        strategy: the strategy.
        force_N: the push [N].
        reason: the verdict's reason.
        push_start_s, push_end_s: when the push acts [s].
        failure_t_s: the failing tick [s] (None: the run did not fail at a tick).
        at_touchdown: the failing tick is an impact instant.
        when: where the failing tick lies: 'at an impact', 'in the tick of an impact' (the
            hold interval that an impact ends), 'at the push' (up to the tick the push ends
            in), 'between impacts', or 'no failing tick'.
        touchdowns_before_failure: touchdowns after the push and before the failing tick.
        touchdowns_s: every touchdown of the run [s].
        touchdown_p2_s: p2 at each of them, just before the impact [s] (T* on the nominal walk).
        T_star_s: the preferred step's duration [s].
        active_before: the rows of (15) active at the last tick the QP was solved (empty for ``none``).
        before_t_s: that tick [s].
        at_failure: the rows at or past their bound at the failing tick: under the QP's
            least-violating p_ddot, or for ``none`` the rows of (11) the commanded wrench breaks.
        p1_range_m: smallest and largest p1 of the run [m].
        pace_range: smallest and largest p2_dot [-].
        p1_at_failure_m, pace_at_failure: at the failing tick.
        gaits_range_m: the gaits' step lengths, smallest and largest [m].
        fit_error_rad: the family's largest miss of the gaits whose step lengths bracket the
            p1 the run went through [rad] (0 at p1*: exact there).
        tracking_error_at_failure_rad: max |q1 - q1d(p)| at the failing tick [rad].
        log: the run's log (not in ``to_json``).
        before_tick, failure_tick: the two ticks' indices in ``log``.
    """

    strategy: str
    force_N: float
    reason: str
    push_start_s: float
    push_end_s: float
    failure_t_s: float | None
    at_touchdown: bool
    when: str
    touchdowns_before_failure: int
    touchdowns_s: list[float]
    touchdown_p2_s: list[float]
    T_star_s: float
    active_before: list[Row]
    before_t_s: float | None
    at_failure: list[Row]
    p1_range_m: tuple[float, float]
    pace_range: tuple[float, float]
    p1_at_failure_m: float | None
    pace_at_failure: float | None
    gaits_range_m: tuple[float, float]
    fit_error_rad: float
    tracking_error_at_failure_rad: float | None
    log: SimLog | None = field(default=None, repr=False)
    before_tick: int | None = None
    failure_tick: int | None = None

    def to_json(self) -> dict[str, Any]:
        """The analysis as JSON values (without the log)."""
        out = asdict(replace(self, log=None))
        for key in ("log", "before_tick", "failure_tick"):
            out.pop(key)
        return out


def _recording_factory(recorders: list[list]) -> Any:
    """A controller factory whose controllers record every QP they solve (``AdaptiveController.qp_recorder``)."""
    def factory(biped: Biped, family: ReferenceFamily, strategy: str, config: Config) -> AdaptiveController:
        ctrl = AdaptiveController(biped, family, strategy, config.control, config.sim.dt)
        ctrl.qp_recorder = []
        recorders.append(ctrl.qp_recorder)
        return ctrl
    return factory


def _touchdown_p2(log: SimLog, touchdowns: Sequence[float]) -> list[float]:
    """p2 just before each touchdown, from the last tick before it (p_ddot is constant over a tick)."""
    out = []
    p, dp, ddp = log.controller["p"], log.controller["dp"], log.controller["ddp"]
    for t in touchdowns:
        i = int(np.searchsorted(log.t, t, side="left")) - 1
        h = t - log.t[i]
        out.append(float(p[i, 1] + h * dp[i, 1] + 0.5 * h * h * ddp[i, 1]))
    return out


def failing_push(strategy: str, force: float, config: Config, robot: str = "biped7",
                 family_path: str | None = None) -> FailingPush:
    """Run the protocol's push of ``force`` [N] under ``strategy`` and say how it fails (module docstring).

    Args:
        strategy: the strategy.
        force: the push [N], e.g. the smallest that failed above the maximum (``Cell.failed_above_N``).
        config: every setting.
        robot: the robot (``load_setup``).
        family_path: its family (None: the robot's own).

    Raises:
        ParameterError: the push is not a protocol push (``push_run``).
    """
    biped, family = load_setup(robot, family_path, config)
    recorders: list[list] = []
    result = push_run(force, strategy, config=config, biped=biped, family=family,
                      controller_factory=_recording_factory(recorders))
    log = result.log
    assert log is not None  # push_run keeps its log by default
    push = protocol_push(force, family.T_star, config=config)
    status = log.controller["qp_status"]
    relaxed = np.flatnonzero(status == QPStatus.RELAXED)
    # Without a QP ('none') a failure is the commanded wrench leaving (11), with no margin.
    G0, g0 = biped.constraint_rows_rnea(0.0)
    over = np.max(log.controller["commanded"] @ G0.T - g0, axis=1)
    broken = np.flatnonzero(over > COMPLIANCE_TOL)
    fail = int(relaxed[0]) if relaxed.size else int(broken[0]) if broken.size else None
    touchdowns = [e.t for e in log.touchdowns()]
    names = row_names(biped, strategy)
    active_before: list[Row] = []
    at_failure: list[Row] = []
    before: int | None = None
    if recorders and recorders[0]:
        qps = recorders[0]
        if len(qps) != len(log.t):
            raise ParameterError(f"the recorded QPs ({len(qps)}) do not match the log's ticks ({len(log.t)})")
        ddp = log.controller["ddp"]
        free = [i for i, s in ((0, ("p1", "both")), (1, ("p2", "both"))) if strategy in s]

        def rows(tick: int, keep: Any) -> list[Row]:
            _, C, d = qps[tick]
            value = C @ ddp[tick, free] - d
            return [Row(names[k], float(value[k])) for k in np.flatnonzero(keep(value))]

        if fail is not None:
            solved = np.flatnonzero(status[:fail] == QPStatus.SOLVED)
            before = int(solved[-1]) if solved.size else None
            if before is not None:
                active_before = rows(before, lambda v: np.abs(v) <= COMPLIANCE_TOL)
            at_failure = rows(fail, lambda v: v >= -COMPLIANCE_TOL)
    elif fail is not None:
        value = log.controller["commanded"][fail] @ G0.T - g0
        rows11 = row_names(biped, "none")
        at_failure = [Row(rows11[k], float(value[k])) for k in np.flatnonzero(value > COMPLIANCE_TOL)]
    p, dp = log.controller["p"], log.controller["dp"]
    after = log.t >= push.start
    lengths = np.array(sorted(g.step_length for g in family.gaits))
    p1_lo, p1_hi = float(np.min(p[after, 0])), float(np.max(p[after, 0]))
    # The gaits that bracket the p1 the run went through: the fit's miss of them bounds its miss there.
    lo_i = max(int(np.searchsorted(lengths, p1_lo, side="right")) - 1, 0)
    hi_i = min(int(np.searchsorted(lengths, p1_hi, side="left")), len(lengths) - 1)
    bracket = lengths[lo_i:hi_i + 1]
    errors = [float(e) for g, e in zip(family.gaits, family.fit_errors, strict=True)
              if np.any(np.isclose(g.step_length, bracket))]
    at_td = fail is not None and any(abs(log.t[fail] - t) < _SAME_INSTANT for t in touchdowns)
    when, before_failure = "no failing tick", 0
    if fail is not None:
        t_fail, dt = float(log.t[fail]), config.sim.dt
        before_failure = sum(1 for t in touchdowns if push.end < t < t_fail - _SAME_INSTANT)
        when = ("at an impact" if at_td else
                "in the tick of an impact" if any(t_fail < t <= t_fail + dt for t in touchdowns) else
                "at the push" if t_fail <= push.end + dt else "between impacts")
    return FailingPush(
        strategy=strategy, force_N=float(force), reason=result.reason, push_start_s=push.start, push_end_s=push.end,
        failure_t_s=None if fail is None else float(log.t[fail]), at_touchdown=at_td, when=when,
        touchdowns_before_failure=before_failure, touchdowns_s=touchdowns,
        touchdown_p2_s=_touchdown_p2(log, touchdowns), T_star_s=family.T_star, active_before=active_before,
        before_t_s=None if before is None else float(log.t[before]), at_failure=at_failure,
        p1_range_m=(p1_lo, p1_hi), pace_range=(float(np.min(dp[after, 1])), float(np.max(dp[after, 1]))),
        p1_at_failure_m=None if fail is None else float(p[fail, 0]),
        pace_at_failure=None if fail is None else float(dp[fail, 1]),
        gaits_range_m=(float(lengths[0]), float(lengths[-1])), fit_error_rad=max(errors, default=0.0),
        tracking_error_at_failure_rad=None if fail is None else float(tracking_error(log, family)[fail]),
        log=log, before_tick=before, failure_tick=fail)


def failing_pushes(cells: Mapping[str, Cell], config: Config, robot: str = "biped7",
                   family_path: str | None = None) -> dict[str, FailingPush]:
    """``failing_push`` of each strategy at the smallest force that failed above its maximum.

    The force is each cell's ``Cell.failed_above_N``: the bisection's upper end.
    """
    return {s: failing_push(s, c.failed_above_N, config, robot, family_path) for s, c in cells.items()}


# -- hypotheses ---------------------------------------------------------------------------------
#: The family whose gaits land with their impulse inside the friction cone (``GaitConfig.impulse_friction_margin``).
IMPULSE_MARGIN_FAMILY = "impulse-margin"
#: A family interpolating five gaits exactly (``local_family``).
LOCAL_FAMILY = "local"
#: The step lengths of the local family's gaits besides p1* [m]: the range `both`'s p1 goes
#: through at its maximum (0.42-0.54 m), where the nine-gait fit misses the gaits by up to 0.13 rad.
LOCAL_GAITS = (0.40, 0.45, 0.50, 0.55)


@dataclass(frozen=True)
class Hypothesis:
    """A change that could bring `both` to the paper's 750 N, measured on the whole push table.

    Attributes:
        name: a short name.
        why: what it tests.
        settings: ``--set`` assignments on top of the settings tested.
        family: None (the robot's), ``IMPULSE_MARGIN_FAMILY`` or ``LOCAL_FAMILY``.
        reference_family: keep the robot's own family although ``settings`` change a
            contact setting it records (``reference_family_trial``): the controller and the
            verdict get the new bound, the reference stays the gaits made with the old.
    """

    name: str
    why: str
    settings: tuple[str, ...] = ()
    family: str | None = None
    reference_family: bool = False


HYPOTHESES = (
    Hypothesis("family exact at five gaits", "the family's construction: a 4th-degree interpolation exact at p1* "
               "and at the gaits of 0.40-0.55 m (ours is a least-squares fit of nine gaits, exact at p1* only), "
               "on that domain", ("control.p1_domain=[0.40, 0.55]",), family=LOCAL_FAMILY),
    Hypothesis("p1 domain 0.40-0.55 m", "the same domain with our family: separates the domain from the construction",
               ("control.p1_domain=[0.40, 0.55]",)),
    Hypothesis("p1 domain 0.30-0.50 m", "a domain that ends below the p1 `both` reaches at its maximum",
               ("control.p1_domain=[0.30, 0.50]",)),
    Hypothesis("family with the landing impulse inside the cone", "another family: gaits optimised with "
               "|Lambda_x| <= (mu - 0.1) Lambda_z at landing (ours land on the cone's edge)",
               ("gait.impulse_friction_margin=0.1",), family=IMPULSE_MARGIN_FAMILY),
    Hypothesis("smallest pace 0.9", "the pace barrier (ours: 0.2)", ("control.min_pace=0.9",)),
    Hypothesis("torque limit 100 N m", "the torque bounds of (10) in the QP and the verdict (ours: 150 N m, the "
               "URDF's), the reference family unchanged (its preferred gait needs 55 N m at most)",
               ("contact.torque_limit=100",), reference_family=True),
    Hypothesis("QP CoP margin 2 cm", "the QP's CoP margin a' of (15) (ours: the paper's 1 cm)",
               ("control.cop_margin=0.02",)),
    Hypothesis("QP CoP margin 3 cm", "the same, 3 cm", ("control.cop_margin=0.03",)),
)


def local_family(family: Family, biped: Biped, lengths: Sequence[float] = LOCAL_GAITS) -> Family:
    """The family (12) interpolating p1*'s gait and those of step lengths ``lengths`` exactly.

    With five gaits, the 4th-degree polynomials in p1 of ``fitting.build_family`` go through
    every one of them; its domain is the gaits' range.

    Raises:
        ParameterError: the family has no gait of one of ``lengths``.
    """
    others = []
    for length in lengths:
        match = [g for g in family.gaits[1:] if abs(g.step_length - length) < 1e-9]
        if not match:
            raise ParameterError(f"the family has no gait of step length {length} m")
        others.append(match[0])
    return build_family(biped, family.gaits[0], others)


def ensure_family(made: Family, path: Path, biped: Biped, config: Config) -> Path:
    """Write ``made`` to ``path`` unless the file there already holds it (so that its SHA-256, a cell key, stays)."""
    if path.exists():
        try:
            there = load_family(path, biped, config.gait)
            if np.array_equal(there.coefficients, made.coefficients) and there.domain == made.domain:
                return path
        except FamilyError:  # unreadable, or another robot's or settings': replaced
            pass
    made.save(path, provenance={"made_by": "planar_biped.experiments.fidelity.local_family",
                                "gaits_m": [g.step_length for g in made.gaits]})
    return path


def hypothesis_family(h: Hypothesis, biped: Biped, family: Family, config: Config, derived: Path) -> str | None:
    """The family file hypothesis ``h`` runs with (None: the robot's own; a derived one is written to ``derived``)."""
    if h.family is None:
        return None
    if h.family == IMPULSE_MARGIN_FAMILY:
        margin = config.gait.impulse_friction_margin
        return str(biped.spec.family_path.with_name(f"{biped.spec.family_path.stem}_impulse_margin_{margin:g}.npz"))
    if h.family == LOCAL_FAMILY:
        return str(ensure_family(local_family(family, biped), derived, biped, config))
    raise ParameterError(f"unknown family {h.family!r} in hypothesis {h.name!r}")


@lru_cache(maxsize=16)
def _reference_walk(robot: str, family_path: str, config: Config, engine: str, strategy: str,
                    phase: float) -> LoopState:
    biped, family = _reference_setup(robot, family_path, config)
    t = protocol_push(0.0, family.T_star, "forward", phase, None, config).start
    return walk_until(biped, family, strategy, config, t, plant=make_plant(engine, biped, config))


def _reference_setup(robot: str, family_path: str, config: Config) -> tuple[Biped, Family]:
    """The robot with ``config``'s contact limits, and the family made for the robot's own (its torque limits)."""
    own = replace(config, contact=replace(config.contact, torque_limit=None))
    _, family = load_setup(robot, family_path or None, own)
    return build_biped(robot, config.contact), family


def reference_family_trial(spec: TrialSpec) -> Trial:
    """``sweep.run_trial`` with the robot's own family although ``spec.config`` changes its torque limits.

    The controller's QP and the verdict use ``spec.config.contact``; the reference family is
    the one the robot's own limits made. Picklable by reference, for any executor.
    """
    biped, family = _reference_setup(spec.robot, spec.family_path, spec.config)
    start = _reference_walk(spec.robot, spec.family_path, spec.config, spec.engine, spec.strategy, spec.phase)
    return trial_from(spec, biped, family, start)


@dataclass
class HypothesisResult:
    """The push table under one hypothesis.

    Attributes:
        hypothesis: what was changed.
        family_path: the family it ran with (None: the robot's).
        max_push_N: every strategy's maximum [N].
    """

    hypothesis: Hypothesis
    family_path: str | None
    max_push_N: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        """The result as JSON values."""
        return {**asdict(self.hypothesis), "family_path": self.family_path, "max_push_N": self.max_push_N}


def measure_hypotheses(tables: Tables, config: Config, seeds: Mapping[str, float], derived: Path,
                       strategies: Sequence[str], hypotheses: Sequence[Hypothesis] = HYPOTHESES
                       ) -> list[HypothesisResult]:
    """The push table of ``strategies`` under each hypothesis, on top of ``config``.

    Args:
        tables: measures the tables (its executor, cache and file).
        config: the settings the hypotheses change (e.g. the fitted gains).
        seeds: each strategy's maximum under ``config`` [N] (seeds the searches).
        derived: the file a derived family is written to (``LOCAL_FAMILY``).
        strategies: the strategies to measure.
        hypotheses: the changes.
    """
    biped, family = load_setup(tables.setup.robot, tables.setup.family_path, tables.base)
    out = []
    for h in hypotheses:
        changed = resolve(None, h.settings, base=config)
        path = hypothesis_family(h, biped, family, changed, derived)
        trial = reference_family_trial if h.reference_family else None
        cells = tables.table(changed, strategies, seeds, family_path=path, trial=trial, label=h.name)
        out.append(HypothesisResult(h, path, {s: c.max_push_N for s, c in cells.items()}))
    return out


@dataclass
class BothReport:
    """What limits each strategy at its maximum, and the hypotheses measured, at each centre (defaults, fit).

    Attributes:
        failing: by centre, by strategy, the push just above the maximum.
        hypotheses: by centre, the push table under each hypothesis on top of that centre's settings.
        exact_family: by centre, ``both``'s push just above its maximum with the family exact
            at five gaits (the impact-time mismatch of another family).
    """

    failing: dict[str, dict[str, FailingPush]]
    hypotheses: dict[str, list[HypothesisResult]]
    exact_family: dict[str, FailingPush]

    def to_json(self) -> dict[str, Any]:
        """The report as JSON values."""
        return {"failing": {c: {s: f.to_json() for s, f in by.items()} for c, by in self.failing.items()},
                "hypotheses": {c: [h.to_json() for h in hs] for c, hs in self.hypotheses.items()},
                "exact_family": {c: f.to_json() for c, f in self.exact_family.items()}}


def explain_both(tables: Tables, centres: Mapping[str, Config], derived: Path, strategies: Sequence[str],
                 hypotheses: Sequence[Hypothesis] = HYPOTHESES) -> BothReport:
    """``failing_pushes`` at each centre, and ``measure_hypotheses`` on top of each.

    Args:
        tables: measures the tables (each centre's is measured already, or is now).
        centres: the settings to analyse and to change, by name (e.g. the defaults and the fit).
        derived: the file a derived family is written to (``LOCAL_FAMILY``).
        strategies: the strategies of the tables.
        hypotheses: the changes to measure.
    """
    robot, family_path = tables.setup.robot, tables.setup.family_path
    failing, measured, exact = {}, {}, {}
    for name, cfg in centres.items():
        cells = tables.table(cfg, strategies)
        failing[name] = failing_pushes(cells, cfg, robot, family_path)
        seeds = {s: c.max_push_N for s, c in cells.items()}
        measured[name] = measure_hypotheses(tables, cfg, seeds, derived, strategies, hypotheses)
        for r in measured[name]:
            if r.hypothesis.family == LOCAL_FAMILY and "both" in strategies:
                changed = resolve(None, r.hypothesis.settings, base=cfg)
                cell = tables.table(changed, ("both",), family_path=r.family_path)["both"]
                exact[name] = failing_push("both", cell.failed_above_N, changed, robot, r.family_path)
    return BothReport(failing, measured, exact)
