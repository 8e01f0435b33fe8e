"""PNG figures in the style of the paper's figures 3–12, from recorded episodes.

Each function takes the recordings of one reference (one per controller) and writes one PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from puma_ismc import paper_model as pm  # noqa: E402
from puma_ismc.controllers import resolve  # noqa: E402
from puma_ismc.episode import Recording  # noqa: E402
from puma_ismc.exceptions import ConfigError  # noqa: E402
from puma_ismc.metrics import true_error  # noqa: E402


def _style(rec: Recording) -> dict:
    """The controller's registered label and line style (a user's: its class name, a colour
    that depends on its name)."""
    spec = resolve_for(rec)
    return {**spec.style, "label": spec.label, "lw": 1.2}


def resolve_for(rec: Recording):
    """The :class:`~puma_ismc.controllers.ControllerSpec` of a recording's controller."""
    from puma_ismc.controllers.registry import ControllerSpec

    name = rec.config.controller.name
    try:
        return resolve(name)
    except ConfigError:  # e.g. an instance given to run_episode: what its recording says
        info = rec.meta.get("controller", {})
        return ControllerSpec(name, object, info.get("label", name), {}, "subject", name)


def _load_line(ax, rec: Recording) -> None:
    if rec.config.load.enabled and rec.config.load.time <= rec.t[-1]:
        ax.axvline(rec.config.load.time, color="0.6", lw=0.8, ls=":")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def positions(recs: list[Recording], path: Path, title: str) -> Path:
    """Joint positions and velocities against their references (paper figs. 3, 7, 10)."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True)
    for i in range(3):
        axp, axv = axes[i]
        axp.plot(recs[0].t, recs[0].q_ref[:, i], color="k", lw=2.2, alpha=0.35, label="reference")
        axv.plot(recs[0].t, recs[0].qd_ref[:, i], color="k", lw=2.2, alpha=0.35)
        for r in recs:
            axp.plot(r.t, r.q[:, i], **_style(r))
            axv.plot(r.t, r.qd[:, i], **_style(r))
        axp.set_ylabel(f"q{i + 1} (rad)")
        axv.set_ylabel(f"q̇{i + 1} (rad/s)")
        for ax in (axp, axv):
            _load_line(ax, recs[0])
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def torques(recs: list[Recording], path: Path, title: str) -> Path:
    """Applied joint torques (paper figs. 4, 8, 11), with the torque limits."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i, ax in enumerate(axes):
        for r in recs:
            ax.plot(r.t, r.tau[:, i], **_style(r))
        lim = pm.TORQUE_LIMITS[i]
        ax.axhline(lim, color="0.4", lw=0.7, ls="--")
        ax.axhline(-lim, color="0.4", lw=0.7, ls="--")
        _load_line(ax, recs[0])
        ax.set_ylabel(f"τ{i + 1} (N·m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def errors(recs: list[Recording], path: Path, title: str) -> Path:
    """True tracking errors (paper figs. 5, 9, 12): whole episode and a zoom from 1 s on."""
    task = recs[0].config.space == "task"
    unit, names = ("mm", "xyz") if task else ("mrad", ["q1", "q2", "q3"])
    scale = 1e3
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), sharex="col")
    for i in range(3):
        for r in recs:
            e = true_error(r)[:, i] * scale
            axes[i, 0].plot(r.t, e, **_style(r))
            sel = r.t >= 1.0
            axes[i, 1].plot(r.t[sel], e[sel], **_style(r))
        for ax in axes[i]:
            _load_line(ax, recs[0])
            ax.axhline(0, color="k", lw=0.5)
            ax.grid(alpha=0.3)
        axes[i, 0].set_ylabel(f"e_{names[i]} ({unit})")
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[0, 1].set_title("from t = 1 s", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def integral(recs: list[Recording], path: Path, title: str) -> Path:
    """The ISMC integral term against the static torques (paper fig. 6).

    Plotted is −τ0, the torque the integral term supplies (the law subtracts τ0), against
    G(q) + τ_l; in task space both sides are mapped to joint torques, −Jᵀ f0 vs G + τ_l.
    """
    ismc = [r for r in recs if "tau0" in r.signals]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    if not ismc:
        plt.close(fig)
        return path
    ref = ismc[0]
    target = pm.gravity(ref.q[:, :3]) + ref.load[:, :3]
    for i, ax in enumerate(axes):
        ax.plot(ref.t, target[:, i], color="k", lw=2.2, alpha=0.35, label="G(q) + τ_l")
        for r in ismc:
            comp = -r.signals["tau0"]
            if r.config.space == "task":
                comp = -np.einsum("nji,nj->ni", pm.jacobian(r.q[:, :3]), r.signals["tau0"])
            ax.plot(r.t, comp[:, i], **_style(r))
        _load_line(ax, ref)
        ax.set_ylabel(f"joint {i + 1} (N·m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def task_path(recs: list[Recording], path: Path, title: str) -> Path:
    """Wrist-centre path in the x–y plane of eq. 25's frame, after the first second."""
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    r0 = recs[0]
    ax.plot(r0.x_ref[:, 0], r0.x_ref[:, 1], color="k", lw=2.5, alpha=0.35, label="reference")
    for r in recs:
        sel = r.t >= 1.0
        ax.plot(r.x[sel, 0], r.x[sel, 1], **_style(r))
    ax.set_xlabel("x (m, eq. 25 frame)")
    ax.set_ylabel("y (m, eq. 25 frame)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)
