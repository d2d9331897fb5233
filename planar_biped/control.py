"""The adaptive tracking controller: computed torque (13)-(14), regulation (16), QP (17).

Each tick the controller

1. advances the family parameters p = (p1 step length [m], p2 virtual time [s]) with the
   p_ddot it chose last tick (p lives only inside the controller, section 4.3);
2. writes the PD law (14) as v = J p_ddot + c, affine in p_ddot;
3. writes the torques (13) and the contact wrench they command, through the reduced
   model (7)-(8), as affine maps of p_ddot, so that (15) is ``C p_ddot <= d``;
4. picks p_ddot closest to the regulation (16) subject to (15) with ProxSuite (17);
5. returns u = M'_1 v + N'_1 q1_dot + G'_1.

The QP is built once per controller and updated and warm-started every tick
(``AccelerationQP``).  When it is infeasible the controller takes the least-violating
p_ddot of a slack QP (also built once), flags the tick and carries on.

Holding torques for a tick (zero-order hold) lags a continuous computed-torque law by
half a tick.  With ``ControlConfig.zoh_midpoint`` the law is evaluated at the middle of
the hold interval, on the state that the law's own acceleration leads to (solved in closed
form, ``kernels.tracking_terms``); this removes the first-order error (steady walking at
1 kHz: tracking error 2e-4 rad -> 3e-6 rad; the rest scales as dt^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from proxsuite import proxqp

from .config import DEFAULT, ControlConfig
from .errors import ParameterError
from .impact import ImpactResult
from .kernels import affine_wrench_torque, command, qp_rows, tracking_terms
from .model import _STANCE_SIGN, NQ1, Biped

STRATEGIES = ("none", "p1", "p2", "both")
#: Which components of p_ddot the QP chooses, per strategy (the rest follow (16)).
_FREE = {"none": (), "p1": (0,), "p2": (1,), "both": (0, 1)}
_INF = 1e20


def check_strategy(strategy: str) -> str:
    if strategy not in STRATEGIES:
        raise ParameterError(f"unknown strategy {strategy!r}: choose one of {', '.join(STRATEGIES)}")
    return strategy


@dataclass
class QPResult:
    """Outcome of one solve of (17).

    Attributes:
        x: chosen free components of p_ddot.
        status: 'solved', 'relaxed' (least-violating fallback) or 'unconstrained'.
        iterations: ProxSuite iterations.
        violation: largest violation of the QP's rows by x (0 when solved).
    """

    x: np.ndarray
    status: str
    iterations: int
    violation: float


class AccelerationQP:
    """min ||x - x_ref||^2 s.t. C x <= d (17), built once, updated every tick.

    A slack twin, min ||s||^2 + eps ||x - x_ref||^2 s.t. C x - s <= d, s >= 0, is built
    once too and used only when (17) is infeasible: it returns the least-violating x.
    """

    #: ProxSuite absolute tolerance on the KKT residuals; solutions stay within ~1e-8 of the exact one.
    EPS = 1e-9
    #: Largest accepted violation of a row of (15) by a solution [N or N m].
    PRIMAL_TOL = 1e-7
    #: Weight of the regulation in the slack problem, small so violations dominate.
    SLACK_REG = 1e-6

    def __init__(self, n: int, n_in: int):
        self.n, self.n_in = n, n_in
        self.qp = proxqp.dense.QP(n, 0, n_in)
        self._configure(self.qp)
        self._first = True
        m = n + n_in
        self.slack = proxqp.dense.QP(m, 0, 2 * n_in)
        self._configure(self.slack)
        self._H_slack = np.diag(np.concatenate([np.full(n, self.SLACK_REG), np.ones(n_in)]))
        self._C_slack = np.zeros((2 * n_in, m))
        self._C_slack[:n_in, n:] = -np.eye(n_in)
        self._C_slack[n_in:, n:] = -np.eye(n_in)
        self._d_slack = np.zeros(2 * n_in)
        self._slack_first = True
        self._lower = np.full(n_in, -_INF)

    def _configure(self, qp) -> None:
        qp.settings.eps_abs = self.EPS
        qp.settings.eps_rel = 0.0
        # The KKT residuals alone let x sit slightly inside an active row (complementarity
        # unchecked); the duality gap closes that.
        qp.settings.check_duality_gap = True
        qp.settings.eps_duality_gap_abs = self.EPS
        qp.settings.eps_duality_gap_rel = 0.0
        qp.settings.max_iter = 100
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False

    def solve(self, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> QPResult:
        """Solve (17) for this tick's rows; never raises on infeasibility."""
        g = -x_ref
        if self._first:
            self.qp.init(np.eye(self.n), g, None, None, C, self._lower, d)
            self._first = False
        else:
            self.qp.update(g=g, C=C, u=d, update_preconditioner=False)
        self.qp.solve()
        if not self._accept(C, d):
            # Warm starts from a very different active set can stall ProxSuite (seen: 7906
            # iterations on a QP with no active row); a cold start solves those in a few.
            self.qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            self.qp.solve()
            self.qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            if not self._accept(C, d):
                return self._least_violating(x_ref, C, d)
        res = self.qp.results
        return QPResult(res.x.copy(), "solved", int(res.info.iter), 0.0)

    def _accept(self, C: np.ndarray, d: np.ndarray) -> bool:
        # ProxSuite's own primal residual is max(C x - d)_+ here (no equality rows).
        info = self.qp.results.info
        return info.status == proxqp.PROXQP_SOLVED and info.pri_res <= self.PRIMAL_TOL

    def _least_violating(self, x_ref, C, d) -> QPResult:
        n = self.n
        g = np.concatenate([-self.SLACK_REG * x_ref, np.zeros(self.n_in)])
        self._C_slack[: self.n_in, :n] = C
        self._d_slack[: self.n_in] = d
        lower = np.full(2 * self.n_in, -_INF)
        if self._slack_first:
            self.slack.init(self._H_slack, g, None, None, self._C_slack, lower, self._d_slack)
            self._slack_first = False
        else:
            self.slack.update(g=g, C=self._C_slack, u=self._d_slack, update_preconditioner=False)
        self.slack.solve()
        res = self.slack.results
        x = res.x[:n].copy()
        return QPResult(x, "relaxed", int(res.info.iter), float(np.max(C @ x - d, initial=0.0)))

    def kkt_residual(self, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> dict[str, float]:
        """KKT residuals of the last solution of (17): stationarity, feasibility, sign, complementarity."""
        x, z = self.qp.results.x, self.qp.results.z
        return {"stationarity": float(np.max(np.abs(x - x_ref + C.T @ z))),
                "primal": float(np.max(C @ x - d, initial=0.0)),
                "dual_sign": float(max(0.0, -np.min(z))),
                "complementarity": float(np.max(np.abs(z * (C @ x - d))))}


class AdaptiveController:
    """Tracks the family q1d(p) and adapts p tick by tick (sections 4.3, 5).

    The PD law (14) is written v = q1d_ddot - K (q1 - q1d) - Lambda (q1_dot - q1d_dot)
    with K = omega_n^2 and Lambda = 2 omega_n (positive gains; the paper folds the signs
    into K and Lambda).

    Args:
        biped: the robot.
        family: the reference family; needs ``evaluate(p, dp) -> (q1d, J, n)``,
            ``p1_star``, ``T_star`` and ``domain``.
        strategy: 'none' (p_ddot = 0, pure tracking), 'p1', 'p2' or 'both'.
        config: gains and margins.
        dt: control period [s], to know the length of the hold interval.

    Attributes:
        p, dp, ddp: the family parameters (p1 [m], p2 [s]), their rates and accelerations.
    """

    #: Names of the values ``info()`` reports each tick, in order.
    INFO_KEYS = ("p", "dp", "ddp", "qp_status", "commanded")

    def __init__(self, biped: Biped, family, strategy: str = "both", config: ControlConfig = DEFAULT.control,
                 dt: float = DEFAULT.sim.dt):
        self.biped = biped
        self.family = family
        self.strategy = check_strategy(strategy)
        self.config = config
        self.dt = dt
        lo, hi = config.p1_domain
        (f_lo, f_hi), _ = family.domain
        if not (f_lo - 1e-12 <= lo < hi <= f_hi + 1e-12):
            raise ParameterError(f"p1_domain {config.p1_domain} must lie inside the family's [{f_lo}, {f_hi}] m")
        self.kp = config.omega_n**2
        self.kd = 2.0 * config.omega_n
        # (15), acting directly on what rnea returns: [lambda; u'] with u = S u'.
        self._G, self._g = biped.constraint_rows_rnea(config.cop_margin)
        self.free = _FREE[self.strategy]
        # Extra rows beyond (15): p1's domain (2, when p1 is free), the smallest pace (1, when p2 is).
        self._n_extra = 2 * (0 in self.free) + (1 in self.free)
        n_rows = self._G.shape[0] + self._n_extra
        self.qp = AccelerationQP(len(self.free), n_rows) if self.free else None
        self._C = np.zeros((n_rows, len(self.free)))
        self._d = np.zeros(n_rows)
        self._fixed = [i for i in (0, 1) if i not in self.free]
        self._sign = _STANCE_SIGN
        self.p1_ref = family.p1_star
        #: Set to a list to record every QP (x_ref, C, d) solved, e.g. to benchmark solvers.
        self.qp_recorder: list | None = None
        self.last_qp: QPResult | None = None
        self.reset()

    # -- state of the parameters p ----------------------------------------------------
    def reset(self, p: np.ndarray | None = None, dp: np.ndarray | None = None, t: float = 0.0) -> None:
        """Start on the preferred motion, p = (p1*, 0), dp = (0, 1), unless told otherwise."""
        self.p = (self.family.p1_star, 0.0) if p is None else p
        self.dp = (0.0, 1.0) if dp is None else dp
        self.ddp = (0.0, 0.0)
        self._t_last = t
        self._info = (self.p, self.dp, self.ddp, 0, np.zeros(NQ1 + 3))

    # p, dp and ddp are kept as Python floats (scalar arithmetic is ~20x cheaper than on
    # 2-element arrays) and shown as read-only arrays, so that ``ctrl.p[0] = x`` fails
    # loudly instead of changing a copy; assign a whole vector or use ``set_p1``.
    @property
    def p(self) -> np.ndarray:
        """(p1 [m], p2 [s]), read-only."""
        return _frozen(self._p1, self._p2)

    @p.setter
    def p(self, value) -> None:
        self._p1, self._p2 = (float(x) for x in value)

    @property
    def dp(self) -> np.ndarray:
        """(p1_dot [m/s], p2_dot [-]), read-only."""
        return _frozen(self._dp1, self._dp2)

    @dp.setter
    def dp(self, value) -> None:
        self._dp1, self._dp2 = (float(x) for x in value)

    @property
    def ddp(self) -> np.ndarray:
        """(p1_ddot [m/s^2], p2_ddot [1/s]) chosen at the last tick, read-only."""
        return _frozen(self._ddp1, self._ddp2)

    @ddp.setter
    def ddp(self, value) -> None:
        self._ddp1, self._ddp2 = (float(x) for x in value)

    def set_p1(self, p1: float) -> None:
        """Switch the step length p1 itself at once (the paper's instantaneous switch, 5.2)."""
        lo, hi = self.config.p1_domain
        if not (np.isfinite(p1) and lo <= p1 <= hi):
            raise ParameterError(f"p1 = {p1} m is outside the family's domain [{lo}, {hi}] m")
        self._p1 = float(p1)

    def set_reference(self, p1_ref: float) -> None:
        """Move the step-length reference of (16), e.g. to avoid a hole (section 5.2)."""
        lo, hi = self.config.p1_domain
        if not (np.isfinite(p1_ref) and lo <= p1_ref <= hi):
            raise ParameterError(f"p1 reference {p1_ref} m is outside the family's domain [{lo}, {hi}] m")
        self.p1_ref = float(p1_ref)

    def regulation(self) -> tuple[float, float]:
        """The PD regulation (16) of the walking parameters towards (p1_ref, p2_dot = 1)."""
        c = self.config
        return (-c.k1 * (self._p1 - self.p1_ref) - c.k2 * self._dp1, -c.k3 * (self._dp2 - 1.0))

    def on_impact(self, t: float, state, result: ImpactResult) -> None:
        self._advance(t)
        self._p2 = 0.0  # a new step: the virtual time restarts

    def _advance(self, t: float) -> None:
        """Integrate p with the p_ddot held since the last call (exact for constant p_ddot)."""
        h = t - self._t_last
        if h > 0.0:
            hh = 0.5 * h * h
            self._p1 += h * self._dp1 + hh * self._ddp1
            self._p2 += h * self._dp2 + hh * self._ddp2
            self._dp1 += h * self._ddp1
            self._dp2 += h * self._ddp2
            self._t_last = t
        lo, hi = self.config.p1_domain
        if not lo <= self._p1 <= hi:
            self._p1 = min(max(self._p1, lo), hi)

    # -- one tick -------------------------------------------------------------------------
    def torque(self, t: float, state) -> np.ndarray:
        """Torques u [N m] for the hold interval starting at ``t`` (13)."""
        self._advance(t)
        q, dq = state.q1, state.dq1
        stance = self.biped.stance[state.side]
        p1, p2, dp1, dp2 = self._p1, self._p2, self._dp1, self._dp2
        ddp1, ddp2 = self._ddp1, self._ddp2
        # The law is evaluated at the middle of the hold interval (module docstring).
        h = 0.0
        if self.config.zoh_midpoint:
            h = 0.5 * ((np.floor(t / self.dt + 1e-9) + 1.0) * self.dt - t)
        hh = 0.5 * h * h
        dpm1, dpm2 = dp1 + h * ddp1, dp2 + h * ddp2
        qd, J, n = self.family.evaluate((p1 + h * dp1 + hh * ddp1, p2 + h * dp2 + hh * ddp2), (dpm1, dpm2))
        # (14) as v = Je p_ddot + ce at the mid-interval state, in the stance model's signs.
        sje, sce, stance._q[3:], stance._v[3:] = tracking_terms(
            q, dq, qd, J, n, dpm1, dpm2, ddp1, ddp2, h, self.kp, self.kd, self._sign)
        # (7)-(8): [lambda; u'] = M (S v) + N q_dot + G, affine in p_ddot as WJ p_ddot + base.
        M = pin.crba(stance.floating, stance.data, stance._q)
        rnea0 = pin.rnea(stance.floating, stance.data, stance._q, stance._v, stance._a)
        WJ, base = affine_wrench_torque(M, rnea0, sje, sce)
        ddp_x = self.regulation()
        status = 0
        if self.free:
            ddp1, ddp2, status = self._solve_qp(ddp_x, WJ, base)
        else:  # 'none': pure tracking of the fixed trajectory
            ddp1 = ddp2 = 0.0
        commanded, u = command(WJ, base, ddp1, ddp2, self._sign)
        self._ddp1, self._ddp2 = ddp1, ddp2
        self._info = ((p1, p2), (dp1, dp2), (ddp1, ddp2), status, commanded)
        return u

    def _solve_qp(self, ddp_x: tuple[float, float], WJ: np.ndarray, base: np.ndarray) -> tuple[float, float, int]:
        """(17): p_ddot closest to (16) such that the commanded u and wrench satisfy (15)."""
        free = self.free
        m = self._G.shape[0]
        C, d = self._C, self._d
        if self._fixed:
            qp_rows(self._G, self._g, WJ, base, free[0], -1, ddp_x[self._fixed[0]], C, d)
        else:
            qp_rows(self._G, self._g, WJ, base, 0, 1, 0.0, C, d)
        cfg = self.config
        k = cfg.domain_rate
        row = m
        if 0 in free:
            # Second-order barrier: p1 approaches a domain edge at most critically damped.
            lo, hi = cfg.p1_domain
            j = free.index(0)
            damping = 2.0 * k * self._dp1
            C[row, j], d[row] = 1.0, k * k * (hi - self._p1) - damping
            C[row + 1, j], d[row + 1] = -1.0, -(k * k * (lo - self._p1) - damping)
            row += 2
        if 1 in free:
            C[row, free.index(1)], d[row] = -1.0, -k * (cfg.min_pace - self._dp2)
        x_ref = np.array([ddp_x[i] for i in free])
        if self.qp_recorder is not None:
            self.qp_recorder.append((x_ref.copy(), C.copy(), d.copy()))
        result = self.qp.solve(x_ref, C, d)
        self.last_qp = result
        ddp = list(ddp_x)
        for j, i in enumerate(free):
            ddp[i] = float(result.x[j])
        return ddp[0], ddp[1], 1 if result.status == "solved" else 2

    def info(self) -> tuple:
        """This tick's values, named by ``INFO_KEYS``: p, dp, ddp, QP status (0 no QP,
        1 solved, 2 relaxed) and the commanded [lambda; u'] (``experiments.commanded`` splits it)."""
        return self._info


def _frozen(a: float, b: float) -> np.ndarray:
    out = np.array((a, b))
    out.flags.writeable = False
    return out
