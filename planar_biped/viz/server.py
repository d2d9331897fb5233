"""A meshcat server that listens on the loopback interface only.

meshcat 0.3.2's ``meshcat.Visualizer()`` starts ``meshcat.servers.zmqserver`` whose ZMQ
socket binds to ``tcp://127.0.0.1`` but whose tornado web server calls
``app.listen(port)`` with no address, i.e. on *every* interface: anybody on the network
could watch (and, through the websocket, talk to) the viewer.  The bridge has no option
for the web address, so this module subclasses it and pins ``listen`` to 127.0.0.1.

Run as ``python -m planar_biped.viz.server --parent PID``; it prints ``zmq_url=...`` and
``web_url=...`` (the lines ``meshcat.servers.zmqserver`` prints) and serves until it gets
SIGTERM/SIGINT or its parent process dies (so a killed client leaves no orphan).
``LocalServer`` starts, talks to and stops it from the client's side.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import meshcat
import tornado.ioloop
import tornado.web
from meshcat.servers.zmqserver import ZMQWebSocketBridge

#: The only address the server listens on.
HOST = "127.0.0.1"
#: How often the server checks that its parent is still alive [ms].
_PARENT_POLL_MS = 500


class LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's ZMQ/websocket bridge with its web server bound to 127.0.0.1."""

    def __init__(self) -> None:
        super().__init__(zmq_url=None, host=HOST)

    def make_app(self) -> tornado.web.Application:
        """The bridge's tornado application, its ``listen`` bound to 127.0.0.1 whatever address it is given."""
        app = super().make_app()
        listen = app.listen

        # The bridge calls app.listen(port, **ssl_kwargs) while it hunts for a free port;
        # force the address there, the one place the socket is created.
        def listen_on_loopback(port: int, address: str = HOST, **kwargs):
            return listen(port, address=HOST, **kwargs)

        app.listen = listen_on_loopback
        return app


def _die_with_parent(parent: int) -> None:
    # Linux: the kernel sends SIGTERM when the parent exits, however it exits (even SIGKILL).
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except OSError:
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        sys.exit(0)

    # Portable fallback: poll the parent's pid.
    def check() -> None:
        if os.getppid() != parent:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(check, _PARENT_POLL_MS).start()


class LocalServer:
    """A meshcat server on 127.0.0.1 (this module, run as a child process) and a client connected to it.

    Use as a context manager, or call ``close()``: the server process is stopped on close,
    on Ctrl-C in the caller (the finally clause / ``with`` exit) and, should the caller be
    killed outright, by the server itself when it sees its parent die.

    Args:
        timeout: seconds to wait for the server to report its URLs.
    """

    def __init__(self, timeout: float = 20.0):
        env = dict(os.environ)
        # The child must import this very package, installed or not.
        env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env.get("PYTHONPATH", "")])
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "planar_biped.viz.server", "--parent", str(os.getpid())],
            # Unbuffered: select() sees the pipe, not Python's buffer, so no line may hide in one.
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, bufsize=0)
        try:
            urls = self._read_urls(timeout)
            self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; callers decide
                self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        except BaseException:
            self._stop()
            raise

    def _read_urls(self, timeout: float) -> dict[str, str]:
        urls: dict[str, str] = {}
        assert self.process.stdout is not None
        while len(urls) < 2:
            ready, _, _ = select.select([self.process.stdout], [], [], timeout)
            line = self.process.stdout.readline().decode() if ready else ""
            if not line:
                raise RuntimeError(f"the meshcat server did not start (exit code {self.process.poll()})")
            key, _, value = line.strip().partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        return urls

    def _stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()

    def close(self) -> None:
        """Disconnect and stop the server (idempotent)."""
        window = getattr(getattr(self, "visualizer", None), "window", None)
        if window is not None:
            window.zmq_socket.close(linger=0)
        self._stop()

    def __enter__(self) -> LocalServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()




def main(argv: list[str] | None = None) -> None:
    """Run the bridge until SIGTERM, Ctrl-C or (with ``--parent``) the parent's exit.

    Prints ``zmq_url=...`` and ``web_url=...`` lines on stdout for the client to read.

    Args:
        argv: command-line arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description="meshcat server bound to 127.0.0.1")
    parser.add_argument("--parent", type=int, default=None, help="exit when this process (the client) exits")
    args = parser.parse_args(argv)
    bridge = LoopbackBridge()
    # SIGTERM -> a clean ioloop stop, so tornado and zmq close their sockets.
    signal.signal(signal.SIGTERM, lambda *_: bridge.ioloop.add_callback_from_signal(bridge.ioloop.stop))
    if args.parent is not None:
        _die_with_parent(args.parent)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
