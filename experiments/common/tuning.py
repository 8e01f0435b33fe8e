"""Tuning studies: every controller tuned on one declared objective with Optuna, stored in
SQLite, resumable, its trials run batched here or on Dask workers.

The design is *batch of trials*: the driver asks the sampler for ``study.batch`` trials, runs
every episode of all their conditions (each reference and start, over the seeds) as one
:func:`~puma_ismc.episode.run_batch` (one batch group: the gains of every trial side by side as
(B, 1) arrays) or as one Dask task per trial, measures each recording where it ran, then
reports each trial's objective after each condition to the pruner, in the order of the
conditions, and tells the study. A trial the pruner stops after a condition keeps only the
terms of the conditions before it, so the study is the one that running the conditions in turn
(``study.staged = true``: the pruned trials' later conditions are never run) gives, trial for
trial and bit for bit; one ``run_batch`` of all the conditions costs less than the staged runs
even with the episodes of the pruned trials, because the loop's Python between steps is shared
by more episodes. Only the driver touches the storage; workers get episodes and return numbers.

Reproducible: the sampler is made anew for each batch with a seed drawn from (study seed,
trials so far), so a study's trials depend only on its seed and its stored history. The driver
runs the study in memory and writes each batch's trials to the storage once they are all
finished (:class:`TuningStudy`), so the storage never holds a half-run batch: a killed study
resumes with ``--resume`` from its last stored batch, asks the next batch with the same seed,
and has the same trials as one that was never killed; Dask gives the same trials as a local
run. A batch is written by a writer thread while the next one runs, and every batch is stored
before :func:`run_study` returns or raises (Ctrl-C waits for the write). (A hard kill while a
batch is being written, some 10 ms a trial, leaves part of it stored; the resumed study then
goes on from there, with other trials than an unbroken one.)
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import functools
import json
import math
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from experiments.common.cli import CONFIG_DIR
from experiments.common.files import json_safe, write_atomic
from experiments.common.simulation import seeded
from puma_ismc.atomic import write_text
from puma_ismc.claims.no_overshoot import OVERSHOOT_PCT
from puma_ismc.config import EpisodeConfig
from puma_ismc.controllers.registry import range_of, resolve
from puma_ismc.episode import Recording, run_batch
from puma_ismc.exceptions import ConfigError
from puma_ismc.experiment import ExperimentConfig, to_toml
from puma_ismc.metrics import TRANSIENT_END_S, TRANSIENT_S, ZERO_ERROR, largest, overshoot_pct
from puma_ismc.typed import from_dict, load_toml

OPTUNA_MISSING = (
    'the tuning study needs Optuna (PyPI "optuna"): pip install "puma-ismc[tune]" '
    "(CMA-ES also needs cmaes, which the extra installs)"
)
TUNE_CONFIG = CONFIG_DIR / "tune.toml"
#: Where each space's conditions come from: the paper's experiment of that space.
SPACE_CONFIGS = {"joint": CONFIG_DIR / "joint_space.toml", "task": CONFIG_DIR / "task_space.toml"}
#: The constraints of a trial, each feasible at ≤ 0 (:func:`summarize`).
CONSTRAINTS = ("overshoot_pct_over_threshold", "saturated_pct", "diverged_episodes")
#: The user attribute that holds a trial's result: its objective's terms (mean error,
#: chattering, worst overshoot and saturation, diverged episodes), its constraints, whether it
#: is feasible, and how many conditions (stages) it ran before the pruner stopped it.
RESULT_ATTR = "result"
#: The result's keys that :func:`trial_rows` gives each trial's row (and ``trials.csv``).
ROW_KEYS = ("feasible", "error", "chattering_Nm", "overshoot_pct", "saturated_pct", "diverged")
RESULT_KEYS = ("constraints", *ROW_KEYS, "stages_run")
#: Variant name of a tuned controller in the configs a study writes (``tuned_<slug>``).
TUNED_PREFIX = "tuned_"


def require_optuna():
    """The ``optuna`` module, or a ConfigError that says how to install it."""
    try:
        import optuna
    except ImportError as exc:
        raise ConfigError(OPTUNA_MISSING) from exc
    return optuna


# ---------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class StudyConfig:
    """How the study searches."""

    trials: int = field(default=50, metadata={"min": 1})  #: trials of the study in all
    sampler: Literal["tpe", "cmaes"] = "tpe"
    seed: int = field(default=2026, metadata={"min": 0})
    #: trials asked together and run as one batch (the sampler's constant liar covers them)
    batch: int = field(default=16, metadata={"min": 1})
    #: random trials before the sampler models the objective; also the pruner's start
    startup_trials: int = field(default=8, metadata={"min": 0})
    pruner: Literal["median", "none"] = "median"
    #: trial 0 is the paper's gains (the controller's defaults), where they lie in the space
    start_at_paper: bool = True
    #: run a batch's conditions in turn (one ``run_batch`` each, a pruned trial's later
    #: conditions never run) instead of all in one; the same trials and values either way
    staged: bool = False


@dataclass(frozen=True)
class ObjectiveConfig:
    """The objective's weights (the same for every controller; see :data:`OBJECTIVE_TEXT`)."""

    transient_s: float = field(default=TRANSIENT_END_S, metadata={"min": 0.0})  #: s
    error_weight: float = field(default=1.0, metadata={"min": 0.0})  #: per zero-error band
    chattering_weight: float = field(default=1.0, metadata={"min": 0.0})  #: per N·m of RMS Δτ
    overshoot_weight: float = field(default=10.0, metadata={"min": 0.0})  #: per threshold over
    saturation_weight: float = field(default=10.0, metadata={"min": 0.0})  #: per % saturated
    diverged_penalty: float = field(default=1000.0, metadata={"min": 0.0})  #: per episode


