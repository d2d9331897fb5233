"""The flat-foot impact law (6) and the relabelling of the legs.

When the swing foot lands flat, the impulse C^T Lambda acts through it and the old stance
foot lifts off.  With massless feet (the paper's) the ankles cannot deliver an impulsive
torque, so the impulse is a force (Lambda_x, Lambda_z) at the landing ankle.  We solve (6),

    M(q) (qd+ - qd-) = J^T Lambda,     J qd+ = 0,

on the stance model with its base (the old stance foot) freed, J being the landing ankle's
(x, z) Jacobian, then re-express the post-impact state with the landed foot as the new
stance foot.

With massive feet the landing foot is a body of the model (the stance model's sixth
joint): it stops flat, so J is its (x, z, pitch) Jacobian and Lambda gains a moment; the
lifting foot is kept flat by its ankle, which delivers an impulsive torque mu, the
impulse of the swing-ankle constraint:

    M (qd+ - qd-) = J^T Lambda + e_a mu,     J qd+ = 0,     (old stance foot's pitch rate)+ = 0,

e_a the old stance ankle's coordinate (``solve_impact_kkt_massive``). Without mass in the
feet this reduces to the first form (mu = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .coordinates import NQ1, SWING_ANKLE_ROW, check_vector, swing_ankle_angle
from .stance import StanceModel, symmetrise
from .urdf import FootGeometry

# Absolute pitch of [stance shank, stance thigh, trunk, swing thigh, swing shank] from the
# stance model's coordinates [base pitch, q'_1..q'_5] (signs already flipped on the stance leg).
_ABSOLUTE = np.array([
    [1, 1, 0, 0, 0, 0],
    [1, 1, 1, 0, 0, 0],
    [1, 1, 1, 1, 0, 0],
    [1, 1, 1, 1, 1, 0],
    [1, 1, 1, 1, 1, 1],
], dtype=float)
# Relative joint angles (URDF signs) of the relabelled robot from those absolute pitches:
# new stance ankle = -(swing shank), knee = shank - thigh, hip = thigh - trunk, ...
_RELABEL = np.array([
    [0, 0, 0, 0, -1],
    [0, 0, 0, -1, 1],
    [0, 0, -1, 1, 0],
    [0, 1, -1, 0, 0],
    [1, -1, 0, 0, 0],
], dtype=float)
#: Stance-model velocity components kept in the impact solve: all but the base (foot) pitch.
#: The massless stance foot can spin about its ankle without moving any mass, so M is
#: singular along that direction and so is the KKT matrix of (6); the foot is slaved flat
#: after the impact, so its pitch is pinned and the matching row, a combination of the
#: others, dropped.
IMPACT_KEEP = np.array([0, 1, 3, 4, 5, 6, 7])
#: Index of the freed stance foot's pitch in the stance model's velocity.
BASE_PITCH = 2
#: Linear map from (base pitch rate, stance-model joint rates) to the relabelled q1 rates.
RELABEL_VELOCITY = _RELABEL @ _ABSOLUTE
#: Relabelling of the legs at impact as a matrix: q1 after = RELABEL_POSITION @ q1 before.
RELABEL_POSITION = np.array([SWING_ANKLE_ROW, [0, 0, 0, 0, 1], [0, 0, 0, 1, 0], [0, 0, 1, 0, 0],
                             [0, 1, 0, 0, 0]], dtype=float)


def relabel_positions(q1: np.ndarray) -> np.ndarray:
    """Swap the roles of the legs at an impact: the landed swing foot becomes the stance.

    Both feet are flat, so the new stance ankle is the old swing ankle. The map is an
    involution: relabelling twice is the identity.
    """
    return np.array([swing_ankle_angle(q1), q1[4], q1[3], q1[2], q1[1]])


def relabel_velocities(v_plus: np.ndarray) -> np.ndarray:
    """Relabelled q1 rates [rad/s] from the freed stance model's post-impact velocity (base first).

    A massive landing foot's own ankle rate (the model's last entry) is not needed: the
    new stance ankle's rate follows from the still foot and the shank.
    """
    return RELABEL_VELOCITY @ np.concatenate([[v_plus[BASE_PITCH]], v_plus[3:3 + NQ1]])


def solve_impact_kkt(M: np.ndarray, J: np.ndarray, v_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve (6), M (v+ - v-) = J^T Lambda with J v+ = 0, with the foot pitch pinned.

    Args:
        M: mass matrix of the freed stance model (8x8, symmetric).
        J: (x, z) Jacobian of the landing ankle (2x8).
        v_minus: pre-impact velocity (8,), the base at rest.

    Returns:
        (v+ (8,), its base pitch rate 0; Lambda (x, z) [N s]).
    """
    keep = IMPACT_KEEP
    n = len(keep)
    Mk = M[np.ix_(keep, keep)]
    Jk = J[:, keep]
    kkt = np.zeros((n + 2, n + 2))
    kkt[:n, :n] = Mk
    kkt[:n, n:] = -Jk.T
    kkt[n:, :n] = Jk
    rhs = np.concatenate([Mk @ v_minus[keep], np.zeros(2)])
    sol = np.linalg.solve(kkt, rhs)
    v_plus = np.zeros_like(v_minus)
    v_plus[keep] = sol[:n]
    return v_plus, sol[n:]


