"""What every command-line script shares: parsing, one-line errors, output paths, settings, JSON.

Every script takes the configuration options of ``add_config_options``: ``--config FILE.toml``,
``--set section.field=value`` (repeatable, applied after the file) and ``--print-config``;
the parser resolves them into ``args.config`` (a ``config.Config``) and checks, before any
work, that the reference family was made for those settings. ``write_json`` adds to each
report the ``provenance`` of ``report_provenance``.

Scripts import this module first: on import it limits BLAS to one thread per process
(unless the environment already says otherwise). Every matrix of the control loop is tiny,
and BLAS threads only make the worker processes of a sweep fight over the cores; the
setting must be made before numpy is imported, which is why it lives here and why
``import planar_biped`` itself imports nothing heavy.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import TYPE_CHECKING, Any, NoReturn  # noqa: E402

from . import config_io  # noqa: E402
from .errors import ConfigError, FamilyError, FamilySettingsError, PlanarBipedError, RobotModelError  # noqa: E402
from .robots import BUILTIN_ROBOTS  # noqa: E402

if TYPE_CHECKING:
    from .config import Config
    from .model.biped import Biped
    from .reference.family import Family

#: The adaptation strategies, as the scripts accept them (``control.STRATEGIES``).
STRATEGIES = ("none", "p1", "p2", "both")
#: The robots shipped with the package, as ``--robot`` accepts them.
ROBOTS = BUILTIN_ROBOTS
#: The engine a script runs when it has no ``--engine`` (``experiments.closed_loop.PLANTS``).
BUILTIN_ENGINE = "rigid"
#: The physics engines, as the scripts accept them (``experiments.PLANTS``).
ENGINES = ("rigid", "mujoco")
#: The push verdicts, as the scripts accept them (``experiments.VERDICTS``).
VERDICTS = ("commanded", "physical")

#: Which reference family a script will load, given its parsed arguments (None: none).
FamilyOf = Callable[[argparse.Namespace], "str | Path | None"]


def script_family(args: argparse.Namespace) -> Path:
    """The family a script loads: its ``--family`` if it has one, else its robot's (``RobotSpec.family_path``)."""
    given = getattr(args, "family", None)
    if given:
        return Path(given)
    from .model.spec import load_spec

    return load_spec(getattr(args, "robot", "biped7")).family_path


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump): ``prog: error: ... (see --help)``, exit status 2.

    With ``add_config_options``, ``parse_args`` also resolves the configuration into
    ``args.config`` and checks the reference family against it (see ``resolve_config``).
    """

    def __init__(self, *args: Any, **kwargs: Any):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)
        self.family_of: FamilyOf | None = None
        self.takes_config = False
        #: The command line as parsed (for the provenance of the results).
        self.command: list[str] = [self.prog]

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")

    def parse_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                   namespace: argparse.Namespace | None = None) -> argparse.Namespace:
        """``argparse.ArgumentParser.parse_args``, then ``resolve_config`` if the parser takes the config options."""
        self.command = [self.prog, *(sys.argv[1:] if args is None else args)]
        parsed = super().parse_args(args, namespace)
        if self.takes_config:
            parsed.config = self.resolve_config(parsed)
        return parsed

    def resolve_config(self, args: argparse.Namespace) -> Config:
        """The configuration: the robot's defaults, then ``--config``, then ``--set``; checks the family.

        The robot's defaults are ``Config``'s scaled to its size (``Biped.configure``; biped7's
        are ``config.DEFAULT``). ``--print-config`` prints the result and exits. Every problem
        is one line and exit status 2, before any work: an unknown robot, an unknown setting, a
        wrong value, a malformed file, or a reference family made for other gait or contact
        settings (with the ``optimize_gaits.py`` command that makes one for these).
        """
        robot = getattr(args, "robot", "biped7")
        try:
            config = config_io.resolve(args.config_file, args.settings, base=robot_defaults(robot))
        except (ConfigError, RobotModelError) as exc:
            self.error(str(exc))
        if args.print_config:
            sys.stdout.write(config_io.to_toml(config))
            self.exit(0)
        family = None if self.family_of is None else self.family_of(args)
        if family is not None:
            from .experiments import load_setup

            try:
                load_setup(robot=robot, family_path=str(family), config=config)
            except FamilySettingsError as exc:
                self.error(self._family_advice(args, exc))
            except (FamilyError, RobotModelError) as exc:
                self.error(str(exc))
        return config

    def _family_advice(self, args: argparse.Namespace, exc: FamilySettingsError) -> str:
        given = [f"{key} = {config_io.toml_value(was)}, not {config_io.toml_value(now)}"
                 for key, was, now in exc.differences]
        robot = getattr(args, "robot", "biped7")
        options = (["--robot", robot] if robot != "biped7" else []) + (
            ["--config", str(args.config_file)] if args.config_file is not None else []) + [
            part for assignment in args.settings for part in ("--set", assignment)]
        make = shlex.join(["python", "scripts/optimize_gaits.py", *options])
        where = (f"`{make} --out FAMILY.npz`, then pass --family FAMILY.npz" if "family" in vars(args)
                 else f"`{make}` (it rewrites the package's family file)")
        return (f"the reference family {exc.path} was made with {', '.join(given) or 'other settings'}; "
                f"make one for these settings first: {where}")


def number(kind: str, low: float, inclusive: bool = True, high: float | None = None) -> Callable[[str], float]:
    """An argparse ``type`` for a finite int or float >= (or >) ``low`` and, if given, <= ``high``."""
    def parse(text: str) -> float:
        try:
            value: float = int(text) if kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind == 'int' else 'a number'}, "
                                             f"got {text!r}") from None
        if not math.isfinite(value) or value < low or (value == low and not inclusive):
            raise argparse.ArgumentTypeError(f"must be {'>=' if inclusive else '>'} {low:g}, got {text!r}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high:g}, got {text!r}")
        return value
    return parse


def strategy_list(text: str) -> list[str]:
    """An argparse ``type``: a comma-separated subset of the strategies."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in names if s not in STRATEGIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown strategy {', '.join(bad) or text!r}: choose from "
                                         f"{', '.join(STRATEGIES)}")
    return names


