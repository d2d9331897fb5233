#!/usr/bin/env python
"""Play a walking, push or hole run in the browser (meshcat), or save it as one HTML file.

Examples:
    python scripts/play.py --html walk.html                        # 8 steps of steady walking
    python scripts/play.py --run push --force 600 --strategy both --speed 0.25 --open
    python scripts/play.py --run hole --html hole.html
    python scripts/play.py --run collapse --html collapse.html      # needs no reference family
    python scripts/play.py --run push --force 1200 --engine mujoco --verdict physical --open

The live viewer (``--open``) listens on 127.0.0.1 only; Ctrl-C stops it.
"""

from __future__ import annotations

import argparse  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.sim import SimLog  # noqa: E402
from planar_biped.viz import BipedScene, LocalServer, collapse_log, resample, write_html  # noqa: E402

RUNS = ("walk", "push", "hole", "collapse")


def _make_log(args: argparse.Namespace, setup: cli.RobotSetup) -> SimLog:
    biped = setup.biped
    if args.run == "collapse":
        return collapse_log(biped)
    from planar_biped import experiments

    run = {"config": setup.config, "biped": biped, "family": setup.family(),
           "plant": experiments.make_plant(args.engine, biped, setup.config)}
    if args.run == "walk":
        result = experiments.steady_walk(n_steps=args.steps, strategy=args.strategy, **run)
    elif args.run == "push":
        result = experiments.push_run(args.force, strategy=args.strategy, verdict=args.verdict, **run)
        verdict = "recovered" if result.recovered else f"not recovered: {result.reason}"
        print(f"{args.force:g} N push ({result.impulse:.2f} N s), strategy {args.strategy}, {args.engine} engine, "
              f"{args.verdict} verdict: {verdict}")
    else:
        result = experiments.hole_run(delta=args.delta, strategy=args.strategy, **run)
    if result.log is None:
        sys.exit("play.py: the experiment returned no log")
    return result.log


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="play.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--run", choices=RUNS, default="walk", metavar="{" + ",".join(RUNS) + "}",
                        help="which run: steady walking, the push protocol (3rd step, 25 ms, at the "
                             "trunk's COM), the hole (step lengthened from the 3rd step on), or a zero-torque "
                             "collapse for checking the viewer")
    parser.add_argument("--force", type=cli.number("float", 0.0), default=600.0, metavar="N",
                        help="forward push force [N], >= 0 (--run push)")
    parser.add_argument("--strategy", choices=cli.STRATEGIES, default="both",
                        metavar="{" + ",".join(cli.STRATEGIES) + "}",
                        help="adaptation strategy of the controller (walk, push, hole)")
    parser.add_argument("--steps", type=cli.number("int", 1), default=8, metavar="N",
                        help="number of steps [-], >= 1 (--run walk)")
    parser.add_argument("--delta", type=float, default=0.10, metavar="M",
                        help="step lengthening [m]; p1* + delta must stay in the family's domain (--run hole)")
    parser.add_argument("--speed", type=cli.number("float", 0.0, inclusive=False), default=1.0, metavar="X",
                        help="playback speed [simulated s per wall-clock s], > 0 (0.25 = 4x slower)")
    parser.add_argument("--fps", type=cli.number("float", 0.0, inclusive=False), default=60.0, metavar="HZ",
                        help="frame rate of the animation [frames per wall-clock s], > 0")
    parser.add_argument("--html", type=cli.output_file, metavar="PATH",
                        help="write a standalone HTML animation (about 1 MB) to PATH")
    cli.add_engine_options(parser, verdict=True)
    cli.add_json_option(parser, "a summary of the run (duration, touchdowns, events, frames)")
    parser.add_argument("--open", action="store_true",
                        help="serve a live viewer on 127.0.0.1 (a free port from 7000 up), print its URL, "
                             "serve until Ctrl-C")
    cli.add_config_options(parser, family=lambda a: None if a.run == "collapse" else cli.script_family(a))
    args = parser.parse_args(argv)
    if not (args.html or args.open or args.json):
        parser.error("nothing to do: give --html PATH, --open and/or --json PATH")
    if args.run == "collapse" and args.engine != "rigid":
        parser.error("--run collapse runs on the built-in plant only (--engine rigid)")
    setup = cli.robot_setup(args)
    biped = setup.biped
    log = _make_log(args, setup)
    pb = None
    if args.html:
        pb = write_html(biped, log, args.html, fps=args.fps, speed=args.speed)
        print(f"wrote {args.html}: {pb.n_frames} frames, {pb.t[-1] - pb.t[0]:.2f} s simulated")
    fell = log.fell()
    cli.write_json(args.json, {
        "robot": biped.name, "run": args.run, "strategy": args.strategy, "engine": args.engine,
        "simulated_seconds": float(log.t[-1]),
        "touchdowns": [{"t": e.t, "step_m": float(e.info["step"])} for e in log.touchdowns()],
        "events": sorted({e.kind for e in log.events}),
        "fell": None if fell is None else f"{fell.kind} at t={fell.t:.3f} s",
        "frames": None if pb is None else pb.n_frames, "html": None if args.html is None else str(args.html)},
        cli.report_provenance(parser, args, biped, None if args.run == "collapse" else cli.script_family(args)))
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
    return 0


if __name__ == "__main__":
    cli.run(main)
