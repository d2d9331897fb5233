#!/usr/bin/env python
"""Regenerate the paper's figures 4 to 8 from the committed reference family into figures/.

fig4_gaits.png, fig5_joint_surface.png, fig6_interpolation.png (the gaits and the family),
fig7_push600.png (a 600 N forward push under strategy 'both'; if 'both' does not recover it,
the largest of 550, 500, ... N that it does, said in the title and the JSON) and
fig8_hole.png (the hole: the reference of (16) moved, and the instantaneous switch of p1).
"""

from __future__ import annotations

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from planar_biped import cli  # first: limits BLAS threads before numpy loads
from planar_biped.config import DEFAULT  # noqa: E402
from planar_biped.experiments import hole_run, push_run  # noqa: E402
from planar_biped.viz import figures as plots  # noqa: E402

#: Forces tried for figure 7, in order [N]: the paper's 600 N, then down in 50 N steps.
PUSH_FORCES = tuple(float(f) for f in range(600, 0, -50))


def _push_numbers(result, family) -> dict:
    """How p1, the pace and the steps taken respond to the push (the paper: +5 mm, +40 %)."""
    log = result.log
    p, dp = log.controller["p"], log.controller["dp"]
    touchdowns = log.touchdowns()
    times = np.array([e.t for e in touchdowns])
    steps = []
    for k, e in enumerate(touchdowns):
        i = max(int(np.searchsorted(log.t, e.t)) - 1, 0)  # last tick before the impact
        steps.append({"t": float(e.t), "step_length_m": float(e.info.get("step", np.nan)),
                      "duration_s": float(times[k] - (times[k - 1] if k else 0.0)),
                      "p1_minus_p1_star_m": float(p[i, 0] - family.p1_star), "pace": float(dp[i, 1])})
    return {"force_N": result.force, "impulse_Ns": result.impulse, "recovered": result.recovered,
            "reason": result.reason, "steps_after_push": result.steps_after_push,
            "p1_peak_minus_p1_star_m": float(np.max(p[:, 0]) - family.p1_star),
            "p1_min_minus_p1_star_m": float(np.min(p[:, 0]) - family.p1_star),
            "pace_peak": float(np.max(dp[:, 1])), "pace_min": float(np.min(dp[:, 1])),
            "commanded_violation": result.commanded_violation, "physical_violation": result.physical_violation,
            "events": [(e.kind, float(e.t)) for e in log.events if e.kind != "touchdown"], "touchdowns": steps}


def push_figure(out: Path, biped, family, forces=PUSH_FORCES, name: str = "fig7_push600.png", config=DEFAULT,
                provenance=None):
    """Figure 7 for the first force in ``forces`` [N] that strategy 'both' recovers (``config``: every setting).

    Returns:
        (matplotlib.figure.Figure, dict): the figure, written to ``out / name``, and a summary
        (force used, forces tried, the response of p1 and the pace, the steps taken).
    """
    tried, first = [], None
    for force in forces:
        result = push_run(force, "both", config=config, biped=biped, family=family)
        first = first or result
        tried.append({"force_N": force, "recovered": result.recovered, "reason": result.reason})
        if result.recovered:
            break
    else:
        result = first  # nothing recovered: show the requested force, so the failure can be seen
    title = None
    if result.force != forces[0]:
        title = (f"Fig. 7: {result.force:.0f} N forward push for {result.duration:.3f} s "
                 f"({result.impulse:.1f} N s), strategy 'both': "
                 + ("recovered" if result.recovered else f"NOT recovered ({result.reason})")
                 + f"\n(largest force recovered of {', '.join(f'{f:.0f}' for f in forces)} N; "
                 f"{forces[0]:.0f} N is not: {tried[0]['reason']})")
    fig = plots.figure_push(biped, family, result, out / name, config=config, title=title, provenance=provenance)
    summary = _push_numbers(result, family)
    summary.update(requested_force_N=forces[0], tried=tried, file=str(out / name))
    return fig, summary


