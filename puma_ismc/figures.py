"""PNG figures in the style of the paper's figures 3–12, from recorded episodes.

Each function takes the recordings of one reference (one per controller) and writes one PNG.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from puma_ismc import metrics  # noqa: E402
from puma_ismc import paper_model as pm  # noqa: E402
from puma_ismc.controllers import resolve  # noqa: E402
from puma_ismc.controllers.registry import PLUGIN_COLORS  # noqa: E402
from puma_ismc.episode import Recording  # noqa: E402
from puma_ismc.exceptions import ConfigError  # noqa: E402
from puma_ismc.metrics import true_error  # noqa: E402


def _style(rec: Recording) -> dict:
    """The controller's registered label and line style (a user's: its class name, a colour
    that depends on its name; a named variant of an experiment: its label, and a colour that
    depends on the label, dash-dotted)."""
    spec = resolve_for(rec)
    label = rec.config.controller.label
    if label:
        color = PLUGIN_COLORS[zlib.crc32(label.encode()) % len(PLUGIN_COLORS)]
        return {"color": color, "ls": "-.", "label": label, "lw": 1.2}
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


def torque_psd(recs: list[Recording], quiet: list[Recording], path: Path, title: str) -> Path:
    """Torque PSD per controller (Welch, joints summed) after the load: noise on (solid) and
    its noise-off twin (dotted). A peak shared by every controller is the sensor noise's; one
    that survives without noise is the switching's own."""
    fig, ax = plt.subplots(figsize=(10, 5.5))
    twins = {q.name.split("~")[0]: q for q in quiet}
    for r in recs:
        st = _style(r)
        for rec, ls, suffix in ((r, "-", ""), (twins.get(r.name), ":", " (noise off)")):
            if rec is None:
                continue
            f, p = metrics.torque_psd(rec, metrics.chattering_window(rec))
            ax.semilogy(f[1:], p[1:] + 1e-16, color=st["color"], ls=ls, lw=1.0,
                        label=st["label"] + suffix)  # fmt: skip
    ax.axvline(50.0, color="0.5", lw=0.7, ls="--")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("torque PSD, joints summed (N²·m²/Hz)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    return _save(fig, path)


def sliding(recs: list[Recording], path: Path, title: str) -> Path:
    """|s| per axis on a log scale for the controllers that record s, with their ±φ boundary
    layer and the reaching time (the first time |s| ≤ φ on every axis). The paper's eq. 16
    bounds the set reached in finite time by |s_i| ≤ (d0/k1)^(1/α); its d0 (a bound on the
    disturbance Δ) is not given, so the figure shows the boundary layer φ as the set the
    smoothed law can reach at best."""
    withs = [r for r in recs if "s" in r.signals]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for r in withs:
        st = _style(r)
        s = np.abs(r.signals["s"])
        phi = r.config.controller.params.get("phi")
        inside = (s <= phi).all(axis=1) if phi else np.zeros(len(s), bool)
        reach = r.t[np.argmax(inside)] if inside.any() else None
        for i, ax in enumerate(axes):
            ax.semilogy(r.t, s[:, i] + 1e-12, **st)
            if phi and r.config.controller.params.get("switching") != "sign":
                ax.axhline(phi, color=st["color"], lw=0.6, ls=":")
            if reach is not None and i == 0:
                ax.axvline(reach, color=st["color"], lw=0.6, ls="--")
    for i, ax in enumerate(axes):
        _load_line(ax, recs[0])
        ax.set_ylabel(f"|s{i + 1}|")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def phase_portrait(recs: list[Recording], path: Path, title: str) -> Path:
    """The true (e, ė) per axis after the first 0.2 s, with the sliding line ė = −K e (K of
    the ISMC's surface, 5 1/s in the paper), as in the paper's fig. 9."""
    task = recs[0].config.space == "task"
    unit, vunit = ("mm", "mm/s") if task else ("mrad", "mrad/s")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5))
    K = next((r.config.controller.params["K"] for r in recs if "K" in r.config.controller.params),
             5.0)  # fmt: skip
    for i, ax in enumerate(axes):
        lim = 0.0
        for r in recs:
            sel = r.t >= 0.2
            e, ed = r.e[sel, i] * 1e3, r.ed[sel, i] * 1e3
            ax.plot(e, ed, **{**_style(r), "lw": 0.8})
            lim = max(lim, float(np.nanmax(np.abs(e))))
        x = np.linspace(-lim, lim, 3)
        ax.plot(x, -K * x, color="k", lw=1.0, ls="--", label=f"ė = −{K:g} e")
        ax.set_xlabel(f"e{i + 1} ({unit})")
        ax.set_ylabel(f"ė{i + 1} ({vunit})")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    return _save(fig, path)
