#!/usr/bin/env python
"""Regenerate the nine optimal gaits of section 4.2 and the reference family q1d(p) (12).

Writes the robot's family file (default: the one beside its description, e.g. the package's
planar_biped/robots/biped7_family.npz or g1_family.npz), optionally a JSON report, and the
gait figures 4-6 of the paper (stick figures, one joint over (p1, p2), the p1-interpolations).
"""

from __future__ import annotations

import argparse
import time  # noqa: E402

from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.reference.optimize import optimize_family, optimize_preferred  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="optimize_gaits.py", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    cli.add_robot_option(parser)
    parser.add_argument("--out", type=cli.output_file, default=None,
                        help="family file to write (default: the robot's, beside its description)")
    cli.add_json_option(parser, "a machine-readable report")
    parser.add_argument("--preferred-only", action="store_true",
                        help="optimise the preferred gait alone (a first look at a new robot): no family is written")
    parser.add_argument("--figures", type=cli.optional_output_dir, default=argparse.SUPPRESS,
                        help="directory for figures 4-6 (default: figures/, or figures/NAME for another robot "
                             "than biped7); '' to skip")
    cli.add_config_options(parser, family=None)
    args = parser.parse_args(argv)
    setup = cli.robot_setup(args)
    if "figures" in vars(args):
        figures = args.figures
    else:
        figures = cli.output_dir("figures" if setup.biped.name == "biped7" else f"figures/{setup.biped.name}")
    biped, config = setup.biped, setup.config.gait
    out = args.out or setup.family_path
    robot = dict(biped.summary(), speed_m_s=config.speed, step_lengths_m=list(config.step_lengths))
    t0 = time.perf_counter()
    if args.preferred_only:
        gait = optimize_preferred(biped, config)
        print(f"{biped.name}: preferred gait at {config.speed:.3f} m/s: p1* = {gait.step_length:.4f} m, "
              f"T* = {gait.duration:.4f} s, cost = {gait.cost:.2f} N^2 m^2 s, in {gait.solve_seconds:.1f} s; "
              f"active: {', '.join(gait.active)}")
        cli.write_json(args.json, {"robot": robot, "preferred": gait.summary(),
                                   "total_seconds": time.perf_counter() - t0},
                       cli.report_provenance(parser, args, biped, simulates=False))
        return 0
    with tqdm(total=1 + len(config.step_lengths), desc=f"optimal gaits ({biped.name})", unit="gait") as bar:
        def progress(label: str) -> None:
            bar.set_postfix_str(label)
            bar.update()

        family = optimize_family(biped, config, progress=progress)
    total = time.perf_counter() - t0
    # The family records what made it; the report and figures add the file's hash.
    path = family.save(out, cli.report_provenance(parser, args, biped, simulates=False))
    provenance = cli.report_provenance(parser, args, biped, path, simulates=False)
    preferred = family.gaits[0]
    print(f"{biped.name}: preferred gait at {config.speed:.3f} m/s: p1* = {preferred.step_length:.4f} m, "
          f"T* = {preferred.duration:.4f} s, cost = {preferred.cost:.2f} N^2 m^2 s (paper's robot: 0.462 m, 0.462 s)")
    print(f"active at the optimum: {', '.join(preferred.active)}")
    for g, err in zip(family.gaits, family.fit_errors, strict=True):
        print(f"  L = {g.step_length:.3f} m  cost {g.cost:9.2f}  max violation {g.max_violation:+.1e}  "
              f"{g.solve_seconds:5.2f} s  fit error {err:.2e} rad")
    print(f"total {total:.1f} s; family written to {path}")
    cli.write_json(args.json, {
        "robot": robot,
        "preferred": preferred.summary(),
        "gaits": [dict(g.summary(), family_fit_error=float(e), family_fit_velocity_error=float(v))
                  for g, e, v in zip(family.gaits, family.fit_errors, family.fit_velocity_errors, strict=True)],
        # Worst interpolation error of the family at the nine gaits [rad] (0 at p1* by design).
        "family_fit_error": float(max(family.fit_errors)),
        "paper": {"step_length": 0.462, "duration": 0.462},
        "total_seconds": total, "family_file": str(path)}, provenance)
    if figures is not None:
        from planar_biped.viz import figures as plots

        for name in plots.save_gait_figures(biped, family, figures, provenance):
            print(f"figure: {name}")
    return 0


if __name__ == "__main__":
    cli.run(main)
