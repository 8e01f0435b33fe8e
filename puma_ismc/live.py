"""Compatibility module: the Foxglove live stream lives in :mod:`puma_ismc.viewers.live`
(``from puma_ismc import live`` keeps working for scripts written before the split)."""

from puma_ismc.viewers.live import (
    DEFAULT_PORT,
    SCENE_REPEAT_NS,
    SUBSCRIBE_GRACE_S,
    TIME_BROADCAST_NS,
    LiveStreamer,
    stream_live,
)

__all__ = [
    "DEFAULT_PORT",
    "SCENE_REPEAT_NS",
    "SUBSCRIBE_GRACE_S",
    "TIME_BROADCAST_NS",
    "LiveStreamer",
    "stream_live",
]
