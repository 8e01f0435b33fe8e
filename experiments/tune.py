"""Tune one controller on the study's declared objective, with Optuna.

    python -m experiments.tune --controller NAME [--space joint|task] [--trials N]
        [--sampler tpe|cmaes] [--seed S] [--storage sqlite:///study.db] [--resume]
        [--scheduler tcp://HOST:PORT] [--config tune.toml] [--set KEY=VALUE] [--out DIR]

Each trial runs the paper's conditions of the space (every reference and start, noise, the
step load) over fixed seeds on ``run_batch``; the objective and its constraints are written
with the study (report.md, study.json) and in the README ("Tuned comparison"). The study lives
in SQLite (default ``<run folder>/study.db``): ``--resume`` continues a killed one, with the
same trials as if it had not been killed. Writes best.toml (``--config`` of the space's
experiment runs the paper's gains beside the tuned ones), trials.csv, history.png,
importances.png and report.md with the top trials.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.common.files import make_out, new_run_folder
from experiments.common.study import Run, Study, Tagged, tagged
from experiments.common.tuning import (
    Evaluator,
    Setup,
    TuneConfig,
    load_tune,
    open_study,
    progress_line,
    require_optuna,
    run_study,
    setup,
    write_outputs,
)
from puma_ismc.episode import EpisodeAborted
from puma_ismc.exceptions import ConfigError
from puma_ismc.typed import to_dict

TITLE = __doc__.strip().split("\n")[0]
DESCRIPTION = __doc__  # (inside a class body, __doc__ is the class's own)


@dataclass(frozen=True)
class Tuning:
    """A tuning study: the tune config and what it searches, on which conditions."""

    tc: TuneConfig
    setup: Setup


@dataclass
class _Tuned:
    study: Any  #: the Optuna study (in memory, as stored)
    storage: str
    wall: float  #: s of the trials


class Tune(Study):
    """Trials of Optuna over the controller's search space, each on the space's conditions
    (:mod:`experiments.common.tuning`); study.json, trials.csv, best.toml, figures, report.md."""

    name = "tune"
    title = TITLE
    description = DESCRIPTION
    config_file = "tune.toml"
    set_example = "--set study.batch=4 --set conditions.seeds=3"

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--controller", required=True, metavar="NAME",
                        help="a registered controller (python -m puma_ismc.controllers) or a "
                        "class by import path, module:Class or file.py:Class")  # fmt: skip
        ap.add_argument("--space", choices=("joint", "task"), default="joint")
        ap.add_argument("--trials", type=int, default=None, metavar="N",
                        help="trials of the study in all, those stored included (default: the "
                        "config's study.trials, 50)")  # fmt: skip
        ap.add_argument("--sampler", choices=("tpe", "cmaes"), default=None,
                        help="TPE (default) or CMA-ES")  # fmt: skip
        ap.add_argument("--seed", type=int, default=None, help="the study's seed (default 2026)")
        ap.add_argument(
            "--storage",
            default=None,
            metavar="URL",
            help="Optuna RDB storage URL (default sqlite:///<out>/study.db)",
        )
        ap.add_argument("--study-name", default="", help="default <space>-<controller>")
        ap.add_argument("--resume", action="store_true",
                        help="continue the study stored in --storage (or in --out DIR/study.db): "
                        "its unfinished trials first, then new ones up to --trials")  # fmt: skip
        ap.add_argument("--scheduler", default="local", metavar="tcp://HOST:PORT",
                        help="run the trials on the workers of this Dask scheduler")  # fmt: skip

    def overrides(self, args: argparse.Namespace) -> list[str]:
        over = []
        for key, v in (("trials", args.trials), ("sampler", args.sampler), ("seed", args.seed)):
            if v is not None:
                over.append(f"study.{key}={v!r}" if key == "sampler" else f"study.{key}={v}")
        return over

    def load(self, args: argparse.Namespace) -> Tuning:
        require_optuna()
        over = [*args.overrides, *self.overrides(args)]
        tc = load_tune(args.config, [o.replace("'", '"') for o in over])
        s = setup(tc, args.controller, args.space)
        if args.scheduler != "local":
            from puma_ismc.sweep import check_scheduler

            check_scheduler(args.scheduler)
        return Tuning(tc, s)

    def config_dict(self, cfg: Tuning) -> dict:
        return to_dict(cfg.tc)

    def episodes(self, cfg: Tuning) -> list[Tagged]:
        """The conditions every trial runs (at the paper's parameters here), one group each."""
        return [t for st in cfg.setup.stages for t in tagged(st, group=st[0].name)]

    def check(self, cfg: Tuning, plan: list[Tagged], args: argparse.Namespace) -> None:
        return None

    def out_folder(self, ap, args, cfg: Tuning, plan: list[Tagged]) -> Path:
        if args.resume and args.out is not None and args.out.is_dir():
            return args.out  # the killed run's folder: its files are replaced as they are written
        if args.out is None and args.resume and args.storage is None:
            ap.error("--resume needs the study: --out DIR (its study.db) or --storage URL")
        if args.out is None:
            return new_run_folder(Path.cwd() / "logs" / f"{time.strftime('%Y%m%d-%H%M%S')}-tune-"
                                  f"{cfg.setup.study_name}")  # fmt: skip
        return make_out(ap, args.out, "tune", force=args.force)

    def run(self, cfg: Tuning, plan: list[Tagged], run: Run) -> _Tuned | int:
        tc, s, args, out = cfg.tc, cfg.setup, run.args, run.out
        storage = args.storage or f"sqlite:///{(out / 'study.db').resolve()}"
        try:
            study = open_study(tc, s, storage, resume=args.resume, study_name=args.study_name)
        except ConfigError as exc:
            run.fail(2, str(exc))
        print(f"tuning {s.label} in {s.space} space: study {study.study_name} in {storage}")
        print("  search space: " + ", ".join(
            f"{k} ∈ [{lo:g}, {hi:g}]{' (log)' if lg else ''}" for k, (lo, hi, lg) in
            s.space_params.items()))  # fmt: skip
        print(f"  conditions: {', '.join(st[0].name for st in s.stages)} × {len(s.stages[0])} "
              f"seeds, {s.experiment.episode.duration:g} s; {tc.study.trials} trials, "
              f"{tc.study.sampler}, "
              f"batches of {tc.study.batch}, seed {tc.study.seed}")  # fmt: skip
        print("  objective: see report.md (weights " + ", ".join(
            f"{k}={v:g}" for k, v in vars(tc.objective).items()) + ")", flush=True)  # fmt: skip
        t0 = time.perf_counter()

        def on_batch(st) -> None:
            if not args.no_progress:
                print(progress_line(st, tc.study.trials, t0), flush=True)

        try:
            with Evaluator(tc.objective, args.scheduler) as ev:
                run_study(tc, s, study, ev, on_batch)
        except ConfigError as exc:
            run.fail(2, str(exc))
        except (KeyboardInterrupt, EpisodeAborted):
            print(f"\ninterrupted: the study is in {storage}; continue it with --resume "
                  f"--out {out}", file=sys.stderr)  # fmt: skip
            return 130
        return _Tuned(study.study, storage, time.perf_counter() - t0)

    def write(self, tuned: _Tuned | int, run: Run) -> int:
        if isinstance(tuned, int):  # interrupted: the study stays in its storage
            return tuned
        tc, s, out = run.config.tc, run.config.setup, run.out
        t0 = time.perf_counter() - tuned.wall
        doc = write_outputs(tc, s, tuned.study, out, tuned.storage, tuned.wall)
        if run.args.no_progress:
            print(progress_line(tuned.study, tc.study.trials, t0))
        if doc["best"]:
            paper = doc["paper_trial"]
            print(f"paper's gains: J = {paper['value']:.4g}" if paper and paper["value"] is not None
                  else "paper's gains: not a trial")  # fmt: skip
            print(f"best.toml: python -m experiments.{s.space}_space --config {out / 'best.toml'}")
        print(
            f"wrote {out}: report.md, study.json, trials.csv, best.toml, history.png, "
            "importances.png"
        )
        return 0


STUDY = Tune()
main = STUDY.main


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
