"""What a simulation consumes and produces: pushes, touchdowns, events, one plant step, the log."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..model.state import State


@dataclass(frozen=True)
class Push:
    """An external force at the trunk's centre of mass, unknown to the controller.

    Attributes:
        force: magnitude [N], >= 0.
        start: start time [s], >= 0.
        duration: duration [s], > 0.
        direction: unit (x, z) direction in the world; (1, 0) pushes forward, (0, -1) down.
    """

    force: float
    start: float
    duration: float
    direction: tuple[float, float] = (1.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("force", "start", "duration"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ParameterError(f"push {name} must be a finite non-negative number, got {value}")
        if self.duration == 0:
            raise ParameterError("push duration must be positive")
        norm = float(np.hypot(*self.direction))
        if not np.isfinite(norm) or abs(norm - 1.0) > 1e-9:
            raise ParameterError(f"push direction must be a unit (x, z) vector, got {self.direction}")

    @classmethod
    def at_angle(cls, force: float, start: float, duration: float, angle_deg: float) -> Push:
        """A push at an angle in the sagittal plane.

        Args:
            force: magnitude [N].
            start: start time [s].
            duration: how long it acts [s].
            angle_deg: direction from forward, counter-clockwise seen from -y [deg]
                (90 = upward, 180 = backward, 270 = downward).

        Raises:
            ParameterError: a non-finite angle, or an invalid force, start or duration.
        """
        if not np.isfinite(angle_deg):
            raise ParameterError(f"push angle must be finite, got {angle_deg}")
        a = np.radians(angle_deg)
        return cls(force, start, duration, (float(np.cos(a)), float(np.sin(a))))

    @property
    def end(self) -> float:
        """End time [s]."""
        return self.start + self.duration

    @property
    def vector(self) -> np.ndarray:
        """The force (fx, fz) [N] while the push acts."""
        return self.force * np.asarray(self.direction, dtype=float)

    @property
    def impulse(self) -> float:
        """The impulse, force * duration [N s]."""
        return self.force * self.duration


def push_at(pushes: Sequence[Push], t: float) -> np.ndarray | None:
    """Sum of the pushes acting at ``t`` [s] as (fx, fz) [N], or None if none acts."""
    total = None
    for p in pushes:
        if p.start <= t < p.end:
            total = p.vector if total is None else total + p.vector
    return total


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    Attributes:
        t: when [s].
        kind: 'touchdown', 'impact_invalid', 'fall', 'scuff', 'violation', 'landing' (a
            compliant engine's soft impact has settled: its measured impulse, slide, duration),
            or one of ``ABORT_KINDS``: 'invalid_torque' (the controller returned a non-finite
            torque) or 'diverged' (the plant returned a non-finite state or wrench).
        info: details, by kind (e.g. 'why' for a fall).
    """

    t: float
    kind: str
    info: dict[str, Any] = field(default_factory=dict)


#: Event kinds that end a walk: the robot is down.
FALL_KINDS = ("fall", "scuff")
#: Event kinds that end any run, because it cannot go on: non-finite torques from the
#: controller, or a non-finite state or wrench from the plant (the tick is not logged).
ABORT_KINDS = ("invalid_torque", "diverged")


@dataclass(frozen=True)
class Touchdown:
    """A touchdown of the swing foot, as a plant reports it.

    Attributes:
        t: time of first contact [s].
        side: the side that landed (the new stance side).
        step: x of the landed sole relative to the old stance sole [m].
        impulse: (Lambda_x, Lambda_z) of the impact [N s] (NaN when the engine does not model it).
        energy_loss: kinetic energy lost in the impact [J] (NaN when unknown).
    """

    t: float
    side: str
    step: float
    impulse: tuple[float, float] = (float("nan"), float("nan"))
    energy_loss: float = float("nan")


#: No per-tick measurements of a plant's own (the built-in plant has none).
NO_MEASUREMENTS: Mapping[str, Any] = MappingProxyType({})


