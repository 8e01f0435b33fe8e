"""The paper's claims, each with an id, the sentence it tests, a measured value per episode, a
threshold with its argument, and a verdict over many noise seeds.

Per episode, :func:`episode_values` turns the metrics into one number per claim that applies.
:func:`aggregate` then takes the values of the N seeds of one (claim, controller, reference)
and gives the mean, the 95 % interval of the mean (Student t; Wilson for a success rate) and a
verdict: ``holds`` when the whole interval is on the claim's side of the threshold, ``fails``
when it is wholly on the other side, ``marginal`` when it straddles it, ``n/a`` when the value
is undefined (an episode that starts on its path has no overshoot).

Which claims apply follows the controller's role (``subject``: the ISMC and users'
controllers; ``baseline``: PD plus gravity; ``reference``: none) and what the paper says of
"both controllers" (transient, zero error without load, velocities).

Thresholds (each with its argument):

* ``no_overshoot``: ≤ 1 % of the step. Measurement noise alone moves q by σ(q) = 0.172° =
  3 mrad, 0.4 % of the smallest joint step (π/4), so 1 % is above the noise.
* ``settling_time``: the 5 % settling time < 0.5 s (the paper gives no band; 2 % and 10 % are
  reported too). On the sliding surface s = ė + K e = 0 the error decays as e^(−K t), which
  bounds every band b from below by ln(1/b)/K; 5 % is the band whose bound (0.60 s at K = 5)
  lies closest to the paper's 0.5 s, so it tests the claim at its most favourable reading but
  one (10 %: 0.46 s).
* ``zero_error_no_load`` / ``zero_error_load``: the steady error (|mean| over the last second
  before the load, or of the episode; RMS on a moving reference) ≤ 1 mrad in joint space,
  0.5 mm in task space: 5 % of PD plus gravity's offset τ_l/Kp at the paper's load and gains.
* ``pd_offset``: PD plus gravity's offset after the load within 10 % of −(τ_l + G̃)/Kp (eq. 9
  with the load; task space −J⁻ᵀ(τ_l + G̃)/Kp).
* ``tau0_gravity`` / ``tau0_gravity_load`` (constant reference, fig. 6): |−τ0 − G| over the
  0.5 s before the load, |−τ0 − (G + τ_l)| over the last 0.5 s, ≤ 5 % of max|G| resp.
  max|G + τ_l|.
* ``load_recovery``: the time after the load step until the error (smoothed over 0.1 s) stays
  within the zero-error band, ≤ 1 s ("quickly": the sliding surface's own 5 % time is 0.6 s).
* ``torque_similarity`` (figs. 4, 8, 11: "almost the same torque inputs"): the RMS difference of
  the controller's torques from PD plus gravity's, same seed, over the episode, ≤ 10 % of
  PD plus gravity's RMS torque.
* ``velocity_tracking`` (fig. 7): the RMS velocity error over the last second before the load
  ≤ K · the zero-error band (on the surface ė = −K e), 5 mrad/s or 2.5 mm/s.
* ``robustness``: the success rate over the Monte-Carlo draws (payload 0–5 kg, masses ×0.8–1.2,
  loads 0–15 N·m at 3–7 s): success = completes with a steady error after the load ≤ 2 × the
  zero-error band (the robustness study's 2 mrad); the claim holds at ≥ 95 %.
* ``model_free``: calls of the closed form's M, C or G per control step = 0 (counted while
  the controller runs a few steps; kinematics, eq. 25–26, are not a dynamic model).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from puma_ismc.metrics import ZERO_ERROR, largest

OVERSHOOT_PCT = 1.0
SETTLING_S = 0.5
PD_OFFSET_REL = 0.10
TAU0_REL = 0.05
RECOVERY_S = 1.0
TORQUE_REL = 0.10
ROBUST_RATE = 0.95
ROBUST_ERROR_FACTOR = 2.0
#: K of the paper's sliding surfaces (1/s): the velocity band is K times the error band.
PAPER_K = 5.0


class ClaimId(str, Enum):
    """The paper's claims; reports and code refer to a claim by its id, never by its text."""

    COMPLETES = "completes"
    NO_OVERSHOOT = "no_overshoot"
    SETTLING_TIME = "settling_time"
    ZERO_ERROR_NO_LOAD = "zero_error_no_load"
    ZERO_ERROR_LOAD = "zero_error_load"
    PD_OFFSET = "pd_offset"
    TAU0_GRAVITY = "tau0_gravity"
    TAU0_GRAVITY_LOAD = "tau0_gravity_load"
    LOAD_RECOVERY = "load_recovery"
    TORQUE_SIMILARITY = "torque_similarity"
    VELOCITY_TRACKING = "velocity_tracking"
    ROBUSTNESS = "robustness"
    MODEL_FREE = "model_free"


