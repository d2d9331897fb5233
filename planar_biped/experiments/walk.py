"""The nominal walk: p1 = p1*, p2_dot = 1, from the preferred gait's initial state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import DEFAULT, Config
from ..control.controller import check_strategy
from ..control.qp import QPStatus
from ..errors import ParameterError
from ..model.biped import Biped
from ..reference.protocol import ReferenceFamily
from ..sim.plant import Plant
from ..sim.types import SimLog
from .analysis import commanded_violation, tracking_error
from .closed_loop import ControllerFactory, run_closed_loop
from .setup import load_setup


@dataclass
class WalkResult:
    """A walk and what it measured.

    Attributes:
        log: the simulation log.
        touchdown_states: (q1, dq1) right after each impact [rad], [rad/s].
        tracking_error: largest |q1 - q1d(p)| over the run [rad].
        commanded_violation: worst violation of (11) by the commanded u and wrench [N or N m].
        relaxed_ticks: ticks where the QP fell back to its least-violating solution.
    """

    log: SimLog
    touchdown_states: list[tuple[np.ndarray, np.ndarray]]
    tracking_error: float
    commanded_violation: float
    relaxed_ticks: int


def steady_walk(n_steps: int = 20, strategy: str = "both", config: Config = DEFAULT,
                biped: Biped | None = None, family: ReferenceFamily | None = None,
                controller_factory: ControllerFactory | None = None, plant: Plant | None = None) -> WalkResult:
    """Walk ``n_steps`` steps of the preferred gait.

    Raises:
        ParameterError: ``n_steps`` is not a positive integer, or an unknown strategy.
    """
    if not (isinstance(n_steps, int) and n_steps >= 1):
        raise ParameterError(f"n_steps must be a positive integer, got {n_steps!r}")
    check_strategy(strategy)
    if biped is None or family is None:
        biped, family = load_setup(config=config)
    # A backstop only (the run stops at the n-th touchdown): room for a walk slower than T* a step.
    duration = 2.0 * (n_steps + 0.5) * family.T_star
    run = run_closed_loop(biped, family, strategy, config, duration, stop=lambda c, t, n: n >= n_steps,
                          controller_factory=controller_factory, plant=plant)
    log = run.log
    return WalkResult(log=log, touchdown_states=[(s.q1.copy(), s.dq1.copy()) for _, s in run.touchdowns],
                      tracking_error=float(np.max(tracking_error(log, family))),
                      commanded_violation=float(np.max(commanded_violation(log, biped))),
                      relaxed_ticks=int(np.sum(log.controller["qp_status"] == QPStatus.RELAXED)))
