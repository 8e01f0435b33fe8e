"""The simulation phase of an experiment: every episode over its seeds, its noise-off twin, the
Monte-Carlo robustness draws and the structural model-free probe, on ``run_batch``; and the
claims over seeds from what that gives.

Only the first seed's recordings (and the twins') are kept whole, for files and figures; of the
other seeds the metrics and the torques (for the torque-similarity claim) are kept.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from puma_ismc import claims
from puma_ismc.claims import ClaimId, ClaimRow
from puma_ismc.config import EpisodeConfig, ExperimentConfig
from puma_ismc.episode import Recording, run_batch
from puma_ismc.episode.plan import context, controller_spec
from puma_ismc.metrics import ZERO_ERROR, compute
from puma_ismc.sweep import draws, episode_for

QUIET = "~quiet"


@dataclass
class EpisodeResult:
    """One base episode (a controller on a reference and start) over its seeds."""

    config: EpisodeConfig
    label: str
    role: str
    recording: Recording  #: the first seed, whole
    metrics: list[dict]  #: one per seed
    values: list[dict[ClaimId, float]]  #: claim values per seed
    taus: list[np.ndarray]  #: applied torques per seed (N·m)
    quiet: Recording | None = None  #: the noise-off twin
    quiet_metrics: dict | None = None


@dataclass
class SimulationResult:
    episodes: list[EpisodeResult]
    robustness: dict[str, tuple[int, int]] = field(default_factory=dict)  #: name → (ok, n)
    model_calls: dict[str, float] = field(default_factory=dict)  #: name → calls per step


def group(ep: EpisodeConfig) -> str:
    """Episodes of the same reference and start (the name's prefix) are compared together."""
    return ep.name.split("-", 1)[0]


def seeded(cfg: ExperimentConfig, ep: EpisodeConfig, twin: bool = True) -> list[EpisodeConfig]:
    """The episode over the seeds (``cfg.seed + k``; the first keeps its name), then its
    noise-off twin if ``twin`` and the config asks for one."""
    out = [
        dataclasses.replace(ep, seed=cfg.seed + k, name=ep.name if k == 0 else f"{ep.name}~s{k}")
        for k in range(cfg.seeds)
    ]
    if twin and cfg.noise_off_twins and ep.noise.enabled:
        quiet = dataclasses.replace(ep.noise, enabled=False)
        out.append(dataclasses.replace(ep, name=ep.name + QUIET, noise=quiet))
    return out


def _draws(cfg: ExperimentConfig, ep: EpisodeConfig) -> list[EpisodeConfig]:
    """The Monte-Carlo robustness draws of an episode (payload, mass scale, loads)."""
    return [episode_for(ep, f"{ep.name}~mc", d) for d in draws(cfg.robustness_draws, cfg.seed)]


def simulate(
    cfg: ExperimentConfig,
    episodes: list[EpisodeConfig],
    progress: Callable[[int, int, str], None] | None = None,
) -> SimulationResult:
    """Run every episode ``cfg.seeds`` times (seeds ``cfg.seed + i``, the same for every
    controller), each one's noise-off twin, and ``cfg.robustness_draws`` Monte-Carlo draws per
    controller of the first group (reference and start). One ``run_batch`` per controller, so
    that its episodes of every reference, seed and draw share batches; ``progress(done, total,
    what)`` reports after each."""
    by_ctrl: dict[tuple, list[EpisodeConfig]] = {}
    for ep in episodes:
        by_ctrl.setdefault((ep.controller.name, ep.controller.label), []).append(ep)
    first = group(episodes[0])
    out = SimulationResult([])
    results: dict[str, EpisodeResult] = {}
    bound = claims.ROBUST_ERROR_FACTOR * ZERO_ERROR[cfg.space]
    for i, eps in enumerate(by_ctrl.values()):
        runs = {ep.name: seeded(cfg, ep) for ep in eps}
        robust = [ep for ep in eps if group(ep) == first] if cfg.robustness_draws else []
        mc = {ep.name: _draws(cfg, ep) for ep in robust}
        batch = [c for part in (*runs.values(), *mc.values()) for c in part]
        recs = {r.name: r for r in run_batch(batch)}
        for ep in eps:
            seeds = [recs.pop(c.name) for c in runs[ep.name]]
            quiet = seeds.pop() if len(seeds) > cfg.seeds else None
            info = seeds[0].meta["controller"]
            ms = [compute(r) for r in seeds]
            res = EpisodeResult(
                ep, info["label"], info["role"], seeds[0], ms,
                [claims.episode_values(m, info["role"], ep.reference.kind) for m in ms],
                [r.tau for r in seeds],
            )  # fmt: skip
            if quiet is not None:
                res.quiet, res.quiet_metrics = quiet, compute(quiet)
            results[ep.name] = res
        for ep in robust:
            if results[ep.name].role == "reference":
                continue
            ms = [compute(recs.pop(c.name)) for c in mc[ep.name]]
            ok = sum(m["status"] == "ok" and m["steady_post_load"] <= bound for m in ms)
            out.robustness[ep.name] = (ok, len(ms))
        if progress is not None:
            progress(i + 1, len(by_ctrl), eps[0].controller.label or eps[0].controller.name)
    out.episodes = [results[ep.name] for ep in episodes]
    for r in out.episodes:
        if r.role == "subject":
            spec, params = controller_spec(r.config)  # no need to plan a whole episode
            out.model_calls[r.config.name] = claims.model_calls(
                lambda c=r.config, s=spec, p=params: s.build(p, context(c)), r.config.space
            )
    return out


def claim_rows(sim: SimulationResult) -> list[ClaimRow]:
    """The claims table: one row per (claim, controller, reference) over the seeds."""
    rows: list[ClaimRow] = []

    def same_conditions(a: EpisodeConfig, b: EpisodeConfig) -> bool:
        return (a.load, a.noise, a.variation, a.reference) == (b.load, b.noise, b.variation,
                                                               b.reference)  # fmt: skip

    def baseline_for(ep: EpisodeConfig) -> EpisodeResult | None:
        """PD plus gravity under the same conditions (load, noise, plant) in the same group,
        the plain one (no variant label) first; None if there is none."""
        cands = [b for b in sim.episodes if b.role == "baseline" and group(b.config) == group(ep)
                 and same_conditions(b.config, ep)]  # fmt: skip
        cands.sort(key=lambda b: bool(b.config.controller.label))
        return cands[0] if cands else None

    for r in sim.episodes:
        ep, space = r.config, r.config.space
        ref = group(ep) if group(ep) == "rest" else ep.reference.kind
        ids = sorted({k for v in r.values for k in v}, key=list(ClaimId).index)
        for cid in ids:
            vals = [v.get(cid, math.nan) for v in r.values]
            thr = claims.threshold(cid, space, r.metrics[0])
            rows.append(claims.row(cid, r.label, ep.name, ref, space, vals, thr))
        if r.role != "subject":
            continue
        pd = baseline_for(ep)
        if pd is not None:
            vals = [claims.torque_similarity(a, b) for a, b in zip(r.taus, pd.taus, strict=False)]
            thr = claims.threshold(ClaimId.TORQUE_SIMILARITY, space)
            rows.append(
                claims.row(ClaimId.TORQUE_SIMILARITY, r.label, ep.name, ref, space, vals, thr)
            )
        if ep.name in sim.robustness:
            ok, n = sim.robustness[ep.name]
            row = claims.row(
                ClaimId.ROBUSTNESS, r.label, ep.name, ref, space, [ok / n] if n else [],
                claims.ROBUST_RATE, stat=lambda _v, ok=ok, n=n: claims.wilson(ok, n),
            )  # fmt: skip
            rows.append(dataclasses.replace(row, seeds=n))  # the draws, each its own seed
        if ep.name in sim.model_calls:
            calls = sim.model_calls[ep.name]
            rows.append(claims.row(ClaimId.MODEL_FREE, r.label, ep.name, ref, space, [calls], 0.0))
    return rows
