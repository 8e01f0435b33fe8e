"""Viewers of an episode: the arm's geometry converted once, then drawn by Meshcat or Foxglove.

=================  ===================================================================
module             concept
=================  ===================================================================
``geometry``       visual geoms → neutral primitives, body poses, world/base frames, MJCF
``replay_scene``   :class:`ReplayScene`, what a Meshcat replay shows, and :func:`build_replay`
``meshcat_draw``   drawing a :class:`ReplayScene` in Meshcat
``html``           the self-contained HTML replay (:class:`SceneRecorder`, no server)
``server``         Meshcat's server on 127.0.0.1 only (:class:`MeshcatServer`, :func:`serve`)
``live``           Foxglove live stream over WebSocket (:class:`LiveStreamer`)
=================  ===================================================================

The Foxglove ``/scene`` of a log is drawn by :mod:`puma_ismc.logs.foxglove_scene` from the same
primitives. This package imports nothing itself (``puma_ismc.logs`` needs ``geometry`` only).
"""
