#!/usr/bin/env python
"""Fit the gains (omega_n, k1, k2, k3) to the paper's maximum pushes, and explain `both` (docs/protocols.md).

The paper gives its maximum pushes (55 / 235 / 450 / 750 N) but not its gains. This fits
them (objective, weights, search and budget: the settings calibration.*), measures the push
table at the defaults and at the fit, each maximum against each gain one at a time around
both (--figure), then analyses what limits `both` at its maximum and measures the
hypotheses that could bring it to the paper's 750 N. Every push table is a robustness map
of the protocol's phase and direction, its trials run here, on local worker processes
(--workers) or on a Dask cluster (--scheduler); every cell measured is kept in --out at
once, and --resume continues an interrupted calibration.
"""

from __future__ import annotations

import argparse  # noqa: E402
from contextlib import nullcontext  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.control.controller import STRATEGIES  # noqa: E402
from planar_biped.experiments import PAPER_MAX_PUSH  # noqa: E402
from planar_biped.experiments.calibration import (  # noqa: E402
    UNITS,
    Evaluation,
    Tables,
    TableSetup,
    calibrate,
    relative_errors,
    with_gains,
)
from planar_biped.experiments.executors import check_scheduler_address, cluster_executor  # noqa: E402
from planar_biped.experiments.fidelity import BothReport, Row, explain_both  # noqa: E402


def _scheduler(text: str) -> str:
    try:
        return check_scheduler_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="calibrate_gains.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--family", default=None, help="reference family file (default: the robot's)")
    parser.add_argument("--workers", type=cli.number("int", 1), default=1, help="local worker processes")
    parser.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT",
                        help="run the trials on this Dask scheduler's workers instead of locally")
    parser.add_argument("--out", type=cli.output_file, default=Path("calibration.json"), metavar="PATH",
                        help="the calibration file: every cell measured, rewritten after each table")
    parser.add_argument("--resume", action="store_true", help="continue the calibration in --out")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out by a new calibration")
    parser.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity study (and its figure)")
    parser.add_argument("--no-both", action="store_true", help="skip the analysis of `both` and its hypotheses")
    parser.add_argument("--figure", type=cli.output_file, metavar="PATH",
                        help="write the sensitivity figure (PNG)")
    cli.add_json_option(parser)
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    if args.scheduler is not None and args.workers > 1:
        parser.error("--workers is for local processes: with --scheduler the cluster's workers run the trials")
    if args.figure is not None and args.no_sensitivity:
        parser.error("--figure draws the sensitivity study: drop --no-sensitivity")
    if args.robot != "biped7" and not args.no_both:
        parser.error("the hypotheses for `both` are biped7's step lengths and domains: add --no-both for "
                     f"{args.robot} (and mind that the paper's maxima are biped7's)")
    setup = cli.robot_setup(args, family=args.family)
    args.provenance = cli.report_provenance(parser, args, setup.biped, setup.family())
    table_setup = TableSetup(robot=setup.robot, family_path=str(setup.family_path))
    cluster = (cluster_executor(args.scheduler, setup.robot, str(setup.family_path)) if args.scheduler
               else nullcontext(None))
    with cluster as executor, Tables(table_setup, setup.config, workers=args.workers, executor=executor,
                                     out=args.out, resume=args.resume, overwrite=args.overwrite,
                                     progress=lambda line: print("  " + line, flush=True)) as tables:
        result = calibrate(tables, setup.config, with_sensitivity=not args.no_sensitivity, progress=_show)
        report: dict[str, Any] = result.to_json()
        both = None
        if not args.no_both:
            fitted = with_gains(setup.config, result.fit.best.gains)
            both = explain_both(tables, {"default": setup.config, "fit": fitted},
                                args.out.with_name(args.out.name + ".family_local.npz"), STRATEGIES)
            report["both"] = both.to_json()
            report.update(cells=len(tables.cells), trials=tables.trials, wall_seconds=tables.wall_seconds)
        tables.results = report
        tables.save()
        tables.remove_table_file()
    _print(report)
    if both is not None:
        _print_both(both, report)
    if args.figure is not None:
        from planar_biped.viz.figures import figure_sensitivity

        figure_sensitivity(result, args.figure, provenance=args.provenance)
        print(f"figure: {args.figure}")
    cli.write_json(args.json, report, args.provenance)
    return 0


