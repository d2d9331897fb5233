#!/usr/bin/env python
"""Write docs/viewer.png: the meshcat viewer during the protocol's 600 N push on strategy 'both'.

The run is ``experiments.push_run`` (3rd step, 25 ms at the trunk's centre of mass); the frame
shown is one where the push arrow is drawn.  Headless Chromium (/usr/bin/chromium) renders the
live viewer (bound to 127.0.0.1) from the side, the camera closer than play.py's default so the
robot fills the picture, with the footprints of the earlier steps behind it. With --robot, another
robot (docs/viewer_NAME.png by default; the camera and the default force scaled to its size).
"""

from __future__ import annotations

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from planar_biped import (
    cli,  # first: limits BLAS threads before numpy loads
    experiments,  # noqa: E402
)
from planar_biped.config import REFERENCE_LEG_LENGTH  # noqa: E402
from planar_biped.provenance import stamp_png  # noqa: E402
from planar_biped.viz import BipedScene, LocalServer, resample  # noqa: E402
from planar_biped.viz.browser import launch  # noqa: E402

DOCS = Path(__file__).resolve().parent.parent / "docs"
#: biped7's picture: a 600 N push, the camera 1.35 m from the robot's plane aiming 0.66 m up [N, m];
#: another robot's push scales with its mass (biped7's is REFERENCE_MASS), the camera with its leg.
FORCE, DISTANCE, HEIGHT, REFERENCE_MASS = 600.0, 1.35, 0.66, 40.0


def main(argv: list[str] | None = None) -> int:
    parser = cli.Parser(prog="viewer_png.py", description=__doc__.splitlines()[0])
    cli.add_robot_option(parser)
    parser.add_argument("--out", type=cli.output_file, default=None,
                        help="PNG file to write (default: docs/viewer.png, docs/viewer_NAME.png for another robot)")
    parser.add_argument("--force", type=cli.number("float", 0.0, inclusive=False), default=None,
                        help="push force [N], > 0 (default: 600 N for biped7, scaled by mass for another robot)")
    parser.add_argument("--strategy", choices=cli.STRATEGIES, default="both",
                        help="adaptation strategy")
    parser.add_argument("--phase", type=cli.number("float", 0.0, high=1.0), default=1.0,
                        help="which of the frames showing the arrow, from 0 (first) to 1 (last) [-]")
    parser.add_argument("--distance", type=float, default=None,
                        help="camera distance to the robot's plane [m] (default: 1.35 m for biped7's leg, scaled)")
    parser.add_argument("--height", type=float, default=None,
                        help="height the camera aims at [m] (default: 0.66 m for biped7's leg, scaled)")
    parser.add_argument("--size", type=int, nargs=2, default=(1000, 700), metavar=("W", "H"),
                        help="picture size [px]")
    cli.add_json_option(parser, "what was rendered")
    cli.add_config_options(parser)
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    setup = cli.robot_setup(args)
    biped, config, family = setup.biped, setup.config, setup.family()
    scale = biped.leg_length / REFERENCE_LEG_LENGTH
    out = args.out or (DOCS / ("viewer.png" if biped.name == "biped7" else f"viewer_{biped.name}.png"))
    force = args.force or round(FORCE * biped.mass / REFERENCE_MASS)
    distance, aim = args.distance or DISTANCE * scale, args.height or HEIGHT * scale
    result = experiments.push_run(force, strategy=args.strategy, config=config, biped=biped, family=family)
    pb = resample(biped, result.log)
    shown = np.flatnonzero(np.linalg.norm(pb.push, axis=1) > 0)
    k = int(shown[int(round(args.phase * (len(shown) - 1)))])
    width, height = args.size
    with LocalServer() as server:
        BipedScene(biped, server.visualizer, camera_distance=distance, camera_height=aim).load(pb, play=False)
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(server.web_url)
            # A robot drawn by meshes (G1's 20 MB of STL) takes seconds to parse, and the scene's
            # later commands (the grid hidden first) land only after: wait for those too.
            page.wait_for_function("() => window.viewer && viewer.animator.actions.length > 0 "
                                   "&& !viewer.scene_tree.find(['Grid']).object.visible", timeout=120_000)
            page.add_style_tag(content=".dg { display: none !important; }")  # meshcat's "Open Controls" bar
            page.evaluate("t => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }",
                          pb.frame_time(k))
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            page.screenshot(path=out)
            browser.close()
    provenance = cli.report_provenance(parser, args, biped, family)
    stamp_png(out, provenance)
    verdict = "recovered" if result.recovered else f"not recovered ({result.reason})"
    print(f"wrote {out}: {biped.name}, {force:g} N push, {args.strategy}, {verdict}; frame {k} of {pb.n_frames} "
          f"(t = {pb.t[k]:.3f} s)")
    cli.write_json(args.json, {"robot": biped.name, "file": str(out), "force_N": force, "strategy": args.strategy,
                               "recovered": result.recovered, "frame": k, "t": float(pb.t[k])}, provenance)
    return 0


if __name__ == "__main__":
    cli.run(main)
