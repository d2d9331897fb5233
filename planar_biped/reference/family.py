"""The reference family q1d(p) of (12) at run time: q1d, J(p) = dq1d/dp and n(p, p_dot).

q1d(p) = sum_j sum_k a_kj p1^k p2^j     (12)

with p1 the step length [m] and p2 the virtual time [s]. ``Family`` holds the coefficients
a and the nine gaits they were fitted to (``fitting.build_family``); ``storage`` saves and
loads it. Evaluating it needs numpy and numba only: playback and figures never import CasADi.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ..errors import FamilyError, ParameterError
from ..model.coordinates import NQ1
from .gait import NCOEF, Gait

#: Grid on which the interpolation error at each gait is measured.
_FIT_GRID = 201
#: Slack on the p1 domain, so that a p1 on its bound after rounding is accepted [m].
_DOMAIN_SLACK = 1e-9


def powers(x: float, n: int = NCOEF) -> np.ndarray:
    """[1, x, ..., x^(n-1)]."""
    return x ** np.arange(n)


@njit(cache=True)
def _power_rows(x: float) -> np.ndarray:
    """[x^k; d/dx x^k; d2/dx2 x^k] for k = 0..4, shape (3, 5).

    Args:
        x: the abscissa, p1 [m] or p2 [s].
    """
    out = np.zeros((3, NCOEF))
    x2 = x * x
    out[0, 0], out[0, 1], out[0, 2], out[0, 3], out[0, 4] = 1.0, x, x2, x2 * x, x2 * x2
    out[1, 1], out[1, 2], out[1, 3], out[1, 4] = 1.0, 2.0 * x, 3.0 * x2, 4.0 * x2 * x
    out[2, 2], out[2, 3], out[2, 4] = 2.0, 6.0 * x, 12.0 * x2
    return out


@njit(cache=True)
def family_eval(a: np.ndarray, p1: float, p2: float, d1: float, d2: float) -> tuple[np.ndarray, np.ndarray,
                                                                                   np.ndarray]:
    """q1d, J = dq1d/dp and n = (dJ/dt) dp of the family (12) with coefficients a[i, k, j].

    Compiled: a tick evaluates it once, and as numpy calls its few hundred multiply-adds
    would cost more in interpreter overhead than in arithmetic.

    Args:
        a: coefficients (5, 5, 5) of joint i, power k of p1 and power j of p2.
        p1: step length [m].
        p2: virtual time [s].
        d1: p1_dot [m/s].
        d2: p2_dot [-].

    Returns:
        (q1d (5,) [rad], J (5, 2), n (5,)).
    """
    X = _power_rows(p1)
    Z = _power_rows(p2)
    # Y[a, b, i] = d^(a+b) q1d_i / dp1^a dp2^b, only the six entries (a + b <= 2) needed.
    q = np.zeros(NQ1)
    J = np.zeros((NQ1, 2))
    n = np.zeros(NQ1)
    for i in range(NQ1):
        y00 = y10 = y01 = y20 = y11 = y02 = 0.0
        for k in range(NCOEF):
            for j in range(NCOEF):
                c = a[i, k, j]
                y00 += c * X[0, k] * Z[0, j]
                y10 += c * X[1, k] * Z[0, j]
                y01 += c * X[0, k] * Z[1, j]
                y20 += c * X[2, k] * Z[0, j]
                y11 += c * X[1, k] * Z[1, j]
                y02 += c * X[0, k] * Z[2, j]
        q[i] = y00
        J[i, 0] = y10
        J[i, 1] = y01
        n[i] = y20 * d1 * d1 + 2.0 * y11 * d1 * d2 + y02 * d2 * d2
    return q, J, n


class Family:
    """The two-parameter reference family (12) and its first and second derivatives.

    Attributes:
        coefficients: a[i, k, j], joint i, power k of p1, power j of p2 (5x5x5).
        p1_star: Step length of the preferred gait [m].
        T_star: Its duration, the range of p2 [s].
        domain: ((p1_min, p1_max) [m], (0, T*) [s]).
        gaits: The nine optimal gaits the family was fitted to, preferred first.
        fit_errors: Max |q1d(p1_i, t) - q_i(t)| over the step for each gait [rad].
        fit_velocity_errors: Same for the velocities [rad/s].
        urdf_sha256, settings, description_sha256: What the family was made from (see ``storage``).
        path: The file it was loaded from (None: made in memory).
        provenance: What made it, as its file records it (``provenance.provenance``; None
            for a family only in memory or a file written before files recorded it).

    Raises:
        FamilyError: the coefficients do not have the shape (5, 5, 5).
    """

    def __init__(self, coefficients: np.ndarray, p1_star: float, T_star: float,
                 domain: tuple[float, float], gaits: list[Gait], urdf_sha256: str, settings: dict[str, Any],
                 description_sha256: str = ""):
        self.coefficients = np.ascontiguousarray(coefficients, dtype=float)
        if self.coefficients.shape != (NQ1, NCOEF, NCOEF):
            raise FamilyError(f"coefficients must be ({NQ1}, {NCOEF}, {NCOEF}), got {self.coefficients.shape}")
        self.p1_star = float(p1_star)
        self.T_star = float(T_star)
        self.domain = ((float(domain[0]), float(domain[1])), (0.0, self.T_star))
        self.gaits = list(gaits)
        self.urdf_sha256 = urdf_sha256
        self.settings = settings
        self.description_sha256 = description_sha256
        self.path: Path | None = None
        self.provenance: dict[str, Any] | None = None
        self.fit_errors, self.fit_velocity_errors = self._fit_errors()

    # -- evaluation (runs every control tick) -------------------------------------------
    def evaluate(self, p: Any, dp: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q1d(p) [rad], J(p) = dq1d/dp (5x2) and n(p, dp) = (dJ/dt) dp (5,).

        Args:
            p: (p1 [m], p2 [s]); p1 must lie in the family's domain.  p2 is not bounded:
                a late touchdown needs the reference a little past T*.
            dp: (p1_dot [m/s], p2_dot [-]).

        Raises:
            ParameterError: p1 outside the family's domain.
        """
        p1, p2 = float(p[0]), float(p[1])
        lo, hi = self.domain[0]
        if not lo - _DOMAIN_SLACK <= p1 <= hi + _DOMAIN_SLACK:
            raise ParameterError(f"step length p1 = {p1} m is outside the family's domain [{lo}, {hi}] m")
        # n = d/dt (J) dp with p moving at dp: the second derivatives contracted twice.
        return family_eval(self.coefficients, p1, p2, float(dp[0]), float(dp[1]))

    def positions_along(self, p: np.ndarray) -> np.ndarray:
        """q1d at many parameter points p (n, 2) [rad], shape (n, 5); no domain check."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        P1 = p[:, :1] ** np.arange(NCOEF)
        P2 = p[:, 1:2] ** np.arange(NCOEF)
        return np.einsum("ikj,nk,nj->ni", self.coefficients, P1, P2)

    def positions(self, p1: float, p2: Any) -> np.ndarray:
        """q1d at one p1 and one or many p2 [rad], shape (5,) or (n, 5); no domain check."""
        p2 = np.asarray(p2, dtype=float)
        P2 = p2.reshape(-1, 1) ** np.arange(NCOEF)
        out = np.einsum("ikj,k,nj->ni", self.coefficients, powers(p1), P2)
        return out[0] if p2.ndim == 0 else out

    def velocities(self, p1: float, p2: Any) -> np.ndarray:
        """dq1d/dp2 at one p1 and one or many p2 [rad/s] (the velocity when p2_dot = 1)."""
        p2 = np.asarray(p2, dtype=float)
        k = np.arange(NCOEF)
        D2 = np.zeros((p2.size, NCOEF))
        D2[:, 1:] = k[1:] * p2.reshape(-1, 1) ** (k[1:] - 1)
        out = np.einsum("ikj,k,nj->ni", self.coefficients, powers(p1), D2)
        return out[0] if p2.ndim == 0 else out

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Start of the nominal walk: (q1d(p1*, 0), J(p1*, 0) @ (0, 1)) [rad], [rad/s]."""
        q, J, _ = self.evaluate((self.p1_star, 0.0), (0.0, 1.0))
        return q, J @ np.array([0.0, 1.0])

    def _fit_errors(self) -> tuple[np.ndarray, np.ndarray]:
        t = np.linspace(0.0, self.T_star, _FIT_GRID)
        pos, vel = [], []
        for g in self.gaits:
            pos.append(np.abs(self.positions(g.step_length, t) - g.q(t)).max())
            vel.append(np.abs(self.velocities(g.step_length, t) - g.dq(t)).max())
        return np.array(pos), np.array(vel)

    def save(self, path: str | Path, provenance: dict[str, Any] | None = None) -> Path:
        """Write the family to ``path`` with what made it (``storage.save_family``)."""
        from .storage import save_family

        return save_family(self, path, provenance)
