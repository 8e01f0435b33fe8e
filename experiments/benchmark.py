"""Speed of the harness, measured side by side in one run and reported as ratios of medians.

    python -m experiments.benchmark [--repeats 5] [--episodes 64] [--out DIR]

On the locked 3-DOF model at the convergence study's timestep (RK4, h = 1 ms):

(a) the engine's floor: ``mujoco.rollout`` of the same model for the same number of physics
    steps, open-loop torques (the torques episode (b) applied);
(b) one 10 s paper episode through the harness (noise, load, ISMC with sat, recording);
(c) the same plus writing its MCAP log;
(d) the paper's closed form (eq. 24) integrated with RK4 in numpy, same controller and accuracy;
(e) N Monte-Carlo episodes (seeds from SeedSequence.spawn, payload, mass scale, load) one after
    another through ``run_episode`` vs all at once through ``run_batch``.

Targets (issue #5): (b)/(a) ≤ 2.0, (c)/(b) ≤ 1.2, (d)/(b) ≥ 3, batch throughput ≥ 5× serial.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from puma_ismc.config import EpisodeConfig
from puma_ismc.disturbances import build_plant
from puma_ismc.episode import prepare_plant, run_batch, run_episode
from puma_ismc.logs import write_mcap
from puma_ismc.provenance import versions
from puma_ismc.sweep import draws, episode_for

TARGETS = {
    "b/a": ("≤", 2.0),
    "c/b": ("≤", 1.2),
    "d/b": ("≥", 3.0),
    "serial/batch": ("≥", 5.0),
}


def _median_time(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def run(repeats: int = 5, episodes: int = 64, duration: float = 10.0) -> dict:
    cfg = EpisodeConfig(duration=duration)
    plant = prepare_plant(cfg, build_plant())
    rec = run_episode(cfg, plant)  # warm-up, and the torques for (a)
    nstep = rec.meta["substeps"] * len(rec.t)
    ctrl = np.repeat(rec.tau_cmd, rec.meta["substeps"], axis=0)[None]
    d = mujoco.MjData(plant)
    d.qpos[:] = rec.q[0]
    mujoco.mj_forward(plant, d)
    x0 = np.empty((1, mujoco.mj_stateSize(plant, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(plant, d, x0[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    data = mujoco.MjData(plant)

    results: dict[str, dict] = {}

    def timed(key: str, label: str, fn, reps: int = repeats) -> None:
        med, times = _median_time(fn, reps)
        results[key] = {"label": label, "median_s": med, "times_s": times}
        print(f"  {key}: {label}: median {med * 1e3:.1f} ms over {reps}", flush=True)

    print(f"benchmark: {nstep} physics steps per episode ({len(rec.t)} control steps)")
    timed("a", "mujoco.rollout, open loop", lambda: rollout.rollout(plant, data, x0, ctrl))
    timed("b", "harness episode (ISMC, noise, load, recording)", lambda: run_episode(cfg, plant))
    tmp = Path(tempfile.mkdtemp())

    def with_mcap():
        r = run_episode(cfg, plant)
        write_mcap(r, tmp / "bench.mcap", model=plant)

    timed("c", "harness episode + MCAP", with_mcap)
    results["c"]["mcap_bytes"] = (tmp / "bench.mcap").stat().st_size
    timed(
        "d",
        "closed form + RK4 in numpy",
        lambda: run_episode(cfg, engine="closed_form"),
        reps=max(1, min(3, repeats)),
    )

    # the robustness study's draws: SeedSequence seeds, payload, mass scale, load size and time
    mc = [episode_for(cfg, "ismc_sat", d) for d in draws(episodes, root_seed=2026)]
    timed(
        "serial",
        f"{episodes} episodes, run_episode one by one",
        lambda: [run_episode(c) for c in mc],
        reps=max(1, min(3, repeats)),
    )
    timed(
        "batch",
        f"{episodes} episodes, run_batch",
        lambda: run_batch(mc),
        reps=max(1, min(3, repeats)),
    )

    med = {k: v["median_s"] for k, v in results.items()}
    ratios = {
        "b/a": med["b"] / med["a"],
        "c/b": med["c"] / med["b"],
        "d/b": med["d"] / med["b"],
        "serial/batch": med["serial"] / med["batch"],
    }
    verdicts = {
        k: (v <= TARGETS[k][1]) if TARGETS[k][0] == "≤" else (v >= TARGETS[k][1])
        for k, v in ratios.items()
    }
    return {
        "results": results,
        "ratios": ratios,
        "targets": {k: f"{op} {v}" for k, (op, v) in TARGETS.items()},
        "meets": verdicts,
        "config": {"repeats": repeats, "episodes": episodes, "duration": duration},
        "versions": versions(),
    }


def table(report: dict) -> str:
    lines = [f"{'ratio':14s} {'measured':>9s}  {'target':8s} met", "-" * 40]
    for k, v in report["ratios"].items():
        lines.append(
            f"{k:14s} {v:9.2f}  {report['targets'][k]:8s} {'yes' if report['meets'][k] else 'NO'}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m experiments.benchmark", description=__doc__.split("\n")[0]
    )
    ap.add_argument(
        "--repeats", type=int, default=5, help="repeats per timing (median is reported)"
    )
    ap.add_argument("--episodes", type=int, default=64, help="Monte-Carlo episodes for (e)")
    ap.add_argument("--duration", type=float, default=10.0, help="episode length, s")
    ap.add_argument(
        "--out", type=Path, default=Path("logs/benchmark"), help="folder for benchmark.json"
    )
    args = ap.parse_args(argv)
    for name in ("repeats", "episodes"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be ≥ 1, got {getattr(args, name)}")
    if not args.duration > 0:
        ap.error(f"--duration must be > 0, got {args.duration}")
    report = run(args.repeats, args.episodes, args.duration)
    print()
    print(table(report))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "benchmark.json"
    path.write_text(json.dumps(report, indent=2))
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
