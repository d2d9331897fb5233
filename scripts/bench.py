#!/usr/bin/env python
"""Measure the control loop: model, QP, controller tick, simulator, push trial, sweep, gaits.

Every timing is the median (and the 10-90 % spread) over repeated measurements; the JSON
holds them all.  Speed is measured here, never in the tests.
"""

# ruff: noqa: E402  (planar_biped.cli sets the BLAS threads before numpy is imported)
from __future__ import annotations

import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from planar_biped import cli
from planar_biped.bench import (
    compare_qp_solvers,
    machine_description,
    record_push_qps,
    time_calls,
    time_controller_tick,
    time_model,
    time_qp,
)
from planar_biped.experiments import push_run, push_sweep, steady_walk


def _stats(samples: list[float]) -> dict:
    a = np.asarray(samples)
    return {"median": float(np.median(a)), "p10": float(np.percentile(a, 10)),
            "p90": float(np.percentile(a, 90)), "n": int(a.size)}


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="bench.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    cli.add_json_option(parser)
    parser.add_argument("--repeat", type=cli.number("int", 1), default=30, help="repetitions of each micro-benchmark")
    parser.add_argument("--quick", action="store_true", help="skip the sweep and the gait regeneration")
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    setup = cli.robot_setup(args)
    biped, family, config = setup.biped, setup.family(), setup.config
    out: dict = {"machine": machine_description(), "robot": biped.name}

    tick_path, api = time_model(biped, family, args.repeat)
    out["model_us"] = _stats(tick_path)
    out["model_api_us"] = _stats(api)
    print(f"reduced dynamics (7)-(8): {out['model_us']['median']:.2f} us (crba + rnea, as in the tick); "
          f"StanceModel.reduced_dynamics(): {out['model_api_us']['median']:.2f} us")
    qps = record_push_qps(biped, family, config=config)
    out["qp_us"] = _stats(time_qp(qps, args.repeat))
    print(f"QP update + solve (ProxSuite, warm start): {out['qp_us']['median']:.2f} us")
    out["qp_solvers"] = compare_qp_solvers(qps)
    for name, row in out["qp_solvers"].items():
        if "skipped" in row:
            print(f"  {name:<10} skipped: {row['skipped']}")
        else:
            print(f"  {name:<10} {row['median_us']:8.2f} us  max |x - exact| = {row['max_error']:.2e}  "
                  f"({row['n']} recorded QPs)")
    out["tick_us"] = _stats(time_controller_tick(biped, family, args.repeat, config=config))
    print(f"controller tick: {out['tick_us']['median']:.2f} us")

    walks = []
    for _ in range(3):
        result, wall = time_calls(lambda: steady_walk(20, "both", config=config, biped=biped, family=family))
        walks.append(result.log.t[-1] / wall)
    out["realtime_factor"] = float(np.median(walks))
    out["realtime_factor_runs"] = walks
    print(f"steady walking under 'both' at 1 kHz: {out['realtime_factor']:.1f}x real time")

    trials = [time_calls(lambda: push_run(300.0, "both", config=config, biped=biped, family=family))[1]
              for _ in range(3)]
    out["push_trial_seconds"] = _stats(trials)
    print(f"one push trial (300 N, both): {out['push_trial_seconds']['median']:.3f} s")

    if not args.quick:
        out["sweep_seconds"] = {}
        start = time.perf_counter()
        sweep = {"config": config, "robot": setup.robot, "family_path": str(setup.family_path)}
        sweep1 = push_sweep(**sweep)
        out["sweep_seconds"]["workers_1"] = time.perf_counter() - start
        start = time.perf_counter()
        with ProcessPoolExecutor(max_workers=2) as pool:
            sweep2 = push_sweep(executor=pool, workers=2, **sweep)
        out["sweep_seconds"]["workers_2"] = time.perf_counter() - start
        same = all(sweep1[s].max_push_N == sweep2[s].max_push_N for s in sweep1)
        out["sweep_max_push_N"] = {s: r.max_push_N for s, r in sweep2.items()}
        out["sweep_deterministic"] = same
        print(f"four-strategy sweep: {out['sweep_seconds']['workers_1']:.1f} s (1 worker), "
              f"{out['sweep_seconds']['workers_2']:.1f} s (2 workers), same results: {same}")
        from planar_biped.reference.optimize import optimize_family

        start = time.perf_counter()
        regenerated = optimize_family(biped, config.gait)
        out["gaits_seconds"] = time.perf_counter() - start
        out["gaits_p1_star_change"] = abs(regenerated.p1_star - family.p1_star)
        print(f"regenerating the nine gaits and the family: {out['gaits_seconds']:.1f} s "
              f"(p1* moved by {out['gaits_p1_star_change']:.1e} m)")
    out["python"] = platform.python_version()
    out["cpus"] = os.cpu_count()
    cli.write_json(args.json, out, cli.report_provenance(parser, args, biped, family))
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    cli.run(main)
