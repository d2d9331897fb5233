"""The command-line front ends: help, clear errors on bad input, JSON output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planar_biped.experiments import load_setup

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / script), *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("script", ["optimize_gaits.py", "push_sweep.py", "avoid_hole.py", "play.py",
                                    "make_figures.py", "bench.py", "compare_engines.py"])
def test_every_script_has_help(script):
    out = run(script, "--help")
    assert out.returncode == 0, out.stderr
    assert "--json" in out.stdout


@pytest.mark.parametrize("script, args, message", [
    ("push_sweep.py", ["--strategies", "none,sideways"], "unknown strategy"),
    ("push_sweep.py", ["--duration", "-1"], "duration"),
    ("avoid_hole.py", ["--delta", "0.5"], "outside the family's domain"),
    ("play.py", ["--run", "push", "--force", "-5", "--json", "x.json"], "--force"),
    ("push_sweep.py", ["--engine", "bullet"], "--engine"),
    ("push_sweep.py", ["--verdict", "gut"], "--verdict"),
    ("play.py", ["--run", "collapse", "--engine", "mujoco", "--json", "x.json"], "built-in plant only"),
    ("compare_engines.py", ["--steps", "0"], "--steps"),
])
def test_bad_input_is_one_clear_line(script, args, message):
    out = run(script, *args)
    assert out.returncode != 0
    assert message in out.stderr
    assert "Traceback" not in out.stderr


#: Each script's output options (file or directory) and the arguments that make it a short run.
OUTPUTS = [
    ("push_sweep.py", "--json", []), ("avoid_hole.py", "--json", []), ("avoid_hole.py", "--figure", []),
    ("play.py", "--html", []), ("play.py", "--json", []), ("make_figures.py", "--out", []),
    ("make_figures.py", "--json", []), ("optimize_gaits.py", "--out", []), ("optimize_gaits.py", "--json", []),
    ("optimize_gaits.py", "--figures", []), ("bench.py", "--json", []), ("viewer_png.py", "--out", []),
    ("viewer_png.py", "--json", []), ("compare_engines.py", "--json", []),
]


@pytest.mark.parametrize("script, option, extra", OUTPUTS)
def test_output_paths_are_checked_before_any_work(script, option, extra, tmp_path):
    """A path under a regular file cannot be created: one line, status 2, in well under a second of work."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = run(script, option, str(blocker / "sub" / "out.json"), *extra)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert option in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert "push trials" not in out.stderr and not out.stdout.strip()  # nothing ran


def test_output_directories_are_created(tmp_path):
    path = tmp_path / "new" / "dir" / "walk.json"
    out = run("play.py", "--run", "walk", "--steps", "1", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert json.loads(path.read_text())["run"] == "walk"


def test_play_writes_a_json_summary(tmp_path):
    path = tmp_path / "walk.json"
    out = run("play.py", "--run", "walk", "--steps", "2", "--json", str(path))
    assert out.returncode == 0, out.stderr
    summary = json.loads(path.read_text())
    assert len(summary["touchdowns"]) == 2
    assert summary["fell"] is None
    # Two steps of the preferred gait: each p1* long (the family's, not a typed number).
    _, family = load_setup()
    # (to a few µm: the 1 kHz tracking error of ~3e-6 rad moves the landing foot by that much).
    assert all(abs(td["step_m"] - family.p1_star) < 2e-5 for td in summary["touchdowns"])


def test_compare_engines_writes_the_keys_it_promises(tmp_path):
    """A short run (walks only): walk.<engine>.{steps, fell, step_time_s, step_length_m, tracking_error_rad}."""
    path = tmp_path / "engines.json"
    out = run("compare_engines.py", "--steps", "2", "--strategies", "none", "--no-pushes", "--json", str(path))
    assert out.returncode == 0, out.stderr
    report = json.loads(path.read_text())
    _, family = load_setup()
    for engine in ("rigid", "mujoco"):
        walk = report["walk"][engine]
        assert walk["steps"] == 2 and walk["fell"] is False
        assert abs(walk["step_time_s"] - family.T_star) < 0.01 * family.T_star
        assert abs(walk["step_length_m"] - family.p1_star) < 0.01 * family.p1_star
        assert walk["tracking_error_rad"] > 0
    assert report["walk"]["rigid"]["foot_tilt_rad"] is None  # the glued foot is not measured: null, not NaN
    assert report["walk"]["mujoco"]["foot_tilt_rad"] > 0
    assert report["max_push_N"] == {}
    assert report["friction_margin"]["walk"]["rigid"]["landing_friction_ratio"] == pytest.approx(0.6, abs=1e-3)


def test_play_runs_mujoco(tmp_path):
    path = tmp_path / "walk.json"
    out = run("play.py", "--run", "walk", "--steps", "2", "--engine", "mujoco", "--json", str(path))
    assert out.returncode == 0, out.stderr
    summary = json.loads(path.read_text())
    assert summary["engine"] == "mujoco" and len(summary["touchdowns"]) == 2 and summary["fell"] is None
