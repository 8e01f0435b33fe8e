"""Replay an episode in Meshcat: a live viewer on 127.0.0.1 and a self-contained HTML file.

``python -m puma_ismc.replay EPISODE.mcap [--no-serve] [--port N] [--html OUT]`` reads an episode
log (:mod:`puma_ismc.logs`), draws the arm from the MJCF attached to it (its visual geoms as
Meshcat primitives), animates the body poses of ``/tf`` in real time at ≤ 60 frames/s, draws the
reference (green) and actual (red) wrist paths, writes ``OUT`` (default ``EPISODE.html``), which
plays in a browser with no server, and — unless ``--no-serve`` — serves the scene at
``http://127.0.0.1:PORT/static/`` until Ctrl-C.

Library use (from experiments)::

    scene = build_replay(recording_or_path)      # a Recording, a LoggedEpisode or an .mcap path
    write_html(scene, "out/replay.html")
    with serve(scene, port=7000) as server:      # MeshcatServer, loopback only
        print(server.web_url)
        wait_for_interrupt()

Meshcat 0.3.2's own server listens on all interfaces, so :class:`MeshcatServer` starts it in a
subprocess through a launcher that binds its HTTP/WebSocket port to 127.0.0.1 (ZMQ is
loopback already) and kills it on :meth:`MeshcatServer.stop`. The HTML is built without any
server: :class:`SceneRecorder` keeps the scene the commands build, as the server would.
"""

from __future__ import annotations

import argparse
import atexit
import base64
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
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import umsgpack

with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from meshcat.servers.tree import SceneTree, find_node, walk

from puma_ismc import scene as sc
from puma_ismc.episode import STATE_SPEC, Recording, prepare_plant
from puma_ismc.exceptions import ReplayError
from puma_ismc.logs import LogError, LoggedEpisode, read_episode

#: Animation frame rate cap, frames/s (long, dense animations stall the viewer).
MAX_FPS = 60.0
DEFAULT_FPS = 50.0
DEFAULT_PORT = 7000
ROOT = "puma"  #: Meshcat path of the replay: /meshcat/puma/{bodies,world,paths}
REFERENCE_COLOR = 0x1AB233
ACTUAL_COLOR = 0xE63333


# ----------------------------------------------------------------------------- scene


@dataclass
class ReplayScene:
    """What a replay draws; world frame (z up), m, quaternions (w, x, y, z).

    Frame ``k`` of the animation shows ``positions[k]``, ``quaternions[k]`` (one row per body of
    ``bodies``) at episode time ``times[k]`` = k / ``fps`` s (the nearest recorded pose).
    """

    name: str
    geoms: list[sc.VisualGeom]
    bodies: tuple[str, ...]
    fps: float
    times: np.ndarray  #: (n,) s
    positions: np.ndarray  #: (n, nbody, 3) m
    quaternions: np.ndarray  #: (n, nbody, 4)
    reference_path: np.ndarray  #: (p, 3) m, world frame
    path: np.ndarray  #: (p, 3) m, world frame

    @property
    def duration(self) -> float:
        """Length of the animation, s."""
        return float(self.times[-1]) if len(self.times) else 0.0


def _frame_times(t_end: float, fps: float) -> np.ndarray:
    return np.arange(int(np.floor(t_end * fps + 1e-9)) + 1) / fps


