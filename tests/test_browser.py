"""The meshcat playback as a browser shows it: headless Chromium driven by Playwright.

For the standalone HTML file and for the live server, the animation is sought to given
frames and the world matrices of the robot's visual objects in the page's three.js scene
are compared with Pinocchio's placements (joint placement times the visual origin from
the geometry model) for the same frames.  A screenshot must show the links' colours where
the camera projects the links, and elsewhere once the robot has moved.

The test needs /usr/bin/chromium (``.ci/run`` installs it); without it it fails, it does not skip.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from planar_biped.viz import COP_NODE, PUSH_NODE, BipedScene, LocalServer, Playback, collapse_log, resample, write_html

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]
VIEWPORT = {"width": 800, "height": 600}
#: Frames compared: the start, mid-collapse (during the push window's hold) and the end.
FRAMES = (0, 12, 35)
#: float32 keyframes in three.js: ~1e-7 relative on positions of about 1 m.
POSE_TOL = 1e-6
#: Hue [deg] of the URDF's link colours: trunk blue (0.2, 0.4, 0.8), left leg orange, right leg green.
LINK_HUES = {"trunk": 220.0, "left": 22.0, "right": 120.0}


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} not found: install Debian's chromium (`apt-get install -y chromium`, as .ci/run "
                    "does); this test drives that browser and must not be skipped.")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def collapse(biped):
    return collapse_log(biped)


def _open(browser, url: str):
    page = browser.new_page(viewport=VIEWPORT)
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url)
    page.wait_for_function("() => window.viewer && viewer.animator && viewer.animator.actions.length > 0",
                           timeout=20000)
    # play() activates the clip actions (a scene loaded with play=False has none active), pause()
    # stops the clock: from then on only seek() moves the animation.
    page.evaluate("() => { viewer.animator.play(); viewer.animator.pause(); }")
    return page, requests


def _seek(page, pb: Playback, k: int) -> None:
    page.evaluate("t => { viewer.animator.seek(t); viewer.scene.updateMatrixWorld(true); }", pb.frame_time(k))
    # Two animation frames: the seek marks the scene dirty, the next one renders it.
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _matrices(page, paths: list[list[str]]) -> list[np.ndarray]:
    """World matrices (three.js, column-major elements) of scene-tree paths."""
    js = "paths => paths.map(p => Array.from(viewer.scene_tree.find(p).object.matrixWorld.elements))"
    elements = page.evaluate(js, paths)
    return [np.array(e).reshape(4, 4).T for e in elements]


def _pinocchio_placements(scene: BipedScene, q: np.ndarray) -> dict[str, np.ndarray]:
    """Visual object name -> world pose from Pinocchio: joint placement composed with the visual origin."""
    model = scene.biped.full
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    out = {}
    for g in scene.geom_model.geometryObjects:
        M = (data.oMi[g.parentJoint] * g.placement).homogeneous
        out[g.name] = M @ np.diag([*g.meshScale, 1.0])
    return out


def _check_poses(page, scene: BipedScene, pb: Playback) -> float:
    """Largest |three.js pose - Pinocchio pose| over FRAMES and links; asserts it is below POSE_TOL."""
    names = scene.node_names()
    paths = [[p for p in f"meshcat/{names[n]}/<object>".split("/") if p] for n in names]
    camera_x = scene.camera_x(pb)
    worst = 0.0
    for k in FRAMES:
        _seek(page, pb, k)
        scene_M, root_M, *links = _matrices(page, [[], ["meshcat"], *paths])
        # three.js's scene is y-up (rotated -90 deg about x); "/meshcat" is the world frame, shifted
        # so the camera follows the robot (viz.BipedScene.root_transform).
        root = np.linalg.inv(scene_M) @ root_M
        assert np.abs(root - scene.root_transform(camera_x[k])).max() < POSE_TOL
        overlays = page.evaluate("nodes => nodes.map(n => viewer.scene_tree.find(['meshcat', ...n.split('/')])"
                                 ".object.visible)", [PUSH_NODE, COP_NODE])
        assert overlays == [bool(np.any(pb.push[k])), bool(np.isfinite(pb.cop[k]))], f"frame {k}: overlays {overlays}"
        expected = _pinocchio_placements(scene, pb.q[k])
        for name, M in zip(names, links, strict=True):
            in_world = np.linalg.inv(root_M) @ M
            err = float(np.abs(in_world - expected[name]).max())
            assert err < POSE_TOL, f"frame {k}, {name}: browser pose differs from Pinocchio's by {err:.2e}"
            worst = max(worst, err)
    return worst


def _hues(png: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Hue [deg] and saturation [-] of every pixel of a PNG (vectorised HSV)."""
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0
    flat = rgb.reshape(-1, 3)
    mx, mn = flat.max(axis=1), flat.min(axis=1)
    sat = np.where(mx > 0, (mx - mn) / np.where(mx > 0, mx, 1), 0.0)
    r, g, b = flat.T
    d = np.where(mx > mn, mx - mn, 1.0)
    hue = np.select([mx == r, mx == g], [((g - b) / d) % 6, (b - r) / d + 2], (r - g) / d + 4) * 60.0
    shape = rgb.shape[:2]
    return hue.reshape(shape), sat.reshape(shape)


