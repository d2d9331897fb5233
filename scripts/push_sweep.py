#!/usr/bin/env python
"""Maximum recoverable push per strategy (section 5.1 of the paper; docs/protocols.md).

Scans the push force upward on a 25 N grid to the first failure, then bisects to 1 N,
for each strategy, and prints the result beside the paper's 55 / 235 / 450 / 750 N.
``--engine mujoco --verdict physical`` runs it on MuJoCo, judged on what the robot did
(docs/engines.md).
"""

from __future__ import annotations

import argparse  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.config import DEFAULT  # noqa: E402
from planar_biped.experiments import PAPER_MAX_PUSH, push_sweep  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="push_sweep.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--strategies", type=cli.strategy_list, default=list(cli.STRATEGIES),
                        help="comma-separated subset of " + ",".join(cli.STRATEGIES))
    parser.add_argument("--direction", choices=("forward", "backward"), default="forward")
    # Unset, they take the settings push.phase and push.duration (so that --set/--config reach them).
    parser.add_argument("--phase", type=cli.number("float", 0.0, high=0.999999), default=argparse.SUPPRESS,
                        help="push start as a fraction of T* into the 3rd step [-], in [0, 1) "
                             f"(default: the setting push.phase, {DEFAULT.push.phase})")
    parser.add_argument("--duration", type=cli.number("float", 0.0, inclusive=False), default=argparse.SUPPRESS,
                        help=f"push duration [s], > 0 (default: the setting push.duration, {DEFAULT.push.duration})")
    parser.add_argument("--workers", type=cli.number("int", 1), default=1, help="parallel worker processes")
    parser.add_argument("--family", default=None, help="reference family file (default: the robot's)")
    cli.add_engine_options(parser, verdict=True)
    cli.add_json_option(parser)
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    setup = cli.robot_setup(args, family=args.family)
    config = setup.config
    phase = getattr(args, "phase", config.push.phase)
    duration = getattr(args, "duration", config.push.duration)
    start = time.perf_counter()
    bar = tqdm(desc="push trials", unit="trial")

    def progress(n: int) -> None:
        bar.update(n - bar.n)

    kwargs = dict(strategies=args.strategies, direction=args.direction, phase=phase, duration=duration,
                  workers=args.workers, config=config, robot=setup.robot, family_path=str(setup.family_path),
                  progress=progress, engine=args.engine, verdict=args.verdict)
    try:
        if args.workers > 1:
            with ProcessPoolExecutor(max_workers=args.workers) as pool:
                results = push_sweep(executor=pool, **kwargs)
        else:
            results = push_sweep(**kwargs)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    measured = args.engine != "rigid"  # an engine whose feet can tip and slip reports them
    print(f"\n{setup.biped.name} ({setup.biped.mass:.1f} kg), {args.engine} engine, {args.verdict} verdict")
    print(f"{'strategy':<9}{'max push [N]':>14}{'impulse [N s]':>15}{'paper [N]':>11}"
          + (f"{'tilt [rad]':>12}{'slip [mm]':>11}" if measured else f"{'physical':>10}") + "  first failure")
    for s, r in results.items():
        note = f" (recovers again at {', '.join(f'{f:g}' for f in r.non_monotone)} N)" if r.non_monotone else ""
        check = f"{r.foot_tilt:>12.3f}{1e3 * r.slip:>11.1f}" if measured else f"{r.physical_violation:>10.2f}"
        print(f"{s:<9}{r.max_push_N:>14.0f}{r.impulse_Ns:>15.3f}{PAPER_MAX_PUSH[s]:>11.0f}"
              f"{check}  {r.first_failure_N:g} N: {r.failure_reason}{note}")
    if measured:
        print("tilt, slip: the stance foot's largest pitch and slide at the maximum push")
    else:
        print("physical: worst violation of (11) by the simulated wrench at the maximum push, push included "
              "(> 0: the real contact would have slipped or tipped during the push) [N or N m]")
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")
    cli.write_json(args.json, {
        "robot": setup.biped.name, "direction": args.direction, "phase": phase, "duration_s": duration,
        "workers": args.workers, "engine": args.engine, "verdict": args.verdict, "wall_seconds": wall,
        "strategies": {s: {"max_push_N": r.max_push_N, "impulse_Ns": r.impulse_Ns, "paper_N": PAPER_MAX_PUSH[s],
                           "first_failure_N": r.first_failure_N, "failure_reason": r.failure_reason,
                           "non_monotone_N": r.non_monotone, "physical_violation_at_max": r.physical_violation,
                           "joint_limit_excursion_at_max_rad": r.joint_limit_excursion,
                           "foot_tilt_at_max_rad": r.foot_tilt, "slip_at_max_m": r.slip,
                           "trials": [t._asdict() for t in r.trials]} for s, r in results.items()},
        # Flat keys too, for quick access: max_push_N[strategy], impulse_Ns[strategy].
        "max_push_N": {s: r.max_push_N for s, r in results.items()},
        "impulse_Ns": {s: r.impulse_Ns for s, r in results.items()},
    }, cli.report_provenance(parser, args, setup.biped, setup.family()))
    return 0


if __name__ == "__main__":
    cli.run(main)
