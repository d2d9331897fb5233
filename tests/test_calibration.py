"""The gain calibration and the analysis of `both`.

The fit, its objective, its cache, its resumption and its report are tested on a synthetic
response: a closed-form maximum push for each strategy, a power law of the gains, run
through the robustness map's own seam (its ``trial`` function), so that a whole fit takes
well under a second. The gains that reproduce the paper exactly are known by construction
(``EXACT``). What the synthetic response cannot test is tested on the real controller: that
a strategy's maximum does not depend on the settings the cache ignores, and that the rows
the analysis reports active at a real failing push are on their bounds.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planar_biped.config import DEFAULT, Calibration, Config, ControlConfig
from planar_biped.errors import ParameterError
from planar_biped.experiments import PAPER_MAX_PUSH, load_setup, push_run
from planar_biped.experiments.calibration import (
    IGNORED,
    Tables,
    TableSetup,
    calibrate,
    fit_gains,
    objective,
    relative_errors,
    weighted,
)
from planar_biped.experiments.fidelity import failing_push, row_names
from planar_biped.experiments.robustness import MapSettings, robustness_map
from planar_biped.experiments.sweep import Trial, TrialSpec
from planar_biped.model.stance import joint_signs

#: The gains at which the synthetic response gives exactly the paper's maxima.
EXACT = {"omega_n": 40.0, "k1": 200.0, "k2": 20.0, "k3": 10.0}
#: Exponents of the synthetic response in each gain (none depends on omega_n alone, as the real one).
EXPONENTS = {"none": {"omega_n": -0.5}, "p1": {"omega_n": -0.8, "k1": -0.3, "k2": 0.2},
             "p2": {"omega_n": -0.4, "k3": 0.1}, "both": {"omega_n": -0.2}}
#: The synthetic `both` stays a third above the paper's whatever the gains do to the others.
BOTH_EXCESS = 4.0 / 3.0
#: Trials run by ``synthetic_trial`` (the interruption test stops after some).
CALLS = {"n": 0, "stop_after": None}


def synthetic_max(control: ControlConfig, strategy: str) -> float:
    """The synthetic maximum push [N]: the paper's at ``EXACT``, a power law of each gain around it."""
    scale = BOTH_EXCESS if strategy == "both" else 1.0
    return PAPER_MAX_PUSH[strategy] * scale * math.prod(
        (getattr(control, g) / EXACT[g]) ** e for g, e in EXPONENTS[strategy].items())


def synthetic_trial(spec: TrialSpec) -> Trial:
    """A trial of the synthetic response: recovered iff the force is at most its maximum."""
    CALLS["n"] += 1
    if CALLS["stop_after"] is not None and CALLS["n"] > CALLS["stop_after"]:
        raise KeyboardInterrupt  # as a Ctrl-C in the middle of a table
    ok = spec.force <= synthetic_max(spec.config.control, spec.strategy)
    return Trial(spec.force, ok, "recovered" if ok else "synthetic failure", 0.0)


@pytest.fixture(autouse=True)
def _count():
    CALLS.update(n=0, stop_after=None)


def _run(out=None, resume=False, config: Config = DEFAULT, sensitivity=True):
    with Tables(TableSetup(), config, out=out, resume=resume, overwrite=not resume,
                trial=synthetic_trial) as tables:
        return calibrate(tables, config, with_sensitivity=sensitivity), tables


