"""One push, or several, during the walk, and the verdict: recovered or not, and why.

``push_run`` is the paper's protocol (section 5.1, ``docs/protocols.md``): one push of
``PushProtocol.duration`` at the trunk's centre of mass, starting when p2 = phase * T* in
step ``PushProtocol.step``. ``pushes_run`` takes any list of ``Push`` (any start, duration
and (x, z) direction) and judges it the same way.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import check_strategy
from ..errors import ParameterError
from ..model.biped import Biped
from ..reference.protocol import ReferenceFamily
from ..sim.loop import LoopState
from ..sim.plant import Plant
from ..sim.types import Push, SimLog
from .analysis import commanded_violation, joint_limit_excursion, simulated_violation
from .closed_loop import ControllerFactory, run_closed_loop
from .setup import load_setup
from .verdict import PhysicalMonitor, PushMonitor, check_verdict

#: Named push directions and their angle from forward [deg] (counter-clockwise seen from -y).
DIRECTIONS = {"forward": 0.0, "backward": 180.0}


@dataclass
class PushResult:
    """Verdict of one push run (``docs/protocols.md``: "recovered").

    Attributes:
        force: push magnitude [N] (of the first push); impulse = force * duration [N s].
        strategy: the strategy used.
        direction: 'forward', 'backward', or the push's angle from forward [deg].
        recovered: the verdict (``verdict``).
        reason: why not, or 'recovered'.
        steps_after_push: touchdowns after the (last) push ended.
        p1_final, pace_final: p1 [m] and p2_dot at the end.
        commanded_violation: worst violation of (11) by the commanded u and wrench [N or N m].
        physical_violation: worst violation of (11) by the *simulated* wrench, push included.
        joint_limit_excursion: how far a simulated joint went past its URDF position limit [rad]
            (<= 0: inside; ``analysis.joint_limit_excursion``).
        duration: push duration [s].
        pushes: every push of the run.
        log: the simulation log (None unless kept).
        verdict: which verdict ``recovered`` is (``verdict.VERDICTS``).
        foot_tilt: largest |pitch| of the stance foot [rad] (NaN on a plant whose foot is glued flat).
        slip: largest |slide| of the stance foot since it landed [m] (NaN likewise).
    """

    force: float
    strategy: str
    direction: str | float
    recovered: bool
    reason: str
    steps_after_push: int
    p1_final: float
    pace_final: float
    commanded_violation: float
    physical_violation: float
    duration: float
    pushes: tuple[Push, ...] = ()
    joint_limit_excursion: float = float("-inf")
    log: SimLog | None = field(default=None, repr=False)
    verdict: str = "commanded"
    foot_tilt: float = float("nan")
    slip: float = float("nan")

    @property
    def impulse(self) -> float:
        """Impulse of the (first) push [N s]."""
        return self.force * self.duration


def check_number(name: str, value: object) -> None:
    """Raise ``ParameterError`` unless ``value`` is a real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a number, got {value!r}")


def direction_angle(direction: str | float) -> float:
    """The angle [deg] from forward of a named direction or of an angle given in degrees.

    Raises:
        ParameterError: an unknown name or a non-finite angle.
    """
    if isinstance(direction, str):
        if direction not in DIRECTIONS:
            raise ParameterError(f"push direction must be 'forward', 'backward' or an angle in degrees, "
                                 f"got {direction!r}")
        return DIRECTIONS[direction]
    check_number("push direction", direction)
    if not np.isfinite(direction):
        raise ParameterError(f"push direction angle must be finite, got {direction}")
    return float(direction)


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


def check_push_args(force: float, direction: str | float, phase: float, duration: float, strategy: str,
                    verdict: str = "commanded") -> None:
    """Raise ``ParameterError`` on a non-physical push, an unknown strategy or an unknown verdict."""
    check_strategy(strategy)
    check_verdict(verdict)
    for name, value in (("push force", force), ("push phase", phase), ("push duration", duration)):
        check_number(name, value)
    if not (np.isfinite(force) and force >= 0):
        raise ParameterError(f"push force must be a finite non-negative number of newtons, got {force}")
    if not (np.isfinite(duration) and duration > 0):
        raise ParameterError(f"push duration must be a positive number of seconds, got {duration}")
    if not (np.isfinite(phase) and 0.0 <= phase < 1.0):
        raise ParameterError(f"push phase must be in [0, 1), got {phase}")
    direction_angle(direction)


def protocol_push(force: float, T_star: float, direction: str | float = "forward", phase: float | None = None,
                  duration: float | None = None, config: Config = DEFAULT) -> Push:
    """The protocol's push: starting when p2 = phase T* in step ``config.push.step``.

    Before the push the walk is nominal, so p2 = t - (start of the step) and the push
    starts at t = (step - 1 + phase) T*.
    """
    proto = config.push
    phase = proto.phase if phase is None else phase
    duration = proto.duration if duration is None else duration
    start = (proto.step - 1 + phase) * T_star
    angle = direction_angle(direction)
    if angle in (0.0, 180.0):  # exact unit vectors for the named directions
        return Push(float(force), start, duration, (1.0 if angle == 0.0 else -1.0, 0.0))
    return Push.at_angle(float(force), start, duration, angle)


