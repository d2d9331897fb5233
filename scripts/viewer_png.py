#!/usr/bin/env python
"""Write docs/viewer.png: the meshcat viewer during DESIGN.md's 600 N push on strategy 'both'.

The run is ``experiments.push_run`` (3rd step, 25 ms at the trunk's centre of mass); the frame
shown is one where the push arrow is drawn.  Headless Chromium (/usr/bin/chromium) renders the
live viewer (bound to 127.0.0.1) from the side, the camera closer than play.py's default so the
robot fills the picture, with the footprints of the earlier steps behind it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from planar_biped import experiments
from planar_biped.viz import BipedScene, LocalServer, resample

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "viewer.png"),
                        help="PNG file to write")
    parser.add_argument("--force", type=float, default=600.0, help="push force [N], > 0")
    parser.add_argument("--strategy", choices=("none", "p1", "p2", "both"), default="both",
                        help="adaptation strategy")
    parser.add_argument("--phase", type=float, default=1.0,
                        help="which of the frames showing the arrow, from 0 (first) to 1 (last) [-]")
    parser.add_argument("--distance", type=float, default=1.35, help="camera distance to the robot's plane [m]")
    parser.add_argument("--height", type=float, default=0.66, help="height the camera aims at [m]")
    parser.add_argument("--size", type=int, nargs=2, default=(1000, 700), metavar=("W", "H"),
                        help="picture size [px]")
    args = parser.parse_args()
    if not (np.isfinite(args.force) and args.force > 0):
        parser.error(f"--force must be a positive number of newtons, got {args.force}")
    if not 0.0 <= args.phase <= 1.0:
        parser.error(f"--phase must be in [0, 1], got {args.phase}")
    from playwright.sync_api import sync_playwright

    biped, _ = experiments.load_setup()
    result = experiments.push_run(args.force, strategy=args.strategy)
    pb = resample(biped, result.log)
    shown = np.flatnonzero(np.linalg.norm(pb.push, axis=1) > 0)
    k = int(shown[int(round(args.phase * (len(shown) - 1)))])
    width, height = args.size
    with LocalServer() as server:
        BipedScene(biped, server.visualizer, camera_distance=args.distance,
                   camera_height=args.height).load(pb, play=False)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(server.web_url)
            page.wait_for_function("() => window.viewer && viewer.animator.actions.length > 0")
            page.add_style_tag(content=".dg { display: none !important; }")  # meshcat's "Open Controls" bar
            page.evaluate("t => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }",
                          pb.frame_time(k))
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
    verdict = "recovered" if result.recovered else f"not recovered ({result.reason})"
    print(f"wrote {args.out}: {args.force:g} N push, {args.strategy}, {verdict}; frame {k} of {pb.n_frames} "
          f"(t = {pb.t[k]:.3f} s)")


if __name__ == "__main__":
    main()