def test_objective_is_the_weighted_sum_of_squared_log_errors_plus_the_prior():
    calib = Calibration(weight_none=2.0, weight_p1=1.0, weight_p2=0.5, weight_both=0.0, prior_weight=0.1)
    pushes = {"none": 55.0 * math.e, "p1": 235.0 / math.e, "p2": 450.0, "both": 1.0}
    gains, defaults = {"omega_n": 40.0, "k1": 100.0}, {"omega_n": 20.0, "k1": 100.0}
    # 2 * 1^2 + 1 * (-1)^2 + 0.5 * 0^2, `both` unweighed; prior 0.1 * log(2)^2.
    assert objective(pushes, gains, defaults, calib, 1.0) == pytest.approx(3.0 + 0.1 * math.log(2.0) ** 2)
    # A maximum of 0 N counts as the resolution: finite.
    assert objective({**pushes, "none": 0.0}, gains, defaults, calib, 1.0) == pytest.approx(
        2.0 * math.log(1.0 / 55.0) ** 2 + 1.0 + 0.1 * math.log(2.0) ** 2)
    assert weighted(calib) == ("none", "p1", "p2")
    with pytest.raises(ParameterError, match="weighs no strategy"):
        weighted(Calibration(weight_none=0.0, weight_p1=0.0, weight_p2=0.0, weight_both=0.0))
    assert relative_errors({"none": 66.0, "both": 375.0}) == pytest.approx({"none": 0.2, "both": -0.5})


#: The calibration of the synthetic tests weighs the three strategies whose maxima it can make exact.
THREE = replace(DEFAULT, calibration=replace(DEFAULT.calibration, weight_both=0.0))


def test_the_fit_finds_the_gains_of_a_synthetic_response():
    result, _ = _run(config=THREE, sensitivity=False)
    errors = relative_errors(result.fit_max_push_N)
    # The three fitted maxima reach the paper's to the search's 1 N resolution (1.8 % of 55 N) ...
    for s in ("none", "p1", "p2"):
        assert abs(errors[s]) < 0.02, (s, result.fit_max_push_N)
    # ... at the gains that make it exact; `both`, unweighed, keeps its excess.
    for g, v in EXACT.items():
        assert result.fit.best.gains[g] == pytest.approx(v, rel=0.1), result.fit.best.gains
    assert errors["both"] == pytest.approx(BOTH_EXCESS - 1.0, abs=0.01)
    # The defaults' table is the response at the defaults.
    for s, f in result.default_max_push_N.items():
        assert synthetic_max(DEFAULT.control, s) - 1.0 <= f <= synthetic_max(DEFAULT.control, s)
    assert result.fit.tables <= DEFAULT.calibration.max_tables


def test_the_budget_stops_the_search():
    config = replace(DEFAULT, calibration=replace(DEFAULT.calibration, max_tables=7))
    with Tables(TableSetup(), config, trial=synthetic_trial) as tables:
        fit = fit_gains(tables.measure(config, weighted(config.calibration)),
                        {"omega_n": 20.0, "k1": 100.0, "k2": 20.0, "k3": 10.0}, config.calibration, 1.0)
    assert fit.tables == 7 and fit.stop == "budget of 7 tables"
    assert [e.stage for e in fit.evaluations] == ["grid"] * 5 + ["poll"] * 2


def test_each_strategy_is_measured_only_where_its_settings_change():
    result, tables = _run(config=THREE, sensitivity=False)
    by = {s: [c for c in tables.cells.values() if c.strategy == s] for s in PAPER_MAX_PUSH}
    omegas = {e.gains["omega_n"] for e in result.fit.evaluations}
    # `none` depends on omega_n alone: one cell per omega_n measured, whatever k1, k2, k3 did.
    assert len(by["none"]) == len(omegas)
    # `p2` ignores k1 and k2: as many cells as distinct (omega_n, k3).
    assert len(by["p2"]) == len({(e.gains["omega_n"], e.gains["k3"]) for e in result.fit.evaluations})
    # `both` (unweighed) is measured only for the two tables: the defaults and the fit.
    assert len(by["both"]) == 2
    # Measuring everything again runs no trial.
    before = CALLS["n"]
    calibrate(tables, THREE, with_sensitivity=False)
    assert CALLS["n"] == before