OBJECTIVE_TEXT = (
    "J = mean over the episodes (each reference and start of the space, each noise seed) of "
    "error_weight · E + chattering_weight · C + overshoot_weight · max(0, O − O_max)/O_max + "
    "saturation_weight · S, where E = Σ_axes ∫_{t ≥ transient_s} |e| dt / (T − transient_s) / "
    "e_zero (the mean absolute true error after the transient, in units of the space's "
    "zero-error band e_zero: 1 mrad joint, 0.5 mm task), C = the largest over the joints of "
    "the RMS torque change per control step after the transient (N·m; chattering), O = the "
    "largest overshoot over the axes in the first 1.5 s (%, the no_overshoot claim's primary "
    "definition; from-rest episodes only), O_max = that claim's threshold (1 %), S = % of the "
    "control steps after the transient with a saturated joint. An episode that diverges "
    "(stops early) costs diverged_penalty instead. Constraints, reported with each trial "
    "(feasible: every one ≤ 0): O − O_max, S, diverged episodes; the best trial is the "
    "feasible one of least J."
)


class _Table:
    """A free-form TOML table of a tune config (validated where it is used)."""

    def __init__(self, data: dict):
        self.data = data

    @classmethod
    def from_data(cls, data: Any, prefix: str):
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix.rstrip('.')} must be a table, got {data!r}")
        return cls(copy.deepcopy(data))

    def to_data(self) -> dict:
        return copy.deepcopy(self.data)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Table) and self.data == other.data

    def __hash__(self) -> int:  # pragma: no cover - frozen dataclasses need it
        return hash(json.dumps(self.data, sort_keys=True, default=str))


class Conditions(_Table):
    """``[conditions]``: keys of the space's experiment config that each trial's episodes
    change (``seeds = 2``, ``duration = 10.0``, ``load = {time = 5.0}``, …)."""


class SearchSpaces(_Table):
    """``[search_space."<controller>"]``: parameter = [lo, hi] or [lo, hi, "log"|"linear"];
    replaces what the controller declares (for a user's class that declares nothing)."""


@dataclass(frozen=True)
class TuneConfig:
    study: StudyConfig = field(default_factory=StudyConfig)
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    conditions: Conditions = field(default_factory=lambda: Conditions({}))
    search_space: SearchSpaces = field(default_factory=lambda: SearchSpaces({}))


def load_tune(path: Path | None = None, overrides: list[str] | None = None) -> TuneConfig:
    """The tune config (default experiments/configs/tune.toml) with ``--set`` overrides."""
    from puma_ismc.typed import apply_overrides

    data = apply_overrides(load_toml(path or TUNE_CONFIG), overrides or [])
    return from_dict(TuneConfig, data)


def _deep_merge(a: dict, b: Mapping) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, Mapping) and isinstance(
            out.get(k), dict
        ) else copy.deepcopy(v)  # fmt: skip
    return out


# ---------------------------------------------------------------------------------- study


@dataclass(frozen=True)
class Setup:
    """Everything a study of one controller in one space runs: what it searches and on which
    episodes (``stages``: one list per condition, the seeds of one reference and start)."""

    name: str  #: the controller as given
    space: str
    label: str
    slug: str
    space_params: dict[str, tuple[float, float, bool]]  #: parameter → (lo, hi, log)
    defaults: dict[str, Any]  #: the complete parameters at the paper's values (this space)
    experiment: ExperimentConfig  #: the space's experiment with this one controller
    stages: list[list[EpisodeConfig]]

    @property
    def study_name(self) -> str:
        return f"{self.space}-{self.slug}"


def experiment_data(space: str, conditions: Mapping | None = None) -> dict:
    """The space's experiment config (experiments/configs/<space>_space.toml) as data, with
    the study's ``conditions`` merged in."""
    if space not in SPACE_CONFIGS:
        raise ConfigError(f"space = {space!r}: must be joint or task")
    return _deep_merge(load_toml(SPACE_CONFIGS[space]), conditions or {})


