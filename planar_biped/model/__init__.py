"""The robot model: descriptions and URDF loading, the stance models (7)-(8), the rows (9)-(11), the impact (6).

Pinocchio computes every dynamic quantity; ``casadi_twin`` (imported on demand, it needs
CasADi) re-expresses the same model symbolically for the gait optimiser.
"""

from .biped import Biped
from .constraints import centre_of_pressure, constraint_rows, to_rnea_order
from .coordinates import (
    NQ1,
    Q1_NAMES,
    SIDES,
    STANCE_SIGN,
    SWING_ANKLE_ROW,
    check_side,
    check_vector,
    other_side,
    swing_ankle_angle,
    trunk_pitch,
)
from .impact import ImpactResult, impact, impact_solve, relabel_positions, relabel_velocities
from .spec import BUILTIN, FootSpec, LegNames, RobotSpec, load_spec
from .stance import ReducedDynamics, StanceModel, joint_signs, symmetrise
from .state import State
from .urdf import FootGeometry, load_full_model, planar_root

__all__ = [
    "BUILTIN", "NQ1", "Q1_NAMES", "SIDES", "STANCE_SIGN", "SWING_ANKLE_ROW", "Biped", "FootGeometry", "FootSpec",
    "ImpactResult", "LegNames", "ReducedDynamics", "RobotSpec", "StanceModel", "State", "centre_of_pressure",
    "check_side", "check_vector", "constraint_rows", "impact", "impact_solve", "joint_signs", "load_full_model",
    "load_spec", "other_side", "planar_root", "relabel_positions", "relabel_velocities", "swing_ankle_angle",
    "symmetrise", "to_rnea_order", "trunk_pitch",
]
