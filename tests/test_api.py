"""The public API and its seams: re-exports, the Plant and controller seams, any pushes, layering."""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import planar_biped
from planar_biped import (
    AdaptiveController,
    Push,
    QPStatus,
    RigidPlant,
    TickInfo,
    load_setup,
    push_run,
    pushes_run,
    steady_walk,
)
from planar_biped.config import DEFAULT
from planar_biped.errors import ParameterError

PACKAGE = Path(planar_biped.__file__).resolve().parent
ROOT = PACKAGE.parent


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def test_every_public_name_resolves():
    for name in planar_biped.__all__:
        assert getattr(planar_biped, name) is not None, name
    assert sorted(planar_biped.__all__) == sorted(set(planar_biped.__all__))
    with pytest.raises(AttributeError):
        planar_biped.no_such_name  # noqa: B018


def test_playback_and_simulation_do_not_import_casadi():
    code = ("import sys, planar_biped.viz.playback, planar_biped.experiments; "
            "assert 'casadi' not in sys.modules, 'casadi imported'")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def _modules():
    return sorted(PACKAGE.rglob("*.py"))


#: A NamedTuple's public methods, underscored so as not to clash with its fields.
NAMEDTUPLE_API = ("_asdict", "_fields", "_replace", "_make")


def test_no_module_uses_another_modules_private_names():
    """``from .x import _name`` and ``obj._name`` on anything but self/cls are forbidden."""
    offences = []
    for path in _modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                offences += [f"{path.name}: imports {a.name}" for a in node.names if a.name.startswith("_")]
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and node.attr not in NAMEDTUPLE_API
                    and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
                offences.append(f"{path.name}:{node.lineno}: .{node.attr}")
    assert not offences, offences


def test_data_flows_one_way():
    """Model -> reference -> control -> sim -> experiments -> viz: no module imports a later layer."""
    order = ["model", "reference", "control", "sim", "experiments", "viz"]
    offences = []
    for layer, name in enumerate(order):
        for path in (PACKAGE / name).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and node.level == 2 and node.module:
                    target = node.module.split(".")[0]
                    if target in order and order.index(target) > layer:
                        offences.append(f"{name}/{path.name} imports {target}")
    assert not offences, offences


def test_package_data_ships_inside_the_package():
    from planar_biped.robots import BIPED7_FAMILY, BIPED7_URDF, BUILTIN_ROBOTS, resource

    described = [resource(f"{name}{suffix}") for name in BUILTIN_ROBOTS for suffix in (".toml", "_family.npz")]
    for path in (BIPED7_URDF, BIPED7_FAMILY, *described):
        assert path.is_file() and PACKAGE in path.resolve().parents


class CountingPlant:
    """A plant of our own: the built-in one behind the Plant protocol, counting its steps."""

    def __init__(self, biped):
        self.inner = RigidPlant(biped, DEFAULT.sim)
        self.dt = self.inner.dt
        self.steps = 0

    def reset(self, state, pushes=()):
        self.inner.reset(state, pushes)

    def step(self, u, t_end):
        self.steps += 1
        return self.inner.step(u, t_end)


def test_a_plant_of_ones_own_runs_the_protocol_unchanged(setup):
    biped, family = setup
    plant = CountingPlant(biped)
    ours = push_run(600.0, "both", biped=biped, family=family, plant=plant)
    builtin = push_run(600.0, "both", biped=biped, family=family)
    assert plant.steps == len(ours.log.t) > 1000
    assert ours.recovered and ours.reason == builtin.reason
    np.testing.assert_array_equal(ours.log.q1, builtin.log.q1)


def test_a_controller_of_ones_own_through_the_factory(setup):
    """A controller that holds the adaptive one's torques scaled by 1 + eps is a different controller."""
    biped, family = setup
    made = []

    class Scaled(AdaptiveController):
        def torque(self, t, state):
            return 1.001 * super().torque(t, state)

    def factory(biped, family, strategy, config):
        made.append(Scaled(biped, family, strategy, config.control, config.sim.dt))
        return made[-1]

    walk = steady_walk(3, "both", biped=biped, family=family, controller_factory=factory)
    reference = steady_walk(3, "both", biped=biped, family=family)
    assert len(made) == 1 and len(walk.touchdown_states) == 3
    assert not np.array_equal(walk.log.u, reference.log.u)
    assert set(walk.log.controller) == set(TickInfo._fields)


def test_tick_info_and_qp_status_are_logged_by_name(setup):
    biped, family = setup
    res = push_run(600.0, "both", biped=biped, family=family)
    c = res.log.controller
    assert c["p"].shape == (len(res.log.t), 2) and c["commanded"].shape == (len(res.log.t), 8)
    assert set(np.unique(c["qp_status"])) <= {int(s) for s in QPStatus}
    assert np.all(c["qp_status"] == QPStatus.SOLVED)  # recovered: never relaxed, always a QP


