"""The robustness map and random pushes: same cells whatever runs them, nothing lost, every run a verdict.

The reference is one small map run here, in this process. The same map is then run by
the script on local worker processes, on a real Dask cluster (a scheduler and two workers
started as subprocesses on 127.0.0.1), interrupted with Ctrl-C, killed, and with one of
its worker processes killed: each must give exactly the reference's cells.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np
import psutil
import pytest
from map_faults import FAULTY, raising_trial

from planar_biped.config import DEFAULT
from planar_biped.control import AdaptiveController
from planar_biped.errors import ParameterError
from planar_biped.experiments import PAPER_MAX_PUSH, load_setup, push_run
from planar_biped.experiments.executors import TrialRunner, check_scheduler_address, write_atomic
from planar_biped.experiments.random_pushes import nan_fields, random_specs, random_trial, reason_kind
from planar_biped.experiments.robustness import MapSettings, phase_grid, robustness_map
from planar_biped.experiments.sweep import Trial, max_push_search, run_trial
from planar_biped.model.state import State
from planar_biped.sim.rigid import RigidPlant

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "robustness_map.py"
#: The small map of these tests: 12 cells, about 140 trials.
SMALL = MapSettings(phases=(0.25, 0.5, 0.75), directions=(0.0, 180.0), strategies=("none", "p1"))
SMALL_ARGS = ["--phases", "0.25,0.5,0.75", "--directions", "forward,backward", "--strategies", "none,p1"]
#: The top-level README's maximum pushes (push_sweep.py), forward at mid-step [N].
README_MAX_PUSH = {"none": 92, "p1": 493, "p2": 559, "both": 1430}


@pytest.fixture(scope="module")
def reference():
    """The small map, run here, one trial at a time."""
    return robustness_map(SMALL, workers=1)


def _cells(doc: dict) -> list[dict]:
    return doc["cells"]


def _env() -> dict[str, str]:
    """The environment of every subprocess: this checkout importable, one BLAS thread."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def _start(*args: str) -> subprocess.Popen:
    """The script in its own process group (as a shell starts a job), so that Ctrl-C can go to all of it."""
    # Ctrl-C's default action restored: a shell that starts the suite in the background (job
    # control off) has the children ignore SIGINT, and an ignored SIGINT is inherited.
    return subprocess.Popen([sys.executable, str(SCRIPT), *args], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], env=_env(), capture_output=True, text=True,
                          timeout=timeout)


