"""Run one of the paper's experiments: validate everything, run every episode, write the run
folder (arrays, metrics, claims report, figures, MCAP logs, replay), then serve the replay."""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

from experiments.common import outputs
from experiments.common.cli import make_out, parser
from experiments.common.notes import RunResult
from puma_ismc import live, replay, report
from puma_ismc.config import ConfigError, load_experiment, to_toml
from puma_ismc.disturbances import ModelVariation, build_plant
from puma_ismc.episode import EpisodeAborted, Recording, run_episode, validate
from puma_ismc.logs import write_mcap
from puma_ismc.metrics import compute

#: The episode a run's replay shows by default: the paper's controller.
HEADLINE = "ismc/sat"


def run_experiment(
    name: str,
    title: str,
    argv: list[str] | None,
    figure_sets: Callable[[str, list[Recording], Path], list[tuple[str, Path]]],
    notes: Callable[[RunResult], list[str]] | None = None,
) -> RunResult:
    """Parse the CLI, validate everything, run every episode, write the run folder."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = parser(name, title)
    args = ap.parse_args(argv)
    if args.port is not None and not 0 <= args.port <= 65535:
        ap.error(f"--port must be in [0, 65535], got {args.port}")
    try:
        cfg = load_experiment(args.config, args.overrides)
        if args.controllers:
            cfg = dataclasses.replace(cfg, controllers=(*cfg.controllers, *args.controllers))
        episodes = cfg.episodes()
        for ep in episodes:
            validate(ep)
    except ConfigError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    out = make_out(ap, args.out, name)

    config_text = to_toml(cfg)  # the config that runs: the file with every --set applied
    (out / "config.toml").write_text(config_text)
    info = outputs.run_info(name, argv, args, cfg)
    outputs.write_json(out / "run.json", info)

    plant = build_plant(ModelVariation(cfg.variation.payload_mass, cfg.variation.mass_scale))
    recs: list[Recording] = []
    entries: dict[str, dict] = {}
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
        entries[rec.name] = outputs.episode_entry(rec, compute(rec))
        recs.append(rec)
        note = f": {rec.message}" if rec.message else ""
        print(f"[{i}/{len(episodes)}] {rec.name}: {rec.status} "
              f"({time.perf_counter() - t0:.2f} s){note}")  # fmt: skip
    outputs.write_json(out / "metrics.json", entries)

    metrics = {k: v["metrics"] for k, v in entries.items()}
    claims = [c for r in recs for c in report.claims_for(r, metrics[r.name])]
    result = RunResult(out, cfg, recs, metrics, claims)

    figs: list[tuple[str, Path]] = []
    for ref in cfg.references:
        group = [r for r in recs if r.config.reference.kind == ref]
        figs += figure_sets(ref, group, out)
    rows = report.summary_rows(recs, metrics)
    md = outputs.report_markdown(
        title, info, cfg, len(episodes), claims, rows, notes(result) if notes else None, figs
    )
    (out / "report.md").write_text(md)
    outputs.print_summary(rows, claims)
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
              f"the layout assets/foxglove_layout.json):")  # fmt: skip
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
        if r.config.controller.name == HEADLINE:
            return r
    return recs[0]
