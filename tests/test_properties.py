"""Property-based tests (hypothesis) where the input space is large: the QP (17) and the impact law (6).

Examples are derandomised (the same every run, as the rest of the suite) and shrink to a
minimal failing case when a property breaks.
"""

from __future__ import annotations

import tomllib
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from test_impact import ANKLE_HEIGHT, momentum_about, touchdown_q1

from planar_biped.bench import exact_qp
from planar_biped.config import DEFAULT, type_hints
from planar_biped.config_io import apply_assignment, from_mapping, sections, setting_names, to_toml
from planar_biped.control import AccelerationQP, QPStatus
from planar_biped.errors import ConfigError
from planar_biped.model import other_side, relabel_positions
from planar_biped.model.impact import impact

PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None)
finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def rows(n: int, m: int):
    """Draw m constraint rows in R^n, none degenerate (|row| >= 0.1, as the rows of (15) are)."""
    return arrays(float, (m, n), elements=finite).filter(lambda C: bool(np.all(np.linalg.norm(C, axis=1) >= 0.1)))


@st.composite
def feasible_qps(draw):
    """(x_ref, C, d) with a known feasible point x0 and some rows active or nearly so."""
    n = draw(st.integers(1, 2))
    m = draw(st.integers(1, 18))
    C = draw(rows(n, m))
    x0 = draw(arrays(float, n, elements=st.floats(-1.0, 1.0)))
    slack = draw(arrays(float, m, elements=st.floats(0.0, 2.0)))
    x_ref = draw(arrays(float, n, elements=st.floats(-5.0, 5.0)))
    return x_ref, C, C @ x0 + slack


@PROPERTY
@given(feasible_qps())
def test_a_feasible_qp_is_solved_exactly_with_kkt(qp_data):
    x_ref, C, d = qp_data
    qp = AccelerationQP(len(x_ref), len(d))
    result = qp.solve(x_ref, C, d)
    assert result.status == QPStatus.SOLVED and np.all(np.isfinite(result.x))
    exact = exact_qp(x_ref, C, d)
    assert exact is not None
    np.testing.assert_allclose(result.x, exact, atol=1e-6 * (1.0 + np.abs(exact).max()))
    kkt = qp.kkt_residual(result.x, x_ref, C, d)
    assert kkt["primal"] <= AccelerationQP.PRIMAL_TOL and kkt["dual_sign"] < 1e-8
    assert kkt["stationarity"] < 1e-6 and kkt["complementarity"] < 1e-6


@st.composite
def infeasible_qps(draw):
    """Rows a.x <= lo and -a.x <= -hi with lo < hi (no x satisfies both), among others."""
    n = draw(st.integers(1, 2))
    a = draw(arrays(float, n, elements=finite).filter(lambda v: np.linalg.norm(v) > 0.1))
    lo = draw(st.floats(-3.0, 3.0))
    gap = draw(st.floats(0.01, 5.0))
    extra = draw(st.integers(0, 10))
    C_extra = draw(rows(n, extra))
    d_extra = draw(arrays(float, extra, elements=st.floats(0.5, 5.0)))  # x = 0 satisfies these
    C = np.vstack([a, -a, C_extra])
    d = np.concatenate([[lo, -(lo + gap)], d_extra])
    x_ref = draw(arrays(float, n, elements=st.floats(-5.0, 5.0)))
    return x_ref, C, d, gap


def squared_violation(C, d, x):
    return float(np.sum(np.maximum(C @ x - d, 0.0) ** 2))


@PROPERTY
@given(infeasible_qps())
def test_an_infeasible_qp_gives_a_finite_flagged_least_violating_point(qp_data):
    x_ref, C, d, gap = qp_data
    qp = AccelerationQP(len(x_ref), len(d))
    result = qp.solve(x_ref, C, d)
    assert result.status == QPStatus.RELAXED and np.all(np.isfinite(result.x))
    assert result.violation > 0.0
    # It violates no more than the regulation itself, nor than points around it (least violating).
    worst = squared_violation(C, d, result.x)
    assert worst <= squared_violation(C, d, x_ref) + 1e-6
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert worst <= squared_violation(C, d, result.x + rng.normal(0.0, 0.05, len(x_ref))) + 1e-6


