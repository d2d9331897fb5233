"""The control law: computed torque (13)-(14), regulation (16) and the QP (17) on p_ddot."""

from .controller import STRATEGIES, AdaptiveController, TickInfo, check_strategy
from .qp import AccelerationQP, QPResult, QPStatus

__all__ = ["STRATEGIES", "AccelerationQP", "AdaptiveController", "QPResult", "QPStatus", "TickInfo",
           "check_strategy"]
