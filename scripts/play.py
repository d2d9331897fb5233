#!/usr/bin/env python
"""Play a walking, push or hole run in the browser (meshcat), or save it as one HTML file.

Examples:
    python scripts/play.py --html walk.html                        # 8 steps of steady walking
    python scripts/play.py --run push --force 600 --strategy both --speed 0.25 --open
    python scripts/play.py --run hole --html hole.html
    python scripts/play.py --run collapse --html collapse.html      # needs no reference family

The live viewer (``--open``) listens on 127.0.0.1 only; Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from pathlib import Path

from planar_biped.errors import PlanarBipedError
from planar_biped.model import Biped
from planar_biped.simulate import SimLog
from planar_biped.viz import BipedScene, LocalServer, resample, write_html

RUNS = ("walk", "push", "hole", "collapse")
STRATEGIES = ("none", "p1", "p2", "both")


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump): ``play.py: error: ...``, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _number(kind: str, low: float, inclusive: bool):
    def parse(text: str) -> float:
        try:
            value = int(text) if kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind == 'int' else 'a number'}, "
                                             f"got {text!r}") from None
        if not math.isfinite(value) or value < low or (value == low and not inclusive):
            raise argparse.ArgumentTypeError(f"must be {'>=' if inclusive else '>'} {low:g}, got {text!r}")
        return value
    return parse


def _make_log(args: argparse.Namespace, biped: Biped) -> SimLog:
    if args.run == "collapse":
        from planar_biped.viz import collapse_log

        return collapse_log(biped)
    from planar_biped import experiments

    if args.run == "walk":
        result = experiments.steady_walk(n_steps=args.steps, strategy=args.strategy)
    elif args.run == "push":
        result = experiments.push_run(args.force, strategy=args.strategy)
        verdict = "recovered" if result.recovered else f"not recovered: {result.reason}"
        print(f"{args.force:g} N push ({result.impulse:.2f} N s), strategy {args.strategy}: {verdict}")
    else:
        result = experiments.hole_run(delta=args.delta, strategy=args.strategy)
    if result.log is None:
        sys.exit("play.py: the experiment returned no log")
    return result.log


def main(argv: list[str] | None = None) -> None:
    parser = _Parser(prog="play.py", description=__doc__.splitlines()[0],
                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--run", choices=RUNS, default="walk", metavar="{" + ",".join(RUNS) + "}",
                        help="which run: steady walking, DESIGN.md's push protocol (3rd step, 25 ms, at the "
                             "trunk's COM), the hole (step lengthened from the 3rd step on), or a zero-torque "
                             "collapse for checking the viewer")
    parser.add_argument("--force", type=_number("float", 0.0, True), default=600.0, metavar="N",
                        help="forward push force [N], >= 0 (--run push)")
    parser.add_argument("--strategy", choices=STRATEGIES, default="both", metavar="{" + ",".join(STRATEGIES) + "}",
                        help="adaptation strategy of the controller (walk, push, hole)")
    parser.add_argument("--steps", type=_number("int", 1, True), default=8, metavar="N",
                        help="number of steps [-], >= 1 (--run walk)")
    parser.add_argument("--delta", type=float, default=0.10, metavar="M",
                        help="step lengthening [m]; p1* + delta must stay in the family's domain (--run hole)")
    parser.add_argument("--speed", type=_number("float", 0.0, False), default=1.0, metavar="X",
                        help="playback speed [simulated s per wall-clock s], > 0 (0.25 = 4x slower)")
    parser.add_argument("--fps", type=_number("float", 0.0, False), default=60.0, metavar="HZ",
                        help="frame rate of the animation [frames per wall-clock s], > 0")
    parser.add_argument("--html", metavar="PATH", help="write a standalone HTML animation (about 1 MB) to PATH")
    parser.add_argument("--json", metavar="PATH",
                        help="write a summary of the run (duration, touchdowns, events, frames) as JSON")
    parser.add_argument("--open", action="store_true",
                        help="serve a live viewer on 127.0.0.1 (a free port from 7000 up), print its URL, "
                             "serve until Ctrl-C")
    args = parser.parse_args(argv)
    if not (args.html or args.open or args.json):
        parser.error("nothing to do: give --html PATH, --open and/or --json PATH")
    if args.html and not Path(args.html).resolve().parent.is_dir():
        parser.error(f"--html: directory {Path(args.html).resolve().parent} does not exist")
    try:
        biped = Biped()
        log = _make_log(args, biped)
        pb = None
        if args.html:
            pb = write_html(biped, log, args.html, fps=args.fps, speed=args.speed)
            print(f"wrote {args.html}: {pb.n_frames} frames, {pb.t[-1] - pb.t[0]:.2f} s simulated")
        if args.json:
            fell = log.fell()
            summary = {"run": args.run, "strategy": args.strategy, "simulated_seconds": float(log.t[-1]),
                       "touchdowns": [{"t": e.t, "step_m": float(e.info["step"])} for e in log.touchdowns()],
                       "events": sorted({e.kind for e in log.events}),
                       "fell": None if fell is None else f"{fell.kind} at t={fell.t:.3f} s",
                       "frames": None if pb is None else pb.n_frames, "html": args.html}
            Path(args.json).write_text(json.dumps(summary, indent=2))
        if args.open:
            # Ctrl-C stops the viewer even if SIGINT came ignored (e.g. started with `&` from a script).
            signal.signal(signal.SIGINT, signal.default_int_handler)
            with LocalServer() as server:
                BipedScene(biped, server.visualizer).load(resample(biped, log, fps=args.fps, speed=args.speed))
                print(f"viewer at {server.web_url}  (Ctrl-C to stop)", flush=True)
                try:
                    while server.process.poll() is None:
                        time.sleep(0.5)
                except KeyboardInterrupt:
                    print("stopping the viewer", flush=True)
    except PlanarBipedError as exc:
        sys.exit(f"play.py: {exc}")
    except OSError as exc:
        sys.exit(f"play.py: {exc}")


if __name__ == "__main__":
    main()
