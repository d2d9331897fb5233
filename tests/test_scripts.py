"""The command-line front ends: help, clear errors on bad input, JSON output."""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from planar_biped import config_io
from planar_biped.experiments import load_setup
from planar_biped.model import Biped
from planar_biped.provenance import diff
from planar_biped.robots import BIPED7_FAMILY, BIPED7_URDF

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / script), *args], capture_output=True, text=True,
                          timeout=300)


#: Every script, including ones added later: each must take the settings options and record provenance.
ALL_SCRIPTS = sorted(p.name for p in SCRIPTS.glob("*.py"))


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
    ("push_sweep.py", ["--engine", "bullet"], "--engine"),
    ("push_sweep.py", ["--verdict", "gut"], "--verdict"),
    ("play.py", ["--run", "collapse", "--engine", "mujoco", "--json", "x.json"], "built-in plant only"),
    ("compare_engines.py", ["--steps", "0"], "--steps"),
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
    ("viewer_png.py", "--json", []), ("compare_engines.py", "--json", []), ("robustness_map.py", "--out", []),
    ("robustness_map.py", "--json", []), ("robustness_map.py", "--figure", []),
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


# -- settings from the command line, and the provenance of every report -------------------------------


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _script(name: str):
    """A script as a module (scripts/ is not a package), imported once per test session."""
    if name not in _MODULES:
        spec = importlib.util.spec_from_file_location(f"script_{name[:-3]}", SCRIPTS / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _MODULES[name] = module
    return _MODULES[name]


_MODULES: dict = {}


def call(capsys, script: str, *args: str) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of a script's main() run in this process until it exits.

    In-process, so that the per-script checks below cost no interpreter start-up; they all end
    while the command line is parsed, before any work.
    """
    with pytest.raises(SystemExit) as info:
        _script(script).main(list(args))
    out = capsys.readouterr()
    return info.value.code, out.out, out.err


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_every_script_takes_config_and_set(script, tmp_path, capsys):
    """--config then --set, resolved and printed as TOML before anything runs; the TOML reads back."""
    path = tmp_path / "c.toml"
    path.write_text("[control]\nomega_n = 25\nk1 = 50\n")
    code, out, err = call(capsys, script, "--config", str(path), "--set", "control.omega_n=30", "--print-config")
    assert code == 0, err
    assert "omega_n = 30.0" in out and "k1 = 50.0" in out and "mu = 0.7" in out
    printed = tmp_path / "printed.toml"
    printed.write_text(out)
    assert config_io.load_toml(printed) == config_io.resolve(path, ["control.omega_n=30"])


@pytest.mark.parametrize("script", ALL_SCRIPTS)
def test_every_script_refuses_an_unknown_setting(script, capsys):
    code, out, err = call(capsys, script, "--set", "control.omgea_n=30")
    assert code == 2 and not out
    assert err.strip() == (f"{script}: error: --set control.omgea_n=30: unknown setting control.omgea_n; "
                           "did you mean control.omega_n? (see --help)")


def _bad_toml(tmp_path: Path) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text("[control]\nomega_n = = 3\n")
    return path


@pytest.mark.parametrize("args, message", [
    (["--set", "control.omgea_n=30"], "unknown setting control.omgea_n; did you mean control.omega_n?"),
    (["--set", "contol.omega_n=30"], "unknown section 'contol'; did you mean control?"),
    (["--set", "control.omega_n=fast"], "control.omega_n must be a number > 0 [rad/s], got 'fast'"),
    (["--set", "control.omega_n=-5"], "control.omega_n must be a number > 0 [rad/s], got -5"),
    (["--set", "push.phase=1.5"], "push.phase must be a number in [0, 1), got 1.5"),
    (["--set", "sim.dt=0"], "sim.dt must be a number > 0 [s], got 0"),
    (["--set", "gait.n_nodes=2"], "gait.n_nodes must be an integer >= 3, got 2"),
    (["--config", "BAD"], "bad.toml: not valid TOML: Invalid value (at line 2, column 11)"),
    (["--config", "MISSING"], "missing.toml: cannot read the configuration file (No such file or directory)"),
])
def test_bad_settings_are_one_line_before_any_work(args, message, tmp_path, capsys):
    """One line, status 2, no progress bar, no output and no report: nothing ran."""
    args = [str(_bad_toml(tmp_path)) if a == "BAD" else str(tmp_path / "missing.toml") if a == "MISSING" else a
            for a in args]
    report = tmp_path / "r.json"
    code, out, err = call(capsys, "push_sweep.py", *args, "--json", str(report))
    assert code == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err
    assert not out and "push trials" not in err and not report.exists()


@pytest.mark.parametrize("script, has_family", [("push_sweep.py", True), ("avoid_hole.py", False),
                                                ("make_figures.py", True), ("play.py", False)])
def test_settings_the_family_was_not_made_for_point_to_optimize_gaits(script, has_family):
    """A gait or contact setting other than the family's: said before any work, with the command that makes one."""
    out = run(script, "--set", "gait.speed=1.2", "--set", "control.k1=50", "--json", "x.json")
    assert out.returncode == 2 and not out.stdout and len(out.stderr.strip().splitlines()) == 1
    assert "was made with gait.speed = 1.0, not 1.2" in out.stderr
    assert "`python scripts/optimize_gaits.py --set gait.speed=1.2 --set control.k1=50" in out.stderr
    assert ("--family FAMILY.npz" in out.stderr) == has_family


def test_a_run_without_the_family_takes_any_gait_setting(tmp_path):
    path = tmp_path / "c.json"
    out = run("play.py", "--run", "collapse", "--set", "gait.speed=1.2", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert json.loads(path.read_text())["provenance"]["config"]["gait"]["speed"] == 1.2


def test_every_report_carries_its_provenance():
    """Each script's cli.write_json call passes the provenance (the third argument)."""
    for script in ALL_SCRIPTS:
        calls = [node for node in ast.walk(ast.parse((SCRIPTS / script).read_text()))
                 if isinstance(node, ast.Call) and ast.unparse(node.func) == "cli.write_json"]
        assert calls and all(len(c.args) == 3 for c in calls), script


def test_play_report_records_the_settings(tmp_path):
    path = tmp_path / "walk.json"
    out = run("play.py", "--run", "walk", "--steps", "1", "--set", "control.k3=5", "--json", str(path))
    assert out.returncode == 0, out.stderr
    record = json.loads(path.read_text())["provenance"]
    assert record["config"]["control"]["k3"] == 5.0 and record["engine"] == "rigid"
    assert record["command"] == ["play.py", "--run", "walk", "--steps", "1", "--set", "control.k3=5", "--json",
                                 str(path)]


@pytest.mark.slow
def test_a_set_changes_the_sweep_and_the_report_records_it(tmp_path):
    """omega_n = 30 instead of 20: other maximum pushes, still in the paper's order; the report says so.

    About 15 s with 2 workers: the four-strategy sweep at omega_n = 30, and 'none' at the default.
    """
    stiff, default = tmp_path / "stiff.json", tmp_path / "default.json"
    out = run("push_sweep.py", "--set", "control.omega_n=30", "--workers", "2", "--json", str(stiff))
    assert out.returncode == 0, out.stderr
    out = run("push_sweep.py", "--strategies", "none", "--json", str(default))
    assert out.returncode == 0, out.stderr
    r30, r20 = (json.loads(p.read_text()) for p in (stiff, default))
    m = r30["max_push_N"]
    print(f"max push at omega_n = 30: {m}; 'none' at 20: {r20['max_push_N']['none']}")
    assert m["none"] < m["p1"] < m["p2"] < m["both"]  # the paper's order holds with another omega_n
    assert m["none"] != r20["max_push_N"]["none"]  # ... and the setting changed the result
    p30, p20 = r30["provenance"], r20["provenance"]
    assert p30["config"]["control"]["omega_n"] == 30.0 and p20["config"]["control"]["omega_n"] == 20.0
    assert [k for k, _, _ in diff(p20, p30) if k.startswith("config.")] == ["config.control.omega_n"]
    assert p30["robot"]["urdf_sha256"] == _sha(BIPED7_URDF) and p30["family"]["sha256"] == _sha(BIPED7_FAMILY)
    for name in ("pin", "proxsuite", "casadi", "numpy"):
        assert p30["versions"][name] == metadata.version(name)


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