@dataclass(frozen=True)
class ClaimDef:
    text: str  #: short form for tables
    quote: str  #: the paper's sentence it tests
    sense: str  #: "≤", "<" or "≥": which side of the threshold holds
    unit: str  #: of the value; "m|rad" picks the space's unit
    roles: tuple[str, ...]  #: controller roles it applies to


_BOTH = ("subject", "baseline")
_SUBJ = ("subject",)
DEFS: dict[ClaimId, ClaimDef] = {
    ClaimId.COMPLETES: ClaimDef(
        "episode completes", "(every episode must run to its end)", "≥", "", _BOTH
    ),
    ClaimId.NO_OVERSHOOT: ClaimDef(
        "no overshoot",
        "Figure 3 shows that both controllers have non-overshoot transient responses and reach "
        "the steady-state conditions in less than 0.5 s with zero steady-state error under "
        "no-load conditions.",
        "≤", "%", _BOTH,
    ),
    ClaimId.SETTLING_TIME: ClaimDef(
        "settles in < 0.5 s (5 % band)",
        "Figure 7 displays non-overshoot transient responses and less than 0.5 s settling time "
        "with zero steady-state error in joint positions and velocities for both controllers "
        "under no-load disturbances.",
        "<", "s", _BOTH,
    ),
    ClaimId.ZERO_ERROR_NO_LOAD: ClaimDef(
        "zero steady-state error without load",
        "… reach the steady-state conditions in less than 0.5 s with zero steady-state error "
        "under no-load conditions.",
        "≤", "m|rad", _BOTH,
    ),
    ClaimId.ZERO_ERROR_LOAD: ClaimDef(
        "zero steady-state error under load",
        "Under the load disturbance, Figure 5 shows that the model-free integral SMC controller "
        "quickly eliminates the effects of the load disturbance and provides zero steady-state "
        "errors.",
        "≤", "m|rad", _SUBJ,
    ),
    ClaimId.PD_OFFSET: ClaimDef(
        "PD plus gravity keeps an offset −(τ_l + G̃)/Kp",
        "When a step load τl = 10 Nm is added to system torque inputs at t = 5 s as seen in "
        "Figure 8, the PD plus gravity controller provides a constant steady-state error.",
        "≤", "rel.", ("baseline",),
    ),
    ClaimId.TAU0_GRAVITY: ClaimDef(
        "−τ0 → G before the load",
        "Under no-load conditions, it is seen in the figure that the integral control "
        "components approach to the gravity components, τ01 → G1, τ02 → G2, and τ03 → G3.",
        "≤", "N|N·m", _SUBJ,
    ),
    ClaimId.TAU0_GRAVITY_LOAD: ClaimDef(
        "−τ0 → G + τ_l after the load",
        "When a step load τl = 10 Nm is added to system torque inputs at t = 5 s, the integral "
        "control components approach to the total values of static terms, i.e., "
        "τ01 → G1 + τl1, τ02 → G2 + τl2, and τ03 → G3 + τl3.",
        "≤", "N|N·m", _SUBJ,
    ),
    ClaimId.LOAD_RECOVERY: ClaimDef(
        "recovers from the load within 1 s",
        "On the other hand, the proposed model-free integral SMC controller quickly recovers "
        "the effects of load disturbances.",
        "≤", "s", _SUBJ,
    ),
    ClaimId.TORQUE_SIMILARITY: ClaimDef(
        "almost the same torques as PD plus gravity",
        "Figure 4 shows the torque control signals of the controllers, in which both "
        "controllers produce almost the same torque inputs.",
        "≤", "rel.", _SUBJ,
    ),
    ClaimId.VELOCITY_TRACKING: ClaimDef(
        "zero steady-state velocity error",
        "… with zero steady-state error in joint positions and velocities for both controllers "
        "under no-load disturbances.",
        "≤", "m/s|rad/s", _BOTH,
    ),
    ClaimId.ROBUSTNESS: ClaimDef(
        "robust to loads and parameter variations (success rate)",
        "The proposed control method is able to provide a short settling time, non-overshoot "
        "response, zero steady-state error, and robustness under the existence of load "
        "disturbances and parameter variations.",
        "≥", "rate", _SUBJ,
    ),
    ClaimId.MODEL_FREE: ClaimDef(
        "model-free: no M, C or G in the law",
        "The input–output information of the robot without using any model parameters is "
        "utilized in the proposed controller design.",
        "≤", "calls/step", _SUBJ,
    ),
}  # fmt: skip


