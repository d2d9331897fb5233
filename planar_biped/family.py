"""The reference family q1d(p) of (12), its derivatives J(p) and n(p, p_dot), fit, save, load.

q1d(p) = sum_j sum_k a_kj p1^k p2^j     (12)

with p1 the step length [m] and p2 the virtual time [s].  The coefficients are built from
nine optimal gaits (``gaits``) exactly as the four bullets of the paper's section 4.2:

1. the mid-step positions (p2 = T*/2), end positions and end velocities (p2 = T*) of the
   nine gaits are interpolated by 4th-degree polynomials of p1, exact at p1*;
2. the start positions are the relabelled end positions (both feet flat at impact);
3. the start velocities come from the impact law (6) applied to the interpolated end
   states over a dense series of p1, then are fitted by a 4th-degree polynomial exact at p1*;
4. for each power of p1, the five conditions q(0), dq(0), q(T*/2), q(T*), dq(T*) fix the
   five coefficients in p2 exactly.

At p1 = p1* the family therefore reproduces the preferred gait, so that no impact-time
mismatch occurs on the nominal walk.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .casadi_dynamics import StanceFunctions
from .config import DEFAULT, DEFAULT_FAMILY, GaitConfig
from .errors import FamilyError, ParameterError
from .gaits import NCOEF, RELABEL_POSITION, Gait
from .kernels import family_eval
from .model import _STANCE_SIGN, NQ1, Biped

FORMAT_VERSION = 1
DEGREE_P1 = 4
#: Number of step lengths at which the impact law is evaluated (bullet 3).
N_IMPACT_SERIES = 50
_REGENERATE = "Regenerate it with `python scripts/optimize_gaits.py` (writes data/family.npz)."
#: Grid on which the interpolation error at each gait is measured.
_FIT_GRID = 201
#: Slack on the p1 domain, so that a p1 on its bound after rounding is accepted [m].
_DOMAIN_SLACK = 1e-9


def fit_exact_at(x: np.ndarray, y: np.ndarray, x_star: float, y_star: np.ndarray,
                 degree: int = DEGREE_P1) -> np.ndarray:
    """Least-squares polynomial of ``x`` through (x, y), constrained to pass through (x_star, y_star).

    Args:
        x: (n,) abscissae.
        y: (n, m) values, one column per fitted quantity.
        x_star: the abscissa at which the fit must be exact.
        y_star: (m,) the values there.

    Returns:
        (degree + 1, m) coefficients in powers of x (not of x - x_star).
    """
    # Fit in powers of (x - x_star): exactness at x_star is then the constant term.
    dx = np.asarray(x, dtype=float) - x_star
    V = dx[:, None] ** np.arange(1, degree + 1)
    rest, *_ = np.linalg.lstsq(V, np.asarray(y) - y_star, rcond=None)
    centred = np.vstack([y_star, rest])
    return _shift_powers(centred, x_star)


def _shift_powers(centred: np.ndarray, x0: float) -> np.ndarray:
    """Coefficients in powers of x from coefficients in powers of (x - x0)."""
    from math import comb

    n = centred.shape[0]
    out = np.zeros_like(centred)
    for k in range(n):
        for i in range(k + 1):
            out[i] += centred[k] * comb(k, i) * (-x0) ** (k - i)
    return out


def _powers(x: float, n: int = NCOEF) -> np.ndarray:
    return x ** np.arange(n)




def _p2_conditions(T: float) -> np.ndarray:
    """Rows mapping the p2-coefficients to (q(0), dq(0), q(T/2), q(T), dq(T))."""
    k = np.arange(NCOEF)
    d = np.zeros(NCOEF)
    d[1:] = k[1:] * T ** (k[1:] - 1)
    return np.vstack([_powers(0.0), np.eye(NCOEF)[1], _powers(T / 2), _powers(T), d])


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
        urdf_sha256, settings: What the family was made from (see ``save``).
    """

    def __init__(self, coefficients: np.ndarray, p1_star: float, T_star: float,
                 domain: tuple[float, float], gaits: list[Gait], urdf_sha256: str, settings: dict):
        self.coefficients = np.ascontiguousarray(coefficients, dtype=float)
        if self.coefficients.shape != (NQ1, NCOEF, NCOEF):
            raise FamilyError(f"coefficients must be ({NQ1}, {NCOEF}, {NCOEF}), got {self.coefficients.shape}")
        self.p1_star = float(p1_star)
        self.T_star = float(T_star)
        self.domain = ((float(domain[0]), float(domain[1])), (0.0, self.T_star))
        self.gaits = list(gaits)
        self.urdf_sha256 = urdf_sha256
        self.settings = settings
        self.fit_errors, self.fit_velocity_errors = self._fit_errors()

    # -- evaluation (runs every control tick) -------------------------------------------
    def evaluate(self, p, dp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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

    def positions(self, p1: float, p2) -> np.ndarray:
        """q1d at one p1 and one or many p2 [rad], shape (5,) or (n, 5); no domain check."""
        p2 = np.asarray(p2, dtype=float)
        P2 = p2.reshape(-1, 1) ** np.arange(NCOEF)
        out = np.einsum("ikj,k,nj->ni", self.coefficients, _powers(p1), P2)
        return out[0] if p2.ndim == 0 else out

    def velocities(self, p1: float, p2) -> np.ndarray:
        """dq1d/dp2 at one p1 and one or many p2 [rad/s] (the velocity when p2_dot = 1)."""
        p2 = np.asarray(p2, dtype=float)
        k = np.arange(NCOEF)
        D2 = np.zeros((p2.size, NCOEF))
        D2[:, 1:] = k[1:] * p2.reshape(-1, 1) ** (k[1:] - 1)
        out = np.einsum("ikj,k,nj->ni", self.coefficients, _powers(p1), D2)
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

    # -- persistence --------------------------------------------------------------------
    def save(self, path: str | Path = DEFAULT_FAMILY) -> Path:
        """Write a versioned .npz: coefficients, the nine gaits, the URDF hash, the settings."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        g = self.gaits
        np.savez(
            path,
            format_version=np.array(FORMAT_VERSION),
            urdf_sha256=np.array(self.urdf_sha256),
            settings=np.array(json.dumps(self.settings, sort_keys=True)),
            coefficients=self.coefficients,
            p1_star=np.array(self.p1_star), T_star=np.array(self.T_star),
            p1_domain=np.array(self.domain[0]),
            gait_coefficients=np.array([x.coefficients for x in g]),
            gait_step_lengths=np.array([x.step_length for x in g]),
            gait_durations=np.array([x.duration for x in g]),
            gait_costs=np.array([x.cost for x in g]),
            gait_max_violation=np.array([x.max_violation for x in g]),
            gait_solve_seconds=np.array([x.solve_seconds for x in g]),
            gait_touchdown_velocity=np.array([x.touchdown_velocity for x in g]),
            gait_impulse=np.array([x.impulse for x in g]),
            gait_info=np.array(json.dumps([{"active": list(x.active), "status": x.status} for x in g])),
            fit_errors=self.fit_errors, fit_velocity_errors=self.fit_velocity_errors,
        )
        return path


def settings_record(biped: Biped, config: GaitConfig) -> dict:
    """The settings a family depends on, as plain JSON data."""
    return json.loads(json.dumps({"gait": asdict(config), "contact": asdict(biped.contact)}))


def build_family(biped: Biped, preferred: Gait, others: list[Gait],
                 config: GaitConfig = DEFAULT.gait) -> Family:
    """Fit the family (12) to the preferred gait and the fixed-duration ones (section 4.2).

    Args:
        preferred: the free-duration optimum; its step length is p1*, its duration T*.
        others: gaits of duration T* at other step lengths.

    Raises:
        FamilyError: a gait's duration is not T*, or fewer than five distinct step lengths.
    """
    T = preferred.duration
    p1_star = preferred.step_length
    gaits = [preferred, *others]
    for g in others:
        if abs(g.duration - T) > 1e-9:
            raise FamilyError(f"gait L = {g.step_length} m lasts {g.duration} s, not T* = {T} s")
    L = np.array([g.step_length for g in gaits])
    if np.unique(np.round(L, 9)).size < DEGREE_P1 + 1:
        raise FamilyError(f"a 4th-degree fit in p1 needs at least 5 distinct step lengths, got {L}")

    # Bullet 3 of 4.2: mid positions, end positions and end velocities, polynomials of p1.
    def fit(values):
        Y = np.array(values)
        return fit_exact_at(L, Y, p1_star, Y[0])

    q_mid = fit([g.q(T / 2) for g in gaits])
    q_end = fit([g.q(T) for g in gaits])
    dq_end = fit([g.dq(T) for g in gaits])
    # Bullet 4: start positions relabel the end positions (linear, so the polynomial maps).
    q_start = q_end @ RELABEL_POSITION.T
    # ... and start velocities through the impact law over a dense series of p1, then a fit.
    lo, hi = float(L.min()), float(L.max())
    series = np.linspace(lo, hi, N_IMPACT_SERIES)
    # The impact is solved on the well-posed reduced system (foot pitch pinned, see
    # StanceFunctions.impact): the full 8-DOF KKT system is singular (massless foot) and
    # a plain solve of it loses all precision at some states.
    fun = StanceFunctions(biped.stance["left"], _STANCE_SIGN, biped.foot.ankle_height)

    def start_velocity(p1: float) -> np.ndarray:
        P = _powers(p1)
        return fun.impact_velocity(P @ q_end, P @ dq_end)

    dq_start = fit_exact_at(series, np.array([start_velocity(p) for p in series]), p1_star,
                            preferred.dq(0.0))
    # At p1* the impact of the preferred end state is its own start velocity (periodicity),
    # so pinning the fit to the gait's dq(0) keeps q1d(p1*, .) identical to the gait.
    # Bullet 5: per power of p1, the five conditions determine the five p2-coefficients.
    conditions = np.stack([q_start, dq_start, q_mid, q_end, dq_end])  # (5 cond, 5 k, 5 joints)
    a = np.linalg.solve(_p2_conditions(T), conditions.reshape(5, -1)).reshape(NCOEF, NCOEF, NQ1)
    coefficients = a.transpose(2, 1, 0)  # (joint i, p1-power k, p2-power j)
    return Family(coefficients, p1_star, T, (lo, hi), gaits, biped.urdf_hash(), settings_record(biped, config))


def load_family(path: str | Path = DEFAULT_FAMILY, biped: Biped | None = None,
                config: GaitConfig = DEFAULT.gait) -> Family:
    """Load a family saved by ``Family.save`` and check it was made for this robot and settings.

    Raises:
        FamilyError: the file is missing or corrupt, of another format version, made for
            another URDF (by SHA-256) or with other gait/contact settings.
    """
    path = Path(path)
    biped = biped if biped is not None else Biped()
    if not path.is_file():
        raise FamilyError(f"family file {path} not found. {_REGENERATE}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # a truncated zip, a non-npz file...
        raise FamilyError(f"family file {path} is corrupt ({type(exc).__name__}: {exc}). {_REGENERATE}") from exc
    try:
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise FamilyError(f"family file {path} has format version {version}, this code reads "
                              f"{FORMAT_VERSION}. {_REGENERATE}")
        urdf = str(data["urdf_sha256"])
        if urdf != biped.urdf_hash():
            raise FamilyError(f"family file {path} was made for another robot: URDF sha256 {urdf[:12]}... "
                              f"but {biped.urdf_path} has {biped.urdf_hash()[:12]}.... {_REGENERATE}")
        saved = json.loads(str(data["settings"]))
        wanted = settings_record(biped, config)
        if saved != wanted:
            diffs = [f"{group}.{key}: file {saved.get(group, {}).get(key)!r} vs now {value!r}"
                     for group, values in wanted.items() for key, value in values.items()
                     if saved.get(group, {}).get(key) != value]
            raise FamilyError(f"family file {path} was made with other settings ({'; '.join(diffs) or 'layout'}). "
                              f"{_REGENERATE}")
        info = json.loads(str(data["gait_info"]))
        gaits = [Gait(coefficients=data["gait_coefficients"][i], duration=float(data["gait_durations"][i]),
                      step_length=float(data["gait_step_lengths"][i]), cost=float(data["gait_costs"][i]),
                      max_violation=float(data["gait_max_violation"][i]),
                      solve_seconds=float(data["gait_solve_seconds"][i]), active=tuple(info[i]["active"]),
                      status=info[i]["status"],
                      touchdown_velocity=tuple(float(v) for v in data["gait_touchdown_velocity"][i]),
                      impulse=tuple(float(v) for v in data["gait_impulse"][i]))
                 for i in range(len(info))]
        family = Family(data["coefficients"], float(data["p1_star"]), float(data["T_star"]),
                        tuple(data["p1_domain"]), gaits, urdf, saved)
    except FamilyError:
        raise
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise FamilyError(f"family file {path} is corrupt or incomplete ({type(exc).__name__}: {exc}). "
                          f"{_REGENERATE}") from exc
    if not np.all(np.isfinite(family.coefficients)):
        raise FamilyError(f"family file {path} holds non-finite coefficients. {_REGENERATE}")
    return family


def optimize_family(biped: Biped, config: GaitConfig = DEFAULT.gait, progress=None) -> Family:
    """Optimise the nine gaits of section 4.2 and fit the family (12) to them.

    The preferred gait comes first (free duration); the eight fixed-duration gaits are
    solved outward from p1*, each seeded with its neighbour's path (continuation) as well
    as the symmetric default guess.

    Args:
        progress: optional callable ``progress(label)`` called after each gait (e.g. a
            tqdm bar's update).

    Raises:
        OptimisationError: a gait could not be optimised.
    """
    from .gaits import GaitOptimiser, optimize_fixed, optimize_preferred

    optimiser = GaitOptimiser(biped, config)
    preferred = optimize_preferred(biped, config, optimiser=optimiser)
    if progress:
        progress(f"preferred L = {preferred.step_length:.3f} m")
    T = preferred.duration
    lengths = sorted(config.step_lengths)
    above = [L for L in lengths if L >= preferred.step_length]
    below = [L for L in reversed(lengths) if L < preferred.step_length]
    solved: dict[float, Gait] = {}
    for branch in (above, below):
        seed = preferred
        for L in branch:
            seed = optimize_fixed(biped, L, T, config, init=seed, optimiser=optimiser)
            solved[L] = seed
            if progress:
                progress(f"L = {L:.3f} m")
    return build_family(biped, preferred, [solved[L] for L in lengths], config)
