"""Episode logs: MCAP files for Foxglove, written after the episode from the recorded arrays.

:func:`iter_messages` turns a :class:`~puma_ismc.episode.Recording` into Foxglove messages, in
log-time order; :func:`write_mcap` writes them to a file and :mod:`puma_ismc.live` streams the
same messages to a Foxglove WebSocket server. :func:`read_episode` reads a file back into arrays.

Every ``log_time`` is the *simulated* time in ns from the episode start (t = 0), as are the
``timestamp`` fields inside the messages. Channels (one row = one control step):

=================  ==========================  ================================================
topic              schema                      content
=================  ==========================  ================================================
``/joint_states``  ``foxglove.JointStates``    q (rad), q̇ (rad/s), applied τ (N·m); every row
``/tf``            ``foxglove.FrameTransforms`` world → every body (flat tree), ≤ 100 Hz
``/scene``         ``foxglove.SceneUpdate``    visual geoms locked to body frames, reference and
                                               actual wrist paths (frame ``world``); once at t=0
``/control``       JSON ``puma_ismc.Control``  t (s), e, s, tau_cmd, tau, tau0, load, saturated
``/reference``     JSON ``puma_ismc.Reference`` q_ref (rad), qd_ref (rad/s)
``/task``          JSON ``puma_ismc.Task``     x, x_ref: wrist centre, m, eq. 25 (base) frame
``/measured``      JSON ``puma_ismc.Measured`` q_meas, qd_meas: what the controller saw
``/events``        ``foxglove.Log``            load steps, saturation start/end, divergence
=================  ==========================  ================================================

Foxglove plots them as ``/control.e[0]``, ``/joint_states.joints[1].position`` and so on.
Metadata ``puma_ismc.episode`` holds the status, seed and the full config (JSON);
``puma_ismc.versions`` the library versions and git revision. Attachments: ``model.xml`` (the
plant as MJCF, 6 significant digits), ``model.mjb`` (the exact compiled plant, for this MuJoCo
version) and the config (``config.toml`` when given, else ``config.json``).

JSON numbers are written with Python's ``repr``, which round-trips float64 exactly; a non-finite
value (a diverged episode) is written as ``null`` and read back as NaN.
"""

from __future__ import annotations

import contextlib
import json
import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import foxglove
import mujoco
import numpy as np
from foxglove.channels import (
    FrameTransformsChannel,
    JointStatesChannel,
    LogChannel,
    SceneUpdateChannel,
)
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from puma_ismc import scene
from puma_ismc.config import to_dict
from puma_ismc.episode import STATE_SPEC, ArraysByName, Recording, prepare_plant
from puma_ismc.exceptions import LogError
from puma_ismc.resources import asset_path

#: Bumped when the channel layout changes incompatibly.
FORMAT_VERSION = "1"
#: Upper bound of the ``/tf`` rate, Hz.
TF_RATE_HZ = 100.0
#: Topics every episode log has; :func:`read_episode` refuses a file lacking one (but /events).
TOPICS = (
    "/joint_states", "/tf", "/scene", "/control", "/reference", "/task", "/measured", "/events",
)  # fmt: skip
#: Topics with one message per control step.
ROW_TOPICS = ("/joint_states", "/control", "/reference", "/task", "/measured")
META_EPISODE = "puma_ismc.episode"
META_VERSIONS = "puma_ismc.versions"
META_ERROR = "puma_ismc.error"
LOGGER_NAME = "puma_ismc"
LAYOUT_PATH = asset_path("foxglove_layout.json")

_VEC = {"type": "array", "items": {"type": "number"}}
_BOOLS = {"type": "array", "items": {"type": "boolean"}}


def _schema(title: str, description: str, props: dict[str, tuple[dict, str]]) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {k: {**s, "description": d} for k, (s, d) in props.items()},
        "required": list(props),
    }