#: Velocity index of the old stance ankle in the freed stance model (after the base's three).
STANCE_ANKLE = 3


def solve_impact_kkt_massive(M: np.ndarray, J: np.ndarray,
                             v_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve (6) with massive feet: the landing foot stops flat, the lifting foot stays flat.

    Args:
        M: mass matrix of the freed stance model (nv x nv, symmetric), the swing foot's joint last.
        J: (x, z, pitch) Jacobian of the landing foot at its ankle (3 x nv).
        v_minus: pre-impact velocity (nv,), the base at rest.

    Returns:
        (v+ (nv,), Lambda (x [N s], z [N s], moment about y at the landing ankle [N m s]),
        mu, the impulsive torque of the old stance ankle that keeps its foot flat [N m s]).
    """
    n = M.shape[0]
    kkt = np.zeros((n + 4, n + 4))
    kkt[:n, :n] = M
    kkt[:n, n:n + 3] = -J.T
    kkt[STANCE_ANKLE, n + 3] = -1.0
    kkt[n:n + 3, :n] = J
    kkt[n + 3, BASE_PITCH] = 1.0
    rhs = np.concatenate([M @ v_minus, np.zeros(4)])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:n], sol[n:n + 3], float(sol[n + 3])


@dataclass(frozen=True)
class ImpactResult:
    """Outcome of one touchdown.

    Attributes:
        q1: Positions after relabelling: the landed foot is the new stance foot [rad].
        dq1: Post-impact velocities, relabelled [rad/s].
        impulse: (Lambda_x, Lambda_z) on the landing foot, at its ankle [N s].
        liftoff_velocity: (vx, vz) of the old stance foot just after the impact [m/s].
        step: x of the landed sole relative to the old stance sole [m].
        energy_loss: Kinetic energy lost [J] (never negative for a plastic impact).
        impulse_moment: moment of the landing impulse about y at the landing ankle [N m s]
            (0 with massless feet).
        ankle_impulse: impulsive torque of the old stance ankle keeping its foot flat [N m s]
            (0 with massless feet).
        impulse_cop: where the landing impulse's line of action meets the sole, relative to
            the landing sole frame [m] (its centre of pressure).
    """

    q1: np.ndarray
    dq1: np.ndarray
    impulse: np.ndarray
    liftoff_velocity: np.ndarray
    step: float
    energy_loss: float
    impulse_moment: float = 0.0
    ankle_impulse: float = 0.0
    impulse_cop: float = float("nan")

    def violations(self, mu: float, foot: FootGeometry | None = None) -> list[str]:
        """What makes this impact physically inconsistent, empty when it is valid.

        Args:
            mu: friction coefficient [-].
            foot: the landing foot, to check the impulse's centre of pressure lies on it.
        """
        issues = []
        lx, lz = self.impulse
        if lz <= 0.0:
            issues.append(f"the landing impulse pulls (Lambda_z = {lz:.4g} N s)")
        elif abs(lx) > mu * lz:
            issues.append(f"the landing impulse leaves the friction cone (|Lx|/Lz = {abs(lx) / lz:.3f} > {mu})")
        if foot is not None and lz > 0.0 and not foot.heel_x <= self.impulse_cop <= foot.toe_x:
            issues.append(f"the landing impulse's centre of pressure {self.impulse_cop:.4f} m leaves the foot "
                          f"[{foot.heel_x}, {foot.toe_x}] m")
        if self.liftoff_velocity[1] <= 0.0:
            issues.append(f"the old stance foot does not lift off (vz = {self.liftoff_velocity[1]:.4g} m/s)")
        return issues


def impact_solve(stance: StanceModel, q1: np.ndarray,
                 dq1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Solve (6) on the freed stance model.

    Returns:
        (qd-, qd+, Lambda, M, mu): pre- and post-impact velocities of the freed stance model
        (base first), the impulse ((x, z) [N s], then with massive feet the moment about
        the landing ankle [N m s]), the mass matrix, and the lifting foot's ankle impulse
        [N m s] (0 with massless feet).
    """
    model, data = stance.floating, stance.data
    stance.set_state(q1, dq1)
    q = stance.q
    v_minus = stance.v.copy()
    v_minus[:3] = 0.0  # the stance foot was still
    M = symmetrise(pin.crba(model, data, q))
    pin.computeJointJacobians(model, data, q)
    if stance.swing_foot_frame is None:
        pin.updateFramePlacement(model, data, stance.swing_ankle_frame)
        J = pin.getFrameJacobian(model, data, stance.swing_ankle_frame, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
        v_plus, impulse = solve_impact_kkt(M, J, v_minus)
        return v_minus, v_plus, impulse, M, 0.0
    pin.updateFramePlacement(model, data, stance.swing_foot_frame)
    J = pin.getFrameJacobian(model, data, stance.swing_foot_frame, pin.LOCAL_WORLD_ALIGNED)[[0, 2, 4], :]
    v_plus, impulse, mu = solve_impact_kkt_massive(M, J, v_minus)
    return v_minus, v_plus, impulse, M, mu


def impact(stance: StanceModel, q1, dq1) -> ImpactResult:
    """Apply the impact law (6) at touchdown of the swing foot, then relabel the legs.

    Args:
        stance: the stance model of the side that is on the ground *before* the impact.
        q1: pre-impact joint angles [rad].
        dq1: pre-impact joint velocities [rad/s].

    Returns:
        The relabelled post-impact state, with the impulse and the lift-off velocity so that
        the caller can check the impact is physical (``ImpactResult.violations``).
    """
    q1 = check_vector("q1", q1, NQ1)
    dq1 = check_vector("dq1", dq1, NQ1)
    v_minus, v_plus, impulse, M, mu = impact_solve(stance, q1, dq1)
    model, data = stance.floating, stance.data
    energy_loss = 0.5 * (v_minus @ M @ v_minus - v_plus @ M @ v_plus)
    # The old stance foot, slaved flat from now on, moves with its ankle.
    pin.forwardKinematics(model, data, stance.q, v_plus)
    liftoff = pin.getFrameVelocity(model, data, stance.stance_ankle_frame, pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
    step = stance.swing_foot(q1, dq1)[0][0]
    dq1_new = relabel_velocities(v_plus)
    moment = float(impulse[2]) if impulse.size > 2 else 0.0
    lx, lz = float(impulse[0]), float(impulse[1])
    # The impulse's moment about the landing sole, then its centre of pressure there (-m / f_n).
    cop = -(moment + stance.foot.ankle_height * lx) / lz if lz != 0.0 else float("nan")
    return ImpactResult(q1=relabel_positions(q1), dq1=dq1_new, impulse=impulse[:2].copy(), liftoff_velocity=liftoff,
                        step=float(step), energy_loss=float(energy_loss), impulse_moment=moment,
                        ankle_impulse=mu, impulse_cop=float(cop))
