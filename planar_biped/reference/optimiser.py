"""The NLP of one optimal step (section 4.2, first two bullets), solved with CasADi/IPOPT.

Each of the five joints q1 follows a 4th-degree polynomial of time over [0, T].
The optimiser minimises the paper's energy criterion int_0^T sum u_i^2 dt (every torque of
(7), the swing ankle's too when the feet have mass) subject to the single-support dynamics
(7)-(8), the contact and torque inequalities (9)-(10) with the CoP kept
``GaitConfig.cop_margin`` inside the foot, the URDF's position limits of the six leg joints
(q1 and the slaved swing ankle), and periodicity through the impact law (6), plus the
constraints without which the optimum degenerates (``docs/modelling.md``: trunk within
+-30 deg, swing-foot clearance, downward touchdown, physical impact).

The dynamics are CasADi expressions generated from the Pinocchio model's own tree
(``model.casadi_twin``); IPOPT solves the NLP with the exact Hessian. The path constraints
are enforced at Gauss-Legendre nodes (plus both ends of the step, and past its end over
``GaitConfig.overrun``), then checked on a grid ``check_factor`` times denser; violated
check points join the enforced set and the NLP is solved again (an exchange method for
this semi-infinite problem), so the returned gait satisfies every constraint on the dense
grid.

Time is normalised inside the NLP, s = t / T in [0, 1], which keeps the coefficients of the
polynomials of order one whatever the duration; ``Gait`` stores them in powers of t [s].
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace

import casadi as ca
import numpy as np

from ..config import DEFAULT, GaitConfig
from ..errors import OptimisationError, ParameterError
from ..model.biped import LIMITED_JOINTS, Biped
from ..model.casadi_twin import StanceFunctions
from ..model.coordinates import NQ1, Q1_NAMES, STANCE_SIGN, SWING_ANKLE_ROW
from ..model.impact import RELABEL_POSITION, RELABEL_VELOCITY, STANCE_ANKLE
from .gait import NCOEF, Gait, basis

#: Enforced path rows keep this many check tolerances of slack (see ``_solver``).
_BACKOFF = 10.0
#: Exchange points come in blocks of this many NLP parameters.
_SLOTS = 48
#: A constraint is reported active when its slack is below this, in its own unit.
ACTIVE_SLACK = 1e-6
_MAX_EXCHANGES = 8
#: IPOPT converges in 20-60 iterations on these problems; a start that needs more has
#: wandered off, and the next deterministic start is cheaper than waiting.
_MAX_ITER = 300
#: Range of the free duration of the preferred gait [s].
DURATION_BOUNDS = (0.15, 1.5)
#: A URDF position limit beyond this magnitude [rad] means "unlimited" (continuous joints).
UNLIMITED = 1e6
#: Where the path constraints are enforced past the step's end, as fractions of ``GaitConfig.overrun``.
OVERRUN_POINTS = (0.5, 1.0)
#: A start is (initial duration T [s], coefficients in powers of s (5x5) [rad]).
Start = tuple[float, np.ndarray]


class GaitOptimiser:
    """Builds the symbolic pieces once per robot and settings, then solves gait NLPs.

    Args:
        biped: the robot; its Pinocchio stance model is the source of every expression.
        config: gait settings (``GaitConfig``).
    """

    def __init__(self, biped: Biped, config: GaitConfig = DEFAULT.gait):
        if config.n_nodes < 3 or config.check_factor < 1:
            raise ParameterError(f"n_nodes ({config.n_nodes}) must be >= 3 and check_factor "
                                 f"({config.check_factor}) >= 1")
        if not 0.0 <= config.impulse_friction_margin < biped.contact.mu:
            raise ParameterError(f"impulse_friction_margin ({config.impulse_friction_margin}) must be in "
                                 f"[0, mu = {biped.contact.mu})")
        self.biped = biped
        self.config = config
        self.stance = biped.stance["left"]  # the legs are identical: one side serves both
        self.fun = StanceFunctions(self.stance, STANCE_SIGN, biped.foot.ankle_height)
        self.G, self.g = biped.constraint_rows(config.cop_margin)
        torques = list(Q1_NAMES) + ["swing_ankle"] * (biped.nj - NQ1)
        # The URDF's finite position limits of the six joints (q1 and the slaved swing ankle).
        self.limits = [(k, side, float(value)) for k, name in enumerate(LIMITED_JOINTS)
                       for side, value in (("min", biped.position_limits[k, 0]), ("max", biped.position_limits[k, 1]))
                       if abs(value) < UNLIMITED]
        #: Names of the inequality rows at one point of the step, in the order of ``_path_fn``.
        self.path_names = tuple([f"torque_max_{n}" for n in torques] + [f"torque_min_{n}" for n in torques]
                                + ["friction_forward", "friction_backward", "normal_force", "cop_heel", "cop_toe",
                                   "trunk_forward", "trunk_backward"]
                                + [f"position_{side}_{LIMITED_JOINTS[k]}" for k, side, _ in self.limits]
                                + ["clearance"])
        nodes, weights = np.polynomial.legendre.leggauss(config.n_nodes)
        self.quad_nodes = 0.5 * (nodes + 1.0)
        self.quad_weights = 0.5 * weights
        # Both ends of the step join the enforced set: the dense grid contains them.
        self.base_points = np.concatenate([[0.0], self.quad_nodes, [1.0]])
        self.check_points = np.linspace(0.0, 1.0, config.check_factor * config.n_nodes + 1)
        if not (np.isfinite(config.overrun) and config.overrun >= 0.0):
            raise ParameterError(f"overrun must be a non-negative number of seconds, got {config.overrun}")
        self._path_fn = self._build_path_function()
        self._solvers: dict = {}

    # -- symbolic pieces ------------------------------------------------------------------
    def _build_path_function(self) -> ca.Function:
        """(C (5x5 in powers of s), T, s) -> path inequality rows h <= 0, and u."""
        C = ca.SX.sym("C", NQ1, NCOEF)
        T = ca.SX.sym("T")
        s = ca.SX.sym("s")
        powers = ca.vertcat(*[s ** k for k in range(NCOEF)])
        q = C @ powers
        dq = C @ ca.jacobian(powers, s) / T
        ddq = C @ ca.jacobian(ca.jacobian(powers, s), s) / T ** 2
        u, lam = self.fun.inverse_dynamics(q, dq, ddq)
        pos, _ = self.fun.swing_sole(q, dq)
        cfg = self.config
        pitch = -(q[0] + q[1] + q[2])
        joints = ca.vertcat(q, ca.DM(SWING_ANKLE_ROW).T @ q)  # the six of ``LIMITED_JOINTS``
        limits = [value - joints[k] if side == "min" else joints[k] - value for k, side, value in self.limits]
        rows = ca.vertcat(
            ca.DM(self.G) @ ca.vertcat(u, lam) - ca.DM(self.g),  # (9)-(10), CoP with margin
            pitch - cfg.trunk_limit, -pitch - cfg.trunk_limit,
            *limits,
            # Clearance profile clearance * 4 s (1 - s): zero at both ends, where the
            # touchdown/lift-off conditions take over; void past the end (the overrun),
            # where the landing foot would be below the ground.
            ca.if_else(s < 1.0, cfg.clearance * 4.0 * s * (1.0 - s) - pos[1], -1.0),
        )
        return ca.Function("path", [C, T, s], [rows, u])

    def _terminal_names(self) -> list[str]:
        """Names of the touchdown and impact inequalities, in the order of ``_terminal_function``."""
        names = ["touchdown_descent", "liftoff", "impulse_normal", "impact_friction_forward",
                 "impact_friction_backward"]
        if self.fun.massive_feet:
            names += ["impulse_cop_heel", "impulse_cop_toe"]
        if self.config.touchdown_speed_cap is not None:
            names += ["touchdown_speed_forward", "touchdown_speed_backward"]
        return names

    def _terminal_function(self, kind: str) -> ca.Function:
        """(x, L) -> touchdown and impact inequalities (<= 0), equalities (= 0), and a record.

        x = [vec(C), T, v+ (without the foot pitch), Lambda (and mu with massive feet)]; C in
        powers of s.
        """
        cfg = self.config
        C = ca.SX.sym("C", NQ1, NCOEF)
        T = ca.SX.sym("T")
        keep = self.fun.impact_keep
        vk = ca.SX.sym("vplus", len(keep))
        vplus = ca.SX.zeros(self.stance.floating.nv)
        for j, i in enumerate(keep):
            vplus[i] = vk[j]
        Lam = ca.SX.sym("Lambda", self.fun.n_impulse)
        mu_a = ca.SX.sym("mu", 1 if self.fun.massive_feet else 0)
        par = ca.SX.sym("L")
        L = cfg.speed * T if kind == "preferred" else par
        x = ca.vertcat(ca.vec(C), T, vk, Lam, mu_a)
        q_end, dq_end = C @ ca.DM(basis(1.0, 0)[0]), C @ ca.DM(basis(1.0, 1)[0]) / T
        q_start, dq_start = C @ ca.DM(basis(0.0, 0)[0]), C @ ca.DM(basis(0.0, 1)[0]) / T
        pos_end, vel_end = self.fun.swing_sole(q_end, dq_end)
        M, J_land, J_lift = self.fun.impact_terms(q_end)
        nb = self.fun.nb
        v_minus = ca.vertcat(ca.SX.zeros(nb), ca.DM(self.fun.S) @ dq_end)  # stance foot was still
        lift = J_lift @ vplus
        mu = self.biped.contact.mu - cfg.impulse_friction_margin
        ineq = [vel_end[1],  # the swing foot lands moving down
                -lift[1],  # the old stance foot lifts off
                -Lam[1],  # the impulse pushes
                Lam[0] - mu * Lam[1], -Lam[0] - mu * Lam[1]]  # and lies in the friction cone (with a margin)
        if self.fun.massive_feet:
            # The impulse's centre of pressure on the landing sole, -(m + h Lx) / Lz, inside the margin.
            foot, margin = self.biped.foot, cfg.cop_margin
            moment = Lam[2] + foot.ankle_height * Lam[0]
            ineq += [moment + (foot.heel_x + margin) * Lam[1], -moment - (foot.toe_x - margin) * Lam[1]]
        if cfg.touchdown_speed_cap is not None:
            ineq += [vel_end[0] - cfg.touchdown_speed_cap, -vel_end[0] - cfg.touchdown_speed_cap]
        if self.fun.massive_feet:
            # (6) with massive feet: every row, the lifting ankle's impulse mu on its own coordinate.
            servo = ca.SX.zeros(self.stance.floating.nv)
            servo[STANCE_ANKLE] = mu_a
            law = M @ (vplus - v_minus) - J_land.T @ Lam - servo
        else:
            law = (M @ (vplus - v_minus) - J_land.T @ Lam)[keep]
        eq = ca.vertcat(
            pos_end[1], pos_end[0] - L,  # the swing sole lands at height 0, one step ahead
            q_start - ca.DM(RELABEL_POSITION) @ q_end,  # periodic positions
            law,  # impact law (6)
            J_land @ vplus,  # the landing foot stops
            # periodic velocities: the post-impact state, relabelled, starts the step
            dq_start - ca.DM(RELABEL_VELOCITY) @ ca.vertcat(vplus[self.fun.base_pitch], vplus[nb:nb + NQ1]),
        )
        record = ca.vertcat(vel_end, Lam[:2], lift)
        return ca.Function(f"terminal_{kind}", [x, par], [ca.vertcat(*ineq), eq, record])

    def _solver(self, kind: str, n_extra: int, warm: bool):
        """IPOPT solver with the base points fixed and ``n_extra`` exchange points as parameters.

        The base points (both ends and the Gauss-Legendre nodes) are constants, so the cost
        quadrature and the path constraints share one expression per node.
        """
        key = (kind, n_extra, warm)
        if key in self._solvers:
            return self._solvers[key]
        cfg = self.config
        terminal = self._terminal_function(kind)
        nx = NQ1 * NCOEF + 1 + len(self.fun.impact_keep) + self.fun.n_impulse + int(self.fun.massive_feet)
        x = ca.SX.sym("x", nx)
        p = ca.SX.sym("p", 1 + n_extra)  # [L, s of the exchange points]
        C = ca.reshape(x[: NQ1 * NCOEF], NQ1, NCOEF)
        T = x[NQ1 * NCOEF]
        nbase = len(self.base_points)
        rows, u = self._path_fn.map(nbase)(C, T, ca.DM(self.base_points).T)
        # Cost: Gauss-Legendre quadrature of sum u^2 over s in [0, 1], times T for dt = T ds.
        cost = T * ca.sum2(ca.sum1(u[:, 1:-1] ** 2) * ca.DM(self.quad_weights).T)
        if cfg.cost_per_metre:
            cost = cost / (cfg.speed * T if kind == "preferred" else p[0])
        # The clearance row (the last) is void at both ends, where the feet touch the ground.
        path_blocks = [ca.vec(rows[:-1, [0, nbase - 1]]), ca.vec(rows[:, 1:-1])]
        if cfg.overrun > 0.0:
            # Past the step's end (no clearance there): s = 1 + k overrun / T, as T varies.
            over = 1.0 + ca.DM(OVERRUN_POINTS).T * cfg.overrun / T
            rows_over, _ = self._path_fn.map(len(OVERRUN_POINTS))(C, T, over)
            path_blocks.append(ca.vec(rows_over[:-1, :]))
        if n_extra:
            extra, _ = self._path_fn.map(n_extra)(C, T, p[1:].T)
            path_blocks.append(ca.vec(extra))
        path = ca.vertcat(*path_blocks)
        ineq, eq, _ = terminal(x, p[0])
        g = ca.vertcat(path, ineq, eq)
        n_ineq = path.numel() + ineq.numel()
        nlp = {"x": x, "f": cost, "g": g, "p": p}
        opts: dict[str, bool | float | str] = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": cfg.tol, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": _MAX_ITER,
            "ipopt.bound_relax_factor": 0.0}
        if warm:
            # Exchange rounds restart next to the previous optimum: keep its multipliers.
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                         "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9})
        solver = ca.nlpsol(f"gait_{kind}_{n_extra}_{int(warm)}", "ipopt", nlp, opts)
        lbg = np.concatenate([np.full(n_ineq, -np.inf), np.zeros(eq.numel())])
        ubg = np.zeros(g.numel())
        # Back the path rows off by the check tolerance: a peak found next to an enforced
        # point then has that much room, and the exchange rounds terminate.
        ubg[: path.numel()] = -_BACKOFF * cfg.tol
        entry = (solver, lbg, ubg, terminal, path.numel() - n_extra * len(self.path_names))
        self._solvers[key] = entry
        return entry

    # -- numeric helpers ------------------------------------------------------------------
    def _unpack(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        C = np.asarray(x[: NQ1 * NCOEF]).reshape(NCOEF, NQ1).T  # ca.vec is column-major
        return C, float(x[NQ1 * NCOEF])

    def _pack(self, C: np.ndarray, T: float) -> np.ndarray:
        """Initial x: coefficients and duration, the impact's v+, Lambda (and mu) from Pinocchio."""
        q_end = C @ basis(1.0, 0)[0]
        dq_end = C @ basis(1.0, 1)[0] / T
        vplus, Lam, _, mu = self.fun.impact(q_end, dq_end)
        tail = [mu] if self.fun.massive_feet else []
        return np.concatenate([C.T.ravel(), [T], vplus[self.fun.impact_keep], Lam, tail])

    def path_rows(self, C: np.ndarray, T: float, points: np.ndarray) -> np.ndarray:
        """Inequality rows h(s) <= 0 at each s, shape (len(points), n_rows)."""
        rows, _ = self._path_fn.map(len(points))(C, T, np.asarray(points)[None, :])
        rows = np.array(rows).T
        ends = (points <= 0.0) | (points >= 1.0)
        rows[ends, -1] = -np.inf  # no clearance constraint where the feet touch the ground
        return rows

    def initial_coefficients(self, step_length: float) -> np.ndarray:
        """Deterministic symmetric walking guess, in powers of s (5x5) [rad].

        Both legs nearly straight (knees bent 0.1 rad), the stance leg sweeping from
        leaning back to leaning forward by the half-step angle, the swing leg mirroring it
        with its knee flexing mid-step to lift the foot, the trunk upright.  The pose at
        s = 0 is the relabelled pose at s = 1, so positions start periodic. The guess is a
        path; its timing is the NLP's.

        Args:
            step_length: the step to guess for [m].
        """
        leg = self._leg_length()
        alpha = float(np.arcsin(np.clip(step_length / (2.0 * leg), -0.9, 0.9)))
        kappa, lift = 0.1, 0.6
        s = np.linspace(0.0, 1.0, 21)
        beta = alpha * (2.0 * s - 1.0)  # stance leg lean, forward positive [rad]
        k_swing = kappa + lift * 4.0 * s * (1.0 - s)
        q = np.zeros((s.size, NQ1))
        q[:, 0] = -(beta + kappa / 2)  # stance ankle: shank leaning forward needs q_sa < 0
        q[:, 1] = kappa
        q[:, 2] = beta - kappa / 2  # trunk pitch -(q0 + q1 + q2) = 0
        q[:, 3] = -beta - k_swing / 2  # swing thigh ahead when beta > 0 (mirror of stance)
        q[:, 4] = k_swing
        coef, *_ = np.linalg.lstsq(basis(s, 0), q, rcond=None)
        return coef.T

    def _leg_length(self) -> float:
        """Hip to swing ankle at the zero pose [m], read from the Pinocchio model."""
        pts = self.stance.points(np.zeros(NQ1))
        return float(pts["hip"][1] - pts["swing_ankle"][1])

    # -- solving --------------------------------------------------------------------------
    def solve(self, kind: str, step_length: float, starts: Sequence[Start], what: str) -> Gait:
        """Solve from each start, keep the cheapest converged gait.

        Args:
            kind: 'preferred' (free duration, L = speed T) or 'fixed' (duration = the starts').
            step_length: L [m] for 'fixed' (ignored by 'preferred').
            starts: (initial duration [s], coefficients in powers of s) pairs, tried in order.
            what: how to name the gait in an error message.

        Raises:
            OptimisationError: no start converged to a gait meeting every constraint.
        """
        t0 = time.perf_counter()
        best, failures = None, []
        for T0, C0 in starts:
            try:
                gait = self._solve_one(kind, step_length, T0, C0)
            except OptimisationError as exc:
                failures.append(f"start T = {T0:.3f} s: {exc}")
                continue
            if best is None or gait.cost < best.cost - 1e-9:
                best = gait
        if best is None:
            raise OptimisationError(f"every start failed for the {what}: " + " | ".join(failures)
                                    + ". Try more n_nodes or looser constraints (GaitConfig), and check "
                                    "the step is feasible for the robot.")
        return replace(best, solve_seconds=time.perf_counter() - t0)

    def _solve_one(self, kind: str, step_length: float, duration: float, C0: np.ndarray) -> Gait:
        """One start: solve, check densely, add the violated peaks, solve again (exchange method)."""
        if kind == "preferred":
            step_length = self.config.speed * duration  # a label only: L = speed T is a constraint
        x0 = self._pack(C0, duration)
        lbT, ubT = DURATION_BOUNDS if kind == "preferred" else (duration, duration)
        lbx, ubx = np.full(x0.size, -np.inf), np.full(x0.size, np.inf)
        lbx[NQ1 * NCOEF], ubx[NQ1 * NCOEF] = lbT, ubT
        extras: list[float] = []  # exchange points, in order of arrival
        multipliers = None
        for exchange in range(_MAX_EXCHANGES + 1):
            x0, multipliers, terminal, status, cost = self._exchange_round(
                kind, step_length, x0, lbx, ubx, extras, multipliers, exchange)
            C, T = self._unpack(x0)
            rows = self.path_rows(C, T, self._check_grid(T))
            peaks, peak_values = self._refined_peaks(C, T, rows)
            worst = float(np.concatenate([rows.max(axis=1), peak_values]).max())
            if worst <= self.config.tol:
                break
            bad = self._new_exchange_points(peaks, peak_values, extras, T)
            if not bad:
                raise OptimisationError(f"the dense check finds a violation of {worst:.3g} at an enforced "
                                        f"point ({kind}, L = {step_length} m): IPOPT's tolerance is too loose")
            extras += bad
        else:
            raise OptimisationError(f"the dense check still finds violations up to {worst:.3g} after "
                                    f"{_MAX_EXCHANGES} exchange rounds ({kind}, L = {step_length} m)")
        return self._gait(kind, step_length, x0, terminal, status, cost, rows, extras, peaks, exchange)

    def _exchange_round(self, kind, step_length, x0, lbx, ubx, extras, multipliers, exchange):
        """Solve the NLP with the current exchange points, warm-started from the last round.

        Returns:
            (x, multipliers for the next round, the terminal function, IPOPT's status, cost).
        """
        nrow = len(self.path_names)
        # Pad the exchange points to a multiple of _SLOTS (building a solver costs more than
        # solving it, so few sizes are built) with the node of most slack, whose duplicate
        # rows cannot make the constraints degenerate.
        slots = 0 if not extras else -(-len(extras) // _SLOTS) * _SLOTS
        pad = [self._slackest_node(x0)] * (slots - len(extras))
        solver, lbg, ubg, terminal, nbase_rows = self._solver(kind, slots, exchange > 0)
        args = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg,
                "p": np.concatenate([[step_length], extras, pad])}
        if multipliers is not None:
            (old_base, old_extra, old_tail), lam_x = multipliers
            new_extra = np.zeros(slots * nrow)
            new_extra[: old_extra.size] = old_extra
            args["lam_g0"] = np.concatenate([old_base, new_extra, old_tail])
            args["lam_x0"] = lam_x
        sol = solver(**args)
        stats = solver.stats()
        status = stats["return_status"]
        if not stats["success"]:
            raise OptimisationError(f"IPOPT returned {status} after {stats['iter_count']} iterations "
                                    f"({kind}, exchange round {exchange})")
        lg = np.array(sol["lam_g"]).ravel()
        n_real = len(extras) * nrow
        lam_g = (lg[:nbase_rows], lg[nbase_rows: nbase_rows + n_real], lg[nbase_rows + slots * nrow:])
        return (np.array(sol["x"]).ravel(), (lam_g, np.array(sol["lam_x"]).ravel()), terminal, status,
                float(sol["f"]))

    def _s_max(self, T: float) -> float:
        """The last normalised time at which the path constraints hold: 1 + overrun / T."""
        return 1.0 + self.config.overrun / T

    def _check_grid(self, T: float) -> np.ndarray:
        """The dense check grid over [0, 1], continued at the same spacing over the overrun."""
        grid = self.check_points
        if self.config.overrun <= 0.0:
            return grid
        h = grid[1] - grid[0]
        s_max = self._s_max(T)
        past = np.minimum(1.0 + h * np.arange(1, int(np.ceil((s_max - 1.0) / h)) + 1), s_max)
        return np.concatenate([grid, past])

    def _new_exchange_points(self, peaks: list[float], peak_values: np.ndarray, extras: list[float],
                             T: float) -> list[float]:
        """The violated peaks, each with a small cluster around it, not enforced yet."""
        # The peak still drifts as the solution changes, and the cluster keeps it pinned.
        known = set(extras) | set(self.base_points)
        h = self.check_points[1] - self.check_points[0]
        return sorted({float(np.clip(s + d, 0.0, self._s_max(T))) for s, v in zip(peaks, peak_values, strict=True)
                       if v > self.config.tol for d in (0.0, -h / 8, h / 8, -h / 64, h / 64)} - known)

    def _gait(self, kind, step_length, x, terminal, status, cost, rows, extras, peaks, exchanges) -> Gait:
        """The ``Gait`` of a converged solution, with its active constraints and worst violation."""
        C, T = self._unpack(x)
        ineq, _, record = (np.array(v).ravel() for v in terminal(x, step_length))
        vel_end, Lam = record[:2], record[2:4]
        over = 1.0 + np.array(OVERRUN_POINTS) * self.config.overrun / T if self.config.overrun > 0.0 else np.zeros(0)
        enforced = np.concatenate([self.base_points, over, extras])
        all_rows = np.concatenate([rows, self.path_rows(C, T, enforced), self.path_rows(C, T, np.array(peaks))])
        slack = all_rows.max(axis=0)
        names = self._terminal_names()
        active = [n for n, v in zip(self.path_names, slack, strict=True) if v > -ACTIVE_SLACK]
        active += [n for n, v in zip(names, ineq, strict=True) if v > -ACTIVE_SLACK]
        violation = float(max(slack.max(), ineq.max()))
        if violation > self.config.tol:
            raise OptimisationError(f"the optimum violates a constraint by {violation:.3g} ({kind})")
        coefficients = C / T ** np.arange(NCOEF)  # powers of s -> powers of t
        L = self.config.speed * T if kind == "preferred" else step_length
        return Gait(coefficients=coefficients, duration=T, step_length=float(L), cost=cost,
                    max_violation=violation, solve_seconds=0.0, active=tuple(active), status=status,
                    touchdown_velocity=(float(vel_end[0]), float(vel_end[1])),
                    impulse=(float(Lam[0]), float(Lam[1])), exchanges=exchanges,
                    enforced_points=len(enforced))

    def _refined_peaks(self, C: np.ndarray, T: float, rows: np.ndarray,
                       zooms: int = 3, points: int = 21) -> tuple[list[float], np.ndarray]:
        """Every local maximum of every row along s, located between the check points.

        A violation can peak between two check points (the CoP row overshoots by ~1e-4 N m
        on a 400-point grid), so each grid maximum is refined by zooming on its bracket;
        adding the refined peaks to the enforced set makes the constraints hold
        continuously, not only on the grid.

        Returns:
            (s of each refined peak, the largest row value there).
        """
        grid = self._check_grid(T)
        s_max = self._s_max(T)
        padded = np.pad(rows, ((1, 1), (0, 0)), constant_values=-np.inf)
        is_max = np.isfinite(rows) & (rows >= padded[:-2]) & (rows >= padded[2:])
        idx, row = np.nonzero(is_max)
        if idx.size == 0:
            return [], np.zeros(0)
        h = grid[1] - grid[0]
        lo, hi = np.clip(grid[idx] - h, 0.0, s_max), np.clip(grid[idx] + h, 0.0, s_max)
        frac = np.linspace(0.0, 1.0, points)
        for _ in range(zooms):
            sub = lo[:, None] + (hi - lo)[:, None] * frac  # (candidates, points)
            vals = self.path_rows(C, T, sub.ravel())[:, :].reshape(sub.shape + (rows.shape[1],))
            vals = vals[np.arange(idx.size), :, row]
            best = np.argmax(vals, axis=1)
            centre = sub[np.arange(idx.size), best]
            half = (hi - lo) / (points - 1)
            lo, hi = np.clip(centre - half, 0.0, s_max), np.clip(centre + half, 0.0, s_max)
        peaks = [float(x) for x in centre]
        return peaks, self.path_rows(C, T, np.array(peaks)).max(axis=1)

    def _slackest_node(self, x: np.ndarray) -> float:
        C, T = self._unpack(x)
        interior = self.base_points[1:-1]
        return float(interior[np.argmin(self.path_rows(C, T, interior).max(axis=1))])


