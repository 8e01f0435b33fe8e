"""Episode logs: MCAP files for Foxglove, written after the episode from the recorded arrays.

:func:`iter_messages` (``messages``) turns a :class:`~puma_ismc.episode.Recording` into Foxglove
messages in log-time order; :func:`write_mcap` (``writer``) writes them to a file and
:mod:`puma_ismc.viewers.live` streams them to a Foxglove WebSocket server; :func:`read_episode`
(``reader``) reads a file back into arrays. Every ``log_time`` is the *simulated* time in ns from
the episode start. Channels (``schemas``; one row = one control step):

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

Foxglove plots them as ``/control.e[0]``, ``/joint_states.joints[1].position`` and so on, with
the layout of ``layout``. JSON numbers are written with Python's ``repr``, which round-trips
float64 exactly; a non-finite value (a diverged episode) is written as ``null``, read as NaN.
"""

from puma_ismc.exceptions import LogError
from puma_ismc.logs.events import Event, episode_events
from puma_ismc.logs.foxglove_scene import foxglove_primitives, scene_update
from puma_ismc.logs.layout import LAYOUT_PATH, foxglove_layout, layout_json, write_layout
from puma_ismc.logs.messages import iter_messages, json_fields, signal_fields
from puma_ismc.logs.reader import LoggedEpisode, TfTrack, read_episode
from puma_ismc.logs.schemas import (
    FORMAT_VERSION,
    JSON_SCHEMAS,
    LOGGER_NAME,
    META_EPISODE,
    META_ERROR,
    META_VERSIONS,
    ROW_TOPICS,
    TF_RATE_HZ,
    TOPICS,
    LogMessage,
    Payload,
    make_channels,
)
from puma_ismc.logs.writer import write_mcap

__all__ = [
    "FORMAT_VERSION",
    "JSON_SCHEMAS",
    "LAYOUT_PATH",
    "LOGGER_NAME",
    "META_EPISODE",
    "META_ERROR",
    "META_VERSIONS",
    "ROW_TOPICS",
    "TF_RATE_HZ",
    "TOPICS",
    "Event",
    "LogError",
    "LogMessage",
    "LoggedEpisode",
    "Payload",
    "TfTrack",
    "episode_events",
    "foxglove_layout",
    "foxglove_primitives",
    "iter_messages",
    "json_fields",
    "layout_json",
    "make_channels",
    "read_episode",
    "scene_update",
    "signal_fields",
    "write_layout",
    "write_mcap",
]
