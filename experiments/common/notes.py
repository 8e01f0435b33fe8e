"""Why a claim fails: one cause per class of failed claim, with the numbers of the run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.claims import ClaimId, ClaimRow
from puma_ismc.config import ExperimentConfig
from puma_ismc.episode import Recording
from puma_ismc.metrics import surface_pole
from puma_ismc.report import show


@dataclass
class RunResult:
    """What an experiment produced, for its notes and for callers (tests)."""

    out: object  #: the run folder (Path)
    config: ExperimentConfig
    recordings: list[Recording]  #: the first seed's
    metrics: dict[str, dict]  #: the first seed's, by episode
    claims: list[ClaimRow]  #: over the seeds
    sim: object = None  #: the SimulationResult


def _params(rec: Recording) -> dict:
    return rec.config.controller.params


def _smoothed_ismc(rec: Recording) -> bool:
    p = _params(rec)
    return "tau0" in rec.signals and p.get("switching") in ("sat", "tanh")


def failure_notes(result: RunResult) -> list[str]:
    """One cause per class of failed claim, with the numbers of this run."""
    failed = [c for c in result.claims if c.verdict == "fails"]
    if not failed:
        return ["Every claim checked holds."]
    by = {r.name: r for r in result.recordings}
    out = [f"{len(failed)} of {len(result.claims)} claim checks fail:", ""]
    ids = {c.id for c in failed}

    if any(_smoothed_ismc(by[c.episode]) for c in failed):
        out.append(
            "- **ISMC with sat(s/φ) or tanh(s/φ)** (steady error, τ0, overshoot): the paper "
            "replaces sgn(s) by sat(s/5); read literally, only the sgn factor of |s|^α sgn(s) is "
            "replaced. Near the sliding surface |s| ≪ φ, so the switching and integral terms "
            "shrink by φ/|s| and the ISMC acts like −K0 s alone, which leaves a steady error "
            "under gravity and load; τ0 winds up during the saturated start and overshoots."
        )
        for r in result.recordings:
            p = _params(r)
            if _smoothed_ismc(r) and p["switching"] == "sat":
                sel = r.t >= r.t[-1] - 1.0
                s_med = float(np.median(np.abs(r.signals["s"][sel])))
                rate_sat = p["K2"] * s_med ** p["alpha"] * min(s_med / p["phi"], 1.0)
                out.append(
                    f"  `{r.name}`: median |s| = {s_med:.2g} in the last second, so τ̇0 ≈ "
                    f"{rate_sat:.3g} per s against {p['K2'] * s_med ** p['alpha']:.3g} per s "
                    f"with the exact sign (φ/|s| ≈ {p['phi'] / max(s_med, 1e-12):.0f})."
                )
    if ClaimId.SETTLING_TIME in ids:
        slow = [c for c in failed if c.id is ClaimId.SETTLING_TIME]
        lams = sorted({surface_pole(_params(by[c.episode])) for c in slow} - {None})
        for lam in lams:
            out.append(
                f"- **settling < 0.5 s** ({len(slow)} episodes): on the sliding surface "
                f"s = ė + K e = 0 the error decays as exp(−K t), so with K = {lam:g} 1/s it "
                f"reaches 5 % after ln 20 / K = {math.log(20) / lam:.2f} s and 2 % after "
                f"ln 50 / K = {math.log(50) / lam:.2f} s, whatever K0, K1 and K2; PD plus "
                f"gravity's slow pole is Kp/Kd. Settling in under 0.5 s needs K > ln 20 / 0.5 = "
                f"{math.log(20) / 0.5:.1f} 1/s."
            )
    for c in failed:
        r = by[c.episode]
        if not (
            c.id is ClaimId.ZERO_ERROR_NO_LOAD
            and "Kp" in _params(r)
            and "tau0" not in r.signals
            and r.config.reference.kind != "constant"
        ):
            continue
        sel = (r.t > r.config.load.time - 1.0) & (r.t < r.config.load.time)
        q = r.q_ref[sel]
        need = np.einsum("nij,nj->ni", pm.mass_matrix(q), np.gradient(r.qd_ref[sel], r.dt, axis=0))
        what, unit = "M(q) q̈_d / Kp", "mrad"
        if r.config.space == "task":  # the force that torque needs at the wrist, J⁻ᵀ M q̈_d
            need = np.linalg.solve(np.swapaxes(pm.jacobian(q), -1, -2), need[..., None])[..., 0]
            what, unit = "J⁻ᵀ M(q) q̈_d / Kp", "mm"
        est = float(np.sqrt((need**2).mean(axis=0)).max() / _params(r)["Kp"])
        out.append(
            f"- **{c.controller} on a moving reference** (`{c.episode}`): with no feed-forward "
            f"it lags by about {what}, RMS ≈ {est * 1e3:.2g} {unit} here "
            f"({show(c.mean, c.unit)}); the paper's 'zero steady-state error' cannot hold "
            "without it."
        )
    for c in failed:
        r = by[c.episode]
        if c.id in (ClaimId.ZERO_ERROR_NO_LOAD, ClaimId.ZERO_ERROR_LOAD) and (
            _params(r).get("switching") == "sign" and r.config.reference.kind != "constant"
        ):
            noise = "on" if r.config.noise.enabled else "off"
            out.append(
                f"- **exact-sign ISMC on a moving reference** (`{c.episode}`, "
                f"{show(c.mean, c.unit)}, "
                f"noise {noise}): with noise on, the switching term amplifies the measurement "
                "noise and the error stays above the threshold; run it with "
                "`--set noise.enabled=false` to see the noise-free error."
            )
    if ClaimId.COMPLETES in ids:
        out.append("- **divergence or a bad torque**: see the episode's message in `metrics.json`.")
    return out
