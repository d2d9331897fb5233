"""What a result was made with: settings, robot, family, engine, versions and commit.

``provenance(config, biped, family, engine)`` returns plain JSON data that every script's
``--json`` report carries under ``"provenance"``, that each family file records, and that each
figure holds in its PNG metadata (text key ``provenance``). Two results made a month apart can
then be compared setting by setting::

    python -m planar_biped.provenance diff a.json b.json            # what differs in how they were made
    python -m planar_biped.provenance diff a.json b.json --results  # ... and in what they found
    python -m planar_biped.provenance show figures/fig7_push600.png

``docs/comparing.md`` explains each entry.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from .config import Config
from .config_io import to_dict

#: Version of the layout below; a reader can tell an older record by it.
SCHEMA = 1
#: Distributions whose version is always recorded (the dynamics, the QP, the optimiser, the kernels).
PACKAGES = ("pin", "proxsuite", "casadi", "numpy", "numba")
#: Distributions recorded when their module is imported in this process (or named as the engine).
OPTIONAL_PACKAGES = ("mujoco", "distributed")
#: The package's directory, and where a checkout keeps it (the repository's root holds pyproject.toml).
_PACKAGE = Path(__file__).resolve().parent
_ROOT = _PACKAGE.parent
#: Seconds a git call may take before the commit is recorded as unknown.
GIT_TIMEOUT = 5.0


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def shown_path(path: str | Path) -> str:
    """A file's path as recorded: package data as ``planar_biped/...`` (the same on every machine), else as given."""
    resolved = Path(path).resolve()
    if resolved.is_relative_to(_PACKAGE):
        return str(Path(_PACKAGE.name) / resolved.relative_to(_PACKAGE))
    return str(path)


def versions(engine: str | None = None) -> dict[str, str | None]:
    """Python's version and each recorded distribution's (None: not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES + tuple(p for p in OPTIONAL_PACKAGES if p in sys.modules or p == engine):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _git(root: Path, *args: str) -> str | None:
    """Output of one read-only git command in ``root``, or None if git cannot answer."""
    # No shell; no optional locks (status must not write the index); no fsmonitor hook from
    # the repository's config (it would run a program); never prompt.
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0", GIT_TERMINAL_PROMPT="0")
    try:
        done = subprocess.run(["git", "-c", "core.fsmonitor=false", "-C", str(root), *args], capture_output=True,
                              text=True, timeout=GIT_TIMEOUT, env=env, check=False)
    except (OSError, subprocess.SubprocessError):  # no git executable, or it hung: the commit is unknown
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.cache
def git_state(root: Path = _ROOT) -> dict[str, Any] | None:
    """{"commit": sha, "dirty": bool} of the checkout at ``root`` (default: the one the package runs from).

    ``dirty`` is True when a tracked file differs from the commit (untracked files do not count).
    None when there is no checkout (installed from a wheel: no pyproject.toml beside the
    package; ``root`` not the top of a git repository) or no git to ask. Read once per process.
    """
    root = Path(root).resolve()
    if not (root / "pyproject.toml").is_file():
        return None
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != root:  # e.g. a virtualenv inside some other repository
        return None
    commit = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    if commit is None or status is None:
        return None
    return {"commit": commit, "dirty": bool(status)}


def provenance(config: Config | None, biped: Any = None, family: Any = None, engine: str | None = None, *,
               command: Sequence[str] | None = None) -> dict[str, Any]:
    """What a result was made with, as plain JSON data.

    Args:
        config: the resolved configuration (None: not applicable, e.g. a family file, whose
            gait and contact settings are stored beside it).
        biped: the robot (a ``model.Biped``): its name, URDF path and the URDF's SHA-256.
        family: the reference family: a ``reference.Family`` loaded from or saved to a file,
            or the file's path; its SHA-256 is recorded.
        engine: the physics engine's name (``experiments.closed_loop.PLANTS``).
        command: the command line that made the result.

    Returns:
        {"schema", "project", "git", "command", "config", "robot", "family", "engine", "versions"}.
    """
    import planar_biped

    robot = None
    if biped is not None:
        robot = {"name": biped.full.name, "urdf": shown_path(biped.urdf_path), "urdf_sha256": biped.urdf_hash()}
    return {
        "schema": SCHEMA,
        "project": {"name": "planar_biped", "version": planar_biped.__version__},
        "git": git_state(),
        "command": None if command is None else list(command),
        "config": None if config is None else to_dict(config),
        "robot": robot,
        "family": _family_record(family),
        "engine": engine,
        "versions": versions(engine),
    }


def _family_record(family: Any) -> dict[str, Any] | None:
    if family is None:
        return None
    path = family if isinstance(family, (str, Path)) else getattr(family, "path", None)
    record: dict[str, Any] = {"path": None if path is None else shown_path(path),
                              "sha256": None if path is None else file_sha256(path)}
    if not isinstance(family, (str, Path)):
        record.update(p1_star_m=family.p1_star, T_star_s=family.T_star)
    return record


def png_metadata(record: Mapping[str, Any]) -> dict[str, str]:
    """The ``metadata`` of ``matplotlib.savefig`` for a PNG that records ``record``."""
    return {"provenance": json.dumps(record)}


def stamp_png(path: str | Path, record: Mapping[str, Any]) -> None:
    """Record ``record`` in an existing PNG (written by something other than matplotlib, e.g. a screenshot)."""
    from PIL import Image, PngImagePlugin

    with Image.open(path) as image:
        text = dict(getattr(image, "text", {}))
        pixels = image.copy()
    info = PngImagePlugin.PngInfo()
    for key, value in {**text, **png_metadata(record)}.items():
        info.add_text(key, value)
    pixels.save(path, format="PNG", pnginfo=info)


def read(path: str | Path) -> dict[str, Any]:
    """The provenance recorded in a JSON report, a PNG figure or a family file (.npz).

    Raises:
        ValueError: the file records none.
        OSError: the file cannot be read.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".png":
        from PIL import Image

        with Image.open(path) as image:
            text = getattr(image, "text", {}).get("provenance")
        if text is None:
            raise ValueError(f"{path}: the PNG records no provenance")
        return json.loads(text)
    if suffix == ".npz":
        import numpy as np

        with np.load(path, allow_pickle=False) as z:
            if "provenance" not in z.files:
                raise ValueError(f"{path}: the family file predates provenance records")
            return json.loads(str(z["provenance"]))
    data = json.loads(path.read_text(encoding="utf-8"))
    if isinstance(data, dict) and isinstance(data.get("provenance"), dict):
        return data["provenance"]
    if isinstance(data, dict) and "schema" in data and "versions" in data:
        return data
    raise ValueError(f"{path}: no \"provenance\" entry")


