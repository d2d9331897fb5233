"""Standalone HTML animations: the scene and its animation inlined in one file, no server needed to view it."""

from __future__ import annotations

from pathlib import Path

from ..model.biped import Biped
from ..sim.types import SimLog
from .playback import Playback, resample
from .scene import BipedScene
from .server import LocalServer


def scene_html(scene: BipedScene) -> str:
    """The standalone HTML page (viewer code and animation inlined) of a loaded scene."""
    return scene.vis.static_html()


def write_html(biped: Biped, log: SimLog, path: str | Path, fps: float = 60.0, speed: float = 1.0,
               follow: bool = True) -> Playback:
    """Write ``log`` as a standalone HTML animation to ``path``; no server is needed to view it.

    A local meshcat server is run while the file is made (meshcat assembles the page).
    """
    pb = resample(biped, log, fps=fps, speed=speed)
    path = Path(path)
    with LocalServer() as server:
        scene = BipedScene(biped, server.visualizer, follow=follow)
        scene.load(pb)
        path.write_text(scene_html(scene), encoding="utf-8")
    return pb


