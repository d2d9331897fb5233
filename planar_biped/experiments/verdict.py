"""The push verdict ("recovered") and the rule that ends a push run (``docs/protocols.md``).

The *commanded* verdict is the paper's (section 5.1): through the whole run the torques and
contact wrench that the control law *commands* comply with (11) (no margin, round-off
``COMPLIANCE_TOL``), no QP fell back to its relaxed solution, the robot did not fall, and
at the end the walk is back at nominal, |p1 - p1*| < ``PushProtocol.p1_tol`` and
|p2_dot - 1| < ``PushProtocol.pace_tol``.

A run ends at the first failure, at the second consecutive nominal touchdown after the
(last) push has ended, or ``PushProtocol.max_steps_after`` touchdowns after it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import PushProtocol
from ..control.qp import QPStatus
from ..model.biped import Biped
from ..sim.types import Touchdown
from .analysis import COMPLIANCE_TOL

#: The verdicts a push run can be judged by: 'commanded', the paper's (this module).
VERDICTS = ("commanded",)


def is_nominal(p1: float, pace: float, p1_star: float, proto: PushProtocol) -> bool:
    """Back at nominal: |p1 - p1*| < p1_tol [m] and |p2_dot - 1| < pace_tol, both two-sided."""
    return abs(p1 - p1_star) < proto.p1_tol and abs(pace - 1.0) < proto.pace_tol


class PushMonitor:
    """Watches a push run and ends it as ``docs/protocols.md`` says.

    Use ``on_touchdown`` and ``stop`` as the closed loop's hooks; afterwards ``reason``
    holds the failure, if any, and ``steps_after`` the touchdowns after the push.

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
