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
from puma_ismc.config import ConfigError, ExperimentConfig, load_experiment, to_dict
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
        help="TOML config (default: experiments/configs/%(prog)s.toml)".replace("%(prog)s", name),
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
    ap.add_argument("--no-mcap", action="store_true", help="skip MCAP logs and the HTML replay")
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


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return _json_safe(x.item())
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
    try:
        cfg = load_experiment(args.config, args.overrides)
        episodes = cfg.episodes()
        for ep in episodes:
            validate(ep)
    except ConfigError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    out = args.out if args.out is not None else default_out(name)
    out.mkdir(parents=True, exist_ok=True)

    (out / "config.toml").write_text(Path(args.config).read_text())
    run_info = {
        "experiment": name,
        "command": " ".join([f"python -m experiments.{name}", *(argv or sys.argv[1:])]),
        "overrides": args.overrides,
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "versions": versions(),
        "started": datetime.now().isoformat(timespec="seconds"),
    }
    (out / "run.json").write_text(json.dumps(_json_safe(run_info), indent=2))

    plant = build_plant(ModelVariation(cfg.variation.payload_mass, cfg.variation.mass_scale))
    config_text = Path(args.config).read_text()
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
    (out / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2))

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
    if args.no_mcap:
        return result

    t0 = time.perf_counter()
    mcaps = [
        write_mcap(r, out / f"{r.name}.mcap", model=plant, config_text=config_text) for r in recs
    ]
    head = headline(recs)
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
        replay.serve_forever(scene, port=args.port)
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


def sat_note(result: RunResult) -> list[str]:
    """Why sat(s/φ) weakens the ISMC near s = 0, with the numbers of this run."""
    out = []
    for r in result.recordings:
        c = r.config.controller
        if c.kind != "ismc" or c.switching != "sat":
            continue
        sel = r.t >= r.t[-1] - 1.0
        s_med = float(np.median(np.abs(r.s[sel])))
        rate_sat = c.K2 * s_med**c.alpha * min(s_med / c.phi, 1.0)
        rate_sgn = c.K2 * s_med**c.alpha
        out.append(
            f"- `{r.name}`: in the last second the median |s| is {s_med:.2g}; there "
            f"K2·|s|^α·sat(s/φ) = {rate_sat:.3g} per s, against K2·|s|^α = {rate_sgn:.3g} per s "
            f"with the exact sign: with φ = {c.phi:g} the saturation divides the integral's "
            f"rate by φ/|s| ≈ {c.phi / max(s_med, 1e-12):.0f}, so τ0 cannot follow the load "
            "within the episode and the error stays."
        )
    failed = [c for c in result.claims if c.verdict == "fails"]
    if failed:
        out.insert(
            0,
            f"{len(failed)} claim checks fail. The paper replaces sgn(s) by sat(s/5) "
            "(section 3.1); this harness reads that literally: only the sgn factor of "
            "|s|^α sgn(s) is replaced, |s|^α stays. Near the sliding surface |s| ≪ φ, so the "
            "switching and integral terms nearly vanish and the ISMC behaves like the "
            "proportional term −K0 s alone, which leaves a steady error under gravity and load. "
            "The exact-sign variant (`ismc/sign`) shows what the structure can do, at the price "
            "of torque chattering (see the summary's chatter column).",
        )
    return out
