"""The per-tick QP (17) on p_ddot: build it once, update and solve it every tick (ProxSuite).

min ||x - x_ref||^2  s.t.  C x <= d              (17), the rows C, d being (15)

x are the free components of p_ddot, x_ref the regulation (16). ``AccelerationQP`` builds
one ``proxsuite.proxqp.dense.QP`` and a slack twin once, then updates and warm-starts them
every tick; every solution's status *and* finiteness is checked before it is used.

ProxSuite's warm start cannot be saved (its solvers can be neither copied nor pickled
safely), but it is deterministic: ``snapshot()`` records the problems that reached it and
``restore()`` replays them into fresh solvers, which then continue bitwise as the originals.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from proxsuite import proxqp

_INF = 1e20


class QPStatus(IntEnum):
    """How a tick's p_ddot was chosen (logged per tick as an integer)."""

    #: No QP at all (strategy 'none': pure tracking).
    NONE = 0
    #: (17) solved: the commanded u and wrench satisfy (15).
    SOLVED = 1
    #: (17) infeasible: the least-violating p_ddot of the slack QP was taken.
    RELAXED = 2


class QPResult(NamedTuple):
    """Outcome of one solve of (17).

    Attributes:
        x: chosen free components of p_ddot [m/s^2, 1/s]; always finite.
        status: ``QPStatus.SOLVED`` or ``QPStatus.RELAXED``.
        iterations: ProxSuite iterations of the attempt that was kept (0 when x_ref was feasible).
        violation: largest violation of the QP's rows by x (0 when solved) [N or N m].
        converged: False only when even the slack QP failed twice and x fell back to x_ref.
    """

    x: np.ndarray
    status: QPStatus
    iterations: int
    violation: float
    converged: bool = True