#: JSON schemas of the JSON channels (topic → jsonschema); field order = order in each message.
JSON_SCHEMAS: dict[str, dict] = {
    "/control": _schema(
        "puma_ismc.Control",
        "Controller signals per control step (joint space: rad, N·m; task space: m, N)",
        {
            "t": ({"type": "number"}, "simulated time, s"),
            "e": (_VEC, "tracking error (joint: rad; task: m, eq. 25 frame)"),
            "s": (_VEC, "sliding variable s = ė + K e"),
            "tau_cmd": (_VEC, "commanded torque, N·m"),
            "tau": (_VEC, "applied (engine-clamped) torque, N·m"),
            "tau0": (_VEC, "ISMC integral state (joint: N·m, task: N); 0 for other controllers"),
            "load": (_VEC, "load torque τ_l, N·m (the plant sees τ − τ_l)"),
            "saturated": (_BOOLS, "|tau_cmd| above the joint's torque limit"),
        },
    ),
    "/reference": _schema(
        "puma_ismc.Reference",
        "Joint reference (task space: inverse kinematics of x_ref)",
        {"q_ref": (_VEC, "rad"), "qd_ref": (_VEC, "rad/s")},
    ),
    "/task": _schema(
        "puma_ismc.Task",
        "Wrist centre and its reference in eq. 25's (base) frame, z down",
        {"x": (_VEC, "m"), "x_ref": (_VEC, "m")},
    ),
    "/measured": _schema(
        "puma_ismc.Measured",
        "Noisy joint measurement the controller saw",
        {"q_meas": (_VEC, "rad"), "qd_meas": (_VEC, "rad/s")},
    ),
}
#: Fields (= array names) of each JSON channel, in message order.
_JSON_FIELDS = {topic: list(s["properties"]) for topic, s in JSON_SCHEMAS.items()}


# ----------------------------------------------------------------------------- messages

Payload = Any  # a foxglove message object, or the bytes of a JSON message
LogMessage = tuple[str, Payload, int]  # (topic, payload, log_time ns)


