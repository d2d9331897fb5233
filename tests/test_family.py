"""The reference family q1d(p) (12): exact at p1*, honest fit errors, derivatives, persistence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planar_biped.config import DEFAULT, ContactConfig
from planar_biped.errors import FamilyError, ParameterError
from planar_biped.model import Biped, relabel_positions
from planar_biped.model.impact import impact
from planar_biped.reference import Family, load_family
from planar_biped.reference.optimize import optimize_family
from planar_biped.robots import BIPED7_FAMILY


@pytest.fixture(scope="module")
def family(biped):
    return load_family(biped=biped)


def test_reproduces_the_preferred_gait(family):
    g = family.gaits[0]
    assert family.p1_star == g.step_length and family.T_star == g.duration
    t = np.linspace(0.0, family.T_star, 101)
    np.testing.assert_allclose(family.positions(family.p1_star, t), g.q(t), rtol=0, atol=1e-9)
    np.testing.assert_allclose(family.velocities(family.p1_star, t), g.dq(t), rtol=0, atol=1e-9)
    for ti in t[::10]:
        q, J, n = family.evaluate((family.p1_star, ti), (0.0, 1.0))
        np.testing.assert_allclose(q, g.q(ti), rtol=0, atol=1e-9)
        np.testing.assert_allclose(n, g.ddq(ti), rtol=0, atol=1e-7)  # p2_dot = 1: n is the acceleration


def test_fit_errors_are_recorded_and_small(family):
    t = np.linspace(0.0, family.T_star, 401)
    measured = np.array([np.abs(family.positions(g.step_length, t) - g.q(t)).max() for g in family.gaits])
    np.testing.assert_allclose(family.fit_errors, measured, rtol=1e-2, atol=1e-12)
    assert family.fit_errors[0] < 1e-9
    # The optimal gaits change active set between 0.50 and 0.55 m (trunk limit): a
    # 4th-degree interpolation misses them by up to ~0.13 rad, never more than 0.2.
    assert family.fit_errors[1:].max() < 0.2
    print("fit errors [rad]:", dict(zip([round(g.step_length, 3) for g in family.gaits],
                                        np.round(family.fit_errors, 4), strict=True)))


def test_periodic_through_the_impact_law_at_p1_star(biped, family):
    q0, dq0 = family.initial_state()
    qT = family.positions(family.p1_star, family.T_star)
    dqT = family.velocities(family.p1_star, family.T_star)
    hit = impact(biped.stance["left"], qT, dqT)
    np.testing.assert_allclose(q0, relabel_positions(qT), rtol=0, atol=1e-9)
    np.testing.assert_allclose(dq0, hit.dq1, rtol=0, atol=1e-8)


def test_start_positions_relabel_end_positions_for_every_p1(family):
    for p1 in np.linspace(*family.domain[0], 7):
        np.testing.assert_allclose(family.positions(p1, 0.0),
                                   relabel_positions(family.positions(p1, family.T_star)), rtol=0, atol=1e-10)


@pytest.mark.parametrize("p, dp", [((0.35, 0.05), (0.2, 1.0)), ((0.50, 0.30), (-0.5, 0.7)),
                                   ((0.6, 0.41), (1.0, 1.3))])
def test_J_and_n_match_finite_differences(family, p, dp):
    p, dp = np.array(p), np.array(dp)
    q, J, n = family.evaluate(p, dp)
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (family.evaluate(p + e, dp)[0] - family.evaluate(p - e, dp)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, rtol=0, atol=1e-6)
    # n = d/dt (J(p(t)) dp) along p(t) = p + dp t, the path being straight at t = 0.
    fd_n = (family.evaluate(p + h * dp, dp)[1] @ dp - family.evaluate(p - h * dp, dp)[1] @ dp) / (2 * h)
    np.testing.assert_allclose(n, fd_n, rtol=0, atol=1e-5)


def test_initial_state_is_the_preferred_start(family):
    q0, dq0 = family.initial_state()
    g0, gd0 = family.gaits[0].start_state()
    np.testing.assert_allclose(q0, g0, atol=1e-9)
    np.testing.assert_allclose(dq0, gd0, atol=1e-9)


def test_p1_outside_the_domain_is_refused(family):
    with pytest.raises(ParameterError, match="domain"):
        family.evaluate((family.domain[0][1] + 0.01, 0.1), (0.0, 1.0))


def test_missing_and_corrupt_files(biped, tmp_path):
    with pytest.raises(FamilyError, match="not found.*optimize_gaits.py"):
        load_family(tmp_path / "none.npz", biped)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(FamilyError, match="corrupt.*optimize_gaits.py"):
        load_family(bad, biped)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(BIPED7_FAMILY.read_bytes()[:2000])
    with pytest.raises(FamilyError, match="optimize_gaits.py"):
        load_family(truncated, biped)


def _copy(family: Family, **changes) -> Family:
    args = dict(coefficients=family.coefficients, p1_star=family.p1_star, T_star=family.T_star,
                domain=family.domain[0], gaits=family.gaits, urdf_sha256=family.urdf_sha256,
                settings=family.settings)
    args.update(changes)
    return Family(**args)


def test_family_for_another_robot_or_settings_is_refused(biped, family, tmp_path):
    other = tmp_path / "other_urdf.npz"
    _copy(family, urdf_sha256="0" * 64).save(other)
    with pytest.raises(FamilyError, match="another robot.*optimize_gaits.py"):
        load_family(other, biped)
    with pytest.raises(FamilyError, match="cop_margin"):
        load_family(BIPED7_FAMILY, biped, dataclasses.replace(DEFAULT.gait, cop_margin=0.03))
    with pytest.raises(FamilyError, match="mu"):
        load_family(BIPED7_FAMILY, Biped(contact=ContactConfig(mu=0.5)))
    roundtrip = tmp_path / "same.npz"
    family.save(roundtrip)
    again = load_family(roundtrip, biped)
    np.testing.assert_array_equal(again.coefficients, family.coefficients)


@pytest.mark.slow
def test_regeneration_reproduces_the_committed_family(biped, family):
    fresh = optimize_family(biped, DEFAULT.gait, workers=2)  # the two branches at once, as bench.py times it
    assert fresh.p1_star == pytest.approx(family.p1_star, abs=1e-7)
    for new, old in zip(fresh.gaits, family.gaits, strict=True):
        assert new.step_length == pytest.approx(old.step_length, abs=1e-7)
        assert new.cost == pytest.approx(old.cost, rel=1e-6)
        # The 0.60 m gait's optimum is flat: since the position limits of all six joints joined the
        # NLP (inactive for biped7), it regenerates 1.1e-4 rad away at a cost lower by 2e-8 relative.
        np.testing.assert_allclose(new.q(np.linspace(0, old.duration, 21)), old.q(np.linspace(0, old.duration, 21)),
                                   atol=2e-4)
    t = np.linspace(0.0, family.T_star, 21)
    for p1 in np.linspace(*family.domain[0], 5):
        np.testing.assert_allclose(fresh.positions(p1, t), family.positions(p1, t), atol=1e-4)


def test_a_file_from_before_a_new_setting_reads_as_made_with_its_default(tmp_path, biped):
    """Settings added later keep the old behaviour at their default: older files stay valid."""
    import json

    import numpy as np

    data = dict(np.load(BIPED7_FAMILY, allow_pickle=False))
    settings = json.loads(str(data["settings"]))
    removed = settings["gait"].pop("tol")  # as if 'tol' had been added after this file was written
    data["settings"] = np.array(json.dumps(settings))
    old = tmp_path / "old.npz"
    np.savez(old, **data)
    family = load_family(old, biped)
    assert family.p1_star == load_family(BIPED7_FAMILY, biped).p1_star
    other = dataclasses.replace(DEFAULT.gait, tol=removed * 10)
    with pytest.raises(FamilyError, match="gait.tol"):
        load_family(old, biped, other)


def test_the_family_rebuilt_from_its_nine_gaits_is_the_committed_one(biped):
    """Section 4.2's bullets applied to the committed gaits, without IPOPT, give the committed coefficients."""
    from planar_biped.reference.fitting import build_family

    committed = load_family(BIPED7_FAMILY, biped)
    rebuilt = build_family(biped, committed.gaits[0], committed.gaits[1:], DEFAULT.gait)
    scale = np.max(np.abs(committed.coefficients))
    np.testing.assert_allclose(rebuilt.coefficients, committed.coefficients, rtol=0, atol=1e-9 * scale)
    assert rebuilt.p1_star == committed.p1_star and rebuilt.T_star == committed.T_star
    assert rebuilt.domain == committed.domain
    # The fit is exact at p1*: the family reproduces the preferred gait (bullet 1).
    t = np.linspace(0.0, committed.T_star, 50)
    np.testing.assert_allclose(rebuilt.positions(rebuilt.p1_star, t), committed.gaits[0].q(t), atol=1e-10)