def hole_figure(out: Path, biped, family, n_steps: int = 8, delta: float = 0.10, name: str = "fig8_hole.png",
                config=DEFAULT, provenance=None):
    """Figure 8: the reference of (16) moved by ``delta`` [m], beside the instantaneous switch.

    Returns:
        (matplotlib.figure.Figure, dict): the figure, written to ``out / name``, and a summary
        of both runs.
    """
    smooth = hole_run(delta, "reference", n_steps, config=config, biped=biped, family=family)
    instant = hole_run(delta, "instant", n_steps, config=config, biped=biped, family=family)
    fig = plots.figure_hole(biped, family, smooth, out / name, instant=instant, config=config, provenance=provenance)

    def summary(r) -> dict:
        return {"mode": r.mode, "p1_target_m": r.p1_target, "p1_final_m": r.p1_final,
                "convergence_seconds": r.convergence_seconds, "violations": r.violations,
                "tracking_error_rad": r.tracking_error_rad, "fell": r.fell,
                "pace_min": float(np.min(r.log.controller["dp"][:, 1])),
                "step_lengths_m": [float(e.info.get("step", np.nan)) for e in r.log.touchdowns()]}

    return fig, {"reference": summary(smooth), "instant": summary(instant), "file": str(out / name)}


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="make_figures.py", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    cli.add_robot_option(parser)
    parser.add_argument("--out", type=cli.output_dir, default=None,
                        help="output directory (default: figures/, or figures/NAME for another robot than biped7)")
    parser.add_argument("--family", type=Path, default=None, help="reference family (default: the robot's)")
    cli.add_json_option(parser, "a machine-readable summary")
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    report: dict = {}
    setup = cli.robot_setup(args, family=args.family)
    biped, family, config = setup.biped, setup.family(), setup.config
    out = args.out or cli.output_dir("figures" if biped.name == "biped7" else f"figures/{biped.name}")
    provenance = cli.report_provenance(parser, args, biped, family)
    with tqdm(total=3, desc="figures", unit="fig") as bar:
        bar.set_postfix_str("4-6: gaits and family")
        report["gait_figures"] = [str(p) for p in plots.save_gait_figures(biped, family, out, provenance)]
        bar.update()
        bar.set_postfix_str("7: push")
        _, report["push"] = push_figure(out, biped, family, config=config, provenance=provenance)
        bar.update()
        bar.set_postfix_str("8: hole")
        _, report["hole"] = hole_figure(out, biped, family, config=config, provenance=provenance)
        bar.update()
    report["seconds"] = time.perf_counter() - start
    push = report["push"]
    if push["force_N"] != push["requested_force_N"]:
        print(f"note: 'both' does not recover {push['requested_force_N']:.0f} N; figure 7 shows "
              f"{push['force_N']:.0f} N")
    print(f"push {push['force_N']:.0f} N: {push['reason']}; p1 peak {push['p1_peak_minus_p1_star_m'] * 1e3:+.1f} mm, "
          f"pace peak {push['pace_peak']:.3f} (paper: +5 mm, +40 %)")
    for t in push["touchdowns"]:
        print(f"  touchdown t={t['t']:.3f} s: step {t['step_length_m']:.4f} m in {t['duration_s']:.3f} s, "
              f"p1 - p1* {t['p1_minus_p1_star_m'] * 1e3:+.1f} mm, pace {t['pace']:.3f}")
    for mode in ("reference", "instant"):
        h = report["hole"][mode]
        print(f"hole ({mode}): p1 {h['p1_final_m']:.4f} m (target {h['p1_target_m']:.4f}), converged in "
              f"{h['convergence_seconds']:.3f} s, tracking error {h['tracking_error_rad']['between_impacts']:.1e} rad "
              f"between impacts, {h['tracking_error_rad']['at_impacts']:.1e} rad at impacts")
    for path in [*report["gait_figures"], push["file"], report["hole"]["file"]]:
        print(f"figure: {path}")
    print(f"total {report['seconds']:.1f} s")
    cli.write_json(args.json, report, provenance)
    return 0


if __name__ == "__main__":
    cli.run(main)
