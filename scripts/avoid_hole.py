#!/usr/bin/env python
"""Avoid a hole (section 5.2): lengthen the step by --delta from the start of the 3rd step.

Runs the paper's choice (the reference of (16) moves from p1* to p1* + delta) and, for
comparison, the alternative it argues against (p1 itself switched instantaneously).
"""

from __future__ import annotations

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.experiments import HoleResult, hole_run  # noqa: E402


def _summary(result: HoleResult) -> dict:
    return {"mode": result.mode, "delta": result.delta, "p1_target": result.p1_target,
            "p1_final": result.p1_final, "convergence_seconds": result.convergence_seconds,
            "violations": result.violations, "tracking_error_rad": result.tracking_error_rad,
            "fell": result.fell}


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="avoid_hole.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--delta", type=float, default=0.10,
                        help="step-length change [m]; p1* + delta must stay in the family's domain")
    parser.add_argument("--steps", type=cli.number("int", 4), default=8, help="steps to simulate, >= 4")
    parser.add_argument("--strategy", default="both", choices=cli.STRATEGIES)
    cli.add_json_option(parser)
    parser.add_argument("--figure", type=cli.output_file, metavar="PATH", help="write the paper's figure 8 (PNG)")
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    setup = cli.robot_setup(args)
    config, biped, family = setup.config, setup.biped, setup.family()
    provenance = cli.report_provenance(parser, args, biped, family)
    smooth = hole_run(args.delta, "reference", args.steps, args.strategy, config, biped, family)
    instant = hole_run(args.delta, "instant", args.steps, args.strategy, config, biped, family)
    for r in (smooth, instant):
        err = r.tracking_error_rad
        print(f"{r.mode:>9}: p1 {r.p1_final:.4f} m (target {r.p1_target:.4f}), converged in "
              f"{r.convergence_seconds:.3f} s, {r.violations} violating ticks, tracking error "
              f"{err['between_impacts']:.2e} rad between impacts, {err['at_impacts']:.2e} rad at impacts"
              + (f", FELL: {r.fell}" if r.fell else ""))
    if args.figure:
        from planar_biped.viz.figures import figure_hole

        figure_hole(biped, family, smooth, args.figure, instant=instant, config=config, provenance=provenance)
        print(f"wrote {args.figure}")
    cli.write_json(args.json, {"robot": biped.name} | _summary(smooth) | {"instant_switch": _summary(instant)},
                   provenance)
    return 0


if __name__ == "__main__":
    cli.run(main)