def _ts(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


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
    ts = _ts(ns)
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


def _vec(a: np.ndarray) -> str:
    return "[" + ",".join(f"{float(v):g}" for v in a) + "]"


@dataclass(frozen=True)
class Event:
    """One ``/events`` entry: simulated time (s), Foxglove log level name, text."""

    t: float
    level: str
    message: str


def episode_events(rec: Recording) -> list[tuple[int, Event]]:
    """(row, event) for the start, load steps, saturation start/end per joint and divergence,
    in row order (the start event makes ``/events`` present in every log)."""
    A = rec.arrays
    t = A["t"]
    n = len(t)
    out: list[tuple[int, Event]] = []
    if n:
        c = rec.config
        kind = c.controller.kind + (
            f"/{c.controller.switching}" if c.controller.kind == "ismc" else ""
        )
        text = (
            f"episode {rec.name!r} starts: {kind}, {c.space} space, {c.reference.kind} reference, "
            f"seed {c.seed}"
        )
        out.append((0, Event(float(t[0]), "Info", text)))
    load = A["load"]
    if n and np.any(load[0] != 0):
        out.append((0, Event(float(t[0]), "Info", f"load applied: τ_l = {_vec(load[0])} N·m")))
    for k in np.flatnonzero(np.any(load[1:] != load[:-1], axis=1)) + 1:
        msg = f"load step: τ_l = {_vec(load[k])} N·m (was {_vec(load[k - 1])})"
        out.append((int(k), Event(float(t[k]), "Info", msg)))
    sat = np.asarray(A["saturated"], bool)
    for j in range(sat.shape[1] if sat.ndim == 2 else 0):
        col = np.r_[False, sat[:, j], False].astype(np.int8)
        starts = np.flatnonzero(np.diff(col) == 1)
        ends = np.flatnonzero(np.diff(col) == -1)
        for k0, k1 in zip(starts, ends, strict=True):
            msg = f"joint {j + 1} saturated: |tau_cmd| above its torque limit"
            out.append((int(k0), Event(float(t[k0]), "Warning", msg)))
            if k1 < n:
                msg = f"joint {j + 1} saturation ended after {t[k1] - t[k0]:.3f} s"
                out.append((int(k1), Event(float(t[k1]), "Info", msg)))
    if rec.status == "diverged" and n:
        out.append((n - 1, Event(float(t[n - 1]), "Error", rec.message or "episode diverged")))
    out.sort(key=lambda ke: ke[0])
    return out


class _JsonRows:
    """Row-wise JSON encoder for float fields followed by bool fields.

    Each row is formatted with one ``%`` on a precompiled template (``repr`` of Python floats:
    the shortest text that reads back to the same float64), several times faster than
    ``json.dumps`` of a dict. Rows with a non-finite value take the slow path, which writes
    ``null`` there (NaN and Infinity are not JSON).
    """

    def __init__(self, fields: list[tuple[str, np.ndarray]]):
        fields = [(k, np.asarray(a)) for k, a in fields]
        floats = [(k, a) for k, a in fields if a.dtype != bool]
        bools = [(k, a) for k, a in fields if a.dtype == bool]
        if [k for k, _ in fields] != [k for k, _ in floats + bools]:
            raise ValueError("bool fields must come after the float fields")
        n = len(fields[0][1])
        self.fields = fields
        parts = [
            f'"{k}":' + ("%r" if a.ndim == 1 else "[" + ",".join(["%r"] * a.shape[1]) + "]")
            for k, a in floats
        ]
        self.template = "{" + ",".join(parts)
        if floats:
            F = np.concatenate([a.reshape(n, -1).astype(float) for _, a in floats], axis=1)
            self.rows = [tuple(r) for r in F.tolist()]
            self.bad = set(np.flatnonzero(~np.isfinite(F).all(axis=1)).tolist())
        else:
            self.rows, self.bad = [()] * n, set()
        lead = "," if floats and bools else ""
        pieces = [self._bool_texts(k, a) for k, a in bools]
        self.tails = [lead + ",".join(p) + "}" for p in zip(*pieces, strict=True)] or ["}"] * n

    @staticmethod
    def _bool_texts(key: str, a: np.ndarray) -> list[str]:
        """``"key":[true,false,...]`` per row, through a table of the distinct rows."""
        a2 = a.reshape(len(a), -1)
        code = (a2.astype(np.int64) << np.arange(a2.shape[1])).sum(axis=1).tolist()
        width = a2.shape[1]
        table = {
            c: f'"{key}":['
            + ",".join("true" if c >> j & 1 else "false" for j in range(width))
            + "]"
            for c in set(code)
        }
        return [table[c] for c in code]

    def encode(self, k: int) -> bytes:
        """Row ``k`` as UTF-8 JSON."""
        if k in self.bad:
            return self._slow(k)
        return (self.template % self.rows[k] + self.tails[k]).encode()

    def _slow(self, k: int) -> bytes:
        def clean(v: Any) -> Any:
            if isinstance(v, list):
                return [clean(x) for x in v]
            return v if isinstance(v, bool) or math.isfinite(v) else None

        obj = {name: clean(a[k].tolist()) for name, a in self.fields}
        return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _tf_every(dt: float, rate: float) -> int:
    return max(1, math.ceil(1.0 / (rate * dt) - 1e-9))


def iter_messages(
    rec: Recording, model: mujoco.MjModel | None = None, *, tf_rate: float = TF_RATE_HZ
) -> Iterator[LogMessage]:
    """The episode as (topic, payload, log_time) in log-time order; shared by file and live.

    ``model`` is the plant the episode ran on (default: rebuilt from ``rec.config``, variations
    included). Body poses come from the recorded MuJoCo states (``mj_setState`` +
    ``mj_kinematics``, exact), or from ``q`` when the recording has no ``state`` array.
    ``/tf`` is sent on every ``ceil(1 / (tf_rate · dt))``-th row, so at most ``tf_rate`` Hz.
    """
    m = model if model is not None else prepare_plant(rec.config)
    A = rec.arrays
    t = np.asarray(A["t"], float)
    n = len(t)
    ns = np.rint(t * 1e9).astype(np.int64).tolist()
    dt = float(t[1] - t[0]) if n > 1 else rec.config.physics.control_period
    every = _tf_every(dt, tf_rate)
    tf_rows = range(0, n, every)
    if "state" in A:
        poses = scene.body_poses(
            m, A["state"], int(rec.meta.get("state_spec", STATE_SPEC)), tf_rows
        )
    else:
        poses = scene.body_poses(m, A["q"], int(mujoco.mjtState.mjSTATE_QPOS), tf_rows)
    frames = scene.body_names(m)
    joints = [m.joint(j).name for j in range(m.njnt)]
    encoders = {
        topic: _JsonRows([(k, A[k]) for k in names]) for topic, names in _JSON_FIELDS.items()
    }
    events: dict[int, list[Event]] = {}
    for k, ev in episode_events(rec):
        events.setdefault(k, []).append(ev)
    js_rows = list(zip(A["q"].tolist(), A["qd"].tolist(), A["tau"].tolist(), strict=True))
    tf_pos = poses[0].tolist()
    tf_quat = poses[1].tolist()
    control, reference, task, measured = (encoders[k].encode for k in _JSON_FIELDS)
    levels = {"Info": LogLevel.Info, "Warning": LogLevel.Warning, "Error": LogLevel.Error}

    yield "/scene", scene_update(m, rec, ns[0] if n else 0), ns[0] if n else 0
    for k in range(n):
        t_ns = ns[k]
        ts = _ts(t_ns)
        q, qd, tau = js_rows[k]
        yield (
            "/joint_states",
            JointStates(
                timestamp=ts,
                joints=[
                    JointState(name=nm, position=a, velocity=b, effort=c)
                    for nm, a, b, c in zip(joints, q, qd, tau, strict=False)
                ],
            ),
            t_ns,
        )
        yield "/control", control(k), t_ns
        yield "/reference", reference(k), t_ns
        yield "/task", task(k), t_ns
        yield "/measured", measured(k), t_ns
        if k % every == 0:
            i = k // every
            yield (
                "/tf",
                FrameTransforms(
                    transforms=[
                        FrameTransform(
                            timestamp=ts,
                            parent_frame_id="world",
                            child_frame_id=f,
                            translation=Vector3(x=p[0], y=p[1], z=p[2]),
                            rotation=Quaternion(x=r[1], y=r[2], z=r[3], w=r[0]),
                        )
                        for f, p, r in zip(frames, tf_pos[i], tf_quat[i], strict=True)
                    ]
                ),
                t_ns,
            )
        for ev in events.get(k, ()):
            msg = Log(timestamp=ts, level=levels[ev.level], message=ev.message, name=LOGGER_NAME)
            yield "/events", msg, t_ns


def make_channels(ctx: foxglove.Context) -> dict[str, Callable[[Payload, int], None]]:
    """Create the episode channels on ``ctx``; returns topic → ``log(payload, log_time_ns)``."""
    typed = {
        "/joint_states": JointStatesChannel("/joint_states", context=ctx),
        "/tf": FrameTransformsChannel("/tf", context=ctx),
        "/scene": SceneUpdateChannel("/scene", context=ctx),
        "/events": LogChannel("/events", context=ctx),
    }
    out: dict[str, Callable[[Payload, int], None]] = {
        topic: (lambda msg, t, ch=ch: ch.log(msg, log_time=t)) for topic, ch in typed.items()
    }
    for topic, schema in JSON_SCHEMAS.items():
        ch = foxglove.Channel(topic, schema=schema, context=ctx)
        out[topic] = ch.base.log  # takes (bytes, log_time)
    return out


# ----------------------------------------------------------------------------- writing


def _metadata(rec: Recording, m: mujoco.MjModel) -> dict[str, str]:
    meta = rec.meta
    cfg = meta.get("config")
    if cfg is None:
        cfg = to_dict(rec.config)
    return {
        "format_version": FORMAT_VERSION,
        "name": rec.name,
        "status": rec.status,
        "message": rec.message,
        "seed": str(meta.get("seed", rec.config.seed)),
        "config": json.dumps(cfg, sort_keys=True),
        "rows": str(len(rec.arrays["t"])),
        "control_period": repr(float(rec.config.physics.control_period)),
        "timestep": repr(float(meta.get("timestep", m.opt.timestep))),
        "integrator": str(meta.get("integrator", rec.config.physics.integrator)),
        "substeps": str(meta.get("substeps", "")),
        "state_spec": str(meta.get("state_spec", int(STATE_SPEC))),
        "joints": ",".join(m.joint(j).name for j in range(m.njnt)),
    }


def _model_mjb(m: mujoco.MjModel) -> bytes:
    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf.tobytes()


def write_mcap(
    rec: Recording,
    path: str | Path,
    *,
    model: mujoco.MjModel | None = None,
    config_text: str | None = None,
    chunk_size: int = 1 << 20,
    compression_threads: int = 0,
    overwrite: bool = True,
) -> Path:
    """Write ``rec`` to an MCAP file (zstd chunks of ``chunk_size`` bytes, uncompressed).

    One :class:`foxglove.Context` per call, so episodes never mix. ``model`` is the plant the
    episode ran on (default: rebuilt from ``rec.config``). ``config_text`` (the TOML the episode
    came from) is attached as ``config.toml``, else the config is attached as ``config.json``.
    The file is always finalized: if building a message fails, the messages so far, the
    metadata and a ``puma_ismc.error`` metadata record are written, then the error propagates.
    ``compression_threads=0`` compresses on the calling thread (best for process pools).
    """
    path = Path(path)
    m = model if model is not None else prepare_plant(rec.config)
    if path.exists() and not overwrite:
        raise LogError(f"{path}: exists (pass overwrite=True to replace it)")
    meta = _metadata(rec, m)
    versions = {k: str(v) for k, v in rec.meta.get("versions", {}).items()}
    xml = scene.plant_xml(m)  # warns if the MJCF cannot reproduce the plant
    cfg_name, cfg_type, cfg_data = (
        ("config.toml", "application/toml", config_text)
        if config_text is not None
        else ("config.json", "application/json", json.dumps(json.loads(meta["config"]), indent=2))
    )
    ctx = foxglove.Context()
    opts = MCAPWriteOptions(
        compression=MCAPCompression.Zstd,
        chunk_size=chunk_size,
        compression_threads=compression_threads,
        profile="",
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=opts)
    except Exception as exc:
        raise LogError(f"{path}: cannot open for writing: {exc}") from exc
    with writer:
        writer.write_metadata(META_EPISODE, meta)
        if versions:
            writer.write_metadata(META_VERSIONS, versions)
        for name, media, data in (
            ("model.xml", "application/xml", xml.encode()),
            ("model.mjb", "application/x-mujoco-mjb", _model_mjb(m)),
            (cfg_name, cfg_type, cfg_data.encode()),
        ):
            writer.attach(log_time=0, create_time=0, name=name, media_type=media, data=data)
        log = make_channels(ctx)
        count = 0
        try:
            for topic, payload, t_ns in iter_messages(rec, m):
                log[topic](payload, t_ns)
                count += 1
        except BaseException as exc:
            note = {"error": f"{type(exc).__name__}: {exc}", "messages_written": str(count)}
            with contextlib.suppress(Exception):  # keep the original error
                writer.write_metadata(META_ERROR, note)
            raise
    return path


# ----------------------------------------------------------------------------- layout


def foxglove_layout() -> Any:
    """The Foxglove layout for episode logs: 3D view (``/scene`` + ``/tf``), events, and plots
    of e, τ and τ0 per joint from ``/control`` and of q against q_ref."""
    from foxglove import layouts as L

    def plot(title: str, series: list[tuple[str, str]], ylabel: str) -> Any:
        return L.PlotPanel(
            title=title,
            config=L.PlotConfig(
                paths=[L.PlotSeries(value=v, label=lab, enabled=True) for v, lab in series],
                show_legend=True,
                legend_display="floating",
                y_axis_label=ylabel,
                is_synced=True,
            ),
        )

    three_d = L.ThreeDeePanel(
        title="PUMA 560",
        config=L.ThreeDeeConfig(
            follow_tf="world",
            topics={"/scene": L.BaseRendererSceneUpdateTopicSettings(visible=True)},
            camera_state=L.ThreeDeeCameraState(
                distance=2.8, perspective=True, phi=60.0, theta_offset=45.0, target=(0, 0, 0.6)
            ),
        ),
    )
    per_joint = [
        plot("tracking error e", [(f"/control.e[{i}]", f"e{i + 1}") for i in range(3)], "e"),
        plot("applied torque τ", [(f"/control.tau[{i}]", f"τ{i + 1}") for i in range(3)], "N·m"),
        plot("ISMC integral τ0", [(f"/control.tau0[{i}]", f"τ0_{i + 1}") for i in range(3)], "τ0"),
        plot(
            "joints q and q_ref",
            [(f"/joint_states.joints[{i}].position", f"q{i + 1}") for i in range(3)]
            + [(f"/reference.q_ref[{i}]", f"q_ref{i + 1}") for i in range(3)],
            "rad",
        ),
    ]
    left = L.SplitContainer(
        direction="column",
        items=[
            L.SplitItem(proportion=3, content=three_d),
            L.SplitItem(proportion=1, content=L.LogPanel(title="events")),
        ],
    )
    right = L.SplitContainer(
        direction="column", items=[L.SplitItem(proportion=1, content=p) for p in per_joint]
    )
    return L.Layout(
        content=L.SplitContainer(
            direction="row",
            items=[
                L.SplitItem(proportion=1, content=left),
                L.SplitItem(proportion=1, content=right),
            ],
        )
    )


def layout_json() -> str:
    """The layout of :func:`foxglove_layout` as the JSON text Foxglove imports."""
    return json.dumps(json.loads(foxglove_layout().to_json()), indent=2, sort_keys=True) + "\n"


def write_layout(path: str | Path = LAYOUT_PATH) -> Path:
    """Write the Foxglove layout (``assets/foxglove_layout.json`` by default)."""
    path = Path(path)
    path.write_text(layout_json())
    return path


# ----------------------------------------------------------------------------- reading


@dataclass
class TfTrack:
    """Body poses from ``/tf``: ``times`` (n,) s; ``positions`` (n, nframes, 3) m and
    ``quaternions`` (n, nframes, 4) (w, x, y, z), world frame, in the order of ``frames``."""

    times: np.ndarray
    frames: tuple[str, ...]
    positions: np.ndarray
    quaternions: np.ndarray


@dataclass
class LoggedEpisode(ArraysByName):
    """An episode read back from an MCAP file.

    ``arrays`` has t, q, qd, tau, e, s, tau_cmd, tau0, load, saturated, q_ref, qd_ref, x, x_ref,
    q_meas, qd_meas (float64, ``saturated`` bool), one row per control step, as in the
    :class:`~puma_ismc.episode.Recording`; ``rec.q`` style access works too. ``complete`` is
    False for a truncated file or one whose writer failed (then the arrays are a prefix).
    """

    path: Path
    arrays: dict[str, np.ndarray]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    tf: TfTrack
    events: list[Event] = field(default_factory=list)
    complete: bool = True

    @property
    def info(self) -> dict[str, str]:
        """The ``puma_ismc.episode`` metadata record (str → str)."""
        return self.metadata.get(META_EPISODE, {})

    @property
    def config(self) -> dict:
        """The episode config as plain data (``config.from_dict`` rebuilds the dataclass)."""
        text = self.info.get("config")
        return json.loads(text) if text else {}

    @property
    def versions(self) -> dict[str, str]:
        return self.metadata.get(META_VERSIONS, {})

    @property
    def status(self) -> str:
        return self.info.get("status", "unknown")

    @property
    def message(self) -> str:
        return self.info.get("message", "")

    @property
    def seed(self) -> int | None:
        s = self.info.get("seed")
        return int(s) if s not in (None, "") else None

    @property
    def name(self) -> str:
        return self.info.get("name", self.path.stem)

    @property
    def model_xml(self) -> str:
        """The attached plant MJCF; raises :class:`LogError` when the file has none."""
        data = self.attachments.get("model.xml")
        if data is None:
            raise LogError(f"{self.path}: no model.xml attachment")
        return data.decode()

    def model(self) -> mujoco.MjModel:
        """The plant: the exact ``model.mjb`` when this MuJoCo can load it, else ``model.xml``."""
        mjb = self.attachments.get("model.mjb")
        if mjb is not None:
            try:
                return mujoco.MjModel.from_binary_path("model.mjb", {"model.mjb": mjb})
            except Exception:  # another MuJoCo version: fall back to the XML
                pass
        try:
            return mujoco.MjModel.from_xml_string(self.model_xml)
        except LogError:
            raise
        except Exception as exc:
            raise LogError(f"{self.path}: attached model.xml does not compile: {exc}") from exc


_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class _Raw:
    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # channel, log_time, data
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    problem: str = ""  # why the file could not be read to its end


def _read_indexed(f: Any) -> _Raw:
    from mcap.reader import SeekingReader

    reader = SeekingReader(f)
    summary = reader.get_summary()
    if summary is None:
        raise LogError("no summary section")
    raw = _Raw(schemas=dict(summary.schemas), channels=dict(summary.channels))
    for _, channel, msg in reader.iter_messages(log_time_order=False):
        raw.messages.append((channel.id, msg.log_time, msg.data))
    for md in reader.iter_metadata():
        raw.metadata[md.name] = dict(md.metadata)
    for at in reader.iter_attachments():
        raw.attachments[at.name] = bytes(at.data)
    return raw


def _read_stream(f: Any) -> _Raw:
    from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    raw = _Raw()
    f.seek(0)
    try:
        for r in StreamReader(f, skip_magic=False).records:
            if isinstance(r, Message):
                raw.messages.append((r.channel_id, r.log_time, r.data))
            elif isinstance(r, Channel):
                raw.channels[r.id] = r
            elif isinstance(r, Schema):
                raw.schemas[r.id] = r
            elif isinstance(r, Metadata):
                raw.metadata[r.name] = dict(r.metadata)
            elif isinstance(r, Attachment):
                raw.attachments[r.name] = bytes(r.data)
            elif isinstance(r, Footer):
                break
        else:
            raw.problem = "ends without a footer"
    except Exception as exc:  # a partial record at the cut: keep what was complete
        raw.problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return raw


def _scan(path: Path) -> _Raw:
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if not path.is_file():
        raise LogError(f"{path}: not a regular file")
    with open(path, "rb") as f:
        head = f.read(len(_MAGIC))
        if len(head) == 0:
            raise LogError(f"{path}: empty file, not an MCAP file")
        if head != _MAGIC:
            raise LogError(f"{path}: not an MCAP file (bad magic {head[:8]!r})")
        f.seek(0)
        try:
            return _read_indexed(f)
        except Exception as exc:
            indexed_problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raw = _read_stream(f)
    if not raw.problem:
        raw.problem = f"unindexed ({indexed_problem})"
        return raw
    warnings.warn(
        f"{path}: truncated or unfinished MCAP ({raw.problem}); read the "
        f"{len(raw.messages)} messages of its complete chunks",
        stacklevel=3,
    )
    raw.problem = "truncated: " + raw.problem
    return raw


def _decoder(path: Path, schema: Any, channel: Any) -> Callable[[bytes], Any]:
    if channel.message_encoding == "json":
        return json.loads
    if channel.message_encoding == "protobuf":
        from mcap_protobuf.decoder import DecoderFactory

        dec = DecoderFactory().decoder_for(channel.message_encoding, schema)
        if dec is not None:
            return dec
    raise LogError(
        f"{path}: channel {channel.topic} has unsupported encoding {channel.message_encoding!r}"
    )


def _float_array(rows: list, width: int | None = None) -> np.ndarray:
    a = np.array(rows, dtype=float)  # JSON null (non-finite on write) → NaN
    if width is not None and a.size == 0:
        a = a.reshape(0, width)
    return a


def read_episode(path: str | Path) -> LoggedEpisode:
    """Read an episode log written by :func:`write_mcap` back into arrays.

    Raises :class:`LogError` naming the file for a missing file, a file that is not MCAP, or an
    MCAP without this package's channels (the message lists the missing ones). A truncated file
    (writer killed) is read with a ``UserWarning`` up to its last complete chunk; the arrays then
    hold the rows every row channel has (a common prefix).
    """
    path = Path(path)
    raw = _scan(path)
    topics = {c.topic: cid for cid, c in raw.channels.items()}
    missing = [t for t in TOPICS if t not in topics and t != "/events"]
    if missing:
        if not raw.messages and raw.problem.startswith("truncated"):
            raise LogError(f"{path}: truncated before the first complete chunk; no messages")
        raise LogError(
            f"{path}: not a puma_ismc episode log; missing channels: {', '.join(missing)}"
        )
    by_channel: dict[int, list[tuple[int, bytes]]] = {cid: [] for cid in raw.channels}
    for cid, t_ns, data in raw.messages:
        by_channel.setdefault(cid, []).append((t_ns, data))

    def decoded(topic: str) -> tuple[list[int], list[Any]]:
        cid = topics[topic]
        ch = raw.channels[cid]
        dec = _decoder(path, raw.schemas.get(ch.schema_id), ch)
        items = by_channel[cid]
        try:
            return [t for t, _ in items], [dec(d) for _, d in items]
        except Exception as exc:
            raise LogError(f"{path}: cannot decode a {topic} message: {exc}") from exc

    info = raw.metadata.get(META_EPISODE, {})
    rows: dict[str, tuple[list[int], list[Any]]] = {t: decoded(t) for t in ROW_TOPICS}
    n = min(len(v[0]) for v in rows.values())
    counts = {t: len(v[0]) for t, v in rows.items()}
    complete = not raw.problem.startswith("truncated") and META_ERROR not in raw.metadata
    if META_ERROR in raw.metadata:
        err = raw.metadata[META_ERROR].get("error", "")
        warnings.warn(f"{path}: the writer stopped early ({err}); read {n} rows", stacklevel=2)
    elif complete and len(set(counts.values())) > 1:
        raise LogError(f"{path}: row channels have different message counts: {counts}")
    times = rows["/control"][0][:n]
    for t, (ts, _) in rows.items():
        if ts[:n] != times:
            raise LogError(f"{path}: {t} is not aligned with /control in log time")

    arrays: dict[str, np.ndarray] = {}
    js = rows["/joint_states"][1][:n]
    nj = len(js[0].joints) if js else len(info.get("joints", "").split(",") or [])
    arrays["q"] = _float_array([[j.position for j in m.joints] for m in js], nj)
    arrays["qd"] = _float_array([[j.velocity for j in m.joints] for m in js], nj)
    arrays["tau_joint_states"] = _float_array([[j.effort for j in m.joints] for m in js], nj)
    for topic, names in _JSON_FIELDS.items():
        msgs = rows[topic][1][:n]
        for k in names:
            col = [msg[k] for msg in msgs]
            if k == "saturated":
                arrays[k] = (
                    np.array(col, dtype=bool).reshape(n, -1) if n else np.zeros((0, nj), bool)
                )
            elif k == "t":
                arrays[k] = _float_array(col)
            else:
                arrays[k] = _float_array(col, nj)
    del arrays["tau_joint_states"]  # the same numbers as /control.tau

    tf_times, tf_msgs = decoded("/tf")
    frames = tuple(tr.child_frame_id for tr in tf_msgs[0].transforms) if tf_msgs else ()
    pos = np.array(
        [
            [(tr.translation.x, tr.translation.y, tr.translation.z) for tr in m.transforms]
            for m in tf_msgs
        ]
    ).reshape(len(tf_msgs), len(frames), 3)
    quat = np.array(
        [
            [(tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z) for tr in m.transforms]
            for m in tf_msgs
        ]
    ).reshape(len(tf_msgs), len(frames), 4)
    tf = TfTrack(np.array(tf_times, dtype=np.int64) / 1e9, frames, pos, quat)

    ev_times, ev_msgs = decoded("/events") if "/events" in topics else ([], [])
    level_names = {
        int(v.value): v.name
        for v in (LogLevel.Debug, LogLevel.Info, LogLevel.Warning, LogLevel.Error, LogLevel.Fatal)
    }
    events = [
        Event(t / 1e9, level_names.get(int(msg.level), str(msg.level)), msg.message)
        for t, msg in zip(ev_times, ev_msgs, strict=True)
    ]
    return LoggedEpisode(
        path=path,
        arrays=arrays,
        metadata=raw.metadata,
        attachments=raw.attachments,
        tf=tf,
        events=events,
        complete=complete,
    )


__all__ = [
    "Event",
    "LogError",
    "LoggedEpisode",
    "TfTrack",
    "TOPICS",
    "episode_events",
    "foxglove_layout",
    "iter_messages",
    "make_channels",
    "read_episode",
    "scene_update",
    "write_layout",
    "write_mcap",
]
