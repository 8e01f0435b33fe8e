"""What a Meshcat replay shows (:class:`ReplayScene`), built from a recording or a log.

:func:`build_replay` takes a :class:`~puma_ismc.episode.Recording` (body poses replayed from its
MuJoCo states), a :class:`~puma_ismc.logs.LoggedEpisode` or an ``.mcap`` path (poses from
``/tf``, geometry from the attached MJCF), and samples the poses at ≤ :data:`MAX_FPS` frames/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc.episode import STATE_SPEC, Recording, prepare_plant
from puma_ismc.exceptions import ReplayError
from puma_ismc.logs import LoggedEpisode, read_episode
from puma_ismc.viewers import geometry

#: Animation frame rate cap, frames/s (long, dense animations stall the viewer).
MAX_FPS = 60.0
DEFAULT_FPS = 50.0


@dataclass
class ReplayScene:
    """What a replay draws; world frame (z up), m, quaternions (w, x, y, z).

    Frame ``k`` of the animation shows ``positions[k]``, ``quaternions[k]`` (one row per body of
    ``bodies``) at episode time ``times[k]`` = k / ``fps`` s (the nearest recorded pose).
    ``geoms`` are in their body frames (:func:`~puma_ismc.viewers.geometry.primitives` draws them).
    """

    name: str
    geoms: list[geometry.VisualGeom]
    bodies: tuple[str, ...]
    fps: float
    times: np.ndarray  #: (n,) s
    positions: np.ndarray  #: (n, nbody, 3) m
    quaternions: np.ndarray  #: (n, nbody, 4) (w, x, y, z)
    reference_path: np.ndarray  #: (p, 3) m, world frame
    path: np.ndarray  #: (p, 3) m, world frame

    @property
    def duration(self) -> float:
        """Length of the animation, s."""
        return float(self.times[-1]) if len(self.times) else 0.0


def _frame_times(t_end: float, fps: float) -> np.ndarray:
    return np.arange(int(np.floor(t_end * fps + 1e-9)) + 1) / fps


def _nearest(times: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index of the sample of (sorted) ``times`` nearest to each of ``targets``."""
    if len(times) < 2:
        return np.zeros(len(targets), dtype=int)
    right = np.clip(np.searchsorted(times, targets), 1, len(times) - 1)
    left = right - 1
    return np.where(targets - times[left] <= times[right] - targets, left, right)


def build_replay(
    source: Recording | LoggedEpisode | str | Path,
    *,
    model: mujoco.MjModel | None = None,
    fps: float = DEFAULT_FPS,
) -> ReplayScene:
    """The replay of a recording (poses replayed from its MuJoCo states), of a read log, or of
    an ``.mcap`` path (poses from ``/tf``, geometry from the attached MJCF).

    ``model`` overrides the plant. ``fps`` is capped at :data:`MAX_FPS` and at the rate of the
    poses in the source. Raises :class:`~puma_ismc.logs.LogError` for an unreadable file.
    """
    if not 0 < fps <= MAX_FPS:
        raise ReplayError(f"fps = {fps}: must be in (0, {MAX_FPS:g}]")
    if isinstance(source, str | Path):
        source = read_episode(source)
    if isinstance(source, Recording):
        rec = source
        m = model if model is not None else prepare_plant(rec.config)
        t = np.asarray(rec.arrays["t"], float)
        if len(t) == 0:
            raise ReplayError(f"episode {rec.name!r} has no rows")
        dt = float(t[1] - t[0]) if len(t) > 1 else rec.config.physics.control_period
        fps = min(fps, 1.0 / dt)
        times = _frame_times(float(t[-1] - t[0]), fps)
        rows = _nearest(t - t[0], times)
        if "state" in rec.arrays:
            spec = int(rec.meta.get("state_spec", STATE_SPEC))
            pos, quat = geometry.body_poses(m, rec.arrays["state"], spec, rows)
        else:
            qpos_spec = int(mujoco.mjtState.mjSTATE_QPOS)
            pos, quat = geometry.body_poses(m, rec.arrays["q"], qpos_spec, rows)
        bodies, arrays, name = tuple(geometry.body_names(m)), rec.arrays, rec.name
    elif isinstance(source, LoggedEpisode):
        ep = source
        m = model if model is not None else ep.model()
        tf = ep.tf
        if len(tf.times) == 0:
            raise ReplayError(f"{ep.path}: no /tf messages to animate")
        if len(tf.times) > 1:
            fps = min(fps, 1.0 / float(np.median(np.diff(tf.times))))
        times = _frame_times(float(tf.times[-1] - tf.times[0]), fps)
        idx = _nearest(tf.times - tf.times[0], times)
        pos, quat = tf.positions[idx], tf.quaternions[idx]
        bodies, arrays, name = tf.frames, ep.arrays, ep.name
    else:
        raise TypeError(f"cannot replay a {type(source).__name__}")
    return ReplayScene(
        name=name,
        geoms=geometry.visual_geoms(m),
        bodies=tuple(bodies),
        fps=float(fps),
        times=times,
        positions=np.asarray(pos, float),
        quaternions=np.asarray(quat, float),
        reference_path=geometry.world_path(m, arrays["x_ref"]),
        path=geometry.world_path(m, arrays["x"]),
    )
