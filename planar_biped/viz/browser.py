"""Headless Chromium for rendering the viewer (the screenshot script and the browser test).

Debian's ``chromium`` package, driven by Playwright with ``executable_path``: no browser is
downloaded. WebGL runs on SwiftShader (``--enable-unsafe-swiftshader``); the networking
flags keep Chromium from calling out of a machine with no internet.
"""

from __future__ import annotations

import os
from typing import Any

from ..errors import PlanarBipedError

#: Where Debian's package installs Chromium.
CHROMIUM = "/usr/bin/chromium"
#: The flags every headless launch uses.
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run")


class BrowserMissingError(PlanarBipedError):
    """Chromium is not installed where it is expected."""


def launch(playwright: Any) -> Any:
    """A headless Chromium browser from a ``playwright.sync_api`` context.

    Raises:
        BrowserMissingError: ``/usr/bin/chromium`` is missing (``apt-get install chromium``;
            ``bash .ci/run`` installs it).
    """
    if not os.path.exists(CHROMIUM):
        raise BrowserMissingError(f"{CHROMIUM} not found: install Debian's chromium (`apt-get install -y chromium`; "
                                  "`bash .ci/run` installs it)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