def _read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _wait_for_cells(path: Path, n: int, proc: subprocess.Popen, timeout: float = 300) -> dict:
    """Poll the map file (always a whole JSON document: it is replaced atomically) until it has ``n`` cells."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, f"the map ended before {n} cells: {proc.communicate()}"
        if path.exists():
            doc = _read(path)
            if len(doc["cells"]) >= n:
                return doc
        time.sleep(0.05)
    raise AssertionError(f"no {n} cells in {path} after {timeout} s")


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL what is left of a process group this test started (the script's pool, its fork server)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


# -- the seeded search ----------------------------------------------------------------------
def _drive(search, recovers):
    """Run a search coroutine against an oracle ``recovers(force)``: its result, the rounds of forces it asked for."""
    rounds: list[list[float]] = []
    forces = next(search)
    try:
        while True:
            rounds.append(forces)
            forces = search.send([Trial(f, recovers(f), "recovered" if recovers(f) else f"failed at {f}", 0.0)
                                  for f in forces])
    except StopIteration as stop:
        return stop.value, rounds


#: Responses to push forces [N]: recovered below a threshold, and two non-monotone ones, the
#: first measured at phase 0.4, forward, under p1 (350-400 N fail, 475-600 N recover).
def _threshold(t: float):
    return lambda f: f <= t


RESPONSES = {f"up to {t:g} N": _threshold(t) for t in (0.0, 3.0, 25.0, 92.4, 493.0, 1430.2, 2999.0)}
RESPONSES["measured window"] = lambda f: f <= 347.7 or 450.0 <= f <= 618.8
RESPONSES["islands"] = lambda f: f <= 130.0 or 160.0 <= f <= 170.0 or 300.0 <= f <= 700.0


@pytest.mark.parametrize("name", list(RESPONSES))
def test_a_seeded_search_gives_the_scans_bracket_and_bisection_whatever_the_seed(name):
    """The seed only changes how many grid forces are asked for at once: never the bracket or the maximum."""
    recovers, grid = RESPONSES[name], DEFAULT.push.grid
    (best, failed, reason, _, _), rounds = _drive(max_push_search(DEFAULT, 1, 2), recovers)
    tried = [f for r in rounds for f in r]
    assert failed == min(f for f in tried if f % grid == 0 and not recovers(f))
    assert all(recovers(grid * k) for k in range(1, int(failed / grid)))  # the scan's premise, by construction
    assert best < failed and recovers(best) and not recovers(best + DEFAULT.push.resolution) or best == 0.0
    bisection = [f for f in tried if f % grid]
    for seed in [0.0, 24.0, 25.0, 60.0, 92.0, 347.0, 480.0, 619.0, 1430.0, 1500.0, 3000.0]:
        (s_best, s_failed, s_reason, _, _), s_rounds = _drive(max_push_search(DEFAULT, 1, 2, seed=seed), recovers)
        assert (s_best, s_failed, s_reason) == (best, failed, reason), seed
        s_tried = [f for r in s_rounds for f in r]
        assert [f for f in s_tried if f % grid] == bisection, seed  # the very same bisection
        assert {failed + grid, failed + 2 * grid} <= set(s_tried), seed  # and its lookahead
        grid_rounds = len([r for r in s_rounds if all(f % grid == 0 for f in r)])
        if seed >= failed - grid:  # a seed at or above the bracket: one round of grid forces, not one per force
            assert grid_rounds == 1
        else:  # below it: then rounds of 1, 2, 4... grid forces
            assert grid_rounds <= 2 + math.log2((failed - seed) / grid), seed


def test_a_seed_must_be_a_force_and_a_search_must_find_a_failure():
    with pytest.raises(ParameterError, match="seed"):
        next(max_push_search(DEFAULT, 1, 2, seed=-5.0))
    with pytest.raises(ParameterError, match="100 kN"):
        _drive(max_push_search(DEFAULT, 50, 2, seed=90_000.0), lambda f: True)


@pytest.mark.slow
def test_the_paper_cell_is_push_sweeps_number_and_seeding_from_a_neighbour_finds_it_again(paper_sweep):
    """The forward mid-step cells are push_sweep's maxima (the README's table); seeded from the 0.4 cells, too."""
    from planar_biped.experiments.executors import local_pool

    settings = MapSettings(phases=(0.4, 0.5), directions=("forward",))
    result = robustness_map(settings, workers=2)
    sweep = paper_sweep
    with local_pool(2) as pool:
        for strategy in settings.strategies:
            cell = result.cell(0.5, "forward", strategy)
            assert cell.seed_N is None  # the root of its line: scanned from the bottom
            assert cell.max_push_N == sweep[strategy].max_push_N
            assert (cell.first_failure_N, cell.failure_reason) == (sweep[strategy].first_failure_N,
                                                                   sweep[strategy].failure_reason)
            assert round(cell.max_push_N) == README_MAX_PUSH[strategy]
            assert result.cell(0.4, "forward", strategy).seed_N == cell.max_push_N
            # The same cell searched from its neighbour's maximum instead of from the bottom.
            seed = result.cell(0.4, "forward", strategy).max_push_N
            search = max_push_search(DEFAULT, 1, 2, seed=seed)
            forces = next(search)
            grid_rounds = 0
            try:
                while True:
                    grid_rounds += all(f % DEFAULT.push.grid == 0 for f in forces)
                    trials = list(pool.map(run_trial, [settings.spec(cell.key, f) for f in forces]))
                    forces = search.send(trials)
            except StopIteration as stop:
                best, failed, reason, _, _ = stop.value
            assert (best, failed, reason) == (cell.max_push_N, cell.first_failure_N, cell.failure_reason)
            # Unseeded, the scan took one round per grid force up to its first failure.
            assert grid_rounds < cell.first_failure_N / DEFAULT.push.grid / 2


# -- settings and small pieces --------------------------------------------------------------
def test_settings_are_checked_and_the_plan_seeds_each_line_from_the_protocols_phase():
    s = MapSettings(phases=phase_grid(10), directions=("forward", "backward", 270.0))
    assert s.phases[5] == 0.5 and s.root_phase() == 0.5
    assert s.directions == (0.0, 180.0, -90.0)
    seeds = s.seeds()
    assert seeds[(0.5, 0.0, "both")] is None
    assert seeds[(0.4, 0.0, "both")] == (0.5, 0.0, "both") and seeds[(0.0, 0.0, "both")] == (0.1, 0.0, "both")
    assert seeds[(0.9, -90.0, "p1")] == (0.8, -90.0, "p1")
    assert MapSettings(phases=(0.1, 0.7)).root_phase() == 0.7  # nearest to 0.5
    assert all(v is None for v in MapSettings(seeded=False).seeds().values())
    assert s.spec((0.5, 0.0, "p1"), 250.0).direction == "forward"  # push_sweep's own specs
    for kwargs, match in [({"phases": (1.0,)}, "phase"), ({"phases": ()}, "at least one"),
                          ({"directions": (0.0, 360.0)}, "repeat"), ({"strategies": ("sideways",)}, "strategy"),
                          ({"engine": "bullet"}, "engine"), ({"verdict": "lenient"}, "verdict"),
                          ({"duration": 0.0}, "duration"), ({"directions": ("left",)}, "direction")]:
        with pytest.raises(ParameterError, match=match):
            MapSettings(**kwargs)


def test_reason_kinds_drop_the_numbers():
    assert reason_kind("recovered") == "recovered"
    assert reason_kind("QP (17) infeasible at t=1.263 s: the least-violating p_ddot breaks (11) by 0.06") == \
        "QP (17) infeasible"
    assert reason_kind("commanded u/wrench violate (11) by 0.487 at t=1.082 s") == "commanded u/wrench violate (11)"
    assert reason_kind("fall at t=1.500 s: hip at 0.4 m") == "fall"
    assert reason_kind("not back to nominal after 10 steps: p1 - p1* = +0.01 m") == "not back to nominal"


def test_scheduler_addresses_are_checked():
    assert check_scheduler_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    for bad in ["127.0.0.1:8786", "http://host:80", "tcp://host", "tcp://:8786", "tcp://host:port"]:
        with pytest.raises(ParameterError, match="tcp://HOST:PORT"):
            check_scheduler_address(bad)


def test_an_existing_map_is_neither_overwritten_nor_resumed_with_other_settings(tmp_path):
    out = tmp_path / "map.json"
    out.write_text("precious")
    with pytest.raises(ParameterError, match="already holds a map"):
        robustness_map(SMALL, out=out)
    assert out.read_text() == "precious"
    with pytest.raises(ParameterError, match="not a readable robustness map"):
        robustness_map(SMALL, out=out, resume=True)
    tiny = MapSettings(phases=(0.5,), directions=("backward",), strategies=("none",))
    robustness_map(tiny, out=out, overwrite=True)
    with pytest.raises(ParameterError, match="strategies differ"):
        robustness_map(replace(tiny, strategies=("none", "p1")), out=out, resume=True)
    with pytest.raises(ParameterError, match="duration_s differ"):
        robustness_map(replace(tiny, duration=0.05), out=out, resume=True)
    again = robustness_map(tiny, out=out, resume=True)  # nothing left to run
    assert again.complete and again.trials == _read(out)["trials"] == again.trials_run


def test_the_map_file_is_replaced_in_one_step(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("old")
    mode = path.stat().st_mode
    write_atomic(path, "new")
    assert path.read_text() == "new" and path.stat().st_mode == mode  # the umask's, as for any file
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_the_serial_runner_reports_exceptions_through_futures():
    runner = TrialRunner(lambda spec: 1 / 0)
    runner.submit("a", SMALL.spec((0.5, 0.0, "none"), 25.0))
    ((tag, _, outcome),) = runner.collect()
    assert tag == "a" and isinstance(outcome, ZeroDivisionError)


# -- runs that go wrong end in verdicts -----------------------------------------------------
def test_non_finite_torques_end_the_run_in_a_verdict():
    biped, family = load_setup()
    t_bad = 1.2

    class NaNTorques(AdaptiveController):
        def torque(self, t, state):
            u = super().torque(t, state)
            return np.full_like(u, np.nan) if t >= t_bad else u

    res = push_run(300.0, "both", biped=biped, family=family,
                   controller_factory=lambda b, f, s, c: NaNTorques(b, f, s, c.control, c.sim.dt))
    assert not res.recovered and res.reason.startswith(f"invalid_torque at t={t_bad:.3f} s")
    assert res.log.t[-1] < t_bad and nan_fields(res) == ()


def test_a_plant_that_diverges_ends_the_run_in_a_verdict():
    biped, family = load_setup()
    t_bad = 1.3

    class Diverging(RigidPlant):
        def step(self, u, t_end):
            out = super().step(u, t_end)
            if t_end < t_bad:
                return out
            s = out.state
            return replace(out, state=State.unchecked(s.side, s.x_sole, s.q1 * np.inf, s.dq1))

    res = push_run(300.0, "both", biped=biped, family=family, plant=Diverging(biped, DEFAULT.sim))
    assert not res.recovered and res.reason.startswith("diverged at t=")
    assert nan_fields(res) == ()  # the diverged step is not logged


def test_a_non_finite_commanded_wrench_fails_the_verdict():
    biped, family = load_setup()

    class NaNInfo(AdaptiveController):
        def info(self):
            info = super().info()
            return info._replace(commanded=info.commanded * np.nan) if getattr(self, "t_last", 0.0) >= 1.1 else info

        def torque(self, t, state):
            self.t_last = t
            return super().torque(t, state)

    res = push_run(300.0, "both", biped=biped, family=family,
                   controller_factory=lambda b, f, s, c: NaNInfo(b, f, s, c.control, c.sim.dt))
    assert not res.recovered and res.reason.startswith("commanded u/wrench not finite at t=1.1")


#: Random pushes (``random_specs``) that once raised when a run went on past its first failure,
#: as a physical verdict lets it: (seed, index, run until the first fall or on after it). The
#: third runs on for a second on the ground through hundreds of degenerate QPs: slow.
RAISED_PAST_FAILURE = [(5, 90, True), (5, 125, True), pytest.param(9, 159, False, marks=pytest.mark.slow)]


@pytest.mark.parametrize("seed, index, stop_on_fall", RAISED_PAST_FAILURE)
def test_runs_that_go_on_past_their_first_failure_end_cleanly(seed, index, stop_on_fall):
    """Relaxed QPs drive p1 out of the family's domain; a robot on the ground diverges: no exception, a finite log.

    The first two once raised (the family evaluated outside its domain). The third, run on
    for a second after its scuff, once raised from the impact law (its pre-impact state no
    longer finite); whether it diverges at all depends on the last bits of hundreds of
    degenerate least-violating QPs, which differ between processes, so only what must
    hold either way is checked (the conversion itself is the next test's).
    """
    from planar_biped.experiments import protocol_push, run_closed_loop

    biped, family = load_setup()
    spec = random_specs(index + 1, seed)[index]
    push = protocol_push(spec.force, family.T_star, spec.direction, spec.phase, spec.duration)
    run = run_closed_loop(biped, family, spec.strategy, DEFAULT, push.end + 1.0, pushes=[push],
                          stop_on_fall=stop_on_fall)
    log, (lo, hi) = run.log, DEFAULT.control.p1_domain
    assert np.all((lo <= log.controller["p"][:, 0]) & (log.controller["p"][:, 0] <= hi))
    assert all(np.all(np.isfinite(a)) for a in (log.q1, log.dq1, log.u, log.wrench, *log.controller.values()))
    assert np.any(log.controller["qp_status"] == 2)  # it did go on past a relaxed QP


def test_a_plant_that_reports_a_non_finite_state_ends_the_run_in_a_verdict():
    """The rigid plant's impact law checks its input: a StateError from a plant step is a diverged run."""
    from planar_biped.errors import StateError

    biped, family = load_setup()

    class Reporting(RigidPlant):
        def step(self, u, t_end):
            if t_end >= 1.3:
                raise StateError("dq1 has a non-finite entry: [nan nan nan nan nan]")
            return super().step(u, t_end)

    res = push_run(300.0, "both", biped=biped, family=family, plant=Reporting(biped, DEFAULT.sim))
    assert not res.recovered and res.reason.startswith("diverged at t=1.29") and "non-finite" in res.reason
    assert nan_fields(res) == ()

    class WrongTorques(AdaptiveController):  # a controller's bug is not hidden as a diverged plant
        def torque(self, t, state):
            return np.zeros(3)

    with pytest.raises(StateError, match="invalid torques"):
        push_run(300.0, "both", biped=biped, family=family,
                 controller_factory=lambda b, f, s, c: WrongTorques(b, f, s, c.control, c.sim.dt))


def test_nan_fields_finds_a_nan_anywhere_in_a_log():
    res = push_run(300.0, "both")
    assert nan_fields(res) == ()
    res.log.q1[5, 2] = np.nan
    res.log.controller["ddp"][7, 0] = np.inf
    assert nan_fields(res) == ("controller.ddp", "q1")


def test_random_pushes_are_reproducible_and_in_range():
    specs = random_specs(200, seed=3)
    assert specs[:50] == random_specs(50, seed=3) and specs != random_specs(200, seed=4)
    proto = DEFAULT.random
    assert all(0 <= s.force <= proto.max_force and 0 <= s.phase < 1 and -180 <= s.direction < 180
               and proto.min_duration <= s.duration <= proto.max_duration for s in specs)
    assert {s.strategy for s in specs} == set(SMALL.strategies) | {"p2", "both"}
    assert max(s.force for s in specs) > 0.9 * proto.max_force and max(s.duration for s in specs) > 0.18


def test_a_random_trial_is_the_run_from_rest():
    """Random trials resume from the walk saved at the step's start: the verdict is the one from rest."""
    for spec in random_specs(6, seed=11):
        from_rest = push_run(spec.force, spec.strategy, spec.direction, spec.phase, spec.duration)
        outcome = random_trial(spec)
        assert (outcome.recovered, outcome.reason) == (from_rest.recovered, from_rest.reason)
        assert outcome.nan_fields == nan_fields(from_rest) == ()


@pytest.mark.slow
def test_hundreds_of_random_pushes_end_in_verdicts_without_exception_or_nan(tmp_path):
    n = 300
    out = _run("--random", str(n), "--seed", "7", "--workers", "2", "--json", str(tmp_path / "r.json"))
    assert out.returncode == 0, out.stderr[-3000:]
    report = _read(tmp_path / "r.json")["random"]
    assert (report["trials"], report["exceptions"], report["nan_trials"]) == (n, 0, 0)
    counts = report["verdicts"]["commanded"]
    assert sum(counts.values()) == n
    assert counts["recovered"] > 10 and n - counts["recovered"] > 10  # both outcomes are represented
    assert set(counts) <= {"recovered", "QP (17) infeasible", "commanded u/wrench violate (11)", "fall", "scuff",
                           "not back to nominal", "invalid_torque", "diverged", "commanded u/wrench not finite"}


# -- the same map, whatever runs it ---------------------------------------------------------
# The small map (about 140 trials, a minute) is the fixture of these tests: all of them are slow.
@pytest.mark.slow
def test_the_small_map_is_complete_and_ordered(reference):
    assert reference.complete and not reference.errors and len(reference.cells) == 12
    assert reference.trials == reference.trials_run > 12
    doc = reference.to_json()
    assert [(c["phase"], c["direction_deg"], c["strategy"]) for c in doc["cells"]] == SMALL.cells()
    for c in doc["cells"]:
        assert c["impulse_Ns"] == c["max_push_N"] * SMALL.push_duration
        assert c["max_push_N"] < c["first_failure_N"] <= c["max_push_N"] + DEFAULT.push.grid
        log = c["trial_log"]
        assert any(t["force"] == c["max_push_N"] and t["recovered"] for t in log) or c["max_push_N"] == 0.0
        assert not any(t["force"] == c["first_failure_N"] and t["recovered"] for t in log)


@pytest.mark.slow
def test_local_worker_processes_give_the_same_map(reference, tmp_path):
    out = _run(*SMALL_ARGS, "--workers", "2", "--out", str(tmp_path / "m.json"), "--json", str(tmp_path / "s.json"))
    assert out.returncode == 0, out.stderr[-3000:]
    doc = _read(tmp_path / "m.json")
    assert doc["complete"] and _cells(doc) == _cells(reference.to_json())
    summary = _read(tmp_path / "s.json")
    assert summary["trials"] == reference.trials and summary["wall_seconds"] > 0
    assert _cells(summary) == _cells(doc)


@pytest.mark.slow
def test_interrupted_and_killed_maps_resume_to_the_same_cells(reference, tmp_path):
    out = tmp_path / "m.json"
    args = [*SMALL_ARGS, "--workers", "2", "--out", str(out)]
    ref = _cells(reference.to_json())
    # Ctrl-C: SIGINT to the whole process group, as a terminal sends it.
    proc = _start(*args)
    try:
        _wait_for_cells(out, 2, proc)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        _kill_group(proc)
    assert proc.returncode == 130 and "interrupted" in err
    first = _read(out)
    assert not first["complete"] and 2 <= len(first["cells"]) < 12
    assert all(c in ref for c in first["cells"])
    # Resumed, then killed outright (SIGKILL, no clean-up at all) two cells later.
    proc = _start(*args, "--resume")
    try:
        _wait_for_cells(out, len(first["cells"]) + 2, proc)
        left = psutil.Process(proc.pid).children(recursive=True)  # its fork server and worker processes
        assert len(left) >= 3
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        # Nothing is left behind: the workers notice the map is gone (and the fork server follows).
        _, alive = psutil.wait_procs(left, timeout=20)
        assert not alive, alive
    finally:
        _kill_group(proc)
    second = _read(out)
    assert not second["complete"] and len(first["cells"]) + 2 <= len(second["cells"]) < 12
    assert all(c in ref for c in second["cells"]) and all(c in second["cells"] for c in first["cells"])
    # Resumed to the end: the uninterrupted map's cells.
    done = _run(*args, "--resume", "--json", str(tmp_path / "s.json"))
    assert done.returncode == 0, done.stderr[-3000:]
    final = _read(out)
    assert final["complete"] and _cells(final) == ref and final["trials"] == reference.trials
    assert final["trials_run"] >= final["trials"]


def _pool_workers(proc: subprocess.Popen) -> list[psutil.Process]:
    """The script's local worker processes: the children of its fork server."""
    servers = [p for p in psutil.Process(proc.pid).children() if "forkserver" in " ".join(p.cmdline())]
    return [w for s in servers for w in s.children()]


@pytest.mark.slow
def test_a_local_worker_killed_mid_map_is_replaced_and_nothing_is_lost(reference, tmp_path):
    out = tmp_path / "m.json"
    proc = _start(*SMALL_ARGS, "--workers", "2", "--out", str(out), "--json", str(tmp_path / "s.json"))
    try:
        _wait_for_cells(out, 1, proc)
        workers = _pool_workers(proc)
        assert len(workers) == 2
        workers[0].send_signal(signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        _kill_group(proc)
    assert proc.returncode == 0, stderr[-3000:]
    assert not workers[0].is_running()
    summary = _read(tmp_path / "s.json")
    assert summary["worker_restarts"] >= 1 and summary["complete"] and not summary["errors"]
    assert _cells(summary) == _cells(reference.to_json())


def test_a_trial_that_raises_is_reported_and_the_rest_of_the_map_goes_on(reference, tmp_path):
    out = tmp_path / "m.json"
    broken = robustness_map(SMALL, workers=2, out=out, trial=raising_trial)
    key = (FAULTY["phase"], 0.0, FAULTY["strategy"])
    assert not broken.complete and len(broken.errors) == 1
    err = broken.errors[0]
    assert (err.phase, err.direction_deg, err.strategy, err.force_N) == (*key, FAULTY["force"])
    assert err.error == "InjectedFault: injected fault at 250.0 N" and "raising_trial" in err.traceback
    assert set(broken.cells) == set(reference.cells) - {key}
    seeds = SMALL.seeds()
    for k, cell in broken.cells.items():
        if seeds[k] == key:  # its neighbour failed: scanned from the bottom instead, same maximum
            assert cell.seed_N is None and cell.max_push_N == reference.cells[k].max_push_N
        else:
            assert cell.to_json() == reference.cells[k].to_json()
    on_disk = _read(out)
    assert not on_disk["complete"] and on_disk["errors"][0]["force_N"] == FAULTY["force"]
    assert on_disk["errors"][0]["error"].startswith("InjectedFault")
    # Resumed with a trial that works: only the failed cell runs.
    fixed = robustness_map(SMALL, out=out, resume=True)
    assert fixed.complete and not fixed.errors
    assert fixed.cells[key].to_json() == reference.cells[key].to_json()
    assert fixed.trials_run - broken.trials_run == len(reference.cells[key].trials)


@pytest.mark.slow
def test_the_figure_has_a_panel_per_direction_and_the_papers_points(reference, tmp_path):
    from planar_biped.viz.figures import figure_robustness

    fig = figure_robustness(reference, tmp_path / "map.png")
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    panels = [ax for ax in fig.axes if ax.get_xlabel()]
    assert len(panels) == 2 and all("maximum recoverable push [N]" == ax.get_ylabel() for ax in panels)
    lines = {ax.get_title(): [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 3] for ax in panels}
    forward = lines["push forward (0 deg)"]
    assert [list(ln.get_ydata()) for ln in forward] == [
        [reference.cells[(p, 0.0, s)].max_push_N for p in SMALL.phases] for s in SMALL.strategies]
    stars = [(ln.get_xdata()[0], ln.get_ydata()[0]) for ln in panels[0].get_lines() if ln.get_marker() == "*"
             and len(ln.get_xdata())]
    assert stars == [(0.5, PAPER_MAX_PUSH[s]) for s in SMALL.strategies]


# -- a real Dask cluster on 127.0.0.1 -------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def _cluster(work: Path, threads: Sequence[int]):
    """A Dask scheduler and one worker per entry of ``threads`` (its thread count), always torn down.

    Each is a subprocess bound to 127.0.0.1 (its dashboard too); yields the scheduler's
    address and the processes.
    """
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**_env(), "DASK_TEMPORARY_DIRECTORY": str(work)}
    procs: list[subprocess.Popen] = []

    def start(*cmd: str, log: str) -> None:
        with open(work / log, "w") as handle:
            procs.append(subprocess.Popen([sys.executable, "-m", *cmd], env=env, stdout=handle,
                                          stderr=subprocess.STDOUT, cwd=work, start_new_session=True))

    try:
        start("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
              "--no-dashboard", "--dashboard-address", "127.0.0.1:0", log="scheduler.log")
        for i, n in enumerate(threads):
            start("distributed.cli.dask_worker", address, "--host", "127.0.0.1", "--nthreads", str(n),
                  "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--name", f"worker-{i}",
                  "--local-directory", str(work / f"worker-{i}"), log=f"worker-{i}.log")
        with Client(address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(len(threads), timeout=120)
        yield address, procs
    finally:
        for proc in reversed(procs):  # workers (a nanny and its worker process: one group), then the scheduler
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                continue
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                pass
            _kill_group(proc)
            proc.wait(timeout=20)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two one-thread workers on 127.0.0.1."""
    with _cluster(tmp_path_factory.mktemp("dask"), [1, 1]) as cluster:
        yield cluster


def test_a_cluster_whose_workers_run_several_threads_is_refused(tmp_path):
    """Trials in one process share the robot's models: a two-thread worker would mix them up."""
    from planar_biped.experiments.executors import cluster_executor

    with _cluster(tmp_path, [2]) as (address, _):
        with pytest.raises(ParameterError, match="runs 2 threads.*--nthreads 1"):
            with cluster_executor(address):
                pass
        out = _run("--scheduler", address, "--phases", "0.5", "--strategies", "none", "--out", str(tmp_path / "m.json"))
    assert out.returncode == 2 and "--nthreads 1" in out.stderr and not (tmp_path / "m.json").exists()


def test_the_cluster_listens_on_127_0_0_1_only(dask_cluster):
    _, procs = dask_cluster
    ours = [p for proc in procs for p in [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(True)]]
    listening = [c for p in ours for c in p.net_connections("inet") if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 3  # the scheduler, two workers (and their nannies)
    assert all(c.laddr.ip == "127.0.0.1" for c in listening), listening


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_map(dask_cluster, reference, tmp_path):
    address, _ = dask_cluster
    out = _run(*SMALL_ARGS, "--scheduler", address, "--out", str(tmp_path / "m.json"))
    assert out.returncode == 0, out.stderr[-3000:]
    doc = _read(tmp_path / "m.json")
    assert doc["complete"] and _cells(doc) == _cells(reference.to_json())


@pytest.mark.slow
def test_a_dask_worker_killed_mid_trial_has_its_trial_run_elsewhere(dask_cluster, reference, tmp_path):
    from distributed import Client

    address, _ = dask_cluster
    out = tmp_path / "m.json"
    proc = _start(*SMALL_ARGS, "--scheduler", address, "--out", str(out))
    with Client(address, timeout=60, set_as_default=False) as client:
        try:
            _wait_for_cells(out, 1, proc)
            busy: list[str] = []
            while not busy:  # a worker with a trial running on it
                assert proc.poll() is None, "the map ended before a worker could be killed"
                busy = [w for w, keys in client.processing().items() if keys]
            victim = psutil.Process(client.run(os.getpid, workers=[busy[0]])[busy[0]])
            victim.send_signal(signal.SIGKILL)
            _, stderr = proc.communicate(timeout=600)
        finally:
            _kill_group(proc)
        assert proc.returncode == 0, stderr[-3000:]
        assert not victim.is_running()
        client.wait_for_workers(2, timeout=120)  # the nanny has started a new worker process
    doc = _read(out)
    assert doc["complete"] and _cells(doc) == _cells(reference.to_json())


def test_a_calibration_runs_its_trials_on_a_dask_cluster(dask_cluster, tmp_path):
    """The calibration's push tables go through the map's executor: on the cluster, its cell is push_sweep's number."""
    from planar_biped.experiments.calibration import Tables, TableSetup, fit_gains, weighted
    from planar_biped.experiments.executors import cluster_executor

    address, _ = dask_cluster
    config = replace(DEFAULT, calibration=replace(DEFAULT.calibration, weight_p1=0.0, weight_p2=0.0,
                                                  weight_both=0.0, omega_n_grid=(20.0,), max_tables=1))
    with cluster_executor(address) as executor, Tables(TableSetup(), config, executor=executor,
                                                       out=tmp_path / "c.json") as tables:
        fit = fit_gains(tables.measure(config, weighted(config.calibration)),
                        {"omega_n": 20.0, "k1": 100.0, "k2": 20.0, "k3": 10.0}, config.calibration, 1.0)
    assert README_MAX_PUSH["none"] <= fit.best.max_push_N["none"] < README_MAX_PUSH["none"] + 1.0
    assert [c["strategy"] for c in json.loads((tmp_path / "c.json").read_text())["cells"]] == ["none"]

