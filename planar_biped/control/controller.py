"""The adaptive tracking controller: computed torque (13)-(14), regulation (16), QP (17).

Each tick the controller

1. advances the family parameters p = (p1 step length [m], p2 virtual time [s]) with the
   p_ddot it chose last tick (p lives only inside the controller, section 4.3);
2. writes the PD law (14) as v = J p_ddot + c, affine in p_ddot;
3. writes the torques (13) and the contact wrench they command, through the reduced
   model (7)-(8), as affine maps of p_ddot, so that (15) is ``C p_ddot <= d``;
4. picks p_ddot closest to the regulation (16) subject to (15) with ProxSuite (17);
5. returns u = M'_1 v + N'_1 q1_dot + G'_1.

With massive feet (6 torques of (7)) the swing ankle's torque, the one that keeps the
swing foot flat, is part of (13): the QP bounds it with the others, ``TickInfo.commanded``
reports it, and ``torque`` returns the five torques of q1 only, since the plant produces
the swing ankle's through its foot-flat constraint (``sim.plant``).

Steps 1-4 up to the QP are one compiled call (``tracking.tick``, the stance model's crba and
rnea from ``model.compiled``); ``compiled=False`` takes the reference path through
``pin.crba`` and ``pin.rnea``, which the tests compare it with. When the regulation (16)
satisfies every row of (15) it is the QP's exact solution and ProxSuite is not called.

The QP is built once per controller and updated and warm-started every tick
(``qp.AccelerationQP``). When it is infeasible the controller takes the least-violating
p_ddot of a slack QP (also built once), flags the tick and carries on.

Holding torques for a tick (zero-order hold) lags a continuous computed-torque law by
half a tick.  With ``ControlConfig.zoh_midpoint`` the law is evaluated at the middle of
the hold interval, on the state that the law's own acceleration leads to (solved in closed
form, ``tracking.tracking_terms``); this removes the first-order error (steady walking at
1 kHz: tracking error 2e-4 rad -> 3e-6 rad; the rest scales as dt^2).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..config import DEFAULT, ControlConfig
from ..errors import ParameterError
from ..model.biped import Biped
from ..model.compiled import CompiledStance
from ..model.coordinates import NQ1, SIDES, STANCE_SIGN
from ..model.state import State
from ..reference.family import Family
from ..reference.protocol import ReferenceFamily
from . import tracking
from .qp import AccelerationQP, QPStatus
from .tracking import command_into, reference_into, tick_rows, tracking_into

#: The adaptation strategies of section 5.1.
STRATEGIES = ("none", "p1", "p2", "both")
#: Which components of p_ddot the QP chooses, per strategy (the rest follow (16)).
_FREE = {"none": (), "p1": (0,), "p2": (1,), "both": (0, 1)}


def check_strategy(strategy: str) -> str:
    """Return ``strategy`` if it is one of ``STRATEGIES``, else raise ``ParameterError``."""
    if strategy not in STRATEGIES:
        raise ParameterError(f"unknown strategy {strategy!r}: choose one of {', '.join(STRATEGIES)}")
    return strategy


class TickInfo(NamedTuple):
    """What the controller decided at one tick (logged per tick by the closed loop).

    Attributes:
        p: (p1 [m], p2 [s]) at the tick.
        dp: (p1_dot [m/s], p2_dot [-]).
        ddp: (p1_ddot [m/s^2], p2_ddot [1/s]) chosen for the hold interval.
        qp_status: how ddp was chosen (``QPStatus``).
        commanded: the commanded [lambda (3); u' (nj)] in the stance model's order and signs,
            the swing ankle's torque last with massive feet (``experiments.analysis.commanded``
            splits it into wrench and torques).
    """

    p: tuple[float, float]
    dp: tuple[float, float]
    ddp: tuple[float, float]
    qp_status: int
    commanded: np.ndarray


class AdaptiveController:
    """Tracks the family q1d(p) and adapts p tick by tick (sections 4.3, 5).

    The PD law (14) is written v = q1d_ddot - K (q1 - q1d) - Lambda (q1_dot - q1d_dot)
    with K = omega_n^2 and Lambda = 2 omega_n (positive gains; the paper folds the signs
    into K and Lambda).

    Args:
        biped: the robot.
        family: the reference family (``ReferenceFamily``).
        strategy: 'none' (p_ddot = 0, pure tracking), 'p1', 'p2' or 'both'.
        config: gains and margins.
        dt: control period [s], to know the length of the hold interval.
        compiled: with the built-in ``Family``, make a tick one compiled call up to the QP
            (``tracking.tick``: the stance model's crba and rnea from its compiled kernels)
            instead of the Pinocchio path (``pin.crba``, ``pin.rnea`` and the compiled
            algebra around them); the two agree to round-off. Any other family takes the
            Pinocchio path.

    Attributes:
        p, dp, ddp: the family parameters (p1 [m], p2 [s]), their rates and accelerations.
        p1_ref: the step-length reference of (16) [m].
        t: the time p was last advanced to [s].
        qp_recorder: set to a list to record every QP (x_ref, C, d) solved, e.g. to benchmark solvers.
    """

    def __init__(self, biped: Biped, family: ReferenceFamily, strategy: str = "both",
                 config: ControlConfig = DEFAULT.control, dt: float = DEFAULT.sim.dt, compiled: bool = True):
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
        # Pinocchio work data of our own, per stance side: the controller never shares the plant's.
        self._models = {s: biped.stance[s].floating for s in SIDES}
        self._data = {s: m.createData() for s, m in self._models.items()}
        self._q = {s: pin.neutral(m) for s, m in self._models.items()}
        self._v = {s: np.zeros(m.nv) for s, m in self._models.items()}
        self._zero = np.zeros(self._models["left"].nv)
        stance = biped.stance["left"]
        self._nj = stance.nj
        self._joint_sign = stance.joint_sign
        # A massive swing foot's ankle is a further joint, slaved to the five: its row.
        self._extra = np.zeros((0, NQ1)) if stance.nj == NQ1 else stance.swing_row[None, :].copy()
        # The tick's buffers, written by the compiled calls.
        self._sje = np.zeros((stance.nj, 2))
        self._sce = np.zeros(stance.nj)
        self._x_ref = np.zeros(max(len(self.free), 1))
        self._WJ = np.zeros((self._models["left"].nv, 2))
        self._base = np.zeros(self._models["left"].nv)
        # (p1, p1_dot, p2_dot) are written each tick, the rest is the configuration's.
        self._barrier = np.array([0.0, 0.0, 0.0, *config.p1_domain, config.domain_rate, config.min_pace])
        self._midpoint = config.zoh_midpoint
        self._free_codes = (self.free + (-1, -1))[:2] if self.free else (-1, -1)
        # The built-in family is evaluated inside the compiled call (the same numbers as
        # ``Family.evaluate``); any other ReferenceFamily through its own ``evaluate``.
        self._coefficients = family.coefficients if type(family) is Family else None
        # The parameter state p, p_dot, p_ddot, t, p1_ref (``tracking.P1`` ...) lives in one
        # array that the compiled calls advance in place; the properties below show it.
        self._pv = np.zeros(tracking.N_PV)
        self._cfg = np.zeros(tracking.N_CFG)
        self._cfg[[tracking.KP, tracking.KD, tracking.LO, tracking.HI, tracking.RATE, tracking.MIN_PACE,
                   tracking.K1, tracking.K2, tracking.K3, tracking.DT, tracking.MIDPOINT]] = (
            self.kp, self.kd, *config.p1_domain, config.domain_rate, config.min_pace, config.k1, config.k2,
            config.k3, dt, float(config.zoh_midpoint))
        self._ints = np.array([self._models["left"].nv - stance.nj, *self._free_codes], dtype=np.int64)
        self.compiled = compiled and self._coefficients is not None
        if self.compiled:
            self._kernels = {s: CompiledStance(biped.stance[s]) for s in SIDES}
            nv = self._models["left"].nv
            *offsets, size = tracking.work_layout(nv, n_rows, len(self.free))
            self._work = np.zeros(size)
            o_M, o_rnea, o_qs, o_vs, o_zero, o_WJ, o_base, o_C, o_d, o_x = offsets
            # Views on the work array that the compiled tick fills (ProxSuite reads them).
            self._WJ = self._work[o_WJ:o_base].reshape(nv, 2)
            self._base = self._work[o_base:o_C]
            self._C = self._work[o_C:o_d].reshape(n_rows, len(self.free))
            self._d = self._work[o_d:o_x]
            self._x_ref = self._work[o_x:size]
        self.p1_ref = family.p1_star
        self.qp_recorder: list | None = None
        self.reset()

    # -- state of the parameters p ----------------------------------------------------
    def reset(self, p: np.ndarray | None = None, dp: np.ndarray | None = None, t: float = 0.0) -> None:
        """Start on the preferred motion, p = (p1*, 0), dp = (0, 1), unless told otherwise."""
        self.p = (self.family.p1_star, 0.0) if p is None else p
        self.dp = (0.0, 1.0) if dp is None else dp
        self.ddp = (0.0, 0.0)
        self._pv[tracking.T_LAST] = t
        pv = self._pv
        self._info = TickInfo((float(pv[tracking.P1]), float(pv[tracking.P2])),
                              (float(pv[tracking.DP1]), float(pv[tracking.DP2])), (0.0, 0.0), QPStatus.NONE,
                              np.zeros(self._nj + 3))

    def snapshot(self) -> tuple:
        """The controller's state, for ``sim.loop.run_until`` (the QP's included, ``AccelerationQP.snapshot``)."""
        return (self._pv.copy(), self._info, None if self.qp is None else self.qp.snapshot())

    def restore(self, snapshot: tuple) -> None:
        """Continue from a ``snapshot()`` of a controller built with the same arguments."""
        pv, self._info, qp = snapshot
        self._pv[:] = pv
        if self.qp is not None:
            self.qp.restore(qp)

    @property
    def t(self) -> float:
        """The time p was last advanced to [s]."""
        return float(self._pv[tracking.T_LAST])

    @property
    def p1_ref(self) -> float:
        """The step-length reference of (16) [m] (``set_reference`` checks it)."""
        return float(self._pv[tracking.P1_REF])

    @p1_ref.setter
    def p1_ref(self, value: float) -> None:
        self._pv[tracking.P1_REF] = value

    # p, dp and ddp live in the parameter state array (``tracking.P1`` ...) and are shown as
    # read-only copies, so that ``ctrl.p[0] = x`` fails loudly instead of changing a copy;
    # assign a whole vector or use ``set_p1``.
    @property
    def p(self) -> np.ndarray:
        """(p1 [m], p2 [s]), read-only."""
        return _frozen(self._pv[tracking.P1:tracking.P2 + 1])

    @p.setter
    def p(self, value: object) -> None:
        self._pv[tracking.P1], self._pv[tracking.P2] = (float(x) for x in value)  # type: ignore[attr-defined]

    @property
    def dp(self) -> np.ndarray:
        """(p1_dot [m/s], p2_dot [-]), read-only."""
        return _frozen(self._pv[tracking.DP1:tracking.DP2 + 1])

    @dp.setter
    def dp(self, value: object) -> None:
        self._pv[tracking.DP1], self._pv[tracking.DP2] = (float(x) for x in value)  # type: ignore[attr-defined]

    @property
    def ddp(self) -> np.ndarray:
        """(p1_ddot [m/s^2], p2_ddot [1/s]) chosen at the last tick, read-only."""
        return _frozen(self._pv[tracking.DDP1:tracking.DDP2 + 1])

    @ddp.setter
    def ddp(self, value: object) -> None:
        self._pv[tracking.DDP1], self._pv[tracking.DDP2] = (float(x) for x in value)  # type: ignore[attr-defined]

    def _in_domain(self, name: str, p1: float) -> float:
        lo, hi = self.config.p1_domain
        if not (np.isfinite(p1) and lo <= p1 <= hi):
            raise ParameterError(f"{name} = {p1} m is outside the family's domain [{lo}, {hi}] m")
        return float(p1)

    def set_p1(self, p1: float) -> None:
        """Switch the step length p1 itself at once (the paper's instantaneous switch, 5.2)."""
        self._pv[tracking.P1] = self._in_domain("p1", p1)

    def set_reference(self, p1_ref: float) -> None:
        """Move the step-length reference of (16), e.g. to avoid a hole (section 5.2)."""
        self.p1_ref = self._in_domain("p1 reference", p1_ref)

    def regulation(self) -> tuple[float, float]:
        """The PD regulation (16) of the walking parameters towards (p1_ref, p2_dot = 1)."""
        c, pv = self.config, self._pv
        p1, dp1, dp2, p1_ref = float(pv[tracking.P1]), float(pv[tracking.DP1]), float(pv[tracking.DP2]), \
            float(pv[tracking.P1_REF])
        return (-c.k1 * (p1 - p1_ref) - c.k2 * dp1, -c.k3 * (dp2 - 1.0))

    def on_impact(self, t: float, state: State) -> None:
        """A touchdown at ``t`` [s]: a new step starts, its virtual time p2 restarts at 0."""
        tracking.advance(self._pv, self._cfg, t)
        self._pv[tracking.P2] = 0.0

    # -- one tick -------------------------------------------------------------------------
    def torque(self, t: float, state: State) -> np.ndarray:
        """Torques u [N m] of q1's five joints for the hold interval starting at ``t`` [s] (13)."""
        if not self.compiled:
            return self._torque_pinocchio(t, state)
        k = self._kernels[state.side]
        pv = self._pv
        feasible, commanded, u = tracking.tick(k.tree, k.geometry, k.consts, k.ws, self._coefficients, self._G,
                                               self._g, self._joint_sign, self._extra, self._cfg, self._ints, pv,
                                               self._work, t, state.q1, state.dq1)
        p1, p2, dp1, dp2, ddp1, ddp2 = pv[:tracking.T_LAST].tolist()
        if self.qp is None:  # 'none': pure tracking of the fixed trajectory
            status = QPStatus.NONE
        else:
            if self.qp_recorder is not None:
                self.qp_recorder.append((self._x_ref.copy(), self._C.copy(), self._d.copy()))
            if feasible:
                # (17)'s exact skip: the regulation satisfies every row, so it is the solution.
                self.qp.skipped()
                status = QPStatus.SOLVED
            else:
                ddp1, ddp2, status = self._proxsuite(float(pv[tracking.X0]), float(pv[tracking.X1]))
                pv[tracking.DDP1], pv[tracking.DDP2] = ddp1, ddp2
                command_into(self._WJ, self._base, ddp1, ddp2, self._joint_sign, commanded, u)
        self._info = TickInfo((p1, p2), (dp1, dp2), (ddp1, ddp2), status, commanded)
        return u if self._nj == NQ1 else u[:NQ1]

    def _proxsuite(self, x0: float, x1: float) -> tuple[float, float, QPStatus]:
        """(17) through ProxSuite on this tick's rows, when the regulation (x0, x1) violates one."""
        assert self.qp is not None
        result = self.qp.solve_proxsuite(self._x_ref, self._C, self._d)
        ddp = [x0, x1]
        for i, x in zip(self.free, result.x.tolist(), strict=True):
            ddp[i] = x
        return ddp[0], ddp[1], result.status

    def _torque_pinocchio(self, t: float, state: State) -> np.ndarray:
        """``torque`` through ``pin.crba`` and ``pin.rnea`` (the reference the compiled tick is tested against)."""
        pv = self._pv
        tracking.advance(pv, self._cfg, t)
        q, dq = state.q1, state.dq1
        side = state.side
        p1, p2, dp1, dp2, ddp1, ddp2 = pv[:tracking.T_LAST].tolist()
        # The law is evaluated at the middle of the hold interval (module docstring).
        h = 0.0
        if self._midpoint:
            h = 0.5 * ((math.floor(t / self.dt + 1e-9) + 1.0) * self.dt - t)
        hh = 0.5 * h * h
        dpm1, dpm2 = dp1 + h * ddp1, dp2 + h * ddp2
        # Clamped into the domain as p1 itself is (_advance): after an infeasible QP the
        # least-violating p1_ddot may point out of it, and the family exists only inside.
        lo, hi = self.config.p1_domain
        p1m = min(max(p1 + h * dp1 + hh * ddp1, lo), hi)
        p2m = p2 + h * dp2 + hh * ddp2
        # (14) as v = Je p_ddot + ce at the mid-interval state, in the stance model's signs,
        # and that state into the stance model's configuration qs, vs.
        qs, vs = self._q[side], self._v[side]
        if self._coefficients is not None:
            # Family.evaluate's domain check cannot fail here: p1m lies in p1_domain, inside
            # the family's (checked at construction).
            reference_into(self._coefficients, p1m, p2m, q, dq, dpm1, dpm2, ddp1, ddp2, h, self.kp, self.kd,
                           STANCE_SIGN, self._extra, qs, vs, self._sje, self._sce)
        else:
            qd, J, n = self.family.evaluate((p1m, p2m), (dpm1, dpm2))
            tracking_into(q, dq, qd, J, n, dpm1, dpm2, ddp1, ddp2, h, self.kp, self.kd, STANCE_SIGN, self._extra,
                          qs, vs, self._sje, self._sce)
        # (7)-(8): [lambda; u'] = M (S v) + N q_dot + G, affine in p_ddot as WJ p_ddot + base.
        model, data = self._models[side], self._data[side]
        M = pin.crba(model, data, qs)
        rnea0 = pin.rnea(model, data, qs, vs, self._zero)
        x0, x1 = self.regulation()
        b = self._barrier
        b[0], b[1], b[2] = p1, dp1, dp2
        free0, free1 = self._free_codes
        commanded, u = np.empty(self._nj + 3), np.empty(self._nj)
        feasible = tick_rows(M, rnea0, self._sje, self._sce, self._G, self._g, free0, free1, x0, x1, b, self._WJ,
                             self._base, self._C, self._d, self._x_ref, self._joint_sign, commanded, u)
        if not self.free:  # 'none': pure tracking of the fixed trajectory
            ddp1 = ddp2 = 0.0
            status = QPStatus.NONE
        else:
            if self.qp_recorder is not None:
                self.qp_recorder.append((self._x_ref.copy(), self._C.copy(), self._d.copy()))
            assert self.qp is not None
            if feasible:
                # (17)'s exact skip: the regulation satisfies every row, so it is the solution.
                self.qp.skipped()
                ddp1, ddp2, status = x0, x1, QPStatus.SOLVED
            else:
                ddp1, ddp2, status = self._proxsuite(x0, x1)
                command_into(self._WJ, self._base, ddp1, ddp2, self._joint_sign, commanded, u)
        pv[tracking.DDP1], pv[tracking.DDP2] = ddp1, ddp2
        self._info = TickInfo((p1, p2), (dp1, dp2), (ddp1, ddp2), status, commanded)
        return u if self._nj == NQ1 else u[:NQ1]

    def info(self) -> TickInfo:
        """This tick's decision (``TickInfo``)."""
        return self._info


def _frozen(values: np.ndarray) -> np.ndarray:
    out = values.copy()
    out.flags.writeable = False
    return out
