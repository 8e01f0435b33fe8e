"""Bounded work: before an experiment runs, how many episodes and steps it will simulate, about
how long that takes on this machine and how much memory its largest batch holds.

The time is the steps times the per-step cost of a short probe episode measured here (a
single episode pays more per step than a batch, so the estimate errs long); the memory is the
recorded arrays of the largest batch (one controller's seeds, twins and first robustness
stage) plus the first seed's recordings that the run keeps. :func:`check` refuses a run whose
memory exceeds what the machine has free, and asks for ``--yes`` past an hour.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

from puma_ismc.config import EpisodeConfig, NoiseConfig
from puma_ismc.experiment import ExperimentConfig

#: Bytes a recording keeps per control step: its arrays (≈ 70 float64 per row).
BYTES_PER_STEP = 70 * 8
#: A run that is estimated to take longer than this (s) needs ``--yes``.
ASK_ABOVE_S = 3600.0
#: Runs of the first robustness stage (experiments.common.simulation.FIRST_DRAWS).
FIRST_DRAWS = 24


@dataclass(frozen=True)
class Estimate:
    runs: int  #: episodes simulated, every seed, twin, draw, long run and sweep point
    steps: int  #: control steps over all of them
    seconds: float  #: ≈ wall time of the simulation (s)
    peak_bytes: int  #: ≈ memory of the largest batch and the kept recordings

    def line(self) -> str:
        mib = self.peak_bytes / 2**20
        return (f"at most {self.runs} episodes, {self.steps / 1e6:.1f} M control steps, up to "
                f"≈ {_duration(self.seconds)} of simulation (every robustness stage run, at a "
                f"single episode's speed), ≈ {mib:.0f} MiB at the peak")  # fmt: skip


def _duration(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h")


def episode_steps(cfg: ExperimentConfig) -> int:
    """Control steps of one of ``cfg``'s episodes."""
    return max(1, int(cfg.episode.duration / cfg.episode.physics.control_period))


def estimate(cfg: ExperimentConfig, episodes: list[EpisodeConfig], step_s: float) -> Estimate:
    """The estimate of a run of ``episodes`` under ``cfg`` at ``step_s`` seconds a step."""
    dt = cfg.episode.physics.control_period
    n = episode_steps(cfg)
    twin = int(cfg.noise_off_twins and cfg.episode.noise.enabled)
    ctrls = {(e.controller.name, e.controller.label) for e in episodes}
    draws = cfg.robustness_draws * len(ctrls)  # at most: every controller to the last stage
    long_runs = len(ctrls) if cfg.long_run_s > 0 else 0
    sweep_runs = 9 * cfg.sweep_seeds * len(ctrls)  # K2: 4 values, α: 5, each over the seeds
    runs = len(episodes) * (cfg.seeds + twin) + draws + long_runs + sweep_runs
    steps = n * (runs - long_runs) + long_runs * int(cfg.long_run_s / dt)
    per_ctrl = math.ceil(len(episodes) / max(1, len(ctrls))) * (cfg.seeds + twin)
    batch = per_ctrl + min(FIRST_DRAWS, cfg.robustness_draws)
    kept = len(episodes) * (1 + twin) + len(episodes) * cfg.seeds * 3 / 70  # + every seed's τ
    peak = int((batch + kept) * n * BYTES_PER_STEP)
    return Estimate(runs, steps, steps * step_s, peak)


def probe_step_seconds(ep: EpisodeConfig, steps: int = 300) -> float:
    """Seconds per control step of a short single episode of ``ep`` (noise off), measured."""
    from puma_ismc.episode import run_episode

    dt = ep.physics.control_period
    short = dataclasses.replace(ep, duration=steps * dt, noise=NoiseConfig(enabled=False))
    run_episode(short)  # the first run builds and caches the plant
    t0 = time.perf_counter()
    run_episode(short)
    return (time.perf_counter() - t0) / steps


def available_bytes() -> int | None:
    """Memory the machine has free (Linux ``MemAvailable``), or None where it cannot tell."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def check(est: Estimate, yes: bool, free: int | None) -> str | None:
    """The reason to refuse the run, or None: more memory than ``free``, or longer than an
    hour without ``yes``."""
    if free is not None and est.peak_bytes > free:
        return (f"this run needs ≈ {est.peak_bytes / 2**20:.0f} MiB at its peak and the machine "
                f"has {free / 2**20:.0f} MiB free; use fewer --seeds, robustness_draws or a "
                "shorter duration")  # fmt: skip
    if est.seconds > ASK_ABOVE_S and not yes:
        return (f"this run takes {est.line()}; pass --yes to run it anyway (past "
                f"{ASK_ABOVE_S / 3600:g} h)")  # fmt: skip
    return None