def push_run(force: float, strategy: str = "both", direction: str | float = "forward", phase: float | None = None,
             duration: float | None = None, config: Config = DEFAULT, biped: Biped | None = None,
             family: ReferenceFamily | None = None, keep_log: bool = True,
             controller_factory: ControllerFactory | None = None, plant: Plant | None = None,
             start: LoopState | None = None, verdict: str = "commanded") -> PushResult:
    """One push during the walk, by the protocol, and its verdict.

    Args:
        force: magnitude [N], at the trunk's centre of mass.
        strategy: 'none', 'p1', 'p2' or 'both'.
        direction: 'forward', 'backward', or an angle from forward [deg] in the x-z plane.
        phase: start of the push as a fraction of T* into the step (``PushProtocol.phase``).
        duration: push duration [s] (``PushProtocol.duration``).
        config: gains, step size and the push protocol.
        biped: the robot (with ``family``; both loaded by ``load_setup`` if either is None).
        family: the reference family.
        keep_log: keep the simulation log in the result.
        controller_factory: builds the controller (default: the paper's).
        plant: the physics engine (default: the built-in rigid plant).
        start: the nominal walk saved at the push's start (``closed_loop.walk_until``), to
            resume from instead of walking there again; the log then starts there.
        verdict: 'commanded' (the paper's) or 'physical' (``verdict.VERDICTS``).

    Raises:
        ParameterError: a non-physical push, an unknown strategy or an unknown verdict.
    """
    proto = config.push
    phase = proto.phase if phase is None else phase
    duration = proto.duration if duration is None else duration
    check_push_args(force, direction, phase, duration, strategy, verdict)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    push = protocol_push(force, family.T_star, direction, phase, duration, config)
    result = pushes_run([push], strategy, config, biped, family, keep_log, controller_factory, plant, start, verdict)
    result.direction = direction
    return result


def pushes_run(pushes: Sequence[Push], strategy: str = "both", config: Config = DEFAULT, biped: Biped | None = None,
               family: ReferenceFamily | None = None, keep_log: bool = True,
               controller_factory: ControllerFactory | None = None, plant: Plant | None = None,
               start: LoopState | None = None, verdict: str = "commanded") -> PushResult:
    """Any pushes during the walk, and the verdict once the last one has ended.

    Args:
        pushes: the external forces (any start, duration and direction), unknown to the controller.
        strategy: 'none', 'p1', 'p2' or 'both'.
        config: every setting of the run.
        biped: the robot (loaded with ``family`` by ``load_setup`` if either is missing).
        family: the reference family.
        keep_log: keep the simulation log in the result.
        controller_factory: builds the controller (default: the paper's).
        plant: the physics engine (default: the built-in rigid plant).
        start: resume from this point of the nominal walk (``closed_loop.walk_until``),
            which must lie before the first push starts.
        verdict: 'commanded' (the paper's) or 'physical' (``verdict.VERDICTS``).

    Raises:
        ParameterError: no push, an unknown strategy or verdict, or a start after the first push.
    """
    check_strategy(strategy)
    check_verdict(verdict)
    if not pushes:
        raise ParameterError("pushes_run needs at least one Push")
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    if start is not None and start.t > min(p.start for p in pushes):
        raise ParameterError(f"the walk to resume from is at t = {start.t:.4f} s, after the first push starts")
    proto = config.push
    end = max(p.end for p in pushes)
    monitor = (PushMonitor(biped, family.p1_star, proto, end) if verdict == "commanded" else
               PhysicalMonitor(biped, family.p1_star, family.T_star, proto, config.physical, end))
    horizon = end + (proto.max_steps_after + 1) * 2.0 * family.T_star
    run = run_closed_loop(biped, family, strategy, config, horizon, pushes=pushes, stop=monitor.stop,
                          on_touchdown=monitor.on_touchdown, stop_on_fall=True,
                          controller_factory=controller_factory, plant=plant, resume=start,
                          on_step=monitor.on_step)
    log, ctrl = run.log, run.controller
    reason = monitor.reason
    fell = log.fell()
    if reason is None and fell is not None:
        reason = f"{fell.kind} at t={fell.t:.3f} s: {fell.info.get('why', fell.info)}"
    if reason is None and not monitor.nominal(ctrl):
        reason = (f"not back to nominal after {monitor.steps_after} steps: p1 - p1* = "
                  f"{ctrl.p[0] - family.p1_star:+.4f} m, p2_dot = {ctrl.dp[1]:.3f}")  # type: ignore[attr-defined]
    first = pushes[0]
    return PushResult(force=float(first.force), strategy=strategy, direction=float(
                          np.degrees(np.arctan2(first.direction[1], first.direction[0]))),
                      recovered=reason is None, reason=reason or "recovered", steps_after_push=monitor.steps_after,
                      p1_final=float(ctrl.p[0]), pace_final=float(ctrl.dp[1]),  # type: ignore[attr-defined]
                      commanded_violation=float(np.max(commanded_violation(log, biped))),
                      physical_violation=simulated_violation(log, biped), duration=first.duration,
                      pushes=tuple(pushes), joint_limit_excursion=joint_limit_excursion(log, biped)[0],
                      log=log if keep_log else None, verdict=verdict,
                      foot_tilt=_largest(log, "foot_pitch"), slip=_largest(log, "slip"))


def _largest(log: SimLog, name: str) -> float:
    """Max |log.plant[name]|, NaN when the plant does not measure it."""
    values = log.plant.get(name)
    return float(np.max(np.abs(values))) if values is not None and len(values) else float("nan")