def _nearest(times: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the sample of (sorted) ``times`` nearest to each of ``targets``."""
    if len(times) < 2:
        return np.zeros(len(targets), dtype=int)
    right = np.clip(np.searchsorted(times, targets), 1, len(times) - 1)
    left = right - 1
    return np.where(targets - times[left] <= times[right] - targets, left, right)


def _world_path(m: mujoco.MjModel, x: np.ndarray) -> np.ndarray:
    p = sc.downsample_path(sc.to_world(m, x))
    return p[np.isfinite(p).all(axis=1)]


def build_replay(
    source: Recording | LoggedEpisode | str | Path,
    *,
    model: mujoco.MjModel | None = None,
    fps: float = DEFAULT_FPS,
) -> ReplayScene:
    """The replay of a recording (poses replayed from its MuJoCo states), of a read log, or of
    an ``.mcap`` path (poses from ``/tf``, geometry from the attached MJCF).

    ``model`` overrides the plant. ``fps`` is capped at :data:`MAX_FPS` and at the rate of the
    poses in the source. Raises :class:`~puma_ismc.logs.LogError` for an unreadable file.
    """
    if not 0 < fps <= MAX_FPS:
        raise ReplayError(f"fps = {fps}: must be in (0, {MAX_FPS:g}]")
    if isinstance(source, str | Path):
        source = read_episode(source)
    if isinstance(source, Recording):
        rec = source
        m = model if model is not None else prepare_plant(rec.config)
        t = np.asarray(rec.arrays["t"], float)
        if len(t) == 0:
            raise ReplayError(f"episode {rec.name!r} has no rows")
        dt = float(t[1] - t[0]) if len(t) > 1 else rec.config.physics.control_period
        fps = min(fps, 1.0 / dt)
        times = _frame_times(float(t[-1] - t[0]), fps)
        rows = _nearest(t - t[0], times)
        if "state" in rec.arrays:
            spec = int(rec.meta.get("state_spec", STATE_SPEC))
            pos, quat = sc.body_poses(m, rec.arrays["state"], spec, rows)
        else:
            qpos_spec = int(mujoco.mjtState.mjSTATE_QPOS)
            pos, quat = sc.body_poses(m, rec.arrays["q"], qpos_spec, rows)
        bodies, arrays, name = tuple(sc.body_names(m)), rec.arrays, rec.name
    elif isinstance(source, LoggedEpisode):
        ep = source
        m = model if model is not None else ep.model()
        tf = ep.tf
        if len(tf.times) == 0:
            raise ReplayError(f"{ep.path}: no /tf messages to animate")
        if len(tf.times) > 1:
            fps = min(fps, 1.0 / float(np.median(np.diff(tf.times))))
        times = _frame_times(float(tf.times[-1] - tf.times[0]), fps)
        idx = _nearest(tf.times - tf.times[0], times)
        pos, quat = tf.positions[idx], tf.quaternions[idx]
        bodies, arrays, name = tf.frames, ep.arrays, ep.name
    else:
        raise TypeError(f"cannot replay a {type(source).__name__}")
    return ReplayScene(
        name=name,
        geoms=sc.visual_geoms(m),
        bodies=tuple(bodies),
        fps=float(fps),
        times=times,
        positions=np.asarray(pos, float),
        quaternions=np.asarray(quat, float),
        reference_path=_world_path(m, arrays["x_ref"]),
        path=_world_path(m, arrays["x"]),
    )


# ----------------------------------------------------------------------------- drawing

_RX90 = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], float)


def _transform(pos: Any, quat_wxyz: Any) -> np.ndarray:
    T = np.eye(4)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, float))
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _rgb(rgba: tuple[float, ...]) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def geom_objects(g: sc.VisualGeom) -> list[tuple[str, Any, np.ndarray]]:
    """Meshcat (suffix, geometry, transform in the body frame) drawing one MuJoCo geom.

    Meshcat's cylinder lies along +y, MuJoCo's along +z: it is turned +90° about x. A capsule is
    a cylinder plus two spheres; a plane is a thin box whose top face is the plane.
    """
    T = _transform(g.pos, g.quat)
    s = g.size
    if g.kind in ("cylinder", "capsule"):
        out = [("", mg.Cylinder(2 * s[1], s[0]), T @ _RX90)]
        if g.kind == "capsule":
            for tag, dz in (("cap0", -s[1]), ("cap1", s[1])):
                Tc = T.copy()
                Tc[:3, 3] = T[:3, 3] + dz * T[:3, 2]
                out.append((tag, mg.Sphere(s[0]), Tc))
        return out
    if g.kind == "box":
        return [("", mg.Box([2 * s[0], 2 * s[1], 2 * s[2]]), T)]
    if g.kind == "sphere":
        return [("", mg.Sphere(s[0]), T)]
    if g.kind == "ellipsoid":
        return [("", mg.Ellipsoid([s[0], s[1], s[2]]), T)]
    if g.kind == "plane":
        sx, sy = g.plane_extent()
        Tp = T.copy()
        Tp[:3, 3] = T[:3, 3] - sc.PLANE_THICKNESS / 2 * T[:3, 2]
        return [("", mg.Box([sx, sy, sc.PLANE_THICKNESS]), Tp)]
    raise ValueError(f"unsupported geom kind {g.kind!r}")  # pragma: no cover


def body_path(body: str) -> list[str]:
    """Path of a body's node below /meshcat (``viewer.scene_tree.find(["meshcat", *path])``)."""
    return [ROOT, "bodies", body]


def draw(vis: meshcat.Visualizer, rs: ReplayScene, *, play: bool = True) -> None:
    """Send the whole replay to ``vis``: geometry, the reference (green) and actual (red) wrist
    paths (a constant one as a small sphere), the camera and the animation."""
    root = vis[ROOT]
    root.delete()
    animated = set(rs.bodies)
    for g in rs.geoms:
        parent = root["bodies"][g.body] if g.body in animated else root["world"]
        mat = mg.MeshLambertMaterial(color=_rgb(g.rgba), opacity=float(g.rgba[3]))
        for tag, geom, T in geom_objects(g):
            node = parent[g.name + (f"_{tag}" if tag else "")]
            node.set_object(geom, mat)
            node.set_transform(T)
    for name, pts, color in (
        ("reference", rs.reference_path, REFERENCE_COLOR),
        ("actual", rs.path, ACTUAL_COLOR),
    ):
        node = root["paths"][name]
        if len(pts) and sc.is_point(pts):  # a constant reference: mark the point
            node.set_object(mg.Sphere(sc.MARKER_RADIUS), mg.MeshLambertMaterial(color=color))
            node.set_transform(_transform(pts[0], (1, 0, 0, 0)))
        elif len(pts) >= 2:
            geom = mg.PointsGeometry(np.ascontiguousarray(pts.T, dtype=np.float32))
            node.set_object(mg.Line(geom, mg.LineBasicMaterial(color=color, linewidth=2.0)))
    # camera at world (1.6, -1.4, 1.2) m, looking at the origin ("rotated" is y-up: x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [1.6, 1.2, 1.4])
    if len(rs.times) == 0:
        return
    for i, b in enumerate(rs.bodies):  # the pose at t = 0 (also when the animation is not played)
        root["bodies"][b].set_transform(_transform(rs.positions[0, i], rs.quaternions[0, i]))
    anim = Animation(default_framerate=rs.fps)
    frames = list(range(len(rs.times)))
    for i, b in enumerate(rs.bodies):
        q = rs.quaternions[:, i]
        clip = AnimationClip(fps=rs.fps)
        clip.tracks["position"] = AnimationTrack(
            "position", "vector3", frames, rs.positions[:, i].tolist()
        )
        clip.tracks["quaternion"] = AnimationTrack(  # three.js order (x, y, z, w)
            "quaternion", "quaternion", frames, q[:, [1, 2, 3, 0]].tolist()
        )
        anim.clips[root["bodies"][b].path] = clip
    vis.set_animation(anim, play=play, repetitions=1)


class SceneRecorder:
    """A stand-in for meshcat's server window: keeps the scene tree that commands build and
    renders it as a self-contained HTML page (:meth:`get_scene`), with no server or socket.

    Use as ``meshcat.Visualizer(window=SceneRecorder())``.
    """

    def __init__(self, title: str = "MeshCat") -> None:
        self.tree = SceneTree()
        self.title = title

    def send(self, command: Any) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise ReplayError(f"SceneRecorder: unsupported meshcat command {kind!r}")

    def commands(self) -> Iterator[bytes]:
        """The recorded commands in the order a connecting browser would get them."""
        for node in walk(self.tree):
            if node.object is not None:
                yield node.object
            yield from node.properties
            if node.transform is not None:
                yield node.transform
            if node.animation is not None:
                yield node.animation

    def get_scene(self) -> str:
        viewer_js = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        calls = "\n".join(f'run("{base64.b64encode(c).decode()}");' for c in self.commands())
        return _HTML.format(title=_escape(self.title), viewer=viewer_js.read_text(), calls=calls)


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_HTML = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
function run(b64) {{
  var s = atob(b64), a = new Uint8Array(s.length);
  for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
  viewer.handle_command_bytearray(a);
}}
{calls}
</script>
</body>
</html>
"""


def static_html(rs: ReplayScene) -> str:
    """The replay as one HTML page (the Meshcat viewer inlined, ~1 MB + the animation)."""
    rec = SceneRecorder(title=f"{rs.name} – puma_ismc replay")
    draw(meshcat.Visualizer(window=rec), rs)
    return rec.get_scene()


def write_html(
    source: ReplayScene | Recording | LoggedEpisode | str | Path, path: str | Path
) -> Path:
    """Write the self-contained replay page of ``source`` (a scene or anything
    :func:`build_replay` takes) to ``path``; returns the path."""
    rs = source if isinstance(source, ReplayScene) else build_replay(source)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(static_html(rs), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- server

#: Runs meshcat's server with its HTTP/WebSocket socket bound to 127.0.0.1 only. Prints the
#: two URL lines, then sends its own stdout/stderr to /dev/null (nobody reads them later).
LAUNCHER = r"""
import os, sys
import tornado.web
from meshcat.servers import zmqserver

_listen = tornado.web.Application.listen

def _loopback_listen(self, port, address=None, **kw):
    return _listen(self, port, address="127.0.0.1", **kw)

tornado.web.Application.listen = _loopback_listen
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


def serve_forever(rs: ReplayScene, *, port: int | None = None) -> None:
    """Serve the replay, print its URL, and block until Ctrl-C; then stop the server.

    A second Ctrl-C or SIGTERM while the server is being stopped is ignored, so that it cannot
    leave the server process behind."""
    server = serve(rs, port=port)
    try:
        print(f"Meshcat replay of {rs.name!r}: {server.web_url}  (Ctrl-C to stop)", flush=True)
        wait_for_interrupt()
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


# ----------------------------------------------------------------------------- CLI


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m puma_ismc.replay",
        description="Replay an episode log (.mcap) in Meshcat and write a self-contained HTML.",
    )
    ap.add_argument("episode", type=Path, help="episode log written by puma_ismc.logs")
    ap.add_argument("--no-serve", action="store_true", help="write the HTML and exit")
    ap.add_argument(
        "--port",
        type=int,
        default=None,
        help=f"HTTP port on 127.0.0.1 (default {DEFAULT_PORT}, or the next free one; 0: any)",
    )
    ap.add_argument("--html", type=Path, default=None, help="output page (default EPISODE.html)")
    ap.add_argument("--fps", type=float, default=DEFAULT_FPS, help=f"≤ {MAX_FPS:g} frames/s")
    ap.add_argument(
        "--partial", action="store_true", help="replay the complete part of a truncated log"
    )
    args = ap.parse_args(argv)
    if not 0 < args.fps <= MAX_FPS:
        ap.error(f"--fps must be in (0, {MAX_FPS:g}], got {args.fps}")
    if args.port is not None and not 0 <= args.port <= 65535:
        ap.error(f"--port must be in [0, 65535], got {args.port}")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ep = read_episode(args.episode)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        if not ep.complete and not args.partial:
            raise LogError(
                f"{args.episode}: the log is incomplete (truncated or its writer failed); "
                "pass --partial to replay what it holds, or repair it with `pymcap-cli recover`"
            )
        rs = build_replay(ep, fps=args.fps)
        out = write_html(rs, args.html or args.episode.with_suffix(".html"))
    except (LogError, ReplayError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({os.path.getsize(out) / 1e6:.1f} MB, {len(rs.times)} frames)")
    if args.no_serve:
        return 0
    try:
        serve_forever(rs, port=args.port)
    except ReplayError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