def merge_parallel_rows(C: np.ndarray, d: np.ndarray,
                        tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same feasible set {x: C x <= d} with parallel rows merged into the tightest one.

    The result has the shape of (C, d): merged-away rows become 0 x <= INF, which constrain
    nothing. Kept rows are scaled to unit norm.

    Args:
        C: rows (m, n).
        d: right-hand sides (m,).
        tol: rows whose unit directions differ by less than this are parallel [-].

    Returns:
        (C', d', source): source[k] is the original row that merged row k is (scaled), -1 for none.
    """
    norms = np.linalg.norm(C, axis=1)
    Cn = C / np.where(norms > 0, norms, 1.0)[:, None]
    dn = d / np.where(norms > 0, norms, 1.0)
    C_out, d_out = np.zeros_like(C), np.full_like(d, _INF)
    source = np.full(len(d), -1)
    done = norms == 0
    k = 0
    for i in range(len(d)):
        if done[i]:
            continue
        same = np.flatnonzero(~done & (np.max(np.abs(Cn - Cn[i]), axis=1) < tol))
        tightest = same[np.argmin(dn[same])]
        C_out[k], d_out[k], source[k] = Cn[tightest], dn[tightest], tightest
        done[same] = True
        k += 1
    return C_out, d_out, source


class AccelerationQP:
    """min ||x - x_ref||^2 s.t. C x <= d (17), built once, updated every tick.

    A slack twin, min ||s||^2 + eps ||x - x_ref||^2 s.t. C x - s <= d, s >= 0, is built
    once too and used only when (17) is infeasible: it returns the least-violating x.

    Args:
        n: number of free components of p_ddot (1 or 2).
        n_in: number of rows of C.
    """

    #: ProxSuite absolute tolerance on the KKT residuals; solutions stay within ~1e-8 of the exact one.
    EPS = 1e-9
    #: Largest accepted violation of a row of (15) by a solution [N or N m].
    PRIMAL_TOL = 1e-7
    #: Weight of the regulation in the slack problem, small so violations dominate.
    SLACK_REG = 1e-6
    #: Newton steps allowed to polish the least-violating solution (``_polish``); one suffices
    #: when ProxSuite found the right violated rows.
    POLISH_STEPS = 8

    def __init__(self, n: int, n_in: int):
        self.n, self.n_in = n, n_in
        self._build()
        m = n + n_in
        self._H_slack = np.diag(np.concatenate([np.full(n, self.SLACK_REG), np.ones(n_in)]))
        self._C_slack = np.zeros((2 * n_in, m))
        self._C_slack[:n_in, n:] = -np.eye(n_in)
        self._C_slack[n_in:, n:] = -np.eye(n_in)
        self._d_slack = np.zeros(2 * n_in)
        self._lower = np.full(n_in, -_INF)
        self._multipliers: np.ndarray | None = None
        self._iterations = 0  # of the last accepted ProxSuite solve
        self._no_multipliers = np.zeros(n_in)
        self._no_multipliers.flags.writeable = False

    def _build(self) -> None:
        """Fresh ProxSuite solvers, never called yet."""
        self.qp = proxqp.dense.QP(self.n, 0, self.n_in)
        self._configure(self.qp)
        self.slack = proxqp.dense.QP(self.n + self.n_in, 0, 2 * self.n_in)
        self._configure(self.slack)
        self._first = self._slack_first = True
        self._history: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    @property
    def pristine(self) -> bool:
        """True while ProxSuite has never been called (every solve so far was an exact skip)."""
        return self._first and self._slack_first

    def snapshot(self) -> tuple:
        """What determines the solvers' next answers: the problems that reached ProxSuite so far."""
        return tuple(self._history)

    def restore(self, snapshot: tuple) -> None:
        """Continue from a ``snapshot()``: fresh solvers, the recorded problems replayed into them."""
        self._build()
        for x_ref, C, d in snapshot:  # each reached ProxSuite: replay it there, whatever a skip test says
            self.solve_proxsuite(x_ref, C, d)

    def _configure(self, qp: proxqp.dense.QP) -> None:
        qp.settings.eps_abs = self.EPS
        qp.settings.eps_rel = 0.0
        # The KKT residuals alone let x sit slightly inside an active row (complementarity
        # unchecked); the duality gap closes that.
        qp.settings.check_duality_gap = True
        qp.settings.eps_duality_gap_abs = self.EPS
        qp.settings.eps_duality_gap_rel = 0.0
        # ProxSuite's default infeasibility threshold (1e-4) declares feasible problems with
        # nearly parallel rows infeasible (found by the property tests: x >= 0.996, x >= 1);
        # a false "infeasible" would fail a push that the controller actually handles.
        qp.settings.eps_primal_inf = self.EPS
        qp.settings.max_iter = 100
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.verbose = False

    def solve(self, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> QPResult:
        """Solve (17) for this tick's rows; never raises on infeasibility (see ``QPResult.status``).

        When x_ref itself satisfies every row, it is the exact solution (the projection of a
        feasible point onto the feasible set is the point itself) and ProxSuite is not called:
        that is every tick of a nominal walk.

        Args:
            x_ref: the regulation (16) for the free components of p_ddot.
            C: the rows of (15) (and the domain and pace barriers), C x <= d.
            d: their right-hand sides.
        """
        if np.all(C @ x_ref <= d):
            self.skipped()
            return QPResult(x_ref.copy(), QPStatus.SOLVED, 0, 0.0)
        return self.solve_proxsuite(x_ref, C, d)

    def skipped(self) -> None:
        """Record that this tick's x_ref satisfied every row, so was the solution and ProxSuite was not called.

        For a caller that checked the rows itself (``control.tracking.tick_rows``) instead of
        calling ``solve``; ``kkt_residual`` then reports zero multipliers.
        """
        self._multipliers = self._no_multipliers

    def solve_proxsuite(self, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> QPResult:
        """``solve`` for a tick whose x_ref violates a row: ProxSuite, its retries, then the slack QP.

        Args:
            x_ref: the regulation (16) for the free components of p_ddot.
            C: the rows of (15) (and the domain and pace barriers), C x <= d.
            d: their right-hand sides.
        """
        self._multipliers = None
        self._history.append((x_ref.copy(), C.copy(), d.copy()))
        g = -x_ref
        if self._first:
            self.qp.init(np.eye(self.n), g, None, None, C, self._lower, d)
            self._first = False
        else:
            self.qp.update(g=g, C=C, u=d, update_preconditioner=False)
        self.qp.solve()
        x = self._accepted()
        if x is None:
            # Warm starts from a very different active set can stall ProxSuite (seen: 7906
            # iterations on a QP with no active row); a cold start solves those in a few.
            self.qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            self.qp.solve()
            x = self._accepted()
            if x is None:
                # ProxSuite's infeasibility test can be fooled by parallel rows (for one free
                # component every row is parallel): rows x >= 0.99999988 and x >= 1 were
                # declared infeasible. Merging them is an exact reformulation.
                C_merged, d_merged, source = merge_parallel_rows(C, d)
                self.qp.update(g=g, C=C_merged, u=d_merged, update_preconditioner=False)
                self.qp.solve()
                # The multipliers of the original rows: the kept row's, rescaled; none on the others.
                kept = source >= 0
                self._multipliers = np.zeros(self.n_in)
                norms = np.linalg.norm(C[source[kept]], axis=1)
                self._multipliers[source[kept]] = self.qp.results.z[kept] / norms
                x = self._accepted()
            self.qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            if x is None:
                return self._least_violating(x_ref, C, d)
        return QPResult(x, QPStatus.SOLVED, self._iterations, 0.0)

    def _accepted(self) -> np.ndarray | None:
        """ProxSuite's solution (a copy) if it solved (17) with every row within ``PRIMAL_TOL``, else None.

        ProxSuite's own primal residual is max(C x - d)_+ here (no equality rows). Each
        attribute of its results is a conversion, and numpy's ``isfinite`` on two entries
        costs more than the rest of the check: the finiteness test is a sum of Python floats
        (NaN and inf propagate into it).
        """
        res = self.qp.results
        info = res.info
        if info.status != proxqp.PROXQP_SOLVED or not info.pri_res <= self.PRIMAL_TOL:
            return None
        x = res.x.copy()
        self._iterations = int(info.iter)
        return x if math.isfinite(sum(x.tolist())) else None

    def _least_violating(self, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> QPResult:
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
        if not self._slack_usable():
            # A warm-started slack QP has been seen to diverge (x = NaN after 108,221
            # iterations at a soft touchdown); from a cold start it converges.
            self.slack.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            self.slack.solve()
            self.slack.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        res = self.slack.results
        converged = self._slack_usable()
        # Never a non-finite p_ddot: if both attempts failed, fall back to the regulation itself.
        x = self._polish(res.x[:n], x_ref, C, d) if converged else x_ref.copy()
        return QPResult(x, QPStatus.RELAXED, int(res.info.iter), float(np.max(C @ x - d, initial=0.0)), converged)

    def _polish(self, x0: np.ndarray, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The exact least-violating x near ProxSuite's answer ``x0``.

        With the slacks eliminated the slack problem is min sum over violated rows of
        (c_i x - d_i)^2 + eps |x - x_ref|^2, a strictly convex piecewise quadratic; on the
        rows x0 violates it is one linear system. Newton steps on it, with every sum taken in
        a fixed order, give an answer that depends only on (x_ref, C, d): ProxSuite's own
        answers to the same problem differ at 1e-14 from one solver object to another (its
        round-off follows memory alignment), which would make identical runs differ. Returns
        ``x0`` if the violated rows do not settle (a row exactly on its bound).
        """
        n, eps = self.n, self.SLACK_REG
        rows, bounds, ref = C.tolist(), d.tolist(), x_ref.tolist()

        def violated(x: list[float]) -> list[int]:
            return [i for i, (c, b) in enumerate(zip(rows, bounds, strict=True))
                    if sum(c[j] * x[j] for j in range(n)) > b]

        x = x0.tolist()
        active = violated(x)
        for _ in range(self.POLISH_STEPS):
            H = [[eps if a == b else 0.0 for b in range(n)] for a in range(n)]
            g = [eps * ref[a] for a in range(n)]
            for i in active:
                c = rows[i]
                for a in range(n):
                    g[a] += c[a] * bounds[i]
                    for b in range(n):
                        H[a][b] += c[a] * c[b]
            if n == 1:
                x = [g[0] / H[0][0]]
            elif n == 2:
                det = H[0][0] * H[1][1] - H[0][1] * H[1][0]
                x = [(H[1][1] * g[0] - H[0][1] * g[1]) / det, (H[0][0] * g[1] - H[1][0] * g[0]) / det]
            else:
                return x0.copy()
            now = violated(x)
            if now == active:
                return np.array(x)
            active = now
        return x0.copy()

    def _slack_usable(self) -> bool:
        res = self.slack.results
        return res.info.status == proxqp.PROXQP_SOLVED and bool(np.all(np.isfinite(res.x)))

    def kkt_residual(self, x: np.ndarray, x_ref: np.ndarray, C: np.ndarray, d: np.ndarray) -> dict[str, float]:
        """KKT residuals of the solution x of the last ``solve`` (17): stationarity, feasibility, sign, complementarity.

        The multipliers are ProxSuite's, or zero when x_ref was feasible and ProxSuite was skipped.
        """
        z = self.qp.results.z if self._multipliers is None else self._multipliers
        return {"stationarity": float(np.max(np.abs(x - x_ref + C.T @ z))),
                "primal": float(np.max(C @ x - d, initial=0.0)),
                "dual_sign": float(max(0.0, -np.min(z))),
                "complementarity": float(np.max(np.abs(z * (C @ x - d))))}
