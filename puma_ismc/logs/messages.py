"""The messages of an episode, in log-time order, for the MCAP file and the live stream alike.

:func:`iter_messages` turns a :class:`~puma_ismc.episode.Recording` into (topic, payload,
log_time ns) tuples: ``/scene`` once at t = 0, then per control step ``/joint_states``, the JSON
rows (:func:`json_fields`), ``/tf`` at ≤ 100 Hz and the ``/events`` of that step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np
from foxglove.messages import (
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    Log,
    LogLevel,
    Quaternion,
    Vector3,
)

from puma_ismc.episode import STATE_SPEC, Recording, prepare_plant
from puma_ismc.logs.events import Event, episode_events
from puma_ismc.logs.foxglove_scene import scene_update
from puma_ismc.logs.json_rows import JsonRows
from puma_ismc.logs.schemas import (
    JSON_FIELDS,
    LOGGER_NAME,
    SIGNALS_TOPIC,
    TF_RATE_HZ,
    LogMessage,
    timestamp,
)
from puma_ismc.viewers import geometry

Fields = list[tuple[str, np.ndarray]]  # (field name, one row per control step), message order


def signal_fields(rec: Recording) -> Fields:
    """The fields of ``/signals``: t and the controller's signals, each flattened to (n, k);
    empty for a controller without signals. The one controller-dependent part of a log;
    :func:`puma_ismc.logs.reader.read_signals` reads them back."""
    if not rec.signals:
        return []
    n = len(rec.arrays["t"])
    return [("t", rec.arrays["t"])] + [
        (k, np.asarray(v, float).reshape(n, -1)) for k, v in rec.signals.items()
    ]


def json_fields(rec: Recording) -> dict[str, Fields]:
    """(field name, array) of every JSON channel (topic → fields, in message order)."""
    out = {topic: [(k, rec.arrays[k]) for k in names] for topic, names in JSON_FIELDS.items()}
    if rec.signals:
        out[SIGNALS_TOPIC] = signal_fields(rec)
    return out


def _tf_every(dt: float, rate: float) -> int:
    return max(1, math.ceil(1.0 / (rate * dt) - 1e-9))


def iter_messages(
    rec: Recording, model: mujoco.MjModel | None = None, *, tf_rate: float = TF_RATE_HZ
) -> Iterator[LogMessage]:
    """The episode as (topic, payload, log_time) in log-time order; shared by file and live.

    ``model`` is the plant the episode ran on (default: rebuilt from ``rec.config``, variations
    included). Body poses (world frame) come from the recorded MuJoCo states (``mj_setState`` +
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
        spec = int(rec.meta.get("state_spec", STATE_SPEC))
        poses = geometry.body_poses(m, A["state"], spec, tf_rows)
    else:
        poses = geometry.body_poses(m, A["q"], int(mujoco.mjtState.mjSTATE_QPOS), tf_rows)
    frames = geometry.body_names(m)
    joints = [m.joint(j).name for j in range(m.njnt)]
    encoders = {topic: JsonRows(fields) for topic, fields in json_fields(rec).items()}
    events: dict[int, list[Event]] = {}
    for k, ev in episode_events(rec):
        events.setdefault(k, []).append(ev)
    js_rows = list(zip(A["q"].tolist(), A["qd"].tolist(), A["tau"].tolist(), strict=True))
    tf_pos = poses[0].tolist()
    tf_quat = poses[1].tolist()
    control, reference, task, measured = (encoders[k].encode for k in JSON_FIELDS)
    signals = encoders[SIGNALS_TOPIC].encode if SIGNALS_TOPIC in encoders else None
    levels = {"Info": LogLevel.Info, "Warning": LogLevel.Warning, "Error": LogLevel.Error}

    yield "/scene", scene_update(m, rec, ns[0] if n else 0), ns[0] if n else 0
    for k in range(n):
        t_ns = ns[k]
        ts = timestamp(t_ns)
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
        if signals is not None:
            yield SIGNALS_TOPIC, signals(k), t_ns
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
