"""The channels of an episode log: topics, metadata names, JSON schemas, time stamps.

Every ``log_time`` is the *simulated* time in ns from the episode start (t = 0), as are the
``timestamp`` fields inside the messages (:func:`timestamp`). :func:`make_channels` creates the
channels on a Foxglove context, for the MCAP writer and the live stream alike.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import foxglove
from foxglove.channels import (
    FrameTransformsChannel,
    JointStatesChannel,
    LogChannel,
    SceneUpdateChannel,
)
from foxglove.messages import Timestamp

#: Bumped when the channel layout changes incompatibly.
FORMAT_VERSION = "1"
#: Upper bound of the ``/tf`` rate, Hz.
TF_RATE_HZ = 100.0
#: Topics every episode log has; :func:`~puma_ismc.logs.read_episode` refuses a file lacking
#: one (but /events).
TOPICS = (
    "/joint_states", "/tf", "/scene", "/control", "/reference", "/task", "/measured", "/events",
)  # fmt: skip
#: Topics with one message per control step.
ROW_TOPICS = ("/joint_states", "/control", "/reference", "/task", "/measured")
META_EPISODE = "puma_ismc.episode"
META_VERSIONS = "puma_ismc.versions"
META_ERROR = "puma_ismc.error"
LOGGER_NAME = "puma_ismc"

Payload = Any  # a foxglove message object, or the bytes of a JSON message
LogMessage = tuple[str, Payload, int]  # (topic, payload, log_time ns)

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
        "Tracking and torques per control step (joint space: rad, N·m; task space: m)",
        {
            "t": ({"type": "number"}, "simulated time, s"),
            "e": (_VEC, "true tracking error (joint: rad; task: m, eq. 25 frame)"),
            "e_meas": (_VEC, "tracking error the controller saw, from the noisy measurement"),
            "tau_cmd": (_VEC, "commanded torque, N·m"),
            "tau": (_VEC, "applied (engine-clamped) torque, N·m"),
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
JSON_FIELDS: dict[str, tuple[str, ...]] = {
    topic: tuple(s["properties"]) for topic, s in JSON_SCHEMAS.items()
}


#: The controller's own recorded states (``signals()``: the ISMC's s and τ0, a user's anything),
#: one message per control step, in a channel whose schema lists the controller's signals.
SIGNALS_TOPIC = "/signals"


def signals_schema(names: Sequence[str]) -> dict:
    """The ``/signals`` schema of a controller with these signals (each a number array)."""
    return _schema(
        "puma_ismc.Signals",
        "The controller's signals() per control step, in its own units (the ISMC: s in rad/s "
        "or m/s, tau0 in N·m or N)",
        {"t": ({"type": "number"}, "simulated time, s")}
        | {k: (_VEC, "controller signal") for k in names},
    )


def timestamp(ns: int) -> Timestamp:
    """Foxglove time stamp of a simulated time in ns."""
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def make_channels(
    ctx: foxglove.Context, signals: Sequence[str] = ()
) -> dict[str, Callable[[Payload, int], None]]:
    """Create the episode channels on ``ctx`` (and ``/signals`` if the controller has
    ``signals``); returns topic → ``log(payload, log_time_ns)``."""
    typed = {
        "/joint_states": JointStatesChannel("/joint_states", context=ctx),
        "/tf": FrameTransformsChannel("/tf", context=ctx),
        "/scene": SceneUpdateChannel("/scene", context=ctx),
        "/events": LogChannel("/events", context=ctx),
    }
    out: dict[str, Callable[[Payload, int], None]] = {
        topic: (lambda msg, t, ch=ch: ch.log(msg, log_time=t)) for topic, ch in typed.items()
    }
    schemas = dict(JSON_SCHEMAS)
    if signals:
        schemas[SIGNALS_TOPIC] = signals_schema(signals)
    for topic, schema in schemas.items():
        ch = foxglove.Channel(topic, schema=schema, context=ctx)
        out[topic] = ch.base.log  # takes (bytes, log_time)
    return out
