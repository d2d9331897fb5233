"""A ``SimLog`` resampled to a fixed frame rate, in the full model's coordinates, for playback.

``resample`` turns a log (one row per control tick, plus one per impact) into a
``Playback``: the trunk-rooted full model's configuration at each frame, the stance foot,
the centre of pressure, the push and the footprints. ``collapse_log`` makes a short log
that needs no reference family, for checking the viewer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model.biped import Biped
from ..model.state import State
from ..sim.loop import ConstantTorque, Simulator
from ..sim.types import Push, SimLog


@dataclass(frozen=True)
class Playback:
    """A log resampled to a fixed frame rate, in the full model's coordinates.

    Attributes:
        fps: frames per second of wall-clock time [1/s].
        speed: simulated seconds per wall-clock second (1 = real time, 0.25 = 4x slower).
        t: simulated time of each frame [s], shape (F,).
        q: configuration of ``biped.full`` at each frame, shape (F, nq).
        side: stance side at each frame.
        x_sole: world x of the stance sole [m].
        cop: world x of the centre of pressure [m]; NaN where the foot carries no load.
        push: push force (fx, fz) [N] to draw at each frame (see ``resample``'s ``push_hold``).
        push_point: world (x, z) of the trunk's centre of mass [m].
        footprints: (appearance time [s], world x of the sole [m], side) for each stance foot.
    """

    fps: float
    speed: float
    t: np.ndarray
    q: np.ndarray
    side: np.ndarray
    x_sole: np.ndarray
    cop: np.ndarray
    push: np.ndarray
    push_point: np.ndarray
    footprints: list[tuple[float, float, str]] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        """Number of frames [-]."""
        return len(self.t)

    def frame_time(self, k: int) -> float:
        """Wall-clock time [s] of frame k in the animation (what meshcat's animator seeks)."""
        return k / self.fps


def resample(biped: Biped, log: SimLog, fps: float = 60.0, speed: float = 1.0, push_hold: float = 0.15) -> Playback:
    """Resample ``log`` to ``fps`` frames per wall-clock second, played ``speed`` times real time.

    The full model's configuration is continuous across impacts (only velocities jump and
    the legs swap roles), so it is interpolated linearly between log rows: the plant's own
    (``SimLog.plant['configuration']``) where it reports one, else the single-support pose
    of each row with the stance foot flat on the floor; the stance side,
    sole, CoP and push are held from the last row at or before each frame (an impact adds a
    row at the impact instant, which then wins).

    Args:
        biped: the robot the log was simulated with (its full model is posed).
        log: the simulation log to play.
        fps: frame rate [1/s], > 0.
        speed: playback speed factor [-], > 0.
        push_hold: a push of 25 ms would show in one or two frames at real time, so the
            arrow is drawn at a frame if the push acted within the last
            ``max(frame period, push_hold)`` of *wall-clock* time [s].

    Raises:
        ParameterError: a non-positive ``fps`` or ``speed``, a negative ``push_hold``, or an
            empty log.
    """
    for name, value in (("fps", fps), ("speed", speed)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a positive number, got {value}")
    if not (np.isfinite(push_hold) and push_hold >= 0):
        raise ParameterError(f"push_hold must be a non-negative number of seconds, got {push_hold}")
    if len(log.t) == 0:
        raise ParameterError("the log is empty: nothing to play")
    rows_t, rows_side, rows_x, rows_q1 = log.t, log.side, log.x_sole, log.q1
    rows_cop, rows_push = log.cop, log.push
    # A run stopped by a touchdown ends on the tick before it; its last row is then the
    # post-impact state (log.final) at the impact instant, so the last landing shows.
    touchdowns = log.touchdowns()
    if touchdowns and touchdowns[-1].t > log.t[-1] + 1e-12:
        f = log.final
        rows_t = np.append(log.t, touchdowns[-1].t)
        rows_side = np.append(log.side, f.side)
        rows_x = np.append(log.x_sole, f.x_sole)
        rows_q1 = np.vstack([log.q1, f.q1])
        rows_cop = np.append(log.cop, np.nan)  # its wrench is not simulated
        rows_push = np.vstack([log.push, np.zeros(2)])
    n_rows = len(rows_t)
    q_rows = np.array([biped.full_state(s, x, q1)[0] for s, x, q1 in zip(rows_side, rows_x, rows_q1, strict=True)])
    measured = log.plant.get("configuration")
    if measured is not None:  # the plant's own pose (e.g. MuJoCo's, feet tilted as they were)
        q_rows[: len(measured)] = measured
    duration = float(rows_t[-1] - rows_t[0])
    # The last frame is the last row (clipped there: its interval may be shorter than the others).
    n_frames = int(np.ceil(duration / speed * fps - 1e-9)) + 1
    t = np.minimum(rows_t[0] + np.arange(n_frames) * speed / fps, rows_t[-1])
    # Row at or before each frame; side="right" picks the post-impact row of a duplicated time.
    idx = np.clip(np.searchsorted(rows_t, t, side="right") - 1, 0, n_rows - 1)
    nxt = np.minimum(idx + 1, n_rows - 1)
    span = rows_t[nxt] - rows_t[idx]
    w = np.where(span > 0, (t - rows_t[idx]) / np.where(span > 0, span, 1.0), 0.0)
    q = (1 - w)[:, None] * q_rows[idx] + w[:, None] * q_rows[nxt]
    # Rows pushed within the hold window before each frame (in simulated time).
    hold = max(1.0 / fps, push_hold) * speed
    pushed = np.linalg.norm(rows_push, axis=1) > 0
    push = np.zeros((n_frames, 2))
    for k, tk in enumerate(t):
        window = np.flatnonzero(pushed & (rows_t <= tk + 1e-12) & (rows_t > tk - hold))
        if window.size:
            push[k] = rows_push[window[-1]]
    side = rows_side[idx]
    x_sole = rows_x[idx]
    com = np.array([biped.stance[s].points(q1)["trunk_com"] for s, q1 in zip(side, rows_q1[idx], strict=True)])
    push_point = com + np.column_stack([x_sole, np.zeros(n_frames)])
    changes = np.flatnonzero((rows_side[1:] != rows_side[:-1]) | (rows_x[1:] != rows_x[:-1])) + 1
    footprints = [(float(rows_t[i]), float(rows_x[i]), str(rows_side[i])) for i in (0, *changes)]
    return Playback(fps=float(fps), speed=float(speed), t=t, q=q, side=side, x_sole=x_sole,
                    cop=x_sole + rows_cop[idx], push=push, push_point=push_point, footprints=footprints)


def collapse_log(biped: Biped, duration: float = 0.6, push: float = 300.0) -> SimLog:
    """A short deterministic log needing no reference family, to check the viewer.

    Zero torques from a bent-knee stance, a forward push of ``push`` [N] at the trunk COM
    from 0.1 s to 0.15 s, one touchdown.  Meant for checking the viewer
    (``scripts/play.py --run collapse``, the browser test).

    Args:
        biped: the robot.
        duration: simulated time [s].
        push: push magnitude [N]; 0 for none.
    """
    q1 = np.array([0.1, 0.2, -0.3, -0.35, 0.6])  # [rad]: trunk upright, swing foot 1.7 cm up
    sim = Simulator(biped, ConstantTorque(), (Push(push, 0.1, 0.05),) if push > 0 else ())
    return sim.run(State("left", 0.0, q1, np.zeros(5)), duration)
