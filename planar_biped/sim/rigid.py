"""The built-in plant: single support integrated with RK4, touchdown events and the impact law (6).

Each control period the plant holds the torques it is given (zero-order hold) and
integrates the reduced dynamics (7) with RK4. Integration intervals are split where a push
starts or ends, so a push of any duration is applied exactly. When the swing foot crosses
the ground the crossing time is located inside the period (touchdown times are not
quantised to ``dt``), the impact law (6) is applied and the legs are relabelled; the plant
then returns, and the closed loop asks the controller for new torques at the impact
instant. Falls, scuffs and invalid impacts are reported as events.

The stance foot is glued flat: this plant shares the controller's exact model, which is
what makes it the reference for the paper's experiments (and what an independent engine,
with a real contact model, can be compared against).

Two implementations of the same plant, chosen by ``RigidPlant(..., compiled=...)``:

* compiled (the default): one numba call per control period (``model.compiled.plant_step``)
  does the RK4 stages, the push's generalised force, the simulated wrench and the heights
  the touchdown and fall checks need, on planar articulated-body dynamics generated at run
  time from the Pinocchio stance model's own parameters (and tested equal to
  ``pin.aba``/``pin.rnea``/``pin.crba``);
* Pinocchio (``compiled=False``), the reference the tests compare the compiled one against:
  the integrator works in the stance model's own coordinates q' = STANCE_SIGN * q1 so that a
  stage costs one ``pin.aba`` call.

Both split intervals at push boundaries the same way, locate touchdowns with the same
Illinois iteration and apply the same impact law; they differ by round-off only (about
1e-15 per step, which a touchdown located to ``SimConfig.event_tol`` = 1e-12 s keeps below
~1e-11 rad; at 1e-9 s it became ~1e-9 rad, enough to move steady walking's tracking error in
its 4th digit).

The swing foot is held flat by an ideal holonomic constraint (its ankle angle is
``coordinates.swing_ankle_angle(q1)``). A massless foot needs no torque for it; a massive
one gets from its ankle, like from a perfectly stiff position servo, exactly the torque the
constraint needs (``StanceModel.accelerations``), which the plant reports in
``PlantStep.swing_ankle_torque``. The torques the plant is given are the five of q1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numba import njit

from ..config import DEFAULT, SimConfig
from ..errors import ParameterError, StateError
from ..model.biped import Biped
from ..model.compiled import CompiledStance, plant_step
from ..model.coordinates import NQ1, SIDES, STANCE_SIGN, other_side
from ..model.impact import impact
from ..model.stance import StanceModel
from ..model.state import State
from .types import Event, PlantStep, Push, Touchdown, push_at


@njit(cache=True)
def rk4_stage(q, v, v_prev, k_prev, c):
    """An RK4 stage of q_ddot = f(q, q_dot): (q + c v_prev, v + c k_prev).

    Args:
        q: positions at the start of the step [rad].
        v: velocities at the start of the step [rad/s].
        v_prev: the previous stage's velocities [rad/s].
        k_prev: the previous stage's accelerations [rad/s^2].
        c: the stage's offset, h/2 or h [s].
    """
    qs = np.empty_like(q)
    vs = np.empty_like(v)
    for i in range(q.shape[0]):
        qs[i] = q[i] + c * v_prev[i]
        vs[i] = v[i] + c * k_prev[i]
    return qs, vs


@njit(cache=True)
def rk4_combine(q, v, v2, v3, v4, k1, k2, k3, k4, h):
    """The RK4 step from the four stages' velocities and accelerations.

    Args:
        q: positions at the start of the step [rad].
        v: velocities at the start of the step, the first stage's [rad/s].
        v2: the second stage's velocities [rad/s].
        v3: the third stage's velocities [rad/s].
        v4: the fourth stage's velocities [rad/s].
        k1: the first stage's accelerations [rad/s^2].
        k2: the second stage's accelerations [rad/s^2].
        k3: the third stage's accelerations [rad/s^2].
        k4: the fourth stage's accelerations [rad/s^2].
        h: step size [s].

    Returns:
        (q, v) at the end of the step.
    """
    qn = np.empty_like(q)
    vn = np.empty_like(v)
    w = h / 6.0
    for i in range(q.shape[0]):
        qn[i] = q[i] + w * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        vn[i] = v[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return qn, vn


#: The push over an interval without one: (fx, fz) [N] and "acts" = 0, read-only.
_NO_PUSH = np.zeros(3)
_NO_PUSH.flags.writeable = False
_NO_PUSHES = _NO_PUSH.reshape(1, 3)
#: The push vector reported for a tick without one [N], read-only (shared by every such tick).
_ZERO_PUSH = np.zeros(2)
_ZERO_PUSH.flags.writeable = False


class RigidPlant:
    """The built-in plant (``plant.Plant``): rigid flat-foot contact, exact impacts, RK4.

    Args:
        biped: the robot.
        config: step size, fall criteria and event accuracy.
        compiled: integrate with the compiled kernels (``model.compiled``) rather than
            through Pinocchio's Python binding; the two agree to round-off.

    Raises:
        ParameterError: a non-positive step size.
    """

    def __init__(self, biped: Biped, config: SimConfig = DEFAULT.sim, compiled: bool = True):
        if not (np.isfinite(config.dt) and config.dt > 0):
            raise ParameterError(f"dt must be positive, got {config.dt}")
        self.biped = biped
        self.config = config
        self.dt = config.dt
        self.compiled = compiled
        self.pushes: tuple[Push, ...] = ()
        self.t = 0.0
        # Each plant has its own kernels' workspaces (the kernels overwrite them).
        self._kernels = {s: CompiledStance(biped.stance[s]) for s in SIDES} if compiled else {}
        # The kernels' model arguments, per side, in ``plant_step``'s order (one tuple, not seven lookups).
        self._model_args = {s: (k.tree, k.geometry, k.meta, k.consts, k.ws, k.vecs, k.mats)
                            for s, k in self._kernels.items()}
        self._h = np.zeros(1)

    def reset(self, state: State, pushes: Sequence[Push] = ()) -> None:
        """Start at ``state`` at t = 0."""
        self.pushes = tuple(pushes)
        self.t = 0.0
        self.side, self.x_sole = state.side, state.x_sole
        self.stance = self.biped.stance[state.side]
        self.q1, self.dq1 = state.q1.copy(), state.dq1.copy()
        self.peak = self.stance.heights(state.q1)[0]  # the swing foot's highest point this step [m]
        self.fallen = False

    def snapshot(self) -> tuple:
        """The plant's state, for ``sim.loop.run_until`` (pushes are not part of it)."""
        return (self.t, self.side, self.x_sole, self.q1.copy(), self.dq1.copy(), self.peak, self.fallen)

    def restore(self, snapshot: tuple, pushes: Sequence[Push] = ()) -> None:
        """Continue from a ``snapshot()``, with ``pushes`` to apply from then on."""
        self.pushes = tuple(pushes)
        self.t, self.side, self.x_sole, q1, dq1, self.peak, self.fallen = snapshot
        self.q1, self.dq1 = q1.copy(), dq1.copy()
        self.stance = self.biped.stance[self.side]

    def state(self) -> State:
        """The current state (its arrays are the plant's own, never changed in place)."""
        return State.unchecked(self.side, self.x_sole, self.q1, self.dq1)

    def step(self, u: np.ndarray, t_end: float) -> PlantStep:
        """Hold ``u`` [N m] from ``self.t`` until ``t_end`` [s] or the touchdown inside it."""
        if self.compiled:
            return self._step_compiled(u, t_end)
        u = np.asarray(u, dtype=float)
        if u.shape != (NQ1,) or not np.isfinite(u.sum()):
            raise StateError(f"the controller returned invalid torques {u!r} at t = {self.t:.6f} s")
        t, stance = self.t, self.stance
        q, v = STANCE_SIGN * self.q1, STANCE_SIGN * self.dq1
        tau = STANCE_SIGN * u if stance.nj == NQ1 else np.append(STANCE_SIGN * u, 0.0)
        first: list = []
        q_new, v_new = self._rk4(stance, q, v, tau, t, t_end, first)
        push = push_at(self.pushes, t) if self.pushes else None
        wrench, ankle = self._wrench(stance, q, v, first[0], push)
        push_vector = np.zeros(2) if push is None else push
        height, hip, knee = stance.heights(STANCE_SIGN * q_new)
        if height < 0.0 and self.peak >= self.config.touchdown_rise:
            touchdown, events = self._touchdown(t, t_end, lambda c: self._rk4(stance, q, v, tau, t, c),
                                                lambda qv: self._height(stance, qv[0]), q, v)
            return PlantStep(touchdown.t, self.state(), wrench, push_vector, touchdown, events, ankle)
        self.q1, self.dq1, self.t = STANCE_SIGN * q_new, STANCE_SIGN * v_new, t_end
        return self._advanced(t_end, height, hip, knee, wrench, push_vector, ankle)

    def _step_compiled(self, u: np.ndarray, t_end: float) -> PlantStep:
        """``step`` on the compiled kernels: one call per interval, touchdowns aside."""
        if type(u) is not np.ndarray or u.dtype != np.float64:
            u = np.asarray(u, dtype=float)
        if u.shape != (NQ1,):
            raise StateError(f"the controller returned invalid torques {u!r} at t = {self.t:.6f} s")
        t, q1, dq1 = self.t, self.q1, self.dq1
        if self.pushes:
            hs, forces = self._pieces(t, t_end)
            push = push_at(self.pushes, t)
            push0 = _NO_PUSH if push is None else np.array([push[0], push[1], 1.0])
            push_vector = _ZERO_PUSH if push is None else push
        else:
            hs, forces, push0, push_vector = self._h, _NO_PUSHES, _NO_PUSH, _ZERO_PUSH
            hs[0] = t_end - t
        q_new, v_new, wrench = np.empty(NQ1), np.empty(NQ1), np.empty(3)
        ankle, height, hip, knee, finite = plant_step(*self._model_args[self.side], q1, dq1, u, hs, forces, push0,
                                                      True, q_new, v_new, wrench)
        if not finite:
            raise StateError(f"the controller returned invalid torques {u!r} at t = {self.t:.6f} s")
        if height < 0.0 and self.peak >= self.config.touchdown_rise:
            model = self._model_args[self.side]

            def motion(c: float) -> tuple[np.ndarray, np.ndarray, float]:
                hs_c, forces_c = self._pieces(t, c)
                q_c, v_c = np.empty(NQ1), np.empty(NQ1)
                _, h_c, _, _, _ = plant_step(*model, q1, dq1, u, hs_c, forces_c, _NO_PUSH, False, q_c, v_c,
                                             np.empty(3))
                return q_c, v_c, h_c

            touchdown, events = self._touchdown(t, t_end, motion, lambda m: m[2], STANCE_SIGN * q1,
                                                STANCE_SIGN * dq1, compiled=True)
            return PlantStep(touchdown.t, self.state(), wrench, push_vector, touchdown, events, ankle)
        self.q1, self.dq1, self.t = q_new, v_new, t_end
        return self._advanced(t_end, height, hip, knee, wrench, push_vector, ankle)

    def _pieces(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The interval's pieces [s] split at push boundaries, and each piece's push (fx, fz, acts) [N]."""
        cuts = self._boundaries(t0, t1) if self.pushes else [t0, t1]
        hs = np.empty(len(cuts) - 1)
        forces = np.zeros((len(cuts) - 1, 3))
        for i, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
            hs[i] = b - a
            push = push_at(self.pushes, 0.5 * (a + b)) if self.pushes else None
            if push is not None:
                forces[i] = (push[0], push[1], 1.0)
        return hs, forces

    def _advanced(self, t_end: float, height: float, hip: float, knee: float, wrench: np.ndarray,
                  push_vector: np.ndarray, ankle: float) -> PlantStep:
        """The step that reached ``t_end`` without a touchdown: the peak, the fall check, the report."""
        if height > self.peak:
            self.peak = height
        events: tuple[Event, ...] = ()
        if not self.fallen and (height < 0.0 or hip < self.config.hip_min_height or knee < 0.0):
            fall = self._fall_check(t_end, height, hip, knee)
            if fall is not None:
                events, self.fallen = (fall,), True
        return PlantStep.unchecked(t_end, State.unchecked(self.side, self.x_sole, self.q1, self.dq1), wrench,
                                   push_vector, None, events, ankle)

    def _wrench(self, stance: StanceModel, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                push: np.ndarray | None) -> tuple[np.ndarray, float]:
        """The contact wrench (8) and the swing ankle's torque [N m] at the start of the interval (push included).

        The swing ankle's torque is 0 for a massless foot.
        """
        stance.q[3:] = stance.joints(q)
        stance.v[3:] = stance.joints(v)
        stance.a[3:] = stance.joints(a)
        full = pin.rnea(stance.floating, stance.data, stance.q, stance.v, stance.a)
        stance.a[3:] = 0.0
        if push is not None:
            full = full - stance.push_jacobian_floating(push)
        return full[:3].copy(), (float(full[-1]) if stance.nj > NQ1 else 0.0)

    def _touchdown(self, t0: float, t1: float, motion, height, q: np.ndarray, v: np.ndarray,
                   compiled: bool = False) -> tuple[Touchdown, tuple[Event, ...]]:
        """Locate the touchdown in (t0, t1], apply the impact law (6) and relabel the legs.

        ``motion(c)`` integrates from (t0, q, v) to c and ``height(motion(c))`` is the swing
        sole's height there [m]; with ``compiled`` the motion's state is in URDF signs.
        """
        t_c, state_c = self._locate_touchdown(t0, t1, motion, height, self._height(self.stance, q))
        q_c, v_c = (state_c[0], state_c[1]) if compiled else (STANCE_SIGN * state_c[0], STANCE_SIGN * state_c[1])
        result = impact(self.stance, q_c, v_c)
        landed = other_side(self.side)
        touchdown = Touchdown(t_c, landed, result.step, (float(result.impulse[0]), float(result.impulse[1])),
                              result.energy_loss)
        problems = result.violations(self.biped.contact.mu, self.biped.foot)
        # A physical check, reported like a violation of (11), not a fall: e.g. an impulse on
        # the friction cone's edge leaves it under a tiny tracking error.
        events = (Event(t_c, "impact_invalid", {"why": problems}),) if problems else ()
        self.side, self.stance = landed, self.biped.stance[landed]
        self.x_sole += result.step
        self.q1, self.dq1 = result.q1, result.dq1
        self.peak = 0.0
        self.t = t_c
        return touchdown, events

    # -- integration in stance-model coordinates ---------------------------------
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
            stance.q[3:] = stance.joints(q)
            tau = tau + stance.trunk_com_jacobian()[:, 3:].T @ push
        if stance.nj == NQ1:
            return pin.aba(stance.fixed, stance.fixed_data, q, v, tau)
        return stance.accelerations(q, v, tau)[0]

    def _rk4(self, stance, q, v, tau, t0, t1, first=None):
        """Integrate from t0 to t1 under constant tau, split at push boundaries.

        ``first``, if given, is a list that receives the acceleration at (t0, q, v).
        """
        cuts = self._boundaries(t0, t1) if self.pushes else (t0, t1)
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            h = b - a
            push = push_at(self.pushes, 0.5 * (a + b)) if self.pushes else None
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
        return stance.heights(STANCE_SIGN * q)[0]

    def _locate_touchdown(self, t0: float, t1: float, motion, height, fa: float) -> tuple[float, tuple]:
        """Find the time in (t0, t1] where the swing sole reaches the ground (Illinois method).

        Returns:
            (the time [s], ``motion`` there).
        """
        a, b = t0, t1
        mb = motion(t1)
        fb = height(mb)
        side = 0
        best = (b, mb)
        for _ in range(100):
            if b - a <= self.config.event_tol:
                break
            c = b - fb * (b - a) / (fb - fa)
            if not a < c < b:
                c = 0.5 * (a + b)
            mc = motion(c)
            fc = height(mc)
            if fc <= 0.0:
                b, fb, best = c, fc, (c, mc)
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
        return best

    def _fall_check(self, t: float, swing_height: float, hip: float, knee: float) -> Event | None:
        if swing_height < 0.0:
            return Event(t, "scuff", {"height": swing_height})
        if hip < self.config.hip_min_height:
            return Event(t, "fall", {"why": f"hip at {hip:.3f} m, below {self.config.hip_min_height} m"})
        if knee < 0.0:
            return Event(t, "fall", {"why": f"a knee touches the ground (z = {knee:.3f} m)"})
        return None
