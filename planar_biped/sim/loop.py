"""The closed loop: a controller and a plant, one control period at a time, logged.

``simulate`` asks the controller for torques at the start of each period, lets the plant
hold them for the period (or until a touchdown), tells the controller about touchdowns
and logs every tick. The tick grid stays k * dt: after a touchdown inside a period the
controller is asked again at the impact instant for the rest of that period.

A run whose controller returns a non-finite torque, or whose plant returns (or, with a
``StateError``, reports) a non-finite state or wrench, ends there with an
``'invalid_torque'`` or ``'diverged'`` event
(``types.ABORT_KINDS``) instead of an exception, and the log holds only finite ticks: a
sweep's trial then ends in a verdict with a reason like any other failure.

``Simulator`` is the shorthand for the built-in plant: ``Simulator(biped, controller).run(state, 1.0)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..config import DEFAULT, SimConfig
from ..errors import ParameterError, StateError
from ..model.biped import Biped
from ..model.coordinates import NQ1, check_vector
from ..model.state import State
from .plant import Plant
from .rigid import RigidPlant
from .types import FALL_KINDS, Event, PlantStep, Push, SimLog, Touchdown

#: Slack on "breaks (11)" for the simulated torques and wrench: round-off only [N, N m].
VIOLATION_SLACK = 1e-9


class Controller(Protocol):
    """What the closed loop needs from a controller.

    A controller may also have ``info()`` returning a ``NamedTuple`` of numbers and arrays
    (e.g. ``control.TickInfo``); the loop then logs it every tick, by field name.
    """

    def torque(self, t: float, state: State) -> np.ndarray:
        """Joint torques u [N m] to hold over the next control period, from time ``t`` [s]."""
        ...

    def on_impact(self, t: float, state: State) -> None:
        """Called right after a touchdown at ``t`` [s], with the relabelled state."""
        ...


class ConstantTorque:
    """The trivial controller: always the same torques [N m] (zero by default)."""

    def __init__(self, u: np.ndarray | None = None):
        self.u = np.zeros(NQ1) if u is None else check_vector("u", u, NQ1)

    def torque(self, t: float, state: State) -> np.ndarray:
        """The constant torques."""
        return self.u

    def on_impact(self, t: float, state: State) -> None:
        """Nothing to do."""


#: Called after every period and every touchdown with (t [s], touchdowns so far); True ends the run.
StopRule = Callable[[float, int], bool]
#: Called after the controller has been told about a touchdown, with (touchdown, the relabelled
#: state, touchdowns so far).
TouchdownHook = Callable[[Touchdown, State, int], None]
#: Called after every plant step with (t at its start [s], the torques held [N m], what the
#: plant reported), before the stop rule: e.g. a verdict on what the simulated robot did.
StepHook = Callable[[float, np.ndarray, PlantStep], None]


@dataclass(frozen=True)
class LoopState:
    """Where a closed loop stands between two control periods: enough to resume it exactly.

    Attributes:
        t: the time the next period starts [s].
        k: the index of the tick grid k * dt that period ends on is k + 1.
        state: the plant's state at ``t``.
        touchdowns: touchdowns so far.
        fallen: whether a fall or scuff was reported.
        plant: the plant's own ``snapshot()``.
        controller: the controller's own ``snapshot()``.
    """

    t: float
    k: int
    state: State
    touchdowns: int
    fallen: bool
    plant: Any
    controller: Any


class Resumable(Protocol):
    """A plant or controller whose state can be saved and restored exactly (``LoopState``)."""

    def snapshot(self) -> Any:
        """Everything that determines what it does next."""
        ...


def simulate(biped: Biped, plant: Plant, controller: Controller, state: State, duration: float,
             pushes: Sequence[Push] = (), stop_on_fall: bool = False, stop: StopRule | None = None,
             on_touchdown: TouchdownHook | None = None, resume: LoopState | None = None,
             on_step: StepHook | None = None) -> SimLog:
    """Run ``controller`` on ``plant`` from ``state`` until ``duration`` seconds.

    Args:
        biped: the robot (its rows of (11) flag the simulated torques and wrench).
        plant: the physics engine (``plant.Plant``); its ``dt`` is the control period.
        controller: anything with ``torque(t, state)`` and ``on_impact(t, state)``.
        state: initial single-support state, at t = 0 (ignored when resuming).
        duration: simulated time [s] (the run ends at t = duration, resumed or not).
        pushes: external forces, unknown to the controller.
        stop_on_fall: end the run at the first fall or scuff.
        stop: ends the run when it returns True (e.g. an experiment's verdict is known).
        on_touchdown: told about each touchdown after the controller.
        resume: continue from this point of an earlier run (``run_until``) instead of t = 0;
            plant and controller are restored from it, and the log starts there.
        on_step: told about every plant step, before ``stop`` is asked.

    Raises:
        ParameterError: a non-positive duration.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be positive, got {duration}")
    log = _LogBuilder()
    at = _start(plant, controller, state, pushes, resume)
    _loop(plant, controller, log, at, int(round(duration / plant.dt)), stop_on_fall, stop, on_touchdown, None,
          on_step)
    G, g = biped.constraint_rows(0.0)
    return log.build(at.state, G, g + VIOLATION_SLACK)


def run_until(plant: Plant, controller: Controller, state: State, t_until: float,
              pushes: Sequence[Push] = ()) -> LoopState:
    """Run from ``state`` at t = 0 up to the period that contains ``t_until`` [s], and save the loop there.

    Every run that differs from this one only by what happens from ``t_until`` on (a push
    the controller does not know about, starting then) is identical up to that period;
    ``simulate(..., resume=...)`` continues from the returned point exactly as an
    uninterrupted run would. Plant and controller must provide ``snapshot()`` and
    ``restore(snapshot)`` (``Resumable``).

    Raises:
        ParameterError: a negative ``t_until``.
    """
    if not (np.isfinite(t_until) and t_until >= 0):
        raise ParameterError(f"t_until must be a non-negative time, got {t_until}")
    at = _start(plant, controller, state, pushes, None)
    _loop(plant, controller, _LogBuilder(), at, int(np.ceil(t_until / plant.dt)) + 1, False, None, None, t_until)
    return LoopState(at.t, at.k, at.state, at.touchdowns, at.fallen, plant.snapshot(),  # type: ignore[attr-defined]
                     controller.snapshot())  # type: ignore[attr-defined]


@dataclass
class _At:
    """The loop's running position (a mutable LoopState without the snapshots)."""

    t: float
    k: int
    state: State
    touchdowns: int
    fallen: bool


def _start(plant: Plant, controller: Controller, state: State, pushes: Sequence[Push],
           resume: LoopState | None) -> _At:
    if resume is None:
        plant.reset(state, pushes)
        return _At(0.0, 0, state, 0, False)
    plant.restore(resume.plant, pushes)  # type: ignore[attr-defined]
    controller.restore(resume.controller)  # type: ignore[attr-defined]
    return _At(resume.t, resume.k, resume.state, resume.touchdowns, resume.fallen)


def _loop(plant: Plant, controller: Controller, log: _LogBuilder, at: _At, n_ticks: int, stop_on_fall: bool,
          stop: StopRule | None, on_touchdown: TouchdownHook | None, pause: float | None,
          on_step: StepHook | None = None) -> None:
    """The periods from ``at`` to tick ``n_ticks``; with ``pause``, stop before the period containing it."""
    dt = plant.dt
    info = getattr(controller, "info", None)
    torque = controller.torque
    t, k, current = at.t, at.k, at.state
    while k < n_ticks:
        t_next = (k + 1) * dt
        if pause is not None and t_next > pause:
            break
        u = torque(t, current)
        if not _finite_vector(u):
            log.events.append(Event(t, "invalid_torque", {"why": f"the controller returned torques {u!r}"}))
            at.fallen = True
            break
        try:
            step = plant.step(u, t_next)
        except StateError as exc:  # the plant's own check found its state non-finite (e.g. before an impact)
            if np.shape(u) != (NQ1,):  # torques of the wrong size: the controller's bug, not a diverged plant
                raise
            log.events.append(Event(t, "diverged", {"why": str(exc)}))
            at.fallen = True
            break
        if not _finite(step):
            log.events.append(Event(t, "diverged", {"why": f"the plant's state or wrench became non-finite "
                                                           f"holding u = {u!r} until t = {t_next:.4f} s"}))
            at.fallen = True
            break
        log.add(t, current, u, step, None if info is None else info())
        if on_step is not None:
            on_step(t, u, step)
        events = step.events
        if events:
            at.fallen = at.fallen or any(e.kind in FALL_KINDS for e in events)
        current = step.state
        if step.touchdown is not None:
            log.events.append(_touchdown_event(step.touchdown))
        if events:
            log.events.extend(events)
        if step.touchdown is not None:
            at.touchdowns += 1
            controller.on_impact(step.t, current)
            if on_touchdown is not None:
                on_touchdown(step.touchdown, current, at.touchdowns)
            t = step.t
            if t_next - t <= 1e-12:
                t, k = t_next, k + 1
        else:
            t, k = t_next, k + 1
        if (at.fallen and stop_on_fall) or (stop is not None and stop(step.t, at.touchdowns)):
            break
    at.t, at.k, at.state = t, k, current


def _finite(step: PlantStep) -> bool:
    """Are the state and wrench a plant step reports finite?

    One sum of Python floats: NaN propagates into it, inf too (and inf - inf is NaN), Python's
    float arithmetic raises no floating-point warning on the way, and on these short vectors
    it costs a fraction of numpy's ``isfinite`` or a dot product (both ~1-3 us per tick);
    only finite entries summing past 1e308 would count as non-finite, which no state or wrench
    of a walking robot comes near.
    """
    s, w = step.state, step.wrench
    return math.isfinite(s.x_sole + sum(s.q1.tolist()) + sum(s.dq1.tolist()) + sum(w.tolist()))


def _finite_vector(u: Any) -> bool:
    """``np.all(np.isfinite(u))``, by ``_finite``'s sum for a float vector (what controllers return)."""
    if type(u) is np.ndarray and u.ndim == 1 and u.dtype == np.float64:
        return math.isfinite(sum(u.tolist()))
    return bool(np.all(np.isfinite(u)))


def _touchdown_event(td: Touchdown) -> Event:
    return Event(td.t, "touchdown", {"side": td.side, "step": td.step, "impulse": np.array(td.impulse),
                                     "energy_loss": td.energy_loss})


class _LogBuilder:
    """Collects one row per hold interval and stacks them into a ``SimLog``."""

    def __init__(self) -> None:
        self.infos: list[Any] = []
        self.measured: list[Any] = []
        self.rows: dict[str, list] = {k: [] for k in ("t", "side", "x_sole", "q1", "dq1", "u", "wrench", "push",
                                                      "swing_ankle_torque")}
        self.events: list[Event] = []

    def add(self, t: float, state: State, u: np.ndarray, step: PlantStep, info: Any) -> None:
        r = self.rows
        r["t"].append(t)
        r["side"].append(state.side)
        r["x_sole"].append(state.x_sole)
        r["q1"].append(state.q1)
        r["dq1"].append(state.dq1)
        r["u"].append(u)
        r["wrench"].append(step.wrench)
        r["push"].append(step.push)
        r["swing_ankle_torque"].append(step.swing_ankle_torque)
        self.measured.append(step.plant)
        if info is not None:
            self.infos.append(info)

    def build(self, final: State, G: np.ndarray, g: np.ndarray) -> SimLog:
        a = {key: np.asarray(val) for key, val in self.rows.items()}
        t = a["t"].astype(float)
        u, wrench = a["u"].reshape(-1, NQ1).astype(float), a["wrench"].reshape(-1, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            cop = np.where(wrench[:, 1] > 0, -wrench[:, 2] / wrench[:, 1], np.nan)
        swing_ankle = a["swing_ankle_torque"].astype(float)
        torques = u if G.shape[1] - 3 == NQ1 else np.column_stack([u, np.nan_to_num(swing_ankle)])
        violation = np.any(np.hstack([torques, wrench]) @ G.T > g, axis=1) if len(t) else np.zeros(0, dtype=bool)
        # One 'violation' event where each stretch of violating ticks starts.
        starts = np.flatnonzero(violation & ~np.concatenate([[False], violation[:-1]]))
        events = self.events + [Event(float(t[i]), "violation", {"u": u[i].copy(), "wrench": wrench[i].copy()})
                                for i in starts]
        events.sort(key=lambda e: e.t)  # stable: a violation at a tick precedes what the tick led to
        fields = getattr(self.infos[0], "_fields", ()) if self.infos else ()
        controller = {key: np.asarray([row[i] for row in self.infos]) for i, key in enumerate(fields)}
        names = tuple(self.measured[0]) if self.measured else ()
        plant = {key: np.asarray([row.get(key, np.nan) for row in self.measured]) for key in names}
        return SimLog(t=t, side=a["side"].astype(str), x_sole=a["x_sole"].astype(float),
                      q1=a["q1"].reshape(-1, NQ1), dq1=a["dq1"].reshape(-1, NQ1), u=u,
                      wrench=wrench, cop=cop, push=a["push"].reshape(-1, 2), violation=violation,
                      events=events, controller=controller, final=final, swing_ankle_torque=swing_ankle,
                      plant=plant)


class Simulator:
    """The closed loop on the built-in plant (``rigid.RigidPlant``).

    Args:
        biped: the robot.
        controller: anything with ``torque(t, state)`` and ``on_impact(t, state)``.
        pushes: external forces.
        config: step size and fall criteria.
    """

    def __init__(self, biped: Biped, controller: Controller, pushes: Sequence[Push] = (),
                 config: SimConfig = DEFAULT.sim):
        self.biped = biped
        self.controller = controller
        self.pushes = tuple(pushes)
        self.plant = RigidPlant(biped, config)

    def run(self, state: State, duration: float, stop_on_fall: bool = False,
            stop: StopRule | None = None) -> SimLog:
        """Simulate from ``state`` for ``duration`` seconds (see ``simulate``)."""
        return simulate(self.biped, self.plant, self.controller, state, duration, self.pushes,
                        stop_on_fall=stop_on_fall, stop=stop)