def unit_of(cid: ClaimId, space: str) -> str:
    u = DEFS[cid].unit
    if "|" in u:
        task, joint = u.split("|")
        return task if space == "task" else joint
    return u


def applies(cid: ClaimId, role: str) -> bool:
    return role in DEFS[cid].roles


def threshold(cid: ClaimId, space: str, m: dict | None = None) -> float:
    """The threshold of a claim (units of :func:`unit_of`); some depend on the episode."""
    zero = ZERO_ERROR[space]
    if cid is ClaimId.NO_OVERSHOOT:
        return OVERSHOOT_PCT
    if cid is ClaimId.SETTLING_TIME:
        return SETTLING_S
    if cid in (ClaimId.ZERO_ERROR_NO_LOAD, ClaimId.ZERO_ERROR_LOAD):
        return zero
    if cid is ClaimId.PD_OFFSET:
        return PD_OFFSET_REL
    if cid in (ClaimId.TAU0_GRAVITY, ClaimId.TAU0_GRAVITY_LOAD):
        key = "integral_pre_load" if cid is ClaimId.TAU0_GRAVITY else "integral"
        return TAU0_REL * float(np.abs(m[key]["static_target"]).max()) if m else math.nan
    if cid is ClaimId.LOAD_RECOVERY:
        return RECOVERY_S
    if cid is ClaimId.TORQUE_SIMILARITY:
        return TORQUE_REL
    if cid is ClaimId.VELOCITY_TRACKING:
        return PAPER_K * zero
    if cid is ClaimId.ROBUSTNESS:
        return ROBUST_RATE
    if cid is ClaimId.MODEL_FREE:
        return 0.0
    return 1.0  # COMPLETES: 1 = completed


def episode_values(m: dict, role: str, reference: str) -> dict[ClaimId, float]:
    """One value per claim that applies to an episode (NaN: undefined here), from its metrics.

    Cross-episode claims (torque similarity, robustness, model-free) are added by the caller.
    """
    out: dict[ClaimId, float] = {}
    if role == "reference":
        return out
    if m["status"] != "ok":
        return {ClaimId.COMPLETES: 0.0}
    out[ClaimId.COMPLETES] = 1.0
    on_path = m.get("starts_on_reference", False)
    nan = math.nan
    out[ClaimId.NO_OVERSHOOT] = nan if on_path else largest(m["overshoot_pct"])
    out[ClaimId.SETTLING_TIME] = nan if on_path else largest(m["settling_5pct_s"])
    out[ClaimId.ZERO_ERROR_NO_LOAD] = m["steady_pre_load"]
    out[ClaimId.VELOCITY_TRACKING] = (
        largest(m["velocity_pre_load"]["rms"]) if m["moving_reference"] else
        largest(np.abs(m["velocity_pre_load"]["mean"]).tolist())
    )  # fmt: skip
    if m.get("load_applied"):
        if role == "subject":
            out[ClaimId.ZERO_ERROR_LOAD] = m["steady_post_load"]
            out[ClaimId.LOAD_RECOVERY] = m["load_recovery_s"]
        if "pd_offset_predicted" in m:
            post, pred = np.asarray(m["post_load"]["mean"]), np.asarray(m["pd_offset_predicted"])
            out[ClaimId.PD_OFFSET] = float(np.abs(post - pred).max() / np.abs(pred).max())
    if role == "subject" and reference == "constant":  # fig. 6: constant reference
        if "integral_pre_load" in m:
            out[ClaimId.TAU0_GRAVITY] = float(np.max(m["integral_pre_load"]["abs_error"]))
        if "integral" in m and m.get("load_applied"):
            out[ClaimId.TAU0_GRAVITY_LOAD] = float(np.max(m["integral"]["abs_error"]))
    return {k: v for k, v in out.items() if applies(k, role) or k is ClaimId.COMPLETES}


