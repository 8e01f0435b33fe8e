"""Timestep convergence study: which integrator and physics timestep the harness uses.

For each integrator and timestep h (control stays at 1 kHz, zero-order hold, h divides 1 ms),
a 10 s paper episode (joint space, constant reference, load at 5 s, noise off) is run at h and at
h/2; the figure of merit is max |q_h − q_{h/2}| over the control instants. The required accuracy
is 1e-5 rad (issue #3); the choice is the cheapest setting that meets it.

    python -m experiments.convergence [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from puma_ismc.config import ControllerConfig, EpisodeConfig, NoiseConfig, PhysicsConfig
from puma_ismc.disturbances import build_plant
from puma_ismc.episode import run_episode

TOLERANCE = 1e-5  #: rad
INTEGRATORS = ("Euler", "implicitfast", "RK4")
TIMESTEPS = (1e-3, 5e-4, 2.5e-4, 1.25e-4)


def paper_episode(integrator: str, h: float, controller: str = "ismc/sat") -> EpisodeConfig:
    return EpisodeConfig(
        controller=ControllerConfig(controller),
        noise=NoiseConfig(enabled=False),
        physics=PhysicsConfig(timestep=h, integrator=integrator),
    )


def halving_error(integrator: str, h: float, controller: str = "ismc/sat") -> tuple[float, float]:
    """(max |q_h − q_{h/2}| in rad, wall time of the h run in s)."""
    plant = build_plant()
    t0 = time.perf_counter()
    a = run_episode(paper_episode(integrator, h, controller), plant)
    wall = time.perf_counter() - t0
    b = run_episode(paper_episode(integrator, h / 2, controller), plant)
    return float(np.abs(a.q - b.q).max()), wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.convergence", description=__doc__)
    ap.add_argument("--out", type=Path, default=None, help="write convergence.json here")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'integrator':13s} {'h (s)':>9s} {'max|Δq| (rad)':>14s} {'time (s)':>9s}  meets 1e-5")
    for integ in INTEGRATORS:
        for h in TIMESTEPS:
            err, wall = halving_error(integ, h)
            rows.append({"integrator": integ, "timestep": h, "max_dq": err, "wall_s": wall})
            print(
                f"{integ:13s} {h:9.2e} {err:14.3e} {wall:9.2f}  "
                f"{'yes' if err < TOLERANCE else 'no'}"
            )
    ok = [r for r in rows if r["max_dq"] < TOLERANCE]
    best = min(ok, key=lambda r: r["wall_s"]) if ok else None
    if best:
        print(f"\nchoice: {best['integrator']} at h = {best['timestep']:g} s "
              f"(cheapest setting with max|Δq| < {TOLERANCE:g} rad)")  # fmt: skip
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "convergence.json").write_text(
            json.dumps({"rows": rows, "choice": best}, indent=2)
        )
    return 0 if best else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
