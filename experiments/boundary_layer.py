"""Does a narrower boundary layer reproduce the paper? The ISMC with sat(s/φ) for several φ.

    python -m experiments.boundary_layer [--phi 5 0.5 0.05 0.005] [--space joint|task] [--out DIR]

The paper's set-up (constant joint reference from q(0) = 0, or the task-space circle; noise on;
10 N·m load at 5 s; the paper's gains) with sgn(s) ≈ sat(s/φ) for each φ, plus the exact sign.
Prints and writes a table of the steady errors, overshoot and torque chattering: the trade-off
between the paper's smoothing (φ = 5) and the exact sign.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from experiments.common import CONFIG_DIR, default_out, json_safe
from puma_ismc.config import ConfigError, load_experiment, resolve_controllers
from puma_ismc.episode import run_batch
from puma_ismc.metrics import ZERO_ERROR, compute, largest
from puma_ismc.report import markdown_table, text_table


def _fmt(v: float) -> str:
    return "n/a" if np.isnan(v) else f"{v:.3g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m experiments.boundary_layer", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--phi", type=float, nargs="+", default=[5.0, 0.5, 0.05, 0.005])
    ap.add_argument("--space", choices=("joint", "task"), default="joint")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    bad = [p for p in args.phi if not np.isfinite(p) or p <= 0]
    if bad:
        ap.error(f"--phi values must be finite and > 0, got {bad}")
    name = "joint_space" if args.space == "joint" else "task_space"
    try:
        exp = load_experiment(CONFIG_DIR / f"{name}.toml")
        base = exp.episodes()[0]
        (_, sat, _), (_, sign, _) = resolve_controllers(
            ("ismc/sat", "ismc/sign"), exp.controller, exp.space
        )
    except ConfigError as exc:  # pragma: no cover - the shipped configs are tested
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    cfgs = [
        dataclasses.replace(
            base,
            name=f"phi-{phi:g}",
            controller=dataclasses.replace(sat, params={**sat.params, "phi": phi}),
        )
        for phi in args.phi
    ]
    cfgs.append(dataclasses.replace(base, name="sign", controller=sign))
    recs = run_batch(cfgs)
    scale, unit = 1e3, ("mm" if args.space == "task" else "mrad")
    header = [
        "switching",
        "|e| before load",
        "|e| at end",
        "overshoot %",
        "chatter (N·m)",
        "zero error?",
    ]
    rows, data = [], {}
    for rec in recs:
        m = compute(rec)
        pre, post = m["steady_pre_load"], m["steady_post_load"]
        ok = pre <= ZERO_ERROR[args.space] and post <= ZERO_ERROR[args.space]
        rows.append([
            "sgn(s)" if rec.name == "sign" else f"sat(s/{rec.config.controller.params['phi']:g})",
            f"{pre * scale:.3g} {unit}", f"{post * scale:.3g} {unit}",
            _fmt(largest(m["overshoot_pct"])), f"{m['chattering']['rms_dtau']:.3g}",
            "yes" if ok else "no",
        ])  # fmt: skip
        data[rec.name] = m
    out = args.out if args.out is not None else default_out("boundary_layer")
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(json_safe(data), indent=2))
    (out / "report.md").write_text(
        f"# ISMC boundary layer, {args.space} space\n\n{__doc__.split(chr(10))[0]}\n\n"
        f"'Zero error': both below {ZERO_ERROR[args.space] * scale:g} {unit}.\n\n"
        + markdown_table(header, rows)
        + "\n"
    )
    print(text_table(header, rows))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
