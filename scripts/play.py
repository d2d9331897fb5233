#!/usr/bin/env python
"""Play a walking, push or hole run in the browser (meshcat), or save it as one HTML file.

Examples:
    python scripts/play.py --run walk --steps 6 --html walk.html
    python scripts/play.py --run push --force 400 --strategy both --speed 0.25 --open
    python scripts/play.py --run collapse --html collapse.html   # needs no reference family

The live viewer (``--open``) listens on 127.0.0.1 only; Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import sys
import time

from planar_biped.errors import PlanarBipedError
from planar_biped.model import Biped
from planar_biped.simulate import SimLog
from planar_biped.viz import BipedScene, LocalServer, resample, write_html


def _make_log(args: argparse.Namespace, biped: Biped) -> SimLog:
    if args.run == "collapse":
        from planar_biped.viz import collapse_log

        return collapse_log(biped)
    try:
        from planar_biped import experiments
    except ImportError as exc:
        sys.exit(f"play.py: cannot import planar_biped.experiments ({exc}); the walk/push/hole runs need it. "
                 "Try --run collapse to check the viewer meanwhile.")
    if args.run == "walk":
        result = experiments.steady_walk(n_steps=args.steps, strategy=args.strategy)
    elif args.run == "push":
        result = experiments.push_run(args.force, strategy=args.strategy)
    else:
        result = experiments.hole_run(delta=args.delta, strategy=args.strategy)
    if result.log is None:
        sys.exit("play.py: the experiment returned no log")
    return result.log


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", choices=("walk", "push", "hole", "collapse"), default="walk",
                        help="which run to play (collapse: zero torques, for checking the viewer)")
    parser.add_argument("--force", type=float, default=400.0, help="push force [N] (--run push)")
    parser.add_argument("--strategy", choices=("none", "p1", "p2", "both"), default="both",
                        help="adaptation strategy of the controller")
    parser.add_argument("--steps", type=int, default=8, help="number of steps (--run walk)")
    parser.add_argument("--delta", type=float, default=0.10, help="step lengthening [m] (--run hole)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed factor (1 = real time)")
    parser.add_argument("--fps", type=float, default=60.0, help="frame rate [1/s]")
    parser.add_argument("--html", metavar="PATH", help="write a standalone HTML animation to PATH")
    parser.add_argument("--open", action="store_true", help="start a live viewer on 127.0.0.1 and print its URL")
    args = parser.parse_args(argv)
    if not (args.html or args.open):
        parser.error("nothing to do: give --html PATH and/or --open")
    try:
        biped = Biped()
        log = _make_log(args, biped)
        if args.html:
            pb = write_html(biped, log, args.html, fps=args.fps, speed=args.speed)
            print(f"wrote {args.html}: {pb.n_frames} frames, {pb.t[-1] - pb.t[0]:.2f} s simulated")
        if args.open:
            with LocalServer() as server:
                BipedScene(biped, server.visualizer).load(resample(biped, log, fps=args.fps, speed=args.speed))
                print(f"viewer at {server.web_url}  (Ctrl-C to stop)", flush=True)
                try:
                    while server.process.poll() is None:
                        time.sleep(0.5)
                except KeyboardInterrupt:
                    print("stopping the viewer")
    except PlanarBipedError as exc:
        sys.exit(f"play.py: {exc}")


if __name__ == "__main__":
    main()
