"""The paper's claims, checked one by one against measured metrics, and the run's report.

Thresholds (each with its argument):

* **no overshoot**: overshoot ≤ 1 % of the step. Measurement noise alone moves q by
  σ(q) = 0.172° = 3 mrad, 0.4 % of the smallest joint step (π/4), so 1 % is above the noise.
* **settling < 0.5 s**: the 5 % settling time (2 % is reported too; the paper gives no band).
* **zero steady-state error** (before the load for both, after it for the ISMC): over the last
  second before the load and the last second of the episode, |mean e| (constant reference) or
  the RMS of e (moving reference) ≤ ``ZERO_ERROR``: 1 mrad in joint space, 0.5 mm in task
  space, 5 % of PD plus gravity's offset under the paper's load and gains.
* **PD plus gravity keeps an offset**: the measured offset after the load is within 10 % of the
  analytic −τ_l/Kp (eq. 9 with the load; task space −J⁻ᵀτ_l/Kp).
* **τ0 converges to G + τ_l** (constant reference, fig. 6): |−τ0 − (G + τ_l)| ≤ 5 % of
  max|G + τ_l| at the end. For moving references the integral also carries the inertial and
  velocity torques, so the paper makes no such claim there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from puma_ismc.episode import Recording
from puma_ismc.metrics import largest

OVERSHOOT_PCT = 1.0
SETTLING_S = 0.5
#: "Zero" steady-state error, per space: 5 % of PD plus gravity's offset under the paper's
#: load and gains, so small against the effect the paper contrasts it with. Joint space:
#: 0.05 · 10 N·m / 500 N·m/rad = 1 mrad. Task space: 0.05 · ‖J⁻ᵀτ_l‖∞/Kp ≈ 0.05 · 10 mm on the
#: paper's circle (10 N·m, Kp = 5000 N/m) = 0.5 mm. Fixed, so that a verdict does not move
#: when another controller's gains change.
ZERO_ERROR = {"joint": 1e-3, "task": 5e-4}
PD_OFFSET_REL = 0.10
TAU0_REL = 0.05


class ClaimId(str, Enum):
    """The paper's claims; reports and code refer to a claim by its id, never by its text."""

    COMPLETES = "completes"
    NO_OVERSHOOT = "no_overshoot"
    SETTLING_TIME = "settling_time"
    ZERO_ERROR_NO_LOAD = "zero_error_no_load"
    ZERO_ERROR_LOAD = "zero_error_load"
    PD_OFFSET = "pd_offset"
    TAU0_GRAVITY_LOAD = "tau0_gravity_load"

    @property
    def text(self) -> str:
        return CLAIM_TEXT[self]


CLAIM_TEXT = {
    ClaimId.COMPLETES: "episode completes",
    ClaimId.NO_OVERSHOOT: "no overshoot",
    ClaimId.SETTLING_TIME: "settles in < 0.5 s",
    ClaimId.ZERO_ERROR_NO_LOAD: "zero steady-state error without load",
    ClaimId.ZERO_ERROR_LOAD: "zero steady-state error under load",
    ClaimId.PD_OFFSET: "PD plus gravity keeps an offset under load",
    ClaimId.TAU0_GRAVITY_LOAD: "τ0 converges to G + τ_l",
}


@dataclass(frozen=True)
class Claim:
    id: ClaimId
    episode: str
    controller: str
    measured: str
    threshold: str
    verdict: str  #: "holds", "fails" or "n/a"

    @property
    def claim(self) -> str:
        """The claim's text, for tables."""
        return self.id.text