def diff(a: Any, b: Any, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, value in a, value in b) for every entry that differs, e.g. ``config.control.omega_n``.

    Tables (dicts) and lists are compared entry by entry; an entry only one side has is
    ``<absent>`` on the other.
    """
    missing = "<absent>"
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        keys = [str(k) for k in a] + [str(k) for k in b if k not in a]
        pairs = [(k, a.get(k, missing), b.get(k, missing)) for k in keys]
    elif (isinstance(a, list) and isinstance(b, list) and len(a) == len(b)
          and any(isinstance(v, (Mapping, list)) for v in a + b)):
        pairs = [(str(i), x, y) for i, (x, y) in enumerate(zip(a, b, strict=True))]
    else:
        return [] if a == b else [(prefix, a, b)]
    out: list[tuple[str, Any, Any]] = []
    for key, x, y in pairs:
        out += diff(x, y, f"{prefix}.{key}" if prefix else key)
    return out


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m planar_biped.provenance", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    show = sub.add_parser("show", help="print the provenance a report, figure or family file records")
    show.add_argument("file", type=Path)
    compare = sub.add_parser("diff", help="what differs in how two results were made (exit status 1 if anything)")
    compare.add_argument("a", type=Path)
    compare.add_argument("b", type=Path)
    compare.add_argument("--results", action="store_true",
                         help="also compare the reports' results (every entry outside the provenance)")
    args = parser.parse_args(argv)
    try:
        if args.command == "show":
            print(json.dumps(read(args.file), indent=2))
            return 0
        rows = [("provenance." + k, x, y) for k, x, y in diff(read(args.a), read(args.b))]
        if args.results:
            reports = [json.loads(p.read_text(encoding="utf-8")) for p in (args.a, args.b)]
            results = [{k: v for k, v in r.items() if k != "provenance"} for r in reports]
            rows += diff(results[0], results[1])
    except (OSError, ValueError) as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    try:
        for key, x, y in rows:
            print(f"{key}: {json.dumps(x)} -> {json.dumps(y)}")
        if not rows:
            print("made the same way" + (", with the same results" if args.results else ""))
        sys.stdout.flush()
    except BrokenPipeError:  # piped into `head`: the reader has all it wants
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 1 if rows else 0


if __name__ == "__main__":
    sys.exit(_main())