def _mask(hue: np.ndarray, sat: np.ndarray, link: str) -> np.ndarray:
    diff = np.abs((hue - LINK_HUES[link] + 180.0) % 360.0 - 180.0)
    return (sat > 0.35) & (diff < 15.0)


def _project(page, scene: BipedScene, pb: Playback, k: int, point: np.ndarray) -> np.ndarray:
    """Pixel (column, row) of a world point at frame k, through the page's camera."""
    p = scene.root_transform(scene.camera_x(pb)[k]) @ np.append(point, 1.0)
    # meshcat's scene rotation: three.js (x, y, z) = world (x, z, -y).
    three = [p[0], p[2], -p[1]]
    ndc = page.evaluate("p => { const v = viewer.camera.position.clone().set(p[0], p[1], p[2]);"
                        " viewer.camera.updateMatrixWorld(); v.project(viewer.camera); return [v.x, v.y]; }", three)
    return np.array([(ndc[0] + 1) / 2 * VIEWPORT["width"], (1 - ndc[1]) / 2 * VIEWPORT["height"]])


def _check_drawn(page, scene: BipedScene, pb: Playback) -> dict[str, int]:
    """The robot's colours are on screen where the links project, and they move with the robot."""
    first, last = FRAMES[0], FRAMES[-1]
    counts, centres = {}, {}
    for k in (first, last):
        _seek(page, pb, k)
        hue, sat = _hues(page.screenshot())
        trunk = _mask(hue, sat, "trunk")
        for link in LINK_HUES:
            counts[f"{link}@{k}"] = int(_mask(hue, sat, link).sum())
            assert counts[f"{link}@{k}"] > 300, f"frame {k}: only {counts[f'{link}@{k}']} pixels of the {link} colour"
        centre = _pinocchio_placements(scene, pb.q[k])["trunk_0"][:3, 3]
        col, row = np.round(_project(page, scene, pb, k, centre)).astype(int)
        assert trunk[row - 2:row + 3, col - 2:col + 3].all(), f"frame {k}: trunk not drawn at its projection"
        centres[k] = (col, row)
        rows, cols = np.nonzero(trunk)
        # The trunk's blue blob is centred on the projected trunk centre (a box seen from the side).
        assert np.hypot(cols.mean() - col, rows.mean() - row) < 15.0
    # Where the trunk was at the start there is no trunk once the robot has collapsed.
    col, row = centres[first]
    assert np.hypot(*np.subtract(centres[first], centres[last])) > 50.0
    assert not trunk[row - 2:row + 3, col - 2:col + 3].any(), "the trunk is still drawn where it started"
    return counts


def test_standalone_html(browser, biped, collapse, tmp_path: Path):
    html = tmp_path / "collapse.html"
    pb = write_html(biped, collapse, html)
    assert pb.n_frames > max(FRAMES)
    page, requests = _open(browser, html.as_uri())
    # Standalone: every request is the file itself or an inlined data: URI.
    assert all(u.startswith(("file:", "data:")) for u in requests), requests
    with LocalServer() as server:  # the scene object only (its server is not what the page shows)
        scene = BipedScene(biped, server.visualizer)
    worst = _check_poses(page, scene, pb)
    counts = _check_drawn(page, scene, pb)
    print(f"standalone HTML: max pose error {worst:.2e}; link pixels {counts}")
    page.close()


def _listeners(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp[6]) of the sockets listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A = LISTEN
                found.append(address)
    return found


def test_live_server(browser, biped, collapse):
    pb = resample(biped, collapse)
    with LocalServer() as server:
        for url in (server.web_url, server.zmq_url):
            port = int(url.rsplit(":", 1)[1].split("/")[0])
            addresses = _listeners(port)
            assert addresses and all(a == "0100007F" for a in addresses), \
                f"port {port} must listen on 127.0.0.1 only, found {addresses}"
        scene = BipedScene(biped, server.visualizer)
        scene.load(pb, play=False)
        page, _ = _open(browser, server.web_url)
        worst = _check_poses(page, scene, pb)
        _check_drawn(page, scene, pb)
        print(f"live server: max pose error {worst:.2e}")
        page.close()
        process = server.process
    assert process.poll() is not None, "the meshcat server outlived LocalServer.close()"