def torque_similarity(tau: np.ndarray, tau_pd: np.ndarray) -> float:
    """RMS(τ − τ_PD) / RMS(τ_PD) over the episode (joints 1–3 together)."""
    n = min(len(tau), len(tau_pd))
    d = tau[:n, :3] - tau_pd[:n, :3]
    return float(np.sqrt((d**2).mean()) / np.sqrt((tau_pd[:n, :3] ** 2).mean()))


@dataclass(frozen=True)
class ClaimRow:
    """One row of the claims table: a claim for one controller on one reference, over seeds."""

    id: ClaimId
    controller: str  #: label
    episode: str  #: the first seed's episode name
    reference: str
    seeds: int
    mean: float
    ci95: tuple[float, float]
    threshold: float
    unit: str
    verdict: str  #: "holds", "fails", "marginal" or "n/a"

    @property
    def text(self) -> str:
        return DEFS[self.id].text

    def as_json(self) -> dict:
        return {
            "id": self.id.value, "controller": self.controller, "episode": self.episode,
            "reference": self.reference, "seeds": self.seeds, "mean": self.mean,
            "ci95": list(self.ci95), "threshold": self.threshold, "unit": self.unit,
            "verdict": self.verdict,
        }  # fmt: skip


def mean_ci(values: list[float]) -> tuple[float, tuple[float, float]]:
    """Mean and 95 % interval of the mean (Student t); inf values (never settled) make the
    upper end inf; NaN values are dropped."""
    from scipy.stats import t as student_t

    v = np.asarray([x for x in values if not math.isnan(x)], float)
    if v.size == 0:
        return math.nan, (math.nan, math.nan)
    if np.isinf(v).any():
        finite = v[np.isfinite(v)]
        lo = float(finite.min()) if finite.size else math.inf
        return math.inf, (lo, math.inf)
    m = float(v.mean())
    if v.size == 1:
        return m, (m, m)
    half = float(student_t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return m, (m - half, m + half)


def wilson(successes: int, n: int) -> tuple[float, tuple[float, float]]:
    """A success rate and its 95 % Wilson interval."""
    if n == 0:
        return math.nan, (math.nan, math.nan)
    z, p = 1.959963984540054, successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, (max(0.0, centre - half), min(1.0, centre + half))


def verdict(sense: str, ci: tuple[float, float], thr: float) -> str:
    lo, hi = ci
    if math.isnan(lo) or math.isnan(hi) or math.isnan(thr):
        return "n/a"
    if sense == "≥":
        return "holds" if lo >= thr else ("fails" if hi < thr else "marginal")
    if sense == "<":
        return "holds" if hi < thr else ("fails" if lo >= thr else "marginal")
    return "holds" if hi <= thr else ("fails" if lo > thr else "marginal")


def row(
    cid: ClaimId,
    controller: str,
    episode: str,
    reference: str,
    space: str,
    values: list[float],
    thr: float,
    stat: Callable[[list[float]], tuple[float, tuple[float, float]]] = mean_ci,
) -> ClaimRow:
    mean, ci = stat(values)
    n = sum(not math.isnan(v) for v in values)
    return ClaimRow(
        cid, controller, episode, reference, n, mean, ci, thr, unit_of(cid, space),
        verdict(DEFS[cid].sense, ci, thr),
    )  # fmt: skip


def model_calls(build: Callable[[], object], space: str, steps: int = 20) -> float:
    """Calls per control step of the closed form's dynamics (M, C q̇, G) made by a controller
    built by ``build()``, run for ``steps`` steps on the paper's constant reference."""
    from puma_ismc import paper_model as pm

    names = ("mass_matrix", "coriolis_centrifugal", "gravity", "bias")
    count = [0]
    saved = {n: getattr(pm, n) for n in names}

    def counting(fn):
        def wrapper(*a, **k):
            count[0] += 1
            return fn(*a, **k)

        return wrapper

    try:
        for n in names:
            setattr(pm, n, counting(saved[n]))
        ctrl = build()
        ctrl.reset((3,))
        q = np.zeros(3)
        ref = pm.forward_kinematics(pm.Q_REFERENCE) if space == "task" else pm.Q_REFERENCE
        for k in range(steps):
            ctrl(k * 1e-3, q, np.zeros(3), ref, np.zeros(3), np.zeros(3))
    finally:
        for n, fn in saved.items():
            setattr(pm, n, fn)
    return count[0] / steps
