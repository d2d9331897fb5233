"""Planar rigid-body dynamics in CasADi SX, generated from a Pinocchio model's own tree.

PyPI's ``pin`` wheel ships no ``pinocchio.casadi``, yet the gait optimiser needs the
dynamics (7)-(8) and the impact law (6) as symbolic expressions with exact derivatives.
Rather than keep a second, hand-typed copy of the robot, this module walks the
``pin.Model`` (``parents``, ``jointPlacements``, ``inertias``, joint types, ``gravity``)
and emits a planar recursive Newton-Euler algorithm (RNEA) and forward kinematics in
the x-z plane.  Only prismatic-x, prismatic-z and revolute-y joints (possibly composed)
are accepted; anything else raises ``RobotModelError``, since the planar algebra would
silently be wrong.  The tests prove ``rnea`` equal to ``pin.rnea`` to 1e-9.

Planar conventions: a point is (x, z); a rotation by ``theta`` about +y maps a local
(x, z) to (cos x + sin z, -sin x + cos z); ``omega`` about +y moves a point at r by
omega * (r_z, -r_x); the moment about +y of a force F at r is r_z F_x - r_x F_z.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..errors import RobotModelError
from .impact import BASE_PITCH, IMPACT_KEEP, relabel_velocities, solve_impact_kkt, solve_impact_kkt_massive
from .planar import PlanarElements


class PlanarTree(PlanarElements):
    """The kinematic tree of a planar ``pin.Model`` (``planar.PlanarElements``), as CasADi expressions.

    Args:
        model: a Pinocchio model whose joints are PX, PZ, RY or composites of them, all
            placements rotating about y only, and gravity in the x-z plane.

    Raises:
        RobotModelError: the model is not planar in that sense.
    """

    # -- forward kinematics ------------------------------------------------------------
    def _frames(self, q) -> list[tuple]:
        """World (angle, x, z) of every elementary joint's output frame."""
        out: list[tuple] = []
        for el in self.elements:
            th, x, z = (0.0, 0.0, 0.0) if el.parent < 0 else out[el.parent]
            x, z = _moved(th, x, z, el.placement.x, el.placement.z)
            th = th + el.placement.angle
            qi = q[el.iv]
            if el.kind == "RY":
                th = th + qi
            else:
                dx, dz = (qi, 0.0) if el.kind == "PX" else (0.0, qi)
                x, z = _moved(th, x, z, dx, dz)
            out.append((th, x, z))
        return out

    def frame_point(self, q, frame_name: str):
        """World (x, z) [m] of a Pinocchio frame's origin, as a 2-vector expression."""
        return self.frame_pose(q, frame_name)[:2]

    def frame_pose(self, q, frame_name: str):
        """World (x [m], z [m], pitch about +y [rad]) of a Pinocchio frame, as a 3-vector expression."""
        end, p = self.frame(frame_name)
        th, x, z = (0.0, 0.0, 0.0) if end < 0 else self._frames(q)[end]
        x, z = _moved(th, x, z, p.x, p.z)
        return ca.vertcat(x, z, th + p.angle)

    # -- inverse dynamics ---------------------------------------------------------------
    def rnea(self, q, v, a):
        """Generalised forces tau = M(q) a + C(q, v) v + g(q), the planar RNEA.

        Same coordinates, signs and units as ``pin.rnea`` on the Pinocchio model [N], [N m].
        """
        n = len(self.elements)
        frames = self._frames(q)
        # Gravity enters as an upward acceleration of the world (the classical RNEA trick).
        base = (0.0, 0.0, 0.0, 0.0, 0.0, -self.gravity[0], -self.gravity[1])
        kin: list[tuple] = []  # per element: omega, alpha, v (x, z), a (x, z) of its origin
        for i, el in enumerate(self.elements):
            if el.parent < 0:
                th0, x0, z0 = 0.0, 0.0, 0.0
                w, al, vx, vz, ax, az = 0.0, 0.0, base[3], base[4], base[5], base[6]
            else:
                th0, x0, z0 = frames[el.parent]
                w, al, vx, vz, ax, az = kin[el.parent]
            th, x, z = frames[i]
            rx, rz = x - x0, z - z0  # from the parent origin to this origin, world
            vx, vz, ax, az = _rigid(w, al, vx, vz, ax, az, rx, rz)
            qd, qdd = v[el.iv], a[el.iv]
            if el.kind == "RY":
                w, al = w + qd, al + qdd
            else:
                # Prismatic: relative velocity along the axis, plus Coriolis 2 omega x v_rel.
                ex, ez = _axis(th, el.kind)
                vx, vz = vx + qd * ex, vz + qd * ez
                cx, cz = _cross(w, qd * ex, qd * ez)
                ax, az = ax + qdd * ex + 2 * cx, az + qdd * ez + 2 * cz
            kin.append((w, al, vx, vz, ax, az))
        # Backward pass: force and moment (about each origin) transmitted by each joint.
        fx = [0.0] * n
        fz = [0.0] * n
        my = [0.0] * n
        for i in range(n - 1, -1, -1):
            el = self.elements[i]
            th, x, z = frames[i]
            if el.body:
                inertia = self.model.inertias[el.body]
                m = float(inertia.mass)
                cx, cz = _rotate(th, float(inertia.lever[0]), float(inertia.lever[2]))
                w, al, _, _, ax, az = kin[i]
                acx, acz = _rigid(w, al, 0.0, 0.0, ax, az, cx, cz)[2:]
                Fx, Fz = m * acx, m * acz
                fx[i] = fx[i] + Fx
                fz[i] = fz[i] + Fz
                my[i] = my[i] + float(inertia.inertia[1, 1]) * al + _moment(cx, cz, Fx, Fz)
            if el.parent >= 0:
                p = el.parent
                px, pz = frames[p][1], frames[p][2]
                fx[p] = fx[p] + fx[i]
                fz[p] = fz[p] + fz[i]
                my[p] = my[p] + my[i] + _moment(x - px, z - pz, fx[i], fz[i])
        tau: list[Any] = [None] * self.nv  # one entry per elementary joint, filled below
        for i, el in enumerate(self.elements):
            if el.kind == "RY":
                tau[el.iv] = my[i]
            else:
                ex, ez = _axis(frames[i][0], el.kind)
                tau[el.iv] = fx[i] * ex + fz[i] * ez
        return ca.vertcat(*tau)


