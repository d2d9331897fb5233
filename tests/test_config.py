"""The configuration: typed ranges checked on construction, TOML and --set, and provenance records."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import shutil
import subprocess
import sys
import typing
from dataclasses import dataclass, field, fields
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from planar_biped import config_io
from planar_biped.config import (
    DEFAULT,
    Config,
    ContactConfig,
    ControlConfig,
    GaitConfig,
    PushProtocol,
    Section,
    setting,
    type_hints,
)
from planar_biped.errors import ConfigError
from planar_biped.provenance import diff, git_state, provenance, read
from planar_biped.reference.storage import load_family, save_family
from planar_biped.robots import BIPED7_FAMILY, BIPED7_URDF

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup():
    from planar_biped.experiments import load_setup

    return load_setup()


def _all_fields():
    for section in fields(Config):
        cls = type_hints(Config)[section.name]
        for f in fields(cls):
            yield section.name, cls, f, type_hints(cls)[f.name]


def _numeric(hint) -> bool:
    """float, int, tuples of them, optionally | None."""
    args = [a for a in typing.get_args(hint) if a is not type(None) and a is not Ellipsis] or [hint]
    return all(a in (float, int) or _numeric(a) for a in args) if typing.get_args(hint) else hint in (float, int)


def _attribute_docs(cls) -> dict[str, str]:
    """The ``Attributes:`` entries of a Google-style class docstring, by name."""
    doc = (cls.__doc__ or "").split("Attributes:", 1)[-1]
    entries: dict[str, str] = {}
    name = None
    for line in doc.splitlines():
        m = re.match(r"^ {8}(\w+): (.*)", line)
        if m:
            name = m.group(1)
            entries[name] = m.group(2)
        elif name and line.startswith(" " * 12):
            entries[name] += " " + line.strip()
    return entries


@pytest.mark.parametrize("key, cls, f, hint", list(_all_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_setting_has_its_unit_range_and_documentation(key, cls, f, hint):
    """Declared with ``setting`` (unit, bounds), and documented in the section's docstring with that unit."""
    assert "unit" in f.metadata, f"{cls.__name__}.{f.name} is not declared with config.setting"
    docs = _attribute_docs(cls)
    assert f.name in docs, f"{cls.__name__}'s docstring does not document {f.name}"
    if _numeric(hint):
        unit = f.metadata["unit"]
        assert unit, f"{cls.__name__}.{f.name} has no unit"
        assert f"[{unit}]" in docs[f.name], (f.name, unit, docs[f.name])


def _outside(meta) -> list[float]:
    """Numbers just outside a field's bounds."""
    out = []
    for bound, step in (("ge", -1e-6), ("gt", 0.0), ("le", 1e-6), ("lt", 0.0)):
        if meta.get(bound) is not None:
            out.append(meta[bound] + step)
    return out


