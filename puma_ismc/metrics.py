"""Metrics of one recorded episode, per joint (joint space, rad) or per task axis (m, eq. 25 frame).

All error metrics use the *true* error (q − q_d, or x − x_d from the true q), not what the noisy
controller saw. Definitions (also in the README):

* step: e(0) if |e(0)| > 1e-6, else the reference's own scale (sinusoid amplitude, circle
  radius) — the task-space episodes start on the path, so their "step" is the path's size;
* overshoot: largest excursion past zero against the sign of e(0), % of |step|, over the initial
  transient (the first 1.5 s, before the load);
* settling time (2 %, 5 %): first time after which |e| stays within the band·|step| until the load
  (inf, written as null in JSON, if it never does);
* windows: ``pre`` = the last second before the load, ``post`` = the last second of the episode;
  ``mean`` is the signed mean (a steady offset), ``max`` the largest |e|, ``rms`` the RMS;
  ``load_peak`` is the largest |e| after the load (all NaN where a window is empty, e.g. a load
  at t = 0 leaves no time before it);
* IAE, ISE, ITAE: ∫|e| dt, ∫e² dt, ∫t|e| dt over the episode;
* torque: peak |τ| (N·m), time in saturation (s), chattering = RMS of τ(k+1) − τ(k) (N·m);
* ISMC integral: the steady compensated torque is −τ0 (the law subtracts τ0, eq. 10), compared
  with G(q) + τ_l (joint space) or with the static force J⁻ᵀ(G + τ_l) (task space, N).
"""

from __future__ import annotations

import math

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.episode import Recording


def largest(values) -> float:
    """The largest value that is not NaN (inf counts: "never settled"); NaN if there is none."""
    v = np.asarray([np.nan if x is None else x for x in np.ravel(values)], float)
    v = v[~np.isnan(v)]
    return float(v.max()) if v.size else math.nan


def true_error(rec: Recording) -> np.ndarray:
    """q − q_d (rad) in joint space, x − x_d (m, eq. 25 frame) in task space; shape (n, 3).
    The harness records it (``e``); the controller's own measured error is ``e_meas``."""
    return rec.e


def _scale(rec: Recording, e0: np.ndarray) -> np.ndarray:
    r = rec.config.reference
    fallback = r.radius if r.kind == "circle" else (r.amplitude if r.kind == "sinusoid" else 0.0)
    if np.abs(e0).max() <= 1e-6:  # starts on the reference: use the reference's own size
        return np.full(e0.shape, fallback)
    return np.where(np.abs(e0) > 1e-6, np.abs(e0), np.abs(e0).max())


def _settling(t: np.ndarray, err: np.ndarray, band: np.ndarray) -> np.ndarray:
    """First time after which |e| stays within ``band``; inf if it never does in ``t``, NaN if
    ``t`` is empty (no time before the load)."""
    if len(t) == 0:
        return np.full(err.shape[1], math.nan)
    out = np.full(err.shape[1], math.inf)
    for i in range(err.shape[1]):
        outside = np.nonzero(np.abs(err[:, i]) > band[i])[0]
        if len(outside) == 0:
            out[i] = t[0]
        elif outside[-1] < len(t) - 1:
            out[i] = t[outside[-1] + 1]
    return out


def _window(t: np.ndarray, err: np.ndarray, lo: float, hi: float) -> dict[str, list[float]]:
    sel = (t >= lo) & (t < hi)
    if not sel.any():
        nan = [math.nan] * err.shape[1]
        return {"mean": nan, "max": nan, "rms": nan}
    w = err[sel]
    return {
        "mean": w.mean(axis=0).tolist(),
        "max": np.abs(w).max(axis=0).tolist(),
        "rms": np.sqrt((w**2).mean(axis=0)).tolist(),
    }


#: Overshoot is measured over the initial transient only: the first TRANSIENT_S seconds (and
#: before the load), so that tracking lag on a moving reference does not count as overshoot.
TRANSIENT_S = 1.5


def load_applied(rec: Recording) -> bool:
    """Whether the step load acts during the recorded episode."""
    return bool(rec.config.load.enabled and len(rec.t) and rec.config.load.time <= rec.t[-1])


def static_torque(rec: Recording, window: float = 0.5) -> np.ndarray:
    """G(q) + τ_l averaged over the last ``window`` s (N·m), the torque a steady state needs."""
    sel = rec.t >= rec.t[-1] - window
    return pm.gravity(rec.q[sel, :3]).mean(axis=0) + rec.load[sel, :3].mean(axis=0)


