"""The reduced coordinates q1 of the paper and the checks every entry point applies to them.

The paper's q1 (section 4.1) are the five *massive* joints of single support,
``[stance ankle, stance knee, stance hip, swing hip, swing knee]``, in the URDF's sign
convention: every joint rotates about +y, a positive knee angle is flexion. x is forward,
z up. The swing foot is kept flat (parallel to the ground), so its ankle angle is a fixed
linear function of q1 and is not a coordinate.
"""

from __future__ import annotations

import numpy as np

from ..errors import StateError

#: The two sides, in the order used everywhere.
SIDES = ("left", "right")
#: Names of the reduced coordinates q1, in order.
Q1_NAMES = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")
#: Number of reduced coordinates.
NQ1 = len(Q1_NAMES)
#: The stance model's joint coordinates are the URDF's with the stance leg reversed:
#: walking the chain from the sole up flips the sign of each stance joint, q' = STANCE_SIGN * q1.
STANCE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0, 1.0])
#: d(swing ankle)/d(q1): the swing foot stays parallel to the ground (section 4.1).
SWING_ANKLE_ROW = np.array([1.0, 1.0, 1.0, -1.0, -1.0])


def check_side(side: str) -> None:
    """Raise ``StateError`` unless ``side`` is 'left' or 'right'."""
    if side not in SIDES:
        raise StateError(f"stance side must be 'left' or 'right', not {side!r}")


def other_side(side: str) -> str:
    """The side that is not ``side``."""
    check_side(side)
    return SIDES[1 - SIDES.index(side)]


def check_vector(name: str, value: object, size: int) -> np.ndarray:
    """Return ``value`` as a float array of shape (size,), or raise a clear ``StateError``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise StateError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} has a non-finite entry: {arr}")
    return arr


def swing_ankle_angle(q1: np.ndarray) -> float:
    """Swing ankle angle [rad] that keeps the swing foot flat (the stance foot being flat)."""
    return float(SWING_ANKLE_ROW @ q1)


def trunk_pitch(q1: np.ndarray) -> float:
    """Trunk pitch [rad] with the stance foot flat (0 = upright, positive leaning forward)."""
    return float(-(q1[0] + q1[1] + q1[2]))