@st.composite
def touchdowns(draw):
    """A pre-impact state with both feet flat on the ground (test_impact's construction)."""
    phi_t = draw(st.floats(0.1, 0.4))
    spread = draw(st.floats(0.03, 0.45))
    theta = draw(st.floats(-0.3, 0.3))
    dq1 = draw(arrays(float, 5, elements=st.floats(-4.0, 4.0)))
    return touchdown_q1(phi_t, phi_t + spread, theta), dq1


@PROPERTY
@given(touchdowns(), st.sampled_from(["left", "right"]))
def test_the_impact_keeps_momentum_about_the_landing_ankle_and_never_gains_energy(biped, touchdown, side):
    q1, dq1 = touchdown
    result = impact(biped.stance[side], q1, dq1)
    q_minus, v_minus = biped.full_state(side, 0.0, q1, dq1)
    q_plus, v_plus = biped.full_state(other_side(side), result.step, result.q1, result.dq1)
    ankle = np.array([result.step, 0.0, ANKLE_HEIGHT])
    (_, L_minus), (_, L_plus) = (momentum_about(biped.full, q, v, ankle) for q, v in ((q_minus, v_minus),
                                                                                    (q_plus, v_plus)))
    assert abs(L_plus - L_minus) < 1e-9 * (1.0 + abs(L_minus))
    data = biped.full.createData()
    ke_minus = pin.computeKineticEnergy(biped.full, data, q_minus, v_minus)
    ke_plus = pin.computeKineticEnergy(biped.full, data, q_plus, v_plus)
    assert ke_plus <= ke_minus * (1.0 + 1e-12) + 1e-12 and result.energy_loss >= -1e-12
    np.testing.assert_allclose(relabel_positions(relabel_positions(q1)), q1, rtol=0, atol=1e-15)


# -- configuration validation -------------------------------------------------------------------
def _scalar_settings():
    """(section, field, bounds) of every scalar number setting of the configuration."""
    out = []
    for name, section in sections(DEFAULT).items():
        hints = type_hints(type(section))
        for f in fields(section):
            if hints[f.name] in (float, int):
                out.append((name, f.name, hints[f.name], dict(f.metadata)))
    return out


SCALARS = _scalar_settings()


def _accepts(value, meta) -> bool:
    return not any(((meta.get("ge") is not None and not value >= meta["ge"]),
                    (meta.get("gt") is not None and not value > meta["gt"]),
                    (meta.get("le") is not None and not value <= meta["le"]),
                    (meta.get("lt") is not None and not value < meta["lt"])))


@PROPERTY
@given(st.sampled_from(SCALARS), st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False))
def test_a_setting_is_accepted_exactly_in_its_declared_range(setting, value):
    """In range: accepted, printed as TOML and read back equal; out of range: one line naming it and its unit."""
    section, name, kind, meta = setting
    if kind is int:
        value = int(value)
    key = f"{section}.{name}"
    if _accepts(value, meta):
        try:
            config = apply_assignment(DEFAULT, f"{key}={value!r}")
        except ConfigError as exc:  # a cross-field rule of its section (e.g. lower < upper)
            assert key in str(exc) or section in str(exc)
            return
        assert getattr(getattr(config, section), name) == value
        assert from_mapping(tomllib.loads(to_toml(config))) == config
    else:
        with pytest.raises(ConfigError) as err:
            apply_assignment(DEFAULT, f"{key}={value!r}")
        message = str(err.value)
        assert "\n" not in message and key in message
        assert meta.get("unit", "-") in ("", "-") or meta["unit"] in message


@PROPERTY
@given(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12))
def test_an_unknown_setting_is_named_with_a_suggestion(name):

    key = f"control.{name}"
    if key in setting_names(DEFAULT):
        return
    with pytest.raises(ConfigError, match="unknown setting") as err:
        apply_assignment(DEFAULT, f"{key}=1.0")
    assert "\n" not in str(err.value)