def _fmt(v: float, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if math.isinf(v):
        return "not settled"
    return f"{v:.3g}{(' ' + unit) if unit else ''}"


def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("holds" if ok else "fails")


def claims_for(rec: Recording, m: dict) -> list[Claim]:
    """The paper's claims that apply to one episode, with measured values and verdicts.

    A claim whose measurement is undefined (no time before the load, an episode that starts on
    its path) is "n/a", never "fails".
    """
    cfg = rec.config
    info = rec.meta.get("controller", {})
    label, role = info.get("label", cfg.controller.name), info.get("role", "subject")
    unit = m["unit"]
    out: list[Claim] = []

    def claim(cid: ClaimId, measured: str, threshold: str, ok: bool | None) -> None:
        out.append(Claim(cid, rec.name, label, measured, threshold, _verdict(ok)))

    if m["status"] != "ok":
        claim(ClaimId.COMPLETES, m["message"], "no divergence, finite torques", False)
        return out
    if role == "reference":
        return out  # a model-based reference point, not a subject of the paper's claims

    on_path = m.get("starts_on_reference", False)
    ov = largest(m["overshoot_pct"])
    claim(
        ClaimId.NO_OVERSHOOT,
        "starts on the path" if on_path or math.isnan(ov) else f"{ov:.2f} % of the step",
        f"≤ {OVERSHOOT_PCT} %",
        None if on_path or math.isnan(ov) else ov <= OVERSHOOT_PCT,
    )
    st5, st2 = largest(m["settling_5pct_s"]), largest(m["settling_2pct_s"])
    claim(
        ClaimId.SETTLING_TIME,
        "starts on the path" if on_path else f"5 %: {_fmt(st5, 's')}, 2 %: {_fmt(st2, 's')}",
        f"5 % band < {SETTLING_S} s",
        None if on_path or math.isnan(st5) else st5 < SETTLING_S,
    )
    what = "RMS e" if m["moving_reference"] else "|mean e|"
    zero = ZERO_ERROR[cfg.space]
    pre = m["steady_pre_load"]
    claim(
        ClaimId.ZERO_ERROR_NO_LOAD,
        f"{what} = {_fmt(pre, unit)}",
        f"≤ {zero:g} {unit}",
        None if math.isnan(pre) else pre <= zero,
    )
    if m.get("load_applied", cfg.load.enabled):
        post_err = m["steady_post_load"]
        if role == "subject":
            claim(
                ClaimId.ZERO_ERROR_LOAD,
                f"{what} = {_fmt(post_err, unit)}",
                f"≤ {zero:g} {unit}",
                None if math.isnan(post_err) else post_err <= zero,
            )
        if "pd_offset_predicted" in m:
            post = np.asarray(m["post_load"]["mean"])
            pred = np.asarray(m["pd_offset_predicted"])
            rel = float(np.abs(post - pred).max() / np.abs(pred).max())
            claim(
                ClaimId.PD_OFFSET,
                f"offset {np.array2string(post, precision=4)} vs −τ_l/Kp "
                f"{np.array2string(pred, precision=4)} {unit} ({rel * 100:.1f} % off)",
                f"within {PD_OFFSET_REL * 100:.0f} % of −τ_l/Kp",
                rel <= PD_OFFSET_REL,
            )
    if "integral" in m and cfg.reference.kind == "constant":  # fig. 6: constant reference
        it = m["integral"]
        target = np.asarray(it["static_target"])
        err = float(np.max(it["abs_error"]))
        tol = TAU0_REL * float(np.abs(target).max())
        claim(
            ClaimId.TAU0_GRAVITY_LOAD,
            f"max |−τ0 − target| = {err:.3g} {it['unit']}",
            f"≤ {tol:.2g} {it['unit']} (5 %)",
            err <= tol,
        )
    return out


def claims_table(claims: list[Claim]) -> str:
    lines = [
        "| claim | episode | controller | measured | threshold | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        mark = {"holds": "✅ holds", "fails": "❌ fails", "n/a": "n/a"}[c.verdict]
        cells = (c.claim, c.episode, c.controller, c.measured, c.threshold, mark)
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines)


def _cell(text: str) -> str:
    """A Markdown table cell: pipes inside it (|e|) would split the row."""
    return str(text).replace("|", "\\|")


def summary_rows(recs: list[Recording], metrics: dict[str, dict]) -> list[list[str]]:
    rows = []
    for r in recs:
        m = metrics[r.name]
        scale, unit = (1e3, "mm") if m["unit"] == "m" else (1e3, "mrad")
        rows.append(
            [
                r.name,
                m["status"],
                _fmt(largest(m["overshoot_pct"])),
                "on path" if m.get("starts_on_reference") else _fmt(largest(m["settling_5pct_s"])),
                _fmt(float(np.abs(m["pre_load"]["mean"]).max()) * scale, unit),
                _fmt(float(np.abs(m["post_load"]["mean"]).max()) * scale, unit),
                _fmt(largest(m["chattering_Nm"])),
                _fmt(largest(m["saturation_s"])),
            ]
        )
    return rows


SUMMARY_HEADER = [
    "episode",
    "status",
    "overshoot %",
    "settle 5% (s)",
    "|e| pre-load",
    "|e| end",
    "chatter (N·m)",
    "sat. (s)",
]


def text_table(header: list[str], rows: list[list[str]]) -> str:
    """A plain fixed-width table for the terminal."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    sep = "  ".join("-" * w for w in widths)
    return "\n".join([fmt.format(*header), sep, *(fmt.format(*r) for r in rows)])


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join(
        ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        + ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    )
