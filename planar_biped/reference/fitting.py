"""Fitting the family (12) to nine optimal gaits, as the four bullets of section 4.2 say.

1. the mid-step positions (p2 = T*/2), end positions and end velocities (p2 = T*) of the
   nine gaits are interpolated by 4th-degree polynomials of p1, exact at p1*;
2. the start positions are the relabelled end positions (both feet flat at impact);
3. the start velocities come from the impact law (6) applied to the interpolated end
   states over a dense series of p1, then are fitted by a 4th-degree polynomial exact at p1*;
4. for each power of p1, the five conditions q(0), dq(0), q(T*/2), q(T*), dq(T*) fix the
   five coefficients in p2 exactly.

At p1 = p1* the family therefore reproduces the preferred gait, so that no impact-time
mismatch occurs on the nominal walk. Everything here is numpy and Pinocchio: the fit needs
no optimiser and runs in a fraction of a second.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from math import comb
from typing import Any

import numpy as np

from ..config import DEFAULT, GaitConfig
from ..errors import FamilyError
from ..model.biped import Biped
from ..model.coordinates import NQ1
from ..model.impact import RELABEL_POSITION, impact
from .family import Family, powers
from .gait import NCOEF, Gait

#: Degree of the interpolation in p1.
DEGREE_P1 = 4
#: Number of step lengths at which the impact law is evaluated (bullet 3).
N_IMPACT_SERIES = 50


def fit_exact_at(x: np.ndarray, y: np.ndarray, x_star: float, y_star: np.ndarray,
                 degree: int = DEGREE_P1) -> np.ndarray:
    """Least-squares polynomial of ``x`` through (x, y), constrained to pass through (x_star, y_star).

    Args:
        x: (n,) abscissae.
        y: (n, m) values, one column per fitted quantity.
        x_star: the abscissa at which the fit must be exact.
        y_star: (m,) the values there.
        degree: degree of the polynomial.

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
    n = centred.shape[0]
    out = np.zeros_like(centred)
    for k in range(n):
        for i in range(k + 1):
            out[i] += centred[k] * comb(k, i) * (-x0) ** (k - i)
    return out


def _p2_conditions(T: float) -> np.ndarray:
    """Rows mapping the p2-coefficients to (q(0), dq(0), q(T/2), q(T), dq(T))."""
    k = np.arange(NCOEF)
    d = np.zeros(NCOEF)
    d[1:] = k[1:] * T ** (k[1:] - 1)
    return np.vstack([powers(0.0), np.eye(NCOEF)[1], powers(T / 2), powers(T), d])


def settings_record(biped: Biped, config: GaitConfig) -> dict[str, Any]:
    """The settings a family depends on, as plain JSON data."""
    return json.loads(json.dumps({"gait": asdict(config), "contact": asdict(biped.contact)}))


def build_family(biped: Biped, preferred: Gait, others: list[Gait],
                 config: GaitConfig = DEFAULT.gait) -> Family:
    """Fit the family (12) to the preferred gait and the fixed-duration ones (section 4.2).

    Args:
        biped: the robot; its impact law gives the start velocities (bullet 3) and its
            URDF hash is recorded in the family.
        preferred: the free-duration optimum; its step length is p1*, its duration T*.
        others: gaits of duration T* at other step lengths.
        config: the settings the gaits were optimised with, recorded in the family.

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

    # Bullet 1 of 4.2: mid positions, end positions and end velocities, polynomials of p1.
    def fit(values: list[np.ndarray]) -> np.ndarray:
        Y = np.array(values)
        return fit_exact_at(L, Y, p1_star, Y[0])

    q_mid = fit([g.q(T / 2) for g in gaits])
    q_end = fit([g.q(T) for g in gaits])
    dq_end = fit([g.dq(T) for g in gaits])
    # Bullet 2: start positions relabel the end positions (linear, so the polynomial maps).
    q_start = q_end @ RELABEL_POSITION.T
    # Bullet 3: start velocities through the impact law over a dense series of p1, then a fit.
    lo, hi = float(L.min()), float(L.max())
    series = np.linspace(lo, hi, N_IMPACT_SERIES)
    stance = biped.stance["left"]  # the legs are identical: one side serves both

    def start_velocity(p1: float) -> np.ndarray:
        P = powers(p1)
        return impact(stance, P @ q_end, P @ dq_end).dq1

    dq_start = fit_exact_at(series, np.array([start_velocity(p) for p in series]), p1_star,
                            preferred.dq(0.0))
    # At p1* the impact of the preferred end state is its own start velocity (periodicity),
    # so pinning the fit to the gait's dq(0) keeps q1d(p1*, .) identical to the gait.
    # Bullet 4: per power of p1, the five conditions determine the five p2-coefficients.
    conditions = np.stack([q_start, dq_start, q_mid, q_end, dq_end])  # (5 cond, 5 k, 5 joints)
    a = np.linalg.solve(_p2_conditions(T), conditions.reshape(5, -1)).reshape(NCOEF, NCOEF, NQ1)
    coefficients = a.transpose(2, 1, 0)  # (joint i, p1-power k, p2-power j)
    return Family(coefficients, p1_star, T, (lo, hi), gaits, biped.urdf_hash(), settings_record(biped, config),
                  biped.description_hash())


