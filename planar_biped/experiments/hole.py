"""The hole (section 5.2): lengthen the step by ``delta`` from the start of a step.

The paper's choice moves the reference of (16) from p1* to p1* + delta; for comparison,
``mode='instant'`` also switches p1 itself at once, the alternative the paper argues against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import check_strategy
from ..control.qp import QPStatus
from ..errors import ParameterError
from ..model.biped import Biped
from ..reference.protocol import ReferenceFamily
from ..sim.plant import Plant
from ..sim.types import SimLog, Touchdown
from .analysis import COMPLIANCE_TOL, commanded_violation, tracking_error
from .closed_loop import ControllerFactory, run_closed_loop
from .push import check_number
from .setup import load_setup


@dataclass
class HoleResult:
    """Section 5.2: lengthen the step by ``delta`` at the start of a step.

    Attributes:
        p1_target: p1* + delta [m].
        p1_final: p1 at the end [m].
        convergence_seconds: from the switch until |p1 - target| < 2 mm for good [s] (nan if never).
        violations: ticks where the commanded u/wrench broke (11) or the QP was relaxed.
        tracking_error_rad: max |q1 - q1d| 'between_impacts' and 'at_impacts' (within
            ControlConfig.impact_window after a touchdown) [rad].
        fell: why it fell, or None.
    """

    mode: str
    delta: float
    p1_target: float
    p1_final: float
    convergence_seconds: float
    violations: int
    tracking_error_rad: dict[str, float]
    switch_time: float
    fell: str | None
    log: SimLog = field(repr=False)


def hole_run(delta: float = 0.10, mode: str = "reference", n_steps: int = 8, strategy: str = "both",
             config: Config = DEFAULT, biped: Biped | None = None, family: ReferenceFamily | None = None,
             controller_factory: ControllerFactory | None = None, plant: Plant | None = None) -> HoleResult:
    """Lengthen the step by ``delta`` [m] from the start of the 3rd step.

    The switch happens at the start of step ``config.push.step`` (3 by default).

    Args:
        delta: change of the step length p1* + delta [m]; the target must lie in
            ``config.control.p1_domain``.
        mode: 'reference' moves the reference of (16) (the paper's choice); 'instant'
            also switches p1 itself at once (the alternative the paper argues against).
        n_steps: touchdowns after which the run ends (more than ``config.push.step``).
        strategy: 'none', 'p1', 'p2' or 'both'.
        config: gains, step size and the protocol's step.
        biped: the robot (with ``family``; both loaded by ``load_setup`` if either is None).
        family: the reference family.
        controller_factory: builds the controller (default: the paper's).
        plant: the physics engine (default: the built-in rigid plant).

    Raises:
        ParameterError: an unknown mode or strategy, a non-finite ``delta`` or one that leaves
            the family's domain, or too few steps.
    """
    if mode not in ("reference", "instant"):
        raise ParameterError(f"mode must be 'reference' or 'instant', got {mode!r}")
    check_number("delta", delta)
    if not (isinstance(n_steps, int) and n_steps > config.push.step):
        raise ParameterError(f"n_steps must be an integer above {config.push.step}: the step lengthens "
                             f"from step {config.push.step} on, got {n_steps!r}")
    check_strategy(strategy)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    lo, hi = config.control.p1_domain
    target = family.p1_star + delta
    if not (np.isfinite(delta) and lo <= target <= hi):
        raise ParameterError(f"delta {delta} m takes p1 to {target:.3f} m, outside the family's domain "
                             f"[{lo}, {hi}] m")
    switch = config.push.step - 1
    switched: dict = {}

    def at_touchdown(ctrl: Any, touchdown: Touchdown, n: int) -> None:
        if n == switch:
            ctrl.set_reference(target)
            if mode == "instant":
                ctrl.set_p1(target)  # the switch the paper argues against (section 5.2)
            switched["t"] = touchdown.t

    run = run_closed_loop(biped, family, strategy, config, (n_steps + 0.5) * family.T_star * 1.5,
                          stop=lambda c, t, n: n >= n_steps, on_touchdown=at_touchdown,
                          controller_factory=controller_factory, plant=plant)
    log = run.log
    c = log.controller
    t_switch = switched.get("t", float("nan"))
    p1 = c["p"][:, 0]
    off = np.abs(p1 - target) >= config.push.p1_tol
    after = log.t >= t_switch
    bad = np.nonzero(off & after)[0]
    converged = not off[-1]
    conv = float(log.t[bad[-1] + 1] - t_switch) if converged and len(bad) else (0.0 if converged else float("nan"))
    impact_times = np.array([td.t for td, _ in run.touchdowns])
    near = np.zeros(len(log.t), dtype=bool)
    for ti in impact_times:
        near |= (log.t >= ti) & (log.t < ti + config.control.impact_window)
    err = tracking_error(log, family)
    violations = int(np.sum((commanded_violation(log, biped) > COMPLIANCE_TOL) | (c["qp_status"] == QPStatus.RELAXED)))
    fell = log.fell()
    return HoleResult(mode=mode, delta=delta, p1_target=target, p1_final=float(p1[-1]), convergence_seconds=conv,
                      violations=violations,
                      tracking_error_rad={"between_impacts": float(np.max(err[~near], initial=0.0)),
                                          "at_impacts": float(np.max(err[near], initial=0.0))},
                      switch_time=t_switch, fell=None if fell is None else f"{fell.kind}: {fell.info}", log=log)
