"""Shared driver of the paper's experiments: CLI, run folder, episodes, outputs, report."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from puma_ismc import figures, live, replay, report
from puma_ismc import paper_model as pm
from puma_ismc.config import ConfigError, ExperimentConfig, load_experiment, to_dict, to_toml
from puma_ismc.disturbances import ModelVariation, build_plant
from puma_ismc.episode import EpisodeAborted, Recording, run_episode, validate
from puma_ismc.logs import write_mcap
from puma_ismc.metrics import compute
from puma_ismc.provenance import versions

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
REPO = Path(__file__).resolve().parent.parent


@dataclass
class RunResult:
    out: Path
    config: ExperimentConfig
    recordings: list[Recording]
    metrics: dict[str, dict]
    claims: list[report.Claim]


def parser(name: str, description: str) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=description)
    ap.add_argument(
        "--config",
        type=Path,
        default=CONFIG_DIR / f"{name}.toml",
        help=f"TOML config (default: experiments/configs/{name}.toml)",
    )
    ap.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set controller.K0=80 --set noise.enabled=false",
    )
    ap.add_argument(
        "--out", type=Path, default=None, help="run folder (default logs/<time>-<name>/)"
    )
    ap.add_argument(
        "--no-serve", action="store_true", help="write the files and exit (no replay server)"
    )
    ap.add_argument("--no-mcap", action="store_true", help="skip the MCAP logs and replay.html")
    ap.add_argument(
        "--live",
        action="store_true",
        help="stream the headline episode to Foxglove over a WebSocket on 127.0.0.1, paced at "
        "real time",
    )
    ap.add_argument(
        "--port", type=int, default=None, help="Meshcat port (default 7000 or next free)"
    )
    return ap


def json_safe(x):
    """Data for json.dumps: NaN and inf become null, numpy scalars Python numbers."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return json_safe(x.item())
    return x


def default_out(name: str) -> Path:
    return REPO / "logs" / f"{datetime.now():%Y%m%d-%H%M%S}-{name}"


