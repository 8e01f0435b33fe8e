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


def static_torque(rec: Recording, window: float = 0.5, sel: np.ndarray | None = None) -> np.ndarray:
    """G(q) + τ_l averaged over the last ``window`` s (or the rows ``sel``), N·m: the torque a
    steady state needs."""
    sel = rec.t >= rec.t[-1] - window if sel is None else sel
    return pm.gravity(rec.q[sel, :3]).mean(axis=0) + rec.load[sel, :3].mean(axis=0)


#: "Zero" steady-state error, per space: 5 % of PD plus gravity's offset under the paper's
#: load and gains, so small against the effect the paper contrasts it with. Joint space:
#: 0.05 · 10 N·m / 500 N·m/rad = 1 mrad. Task space: 0.05 · ‖J⁻ᵀτ_l‖∞/Kp ≈ 0.05 · 10 mm on the
#: paper's circle (10 N·m, Kp = 5000 N/m) = 0.5 mm. Fixed, so that a verdict does not move
#: when another controller's gains change. Also the band of the load-recovery time.
ZERO_ERROR = {"joint": 1e-3, "task": 5e-4}
#: Settling bands reported (fractions of the step); the claims use 5 % (see claims.py).
SETTLING_BANDS = (0.02, 0.05, 0.10)
#: The load-recovery time smooths |e| over this window (s): the true error jitters with the
#: noise the controller feeds back, and one noisy sample must not count as "not recovered".
RECOVERY_SMOOTHING_S = 0.1
#: Chattering is measured after the load transient: from load time + this (s) to the end.
CHATTER_AFTER_LOAD_S = 1.0
#: Frequencies above this count as chattering power (Hz).
HF_HZ = 50.0


def _integral(rec: Recording, sel: np.ndarray) -> dict:
    """−τ0 (what the integral term supplies; the law subtracts τ0) against G(q) + τ_l over the
    rows ``sel``; task space compares forces, J⁻ᵀ(G + τ_l) (N)."""
    comp = -rec.signals["tau0"][sel].mean(axis=0)
    need = static_torque(rec, sel=sel)
    if rec.config.space == "task":
        J = pm.jacobian(rec.q[sel, :3].mean(axis=0))
        need = np.linalg.solve(J.T, need)
    return {
        "minus_tau0": comp.tolist(),
        "static_target": need.tolist(),
        "abs_error": np.abs(comp - need).tolist(),
        "unit": "N" if rec.config.space == "task" else "N·m",
    }


def load_recovery(t: np.ndarray, err: np.ndarray, t_load: float, band: float, dt: float) -> float:
    """Time (s) from the load step until the error, smoothed over RECOVERY_SMOOTHING_S, stays
    within ``band`` on every axis until the end; 0 if it never leaves, inf if it never
    returns, NaN if there is no load in the episode."""
    after = t >= t_load
    if not after.any() or t_load > t[-1]:
        return math.nan
    w = max(1, round(RECOVERY_SMOOTHING_S / dt))
    e = err[after]
    kernel = np.ones(w) / w
    smooth = np.stack(
        [np.convolve(e[:, i], kernel, mode="full")[: len(e)] for i in range(e.shape[1])], 1
    )
    n = np.minimum(np.arange(1, len(e) + 1), w)  # the first w − 1 rows average fewer samples
    smooth = smooth * w / n[:, None]
    outside = np.nonzero((np.abs(smooth) > band).any(axis=1))[0]
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(e) - 1:
        return math.inf
    return float(t[after][outside[-1] + 1] - t_load)


def surface_pole(params: dict) -> float | None:
    """The slow pole λ (1/s) of a controller's sliding surface s = ė + λ e: K of the ISMC (and
    of super-twisting), Kp/Kd of PD plus gravity; None for a controller with neither."""
    if "K" in params:
        return float(params["K"])
    if "Kp" in params and "Kd" in params:
        return float(params["Kp"] / params["Kd"])
    return None


def sliding_variable(rec: Recording) -> np.ndarray | None:
    """The controller's s: its ``s`` signal, else ė + λ e of the measured error with λ its
    :func:`surface_pole` (PD's sliding variable); None if neither exists."""
    if "s" in rec.signals:
        return rec.signals["s"]
    lam = surface_pole(rec.meta.get("controller", {}).get("params", {}))
    return None if lam is None else rec.ed_meas + lam * rec.e_meas


#: The keys of :func:`chattering` (N·m/s, N·m, Hz, N·m², 1/s).
CHATTER_KEYS = ("tv", "rms_dtau", "psd_peak_hz", "hf_power", "s_zero_crossings_per_s")


