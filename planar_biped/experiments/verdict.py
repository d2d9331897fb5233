"""The push verdicts ("recovered") and the rule that ends a push run (``docs/protocols.md``).

Two verdicts, by name (``VERDICTS``):

* ``'commanded'``, the paper's (section 5.1, ``PushMonitor``): through the whole run the
  torques and contact wrench that the control law *commands* comply with (11) (no margin,
  round-off ``COMPLIANCE_TOL``), no QP fell back to its relaxed solution, the robot did not
  fall, and at the end the walk is back at nominal, |p1 - p1*| < ``PushProtocol.p1_tol`` and
  |p2_dot - 1| < ``PushProtocol.pace_tol``.
* ``'physical'`` (``PhysicalMonitor``): what the *simulated* robot did. It did not fall
  (hip height, knees, trunk pitch within ``PhysicalVerdict.trunk_pitch``, a touchdown at
  least every ``PhysicalVerdict.step_gap`` T*), its stance foot held: on a plant that
  measures the foot (``PlantStep.plant`` has ``foot_pitch`` and ``slip``, e.g. MuJoCo) it
  neither tipped beyond ``PhysicalVerdict.foot_tilt`` nor slipped beyond
  ``PhysicalVerdict.slip``; on the rigid plant, whose foot is glued flat, the simulated
  torques and wrench, push included, comply with (11) throughout; and the walk is back at
  nominal at the end, as for the commanded verdict. What the controller commands and
  whether its QP relaxed do not count.

A run ends at the first failure, at the second consecutive nominal touchdown after the
(last) push has ended, or ``PushProtocol.max_steps_after`` touchdowns after it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import PhysicalVerdict, PushProtocol
from ..control.qp import QPStatus
from ..errors import ParameterError
from ..model.biped import Biped
from ..model.coordinates import trunk_pitch
from ..sim.types import FALL_KINDS, PlantStep, Touchdown
from .analysis import COMPLIANCE_TOL

#: The verdicts a push run can be judged by.
VERDICTS = ("commanded", "physical")


def check_verdict(verdict: str) -> str:
    """Return ``verdict`` if it is one of ``VERDICTS``, else raise ``ParameterError``."""
    if verdict not in VERDICTS:
        raise ParameterError(f"unknown verdict {verdict!r}: choose one of {', '.join(VERDICTS)}")
    return verdict


def is_nominal(p1: float, pace: float, p1_star: float, proto: PushProtocol) -> bool:
    """Back at nominal: |p1 - p1*| < p1_tol [m] and |p2_dot - 1| < pace_tol, both two-sided."""
    return abs(p1 - p1_star) < proto.p1_tol and abs(pace - 1.0) < proto.pace_tol


class PushMonitor:
    """Watches a push run, judges it by the *commanded* verdict and ends it as ``docs/protocols.md`` says.

    Use ``on_touchdown``, ``on_step`` and ``stop`` as the closed loop's hooks; afterwards
    ``reason`` holds the failure, if any, and ``steps_after`` the touchdowns after the push.

    Args:
        biped: the robot (its rows of (11) judge the commanded torques and wrench).
        p1_star: the preferred step length [m].
        proto: the protocol's tolerances and step limit.
        push_end: when the last push ends [s]; touchdowns before it do not count.
    """

    def __init__(self, biped: Biped, p1_star: float, proto: PushProtocol, push_end: float):
        self.p1_star, self.proto, self.push_end = p1_star, proto, push_end
        # (11) without margin, acting on the controller's commanded [lambda; u'].
        self._G, self._g = biped.constraint_rows_rnea(0.0)
        self.reason: str | None = None
        self.steps_after = 0
        self.streak = 0
        self.done = False

    def on_step(self, t: float, u: np.ndarray, step: PlantStep) -> None:
        """Nothing: the commanded verdict reads the controller (``stop``), not the plant."""

    def nominal(self, controller: Any) -> bool:
        """Is the controller's walk back at nominal?"""
        return is_nominal(float(controller.p[0]), float(controller.dp[1]), self.p1_star, self.proto)

    def on_touchdown(self, controller: Any, touchdown: Touchdown, n: int) -> None:
        """Count the touchdowns after the push and the streak of nominal ones."""
        if touchdown.t <= self.push_end:
            return
        self.steps_after += 1
        self.streak = self.streak + 1 if self.nominal(controller) else 0
        self.done = self.streak >= 2 or self.steps_after >= self.proto.max_steps_after

    def stop(self, controller: Any, t: float, n: int) -> bool:
        """Judge the tick just run; True ends the run (verdict known, or the run is complete)."""
        info = controller.info()
        worst = float(np.max(self._G @ info.commanded - self._g))
        if info.qp_status == QPStatus.RELAXED:
            self.reason = (f"QP (17) infeasible at t={t:.3f} s: the least-violating p_ddot breaks (11) "
                           f"by {max(worst, 0.0):.3g}")
        elif not np.isfinite(worst):  # NaN compares False with everything: judge it explicitly
            self.reason = f"commanded u/wrench not finite at t={t:.3f} s"
        elif worst > COMPLIANCE_TOL:
            self.reason = f"commanded u/wrench violate (11) by {worst:.3g} at t={t:.3f} s"
        return self.done or self.reason is not None