def run_experiment(
    name: str,
    title: str,
    argv: list[str] | None,
    figure_sets: Callable[[str, list[Recording], Path], list[tuple[str, Path]]],
    notes: Callable[[RunResult], list[str]] | None = None,
) -> RunResult:
    """Parse the CLI, validate everything, run every episode, write the run folder."""
    ap = parser(name, title)
    args = ap.parse_args(argv)
    if args.port is not None and not 0 <= args.port <= 65535:
        ap.error(f"--port must be in [0, 65535], got {args.port}")
    try:
        cfg = load_experiment(args.config, args.overrides)
        episodes = cfg.episodes()
        for ep in episodes:
            validate(ep)
    except ConfigError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    out = args.out if args.out is not None else default_out(name)
    if out.exists() and not out.is_dir():
        ap.error(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        ap.error(f"--out {out}: cannot create the folder ({exc.strerror})")

    config_text = to_toml(cfg)  # the config that runs: the file with every --set applied
    (out / "config.toml").write_text(config_text)
    run_info = {
        "experiment": name,
        "command": " ".join(
            [f"python -m experiments.{name}", *(argv if argv is not None else sys.argv[1:])]
        ),
        "config_file": str(args.config),
        "overrides": args.overrides,
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "versions": versions(),
        "started": datetime.now().isoformat(timespec="seconds"),
    }
    (out / "run.json").write_text(json.dumps(json_safe(run_info), indent=2))

    plant = build_plant(ModelVariation(cfg.variation.payload_mass, cfg.variation.mass_scale))
    recs: list[Recording] = []
    metrics: dict[str, dict] = {}
    t_all = time.perf_counter()
    for i, ep in enumerate(episodes, start=1):
        t0 = time.perf_counter()
        try:
            rec = run_episode(ep, plant)
        except EpisodeAborted as exc:  # finalize what ran, then stop
            part = exc.recording
            part.save_npz(out / f"{part.name}.npz")
            if not args.no_mcap:
                write_mcap(part, out / f"{part.name}.mcap", model=plant, config_text=config_text)
            print(f"\n{part.name}: {part.message}; its {len(part.t)} steps are in {out}")
            raise SystemExit(130 if part.status == "interrupted" else 1) from exc
        rec.save_npz(out / f"{rec.name}.npz")
        m = compute(rec)
        metrics[rec.name] = {
            "controller": ep.controller.kind,
            "variant": ep.controller.switching if ep.controller.kind == "ismc" else None,
            "reference": ep.reference.kind,
            "config": to_dict(ep),
            "metrics": m,
        }
        recs.append(rec)
        print(f"[{i}/{len(episodes)}] {rec.name}: {rec.status} ({time.perf_counter() - t0:.2f} s)")
    (out / "metrics.json").write_text(json.dumps(json_safe(metrics), indent=2))

    claims = [c for r in recs for c in report.claims_for(r, metrics[r.name]["metrics"])]
    result = RunResult(out, cfg, recs, {k: v["metrics"] for k, v in metrics.items()}, claims)

    figs: list[tuple[str, Path]] = []
    for ref in cfg.references:
        group = [r for r in recs if r.config.reference.kind == ref]
        figs += figure_sets(ref, group, out)

    rows = report.summary_rows(recs, result.metrics)
    md = [
        f"# {title}",
        "",
        f"Run `{run_info['command']}` on {run_info['started']}, seed {cfg.seed}, "
        f"{len(episodes)} episodes of {cfg.duration:g} s at {1 / cfg.physics.control_period:g} Hz "
        f"(physics: {cfg.physics.integrator}, h = {cfg.physics.timestep:g} s). "
        f"Noise {'on' if cfg.noise.enabled else 'off'} (σ = {cfg.noise.sigma_q_deg}°, "
        f"{cfg.noise.sigma_qd_deg}°/s); load "
        + (
            f"{list(cfg.load.torque)} N·m at t = {cfg.load.time:g} s."
            if cfg.load.enabled
            else "off."
        ),
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()) + ".",
        "",
        "## Claims of the paper",
        "",
        "Thresholds and their reasons: see `puma_ismc/report.py` and the README.",
        "",
        report.claims_table(claims),
        "",
        "## Summary",
        "",
        "Errors are true errors (not what the noisy controller saw): the largest |signed mean| "
        "over the last second before the load and the last second of the episode.",
        "",
        report.markdown_table(report.SUMMARY_HEADER, rows),
        "",
    ]
    if notes is not None:
        md += ["## What does not reproduce, and why", "", *notes(result), ""]
    md += ["## Figures", ""]
    md += [f"### {caption}\n\n![{caption}]({p.name})\n" for caption, p in figs]
    (out / "report.md").write_text("\n".join(md))

    print()
    print(report.text_table(report.SUMMARY_HEADER, rows))
    held = sum(c.verdict == "holds" for c in claims)
    failed = [c for c in claims if c.verdict == "fails"]
    print(f"\nclaims: {held} hold, {len(failed)} fail, {len(claims) - held - len(failed)} n/a")
    for c in failed:
        print(f"  fails: {c.claim} — {c.episode} ({c.measured})")
    print(f"\nwrote {out} ({time.perf_counter() - t_all:.1f} s): report.md, metrics.json, "
          f"{len(figs)} figures, {len(recs)} .npz")  # fmt: skip
    head = headline(recs)
    scene = None
    if not args.no_mcap:
        t0 = time.perf_counter()
        mcaps = [
            write_mcap(r, out / f"{r.name}.mcap", model=plant, config_text=config_text)
            for r in recs
        ]
        scene = replay.build_replay(head, model=plant)
        html = replay.write_html(scene, out / "replay.html")
        print(f"MCAP logs ({time.perf_counter() - t0:.1f} s; open in Foxglove with "
              f"assets/foxglove_layout.json):")  # fmt: skip
        for p in mcaps:
            print(f"  {p}")
        print(f"replay of {head.name}: {html}")
    if args.live:
        live.stream_live(head, model=plant, wait_for_subscriber=60.0, hold=args.no_serve)
    if not args.no_serve:
        replay.serve_forever(scene or replay.build_replay(head, model=plant), port=args.port)
    return result


def headline(recs: list[Recording]) -> Recording:
    """The episode a run's replay shows: the paper's controller (ISMC with sat), else the first."""
    for r in recs:
        c = r.config.controller
        if c.kind == "ismc" and c.switching == "sat":
            return r
    return recs[0]


FIGURES = (
    ("positions", figures.positions, "positions and velocities"),
    ("torques", figures.torques, "control torques"),
    ("errors", figures.errors, "tracking errors"),
    ("integral", figures.integral, "−τ0 vs G(q) + τ_l"),
)


def standard_figures(
    ref: str, group: list[Recording], out: Path, what: str
) -> list[tuple[str, Path]]:
    """The paper-style figure set of one reference: (caption, PNG path) pairs."""
    sets = list(FIGURES)
    if group and group[0].config.space == "task":
        sets.append(("path", figures.task_path, "wrist path"))
    if not any(r.config.controller.kind == "ismc" for r in group):
        sets = [f for f in sets if f[0] != "integral"]
    out_figs = []
    for suffix, fn, caption in sets:
        title = f"{what}: {caption}"
        out_figs.append((title, fn(group, out / f"{ref}-{suffix}.png", title)))
    return out_figs