def _show(e: Evaluation) -> None:
    gains = ", ".join(f"{n} {v:g}" for n, v in e.gains.items())
    pushes = " / ".join(f"{v:.0f}" for v in e.max_push_N.values())
    print(f"{e.stage:>5} x{e.step:.3g}: {gains} -> {pushes} N, J = {e.objective:.4f}", flush=True)


def _print(report: dict[str, Any]) -> None:
    strategies = list(PAPER_MAX_PUSH)
    fit, default = report["fit"], report["default"]
    print("\nmaximum recoverable push [N] (forward, mid-step, commanded verdict)")
    print(f"{'':<28}" + "".join(f"{s:>14}" for s in strategies))
    print(f"{'paper':<28}" + "".join(f"{PAPER_MAX_PUSH[s]:>14.0f}" for s in strategies))
    for name, row in (("defaults", default), ("fit", fit)):
        errors = relative_errors(row["max_push_N"])
        cells = "".join(f"{row['max_push_N'][s]:>7.0f} ({100 * errors[s]:+4.0f}%)" for s in strategies)
        print(f"{name:<28}{cells}")
    print("fitted gains: " + ", ".join(f"{n} = {v:g} {UNITS[n]}" for n, v in fit["gains"].items())
          + f" (J = {fit['objective']:.4f})")
    print("the fitted table again: python scripts/push_sweep.py --workers 2 "
          + " ".join(f"--set control.{n}={v:g}" for n, v in fit["gains"].items()))
    search = report["search"]
    print(f"search: {search['tables']} gain sets measured, stopped at the {search['stop']}; "
          f"{report['cells']} cells, {report['trials']} trials, wall time {report['wall_seconds']:.0f} s")


def _rows(rows: list[Row]) -> str:
    return ", ".join(f"{r.name} ({r.value:+.3g})" for r in rows) or "-"


def _print_both(both: BothReport, report: dict[str, Any]) -> None:
    for centre, by in both.failing.items():
        print(f"\nat the {centre} gains, the push just above each maximum:")
        for s, f in by.items():
            p2 = ", ".join(f"{p / f.T_star_s:.3f}" for p, t in zip(f.touchdown_p2_s, f.touchdowns_s, strict=True)
                           if t > f.push_end_s)
            print(f"  {s:<5} {f.force_N:7.1f} N fails {f.when} (t = {f.failure_t_s:.4f} s, "
                  f"{f.touchdowns_before_failure} touchdowns after the push before it; p2/T* at each touchdown "
                  f"after the push: {p2 or '-'})")
            print(f"        active before: {_rows(f.active_before)}; at the failure: {_rows(f.at_failure)}")
            print(f"        p1 {f.p1_range_m[0]:.4f}-{f.p1_range_m[1]:.4f} m (gaits {f.gaits_range_m[0]:g}-"
                  f"{f.gaits_range_m[1]:g} m, fit error there {f.fit_error_rad:.3f} rad), pace "
                  f"{f.pace_range[0]:.3f}-{f.pace_range[1]:.3f}, tracking error at the failure "
                  f"{f.tracking_error_at_failure_rad or 0.0:.2e} rad")
    for centre, results in both.hypotheses.items():
        base = report[centre]["max_push_N"]
        print(f"\nhypotheses, on top of the {centre} gains: maximum push [N]")
        print(f"{'':<48}" + "".join(f"{s:>8}" for s in STRATEGIES))
        print(f"{'(none)':<48}" + "".join(f"{base[s]:>8.0f}" for s in STRATEGIES))
        for h in results:
            print(f"{h.hypothesis.name:<48}" + "".join(f"{h.max_push_N[s]:>8.0f}" for s in STRATEGIES))
        f = both.exact_family.get(centre)
        if f is not None:
            p2 = ", ".join(f"{p / f.T_star_s:.3f}" for p, t in zip(f.touchdown_p2_s, f.touchdowns_s, strict=True)
                           if t > f.push_end_s)
            print(f"with the family exact at five gaits, `both` at {f.force_N:.0f} N fails {f.when}: {f.reason}; "
                  f"p2/T* at the touchdowns after the push {p2}; tracking error "
                  f"{f.tracking_error_at_failure_rad or 0.0:.2e} rad")


if __name__ == "__main__":
    cli.run(main)