def setup(tc: TuneConfig, name: str, space: str) -> Setup:
    """Resolve the controller, its search space (checked against its parameters' bounds) and
    the conditions; ConfigError naming what is wrong."""
    spec = resolve(name)
    if not spec.supports(space):
        raise ConfigError(f"--controller {name}: runs in {'/'.join(spec.entry.spaces)} space only")
    given = tc.search_space.data.get(name, tc.search_space.data.get(name.split("/")[0]))
    if given is not None:
        if not isinstance(given, dict) or not given:
            raise ConfigError(f"search_space.{name} must be a non-empty table")
        sp = {k: range_of(v, f"search_space.{name}.{k}") for k, v in given.items()}
    else:
        sp = spec.search_space(space)
    if not sp:
        raise ConfigError(
            f"controller {name} declares no search space: give its parameters a range with "
            f'--set \'search_space."{name}".Kp=[10.0, 5000.0, "log"]\' (or a class attribute '
            'search_space = {"Kp": (10, 5000, "log")})'
        )
    data = experiment_data(space, tc.conditions.data)
    data["controllers"] = [name]
    cfg = from_dict(ExperimentConfig, data)
    if cfg.episode.duration <= tc.objective.transient_s + 0.1:
        raise ConfigError(
            f"conditions.duration = {cfg.episode.duration:g} s: the objective counts from "
            f"objective.transient_s = {tc.objective.transient_s:g} s on; make it longer"
        )
    eps = cfg.episodes()
    defaults = dict(eps[0].controller.params)
    if spec.entry is None:  # a user's class: its signature's defaults, then what the config gives
        import inspect

        sig = inspect.signature(spec.cls).parameters.values()
        defaults = {
            **{p.name: p.default for p in sig if p.default is not inspect.Parameter.empty},
            **defaults,
        }
    _check_space(spec, space, sp, defaults)
    stages = [seeded(cfg, ep, twin=False) for ep in eps]
    return Setup(name, space, spec.label, spec.slug, sp, defaults, cfg, stages)


def _check_space(spec, space: str, sp: dict, defaults: dict) -> None:
    """Every searched parameter exists, may differ per episode (a gain) and every value of its
    range passes the parameter's own bounds."""
    import dataclasses as dc

    if spec.entry is not None:
        fields = {f.name: f for f in dc.fields(spec.entry.params)}
        for k in sp:
            if k not in fields:
                raise ConfigError(
                    f"search space of {spec.name}: {k} is not one of its parameters "
                    f"({', '.join(fields)})"
                )
            if k in spec.preset:
                raise ConfigError(f"search space of {spec.name}: the variant fixes {k}")
            if not fields[k].metadata.get("gain"):
                raise ConfigError(
                    f"search space of {spec.name}: {k} is not a gain (it is shared by a batch)"
                )
    for lo_hi in ("lo", "hi"):
        trial = {k: v[0] if lo_hi == "lo" else v[1] for k, v in sp.items()}
        given = _fit(spec, defaults) if spec.entry is not None else {}
        spec.params(space, {**given, **trial}, f"search space of {spec.name}")


def _fit(spec, params: dict) -> dict:
    """The parameters a config may give: a variant's preset values left out."""
    return {k: v for k, v in params.items() if k not in spec.preset}


def trial_episodes(stage: list[EpisodeConfig], number: int, params: Mapping) -> list[EpisodeConfig]:
    """The episodes of one condition for trial ``number``: the same episodes with the trial's
    parameters, nothing else changed (the plant, load, noise and seeds are the condition's;
    tuning never changes the plant)."""
    out = []
    for ep in stage:
        c = dataclasses.replace(ep.controller, params={**ep.controller.params, **params})
        t = dataclasses.replace(ep, name=f"t{number:05d}-{ep.name}", controller=c)
        assert dataclasses.replace(t, name=ep.name, controller=ep.controller) == ep
        out.append(t)
    return out


def episode_terms(rec: Recording, oc: ObjectiveConfig) -> dict[str, float]:
    """What the objective takes from one episode (see :data:`OBJECTIVE_TEXT`)."""
    space = rec.config.space
    sel = rec.t >= oc.transient_s
    diverged = rec.status != "ok"
    T = max(rec.config.duration - oc.transient_s, rec.dt)
    if sel.sum() > 1:
        err = float(np.abs(rec.e[sel]).sum() * rec.dt / T / ZERO_ERROR[space])
        dtau = np.diff(rec.tau[sel, :3], axis=0)
        chat = float(np.sqrt((dtau**2).mean(axis=0)).max())
        sat = float(100.0 * rec.saturated[sel].any(axis=1).mean())
    else:
        err = chat = sat = math.nan
    t_load = rec.config.load.time if rec.config.load.enabled else math.inf
    from_rest = len(rec.t) > 0 and float(np.abs(rec.e[0]).max()) > 1e-6
    os_ = largest(overshoot_pct(rec.t, rec.e, min(TRANSIENT_S, t_load))) if from_rest else math.nan
    if diverged or not all(math.isfinite(x) for x in (err, chat, sat)):
        cost = oc.diverged_penalty
    else:
        over = max(0.0, os_ - OVERSHOOT_PCT) / OVERSHOOT_PCT if math.isfinite(os_) else 0.0
        cost = (
            oc.error_weight * err + oc.chattering_weight * chat + oc.overshoot_weight * over
            + oc.saturation_weight * sat
        )  # fmt: skip
    return {"cost": float(cost), "error": err, "chattering_Nm": chat, "overshoot_pct": os_,
            "saturated_pct": sat, "diverged": float(diverged)}  # fmt: skip


