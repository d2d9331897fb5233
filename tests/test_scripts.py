"""The command-line front ends: help, clear errors on bad input, JSON output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planar_biped.experiments import load_setup
from planar_biped.model import Biped

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / script), *args], capture_output=True, text=True,
                          timeout=300)


ALL_SCRIPTS = ["optimize_gaits.py", "push_sweep.py", "avoid_hole.py", "play.py", "make_figures.py", "bench.py",
               "viewer_png.py"]


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_every_script_has_help(script):
    out = run(script, "--help")
    assert out.returncode == 0, out.stderr
    assert "--json" in out.stdout and "--robot" in out.stdout


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_every_script_names_an_unknown_robot_in_one_line(script, tmp_path):
    for robot, message in (("talos", "unknown robot 'talos'"), (str(tmp_path / "none.toml"), "not found")):
        out = run(script, "--robot", robot)
        assert out.returncode == 2, (out.stdout, out.stderr)
        assert message in out.stderr and "Traceback" not in out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("script, args, message", [
    ("push_sweep.py", ["--strategies", "none,sideways"], "unknown strategy"),
    ("push_sweep.py", ["--duration", "-1"], "duration"),
    ("avoid_hole.py", ["--delta", "0.5"], "outside the family's domain"),
    ("play.py", ["--run", "push", "--force", "-5", "--json", "x.json"], "--force"),
    ("avoid_hole.py", ["--robot", "g1", "--delta", "0.3"], "outside the family's domain"),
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
    ("viewer_png.py", "--json", []),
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


def test_g1_through_the_scripts(tmp_path):
    """--robot g1: its family, its settings, its name in the JSON."""
    sweep = tmp_path / "sweep.json"
    out = run("push_sweep.py", "--robot", "g1", "--strategies", "none", "--json", str(sweep))
    assert out.returncode == 0, out.stderr
    result = json.loads(sweep.read_text())
    assert result["robot"] == "g1" and 25.0 < result["max_push_N"]["none"] < 100.0
    walk = tmp_path / "walk.json"
    out = run("play.py", "--robot", "g1", "--run", "walk", "--steps", "2", "--json", str(walk))
    assert out.returncode == 0, out.stderr
    summary = json.loads(walk.read_text())
    _, family = load_setup("g1", None, Biped("g1").configure())
    assert summary["robot"] == "g1" and summary["fell"] is None
    assert all(abs(td["step_m"] - family.p1_star) < 2e-5 for td in summary["touchdowns"])


@pytest.mark.slow
def test_optimize_gaits_reports_the_robot_and_regenerates_g1s_preferred_gait(tmp_path):
    report = tmp_path / "g1.json"
    out = run("optimize_gaits.py", "--robot", "g1", "--preferred-only", "--json", str(report))
    assert out.returncode == 0, out.stderr
    data = json.loads(report.read_text())
    robot = data["robot"]
    assert robot["name"] == "g1" and robot["total_mass_kg"] == pytest.approx(33.341, abs=1e-3)
    assert robot["link_masses_kg"] == pytest.approx({"trunk": 18.969, "thigh": 4.572, "shank": 1.932, "foot": 0.682},
                                                    abs=1e-3)
    assert robot["thigh_m"] == pytest.approx(0.3366, abs=1e-4) and robot["shank_m"] == pytest.approx(0.3000, abs=1e-4)
    assert robot["speed_m_s"] == pytest.approx(0.9004, abs=1e-4)
    _, family = load_setup("g1", None, Biped("g1").configure())
    committed = family.gaits[0]
    assert data["preferred"]["step_length"] == pytest.approx(committed.step_length, abs=1e-7)
    assert data["preferred"]["cost"] == pytest.approx(committed.cost, rel=1e-6)
