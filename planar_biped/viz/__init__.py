"""Seeing the results: meshcat playback in the browser and the paper's figures 4-8.

``playback`` resamples a log; ``scene`` draws it in meshcat; ``server`` runs meshcat's server
on 127.0.0.1 only; ``html`` writes a standalone animation; ``browser`` renders in headless
Chromium; ``figures`` draws the paper's figures with matplotlib.
"""

from .html import scene_html, write_html
from .playback import Playback, collapse_log, resample
from .scene import BipedScene
from .server import LocalServer

__all__ = ["BipedScene", "LocalServer", "Playback", "collapse_log", "resample", "scene_html", "write_html"]