class PhysicalMonitor(PushMonitor):
    """Watches a push run, judges it by the *physical* verdict and ends it as ``docs/protocols.md`` says.

    Args:
        biped: the robot (its rows of (11) judge the simulated torques and wrench of a
            plant that does not measure its stance foot).
        p1_star: the preferred step length [m].
        T_star: the preferred step's duration [s] (the unit of ``PhysicalVerdict.step_gap``).
        proto: the protocol's tolerances and step limit.
        criteria: the physical thresholds.
        push_end: when the last push ends [s]; touchdowns before it do not count.
    """

    def __init__(self, biped: Biped, p1_star: float, T_star: float, proto: PushProtocol,
                 criteria: PhysicalVerdict, push_end: float):
        super().__init__(biped, p1_star, proto, push_end)
        self.criteria = criteria
        self.max_gap = criteria.step_gap * T_star
        # (11) without margin, acting on the simulated [u; lambda].
        self._G_sim, self._g_sim = biped.constraint_rows(0.0)
        # The gap between steps counts from the push's end on: a run resumed from a saved
        # walk (which has not seen the earlier touchdowns) is judged as one from rest.
        self.last_step = push_end

    def on_touchdown(self, controller: Any, touchdown: Touchdown, n: int) -> None:
        """Count the touchdowns after the push; remember when the last one came."""
        self.last_step = max(self.last_step, touchdown.t)
        super().on_touchdown(controller, touchdown, n)

    def on_step(self, t: float, u: np.ndarray, step: PlantStep) -> None:
        """Judge what the plant did over the tick that started at ``t`` [s]."""
        if self.reason is not None:
            return
        c = self.criteria
        fall = next((e for e in step.events if e.kind in FALL_KINDS), None)
        pitch = trunk_pitch(step.state.q1)
        measured = step.plant
        if fall is not None:
            self.reason = f"{fall.kind} at t={fall.t:.3f} s: {fall.info.get('why', fall.info)}"
        elif abs(pitch) > c.trunk_pitch:
            self.reason = f"fall at t={step.t:.3f} s: trunk pitch {pitch:.2f} rad beyond {c.trunk_pitch:.2f} rad"
        elif step.t - self.last_step > self.max_gap:
            self.reason = (f"no touchdown for {step.t - self.last_step:.3f} s at t={step.t:.3f} s "
                           f"(more than {c.step_gap:g} T*): the walk stopped")
        elif "foot_pitch" in measured and "slip" in measured:
            if abs(measured["foot_pitch"]) > c.foot_tilt:
                self.reason = (f"stance foot tipped at t={step.t:.3f} s: pitch {measured['foot_pitch']:+.3f} rad "
                               f"beyond {c.foot_tilt:g} rad")
            elif abs(measured["slip"]) > c.slip:
                self.reason = (f"stance foot slipped at t={step.t:.3f} s: {measured['slip'] * 1e3:+.1f} mm "
                               f"beyond {c.slip * 1e3:g} mm")
        else:
            worst = float(np.max(self._G_sim @ np.concatenate([u, step.wrench]) - self._g_sim))
            if worst > COMPLIANCE_TOL:
                self.reason = f"simulated u/wrench violate (11) by {worst:.3g} at t={t:.3f} s"

    def stop(self, controller: Any, t: float, n: int) -> bool:
        """True ends the run: the verdict is known, or the run is complete."""
        return self.done or self.reason is not None
