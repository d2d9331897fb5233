#!/usr/bin/env python
"""The same controller on the built-in plant and on MuJoCo, side by side (docs/engines.md).

Steady walking on each engine under each strategy (step time and length, tracking error,
QP relaxations, the landing impulse, the stance foot's tilt and slip), the same walk on the
family whose landing impulse keeps a friction margin, and the maximum recoverable push of
each strategy three ways: the built-in plant judged by the commanded verdict (the paper's),
the built-in plant judged physically, and MuJoCo judged physically.
"""

from __future__ import annotations

import time  # noqa: E402
from concurrent.futures import Executor, ProcessPoolExecutor  # noqa: E402
from dataclasses import replace  # noqa: E402

from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.experiments import PAPER_MAX_PUSH, PUSH_SWEEPS, engine_walk, load_setup, push_sweep  # noqa: E402
from planar_biped.robots import BIPED7_FAMILY_IMPULSE_MARGIN, IMPULSE_MARGIN  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="compare_engines.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--strategies", type=cli.strategy_list, default=list(cli.STRATEGIES),
                        help="comma-separated subset of " + ",".join(cli.STRATEGIES))
    parser.add_argument("--steps", type=cli.number("int", 1), default=20, help="steps of each steady walk [-]")
    parser.add_argument("--workers", type=cli.number("int", 1), default=1, help="parallel worker processes")
    parser.add_argument("--no-pushes", action="store_true", help="walks only: skip the three push sweeps")
    cli.add_json_option(parser)
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    setup = cli.robot_setup(args)
    biped, family, config = setup.biped, setup.family(), setup.config
    # The family whose landing impulse keeps a friction margin exists for biped7 only.
    margin = setup.robot == "biped7"
    if margin:
        margin_config = replace(config, gait=replace(config.gait, impulse_friction_margin=IMPULSE_MARGIN))
        margin_biped, margin_family = load_setup("biped7", str(BIPED7_FAMILY_IMPULSE_MARGIN), margin_config)
    walk_strategy = "both" if "both" in args.strategies else args.strategies[0]
    bar = tqdm(desc="walks and push trials", unit="run")
    walks: dict[str, dict[str, dict]] = {engine: {} for engine in cli.ENGINES}
    margin_walks: dict[str, dict] = {}
    sweeps: dict[str, dict] = {}
    try:
        for engine in cli.ENGINES:
            for s in args.strategies:
                walks[engine][s] = engine_walk(engine, s, args.steps, biped, family, config).as_dict()
                bar.update()
            if margin:
                margin_walks[engine] = engine_walk(engine, walk_strategy, args.steps, margin_biped, margin_family,
                                                   margin_config).as_dict()
                bar.update()
        if not args.no_pushes:
            pool: Executor | None = ProcessPoolExecutor(max_workers=args.workers) if args.workers > 1 else None
            try:
                for key, (engine, verdict) in PUSH_SWEEPS.items():
                    done = 0

                    def progress(n: int) -> None:
                        nonlocal done
                        bar.update(n - done)
                        done = n

                    sweeps[key] = push_sweep(args.strategies, executor=pool, workers=args.workers, engine=engine,
                                             verdict=verdict, progress=progress, config=config, robot=setup.robot,
                                             family_path=str(setup.family_path))
            finally:
                if pool is not None:
                    pool.shutdown()
    finally:
        bar.close()
    wall = time.perf_counter() - start

    print(f"\nsteady walking, {args.steps} steps (built-in plant / MuJoCo)")
    print(f"{'strategy':<9}{'steps':>11}{'step time [s]':>17}{'step length [m]':>17}{'track err [rad]':>19}"
          f"{'relaxed':>11}{'tilt [rad]':>12}{'slip [mm]':>11}")
    for s in args.strategies:
        r, m = walks["rigid"][s], walks["mujoco"][s]
        print(f"{s:<9}{r['steps']:>5}{'F' if r['fell'] else ''}/{m['steps']}{'F' if m['fell'] else ''}"
              f"{r['step_time_s']:>10.4f}/{m['step_time_s']:.4f}{r['step_length_m']:>10.4f}/{m['step_length_m']:.4f}"
              f"{r['tracking_error_rad']:>11.1e}/{m['tracking_error_rad']:.1e}"
              f"{r['qp_relaxations']:>7}/{m['qp_relaxations']}{m['foot_tilt_rad']:>12.3f}{1e3 * m['slip_m']:>11.1f}")
    print(f"\nlanding impulse |Lx|/Lz (rigid: the impact law; MuJoCo: measured) and MuJoCo's landing slide, "
          f"{walk_strategy}:")
    rows_by_family = [("family", {e: walks[e][walk_strategy] for e in cli.ENGINES})]
    if margin:
        rows_by_family.append((f"friction margin {IMPULSE_MARGIN:g}", margin_walks))
    for label, rows in rows_by_family:
        r, m = rows["rigid"], rows["mujoco"]
        print(f"  {label:<22} rigid {r['landing_friction_ratio']:.3f}, MuJoCo {m['landing_friction_ratio']:.3f}, "
              f"slide {1e3 * m['landing_slide_m']:.2f} mm; step time {r['step_time_s']:.4f} / "
              f"{m['step_time_s']:.4f} s, MuJoCo {m['steps']} steps{' (fell)' if m['fell'] else ''}")
    if sweeps:
        print("\nmaximum recoverable push [N]")
        print(f"{'strategy':<9}" + "".join(f"{key:>18}" for key in PUSH_SWEEPS) + f"{'paper':>8}")
        for s in args.strategies:
            print(f"{s:<9}" + "".join(f"{sweeps[key][s].max_push_N:>18.0f}" for key in PUSH_SWEEPS)
                  + f"{PAPER_MAX_PUSH[s]:>8.0f}")
        for key in PUSH_SWEEPS:
            for s in args.strategies:
                r = sweeps[key][s]
                print(f"  {key} {s}: first failure {r.first_failure_N:g} N: {r.failure_reason}")
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")

    keys = ("steps", "fell", "step_time_s", "step_length_m", "tracking_error_rad", "qp_relaxations",
            "landing_friction_ratio", "landing_slide_m", "foot_tilt_rad", "slip_m")
    cli.write_json(args.json, {
        "steps": args.steps, "strategies": args.strategies, "walk_strategy": walk_strategy,
        "robot": biped.name, "workers": args.workers, "wall_seconds": wall, "family": str(setup.family_path),
        # walk.<engine>.<key>: the walk under walk_strategy ('both' when run); every strategy below.
        "walk": {e: {k: walks[e][walk_strategy][k] for k in keys} for e in cli.ENGINES},
        "walk_by_strategy": walks,
        "friction_margin": {"impulse_friction_margin": IMPULSE_MARGIN, "family": str(BIPED7_FAMILY_IMPULSE_MARGIN),
                            "walk": margin_walks} if margin else None,
        # max_push_N.<rigid_commanded|rigid_physical|mujoco>.<strategy>
        "max_push_N": {key: {s: r.max_push_N for s, r in res.items()} for key, res in sweeps.items()},
        "push": {key: {"engine": PUSH_SWEEPS[key][0], "verdict": PUSH_SWEEPS[key][1],
                       "strategies": {s: {"max_push_N": r.max_push_N, "impulse_Ns": r.impulse_Ns,
                                          "first_failure_N": r.first_failure_N, "failure_reason": r.failure_reason,
                                          "non_monotone_N": r.non_monotone,
                                          "physical_violation_at_max": r.physical_violation,
                                          "foot_tilt_at_max_rad": r.foot_tilt, "slip_at_max_m": r.slip,
                                          "trials": [t._asdict() for t in r.trials]} for s, r in res.items()}}
                 for key, res in sweeps.items()},
        "paper_max_push_N": PAPER_MAX_PUSH,
    }, cli.report_provenance(parser, args, biped, family, engine="rigid+mujoco"))
    return 0


if __name__ == "__main__":
    cli.run(main)
