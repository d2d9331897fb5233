#!/usr/bin/env python
"""Robustness map: the maximum recoverable push over push phase x direction x strategy (docs/protocols.md).

Each cell is push_sweep.py's search (25 N grid, then bisection to 1 N); the forward
mid-step cells are the paper's experiment. Trials run here, on local worker processes
(--workers) or on a Dask cluster (--scheduler). Every finished cell is written to --out at
once; --resume continues an interrupted map. --random N draws N pushes far outside the
protocol instead and reports how each ended.
"""

from __future__ import annotations

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from contextlib import nullcontext  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.config import DEFAULT  # noqa: E402
from planar_biped.errors import ParameterError  # noqa: E402
from planar_biped.experiments import PAPER_MAX_PUSH  # noqa: E402
from planar_biped.experiments.executors import check_scheduler_address, cluster_executor  # noqa: E402
from planar_biped.experiments.push import normalise_angle  # noqa: E402
from planar_biped.experiments.random_pushes import random_pushes, random_specs  # noqa: E402
from planar_biped.experiments.robustness import MapProgress, MapSettings, phase_grid, robustness_map  # noqa: E402


def _typed(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """An argparse ``type`` that shows the library's own message for a bad value."""
    def convert(text: str) -> Any:
        try:
            return parse(text)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    convert.__name__ = parse.__name__
    return convert


def phases(text: str) -> tuple[float, ...]:
    """A number of phases evenly spaced in [0, 1) ('10'), or the phases themselves ('0.2,0.5')."""
    if text.strip().isdigit():
        return phase_grid(int(text))
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ParameterError(f"phases are a count (10) or comma-separated numbers in [0, 1), got {text!r}") from None
    if not values or not all(0.0 <= v < 1.0 for v in values):
        raise ParameterError(f"every phase must be in [0, 1), got {text!r}")
    return values


def directions(text: str) -> tuple[float, ...]:
    """Comma-separated 'forward', 'backward' or angles from forward [deg]."""
    out = []
    for item in (v.strip() for v in text.split(",") if v.strip()):
        try:
            out.append(normalise_angle(float(item)))
        except ValueError:
            out.append(normalise_angle(item))
    if not out:
        raise ParameterError("give at least one direction")
    return tuple(out)


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="robustness_map.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--phases", type=_typed(phases), default="10", metavar="N|P1,P2,...",
                        help="push starts (p2/T* in the 3rd step): a count, evenly spaced in [0, 1), or a list")
    parser.add_argument("--directions", type=_typed(directions), default="forward,backward", metavar="D1,D2,...",
                        help="push directions: forward, backward or angles from forward [deg] in the x-z plane "
                             "(90 = up)")
    parser.add_argument("--strategies", type=cli.strategy_list, default=list(cli.STRATEGIES),
                        help="comma-separated subset of " + ",".join(cli.STRATEGIES))
    # Unset, it takes the setting push.duration (so that --set/--config reach it).
    parser.add_argument("--duration", type=cli.number("float", 0.0, inclusive=False), default=argparse.SUPPRESS,
                        help=f"push duration [s], > 0 (default: the setting push.duration, {DEFAULT.push.duration})")
    cli.add_engine_options(parser, verdict=True)
    parser.add_argument("--family", default=None, help="reference family file (None: the robot's own)",
                        metavar="PATH.npz")
    parser.add_argument("--workers", type=cli.number("int", 1), default=1, help="local worker processes")
    parser.add_argument("--scheduler", type=_typed(check_scheduler_address), metavar="tcp://HOST:PORT",
                        help="run the trials on this Dask scheduler's workers instead of locally")
    parser.add_argument("--out", type=cli.output_file, default=Path("robustness_map.json"), metavar="PATH",
                        help="the map file, rewritten after every finished cell")
    parser.add_argument("--resume", action="store_true", help="continue the map in --out (same options)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out by a new map")
    parser.add_argument("--no-seeding", action="store_true",
                        help="ask for one grid force a round in every cell instead of seeding it with its "
                             "neighbour's maximum (fewer trials, more rounds; the same cells)")
    parser.add_argument("--figure", type=cli.output_file, metavar="PATH", help="write the map's figure (PNG)")
    parser.add_argument("--random", type=cli.number("int", 1), metavar="N",
                        help="instead of the map, run N random pushes (config.RandomPushes) and count how they ended")
    parser.add_argument("--seed", type=cli.number("int", 0), default=0, metavar="S", help="seed of --random")
    cli.add_json_option(parser)
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    args.setup = cli.robot_setup(args, family=args.family)
    args.provenance = cli.report_provenance(parser, args, args.setup.biped, args.setup.family())
    if args.random is not None and (args.resume or args.figure):
        parser.error("--random runs no map: --resume and --figure do not apply")
    if args.scheduler is not None and args.workers > 1:
        parser.error("--workers is for local processes: with --scheduler the cluster's workers run the trials")
    setup = args.setup
    cluster = (cluster_executor(args.scheduler, setup.robot, str(setup.family_path)) if args.scheduler
               else nullcontext(None))
    with cluster as executor:
        if args.random is not None:
            return _random(args, executor)
        return _map(args, executor)