def add_engine_options(parser: argparse.ArgumentParser, verdict: bool = False) -> None:
    """``--engine {rigid,mujoco}``, and with ``verdict`` ``--verdict {commanded,physical}`` (docs/engines.md)."""
    parser.add_argument("--engine", choices=ENGINES, default=ENGINES[0], metavar="{" + ",".join(ENGINES) + "}",
                        help="physics engine: the built-in rigid plant (the controller's own model, the foot glued "
                             "flat) or MuJoCo (a compliant floor, feet that can tip and slip)")
    if verdict:
        parser.add_argument("--verdict", choices=VERDICTS, default=VERDICTS[0],
                            metavar="{" + ",".join(VERDICTS) + "}",
                            help="push verdict: on what the controller commands (the paper's) or on what the "
                                 "simulated robot did (no fall; foot held, or on the rigid plant its wrench in (11))")


def _writable_dir(directory: Path, what: str) -> Path:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot create the directory {directory} for {what}: "
                                         f"{exc.strerror or exc}") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"directory {directory} for {what} is not writable")
    return directory


def output_file(text: str) -> Path:
    """An argparse ``type`` for a file to write: its directory exists (or is created) and is writable.

    Checked when the command line is parsed, so that a bad path fails before any work starts.
    """
    path = Path(text).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a directory, not a file")
    _writable_dir(path.resolve().parent, str(path))
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path} exists and is not writable")
    return path


def output_dir(text: str) -> Path:
    """An argparse ``type`` for a directory to write into: it exists (or is created) and is writable."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} exists and is not a directory")
    return _writable_dir(path, str(path))


def optional_output_dir(text: str) -> Path | None:
    """``output_dir``, or None for an empty string (an output the user switched off)."""
    return output_dir(text) if text else None


def add_config_options(parser: Parser, family: FamilyOf | None = script_family) -> None:
    """``--config FILE.toml``, ``--set section.field=value`` (repeatable) and ``--print-config``.

    ``parser.parse_args`` then returns the resolved configuration as ``args.config``
    (``config.DEFAULT``, then the file, then each ``--set`` in order) and checks it before any
    work starts.

    Args:
        parser: the script's parser.
        family: which reference family the script loads, from its parsed arguments (None:
            none for these arguments), so that it is checked against the gait and contact
            settings; None for a script that loads no family.
    """
    group = parser.add_argument_group("settings (every default is in planar_biped/config.py)")
    group.add_argument("--config", dest="config_file", type=Path, metavar="FILE.toml", default=None,
                       help="settings from a TOML file: any subset of the sections and fields, e.g. "
                            "[control] omega_n = 30")
    group.add_argument("--set", dest="settings", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                       help="change one setting, e.g. --set control.omega_n=30 (repeatable; after --config)")
    group.add_argument("--print-config", action="store_true",
                       help="print the resolved settings as TOML (a file --config reads back) and exit")
    parser.takes_config = True
    parser.family_of = family


def add_json_option(parser: argparse.ArgumentParser, what: str = "the results") -> None:
    """``--json PATH``: write ``what`` as JSON, with its provenance (the path checked before any work)."""
    parser.add_argument("--json", type=output_file, metavar="PATH", default=None,
                        help=f"write {what} as JSON, with what made them (settings, versions, hashes)")


def robot_reference(text: str) -> str:
    """An argparse ``type`` for ``--robot``: a built-in robot's name, or an existing description (.toml) or URDF."""
    if text in ROBOTS:
        return text
    path = Path(text).expanduser()
    if path.suffix not in (".toml", ".urdf"):
        raise argparse.ArgumentTypeError(f"unknown robot {text!r}: choose {', '.join(ROBOTS)}, or give a "
                                         "description PATH.toml (or a URDF with the project's names)")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"robot description {path} not found")
    return str(path)