@pytest.mark.parametrize("key, cls, f, hint", list(_all_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_bad_values_are_one_line_errors_with_unit_and_range(key, cls, f, hint):
    """Out of range or of the wrong type: ConfigError from Python, naming section.field, the unit and the range."""
    default = getattr(cls(), f.name)
    bad = [] if not _numeric(hint) else [
        (tuple(v for _ in default) if isinstance(default, tuple) else v) for v in _outside(f.metadata)]
    bad.append({"a": "table"})  # the wrong type for every kind of setting
    for value in bad:
        with pytest.raises(ConfigError) as info:
            cls(**{f.name: value})
        message = str(info.value)
        assert "\n" not in message and message.startswith(f"{key}.{f.name} must be ")
        unit = f.metadata["unit"]
        if unit and unit != "-":
            assert f"[{unit}]" in message
        if isinstance(value, float) and not isinstance(default, tuple):
            bound = [b for b in ("ge", "gt", "le", "lt") if f.metadata.get(b) is not None]
            assert any(f"{f.metadata[b]:g}" in message for b in bound), message


def test_normalised_on_construction():
    """Integers become floats, lists tuples: configurations stay hashable (load_setup caches by them)."""
    c = ControlConfig(omega_n=30, p1_domain=[0.3, 0.6])
    assert type(c.omega_n) is float and c.omega_n == 30.0
    assert c.p1_domain == (0.3, 0.6) and isinstance(c.p1_domain, tuple)
    assert hash(Config(control=c)) == hash(Config(control=ControlConfig(omega_n=30.0, p1_domain=(0.3, 0.6))))
    assert GaitConfig(n_nodes=np.int64(12)).n_nodes == 12
    with pytest.raises(ConfigError, match=r"control.p1_domain must be a list of 2 numbers \[m\], each > 0, increasing"):
        ControlConfig(p1_domain=(0.6, 0.3))
    with pytest.raises(ConfigError, match="gait.step_lengths must be a list of at least 4 numbers"):
        GaitConfig(step_lengths=(0.3, 0.4))
    with pytest.raises(ConfigError, match="Config.control must be a ControlConfig"):
        Config(control=PushProtocol())  # type: ignore[arg-type]


def test_toml_round_trip(tmp_path):
    """--print-config's TOML reads back to an equal configuration, optional settings and tuples included."""
    changed = dataclasses.replace(DEFAULT, contact=ContactConfig(mu=0.5, torque_limit=120.0),
                                  gait=GaitConfig(step_lengths=(0.3, 0.4, 0.5, 0.6), touchdown_speed_cap=0.5),
                                  control=ControlConfig(zoh_midpoint=False, omega_n=31.25))
    for config in (DEFAULT, changed):
        path = tmp_path / "c.toml"
        path.write_text(config_io.to_toml(config))
        assert config_io.load_toml(path) == config
    assert 'torque_limit = "none"' in config_io.to_toml(DEFAULT)


def test_file_then_sets_in_order(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[control]\nomega_n = 25\nk1 = 50.0\n\n[contact]\ntorque_limit = 100\n")
    config = config_io.resolve(path, ["control.omega_n=30", "control.zoh_midpoint=false", "gait.step_lengths=[0.3,"
                                      " 0.4, 0.5, 0.6]", "control.omega_n=35", "contact.torque_limit=none"])
    assert config.control.omega_n == 35.0 and config.control.k1 == 50.0 and config.control.zoh_midpoint is False
    assert config.gait.step_lengths == (0.3, 0.4, 0.5, 0.6) and config.contact.torque_limit is None
    # Everything else keeps its default.
    assert config.push == DEFAULT.push and config.sim == DEFAULT.sim and config.control.k2 == DEFAULT.control.k2
    assert config_io.assignments_for(config_io.resolve(None, ["control.omega_n=30"])) == ["control.omega_n=30.0"]


@pytest.mark.parametrize("assignment, message", [
    ("control.omgea_n=30", "unknown setting control.omgea_n; did you mean control.omega_n?"),
    ("contol.omega_n=30", "unknown section 'contol'; did you mean control?"),
    ("push.omega_n=30", "unknown setting push.omega_n; did you mean control.omega_n?"),
    ("omega_n=30", "expected section.field=value; did you mean control.omega_n?"),
    ("control.omega_n", "expected section.field=value, e.g. control.omega_n=20.0"),
    ("control.omega_n=fast", "control.omega_n must be a number > 0 [rad/s], got 'fast'"),
    ("control.omega_n=-1", "control.omega_n must be a number > 0 [rad/s], got -1"),
    ("push.phase=1", "push.phase must be a number in [0, 1), got 1"),
    ("gait.n_nodes=3.5", "gait.n_nodes must be an integer >= 3, got 3.5"),
    ("control.zoh_midpoint=1", "control.zoh_midpoint must be true or false, got 1"),
])
def test_set_errors_name_the_setting_or_the_closest_one(assignment, message):
    with pytest.raises(ConfigError) as info:
        config_io.resolve(None, [assignment])
    assert str(info.value).startswith(f"--set {assignment}: {message}") and "\n" not in str(info.value)


@pytest.mark.parametrize("text, message", [
    ("[control]\nomega_n = \n", "not valid TOML: Invalid value (at line 2, column 11)"),
    ("[control\nomega_n = 3\n", "not valid TOML"),
    ("omega_n = 3\n", "unknown section 'omega_n'; did you mean control.omega_n (under [control] in TOML)?"),
    ("control = 3\n", "control must be a table of settings ([control] in TOML), got 3"),
    ("[control]\nomega = 3\n", "unknown setting control.omega; did you mean control.omega_n?"),
    ("[sim]\ndt = 0\n", "sim.dt must be a number > 0 [s], got 0"),
])
def test_file_errors_name_the_file(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        config_io.load_toml(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)
    assert "\n" not in str(info.value)


@dataclass(frozen=True)
class Extra(Section):
    """A section another branch might add.

    Attributes:
        gain: Some gain [N/m].
        mode: A choice.
    """

    gain: float = setting(1.0, "N/m", gt=0.0)
    mode: typing.Literal["a", "b"] = setting("a")


@dataclass(frozen=True)
class Larger(Config):
    """Config with one more section."""

    extra: Extra = field(default_factory=Extra)


def test_a_new_section_needs_no_change_to_the_machinery(tmp_path):
    """A section declared like the others is read, set, validated and printed as they are."""
    base = Larger()
    config = config_io.resolve(None, ["extra.gain=2", "extra.mode=b"], base=base)
    assert config.extra == Extra(gain=2.0, mode="b")  # type: ignore[attr-defined]
    (tmp_path / "c.toml").write_text(config_io.to_toml(config))
    assert config_io.load_toml(tmp_path / "c.toml", base=base) == config
    with pytest.raises(ConfigError, match=r"gain must be a number > 0 \[N/m\], got -2"):
        config_io.resolve(None, ["extra.gain=-2"], base=base)
    with pytest.raises(ConfigError, match="mode must be one of 'a', 'b', got 'c'"):
        config_io.resolve(None, ["extra.mode=c"], base=base)
    with pytest.raises(ConfigError, match="did you mean extra.gain"):
        config_io.resolve(None, ["extra.gian=1"], base=base)


# -- provenance ---------------------------------------------------------------------------------
def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_provenance_records_settings_hashes_versions(setup):
    biped, family = setup
    config = config_io.resolve(None, ["control.omega_n=30"])
    record = json.loads(json.dumps(provenance(config, biped, family, "rigid", command=["x.py", "--set", "a"])))
    assert record["config"]["control"]["omega_n"] == 30.0 and record["config"]["gait"]["speed"] == DEFAULT.gait.speed
    assert record["robot"] == {"name": "biped7", "urdf": "planar_biped/robots/biped7.urdf",
                               "urdf_sha256": _sha(BIPED7_URDF)}
    assert record["family"]["sha256"] == _sha(BIPED7_FAMILY) and record["family"]["p1_star_m"] == family.p1_star
    assert record["engine"] == "rigid" and record["command"] == ["x.py", "--set", "a"]
    for name in ("pin", "proxsuite", "casadi", "numpy"):
        assert record["versions"][name] == metadata.version(name)
    assert record["project"]["version"] == __import__("planar_biped").__version__


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(), reason="not a git checkout")
def test_provenance_records_the_commit():
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    state = git_state(REPO)
    assert state is not None and state["commit"] == head and isinstance(state["dirty"], bool)


def test_no_checkout_or_no_git_is_none(tmp_path, monkeypatch):
    assert git_state(tmp_path) is None  # no pyproject.toml: an installed package
    git_state.cache_clear()
    (tmp_path / "pyproject.toml").write_text("")
    assert git_state(tmp_path) is None  # not a repository
    git_state.cache_clear()
    monkeypatch.setenv("PATH", str(tmp_path))  # no git executable at all
    assert git_state(REPO) is None
    git_state.cache_clear()


def test_family_files_record_provenance_and_old_ones_still_load(setup, tmp_path):
    biped, family = setup
    record = provenance(DEFAULT, biped, engine=None, command=["optimize_gaits.py"])
    path = save_family(family, tmp_path / "f.npz", record)
    assert family.path == BIPED7_FAMILY  # saving a copy does not change where the family came from
    loaded = load_family(path, biped)
    assert loaded.provenance == json.loads(json.dumps(record)) and loaded.path == path
    assert read(path) == loaded.provenance
    # A file written before families recorded provenance: the same arrays without that entry.
    with np.load(path) as z:
        old = {k: z[k] for k in z.files if k != "provenance"}
    np.savez(tmp_path / "old.npz", **old)
    before = load_family(tmp_path / "old.npz", biped)
    assert before.provenance is None
    np.testing.assert_array_equal(before.coefficients, loaded.coefficients)


def test_diff_names_what_differs(tmp_path):
    base = provenance(DEFAULT)
    other = provenance(config_io.resolve(None, ["control.omega_n=30"]))
    assert diff(base, base) == []
    assert diff(base, other) == [("config.control.omega_n", 20.0, 30.0)]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"max_push_N": {"none": 92.0}, "provenance": base}))
    b.write_text(json.dumps({"max_push_N": {"none": 73.0}, "provenance": other}))
    tool = [sys.executable, "-m", "planar_biped.provenance", "diff"]
    out = subprocess.run([*tool, str(a), str(b), "--results"], capture_output=True, text=True)
    assert out.returncode == 1
    assert out.stdout.splitlines() == ["provenance.config.control.omega_n: 20.0 -> 30.0",
                                       "max_push_N.none: 92.0 -> 73.0"]
    same = subprocess.run([*tool, str(a), str(a)], capture_output=True, text=True)
    assert same.returncode == 0 and "made the same way" in same.stdout
    missing = subprocess.run([*tool, str(a), str(tmp_path / "nope.json")], capture_output=True, text=True)
    assert missing.returncode == 2 and "nope.json" in missing.stderr and "Traceback" not in missing.stderr
