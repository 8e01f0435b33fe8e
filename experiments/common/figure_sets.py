"""The paper-style figure set of one reference (figs. 3–12)."""

from __future__ import annotations

from pathlib import Path

from puma_ismc import figures
from puma_ismc.episode import Recording

FIGURES = (
    ("positions", figures.positions, "positions and velocities"),
    ("torques", figures.torques, "control torques"),
    ("errors", figures.errors, "tracking errors"),
    ("integral", figures.integral, "−τ0 vs G(q) + τ_l"),
)


def standard_figures(
    ref: str, group: list[Recording], out: Path, what: str
) -> list[tuple[str, Path]]:
    """(caption, PNG path) pairs; the integral figure only if a controller records ``tau0``."""
    sets = list(FIGURES)
    if group and group[0].config.space == "task":
        sets.append(("path", figures.task_path, "wrist path"))
    if not any("tau0" in r.signals for r in group):
        sets = [f for f in sets if f[0] != "integral"]
    out_figs = []
    for suffix, fn, caption in sets:
        title = f"{what}: {caption}"
        out_figs.append((title, fn(group, out / f"{ref}-{suffix}.png", title)))
    return out_figs