def evaluate_chunk(cfgs: list[EpisodeConfig], oc: ObjectiveConfig) -> list[dict[str, float]]:
    """Run episodes as one batch and return their objective terms (a Dask task): each
    recording is measured and dropped in the lane that ran it, as soon as the lane ends."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a user's per-episode controller says so once
        return run_batch(cfgs, nthread=0, measure=functools.partial(episode_terms, oc=oc))


def summarize(terms: list[dict[str, float]]) -> dict[str, Any]:
    """A trial's objective and constraints from its episodes' terms."""

    def worst(k: str) -> float:
        v = largest([t[k] for t in terms])
        return 0.0 if math.isnan(v) else v

    value = float(np.mean([t["cost"] for t in terms]))
    constraints = [worst("overshoot_pct") - OVERSHOOT_PCT if any(
        math.isfinite(t["overshoot_pct"]) for t in terms) else -OVERSHOOT_PCT,
        worst("saturated_pct"), float(sum(t["diverged"] for t in terms))]  # fmt: skip
    return {
        "value": value,
        "error": float(np.nanmean([t["error"] for t in terms])),
        "chattering_Nm": float(np.nanmean([t["chattering_Nm"] for t in terms])),
        "overshoot_pct": worst("overshoot_pct"),
        "saturated_pct": worst("saturated_pct"),
        "diverged": int(sum(t["diverged"] for t in terms)),
        "constraints": constraints,
        "feasible": all(c <= 0 for c in constraints),
        "episodes": len(terms),
    }


class Evaluator:
    """Runs lists of trials' episodes, in this process or on a Dask scheduler."""

    def __init__(self, oc: ObjectiveConfig, scheduler: str = "local"):
        self.oc, self.scheduler, self.client = oc, scheduler, None

    def __enter__(self) -> Evaluator:
        if self.scheduler != "local":
            from puma_ismc.sweep import WORKER_TIMEOUT_S, check_scheduler, dask_client

            check_scheduler(self.scheduler)
            self.client = dask_client(self.scheduler, WORKER_TIMEOUT_S)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()

    def __call__(self, parts: list[list[EpisodeConfig]]) -> list[list[dict[str, float]]]:
        """Each part (one trial's episodes) → its episodes' terms, in order: here every part in
        one ``run_batch``, on Dask one task per part."""
        if self.client is None:
            flat = evaluate_chunk([c for p in parts for c in p], self.oc)
            return _split(flat, [len(p) for p in parts])
        futs = [self.client.submit(evaluate_chunk, p, self.oc, pure=False) for p in parts]
        return self.client.gather(futs)


def declaration(tc: TuneConfig, s: Setup) -> dict:
    """What the study is: written with it, and checked on ``--resume``."""
    return json_safe({
        "controller": s.name, "space": s.space, "label": s.label,
        "objective": OBJECTIVE_TEXT, "weights": dataclasses.asdict(tc.objective),
        "constraints": {"overshoot_pct_max": OVERSHOOT_PCT, "saturated_pct_max": 0.0,
                        "diverged_max": 0},
        "search_space": {k: {"low": lo, "high": hi, "log": lg}
                         for k, (lo, hi, lg) in s.space_params.items()},
        "sampler": tc.study.sampler, "seed": tc.study.seed, "batch": tc.study.batch,
        "startup_trials": tc.study.startup_trials, "pruner": tc.study.pruner,
        "start_at_paper": tc.study.start_at_paper,
        "conditions": [[ep.name for ep in st] for st in s.stages],
        "condition_keys": tc.conditions.data,
        "seeds": sorted({ep.seed for st in s.stages for ep in st}),
        "duration_s": s.experiment.episode.duration,
    })  # fmt: skip


