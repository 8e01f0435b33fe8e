"""Drawing a :class:`~puma_ismc.viewers.replay_scene.ReplayScene` in Meshcat.

The scene lives below ``/meshcat/puma``: ``bodies/<body>/<primitive>`` (animated body frames),
``world/<primitive>`` (static geoms) and ``paths/{reference,actual}``. Meshcat's root node is the
world frame (z up, m); its animations take quaternions in three.js order (x, y, z, w).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from puma_ismc.viewers import geometry as sc
from puma_ismc.viewers._meshcat import Animation, AnimationClip, AnimationTrack, meshcat, mg
from puma_ismc.viewers.replay_scene import ReplayScene

ROOT = "puma"  #: Meshcat path of the replay: /meshcat/puma/{bodies,world,paths}
REFERENCE_COLOR = 0x1AB233
ACTUAL_COLOR = 0xE63333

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
