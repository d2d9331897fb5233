#!/usr/bin/env python
"""Measure the control loop against references taken in the same run: Pinocchio's aba, ProxSuite, MuJoCo.

This machine's speed drifts by 2-3x from day to day, so the targets are ratios of timings
taken in one run: a simulated millisecond in ``pin.aba`` calls (``sim_tick_in_aba``), the
controller tick against its own Pinocchio and ProxSuite calls (``overhead_ratio``), the
built-in plant against MuJoCo on the same closed loop. Every timing is the median (and the
10-90 % spread) of repeated measurements; the JSON holds them all. Speed is measured here,
never in the tests.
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
    MAP_DIRECTIONS,
    MAP_PHASES,
    MAP_STRATEGIES,
    MAP_WORKERS,
    TARGETS,
    compare_qp_solvers,
    family_position_change,
    machine_description,
    reaching_proxsuite,
    record_push_qps,
    sim_tick_stages,
    time_aba,
    time_calls,
    time_closed_loop,
    time_controller_tick,
    time_map,
    time_model,
    time_model_compiled,
    time_plant_kernel,
    time_qp,
    time_qp_raw,
    time_walk,
)
from planar_biped.experiments import make_plant, push_run, push_sweep


def _stats(samples: list[float]) -> dict:
    a = np.asarray(samples)
    return {"median": float(np.median(a)), "p10": float(np.percentile(a, 10)),
            "p90": float(np.percentile(a, 90)), "n": int(a.size)}


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="bench.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    cli.add_json_option(parser)
    parser.add_argument("--repeat", type=cli.number("int", 1), default=30, help="repetitions of each micro-benchmark")
    parser.add_argument("--runs", type=cli.number("int", 1), default=5, help="repetitions of each closed-loop run")
    parser.add_argument("--quick", action="store_true", help="skip the sweeps, the map and the gait regeneration")
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    setup = cli.robot_setup(args)
    biped, family, config = setup.biped, setup.family(), setup.config
    out: dict = {"machine": machine_description(), "robot": biped.name, "load_average": list(os.getloadavg())}
    print(f"load average at the start: {out['load_average'][0]:.2f} ({os.cpu_count()} cores)")

    # -- the yardsticks: Pinocchio's aba, the tick's crba + rnea, ProxSuite's own calls
    out["aba_us"] = _stats(time_aba(biped, family, args.repeat))
    print(f"one pin.aba on the stance model, from Python: {out['aba_us']['median']:.2f} us")
    pin_path, api = time_model(biped, family, args.repeat)
    out["model_us"] = _stats(time_model_compiled(biped, family, args.repeat))
    out["model_pin_us"] = _stats(pin_path)
    out["model_api_us"] = _stats(api)
    print(f"reduced dynamics (7)-(8), crba + rnea: {out['model_us']['median']:.2f} us as the compiled tick makes "
          f"them, {out['model_pin_us']['median']:.2f} us as pin.crba + pin.rnea from Python (the Pinocchio path); "
          f"StanceModel.reduced_dynamics(): {out['model_api_us']['median']:.2f} us")
    qps = reaching_proxsuite(record_push_qps(biped, family, config=config))
    out["qp_problems"] = len(qps)
    out["qp_raw_us"] = _stats(time_qp_raw(qps, args.repeat))
    out["qp_replay_us"] = _stats(time_qp(qps, args.repeat))
    print(f"ProxSuite update + solve, replaying the {len(qps)} QPs of a 600 N push that reach it: "
          f"{out['qp_raw_us']['median']:.2f} us bare, {out['qp_replay_us']['median']:.2f} us through "
          "AccelerationQP.solve")
    out["qp_solvers"] = compare_qp_solvers(qps)
    for name, row in out["qp_solvers"].items():
        if "skipped" in row:
            print(f"  {name:<10} skipped: {row['skipped']}")
        else:
            print(f"  {name:<10} {row['median_us']:8.2f} us  max |x - exact| = {row['max_error']:.2e}  "
                  f"({row['n']} QPs)")

    # -- the closed loop, call by call
    loops = [time_closed_loop(biped, family, config) for _ in range(args.runs)]
    for key, name in (("tick_steady", "tick_steady_us"), ("tick_push", "tick_us"), ("qp_loop", "qp_us"),
                      ("tick_push_skipped", "tick_push_skipped_us"), ("plant_steady", "plant_step_us")):
        out[name] = _stats([float(np.median(run[key])) for run in loops])
    out["tick_micro_us"] = _stats(time_controller_tick(biped, family, args.repeat, config=config))
    out["plant_kernel_us"] = _stats(time_plant_kernel(biped, family, args.repeat))
    print(f"controller tick: {out['tick_us']['median']:.2f} us during a 600 N push where ProxSuite is called "
          f"({out['qp_us']['median']:.2f} us of it), {out['tick_steady_us']['median']:.2f} us in steady walking "
          f"(the QP skipped exactly); the plant's step {out['plant_step_us']['median']:.2f} us "
          f"(its compiled call alone {out['plant_kernel_us']['median']:.2f} us)")

    # -- real time: the built-in plant and MuJoCo, alternately (the machine's speed drifts)
    # The yardstick is timed again around each walk: the machine's speed changes within minutes
    # when its other user is busy, and a ratio is only fair between timings taken together.
    rigid, mujoco, yardsticks = [], [], []
    for _ in range(args.runs):
        before = float(np.median(time_aba(biped, family, 5)))
        wall, simulated, ticks = time_walk(biped, family, config)
        rigid.append((wall, simulated, ticks))
        wall, simulated, _ = time_walk(biped, family, config, plant=make_plant("mujoco", biped, config))
        mujoco.append((wall, simulated))
        yardsticks.append(0.5 * (before + float(np.median(time_aba(biped, family, 5)))))
    out["sim_tick_in_aba_runs"] = [w / n * 1e6 / a for (w, _, n), a in zip(rigid, yardsticks, strict=True)]
    out["realtime_factor_runs"] = [s / w for w, s, _ in rigid]
    out["realtime_factor"] = float(np.median(out["realtime_factor_runs"]))
    out["sim_tick_us"] = _stats([w / n * 1e6 for w, _, n in rigid])
    out["mujoco_realtime_factor_runs"] = [s / w for w, s in mujoco]
    out["mujoco_realtime_factor"] = float(np.median(out["mujoco_realtime_factor_runs"]))
    print(f"steady walking under 'both' at 1 kHz: {out['realtime_factor']:.1f}x real time "
          f"({out['sim_tick_us']['median']:.1f} us per simulated ms); on MuJoCo "
          f"{out['mujoco_realtime_factor']:.1f}x")
    out["sim_tick_stages_us"] = stages = sim_tick_stages(biped, family, config)
    print(f"where a simulated ms goes (us, calls timed one by one, {stages['timer_us']:.2f} us of timer each): "
          f"total {stages['total']:.1f}; controller {stages['controller']:.1f} (compiled call "
          f"{stages['controller_kernel']:.1f}), plant {stages['plant']:.1f} (compiled call "
          f"{stages['plant_kernel']:.1f}), info() {stages['info']:.1f}, loop and log {stages['loop']:.1f}, "
          f"set-up and analysis {stages['outside']:.1f}")

    trials = [time_calls(lambda: push_run(300.0, "both", config=config, biped=biped, family=family))[1]
              for _ in range(3)]
    out["push_trial_s"] = _stats(trials)
    print(f"one push trial (300 N, both, from rest): {out['push_trial_s']['median']:.3f} s")

    if not args.quick:
        sweep = {"config": config, "robot": setup.robot, "family_path": str(setup.family_path)}
        out["sweep_seconds"] = {}
        start = time.perf_counter()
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
        out["map_seconds"], cells = time_map(config, setup.robot, setup.family_path)
        out["map"] = {"phases": list(MAP_PHASES), "directions_deg": list(MAP_DIRECTIONS),
                      "strategies": list(MAP_STRATEGIES), "workers": MAP_WORKERS, "max_push_N": cells}
        print(f"fixed small robustness map ({len(MAP_PHASES)} phases x {len(MAP_DIRECTIONS)} direction x "
              f"{len(MAP_STRATEGIES)} strategies, {MAP_WORKERS} workers): {out['map_seconds']:.1f} s")
        from planar_biped.reference.optimize import optimize_family

        start = time.perf_counter()
        regenerated = optimize_family(biped, config.gait, workers=2)
        out["gaits_seconds"] = time.perf_counter() - start
        out["gaits_p1_star_change"] = abs(regenerated.p1_star - family.p1_star)
        # The family's monomial coefficients are ill-conditioned (they move by ~1e2 for the same
        # gaits); what it gives, q1d over its domain, is the comparison that means something.
        out["gaits_max_position_change_rad"] = family_position_change(regenerated, family)
        print(f"regenerating the nine gaits and the family (2 workers): {out['gaits_seconds']:.1f} s "
              f"(p1* moved by {out['gaits_p1_star_change']:.1e} m, q1d by "
              f"{out['gaits_max_position_change_rad']:.1e} rad)")

    # -- the ratios the targets are stated in
    out["overhead_ratio"] = out["tick_us"]["median"] / (out["model_us"]["median"] + out["qp_raw_us"]["median"])
    out["overhead_ratio_steady"] = out["tick_steady_us"]["median"] / out["model_us"]["median"]
    out["sim_tick_in_aba"] = float(np.median(out["sim_tick_in_aba_runs"]))
    out["realtime_vs_mujoco"] = out["realtime_factor"] / out["mujoco_realtime_factor"]
    out["definitions"] = {
        "tick_us": "AdaptiveController.torque on the ticks of a 600 N push ('both') that reach ProxSuite",
        "tick_steady_us": "AdaptiveController.torque on every tick of a steady walk ('both'): the QP is skipped "
                          "exactly",
        "qp_us": "AccelerationQP.solve_proxsuite in that push run (ProxSuite update + solve with its checks)",
        "qp_raw_us": "bare ProxSuite update + solve, replaying those QPs on one warm-started solver",
        "model_us": "crba + rnea(q, dq, 0) on the stance model as the compiled tick makes them (model.compiled, "
                    "inside one compiled loop)",
        "model_pin_us": "pin.crba + pin.rnea from Python, the Pinocchio path's",
        "overhead_ratio": "tick_us / (model_us + qp_raw_us): a tick that calls ProxSuite against its model "
                          "and ProxSuite calls",
        "overhead_ratio_steady": "tick_steady_us / model_us: a tick whose QP is skipped against its model calls",
        "sim_tick_stages_us": "a steady walk with each stage's calls timed, per tick (planar_biped.bench."
                              "sim_tick_stages)",
        "sim_tick_us": "wall time of a 20-step walk ('both', built-in plant, 1 kHz) per tick, controller included",
        "sim_tick_in_aba": "sim_tick_us / aba_us, run by run: the median of each walk's wall time per tick over "
                           "pin.aba timed just before and after it",
        "realtime_vs_mujoco": "realtime_factor / mujoco_realtime_factor",
    }
    out["targets"] = {}
    for key, op, bound in TARGETS:
        if key in out:
            value = out[key]
            met = value <= bound if op == "<=" else value >= bound if op == ">=" else value < bound
            out["targets"][key] = {"value": value, "target": f"{op} {bound:g}", "met": bool(met)}
    out["load_average_end"] = list(os.getloadavg())
    print(f"overhead_ratio {out['overhead_ratio']:.2f} (steady: {out['overhead_ratio_steady']:.1f} x crba + rnea), "
          f"sim_tick_in_aba {out['sim_tick_in_aba']:.1f}, built-in / MuJoCo {out['realtime_vs_mujoco']:.2f}")
    for key, row in out["targets"].items():
        print(f"  {key:<20} {row['value']:8.2f}  target {row['target']:<7} {'met' if row['met'] else 'MISSED'}")
    out["python"] = platform.python_version()
    out["cpus"] = os.cpu_count()
    cli.write_json(args.json, out, cli.report_provenance(parser, args, biped, family))
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    cli.run(main)