@dataclass(frozen=True)
class PlantStep:
    """What a plant reports after holding torques over (part of) one control period.

    Attributes:
        t: time reached [s]: the end of the period, or a touchdown inside it.
        state: the state at ``t`` (after the impact's relabelling if a foot landed).
        wrench: the simulated contact wrench (f_t [N], f_n [N], m_y [N m]) at the start of
            the interval, push included.
        push: the external force (fx, fz) [N] acting at the start of the interval.
        touchdown: the touchdown that ended the interval early, if any.
        events: falls, scuffs, invalid impacts detected during the interval.
        swing_ankle_torque: the torque [N m] the plant's swing ankle produced at the start of
            the interval to keep its foot flat (0 for a massless foot; NaN: not reported).
        plant: what this plant measures beyond the state, by name (e.g. the stance foot's
            pitch and slip on a compliant engine), numbers or arrays of a fixed shape, at the
            start of the interval as ``wrench``; the same names every step. The closed loop
            logs them per tick in ``SimLog.plant``.
    """

    t: float
    state: State
    wrench: np.ndarray
    push: np.ndarray
    touchdown: Touchdown | None = None
    events: tuple[Event, ...] = ()
    swing_ankle_torque: float = float("nan")
    plant: Mapping[str, Any] = field(default_factory=lambda: NO_MEASUREMENTS)

    @classmethod
    def unchecked(cls, t: float, state: State, wrench: np.ndarray, push: np.ndarray,
                  touchdown: Touchdown | None = None, events: tuple[Event, ...] = (),
                  swing_ankle_torque: float = float("nan"),
                  plant: Mapping[str, Any] = NO_MEASUREMENTS) -> PlantStep:
        """The same step, built without the frozen dataclass's ``__init__`` (for a plant's every tick).

        A frozen dataclass sets each of its eight fields through ``object.__setattr__``,
        which costs a built-in plant's tick more than its compiled dynamics.
        """
        step = object.__new__(cls)
        step.__dict__.update(t=t, state=state, wrench=wrench, push=push, touchdown=touchdown, events=events,
                             swing_ankle_torque=swing_ankle_torque, plant=plant)
        return step


@dataclass
class SimLog:
    """Everything a run produced, one row per control tick (plus one per impact).

    Attributes:
        t: time at the start of each hold interval [s].
        side: stance side.
        x_sole: world x of the stance sole [m].
        q1, dq1: state at t [rad], [rad/s].
        u: torques held from t on [N m].
        wrench: simulated contact wrench (f_t [N], f_n [N], m_y [N m]) at t, push included.
        cop: centre of pressure relative to the stance sole [m].
        push: external force (fx, fz) acting at t [N].
        violation: True where the simulated u or wrench breaks (11) without margin.
        events: touchdowns, falls, scuffs, violations, in time order.
        controller: per-tick values the controller reports through ``info()``, by field name.
        final: the state at the end of the run.
        swing_ankle_torque: the swing ankle's torque the plant reported at t [N m] (NaN where
            it did not; ``PlantStep.swing_ankle_torque``).
        plant: per-tick measurements the plant reports (``PlantStep.plant``), by name, at t
            as the other rows; empty for the built-in plant. A plant that reports
            ``configuration`` (the trunk-rooted full model's, e.g. MuJoCo's true pose with
            its tilted feet) is played back in it.
    """

    t: np.ndarray
    side: np.ndarray
    x_sole: np.ndarray
    q1: np.ndarray
    dq1: np.ndarray
    u: np.ndarray
    wrench: np.ndarray
    cop: np.ndarray
    push: np.ndarray
    violation: np.ndarray
    events: list[Event]
    controller: dict[str, np.ndarray]
    final: State
    plant: dict[str, np.ndarray] = field(default_factory=dict)
    swing_ankle_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def torques(self, n: int) -> np.ndarray:
        """The simulated torques per tick (rows, n): u, then the swing ankle's when n = 6 (NaN read as 0)."""
        if n == self.u.shape[1]:
            return self.u
        return np.column_stack([self.u, np.nan_to_num(self.swing_ankle_torque)])

    def touchdowns(self) -> list[Event]:
        """The touchdown events, in order."""
        return [e for e in self.events if e.kind == "touchdown"]

    def fell(self) -> Event | None:
        """The first fall or scuff, or the event that aborted the run (``ABORT_KINDS``), if any."""
        return next((e for e in self.events if e.kind in FALL_KINDS + ABORT_KINDS), None)
