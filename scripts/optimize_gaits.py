#!/usr/bin/env python
"""Regenerate the nine optimal gaits of section 4.2 and the reference family q1d(p) (12).

Writes the family file (default: the package's planar_biped/robots/biped7_family.npz),
optionally a JSON report, and the gait figures 4-6 of the paper (stick figures, one joint
over (p1, p2), the p1-interpolations).
"""

from __future__ import annotations

import argparse
import time  # noqa: E402
from dataclasses import replace  # noqa: E402

from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.config import DEFAULT  # noqa: E402
from planar_biped.model import Biped  # noqa: E402
from planar_biped.reference.optimize import optimize_family  # noqa: E402
from planar_biped.robots import BIPED7_FAMILY  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="optimize_gaits.py", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=cli.output_file, default=BIPED7_FAMILY,
                        help="family file to write (default: the package's)")
    cli.add_json_option(parser, "a machine-readable report")
    parser.add_argument("--figures", type=cli.optional_output_dir, default="figures",
                        help="directory for figures 4-6 (default: %(default)s); '' to skip")
    parser.add_argument("--impulse-friction-margin", type=cli.number("float", 0.0),
                        default=DEFAULT.gait.impulse_friction_margin, metavar="M",
                        help="keep the landing impulse this far inside the friction cone, |Lx| <= (mu - M) Lz "
                             "(GaitConfig.impulse_friction_margin) [-]")
    args = parser.parse_args(argv)
    figures = args.figures

    config = replace(DEFAULT.gait, impulse_friction_margin=args.impulse_friction_margin)
    biped = Biped()
    t0 = time.perf_counter()
    with tqdm(total=1 + len(config.step_lengths), desc="optimal gaits", unit="gait") as bar:
        def progress(label: str) -> None:
            bar.set_postfix_str(label)
            bar.update()

        family = optimize_family(biped, config, progress=progress)
    total = time.perf_counter() - t0
    path = family.save(args.out)
    preferred = family.gaits[0]
    print(f"preferred gait: p1* = {preferred.step_length:.4f} m, T* = {preferred.duration:.4f} s, "
          f"cost = {preferred.cost:.2f} N^2 m^2 s (paper: 0.462 m, 0.462 s)")
    print(f"active at the optimum: {', '.join(preferred.active)}")
    for g, err in zip(family.gaits, family.fit_errors, strict=True):
        print(f"  L = {g.step_length:.3f} m  cost {g.cost:9.2f}  max violation {g.max_violation:+.1e}  "
              f"{g.solve_seconds:5.2f} s  fit error {err:.2e} rad")
    print(f"total {total:.1f} s; family written to {path}")
    cli.write_json(args.json, {
        "preferred": preferred.summary(),
        "gaits": [dict(g.summary(), family_fit_error=float(e), family_fit_velocity_error=float(v))
                  for g, e, v in zip(family.gaits, family.fit_errors, family.fit_velocity_errors, strict=True)],
        # Worst interpolation error of the family at the nine gaits [rad] (0 at p1* by design).
        "family_fit_error": float(max(family.fit_errors)),
        "paper": {"step_length": 0.462, "duration": 0.462},
        "total_seconds": total, "family_file": str(path)})
    if figures is not None:
        from planar_biped.viz import figures as plots

        for name in plots.save_gait_figures(biped, family, figures):
            print(f"figure: {name}")
    return 0


if __name__ == "__main__":
    cli.run(main)