def _sampler(optuna, tc: TuneConfig, n_before: int):
    """The sampler for the batch that follows ``n_before`` trials, seeded from (seed, n)."""
    seed = int(np.random.SeedSequence([tc.study.seed, n_before]).generate_state(1)[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if tc.study.sampler == "cmaes":
            try:
                import cmaes  # noqa: F401
            except ImportError as exc:
                raise ConfigError(OPTUNA_MISSING) from exc
            return optuna.samplers.CmaEsSampler(
                seed=seed, n_startup_trials=tc.study.startup_trials,
                warn_independent_sampling=False,
            )  # fmt: skip
        return optuna.samplers.TPESampler(
            seed=seed, n_startup_trials=tc.study.startup_trials, multivariate=True,
            constant_liar=True,
        )  # fmt: skip


def _pruner(optuna, tc: TuneConfig):
    if tc.study.pruner == "none":
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(n_startup_trials=tc.study.startup_trials)


@dataclass(frozen=True)
class TuningStudy:
    """A study as the driver runs it: ``study`` in memory (what the sampler, the pruner and the
    outputs read) and ``stored``, the same study in its RDB storage, written one finished batch
    at a time (:meth:`save`). Asking, reporting and telling a trial in SQLite costs some twenty
    transactions (≈ 40 ms a trial, as long as the PD+G episodes of a trial take to simulate);
    a finished trial is written in one."""

    study: Any
    stored: Any

    @property
    def study_name(self) -> str:
        return self.stored.study_name

    def finished(self, first: int) -> list:
        """The in-memory trials numbered ``first`` and later, all finished (not deep-copied:
        a finished trial is never changed, and add_trials only reads them)."""
        return [t for t in self.study.get_trials(deepcopy=False) if t.number >= first]

    def save(self, trials: list) -> None:
        """Write finished ``trials`` (:meth:`finished`) to the storage, in order, one
        transaction each."""
        self.stored.add_trials(trials)


def open_study(
    tc: TuneConfig, s: Setup, storage: str, *, resume: bool, study_name: str = ""
) -> TuningStudy:
    """Create the study in ``storage`` (an Optuna RDB URL, e.g. sqlite:///study.db), or load it
    with ``resume``, and its copy in memory (with the stored trials, or the paper's gains
    enqueued first when there are none); ConfigError when it exists without ``resume``, is
    missing with it, was declared otherwise, or holds unfinished trials (a storage this driver
    wrote never does: it writes finished batches only)."""
    optuna = require_optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    name = study_name or s.study_name
    decl = declaration(tc, s)
    try:
        rdb = optuna.storages.RDBStorage(storage)
    except Exception as exc:
        raise ConfigError(f"--storage {storage}: {type(exc).__name__}: {exc}") from exc
    pruner = _pruner(optuna, tc)
    if resume:
        try:
            stored = optuna.load_study(study_name=name, storage=rdb, pruner=pruner)
        except KeyError:
            raise ConfigError(f"--resume: no study {name!r} in {storage}") from None
        declared = stored.user_attrs.get("declaration", {})
        diff = sorted(k for k in decl if declared.get(k) != decl[k])
        if diff:
            raise ConfigError(
                f"--resume: study {name!r} in {storage} was declared otherwise ({', '.join(diff)}"
                f" differ, e.g. {diff[0]} = {declared.get(diff[0])!r}, now {decl[diff[0]]!r})"
            )
    else:
        try:
            stored = optuna.create_study(
                study_name=name, storage=rdb, direction="minimize", pruner=pruner
            )
        except optuna.exceptions.DuplicatedStudyError:
            raise ConfigError(
                f"study {name!r} exists in {storage}; pass --resume to continue it, or choose "
                "another --storage or --study-name"
            ) from None
        stored.set_user_attr("declaration", decl)
    trials = stored.get_trials()
    unfinished = [t.number for t in trials if not t.state.is_finished()]
    if unfinished:
        raise ConfigError(
            f"--resume: study {name!r} in {storage} holds unfinished trials {unfinished} (an "
            "older puma-ismc wrote them); start a new study with another --storage or "
            "--study-name"
        )
    study = optuna.create_study(study_name=name, direction="minimize", pruner=pruner)
    study.set_user_attr("declaration", decl)
    study.add_trials(trials)
    if tc.study.start_at_paper and not trials:
        paper = {k: float(s.defaults[k]) for k in s.space_params if k in s.defaults}
        if len(paper) == len(s.space_params) and all(
            lo <= paper[k] <= hi for k, (lo, hi, _) in s.space_params.items()
        ):
            study.enqueue_trial(paper, user_attrs={"paper": True})
    return TuningStudy(study, stored)


def distributions(optuna, s: Setup) -> dict:
    return {
        k: optuna.distributions.FloatDistribution(lo, hi, log=lg)
        for k, (lo, hi, lg) in s.space_params.items()
    }


def run_study(
    tc: TuneConfig,
    s: Setup,
    ts: TuningStudy,
    evaluate: Evaluator,
    on_batch: Callable[[Any], None] | None = None,
) -> TuningStudy:
    """Run the study until it holds ``tc.study.trials`` finished trials, a batch at a time:
    ask, run, report, prune and tell in memory, then write the batch to the storage in a writer
    thread while the next batch runs. Writing a batch of 16 trials takes ≈ 0.16 s, most of the
    time between two batches, while a core would be idle; much of it is SQLite's, which runs
    without the GIL. Batches are written in order, one at a time, and every batch is stored
    before this returns or raises (Ctrl-C included). ``on_batch(study)`` (the in-memory study)
    after each batch is told."""
    optuna = require_optuna()

    dists = distributions(optuna, s)
    study = ts.study
    with ThreadPoolExecutor(1, thread_name_prefix="puma-ismc-storage") as writer:
        pending = None
        try:
            while True:
                trials = study.get_trials(deepcopy=False)  # all finished: batches end told
                if len(trials) >= tc.study.trials:
                    return ts
                k = min(tc.study.batch, tc.study.trials - len(trials))
                study.sampler = _sampler(optuna, tc, len(trials))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    batch = [study.ask(dists) for _ in range(k)]
                _run_batch(study, s, batch, evaluate, constrain=tc.study.sampler == "tpe",
                           staged=tc.study.staged)  # fmt: skip
                if pending is not None:
                    pending.result()  # the batch before is stored (or its error raised)
                pending = writer.submit(ts.save, ts.finished(batch[0].number))
                if on_batch is not None:
                    on_batch(study)
        finally:  # the last batch told is stored, even when a batch raised
            if pending is not None:
                pending.result()


def _split(terms: list, sizes: list[int]) -> list[list]:
    """``terms`` cut into consecutive pieces of ``sizes``."""
    out, k = [], 0
    for n in sizes:
        out.append(terms[k : k + n])
        k += n
    return out


def _run_batch(
    study, s: Setup, batch: list, evaluate: Evaluator, *, constrain: bool, staged: bool = False
) -> None:
    """Run a batch of asked trials and tell the study. Every condition of every trial runs in
    one ``evaluate`` call, then the pruner judges each trial condition by condition, as if they
    had run in turn; ``staged`` runs them in turn (one call per condition, for the trials left)."""
    from optuna.trial import TrialState

    params = {tr.number: {k: float(v) for k, v in tr.params.items()} for tr in batch}
    terms: dict[int, list[dict]] = {tr.number: [] for tr in batch}
    ran_all: dict[int, list[list[dict]]] = {}
    if not staged:
        got_all = evaluate([
            [e for stage in s.stages for e in trial_episodes(stage, tr.number, params[tr.number])]
            for tr in batch
        ])  # fmt: skip
        sizes = [len(stage) for stage in s.stages]
        ran_all = {tr.number: _split(t, sizes) for tr, t in zip(batch, got_all, strict=True)}
    live = list(batch)
    ran = dict.fromkeys(params, 0)
    pruned: set[int] = set()
    for step, stage in enumerate(s.stages):
        if not live:
            break
        if staged:
            got = evaluate([trial_episodes(stage, tr.number, params[tr.number]) for tr in live])
        else:
            got = [ran_all[tr.number][step] for tr in live]
        nxt = []
        for tr, t in zip(live, got, strict=True):
            terms[tr.number] += t
            ran[tr.number] += 1
            so_far = summarize(terms[tr.number])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                tr.report(so_far["value"], step)
            last = step == len(s.stages) - 1
            if not last and (so_far["diverged"] or tr.should_prune()):
                pruned.add(tr.number)
            elif not last:
                nxt.append(tr)
        live = nxt
    for tr in batch:
        res = {**summarize(terms[tr.number]), "stages_run": ran[tr.number]}
        # one user attribute, RESULT_ATTR, rather than one each: every attribute is a row and
        # two queries of the storage, and the trial's write is most of a batch's storing
        tr.set_user_attr(RESULT_ATTR, json_safe({k: res[k] for k in RESULT_KEYS}))
        for key, c in zip(CONSTRAINTS, res["constraints"], strict=True):
            if constrain:  # TPE models feasibility; CMA-ES sees the penalties in J only
                tr.set_constraint(key, float(c))
        if tr.number in pruned:
            study.tell(tr.number, state=TrialState.PRUNED)
        else:
            study.tell(tr.number, res["value"])


# -------------------------------------------------------------------------------- outputs


def trial_rows(study) -> list[dict]:
    """One row per finished trial: number, state, value, constraints and parameters."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        if not t.state.is_finished():
            continue
        got = t.user_attrs.get(RESULT_ATTR) or t.user_attrs  # (or one attribute each)
        value = t.value if t.value is not None else (
            t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else None
        )  # fmt: skip
        rows.append({
            "trial": t.number, "state": t.state.name.lower(), "value": value,
            **{k: got.get(k) for k in ROW_KEYS},
            "paper": bool(t.user_attrs.get("paper")),
            **{f"param.{k}": v for k, v in t.params.items()},
        })  # fmt: skip
    return rows


def best_row(rows: list[dict]) -> dict | None:
    """The feasible complete trial of least value; else the complete one of least value."""
    done = [r for r in rows if r["state"] == "complete" and r["value"] is not None]
    feas = [r for r in done if r["feasible"]]
    pick = feas or done
    return min(pick, key=lambda r: (r["value"], r["trial"])) if pick else None


def params_of(row: Mapping) -> dict[str, float]:
    return {k.split(".", 1)[1]: v for k, v in row.items() if k.startswith("param.")}


def tuned_config(s: Setup, params: Mapping[str, float]) -> str:
    """best.toml: the space's experiment config with the paper's controller and the tuned one
    side by side (variant ``tuned_<slug>``), which ``--config`` of the space's experiment
    accepts."""
    data = experiment_data(s.space)
    name = TUNED_PREFIX + s.slug
    data.setdefault("variants", {})[name] = {
        "controller": s.name, "label": f"{s.label}, tuned",
        "params": {k: float(v) for k, v in params.items()},
    }  # fmt: skip
    data["controllers"] = [s.name, name]
    cfg = from_dict(ExperimentConfig, data)
    cfg.episodes()  # validates the tuned parameters
    head = (
        f"# {s.label} tuned in {s.space} space by python -m experiments.tune "
        f"(study {s.study_name}).\n# Run: python -m experiments.{s.space}_space --config "
        "best.toml\n"
    )
    return head + to_toml(cfg)


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def top_table(rows: list[dict], n: int = 10) -> list[str]:
    """The Markdown table of the ``n`` best complete trials (feasible first)."""
    done = [r for r in rows if r["state"] == "complete" and r["value"] is not None]
    done.sort(key=lambda r: (not r["feasible"], r["value"], r["trial"]))
    names = sorted({k for r in rows for k in r if k.startswith("param.")})
    head = ["trial", "J", "feasible", "E", "C (N·m)", "overshoot %", "saturated %",
            *[k.split(".", 1)[1] for k in names]]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in done[:n]:
        cells = [f"{r['trial']}{' (paper)' if r['paper'] else ''}", _fmt(r["value"]),
                 _fmt(r["feasible"]), _fmt(r["error"]), _fmt(r["chattering_Nm"]),
                 _fmt(r["overshoot_pct"]), _fmt(r["saturated_pct"]),
                 *[_fmt(r.get(k)) for k in names]]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def figures(study, rows: list[dict], out: Path, title: str) -> list[Path]:
    """history.png (every trial's J, the best so far) and importances.png (PED-ANOVA, which
    needs no scikit-learn); a figure that cannot be made (too few trials) is left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for state, mk, col in (("complete", "o", "tab:blue"), ("pruned", "x", "tab:gray")):
        sel = [r for r in rows if r["state"] == state and r["value"] is not None]
        feas = [r for r in sel if r["feasible"] or state == "pruned"]
        infeas = [r for r in sel if not r["feasible"] and state == "complete"]
        ax.scatter([r["trial"] for r in feas], [r["value"] for r in feas], marker=mk, c=col,
                   s=18, label=state)  # fmt: skip
        if infeas:
            ax.scatter([r["trial"] for r in infeas], [r["value"] for r in infeas], marker="^",
                       c="tab:red", s=18, label="complete, infeasible")  # fmt: skip
    best, xs, ys = math.inf, [], []
    for r in sorted(rows, key=lambda r: r["trial"]):
        if r["state"] == "complete" and r["feasible"] and r["value"] is not None:
            best = min(best, r["value"])
        if math.isfinite(best):
            xs.append(r["trial"])
            ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", c="k", label="best feasible so far")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective J")
    ax.set_title(f"Optimisation history: {title}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    write_atomic(out / "history.png", lambda p: fig.savefig(p, dpi=110, format="png"))
    plt.close(fig)
    made.append(out / "history.png")
    imp = importances(study)
    if imp:
        fig, ax = plt.subplots(figsize=(6, 0.5 + 0.4 * len(imp)))
        names = list(imp)[::-1]
        ax.barh(names, [imp[k] for k in names], color="tab:blue")
        ax.set_xlabel("importance (PED-ANOVA)")
        ax.set_title(f"Parameter importances: {title}", fontsize=9)
        fig.tight_layout()
        write_atomic(out / "importances.png", lambda p: fig.savefig(p, dpi=110, format="png"))
        plt.close(fig)
        made.append(out / "importances.png")
    return made


def importances(study) -> dict[str, float]:
    """Parameter importances (PED-ANOVA over the complete trials); {} when there are too few."""
    optuna = require_optuna()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return dict(optuna.importance.get_param_importances(
                study, evaluator=optuna.importance.PedAnovaImportanceEvaluator()
            ))  # fmt: skip
    except Exception:  # too few complete trials, or one parameter only
        return {}


def write_outputs(tc: TuneConfig, s: Setup, study, out: Path, storage: str, wall_s: float) -> dict:
    """study.json, trials.csv, best.toml, report.md and the figures; returns study.json's data."""
    rows = trial_rows(study)
    best = best_row(rows)
    paper = next((r for r in rows if r["paper"]), None)
    figs = figures(study, rows, out, f"{s.label}, {s.space} space")
    if rows:
        keys = list(dict.fromkeys(k for r in rows for k in r))

        def write_csv(p: Path) -> None:
            with open(p, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, fieldnames=keys)
                w.writeheader()
                w.writerows(rows)

        write_atomic(out / "trials.csv", write_csv)
    doc = {
        "study": s.study_name, "storage": storage, "declaration": declaration(tc, s),
        "paper_params": {k: s.defaults.get(k) for k in s.space_params},
        "paper_trial": paper, "best": best, "best_params": params_of(best) if best else None,
        "variant": TUNED_PREFIX + s.slug, "trials": rows, "importances": importances(study),
        "wall_s": wall_s,
    }  # fmt: skip
    if best:
        write_text(out / "best.toml", tuned_config(s, params_of(best)))
    write_atomic(out / "study.json", lambda p: p.write_text(
        json.dumps(json_safe(doc), indent=1, allow_nan=False), encoding="utf-8"))  # fmt: skip
    write_text(out / "report.md", report(tc, s, doc, rows, figs))
    return doc


def report(tc: TuneConfig, s: Setup, doc: dict, rows: list[dict], figs: list[Path]) -> str:
    d = doc["declaration"]
    n = {st: sum(r["state"] == st for r in rows) for st in ("complete", "pruned")}
    lines = [
        f"# Tuning study: {s.label}, {s.space} space", "",
        f"Study `{s.study_name}` in `{doc['storage']}`: {len(rows)} trials ({n['complete']} "
        f"complete, {n['pruned']} pruned), sampler {d['sampler']}, seed {d['seed']}, batches of "
        f"{d['batch']}, pruner {d['pruner']}; {doc['wall_s']:.1f} s.", "",
        "## Objective", "", OBJECTIVE_TEXT, "",
        "Weights: " + ", ".join(f"{k} = {v:g}" for k, v in d["weights"].items()) + ".", "",
        "Conditions (one pruning step each): " + "; ".join(
            ", ".join(c) for c in d["conditions"]) + f" (seeds {d['seeds']}, "
        f"{d['duration_s']:g} s each).", "",
        "## Search space", "", "| parameter | low | high | scale | paper |",
        "|---|---|---|---|---|",
        *[f"| {k} | {v['low']:g} | {v['high']:g} | {'log' if v['log'] else 'linear'} | "
          f"{_fmt(doc['paper_params'][k])} |" for k, v in d["search_space"].items()],
        "", "## Result", "",
    ]  # fmt: skip
    best, paper = doc["best"], doc["paper_trial"]
    if best:
        lines.append(
            f"Best trial {best['trial']} ({'feasible' if best['feasible'] else 'none feasible'}"
            f"): J = {best['value']:.4g}; " + ", ".join(
                f"{k} = {v:.4g}" for k, v in doc["best_params"].items()) + "."
        )  # fmt: skip
    if paper:
        lines.append(f"The paper's gains (trial {paper['trial']}): J = {_fmt(paper['value'])}, "
                     f"feasible: {_fmt(paper['feasible'])}.")  # fmt: skip
    lines += ["", "Top trials:", "", *top_table(rows), ""]
    if best:
        lines += ["`best.toml` runs the paper's gains beside the tuned ones: "
                  f"`python -m experiments.{s.space}_space --config best.toml`.", ""]  # fmt: skip
    lines += [f"![{p.stem}]({p.name})" for p in figs]
    return "\n".join(lines) + "\n"


def evaluate_params(
    s: Setup, params: Mapping[str, float], oc: ObjectiveConfig, seed_offset: int = 0
) -> list[dict]:
    """Per seed: the summary of ``params`` over every condition, on the seeds of the study
    shifted by ``seed_offset`` (held-out seeds for a comparison)."""
    by_seed: dict[int, list[EpisodeConfig]] = {}
    for stage in s.stages:
        for ep in trial_episodes(stage, 0, params):
            e = dataclasses.replace(ep, seed=ep.seed + seed_offset)
            by_seed.setdefault(ep.seed, []).append(e)
    flat = [e for eps in by_seed.values() for e in eps]
    terms = evaluate_chunk(flat, oc)
    out, k = [], 0
    for eps in by_seed.values():
        out.append(summarize(terms[k : k + len(eps)]))
        k += len(eps)
    return out


def progress_line(study, total: int, t0: float) -> str:
    rows = trial_rows(study)
    best = best_row(rows)
    pr = sum(r["state"] == "pruned" for r in rows)
    b = (f"best J {best['value']:.4g} (trial {best['trial']}"
         f"{'' if best['feasible'] else ', infeasible'}: "
         + ", ".join(f"{k}={v:.4g}" for k, v in params_of(best).items()) + ")"
         if best else "no complete trial yet")  # fmt: skip
    return f"[{len(rows)}/{total} trials, {pr} pruned, {time.perf_counter() - t0:.1f} s] {b}"
