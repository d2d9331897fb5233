"""The meshcat playback as a browser shows it: headless Chromium driven by Playwright.

The runs are real ones: the protocol's 600 N push on 'both' (standalone HTML file) and a
three-step steady walk (live server).  The animation is sought to given frames (start, the
push, mid-run, the end) and the world matrices of the robot's visual objects in the page's
three.js scene are compared with Pinocchio's placements (joint placement times the visual
origin from the geometry model) for the same frames.  Screenshots must show the links'
colours where the camera projects the links, the camera following the robot, the push arrow
ending at the trunk's centre of mass while the push shows, the CoP marker under the stance
foot, and footprints where earlier steps landed.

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

from planar_biped import experiments
from planar_biped.viz import BipedScene, LocalServer, Playback, resample, write_html
from planar_biped.viz.browser import launch
from planar_biped.viz.scene import COP_NODE, FOOTPRINT_NODE, OVERLAY_Y, PUSH_NODE

pytestmark = pytest.mark.browser

VIEWPORT = {"width": 800, "height": 600}
#: float32 keyframes in three.js: ~1e-7 relative on positions of about 1 m (a few metres walked).
POSE_TOL = 2e-6
#: Hue [deg] of the URDF's link colours: trunk blue (0.2, 0.4, 0.8), left leg orange, right leg green;
#: and of the overlays: push arrow red, CoP marker yellow (viz.PUSH_COLOUR, viz.COP_COLOUR).
LINK_HUES = {"trunk": 220.0, "left": 22.0, "right": 120.0}
OVERLAY_HUES = {"push": 0.0, "cop": 56.0}
#: The push force [N] of the standalone-HTML run (the protocol's 600 N push, strategy 'both').
PUSH_FORCE = 600.0


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    # Without Chromium, launch raises BrowserMissingError: the test fails, it does not skip.
    with sync_playwright() as p:
        browser = launch(p)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def push_log():
    result = experiments.push_run(PUSH_FORCE, strategy="both")
    assert result.recovered, result.reason
    return result.log


@pytest.fixture(scope="module")
def walk_log():
    return experiments.steady_walk(3).log


def _frames(pb: Playback) -> tuple[int, ...]:
    """Frames to check: the start, the first frame showing the push (if any), halfway from there to the end, the end."""
    last = pb.n_frames - 1
    pushed = np.flatnonzero(np.linalg.norm(pb.push, axis=1) > 0)
    first = [int(pushed[0])] if pushed.size else [0]
    return tuple(sorted({0, *first, (first[0] + last) // 2, last}))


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


def _check_poses(page, scene: BipedScene, pb: Playback, frames: tuple[int, ...]) -> float:
    """Largest |three.js pose - Pinocchio pose| over ``frames`` and links; asserts it is below POSE_TOL.

    Also: the world frame sits where the camera follows it, and the push arrow, the CoP marker and
    each footprint are shown exactly at the frames where the playback says so.
    """
    names = scene.node_names()
    paths = [[p for p in f"meshcat/{names[n]}/<object>".split("/") if p] for n in names]
    camera_x = scene.camera_x(pb)
    overlay_nodes = [PUSH_NODE, COP_NODE] + [f"{FOOTPRINT_NODE}/{i}" for i in range(len(pb.footprints))]
    worst = 0.0
    for k in frames:
        _seek(page, pb, k)
        scene_M, root_M, *links = _matrices(page, [[], ["meshcat"], *paths])
        # three.js's scene is y-up (rotated -90 deg about x); "/meshcat" is the world frame, shifted
        # so the camera follows the robot (viz.BipedScene.root_transform).
        root = np.linalg.inv(scene_M) @ root_M
        assert np.abs(root - scene.root_transform(camera_x[k])).max() < POSE_TOL
        shown = page.evaluate("nodes => nodes.map(n => viewer.scene_tree.find(['meshcat', ...n.split('/')])"
                              ".object.visible)", overlay_nodes)
        expected_shown = [bool(np.any(pb.push[k])), bool(np.isfinite(pb.cop[k]))]
        expected_shown += [bool(pb.t[k] >= t_on - 1e-12) for t_on, _, _ in pb.footprints]
        assert shown == expected_shown, f"frame {k}: overlays shown {shown}, expected {expected_shown}"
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


def _mask(hue: np.ndarray, sat: np.ndarray, colour: str) -> np.ndarray:
    diff = np.abs((hue - {**LINK_HUES, **OVERLAY_HUES}[colour] + 180.0) % 360.0 - 180.0)
    return (sat > 0.35) & (diff < 15.0)


def _project(page, scene: BipedScene, pb: Playback, k: int, point: np.ndarray) -> np.ndarray:
    """Pixel (column, row) of a world point at frame k, through the page's camera."""
    p = scene.root_transform(scene.camera_x(pb)[k]) @ np.append(point, 1.0)
    # meshcat's scene rotation: three.js (x, y, z) = world (x, z, -y).
    three = [p[0], p[2], -p[1]]
    ndc = page.evaluate("p => { const v = viewer.camera.position.clone().set(p[0], p[1], p[2]);"
                        " viewer.camera.updateMatrixWorld(); v.project(viewer.camera); return [v.x, v.y]; }", three)
    return np.array([(ndc[0] + 1) / 2 * VIEWPORT["width"], (1 - ndc[1]) / 2 * VIEWPORT["height"]])


def _window(mask: np.ndarray, pixel: np.ndarray, half: int = 2) -> np.ndarray:
    col, row = np.round(pixel).astype(int)
    return mask[row - half:row + half + 1, col - half:col + half + 1]