def failure_notes(result: RunResult) -> list[str]:
    """One cause per class of failed claim, with the numbers of this run."""
    failed = [c for c in result.claims if c.verdict == "fails"]
    if not failed:
        return ["Every claim checked holds."]
    by = {r.name: r for r in result.recordings}
    out = [f"{len(failed)} of {len(result.claims)} claim checks fail:", ""]
    kinds = {c.claim for c in failed}

    smooth = [c for c in failed if "sat" in c.controller or "tanh" in c.controller]
    if smooth:
        out.append(
            "- **ISMC with sat(s/φ) or tanh(s/φ)** (steady error, τ0, overshoot): the paper "
            "replaces sgn(s) by sat(s/5); read literally, only the sgn factor of |s|^α sgn(s) is "
            "replaced. Near the sliding surface |s| ≪ φ, so the switching and integral terms "
            "shrink by φ/|s| and the ISMC acts like −K0 s alone, which leaves a steady error "
            "under gravity and load; τ0 winds up during the saturated start and overshoots."
        )
        for r in result.recordings:
            c = r.config.controller
            if c.kind == "ismc" and c.switching == "sat":
                sel = r.t >= r.t[-1] - 1.0
                s_med = float(np.median(np.abs(r.s[sel])))
                rate_sat = c.K2 * s_med**c.alpha * min(s_med / c.phi, 1.0)
                out.append(
                    f"  `{r.name}`: median |s| = {s_med:.2g} in the last second, so τ̇0 ≈ "
                    f"{rate_sat:.3g} per s against {c.K2 * s_med**c.alpha:.3g} per s with the "
                    f"exact sign (φ/|s| ≈ {c.phi / max(s_med, 1e-12):.0f})."
                )
    if "settles in < 0.5 s" in kinds:
        slow = [c for c in failed if c.claim == "settles in < 0.5 s"]
        ctrl = result.config.controller
        lam = ctrl.K  # ISMC: s = ė + K e; PD+G: Kp/Kd, the same 5 1/s with the paper's gains
        out.append(
            f"- **settling < 0.5 s** ({len(slow)} episodes): on the sliding surface "
            f"s = ė + K e = 0 the error decays as exp(−K t), so with K = {lam:g} 1/s it reaches "
            f"5 % after ln 20 / K = {math.log(20) / lam:.2f} s and 2 % after ln 50 / K = "
            f"{math.log(50) / lam:.2f} s, whatever K0, K1 and K2; PD plus gravity with "
            f"Kp/Kd = {ctrl.Kp / ctrl.Kd:g} 1/s has the same slow pole. Settling in under "
            f"0.5 s needs K > ln 20 / 0.5 = {math.log(20) / 0.5:.1f} 1/s."
        )
    lag = [
        c for c in failed
        if c.claim == "zero steady-state error without load" and "PD" in c.controller
        and by[c.episode].config.reference.kind != "constant"
    ]  # fmt: skip
    for c in lag:
        r = by[c.episode]
        sel = (r.t > r.config.load.time - 1.0) & (r.t < r.config.load.time)
        q = r.q_ref[sel]
        need = np.einsum("nij,nj->ni", pm.mass_matrix(q), np.gradient(r.qd_ref[sel], r.dt, axis=0))
        what, unit = "M(q) q̈_d / Kp", "mrad"
        if r.config.space == "task":  # the force that torque needs at the wrist, J⁻ᵀ M q̈_d
            need = np.linalg.solve(np.swapaxes(pm.jacobian(q), -1, -2), need[..., None])[..., 0]
            what, unit = "J⁻ᵀ M(q) q̈_d / Kp", "mm"
        est = float(np.sqrt((need**2).mean(axis=0)).max() / r.config.controller.Kp)
        out.append(
            f"- **PD plus gravity on a moving reference** (`{c.episode}`): with no feed-forward "
            f"it lags by about {what}, RMS ≈ {est * 1e3:.2g} {unit} here "
            f"({c.measured}); the paper's 'zero steady-state error' cannot hold without it."
        )
    moving_ismc = [
        c for c in failed
        if c.claim.startswith("zero steady-state error") and "sgn" in c.controller
    ]  # fmt: skip
    for c in moving_ismc:
        out.append(
            f"- **exact-sign ISMC on a moving reference** (`{c.episode}`, {c.measured}): the "
            "integral term must also follow the changing inertial and gravity torques, and its "
            "rate K2|s|^α bounds how closely it can."
        )
    if "episode completes" in kinds:
        out.append("- **divergence**: see the episode's message in `metrics.json`.")
    return out
