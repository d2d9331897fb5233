"""What every command-line script shares: parsing, one-line errors, output paths, JSON.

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
import sys  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, NoReturn  # noqa: E402

from .errors import PlanarBipedError  # noqa: E402

#: The adaptation strategies, as the scripts accept them (``control.STRATEGIES``).
STRATEGIES = ("none", "p1", "p2", "both")
#: The physics engines, as the scripts accept them (``experiments.PLANTS``).
ENGINES = ("rigid", "mujoco")
#: The push verdicts, as the scripts accept them (``experiments.VERDICTS``).
VERDICTS = ("commanded", "physical")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump): ``prog: error: ... (see --help)``, exit status 2."""

    def __init__(self, *args: Any, **kwargs: Any):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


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


def add_json_option(parser: argparse.ArgumentParser, what: str = "the results") -> None:
    """``--json PATH``: write ``what`` as JSON (the path checked before any work)."""
    parser.add_argument("--json", type=output_file, metavar="PATH", default=None, help=f"write {what} as JSON")


def write_json(path: Path | None, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` as indented JSON (nothing when ``path`` is None); NaN and inf become null."""
    if path is not None:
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
