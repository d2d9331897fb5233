#!/usr/bin/env python
"""Write docs/viewer.png: the meshcat viewer showing the biped mid-step on its preferred gait.

The pose is the committed reference family's q1d(p1*, p2) (a kinematic replay of one step,
no controller needed); headless Chromium (/usr/bin/chromium) renders the live viewer.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from planar_biped.family import load_family
from planar_biped.model import NQ1, Biped
from planar_biped.simulate import SimLog, State
from planar_biped.viz import BipedScene, LocalServer, resample

CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]


def nominal_step_log(biped: Biped, dt: float = 1e-3) -> SimLog:
    """One step of the preferred gait as a SimLog; CoP from inverse dynamics of the reference."""
    family = load_family(biped=biped)
    t = np.arange(0.0, family.T_star, dt)
    q1 = np.array([family.positions(family.p1_star, p2) for p2 in t])
    dq1 = np.gradient(q1, dt, axis=0)
    ddq1 = np.gradient(dq1, dt, axis=0)
    stance = biped.stance["left"]
    wrench = np.array([stance.inverse_dynamics(q, dq, ddq)[1] for q, dq, ddq in zip(q1, dq1, ddq1, strict=True)])
    cop = np.array([biped.cop(w) for w in wrench])
    n = len(t)
    return SimLog(t=t, side=np.full(n, "left"), x_sole=np.zeros(n), q1=q1, dq1=dq1, u=np.zeros((n, NQ1)),
                  wrench=wrench, cop=cop, push=np.zeros((n, 2)), violation=np.zeros(n, bool), events=[],
                  controller={}, final=State("left", 0.0, q1[-1], dq1[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "viewer.png"))
    parser.add_argument("--phase", type=float, default=0.35, help="fraction of the step shown")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    biped = Biped()
    pb = resample(biped, nominal_step_log(biped))
    k = int(round(args.phase * (pb.n_frames - 1)))
    with LocalServer() as server:
        BipedScene(biped, server.visualizer, follow=False).load(pb, play=False)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 900, "height": 700})
            page.goto(server.web_url)
            page.wait_for_function("() => window.viewer && viewer.animator.actions.length > 0")
            page.evaluate("t => { viewer.animator.play(); viewer.animator.pause(); viewer.animator.seek(t); }",
                          pb.frame_time(k))
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
    print(f"wrote {args.out} (frame {k} of {pb.n_frames})")


if __name__ == "__main__":
    main()
