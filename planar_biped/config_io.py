"""Configurations to and from text: TOML files, ``section.field=value`` overrides, plain data.

Everything here works over the fields of ``config.Config`` and its sections, so a setting or a
section added to ``planar_biped/config.py`` is readable from a file, settable from the command
line and printed with no change here. Values are checked by the sections themselves
(``config.Section``); this module adds what only text can get wrong: unknown names (answered
with the closest valid one), malformed TOML, and a ``--set`` without ``=``.

A TOML file holds any subset of the sections and fields, e.g.::

    [control]
    omega_n = 30.0

    [contact]
    mu = 0.5
    torque_limit = "none"   # an optional setting left unset

The defaults come from ``config.DEFAULT``; a file replaces some of them, then each
``--set section.field=value`` replaces one more, in order.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from .config import DEFAULT, Config, Section, describe, type_hints
from .errors import ConfigError


def sections(config: Config = DEFAULT) -> dict[str, Section]:
    """The sections of ``config`` by their command-line name (``contact``, ``gait``, ...)."""
    return {f.name: getattr(config, f.name) for f in fields(config)}


def setting_names(config: Config = DEFAULT) -> list[str]:
    """Every setting as ``section.field``, in declaration order."""
    return [f"{name}.{f.name}" for name, section in sections(config).items() for f in fields(section)]


def to_dict(config: Config) -> dict[str, dict[str, Any]]:
    """``config`` as plain JSON data: {section: {field: value}} (tuples as lists, None as null)."""
    return {name: {f.name: _plain(getattr(section, f.name)) for f in fields(section)}
            for name, section in sections(config).items()}


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def _closest(name: str, candidates: Iterable[str]) -> str:
    """'; did you mean X?' with the candidate closest to ``name`` (difflib), or ''."""
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.0)
    return f"; did you mean {match[0]}?" if match else ""


def _unknown_section(name: str, config: Config) -> ConfigError:
    settings = [key for key in setting_names(config) if key.split(".", 1)[1] == name]
    hint = (f"; did you mean {' or '.join(settings)} (under [{settings[0].split('.')[0]}] in TOML)?" if settings
            else _closest(name, sections(config)))
    return ConfigError(f"unknown section {name!r}{hint} (sections: {', '.join(sections(config))})")


def _unknown_field(section: str, name: str, config: Config) -> ConfigError:
    owner = sections(config)[section]
    elsewhere = [key for key in setting_names(config) if key.split(".", 1)[1] == name]
    hint = (f"; did you mean {' or '.join(elsewhere)}?" if elsewhere
            else _closest(name, [f.name for f in fields(owner)]).replace("mean ", f"mean {section}."))
    return ConfigError(f"unknown setting {section}.{name}{hint}")


def from_mapping(data: Mapping[str, Any], base: Config = DEFAULT) -> Config:
    """``base`` with the values of ``data`` ({section: {field: value}}, any subset) replaced.

    Raises:
        ConfigError: an unknown section or field (naming the closest valid one), a section
            that is not a table, a value of the wrong type or out of range.
    """
    known = sections(base)
    changed: dict[str, Any] = {}
    for name, values in data.items():
        if name not in known:
            raise _unknown_section(name, base)
        if not isinstance(values, Mapping):
            raise ConfigError(f"{name} must be a table of settings ([{name}] in TOML), got {values!r}")
        names = {f.name for f in fields(known[name])}
        for key in values:
            if key not in names:
                raise _unknown_field(name, key, base)
        changed[name] = replace(known[name], **values)  # validated by Section
    return replace(base, **changed)


def load_toml(path: str | Path, base: Config = DEFAULT) -> Config:
    """``base`` with the settings of the TOML file ``path`` replaced.

    Raises:
        ConfigError: one line naming the file and what is wrong with it (unreadable, not
            UTF-8, not valid TOML, an unknown or invalid setting).
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    try:
        return from_mapping(data, base)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (``30``, ``0.5``, ``true``, ``[0.3, 0.6]``, ``"x"``), else the bare text."""
    try:
        parsed = tomllib.loads(f"value = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["value"] if parsed.keys() == {"value"} else text


def apply_assignment(config: Config, assignment: str) -> Config:
    """``config`` with one ``section.field=value`` applied.

    Raises:
        ConfigError: the text is not ``section.field=value``, names an unknown setting
            (with the closest valid one), or gives an invalid value.
    """
    key, sep, text = assignment.partition("=")
    section, dot, name = key.strip().partition(".")
    try:
        if key.strip() in setting_names(config) and not sep:
            value = toml_value(_plain(getattr(sections(config)[section], name)))
            raise ConfigError(f"expected section.field=value, e.g. {key.strip()}={value}")
        if not sep or not dot or not section or not name:
            guess = _closest(key.strip(), setting_names(config))
            raise ConfigError(f"expected section.field=value{guess}")
        if section not in sections(config):
            raise _unknown_section(section, config)
        return from_mapping({section: {name: parse_value(text.strip())}}, config)
    except ConfigError as exc:
        raise ConfigError(f"--set {assignment}: {exc}") from None


def resolve(path: str | Path | None = None, assignments: Iterable[str] = (), base: Config = DEFAULT) -> Config:
    """The configuration of a command line: ``base``, then the file ``path``, then each assignment in order.

    Raises:
        ConfigError: from ``load_toml`` or ``apply_assignment``.
    """
    config = base if path is None else load_toml(path, base)
    for assignment in assignments:
        config = apply_assignment(config, assignment)
    return config


def differences(a: Config, b: Config) -> list[tuple[str, Any, Any]]:
    """(``section.field``, value in a, value in b) for every setting that differs."""
    da, db = to_dict(a), to_dict(b)
    return [(f"{s}.{k}", da[s][k], db[s][k]) for s in da for k in da[s] if da[s][k] != db[s][k]]


def assignments_for(config: Config, base: Config = DEFAULT) -> list[str]:
    """The ``--set`` options that turn ``base`` into ``config``, e.g. ``['control.omega_n=30.0']``."""
    return [f"{key}={toml_value(value)}" for key, _, value in differences(base, config)]


def toml_value(value: Any) -> str:
    """One value in TOML syntax (None as ``"none"``, which the configuration reads back as None)."""
    if value is None:
        return '"none"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON's escapes are a subset of TOML's basic strings'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def to_toml(config: Config) -> str:
    """The whole configuration as a TOML file ``load_toml`` reads back to an equal ``Config``.

    Each value carries a comment saying what it accepts (type, range, unit).
    """
    lines = ["# planar_biped configuration: every setting, the defaults included (planar_biped/config.py).",
             "# Use it with --config FILE.toml; a file may hold any subset of the sections and fields."]
    for name, section in sections(config).items():
        doc = (type(section).__doc__ or "").strip().splitlines()
        lines += ["", f"[{name}]"] + ([f"# {doc[0]}"] if doc else [])
        hints = type_hints(type(section))
        for f in fields(section):
            lines.append(f"{f.name} = {toml_value(getattr(section, f.name))}  # {describe(hints[f.name], f.metadata)}")
    return "\n".join(lines) + "\n"