def compute(rec: Recording) -> dict:
    """All metrics of ``rec`` as a JSON-friendly dict (lists are per joint or per axis)."""
    t, dt = rec.t, rec.dt
    err = true_error(rec)
    cfg = rec.config
    applied = load_applied(rec)
    t_load = cfg.load.time if applied else t[-1] + dt
    pre = t < t_load
    transient = pre & (t < TRANSIENT_S)
    e0 = err[0]
    scale = _scale(rec, e0)
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(np.abs(e0) > 1e-6, -np.sign(e0), 0.0)
        past = (err[transient] * direction).max(axis=0) if transient.any() else np.full(3, np.nan)
        overshoot = np.where(direction != 0, np.maximum(past, 0) / np.abs(e0) * 100, math.nan)
    out: dict = {
        "status": rec.status,
        "message": rec.message,
        "space": cfg.space,
        "unit": "m" if cfg.space == "task" else "rad",
        "step": scale.tolist(),
        "starts_on_reference": bool(np.abs(e0).max() <= 1e-6),
        "load_applied": applied,
        "overshoot_pct": overshoot.tolist(),
        "settling_2pct_s": _settling(t[pre], err[pre], 0.02 * scale).tolist(),
        "settling_5pct_s": _settling(t[pre], err[pre], 0.05 * scale).tolist(),
        "pre_load": _window(t, err, t_load - 1.0, t_load),
        "post_load": _window(t, err, t[-1] - 1.0 + dt / 2, t[-1] + dt),
        "load_peak": (np.abs(err[~pre]).max(axis=0).tolist() if (~pre).any() else [math.nan] * 3),
        "IAE": (np.abs(err).sum(axis=0) * dt).tolist(),
        "ISE": ((err**2).sum(axis=0) * dt).tolist(),
        "ITAE": ((t[:, None] * np.abs(err)).sum(axis=0) * dt).tolist(),
        "peak_torque_Nm": np.abs(rec.tau).max(axis=0).tolist(),
        "saturation_s": (rec.saturated.sum(axis=0) * dt).tolist(),
        "chattering_Nm": (
            np.sqrt((np.diff(rec.tau, axis=0) ** 2).mean(axis=0)).tolist()
            if len(t) > 1
            else [0.0] * rec.tau.shape[1]
        ),
    }
    if "tau0" in rec.signals and len(t) > 1:  # an integral state that the law subtracts
        sel = t >= t[-1] - 0.5
        comp = -rec.signals["tau0"][sel].mean(axis=0)
        need = static_torque(rec)
        if cfg.space == "task":
            J = pm.jacobian(rec.q[sel, :3].mean(axis=0))
            need = np.linalg.solve(J.T, need)
        out["integral"] = {
            "minus_tau0_final": comp.tolist(),
            "static_target": need.tolist(),
            "abs_error": np.abs(comp - need).tolist(),
            "unit": "N" if cfg.space == "task" else "N·m",
        }
    moving = cfg.reference.kind != "constant"
    out["moving_reference"] = moving
    out["steady_pre_load"] = steady_error(out["pre_load"], moving)
    out["steady_post_load"] = steady_error(out["post_load"], moving)
    params = rec.meta.get("controller", {}).get("params", {})
    if rec.meta.get("controller", {}).get("role") == "baseline" and "Kp" in params and applied:
        scale = params.get("gravity_scale", 1.0)
        out["pd_offset_predicted"] = predicted_pd_offset(rec, params["Kp"], scale).tolist()
    return out


def steady_error(window: dict, moving: bool) -> float:
    """The steady-state error of a window (``pre_load`` or ``post_load`` of :func:`compute`):
    the largest |signed mean| over the axes on a constant reference (a steady offset), the
    largest RMS on a moving one (a 1 s mean of an oscillating error depends on its phase).
    NaN if the window is empty. Every study uses this one definition."""
    return largest(np.abs(window["rms" if moving else "mean"]).tolist())


def predicted_pd_offset(
    rec: Recording, Kp: float, gravity_scale: float = 1.0, window: float = 1.0
) -> np.ndarray:
    """The steady error of PD plus gravity under a constant load (eq. 9 plus τ_l), with
    Ĝ = gravity_scale · G (the gravity model's error G̃ = G − Ĝ).

    Joint space: Kp e = −(τ_l + G̃) ⇒ e = −(τ_l + G̃)/Kp (rad). Task space: Jᵀ Kp e = −(τ_l + G̃)
    ⇒ e = −J⁻ᵀ(τ_l + G̃)/Kp (m), averaged over the last ``window`` s (the post-load window),
    since on a moving reference J changes along the path. Tracking lag adds to the measured
    offset. τ_l is the load the plant saw at the end (its sign follows ``load.added``).
    """
    sel = rec.t >= rec.t[-1] - window
    q = rec.q[sel, :3]
    need = rec.load[sel, :3] + (1.0 - gravity_scale) * pm.gravity(q)  # (n, 3) N·m
    if rec.config.space == "task":
        Jt = np.swapaxes(pm.jacobian(q), -1, -2)
        return -np.linalg.solve(Jt, need[..., None])[..., 0].mean(0) / Kp
    return -need.mean(0) / Kp
