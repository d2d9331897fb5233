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
                                    "make_figures.py", "bench.py", "robustness_map.py"])
def test_every_script_has_help(script):
    out = run(script, "--help")
    assert out.returncode == 0, out.stderr
    assert "--json" in out.stdout


@pytest.mark.parametrize("script, args, message", [
    ("push_sweep.py", ["--strategies", "none,sideways"], "unknown strategy"),
    ("push_sweep.py", ["--duration", "-1"], "duration"),
    ("avoid_hole.py", ["--delta", "0.5"], "outside the family's domain"),
    ("play.py", ["--run", "push", "--force", "-5", "--json", "x.json"], "--force"),
    ("robustness_map.py", ["--phases", "0.5,1.5"], "every phase must be in [0, 1)"),
    ("robustness_map.py", ["--phases", "0"], "positive integer"),
    ("robustness_map.py", ["--directions", "forward,sideways"], "push direction must be"),
    ("robustness_map.py", ["--scheduler", "http://localhost:8786"], "tcp://HOST:PORT"),
    ("robustness_map.py", ["--engine", "bullet"], "invalid choice"),
    ("robustness_map.py", ["--random", "5", "--resume"], "--random runs no map"),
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
    ("viewer_png.py", "--json", []), ("robustness_map.py", "--out", []), ("robustness_map.py", "--json", []),
    ("robustness_map.py", "--figure", []),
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


def test_robustness_map_refuses_to_overwrite_a_map(tmp_path):
    out = tmp_path / "map.json"
    out.write_text("{}")
    res = run("robustness_map.py", "--out", str(out))
    assert res.returncode == 2 and "already holds a map" in res.stderr and "Traceback" not in res.stderr
    assert out.read_text() == "{}"


def test_robustness_map_writes_its_map_summary_and_figure(tmp_path):
    """A one-cell map (backward, mid-step, pure tracking): the map file, the JSON summary, the figure."""
    paths = {k: tmp_path / f"{k}" for k in ("map.json", "summary.json", "map.png")}
    res = run("robustness_map.py", "--phases", "0.5", "--directions", "backward", "--strategies", "none",
              "--out", str(paths["map.json"]), "--json", str(paths["summary.json"]), "--figure", str(paths["map.png"]))
    assert res.returncode == 0, res.stderr
    summary = json.loads(paths["summary.json"].read_text())
    (cell,) = summary["cells"]
    assert (cell["phase"], cell["direction_deg"], cell["strategy"]) == (0.5, 180.0, "none")
    assert cell["impulse_Ns"] == cell["max_push_N"] * 0.025 and 0 < cell["max_push_N"] < cell["first_failure_N"]
    assert summary["trials"] == cell["trials"] == len(cell["trial_log"]) and summary["wall_seconds"] > 0
    assert summary["complete"] and json.loads(paths["map.json"].read_text())["cells"] == summary["cells"]
    assert paths["map.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"{cell['max_push_N']:.0f}" in res.stdout