def test_push_at_any_angle_and_several_pushes(setup):
    biped, family = setup
    T = family.T_star
    start = (DEFAULT.push.step - 1 + DEFAULT.push.phase) * T
    by_name = push_run(300.0, "both", "backward", biped=biped, family=family)
    by_angle = push_run(300.0, "both", 180.0, biped=biped, family=family)
    np.testing.assert_array_equal(by_name.log.q1, by_angle.log.q1)
    up = push_run(300.0, "both", 90.0, biped=biped, family=family)
    acting = np.linalg.norm(up.log.push, axis=1) > 0
    np.testing.assert_allclose(up.log.push[acting], [[0.0, 300.0]] * int(acting.sum()), atol=1e-12)
    # A row logs the force acting at its start time.
    assert np.all((up.log.t[acting] >= start) & (up.log.t[acting] < start + DEFAULT.push.duration))
    pushes = [Push(200.0, start, 0.025), Push.at_angle(200.0, start + 2 * T, 0.05, 200.0)]
    two = pushes_run(pushes, "both", biped=biped, family=family)
    assert two.pushes == tuple(pushes)
    t_pushed = two.log.t[np.linalg.norm(two.log.push, axis=1) > 0]
    assert t_pushed.min() >= start - 1e-12 and t_pushed.max() >= start + 2 * T
    # The run is judged after the *last* push: touchdowns before its end do not count.
    after_last = [e.t for e in two.log.touchdowns() if e.t > pushes[1].end]
    assert two.steps_after_push == len(after_last)


@pytest.mark.parametrize("bad", [(1.0, 1.0), (0.0, 0.0), (np.nan, 1.0)])
def test_push_direction_must_be_a_unit_vector(bad):
    with pytest.raises(ParameterError, match="unit"):
        Push(100.0, 0.0, 0.01, bad)


def test_pushes_run_rejects_no_push(setup):
    biped, family = setup
    with pytest.raises(ParameterError, match="at least one"):
        pushes_run([], "both", biped=biped, family=family)
    with pytest.raises(ParameterError, match="direction"):
        push_run(100.0, "both", "sideways", biped=biped, family=family)
    with pytest.raises(ParameterError, match="finite"):
        push_run(100.0, "both", float("nan"), biped=biped, family=family)


def test_the_readme_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / ".ci" / "readme_example.py"), str(ROOT / "README.md")],
                         capture_output=True, text=True, timeout=300, cwd="/")
    assert out.returncode == 0, out.stderr
    assert "two pushes: recovered" in out.stdout


def test_configurations_are_values():
    """Config objects are frozen, hashable values: load_setup caches on them, workers receive copies."""
    cfg = replace(DEFAULT, control=replace(DEFAULT.control, omega_n=30.0))
    assert hash(cfg) != hash(DEFAULT) and cfg != DEFAULT
    with pytest.raises(AttributeError):
        cfg.control.omega_n = 10.0  # type: ignore[misc]


@pytest.mark.parametrize("force, strategy, direction", [(600.0, "both", "forward"), (92.0, "none", "forward"),
                                                        (300.0, "p2", 150.0), (1431.0, "both", "forward")])
def test_resuming_the_saved_walk_is_exactly_a_run_from_rest(setup, force, strategy, direction):
    """Sweeps resume every trial from one saved walk: the run after it must be bitwise the same."""
    from planar_biped.experiments.closed_loop import walk_until
    from planar_biped.experiments.push import protocol_push

    biped, family = setup
    t_push = protocol_push(force, family.T_star, direction).start
    start = walk_until(biped, family, strategy, DEFAULT, t_push)
    assert start.t <= t_push < start.t + DEFAULT.sim.dt
    full = push_run(force, strategy, direction, biped=biped, family=family)
    resumed = push_run(force, strategy, direction, biped=biped, family=family, start=start)
    i0 = int(np.searchsorted(full.log.t, start.t))
    assert resumed.log.t[0] == full.log.t[i0] == start.t
    np.testing.assert_array_equal(resumed.log.q1, full.log.q1[i0:])
    np.testing.assert_array_equal(resumed.log.controller["p"], full.log.controller["p"][i0:])
    assert (resumed.recovered, resumed.reason, resumed.steps_after_push) == (full.recovered, full.reason,
                                                                             full.steps_after_push)
    assert resumed.physical_violation == full.physical_violation


def test_a_controller_that_used_proxsuite_continues_exactly_after_a_restore(setup):
    """ProxSuite's warm start cannot be copied; the QP replays what reached it into fresh solvers instead."""
    biped, family = setup
    rng = np.random.default_rng(3)
    ctrl = AdaptiveController(biped, family, "both")
    n_in = ctrl.qp.n_in
    problems = []
    for k in range(80):
        C = rng.normal(size=(n_in, 2))
        inside = rng.normal(size=2)  # feasible problems (ProxSuite solves them) and infeasible ones (relaxed)
        d = C @ inside + rng.uniform(0.1, 1.0, n_in) if k % 2 else rng.normal(size=n_in) - 0.5
        problems.append((inside + rng.normal(size=2) * 3.0, C, d))
    first = [ctrl.qp.solve(*p) for p in problems[:40]]
    assert not ctrl.qp.pristine and {r.status for r in first} == {QPStatus.SOLVED, QPStatus.RELAXED}
    twin = AdaptiveController(biped, family, "both")
    twin.restore(ctrl.snapshot())
    for p in problems[40:]:
        a, b = ctrl.qp.solve(*p), twin.qp.solve(*p)
        assert a.status == b.status
        np.testing.assert_array_equal(a.x, b.x)
