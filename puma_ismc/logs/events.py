"""The ``/events`` of an episode: start, load steps, saturation start/end per joint, divergence."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from puma_ismc.episode import Recording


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
        kind = c.controller.name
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
