"""Drawing a :class:`~puma_ismc.viewers.replay_scene.ReplayScene` in Meshcat.

The scene lives below ``/meshcat/puma``: ``bodies/<body>/<primitive>`` (animated body frames),
``world/<primitive>`` (static geoms) and ``paths/{reference,actual}``. Meshcat's root node is the
world frame (z up, m); its animations take quaternions in three.js order (x, y, z, w).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from puma_ismc.viewers import geometry
from puma_ismc.viewers._meshcat import Animation, AnimationClip, AnimationTrack, meshcat, mg
from puma_ismc.viewers.replay_scene import ReplayScene

ROOT = "puma"  #: Meshcat path of the replay: /meshcat/puma/{bodies,world,paths}

#: Turns Meshcat's cylinder (along +y) onto MuJoCo's (along +z): +90° about x.
_RX90 = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], float)


def _transform(pos: Any, quat_wxyz: Any) -> np.ndarray:
    """4×4 homogeneous transform of a position (m) and a quaternion (w, x, y, z)."""
    T = np.eye(4)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, float))
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _rgb(rgba: tuple[float, ...]) -> int:
    """0xRRGGBB of an RGBA colour in [0, 1] (the alpha goes to the material's opacity)."""
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def meshcat_geometry(p: geometry.Primitive) -> tuple[Any, np.ndarray]:
    """Meshcat geometry and its transform in the body frame for one neutral primitive.

    Meshcat sizes spheres and ellipsoids by radii and cylinders by (height, radius), along +y.
    """
    T = _transform(p.pos, p.quat)
    lx, ly, lz = p.size
    if p.kind == "cylinder":
        return mg.Cylinder(lz, lx / 2), T @ _RX90
    if p.kind == "box":
        return mg.Box([lx, ly, lz]), T
    if p.kind == "sphere":
        return mg.Sphere(lx / 2), T
    if p.kind == "ellipsoid":
        return mg.Ellipsoid([lx / 2, ly / 2, lz / 2]), T
    raise ValueError(f"unsupported primitive kind {p.kind!r}")  # pragma: no cover


def _set_primitive(node: Any, p: geometry.Primitive) -> None:
    geom, T = meshcat_geometry(p)
    node.set_object(geom, mg.MeshLambertMaterial(color=_rgb(p.rgba), opacity=float(p.rgba[3])))
    node.set_transform(T)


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
        for p in geometry.primitives(g):
            _set_primitive(parent[p.name], p)
    for name, pts, rgba in (
        ("reference", rs.reference_path, geometry.REFERENCE_RGBA),
        ("actual", rs.path, geometry.ACTUAL_RGBA),
    ):
        node = root["paths"][name]
        marker = geometry.point_marker(name, pts, rgba)
        if marker is not None:  # a constant reference: mark the point
            _set_primitive(node, marker)
        elif len(pts) >= 2:
            line = mg.PointsGeometry(np.ascontiguousarray(pts.T, dtype=np.float32))
            node.set_object(mg.Line(line, mg.LineBasicMaterial(color=_rgb(rgba), linewidth=2.0)))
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
