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
                                    "make_figures.py", "bench.py"])
def test_every_script_has_help(script):
    out = run(script, "--help")
    assert out.returncode == 0, out.stderr
    assert "--json" in out.stdout


@pytest.mark.parametrize("script, args, message", [
    ("push_sweep.py", ["--strategies", "none,sideways"], "unknown strategy"),
    ("push_sweep.py", ["--duration", "-1"], "duration"),
    ("avoid_hole.py", ["--delta", "0.5"], "outside the family's domain"),
    ("play.py", ["--run", "push", "--force", "-5", "--json", "x.json"], "--force"),
])
def test_bad_input_is_one_clear_line(script, args, message):
    out = run(script, *args)
    assert out.returncode != 0
    assert message in out.stderr
    assert "Traceback" not in out.stderr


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