def _rotate(th, x, z):
    c, s = ca.cos(th), ca.sin(th)
    return c * x + s * z, -s * x + c * z


def _moved(th, x0, z0, x, z):
    rx, rz = _rotate(th, x, z)
    return x0 + rx, z0 + rz


def _axis(th, kind: str):
    return _rotate(th, 1.0, 0.0) if kind == "PX" else _rotate(th, 0.0, 1.0)


def _cross(w, rx, rz):
    """Cross product omega x r of omega about +y and r in the x-z plane."""
    return w * rz, -w * rx


def _moment(rx, rz, Fx, Fz):
    """y-moment of a force F applied at r."""
    return rz * Fx - rx * Fz


def _rigid(w, al, vx, vz, ax, az, rx, rz):
    """Velocity and acceleration of a point at r on a body moving with (omega, alpha, v, a)."""
    wx, wz = _cross(w, rx, rz)
    tx, tz = _cross(al, rx, rz)
    nx, nz = _cross(w, wx, wz)
    return vx + wx, vz + wz, ax + tx + nx, az + tz + nz


class StanceFunctions:
    """CasADi functions of single support and of the impact, from a ``StanceModel``.

    All take and return the reduced coordinates q1 in URDF signs, like ``StanceModel``.
    With massive feet the model's sixth joint, the swing ankle, follows q1 (its row of
    ``StanceModel.S``) and its torque ends u.

    Attributes:
        inverse_dynamics: (q1, dq1, ddq1) -> (u [N m] (nj), lambda (f_t [N], f_n [N], m_y [N m])),
            the dynamics (7)-(8) with the stance foot still.
        swing_sole: (q1, dq1) -> (position (x, z) [m], velocity [m/s]) of the swing sole
            relative to the stance sole; the foot is flat, so it moves with the swing ankle.
        impact_terms: q1 -> (M (nv x nv) [kg, kg m, kg m^2], J_land, J_lift (2 x nv)): the
            freed stance model's mass matrix, the Jacobian of the landing foot (its ankle's
            (x, z), and with massive feet its pitch) and the (x, z) Jacobian of the old stance
            ankle, the ingredients of the impact law (6).
        massive_feet: whether the landing foot is a body (``impact.solve_impact_kkt_massive``).
        n_impulse: entries of the landing impulse Lambda (2, or 3 with its moment).
    """

    def __init__(self, stance, stance_sign: np.ndarray, ankle_height: float):
        model = stance.floating
        tree = PlanarTree(model)
        n1 = len(stance_sign)
        nb = model.nv - stance.nj  # base DOF of the freed stance foot
        q1 = ca.SX.sym("q1", n1)
        dq1 = ca.SX.sym("dq1", n1)
        ddq1 = ca.SX.sym("ddq1", n1)
        S = ca.DM(stance.S)  # q' = S q1, the swing ankle slaved when it is a joint
        zeros = ca.SX.zeros(nb)
        q = ca.vertcat(zeros, S @ q1)
        v = ca.vertcat(zeros, S @ dq1)
        a = ca.vertcat(zeros, S @ ddq1)
        tau = tree.rnea(q, v, a)
        # With the base still, its generalised force is the contact wrench (C2 = I, (8)).
        sign = ca.DM(stance.joint_sign)
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q1, dq1, ddq1],
                                            [sign * tau[nb:], tau[:nb]], ["q1", "dq1", "ddq1"], ["u", "lam"])
        ankle = tree.frame_point(q, "swing_ankle")
        sole = ankle - ca.DM([0.0, ankle_height])
        self.swing_sole = ca.Function("swing_sole", [q1, dq1], [sole, ca.jtimes(sole, q1, dq1)],
                                      ["q1", "dq1"], ["pos", "vel"])
        self.massive_feet = stance.massive_feet
        qf = ca.SX.sym("q", model.nq)
        af = ca.SX.sym("a", model.nv)
        Mf = ca.jacobian(tree.rnea(qf, ca.SX.zeros(model.nv), af), af)
        landing = tree.frame_pose(qf, "swing_foot") if self.massive_feet else tree.frame_point(qf, "swing_ankle")
        Jland = ca.jacobian(landing, qf)
        Jlift = ca.jacobian(tree.frame_point(qf, "stance_ankle_frame"), qf)
        full = ca.Function("terms", [qf], [ca.substitute(Mf, af, ca.SX.zeros(model.nv)), Jland, Jlift])
        self.impact_terms = ca.Function("impact_terms", [q1], full.call([q]), ["q1"], ["M", "J_land", "J_lift"])
        self.nb = nb
        self.nj = stance.nj
        self.n_impulse = 3 if self.massive_feet else 2
        self.S = np.asarray(stance.S, dtype=float)
        pitch = [el.iv for el in tree.elements if el.iv < nb and el.kind == "RY"]
        if pitch != [BASE_PITCH]:
            raise RobotModelError("the stance model's base must have exactly one rotation, its pitch, "
                                  f"at velocity index {BASE_PITCH}")
        #: Index of the freed stance foot's pitch in the stance model's velocity.
        self.base_pitch = BASE_PITCH
        #: The velocity entries the impact law solves for: all but the pinned foot pitch.
        self.impact_keep = ([i for i in range(model.nv) if i != BASE_PITCH] if self.massive_feet
                            else [int(i) for i in IMPACT_KEEP])

    def impact(self, q1: np.ndarray, dq1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The impact law (6) solved numerically on these expressions (for checks and seeds).

        Returns:
            (v+ of the freed stance model (pitch rate 0) [m/s, rad/s], Lambda (x, z [N s], then
            the moment about the landing ankle [N m s] with massive feet), lift-off velocity
            (vx, vz) of the old stance ankle [m/s], the lifting ankle's impulse mu [N m s]).
        """
        M, J, J_lift = (np.array(m) for m in self.impact_terms(q1))
        v_minus = np.concatenate([np.zeros(self.nb), self.S @ np.asarray(dq1, dtype=float)])
        if self.massive_feet:
            v_plus, impulse, mu = solve_impact_kkt_massive(M, J, v_minus)
        else:
            (v_plus, impulse), mu = solve_impact_kkt(M, J, v_minus), 0.0
        return v_plus, impulse, J_lift @ v_plus, mu

    def impact_velocity(self, q1: np.ndarray, dq1: np.ndarray) -> np.ndarray:
        """Post-impact velocities [rad/s], relabelled (the landed foot is the new stance)."""
        v_plus, _, _, _ = self.impact(q1, dq1)
        return relabel_velocities(v_plus)