def test_a_resumed_calibration_is_the_uninterrupted_one(tmp_path):
    whole, _ = _run(tmp_path / "whole.json", sensitivity=False)
    total = CALLS["n"]
    for stop in (total // 3, 2 * total // 3):  # interrupted twice, inside tables, then resumed to the end
        CALLS.update(n=0, stop_after=stop)
        with pytest.raises(KeyboardInterrupt):
            _run(tmp_path / "cut.json", resume=(tmp_path / "cut.json").exists(), sensitivity=False)
        assert (tmp_path / "cut.json.table").exists()  # the table in progress, kept
    CALLS.update(n=0, stop_after=None)
    resumed, _ = _run(tmp_path / "cut.json", resume=True, sensitivity=False)
    assert 0 < CALLS["n"] < total
    a, b = whole.to_json(), resumed.to_json()
    for doc in (a, b):
        doc.pop("wall_seconds")
    assert a == b
    cells = [json.loads((tmp_path / name).read_text())["cells"] for name in ("whole.json", "cut.json")]
    assert cells[0] == cells[1]


def test_an_existing_calibration_is_resumed_or_overwritten_not_replaced(tmp_path):
    out = tmp_path / "c.json"
    out.write_text("{}")
    with pytest.raises(ParameterError, match="--resume, --overwrite"):
        Tables(TableSetup(), DEFAULT, out=out, trial=synthetic_trial)


def test_the_report_has_the_paper_the_defaults_the_fit_and_the_sensitivity():
    result, _ = _run()
    doc = json.loads(json.dumps(result.to_json()))
    assert doc["paper"] == PAPER_MAX_PUSH
    assert set(doc["default"]["max_push_N"]) == set(doc["fit"]["max_push_N"]) == set(PAPER_MAX_PUSH)
    assert set(doc["fit"]["gains"]) == {"omega_n", "k1", "k2", "k3"}
    for s, f in doc["fit"]["max_push_N"].items():
        assert doc["fit"]["relative_error"][s] == pytest.approx(f / PAPER_MAX_PUSH[s] - 1.0)
    assert doc["objective"]["weights"] == {"none": 1.0, "p1": 1.0, "p2": 1.0, "both": 1.0}
    # Every gain times every factor, around both centres; the centres themselves not measured again.
    factors = DEFAULT.calibration.sensitivity_factors
    points = doc["sensitivity"]["points"]
    assert len(points) == 2 * 4 * len(factors)
    for p in points:
        centre = doc["fit"] if p["centre"] == "fit" else doc["default"]
        assert p["value"] == pytest.approx(centre["gains"][p["parameter"]] * p["factor"], rel=5e-3)
        if p["factor"] == 1.0:
            assert p["max_push_N"] == centre["max_push_N"]


def test_a_seed_changes_the_rounds_not_the_cell():
    settings = MapSettings(phases=(0.5,), directions=(0.0,), strategies=("p1", "both"))
    plain = robustness_map(settings, trial=synthetic_trial)
    seeded = robustness_map(settings, trial=synthetic_trial, root_seeds={(0.5, 0.0, "p1"): 400.0})
    for key, cell in plain.cells.items():
        assert seeded.cells[key].max_push_N == cell.max_push_N
    assert seeded.cells[(0.5, 0.0, "p1")].seed_N == 400.0 and plain.cells[(0.5, 0.0, "p1")].seed_N is None


# -- on the real controller ------------------------------------------------------------------
def _logged_q1(strategy: str, control: ControlConfig) -> np.ndarray:
    result = push_run(300.0, strategy, config=replace(DEFAULT, control=control))
    assert result.log is not None
    return result.log.q1


@pytest.mark.parametrize("strategy", ["none", "p1", "p2"])
def test_a_maximum_does_not_depend_on_the_settings_its_cells_ignore(strategy):
    """The exact structure the cache relies on: a run is bitwise the same whatever its ignored settings."""
    moved = {"k1": 400.0, "k2": 3.0, "k3": 40.0, "cop_margin": 0.02, "domain_rate": 5.0, "min_pace": 0.9}
    base = DEFAULT.control
    changed = replace(base, **{k: v for k, v in moved.items() if k in IGNORED[strategy]})
    assert changed != base
    np.testing.assert_array_equal(_logged_q1(strategy, base), _logged_q1(strategy, changed))


@pytest.mark.parametrize("strategy, force", [("p1", 500.0), ("p2", 575.0), ("none", 100.0)])
def test_the_rows_reported_active_at_a_real_failing_push_are_on_their_bounds(strategy, force):
    """At the README's first failures: the reported rows, checked on the commanded wrench and torques."""
    biped, _ = load_setup()
    f = failing_push(strategy, force, DEFAULT)
    assert not f.reason.startswith("recovered") and f.log is not None
    assert f.at_failure, f
    rows = row_names(biped, strategy)
    commanded = f.log.controller["commanded"]

    def excess(name: str, tick: int, margin: float) -> float:
        """How far the commanded wrench or torque goes past the bound the row ``name`` stands for [N or N m]."""
        ft, fn, my = commanded[tick, :3]
        u = commanded[tick, 3:] * joint_signs(biped.nj)
        joint = {j: k for k, j in enumerate(rows[:biped.nj])}
        if name.startswith("torque"):
            j = joint[f"torque {name.split()[1]} <= +limit"]
            sign = 1.0 if name.endswith("+limit") else -1.0
            return float(sign * u[j] - biped.torque_limit[j])
        heel, toe = biped.foot.heel_x + margin, biped.foot.toe_x - margin
        mu = DEFAULT.contact.mu
        return {"friction f_t <= mu f_n": ft - mu * fn, "friction -f_t <= mu f_n": -ft - mu * fn,
                "unilateral f_n >= f_min": DEFAULT.contact.min_normal_force - fn,
                "CoP >= heel + margin": my + heel * fn, "CoP <= toe - margin": -my - toe * fn}[name]

    margin = 0.0 if strategy == "none" else DEFAULT.control.cop_margin
    assert f.failure_tick is not None
    for row in f.at_failure:  # at or past its bound at the failing tick
        assert excess(row.name, f.failure_tick, margin) >= -1e-6, row
    if strategy != "none":
        assert f.active_before and f.before_tick is not None and f.before_tick < f.failure_tick
        for row in f.active_before:  # on its bound at the last tick the QP was solved
            assert excess(row.name, f.before_tick, margin) == pytest.approx(0.0, abs=1e-6), row


def test_the_script_refuses_to_replace_a_calibration_and_conflicting_options(tmp_path):
    script = Path(__file__).resolve().parents[1] / "scripts" / "calibrate_gains.py"
    out = tmp_path / "c.json"
    out.write_text("{}")
    for args, message in (([], "already holds a calibration: resume it or overwrite it"),
                          (["--no-sensitivity", "--figure", str(tmp_path / "f.png")], "drop --no-sensitivity"),
                          (["--robot", "g1"], "add --no-both")):
        done = subprocess.run([sys.executable, str(script), "--out", str(out), *args], capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert out.read_text() == "{}"


#: Only `none` weighed, one grid point: a fit that measures the defaults' `none` cell alone.
NONE_ONLY = replace(DEFAULT, calibration=replace(DEFAULT.calibration, weight_p1=0.0, weight_p2=0.0, weight_both=0.0,
                                                 omega_n_grid=(20.0,), max_tables=1))
#: The top-level README's `none` maximum (push_sweep.py) [N], to the search's resolution.
README_NONE = 92.0


def test_the_fits_trials_run_on_local_worker_processes():
    """Real trials on the map's local pool: the fit's one cell is push_sweep's number."""
    with Tables(TableSetup(), NONE_ONLY, workers=2) as tables:
        fit = fit_gains(tables.measure(NONE_ONLY, weighted(NONE_ONLY.calibration)),
                        {"omega_n": 20.0, "k1": 100.0, "k2": 20.0, "k3": 10.0}, NONE_ONLY.calibration, 1.0)
    assert fit.tables == 1 and fit.stop == "budget of 1 tables"
    assert README_NONE <= fit.best.max_push_N["none"] < README_NONE + 1.0
