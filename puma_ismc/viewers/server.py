"""Meshcat's server on 127.0.0.1 only, in a subprocess, and serving a replay until Ctrl-C.

Meshcat 0.3.2's own server listens on all interfaces, so :class:`MeshcatServer` starts it through
:data:`LAUNCHER`, which binds its HTTP/WebSocket port to 127.0.0.1 (ZMQ is loopback already),
answers 403 to a request whose Host header is not a loopback name (DNS rebinding) or whose
Origin is a page of another host, and kills it on :meth:`MeshcatServer.stop`. :func:`serve`
sends a replay to a new server; :func:`serve_forever` also blocks until Ctrl-C or SIGTERM,
then stops it.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Any

from puma_ismc.exceptions import ReplayError
from puma_ismc.viewers._meshcat import meshcat
from puma_ismc.viewers.meshcat_draw import draw, legend
from puma_ismc.viewers.replay_scene import ReplayScene

#: Meshcat's first HTTP port; with no port given it takes the next free one above.
DEFAULT_PORT = 7000

#: Runs meshcat's server with its HTTP/WebSocket socket bound to 127.0.0.1 only. Prints the
#: two URL lines, then sends its own stdout/stderr to /dev/null (nobody reads them later).
LAUNCHER = r"""
import os, sys
from urllib.parse import urlsplit
import tornado.web, tornado.websocket
from meshcat.servers import zmqserver

_listen = tornado.web.Application.listen

def _loopback_listen(self, port, address=None, **kw):
    return _listen(self, port, address="127.0.0.1", **kw)

tornado.web.Application.listen = _loopback_listen

# Only pages of this machine may read the scene: the Host header must name a loopback host (a
# DNS-rebinding page names its own), and an Origin, when sent, must be a loopback page too.
LOOPBACK = {"127.0.0.1", "localhost", "::1"}

def _host_ok(host):
    try:
        return (urlsplit("//" + (host or "")).hostname or "") in LOOPBACK
    except ValueError:
        return False

def _origin_ok(origin):
    if origin is None:
        return True  # not a browser page (a script, the Python client)
    try:
        u = urlsplit(origin)
        return u.scheme in ("http", "https") and (u.hostname or "") in LOOPBACK
    except ValueError:
        return False

def _prepare(self):
    h = self.request.headers
    if not _host_ok(h.get("Host")) or not _origin_ok(h.get("Origin")):
        raise tornado.web.HTTPError(403, "only pages of 127.0.0.1 may read this replay")

