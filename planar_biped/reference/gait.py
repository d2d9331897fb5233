"""One optimal step of periodic walking: q1(t) as 4th-degree polynomials of time (section 4.2).

``Gait`` is plain data (numpy only): the optimiser (``optimiser``, CasADi) produces it,
the family (``family``) is fitted to nine of them and stores them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.biped import Biped

#: Degree of the polynomials of time, and their number of coefficients.
DEGREE = 4
NCOEF = DEGREE + 1


def basis(s: np.ndarray | float, order: int) -> np.ndarray:
    """d^order/ds^order of [1, s, ..., s^4] at each s, shape (len(s), 5)."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.zeros((s.size, NCOEF))
    for k in range(order, NCOEF):
        out[:, k] = np.prod(np.arange(k - order + 1, k + 1)) * s ** (k - order)
    return out


@dataclass(frozen=True)
class Gait:
    """One optimal step: q1(t) = coefficients @ [1, t, t^2, t^3, t^4], t in [0, duration].

    Attributes:
        coefficients: (5, 5), row i the polynomial of joint ``Q1_NAMES[i]`` in powers of
            t [rad/s^k].
        duration: Step duration T [s].
        step_length: Step length L [m] (landed sole relative to the stance sole).
        cost: int_0^T sum u_i^2 dt [N^2 m^2 s] (divided by L if ``cost_per_metre``).
        max_violation: Largest constraint violation on the dense check grid, in each
            constraint's own unit ([N m], [N], [m], [rad], [N s], [m/s]); <= 0 means slack.
        solve_seconds: Wall time of the whole optimisation, restarts and exchanges included [s].
        active: Names of the constraints active at the optimum.
        status: IPOPT's return status of the final solve.
        touchdown_velocity: (vx, vz) of the landing sole just before impact [m/s].
        impulse: (Lambda_x, Lambda_z) of the landing impact at the ankle [N s].
    """

    coefficients: np.ndarray
    duration: float
    step_length: float
    cost: float
    max_violation: float
    solve_seconds: float
    active: tuple[str, ...]
    status: str
    touchdown_velocity: tuple[float, float] = (float("nan"), float("nan"))
    impulse: tuple[float, float] = (float("nan"), float("nan"))
    exchanges: int = 0
    enforced_points: int = 0

    def _eval(self, t, order: int) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = basis(t.ravel(), order) @ self.coefficients.T
        return out[0] if t.ndim == 0 else out

    def q(self, t) -> np.ndarray:
        """Joint positions [rad] at time(s) t [s]: shape (5,) for a scalar, (n, 5) for n times."""
        return self._eval(t, 0)

    def dq(self, t) -> np.ndarray:
        """Joint velocities [rad/s] at time(s) t [s]."""
        return self._eval(t, 1)

    def ddq(self, t) -> np.ndarray:
        """Joint accelerations [rad/s^2] at time(s) t [s]."""
        return self._eval(t, 2)

    def inverse_dynamics(self, biped: Biped, t) -> tuple[np.ndarray, np.ndarray]:
        """Torques u [N m] (n, 5) and contact wrench lambda (n, 3) along the gait, by Pinocchio."""
        stance = biped.stance["left"]
        t = np.atleast_1d(np.asarray(t, dtype=float))
        q, dq, ddq = self.q(t), self.dq(t), self.ddq(t)
        out = [stance.inverse_dynamics(q[i], dq[i], ddq[i]) for i in range(t.size)]
        return np.array([o[0] for o in out]), np.array([o[1] for o in out])

    def start_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q1, dq1) just after the impact that starts the step."""
        return self.q(0.0), self.dq(0.0)

    def end_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q1, dq1) just before the impact that ends the step."""
        return self.q(self.duration), self.dq(self.duration)

    def summary(self) -> dict:
        """Plain-data view for JSON reports."""
        return {"step_length": self.step_length, "duration": self.duration, "cost": self.cost,
                "max_violation": self.max_violation, "solve_seconds": self.solve_seconds,
                "active": list(self.active), "status": self.status,
                "touchdown_velocity": list(self.touchdown_velocity), "impulse": list(self.impulse),
                "exchanges": self.exchanges}
