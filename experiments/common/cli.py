"""The command line shared by the paper's experiments, and where a run writes."""

from __future__ import annotations

import argparse
import dataclasses
import math
from datetime import datetime
from pathlib import Path

import numpy as np

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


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
        help="override a config value, e.g. --set controller.ismc.K0=80 --set noise.enabled=false",
    )
    add_controller_option(ap)
    ap.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="noise seeds per claim (default: the config's `seeds`, 10); the first seed's "
        "episodes are written in full",
    )
    ap.add_argument(
        "--out", type=Path, default=None, help="run folder (default ./logs/<time>-<name>/)"
    )
    ap.add_argument(
        "--no-serve", action="store_true", help="write the files and exit (no replay server)"
    )
    ap.add_argument("--no-mcap", action="store_true", help="skip the MCAP logs and replay.html")
    ap.add_argument(
        "--log-encoding",
        choices=("protobuf", "json"),
        default="protobuf",
        help="encoding of the MCAP's numeric /control channel (default protobuf)",
    )
    ap.add_argument(
        "--log-format",
        choices=("foxglove", "ros2"),
        default="foxglove",
        help="foxglove (default), or ros2: a ROS 2 bag (cdr) for ros2 bag play and RViz",
    )
    ap.add_argument(
        "--live",
        action="store_true",
        help="run the headline episode again while streaming it from inside the loop to "
        "Foxglove (WebSocket on 127.0.0.1, ≤ 100 Hz), paced at real time",
    )
    ap.add_argument(
        "--live-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="pace of --live, × real time (default 1)",
    )
    ap.add_argument(
        "--port", type=int, default=None, help="Meshcat port (default 7000 or next free)"
    )
    return ap


def add_controller_option(ap: argparse.ArgumentParser) -> None:
    """``--controller NAME`` (repeatable): controllers added to the config's list."""
    ap.add_argument(
        "--controller",
        dest="controllers",
        action="append",
        default=[],
        metavar="NAME",
        help="add a controller to the config's list: a registered name (python -m "
        "puma_ismc.controllers) or a class by import path, module:Class or file.py:Class; its "
        "parameters come from [controller.params] (--set controller.params.Kp=300); repeatable",
    )


def with_added_controllers(cfg, args: argparse.Namespace):
    """``cfg`` with the controllers of :func:`add_controller_option` appended to its list."""
    if not args.controllers:
        return cfg
    return dataclasses.replace(cfg, controllers=(*cfg.controllers, *args.controllers))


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
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    return x


def default_out(name: str) -> Path:
    """``./logs/<time>-<name>`` in the current folder."""
    return Path.cwd() / "logs" / f"{datetime.now():%Y%m%d-%H%M%S}-{name}"


def make_out(ap: argparse.ArgumentParser, out: Path | None, name: str) -> Path:
    """The run folder (created), or exit 2 with a message naming the problem."""
    out = out if out is not None else default_out(name)
    if out.exists() and not out.is_dir():
        ap.error(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        ap.error(f"--out {out}: cannot create the folder ({exc.strerror})")
    return out