tornado.web.RequestHandler.prepare = _prepare
tornado.websocket.WebSocketHandler.check_origin = lambda self, origin: _origin_ok(origin)
zmq_url = sys.argv[1] or None
port = int(sys.argv[2]) or None
bridge = zmqserver.ZMQWebSocketBridge(zmq_url=zmq_url, host="127.0.0.1", port=port)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
null = os.open(os.devnull, os.O_WRONLY)
os.dup2(null, 1)
os.dup2(null, 2)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now (the OS's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class MeshcatServer:
    """Meshcat's server on 127.0.0.1, in a subprocess this object owns.

    ``port``: the HTTP/WebSocket port; ``None`` searches upward from 7000 for a free one (what
    meshcat does), ``0`` takes any free port, another number takes exactly that one (an error
    if it is in use). ZMQ takes a free port on 127.0.0.1. Use as a context manager, or call
    :meth:`start` and :meth:`stop`; the process is also killed at interpreter exit.
    """

    def __init__(self, port: int | None = None, *, startup_timeout: float = 30.0) -> None:
        self.requested_port = port
        self.startup_timeout = startup_timeout
        self.proc: subprocess.Popen | None = None
        self.zmq_url = ""
        self.web_url = ""
        self._vis: meshcat.Visualizer | None = None

    @property
    def url(self) -> str:
        return self.web_url

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    @property
    def port(self) -> int:
        """The HTTP port the server listens on."""
        return int(self.web_url.rsplit(":", 1)[1].split("/", 1)[0])

    def start(self) -> MeshcatServer:
        if self.proc is not None:
            return self
        port = self.requested_port
        if port == 0:
            port = free_port()
        zmq_url = f"tcp://127.0.0.1:{free_port()}"
        with tempfile.TemporaryFile() as log:  # start-up errors; the server then goes quiet
            try:
                self.proc = subprocess.Popen(
                    [sys.executable, "-u", "-c", LAUNCHER, zmq_url, str(port or 0)],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    stderr=log,
                    bufsize=0,
                    start_new_session=True,  # Ctrl-C reaches us, and we stop the server
                )
                atexit.register(self.stop)
                urls = self._read_urls(log)
            except BaseException:
                self.stop()
                raise
        self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
        return self

    def _read_urls(self, log: Any) -> dict[str, str]:
        """Read the launcher's ``zmq_url=`` and ``web_url=`` lines (raw fd: no hidden buffer)."""
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        buf = b""
        urls: dict[str, str] = {}
        deadline = time.monotonic() + self.startup_timeout
        while len(urls) < 2:
            left = deadline - time.monotonic()
            chunk = b""
            if left > 0 and select.select([fd], [], [], min(left, 0.5))[0]:
                chunk = os.read(fd, 4096)
                buf += chunk
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    key, sep, value = line.decode(errors="replace").strip().partition("=")
                    if sep and key in ("zmq_url", "web_url"):
                        urls[key] = value
            if len(urls) < 2 and not chunk and (self.proc.poll() is not None or left <= 0):
                log.seek(0)
                err = log.read().decode(errors="replace").strip().splitlines()[-5:]
                why = "exited" if self.proc.poll() is not None else "timed out"
                raise ReplayError(f"meshcat server {why} before it was ready: {' | '.join(err)}")
        self.proc.stdout.close()
        return urls

    def visualizer(self) -> meshcat.Visualizer:
        """A :class:`meshcat.Visualizer` connected to this server (one per server)."""
        if self._vis is None:
            if self.proc is None:
                raise ReplayError("the meshcat server is not running; call start() first")
            with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL
                self._vis = meshcat.Visualizer(zmq_url=self.zmq_url)
            import zmq

            self._vis.window.zmq_socket.setsockopt(zmq.RCVTIMEO, 60_000)  # never hang for ever
        return self._vis

    def stop(self) -> None:
        """Kill the server and close the connection; safe to call twice."""
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
            self._vis = None
        proc, self.proc = self.proc, None
        if proc is not None:
            atexit.unregister(self.stop)
            if proc.poll() is None:
                proc.kill()  # meshcat's Visualizer.close() is broken in 0.3.2
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10)
            if proc.stdout is not None:
                proc.stdout.close()

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(rs: ReplayScene, *, port: int | None = None) -> MeshcatServer:
    """Start a loopback :class:`MeshcatServer` and send it the replay. ``port``: ``None``
    (default) 7000 or the next free port, ``0`` any free port, N exactly N. The caller stops it
    (``with serve(rs) as server: ...`` or ``server.stop()``)."""
    server = MeshcatServer(port)
    server.start()
    try:
        draw(server.visualizer(), rs)
    except BaseException:
        server.stop()
        raise
    return server


def wait_for_interrupt() -> None:
    """Block until Ctrl-C (SIGINT) or SIGTERM."""
    prev = None
    try:
        with contextlib.suppress(ValueError):  # not the main thread: SIGTERM not handled
            prev = signal.signal(signal.SIGTERM, signal.default_int_handler)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        if prev is not None:
            signal.signal(signal.SIGTERM, prev)


def legend_text(entries: list[dict]) -> str:
    """The legend as terminal lines: each arm's colour, whether it is drawn in full or as a
    ghost, and its controller's label (Meshcat's controls list the arms by these names)."""
    return "\n".join(
        f"  {e['color']}  {'ghost' if e['ghost'] else 'full '}  {e['arm']}: {e['label']}"
        for e in entries
    )


def serve_forever(rs: ReplayScene, *, port: int | None = None) -> None:
    """Serve the replay, print its URL, and block until Ctrl-C; then stop the server.

    A second Ctrl-C or SIGTERM while the server is being stopped is ignored, so that it cannot
    leave the server process behind."""
    server = serve(rs, port=port)
    try:
        # Meshcat's own page has no room for a legend: who is who, here (replay.html has one)
        print(f"arms of {rs.name!r}:\n{legend_text(legend(rs))}", flush=True)
        print(f"Meshcat replay of {rs.name!r}: {server.web_url}  (Ctrl-C to stop)", flush=True)
        wait_for_interrupt()
    except KeyboardInterrupt:  # Ctrl-C as soon as the URL was out, before the wait began
        pass
    finally:
        handlers = {}
        with contextlib.suppress(ValueError):  # not the main thread
            handlers = {
                s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)
            }
        try:
            server.stop()
        finally:
            for sig, h in handlers.items():
                signal.signal(sig, h)
    print("meshcat server stopped", flush=True)
