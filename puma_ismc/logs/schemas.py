"""The channels of an episode log: topics, metadata names, JSON schemas, time stamps.

Every ``log_time`` is the *simulated* time in ns from the episode start (t = 0), as are the
``timestamp`` fields inside the messages (:func:`timestamp`). :func:`make_channels` creates the
channels on a Foxglove context, for the MCAP writer and the live stream alike.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

import foxglove
from foxglove.channels import LogChannel, SceneUpdateChannel
from foxglove.messages import Timestamp

#: Bumped when the channel layout changes incompatibly (2: URDF, /tf tree, one /control).
FORMAT_VERSION = "2"
#: Upper bound of the ``/tf`` and ``/joint_states`` rate, Hz.
TF_RATE_HZ = 100.0
#: Topics every episode log has; :func:`~puma_ismc.logs.read_episode` refuses a file lacking
#: one (but /events).
TOPICS = ("/robot_description", "/joint_states", "/tf", "/scene", "/control", "/events")
#: Topics with one message per control step.
ROW_TOPICS = ("/control",)
#: Encodings of ``/control`` (``write_mcap(encoding=...)``).
ENCODINGS = ("protobuf", "json")
META_EPISODE = "puma_ismc.episode"
META_VERSIONS = "puma_ismc.versions"
META_ERROR = "puma_ismc.error"
LOGGER_NAME = "puma_ismc"
#: Schema name Foxglove's URDF layer and ROS tools take a robot description in (field ``data``).
ROBOT_DESCRIPTION_SCHEMA = "std_msgs/String"

Payload = Any  # a foxglove message object, or the bytes of a JSON or protobuf message
LogMessage = tuple[str, Payload, int]  # (topic, payload, log_time ns)

_VEC = {"type": "array", "items": {"type": "number"}}
_BOOLS = {"type": "array", "items": {"type": "boolean"}}

#: Fields of ``/control`` (control.proto), in message order, with their descriptions.
CONTROL_DOC: dict[str, str] = {
    "t": "simulated time, s",
    "q": "true joint position, rad",
    "qd": "true joint velocity, rad/s",
    "q_meas": "noisy joint position the controller saw, rad",
    "qd_meas": "noisy joint velocity the controller saw, rad/s",
    "q_ref": "joint reference (task space: IK of x_ref), rad",
    "qd_ref": "rad/s",
    "e": "true tracking error (joint: rad; task: m, eq. 25 frame)",
    "tau_cmd": "commanded torque, N·m",
    "tau": "applied (engine-clamped) torque, N·m",
    "load": "load torque τ_l, N·m (the plant sees τ − τ_l)",
    "x": "wrist centre, m, eq. 25 (base) frame, z down",
    "x_ref": "its reference, m",
    "saturated": "|tau_cmd| above the joint's torque limit",
}
CONTROL_FIELDS: tuple[str, ...] = tuple(CONTROL_DOC)
#: Arrays of a Recording that the log does not carry because they follow exactly from those it
#: does and from the config (the reference is resampled): :func:`reader.derived_errors`. Noisy
#: numbers barely compress, so each would add ≈ 0.22 MB to a 10 s episode.
DERIVED_FIELDS = ("ed", "e_meas", "ed_meas")
#: The controller's signals sit in ``/control.signals`` (a message or JSON object).
SIGNALS_FIELD = "signals"


def _schema(title: str, description: str, props: dict[str, tuple[dict, str]]) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {k: {**s, "description": d} for k, (s, d) in props.items()},
        "required": list(props),
    }


def control_json_schema(signals: Sequence[str] = ()) -> dict:
    """The jsonschema of ``/control`` in JSON encoding (the fields of control.proto; the
    controller's signals, each a number array, in the object ``signals``)."""
    props = {
        k: ({"type": "number"} if k == "t" else _BOOLS if k == "saturated" else _VEC, d)
        for k, d in CONTROL_DOC.items()
    }
    if signals:
        props[SIGNALS_FIELD] = (
            _schema("puma_ismc.Signals", "", {k: (_VEC, "controller signal") for k in signals}),
            "the controller's signals() in its own units (the ISMC: s, tau0)",
        )
    return _schema("puma_ismc.Control", "Every numeric signal of one control step", props)


#: JSON schemas of the JSON channels (topic → jsonschema) of a controller without signals.
JSON_SCHEMAS: dict[str, dict] = {"/control": control_json_schema()}
ROBOT_DESCRIPTION_JSON_SCHEMA = {
    "title": ROBOT_DESCRIPTION_SCHEMA,
    "type": "object",
    "properties": {"data": {"type": "string", "description": "URDF XML"}},
}


def timestamp(ns: int) -> Timestamp:
    """Foxglove time stamp of a simulated time in ns."""
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def make_channels(
    ctx: foxglove.Context, signals: Sequence[str] = (), encoding: str = "protobuf"
) -> dict[str, Callable[[Payload, int], None]]:
    """Create the episode channels on ``ctx``; returns topic → ``log(payload, log_time_ns)``.

    ``/joint_states``, ``/tf`` (foxglove schemas) and, in ``protobuf`` encoding, ``/control``
    take serialized protobuf bytes; ``/control`` in ``json`` encoding and
    ``/robot_description`` take JSON bytes; ``/scene`` and ``/events`` take foxglove messages.
    ``signals`` are the protobuf field names (or JSON keys) of the controller's signals."""
    from foxglove.messages import FrameTransforms, JointStates

    from puma_ismc.logs import protobuf

    if encoding not in ENCODINGS:
        raise ValueError(f"encoding = {encoding!r}: must be one of {', '.join(ENCODINGS)}")
    typed = {
        "/scene": SceneUpdateChannel("/scene", context=ctx),
        "/events": LogChannel("/events", context=ctx),
    }
    out: dict[str, Callable[[Payload, int], None]] = {
        topic: (lambda msg, t, ch=ch: ch.log(msg, log_time=t)) for topic, ch in typed.items()
    }
    raw = {
        "/joint_states": JointStates.get_schema(),
        "/tf": FrameTransforms.get_schema(),
    }
    if encoding == "protobuf":
        raw["/control"] = foxglove.Schema(
            name=protobuf.CONTROL_TYPE, encoding="protobuf", data=protobuf.control_schema(signals)
        )
    for topic, schema in raw.items():
        ch = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=ctx)
        out[topic] = lambda msg, t, ch=ch: ch.log(msg, log_time=t)
    json_channels = {"/robot_description": ROBOT_DESCRIPTION_JSON_SCHEMA}
    if encoding == "json":
        json_channels["/control"] = control_json_schema(signals)
    for topic, js in json_channels.items():
        name = js["title"]
        schema = foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(js).encode())
        ch = foxglove.Channel(topic, schema=schema, message_encoding="json", context=ctx)
        out[topic] = lambda msg, t, ch=ch: ch.log(msg, log_time=t)
    return out
