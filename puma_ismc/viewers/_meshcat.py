"""The one place meshcat is imported: meshcat 0.3.2 imports the deprecated
``zmq.eventloop.ioloop``, whose ``DeprecationWarning`` is silenced here."""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from meshcat.servers.tree import SceneTree, find_node, walk

__all__ = [
    "Animation",
    "AnimationClip",
    "AnimationTrack",
    "SceneTree",
    "find_node",
    "meshcat",
    "mg",
    "walk",
]
