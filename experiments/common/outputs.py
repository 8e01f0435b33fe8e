"""What a run writes besides its recordings: run.json, metrics.json, report.md, the terminal
summary."""

from __future__ import annotations

import json
from pathlib import Path

from experiments.common.cli import json_safe
from puma_ismc import report
from puma_ismc.config import ExperimentConfig, to_dict
from puma_ismc.episode import Recording
from puma_ismc.provenance import versions


def write_json(path: Path, data: object) -> Path:
    path.write_text(json.dumps(json_safe(data), indent=2))
    return path


def episode_entry(rec: Recording, metrics: dict) -> dict:
    """One episode's entry in metrics.json: its controller, full config and metrics."""
    info = rec.meta["controller"]
    return {
        "controller": info["name"],
        "label": info["label"],
        "params": info["params"],
        "signals": info["signals"],
        "batch_mode": rec.meta.get("batch_mode"),
        "reference": rec.config.reference.kind,
        "config": to_dict(rec.config),
        "metrics": metrics,
    }


def report_markdown(
    title: str,
    run_info: dict,
    cfg: ExperimentConfig,
    n_episodes: int,
    claims: list[report.Claim],
    rows: list[list[str]],
    notes: list[str] | None,
    figs: list[tuple[str, Path]],
) -> str:
    md = [
        f"# {title}",
        "",
        f"Run `{run_info['command']}` on {run_info['started']}, seed {cfg.seed}, "
        f"{n_episodes} episodes of {cfg.duration:g} s at {1 / cfg.physics.control_period:g} Hz "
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
        md += ["## What does not reproduce, and why", "", *notes, ""]
    md += ["## Figures", ""]
    md += [f"### {caption}\n\n![{caption}]({p.name})\n" for caption, p in figs]
    return "\n".join(md)


def print_summary(rows: list[list[str]], claims: list[report.Claim]) -> None:
    print()
    print(report.text_table(report.SUMMARY_HEADER, rows))
    held = sum(c.verdict == "holds" for c in claims)
    failed = [c for c in claims if c.verdict == "fails"]
    print(f"\nclaims: {held} hold, {len(failed)} fail, {len(claims) - held - len(failed)} n/a")
    for c in failed:
        print(f"  fails: {c.claim} — {c.episode} ({c.measured})")


def run_info(name: str, argv: list[str], args, cfg: ExperimentConfig) -> dict:
    """What run.json records: the command, the seed, the resolved config, the versions."""
    from datetime import datetime

    return {
        "experiment": name,
        "command": " ".join([f"python -m experiments.{name}", *argv]),
        "config_file": str(args.config),
        "overrides": args.overrides,
        "added_controllers": args.controllers,
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "versions": versions(),
        "started": datetime.now().isoformat(timespec="seconds"),
    }