def _check_drawn(page, scene: BipedScene, pb: Playback, frames: tuple[int, ...]) -> dict[str, int]:
    """What the screenshots show at ``frames``.

    The robot where its links project, the camera on the robot, the push arrow at the trunk's
    COM while it shows, the CoP marker under the stance foot, and earlier footprints on the
    ground behind the robot.
    """
    foot = scene.biped.foot
    counts: dict[str, int] = {}
    trunk_pixels = {}
    for k in frames:
        _seek(page, pb, k)
        png = page.screenshot()
        hue, sat = _hues(png)
        trunk = _mask(hue, sat, "trunk")
        for link in LINK_HUES:
            counts[f"{link}@{k}"] = int(_mask(hue, sat, link).sum())
            assert counts[f"{link}@{k}"] > 300, f"frame {k}: only {counts[f'{link}@{k}']} pixels of the {link} colour"
        centre = _pinocchio_placements(scene, pb.q[k])["trunk_0"][:3, 3]
        pixel = _project(page, scene, pb, k, centre)
        assert _window(trunk, pixel).all(), f"frame {k}: trunk not drawn at its projection {pixel}"
        rows, cols = np.nonzero(trunk)
        # The trunk's blue blob is centred on the projected trunk centre (a box seen from the side).
        assert np.hypot(cols.mean() - pixel[0], rows.mean() - pixel[1]) < 15.0
        # The camera follows: the trunk stays in the middle third of the picture however far it walked.
        assert abs(pixel[0] - VIEWPORT["width"] / 2) < VIEWPORT["width"] / 6, f"frame {k}: trunk at {pixel}"
        trunk_pixels[k] = pixel
        # The push arrow ends at the trunk's COM: red along its shaft, 0.1 m behind the tip.
        red = _mask(hue, sat, "push")
        counts[f"push@{k}"] = int(red.sum())
        if np.any(pb.push[k]):
            direction = np.array([pb.push[k, 0], 0.0, pb.push[k, 1]]) / np.linalg.norm(pb.push[k])
            tip = np.array([pb.push_point[k, 0], OVERLAY_Y, pb.push_point[k, 1]])
            assert _window(red, _project(page, scene, pb, k, tip - 0.1 * direction), 1).mean() > 0.5, \
                f"frame {k}: no push arrow behind its tip"
            assert counts[f"push@{k}"] > 300
        else:
            assert counts[f"push@{k}"] < 20, f"frame {k}: red pixels without a push"
        # The CoP marker: inside the stance foot, and drawn there.
        if np.isfinite(pb.cop[k]):
            assert pb.x_sole[k] + foot.heel_x - 1e-9 <= pb.cop[k] <= pb.x_sole[k] + foot.toe_x + 1e-9
            marker = _project(page, scene, pb, k, np.array([pb.cop[k], OVERLAY_Y, 0.018]))
            assert _window(_mask(hue, sat, "cop"), marker, 1).mean() > 0.5, f"frame {k}: no CoP marker at {marker}"
        # A footprint two steps back is on screen: dark grey at the middle of its top face.
        landed = [(x, side) for t_on, x, side in pb.footprints if t_on <= pb.t[k] + 1e-12]
        if len(landed) >= 3:
            x, side = landed[-3]
            y, _ = scene._foot_track(side)
            centre_x = x + 0.5 * (foot.heel_x + foot.toe_x)
            rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
            mark = _window(rgb.max(axis=2), _project(page, scene, pb, k, np.array([centre_x, y, 0.002])), 0)
            assert mark.size and mark.max() < 120, f"frame {k}: no footprint at x = {x:.3f} m ({mark})"
            counts[f"footprint@{k}"] = int(mark.max())
    return counts


def _check_walked(pb: Playback, frames: tuple[int, ...]) -> None:
    """The run itself walks: several steps on alternating feet, the robot carried well forward."""
    sides = [side for _, _, side in pb.footprints]
    assert len(sides) >= 4 and all(a != b for a, b in zip(sides, sides[1:], strict=False)), sides
    assert np.all(np.diff([x for _, x, _ in pb.footprints]) > 0.3)
    assert pb.q[frames[-1], 0] - pb.q[frames[0], 0] > 1.0


def test_standalone_html(browser, biped, push_log, tmp_path: Path):
    html = tmp_path / "push.html"
    pb = write_html(biped, push_log, html)
    frames = _frames(pb)
    assert len(frames) == 4, frames
    _check_walked(pb, frames)
    page, requests = _open(browser, html.as_uri())
    # Standalone: every request is the file itself or an inlined data: URI.
    assert all(u.startswith(("file:", "data:")) for u in requests), requests
    with LocalServer() as server:  # the scene object only (its server is not what the page shows)
        scene = BipedScene(biped, server.visualizer)
    worst = _check_poses(page, scene, pb, frames)
    counts = _check_drawn(page, scene, pb, frames)
    print(f"standalone HTML, {PUSH_FORCE:.0f} N push, frames {frames}: max pose error {worst:.2e}; pixels {counts}")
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


def test_live_server(browser, biped, walk_log):
    pb = resample(biped, walk_log)
    frames = _frames(pb)
    _check_walked(pb, frames)
    with LocalServer() as server:
        for url in (server.web_url, server.zmq_url):
            port = int(url.rsplit(":", 1)[1].split("/")[0])
            addresses = _listeners(port)
            assert addresses and all(a == "0100007F" for a in addresses), \
                f"port {port} must listen on 127.0.0.1 only, found {addresses}"
        scene = BipedScene(biped, server.visualizer)
        scene.load(pb, play=False)
        page, _ = _open(browser, server.web_url)
        worst = _check_poses(page, scene, pb, frames)
        _check_drawn(page, scene, pb, frames)
        print(f"live server, 3-step walk, frames {frames}: max pose error {worst:.2e}")
        page.close()
        process = server.process
    assert process.poll() is not None, "the meshcat server outlived LocalServer.close()"
