"""Fixed-step simulator of single support with touchdown events and impact maps.

Each control period ``dt`` the simulator asks the controller for torques, holds them
(zero-order hold) and integrates the reduced dynamics (7) with RK4.  Integration
intervals are split where a push starts or ends, so a push of any duration is applied
exactly.  When the swing foot crosses the ground the crossing time is located inside
the step (touchdown times are not quantised to ``dt``), the impact law (6) is applied,
the legs are relabelled and the controller is asked for new torques at the impact
instant.  Falls and violations of (11) are flagged and logged; the run stops at a fall
only if asked to.

The integrator works in the stance model's own coordinates q' = S q1 so that a stage
costs one ``pin.aba`` call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin

from .config import DEFAULT, SimConfig
from .errors import ParameterError
from .impact import ImpactResult, impact
from .kernels import rk4_combine, rk4_stage
from .model import _STANCE_SIGN, NQ1, Biped, StanceModel, check_side, check_vector, other_side


@dataclass(frozen=True)
class State:
    """A single-support state.

    Attributes:
        side: stance side, 'left' or 'right'.
        x_sole: world x of the stance sole [m].
        q1: reduced coordinates [rad] (see ``model.Q1_NAMES``).
        dq1: their rates [rad/s].
    """

    side: str
    x_sole: float
    q1: np.ndarray
    dq1: np.ndarray

    @classmethod
    def _trusted(cls, side: str, x_sole: float, q1: np.ndarray, dq1: np.ndarray) -> State:
        # The simulator's own states are valid by construction; skip the checks in the hot loop.
        state = object.__new__(cls)
        object.__setattr__(state, "side", side)
        object.__setattr__(state, "x_sole", x_sole)
        object.__setattr__(state, "q1", q1)
        object.__setattr__(state, "dq1", dq1)
        return state

    def __post_init__(self):
        check_side(self.side)
        object.__setattr__(self, "q1", check_vector("q1", self.q1, NQ1))
        object.__setattr__(self, "dq1", check_vector("dq1", self.dq1, NQ1))
        if not np.isfinite(self.x_sole):
            raise ParameterError(f"x_sole must be finite, got {self.x_sole}")


@dataclass(frozen=True)
class Push:
    """An external force at the trunk's centre of mass, unknown to the controller.

    Attributes:
        force: magnitude [N], >= 0.
        start: start time [s].
        duration: duration [s], > 0.
        direction: unit (x, z) direction in the world; (1, 0) pushes forward.
    """

    force: float
    start: float
    duration: float
    direction: tuple[float, float] = (1.0, 0.0)

    def __post_init__(self):
        for name in ("force", "start", "duration"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ParameterError(f"push {name} must be a finite non-negative number, got {value}")
        if self.duration == 0:
            raise ParameterError("push duration must be positive")
        norm = float(np.hypot(*self.direction))
        if not np.isfinite(norm) or abs(norm - 1.0) > 1e-9:
            raise ParameterError(f"push direction must be a unit (x, z) vector, got {self.direction}")

    @property
    def end(self) -> float:
        return self.start + self.duration

    @property
    def vector(self) -> np.ndarray:
        """The force (fx, fz) [N] while the push acts."""
        return self.force * np.asarray(self.direction, dtype=float)


@dataclass(frozen=True)
class Event:
    """Something that happened during a run.

    kind is one of 'touchdown', 'impact_invalid', 'fall', 'scuff', 'violation'.
    """

    t: float
    kind: str
    info: dict = field(default_factory=dict)


class Controller(Protocol):
    """What the simulator needs from a controller."""

    def torque(self, t: float, state: State) -> np.ndarray:
        """Joint torques u [N m] to hold over the next control period."""

    def on_impact(self, t: float, state: State, result: ImpactResult) -> None:
        """Called right after an impact, with the relabelled state."""


class ConstantTorque:
    """The trivial controller: always the same torques (zero by default)."""

    def __init__(self, u: np.ndarray | None = None):
        self.u = np.zeros(NQ1) if u is None else check_vector("u", u, NQ1)

    def torque(self, t: float, state: State) -> np.ndarray:
        return self.u

    def on_impact(self, t: float, state: State, result: ImpactResult) -> None:
        pass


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
        events: touchdowns, falls, scuffs, violations.
        controller: per-tick values the controller reports through ``info()``, by ``INFO_KEYS``.
        final: the state at the end of the run.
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

    def touchdowns(self) -> list[Event]:
        return [e for e in self.events if e.kind == "touchdown"]

    def fell(self) -> Event | None:
        """The first fall or scuff, if any."""
        return next((e for e in self.events if e.kind in ("fall", "scuff")), None)


class Simulator:
    """Fixed-step simulator of the biped.

    Args:
        biped: the robot.
        controller: anything with ``torque(t, state)`` and ``on_impact(t, state, result)``;
            if it has ``info()`` returning a tuple of numbers/arrays named by its
            ``INFO_KEYS``, those are logged each tick too.
        pushes: external forces.
        config: step size and fall criteria.
    """

    def __init__(self, biped: Biped, controller: Controller, pushes: tuple[Push, ...] = (),
                 config: SimConfig = DEFAULT.sim):
        if not (np.isfinite(config.dt) and config.dt > 0):
            raise ParameterError(f"dt must be positive, got {config.dt}")
        self.biped = biped
        self.controller = controller
        self.pushes = tuple(pushes)
        self.config = config
        self._G_rnea, self._g = biped.constraint_rows_rnea(0.0)

    # -- integration in stance-model coordinates ---------------------------------
    def _push_at(self, t: float) -> np.ndarray | None:
        total = None
        for p in self.pushes:
            if p.start <= t < p.end:
                total = p.vector if total is None else total + p.vector
        return total

    def _boundaries(self, t0: float, t1: float) -> list[float]:
        cuts = {t0, t1}
        for p in self.pushes:
            for b in (p.start, p.end):
                if t0 < b < t1:
                    cuts.add(b)
        return sorted(cuts)

    @staticmethod
    def _accel(stance: StanceModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
               push: np.ndarray | None) -> np.ndarray:
        if push is not None:
            stance._q[3:] = q
            tau = tau + stance._trunk_com_jacobian()[:, 3:].T @ push
        return pin.aba(stance.fixed, stance.fixed_data, q, v, tau)

    def _rk4(self, stance, q, v, tau, t0, t1, first=None):
        """Integrate from t0 to t1 under constant tau, split at push boundaries.

        ``first``, if given, is a list that receives the acceleration at (t0, q, v).
        """
        cuts = self._boundaries(t0, t1) if self.pushes else (t0, t1)
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            h = b - a
            push = self._push_at(0.5 * (a + b)) if self.pushes else None
            k1 = self._accel(stance, q, v, tau, push)
            if first is not None and a == t0:
                first.append(k1)
            q2, v2 = rk4_stage(q, v, v, k1, 0.5 * h)
            k2 = self._accel(stance, q2, v2, tau, push)
            q3, v3 = rk4_stage(q, v, v2, k2, 0.5 * h)
            k3 = self._accel(stance, q3, v3, tau, push)
            q4, v4 = rk4_stage(q, v, v3, k3, h)
            k4 = self._accel(stance, q4, v4, tau, push)
            q, v = rk4_combine(q, v, v2, v3, v4, k1, k2, k3, k4, h)
        return q, v

    @staticmethod
    def _height(stance: StanceModel, q: np.ndarray) -> float:
        return stance.heights(_STANCE_SIGN * q)[0]

    def _locate_touchdown(self, stance, q, v, tau, t0, t1) -> tuple[float, np.ndarray, np.ndarray]:
        """Find the time in (t0, t1] where the swing sole reaches the ground (Illinois method)."""
        a, b = t0, t1
        fa = self._height(stance, q)
        qb, vb = self._rk4(stance, q, v, tau, t0, t1)
        fb = self._height(stance, qb)
        side = 0
        best = (b, qb, vb)
        for _ in range(100):
            if b - a <= self.config.event_tol:
                break
            c = b - fb * (b - a) / (fb - fa)
            if not a < c < b:
                c = 0.5 * (a + b)
            qc, vc = self._rk4(stance, q, v, tau, t0, c)
            fc = self._height(stance, qc)
            if fc <= 0.0:
                b, fb, best = c, fc, (c, qc, vc)
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
        return best

    # -- the run ----------------------------------------------------------------------
    def run(self, state: State, duration: float, stop_on_fall: bool = False,
            stop: Callable[[float, int], bool] | None = None) -> SimLog:
        """Simulate from ``state`` for ``duration`` seconds.

        Args:
            state: initial single-support state, at t = 0.
            duration: simulated time [s].
            stop_on_fall: end the run at the first fall or scuff.
            stop: called after every hold interval and every impact with (t, touchdowns so
                far); returning True ends the run (e.g. an experiment's verdict is known).
        """
        if not (np.isfinite(duration) and duration > 0):
            raise ParameterError(f"duration must be positive, got {duration}")
        cfg = self.config
        n_ticks = int(round(duration / cfg.dt))
        log = _LogBuilder(getattr(self.controller, "info", None), getattr(self.controller, "INFO_KEYS", ()))
        side, x_sole = state.side, state.x_sole
        stance = self.biped.stance[side]
        q, v = _STANCE_SIGN * state.q1, _STANCE_SIGN * state.dq1
        peak = stance.heights(state.q1)[0]
        n_touchdowns = 0
        in_violation = fallen = False
        t, k = 0.0, 0
        G, g = self._G_rnea, self._g + 1e-9
        sign = _STANCE_SIGN
        torque = self.controller.torque
        while k < n_ticks:
            # One hold interval [t, t_next); an impact inside it ends the interval early and
            # the controller is asked again at the impact instant.
            t_next = (k + 1) * cfg.dt
            current = State._trusted(side, x_sole, sign * q, sign * v)
            u = np.asarray(torque(t, current), dtype=float)
            if u.shape != (NQ1,) or not np.isfinite(u.sum()):
                raise ParameterError(f"controller returned invalid torques {u!r} at t = {t:.6f} s")
            tau = sign * u
            first: list = []
            q_new, v_new = self._rk4(stance, q, v, tau, t, t_next, first)
            # The contact wrench the held torques produce at t (push included), from rnea.
            push = self._push_at(t) if self.pushes else None
            stance._q[3:] = q
            stance._v[3:] = v
            stance._a[3:] = first[0]
            full = pin.rnea(stance.floating, stance.data, stance._q, stance._v, stance._a)
            stance._a[3:] = 0.0
            if push is not None:
                full = full - stance.push_jacobian_floating(push)
            violated = bool((G @ full > g).any())
            log.add(t, current, u, full[:3], push, violated)
            if violated and not in_violation:
                log.events.append(Event(t, "violation", {"u": u.copy(), "wrench": full[:3].copy()}))
            in_violation = violated

            height, hip, knee = stance.heights(_STANCE_SIGN * q_new)
            if height < 0.0 and peak >= cfg.touchdown_rise:
                t_c, q_c, v_c = self._locate_touchdown(stance, q, v, tau, t, t_next)
                result = impact(stance, _STANCE_SIGN * q_c, _STANCE_SIGN * v_c)
                n_touchdowns += 1
                log.events.append(Event(t_c, "touchdown", {"side": other_side(side), "step": result.step,
                                                           "impulse": result.impulse,
                                                           "energy_loss": result.energy_loss}))
                problems = result.violations(self.biped.contact.mu)
                if problems:
                    # A physical check, reported like a violation of (11), not a fall: e.g. an
                    # impulse on the friction cone's edge leaves it under a tiny tracking error.
                    log.events.append(Event(t_c, "impact_invalid", {"why": problems}))
                side = other_side(side)
                stance = self.biped.stance[side]
                x_sole += result.step
                q, v = _STANCE_SIGN * result.q1, _STANCE_SIGN * result.dq1
                peak = 0.0
                t = t_c
                after = State(side, x_sole, result.q1, result.dq1)
                self.controller.on_impact(t_c, after, result)
                if (fallen and stop_on_fall) or (stop is not None and stop(t_c, n_touchdowns)):
                    break
                if t_next - t_c <= 1e-12:
                    t, k = t_next, k + 1
                continue
            q, v = q_new, v_new
            t, k = t_next, k + 1
            peak = max(peak, height)
            if not fallen:
                fall = self._fall_check(t, height, hip, knee)
                if fall is not None:
                    log.events.append(fall)
                    fallen = True
            if (fallen and stop_on_fall) or (stop is not None and stop(t, n_touchdowns)):
                break
        return log.build(State(side, x_sole, _STANCE_SIGN * q, _STANCE_SIGN * v))

    def _fall_check(self, t: float, swing_height: float, hip: float, knee: float) -> Event | None:
        if swing_height < 0.0:
            return Event(t, "scuff", {"height": swing_height})
        if hip < self.config.hip_min_height:
            return Event(t, "fall", {"why": f"hip at {hip:.3f} m, below {self.config.hip_min_height} m"})
        if knee < 0.0:
            return Event(t, "fall", {"why": f"a knee touches the ground (z = {knee:.3f} m)"})
        return None


class _LogBuilder:
    """Collects one row per hold interval and stacks them into a SimLog."""

    def __init__(self, info: Callable[[], tuple] | None, keys: tuple[str, ...]):
        self.info = info if keys else None
        self.keys = keys
        self.infos: list[tuple] = []
        self.rows: dict[str, list] = {k: [] for k in ("t", "side", "x_sole", "q1", "dq1", "u", "wrench",
                                                       "push", "violation")}
        self.events: list[Event] = []

    def add(self, t, state: State, u, wrench, push, violated) -> None:
        r = self.rows
        r["t"].append(t)
        r["side"].append(state.side)
        r["x_sole"].append(state.x_sole)
        r["q1"].append(state.q1)
        r["dq1"].append(state.dq1)
        r["u"].append(u)
        r["wrench"].append(wrench)
        r["push"].append(np.zeros(2) if push is None else push)
        r["violation"].append(violated)
        if self.info is not None:
            self.infos.append(self.info())

    def build(self, final: State) -> SimLog:
        a = {key: np.asarray(val) for key, val in self.rows.items()}
        wrench = a["wrench"].reshape(-1, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            cop = np.where(wrench[:, 1] > 0, -wrench[:, 2] / wrench[:, 1], np.nan)
        return SimLog(t=a["t"].astype(float), side=a["side"].astype(str), x_sole=a["x_sole"].astype(float),
                      q1=a["q1"].reshape(-1, NQ1), dq1=a["dq1"].reshape(-1, NQ1), u=a["u"].reshape(-1, NQ1),
                      wrench=wrench, cop=cop, push=a["push"].reshape(-1, 2),
                      violation=a["violation"].astype(bool), events=self.events,
                      controller={key: np.asarray([row[i] for row in self.infos])
                                  for i, key in enumerate(self.keys)}, final=final)
