"""The ``/scene`` of a log: the arm's visual geoms as Foxglove primitives, plus wrist paths.

Each body's shapes form one entity, frame-locked to the body frame, so it follows ``/tf``; the
reference (green) and actual (red) wrist paths are in frame ``world`` (z up, m).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Vector3,
)

from puma_ismc.episode import Recording
from puma_ismc.logs.schemas import timestamp
from puma_ismc.viewers import geometry as scene


def _color(rgba: tuple[float, ...]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _pose(pos: Any, quat_wxyz: Any) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return Pose(
        position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
        orientation=Quaternion(x=x, y=y, z=z, w=w),
    )


def _offset_pose(g: scene.VisualGeom, dz: float) -> Pose:
    """The geom's pose moved by ``dz`` along its own z axis."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(g.quat))
    return _pose(np.asarray(g.pos) + dz * R.reshape(3, 3)[:, 2], g.quat)


def geom_primitives(g: scene.VisualGeom) -> dict[str, list]:
    """Foxglove primitives drawing one MuJoCo geom, in its body frame.

    cylinder → CylinderPrimitive (Foxglove's is along z like MuJoCo's), capsule → cylinder + two
    end spheres, box → cube, sphere/ellipsoid → sphere, plane → a thin cube whose top is the plane.
    Returns ``{"cylinders": [...], "spheres": [...], "cubes": [...]}`` (some lists empty).
    """
    out: dict[str, list] = {"cylinders": [], "spheres": [], "cubes": []}
    c = _color(g.rgba)
    pose = _pose(g.pos, g.quat)
    s = g.size
    if g.kind in ("cylinder", "capsule"):
        d, h = 2 * s[0], 2 * s[1]
        out["cylinders"].append(
            CylinderPrimitive(
                pose=pose, size=Vector3(x=d, y=d, z=h), bottom_scale=1.0, top_scale=1.0, color=c
            )
        )
        if g.kind == "capsule":
            for dz in (-s[1], s[1]):
                out["spheres"].append(
                    SpherePrimitive(pose=_offset_pose(g, dz), size=Vector3(x=d, y=d, z=d), color=c)
                )
    elif g.kind == "box":
        out["cubes"].append(
            CubePrimitive(pose=pose, size=Vector3(x=2 * s[0], y=2 * s[1], z=2 * s[2]), color=c)
        )
    elif g.kind == "sphere":
        d = 2 * s[0]
        out["spheres"].append(SpherePrimitive(pose=pose, size=Vector3(x=d, y=d, z=d), color=c))
    elif g.kind == "ellipsoid":
        size = Vector3(x=2 * s[0], y=2 * s[1], z=2 * s[2])
        out["spheres"].append(SpherePrimitive(pose=pose, size=size, color=c))
    elif g.kind == "plane":
        sx, sy = g.plane_extent()
        t = scene.PLANE_THICKNESS
        size = Vector3(x=sx, y=sy, z=t)
        out["cubes"].append(CubePrimitive(pose=_offset_pose(g, -t / 2), size=size, color=c))
    return out


def _line(points_world: np.ndarray, rgba: tuple[float, ...], thickness: float) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=_pose((0, 0, 0), (1, 0, 0, 0)),
        thickness=thickness,
        scale_invariant=False,
        points=[Point3(x=p[0], y=p[1], z=p[2]) for p in points_world.tolist()],
        color=_color(rgba),
    )


#: Colours of the drawn wrist paths (RGBA).
REFERENCE_RGBA = (0.1, 0.7, 0.2, 1.0)
ACTUAL_RGBA = (0.9, 0.2, 0.2, 1.0)


def scene_update(m: mujoco.MjModel, rec: Recording, ns: int = 0) -> SceneUpdate:
    """Static scene: one entity per body with its geoms (frame-locked to the body frame, so it
    follows ``/tf``), plus the reference (green) and actual (red) wrist paths in frame ``world``
    (a path that stays at one point, such as a constant reference, as a small sphere)."""
    by_body: dict[str, dict[str, list]] = {}
    for g in scene.visual_geoms(m):
        prims = by_body.setdefault(g.body, {"cylinders": [], "spheres": [], "cubes": []})
        for kind, items in geom_primitives(g).items():
            prims[kind].extend(items)
    ts = timestamp(ns)
    entities = [
        SceneEntity(timestamp=ts, frame_id=body, id=f"body/{body}", frame_locked=True, **prims)
        for body, prims in by_body.items()
    ]
    for name, key, rgba in (
        ("reference_path", "x_ref", REFERENCE_RGBA),
        ("path", "x", ACTUAL_RGBA),
    ):
        pts = scene.downsample_path(scene.to_world(m, rec.arrays[key]))
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) and scene.is_point(pts):  # a constant reference: mark the point
            d = 2 * scene.MARKER_RADIUS
            marker = SpherePrimitive(
                pose=_pose(pts[0], (1, 0, 0, 0)), size=Vector3(x=d, y=d, z=d), color=_color(rgba)
            )
            entities.append(SceneEntity(timestamp=ts, frame_id="world", id=name, spheres=[marker]))
        elif len(pts) >= 2:
            line = _line(pts, rgba, 0.004)
            entities.append(SceneEntity(timestamp=ts, frame_id="world", id=name, lines=[line]))
    return SceneUpdate(entities=entities)