def add_robot_option(parser: argparse.ArgumentParser) -> None:
    """``--robot {biped7,g1} | PATH.toml``: which robot to work on (checked at parse time)."""
    parser.add_argument("--robot", type=robot_reference, default="biped7",
                        metavar="{" + ",".join(ROBOTS) + "}|PATH.toml",
                        help="the robot: a built-in one, or a description file (see planar_biped/robots/g1.toml); "
                             "its settings follow from its leg length, its family file lies beside it")


@dataclass(frozen=True)
class RobotSetup:
    """What a script works on: the robot, its settings and where its reference family is.

    Attributes:
        robot: the ``--robot`` reference as given (a name or a path; picklable for workers).
        biped: the robot, built with ``config.contact``.
        config: ``Config``'s defaults scaled to the robot (``Biped.configure``), then any adjustment.
        family_path: its family file (``RobotSpec.family_path`` unless the script was given one).
    """

    robot: str
    biped: Biped
    config: Config
    family_path: Path

    def family(self) -> Family:
        """The robot's reference family, checked against its URDF, description and settings (cached)."""
        from .experiments.setup import load_setup

        return load_setup(self.robot, str(self.family_path), self.config)[1]


def robot_defaults(robot: str) -> Config:
    """``Config``'s defaults scaled to ``robot``'s size, with its description's own settings (cached)."""
    from .model.biped import Biped

    if robot not in _DEFAULTS:
        from .config import DEFAULT

        _DEFAULTS[robot] = Biped(robot).configure(DEFAULT)
    return _DEFAULTS[robot]


_DEFAULTS: dict[str, Config] = {}


def robot_setup(args: argparse.Namespace, family: Path | str | None = None) -> RobotSetup:
    """The robot of ``args.robot`` (``add_robot_option``), its settings and its family file.

    Args:
        args: the parsed command line; ``args.config`` (``add_config_options``) holds the
            resolved settings, else the robot's defaults are used.
        family: the family file, if the script was given one (default: the robot's own).

    Raises:
        RobotModelError: the description or URDF cannot be loaded.
    """
    from .experiments.setup import build_biped

    robot = getattr(args, "robot", "biped7")
    config = getattr(args, "config", None) or robot_defaults(robot)
    biped = build_biped(robot, config.contact)
    path = Path(family) if family else biped.spec.family_path
    return RobotSetup(robot, biped, config, path)


def report_provenance(parser: Parser, args: argparse.Namespace, biped: Any = None, family: Any = None,
                      engine: str | None = None, simulates: bool = True) -> dict[str, Any]:
    """The provenance of a script's results (``provenance.provenance``) with its command line.

    Args:
        parser: the script's parser (it knows the command line it parsed).
        args: the parsed arguments; ``args.config`` is recorded, and ``args.engine`` if the
            script has that option.
        biped: the robot the results were made with.
        family: the reference family (a ``Family`` or its path).
        engine: the physics engine (default: ``args.engine``, else ``BUILTIN_ENGINE``).
        simulates: False for a script that runs no simulation (no engine is recorded).
    """
    from .provenance import provenance

    engine = (engine or getattr(args, "engine", None) or BUILTIN_ENGINE) if simulates else None
    return provenance(getattr(args, "config", None), biped, family, engine, command=parser.command)


def write_json(path: Path | None, payload: dict[str, Any], provenance: dict[str, Any] | None = None) -> None:
    """Write ``payload`` to ``path`` as indented JSON (nothing when ``path`` is None); NaN and inf become null.

    Args:
        path: the file (checked by ``output_file``), or None.
        payload: the results.
        provenance: what made them (``report_provenance``), written under ``"provenance"``.
    """
    if path is not None:
        if provenance is not None:
            payload = {**payload, "provenance": provenance}
        text = json.dumps(_finite(payload), indent=2, default=_plain, allow_nan=False)
        path.write_text(text + "\n", encoding="utf-8")


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float (e.g. a quantity a plant does not measure) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str):
        return _finite(value.tolist())
    return value


def _plain(value: Any) -> Any:
    """Convert numpy scalars and arrays, and paths, to JSON values (``json.dumps``'s ``default``)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def run(main: Callable[[list[str] | None], int | None], argv: list[str] | None = None) -> NoReturn:
    """Run a script's ``main`` and exit with its status; a library or file error becomes one line, status 2."""
    prog = Path(sys.argv[0]).name
    try:
        status = main(argv)
    except (PlanarBipedError, OSError) as exc:  # the library's own errors, and files that cannot be written
        print(f"{prog}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(status or 0)