def _map(args: argparse.Namespace, executor: Any) -> int:
    setup = args.setup
    settings = MapSettings(phases=args.phases, directions=args.directions, strategies=tuple(args.strategies),
                           duration=getattr(args, "duration", None), engine=args.engine, verdict=args.verdict,
                           robot=setup.robot, config=setup.config, family_path=str(setup.family_path),
                           seeded=not args.no_seeding)
    cells = len(settings.cells())
    bar = tqdm(total=cells, desc="map cells", unit="cell")

    def progress(at: MapProgress) -> None:
        bar.update(at.cells_done - bar.n)
        bar.set_postfix(trials=at.trials_run, refresh=False)

    try:
        result = robustness_map(settings, workers=args.workers, executor=executor, out=args.out, resume=args.resume,
                                overwrite=args.overwrite, progress=progress)
    finally:
        bar.close()
    s = result.settings
    print(f"\nmaximum recoverable push [N] of a {s.push_duration * 1e3:g} ms push (engine '{s.engine}', "
          f"{s.verdict} verdict); * = the paper's experiment, paper: "
          + " / ".join(f"{PAPER_MAX_PUSH[k]:.0f}" for k in s.strategies) + " N")
    for angle in s.directions:
        print(f"\ndirection {angle:g} deg\n{'phase':>7}" + "".join(f"{k:>9}" for k in s.strategies))
        for phase in s.phases:
            row = [result.cells.get((phase, angle, k)) for k in s.strategies]
            mark = "*" if angle == 0.0 and phase == s.config.push.phase else " "
            print(f"{phase:>6.3f}{mark}" + "".join(f"{'error':>9}" if c is None else f"{c.max_push_N:>9.0f}"
                                                   for c in row))
    for err in result.errors:
        force = "its search" if err.force_N is None else f"{err.force_N:g} N"
        print(f"error: phase {err.phase:g}, direction {err.direction_deg:g} deg, {err.strategy}, {force}: {err.error}")
    print(f"\n{result.trials} trials for {len(result.cells)} cells ({result.trials_run} run in all), "
          f"wall time {result.wall_seconds:.1f} s, worker pool restarts {result.worker_restarts}; map in {args.out}")
    if args.figure is not None:
        from planar_biped.viz.figures import figure_robustness

        figure_robustness(result, args.figure, provenance=args.provenance)
        print(f"figure: {args.figure}")
    cli.write_json(args.json, result.to_json(), args.provenance)
    return 0 if result.complete else 1


def _random(args: argparse.Namespace, executor: Any) -> int:
    setup = args.setup
    config = setup.config
    specs = random_specs(args.random, args.seed, args.strategies, args.engine, config, setup.robot,
                         str(setup.family_path), args.verdict)
    start = time.perf_counter()
    bar = tqdm(total=len(specs), desc="random pushes", unit="push")
    try:
        report = random_pushes(specs, args.seed, args.verdict, workers=args.workers, executor=executor,
                               progress=lambda n: bar.update(n - bar.n))
    finally:
        bar.close()
    summary = report.to_json()
    print(f"\n{summary['trials']} random pushes (seed {args.seed}, force 0-{config.random.max_force:g} N, "
          f"{config.random.min_duration * 1e3:g}-{config.random.max_duration * 1e3:g} ms, any phase and "
          f"direction), {args.verdict} verdict:")
    for kind, n in summary["verdicts"][args.verdict].items():
        print(f"{n:>6}  {kind}")
    print(f"exceptions: {summary['exceptions']}, trials with a NaN or inf in the log: {summary['nan_trials']}, "
          f"wall time {time.perf_counter() - start:.1f} s")
    for err in report.errors:
        print(f"error: {err.force_N:g} N at {err.direction_deg:g} deg, phase {err.phase:g}, "
              f"{err.duration_s * 1e3:g} ms, {err.strategy}: {err.error}")
    cli.write_json(args.json, {"random": summary}, args.provenance)
    return 0 if not (report.errors or report.nan_trials) else 1


if __name__ == "__main__":
    cli.run(main)