def chattering_window(rec: Recording) -> np.ndarray:
    """Rows of the steady window after the load transient: from the load time plus
    CHATTER_AFTER_LOAD_S to the end, or the last 4 s of an episode without a load."""
    if load_applied(rec):
        return rec.t >= rec.config.load.time + CHATTER_AFTER_LOAD_S
    return rec.t >= rec.t[-1] - 4.0


def torque_psd(rec: Recording, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD of the joint torques over the rows ``sel`` (1024-sample segments at most),
    summed over the joints: frequencies (Hz) and PSD (N²·m²/Hz)."""
    from scipy.signal import welch

    tau = rec.tau[sel, :3]
    f, p = welch(tau, fs=1.0 / rec.dt, nperseg=min(1024, len(tau)), axis=0, detrend="constant")
    return f, p.sum(axis=1)


def chattering(rec: Recording) -> dict:
    """Chattering as sliding-mode papers measure it, over the :func:`chattering_window`:
    total variation Σ|Δτ|/T (N·m/s), RMS of Δτ (N·m), the torque PSD (:func:`torque_psd`) with
    its peak frequency (Hz, above 1 Hz) and its power above HF_HZ (N·m²), and the zero-crossing
    rate of s (1/s, mean over the axes). tv and rms_dtau are the largest over the joints. NaN
    where the window is too short."""
    sel = chattering_window(rec)
    tau = rec.tau[sel, :3]
    n = len(tau)
    if n < 64:
        return dict.fromkeys(CHATTER_KEYS, math.nan)
    T = n * rec.dt
    d = np.diff(tau, axis=0)
    f, total = torque_psd(rec, sel)
    above1 = f > 1.0
    out = {
        "tv": float((np.abs(d).sum(axis=0) / T).max()),
        "rms_dtau": float(np.sqrt((d**2).mean(axis=0)).max()),
        "psd_peak_hz": float(f[above1][np.argmax(total[above1])]),
        "hf_power": float(np.trapezoid(total[f > HF_HZ], f[f > HF_HZ])),
        "s_zero_crossings_per_s": math.nan,
    }
    s = sliding_variable(rec)
    if s is not None:
        s = s[sel]
        flips = (np.signbit(s[1:]) != np.signbit(s[:-1])).sum(axis=0)
        out["s_zero_crossings_per_s"] = float(flips.mean() / T)
    return out


def _undefined(rec: Recording) -> dict:
    """The metrics of an episode that ended before its first step: every value NaN."""
    nan3, win = [math.nan] * 3, {"mean": [math.nan] * 3, "max": [math.nan] * 3,
                                 "rms": [math.nan] * 3}  # fmt: skip
    return {
        "status": rec.status, "message": rec.message, "space": rec.config.space,
        "unit": "m" if rec.config.space == "task" else "rad", "step": nan3,
        "starts_on_reference": False, "load_applied": False, "overshoot_pct": nan3,
        **{f"settling_{round(b * 100)}pct_s": nan3 for b in SETTLING_BANDS},
        "pre_load": win, "post_load": win, "velocity_pre_load": win, "load_recovery_s": math.nan,
        "chattering": dict.fromkeys(CHATTER_KEYS, math.nan), "load_peak": nan3, "IAE": nan3,
        "ISE": nan3, "ITAE": nan3, "peak_torque_Nm": nan3, "saturation_s": nan3,
        "moving_reference": rec.config.reference.kind != "constant",
        "steady_pre_load": math.nan, "steady_post_load": math.nan,
    }  # fmt: skip


def compute(rec: Recording) -> dict:
    """All metrics of ``rec`` as a JSON-friendly dict (lists are per joint or per axis)."""
    if len(rec.t) == 0:
        return _undefined(rec)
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
        **{
            f"settling_{round(b * 100)}pct_s": _settling(t[pre], err[pre], b * scale).tolist()
            for b in SETTLING_BANDS
        },
        "pre_load": _window(t, err, t_load - 1.0, t_load),
        "post_load": _window(t, err, t[-1] - 1.0 + dt / 2, t[-1] + dt),
        "velocity_pre_load": _window(t, rec.ed, t_load - 1.0, t_load),
        "load_recovery_s": load_recovery(t, err, t_load, ZERO_ERROR[cfg.space], dt)
        if applied
        else math.nan,
        "chattering": chattering(rec),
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
        out["integral"] = _integral(rec, t >= t[-1] - 0.5)  # at the end (after the load)
        before = (t >= t_load - 0.5) & (t < t_load)
        if before.any():
            out["integral_pre_load"] = _integral(rec, before)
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
