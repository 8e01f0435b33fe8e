"""The robustness matrix: every claim of the paper under each non-ideality of a real PUMA 560.

    python -m experiments.robustness_matrix [--full] [--config FILE] [--set KEY=VALUE]
        [--scheduler tcp://HOST:PORT] [--resume DIR] [--out DIR] [--yes] [--no-progress]

A *condition* is one space's experiment (``experiments/configs/joint_space.toml`` or
``task_space.toml``, with the controllers, seeds and duration of
``experiments/configs/robustness_matrix.toml``) on one plant: the ideal plant (the paper's
conditions: noise and the step load), each registered non-ideality alone at each magnitude of
its sweep (``puma_ismc.nonidealities``: the study iterates over the registry, it keeps no list of
its own; a sweep's first value, no effect, is the ideal plant), and the ``realistic`` preset.
Each condition runs its claims as the space's experiment does (the seeds, the Monte-Carlo
robustness draws, the K2 and α sweeps, the model-free probe: the helpers of
:mod:`experiments.common.simulation`, see :func:`simulate_group`) and is judged by the same
code (:func:`~experiments.common.simulation.claim_rows`), so each cell of the matrix has the
claims' own verdict fields. The magnitudes of one effect run together: each controller's
episodes over them share ``run_batch`` calls.

Writes ``matrix.csv`` and ``matrix.json`` (claim × reference × non-ideality × magnitude ×
controller), ``heatmap-<controller>.png`` (one per controller, a panel per space) and
``report.md``: which claims survive which effect, and at what magnitude each breaks (the first
magnitude of the sweep at which a claim that holds on the ideal plant turns to ``fails`` or
``depends``; a ``depends`` cell keeps the definitions under which it holds and fails).

Each condition's rows are stored in ``conditions/<key>.json`` as its group finishes
(atomically, with the fingerprint of its resolved config and a checksum); ``--resume DIR`` runs
only the conditions not stored there (a damaged file is run again; a folder of another
configuration is refused). ``--scheduler tcp://HOST:PORT`` sends one task per group (an
effect's magnitudes, the ideal plant, the preset) to a Dask scheduler; the results do not
depend on where a group ran.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.common import budget
from experiments.common.cli import CONFIG_DIR
from experiments.common.files import fingerprint, json_safe, write_atomic, write_csv, write_json
from experiments.common.study import Run, Study, Tagged
from puma_ismc.exceptions import ConfigError
from puma_ismc.experiment import ExperimentConfig, load_experiment
from puma_ismc.report import SYMBOL, markdown_table, show
from puma_ismc.sweep import SchedulerError, check_scheduler
from puma_ismc.typed import parse_override, to_dict

NAME = "robustness_matrix"
TITLE = __doc__.split("\n")[0]
#: The verdicts that end a claim's survival of an effect (the issue's "breaks"): it held on the
#: ideal plant and now fails, or holds only under some of its definitions.
BREAKING = ("fails", "depends")
#: Overrides of --full: both spaces, every controller, the space configs' seeds, the fig. 9
#: group, every magnitude of every sweep.
FULL = [
    "spaces=['joint', 'task']",
    "every_controller=true",
    "seeds=10",
    "sweep_seeds=2",
    "main_groups=false",
    "max_magnitudes=0",
]


# ------------------------------------------------------------------------------ configuration


@dataclass(frozen=True)
class Magnitudes:
    """``[magnitudes]``: per non-ideality, the magnitudes to run instead of its sweep."""

    tables: dict = field(default_factory=dict)

    @classmethod
    def from_data(cls, data: Any, prefix: str) -> Magnitudes:
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix.rstrip('.')} must be a table, got {data!r}")
        names = [e.name for e in effects()]
        out = {}
        for key, values in data.items():
            if key not in names:
                raise ConfigError(
                    f"{prefix}{key}: no such non-ideality; registered: {', '.join(names)}"
                )
            ok = isinstance(values, list) and values and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in values
            )  # fmt: skip
            if not ok:
                raise ConfigError(
                    f"{prefix}{key} = {values!r}: must be a non-empty list of finite numbers"
                )
            out[key] = list(values)  # as given: an integer magnitude (delay steps) stays one
        return cls(out)

    def to_data(self) -> dict:
        return {k: list(v) for k, v in self.tables.items()}


@dataclass(frozen=True)
class EffectNames:
    """``effects``: the registered non-idealities to run (empty: every one)."""

    names: tuple[str, ...] = ()

    @classmethod
    def from_data(cls, data: Any, prefix: str) -> EffectNames:
        key = prefix.rstrip(".")
        names = [e.name for e in effects()]
        if not isinstance(data, list) or not all(isinstance(s, str) for s in data):
            raise ConfigError(f"{key} = {data!r}: must be a list of names of: {', '.join(names)}")
        bad = [s for s in data if s not in names]
        if bad:
            raise ConfigError(f"{key}: no non-ideality {bad[0]!r}; registered: {', '.join(names)}")
        if len(set(data)) != len(data):
            raise ConfigError(f"{key} = {data!r}: a name appears twice")
        return cls(tuple(data))

    def to_data(self) -> list[str]:
        return list(self.names)


@dataclass(frozen=True)
class Overrides:
    """``overrides``: --set strings applied to every condition's experiment config."""

    items: tuple[str, ...] = ()

    @classmethod
    def from_data(cls, data: Any, prefix: str) -> Overrides:
        key = prefix.rstrip(".")
        if not isinstance(data, list) or not all(isinstance(s, str) for s in data):
            raise ConfigError(f"{key} = {data!r}: must be a list of KEY=VALUE strings")
        for s in data:
            parse_override(s)  # KEY=VALUE, else a ConfigError naming it
        return cls(tuple(data))

    def to_data(self) -> list[str]:
        return list(self.items)


#: Most episodes in one ``run_batch`` call. Each controller's episodes share a batch when they fit
#: (:func:`pack`): the default study's friction sweep has 18 PD+G episodes and 90 of each ISMC,
#: so 128 gives two batches whose ISMC groups run as two lanes each. A batch's recordings are
#: held until it returns: about 4 MB an episode of 10 s, 0.5 GB for 128.
BATCH_SIZE = 128


@dataclass(frozen=True)
class MatrixConfig:
    """The study (``experiments/configs/robustness_matrix.toml``; each key documented there)."""

    spaces: tuple[str, ...] = field(default=("joint",), metadata={"items": ("joint", "task")})
    controllers: tuple[str, ...] = field(
        default=("pd_gravity", "ismc/sat", "ismc/sign"), metadata={"strings": True}
    )
    every_controller: bool = False
    seed: int = field(default=2026, metadata={"min": 0})
    seeds: int = field(default=3, metadata={"min": 1})
    duration: float = field(default=10.0, metadata={"gt": 0.0, "max": 600.0})
    robustness_draws: int = field(default=80, metadata={"min": 0})
    sweep_seeds: int = field(default=1, metadata={"min": 0})
    main_groups: bool = True
    preset: str = "realistic"
    effects: EffectNames = field(default_factory=EffectNames)
    max_magnitudes: int = field(default=0, metadata={"min": 0})
    batch_size: int = field(default=BATCH_SIZE, metadata={"min": 1})
    magnitudes: Magnitudes = field(default_factory=Magnitudes)
    overrides: Overrides = field(default_factory=Overrides)


# ------------------------------------------------------------------------------------ effects


@dataclass(frozen=True)
class Effect:
    """One non-ideality as the matrix sweeps it: its registry entry's name, label, unit, the
    magnitudes of its sweep (the first is the ideal value, no effect; then mild to strong) and
    its source."""

    name: str
    label: str
    unit: str
    sweep: tuple[float, ...]  #: as the registry gives them (an integer stays one)
    source: str = ""


def effects() -> list[Effect]:
    """Every registered non-ideality (``puma_ismc.nonidealities.entries``), in its order."""
    from puma_ismc import nonidealities

    return [
        Effect(e.name, e.label, e.unit, tuple(e.sweep), e.source) for e in nonidealities.entries()
    ]


def effect_overrides(name: str, magnitude: float) -> list[str]:
    """The --set strings that put non-ideality ``name`` at ``magnitude`` on the plant."""
    from puma_ismc import nonidealities

    return list(nonidealities.overrides(name, magnitude))


def preset_overrides(name: str) -> list[str]:
    """The --set strings of a preset (``realistic``: the real PUMA 560's effects together)."""
    from puma_ismc import nonidealities

    return list(nonidealities.preset_overrides(name))


def selected(cfg: MatrixConfig, registry: Sequence[Effect]) -> list[Effect]:
    """The effects of ``registry`` that ``cfg.effects`` names (every one if it names none)."""
    return [e for e in registry if not cfg.effects.names or e.name in cfg.effects.names]


def magnitudes(cfg: MatrixConfig, e: Effect) -> list[float]:
    """The magnitudes of ``e`` that the study runs: ``[magnitudes]`` if given, else its sweep
    but the first value (the ideal plant, which the study runs once for every effect), the
    last ``max_magnitudes`` of it (the strongest) when that is > 0."""
    if e.name in cfg.magnitudes.tables:
        return list(cfg.magnitudes.tables[e.name])
    sweep = list(e.sweep[1:])
    return sweep[-cfg.max_magnitudes :] if cfg.max_magnitudes else sweep


# --------------------------------------------------------------------------------- conditions


@dataclass(frozen=True)
class Condition:
    """One plant of one space: ``effect`` is ``ideal``, a non-ideality's name or ``preset``."""

    key: str  #: names its file: ``<space>-<effect>[-<k>]``
    space: str
    effect: str
    magnitude: float | None  #: in the effect's unit; None for the ideal plant and the preset
    config: ExperimentConfig
    fingerprint: str  #: of the resolved config

    @property
    def column(self) -> str:
        """Its column in the tables and heat maps."""
        if self.magnitude is None:
            return self.effect
        return f"{self.effect} {self.magnitude:g}"


IDEAL, PRESET = "ideal", "preset"


def space_config(cfg: MatrixConfig, space: str, sets: Sequence[str]) -> ExperimentConfig:
    """The space's experiment config with the study's settings and ``sets`` applied."""
    base = [
        f"seed={cfg.seed}", f"seeds={cfg.seeds}", f"duration={cfg.duration!r}",
        f"robustness_draws={cfg.robustness_draws}", f"sweep_seeds={cfg.sweep_seeds}",
        "long_run_s=0.0",  # the readings' convergence runs make no claim
        "noise_off_twins=false",  # the twins explain chattering; no claim reads them
    ]  # fmt: skip
    if not cfg.every_controller:
        base.append(f"controllers={list(cfg.controllers)!r}")
    if cfg.main_groups:
        base.append("load_at_start=[]")
    return load_experiment(CONFIG_DIR / f"{space}_space.toml", [*base, *cfg.overrides.items, *sets])


def plan(cfg: MatrixConfig, registry: Sequence[Effect] | None = None) -> list[Condition]:
    """Every condition of the study, each space's ideal plant first, then each effect at each
    of its magnitudes, then the preset; raises ConfigError (naming the condition) for a
    config that does not validate. A condition whose resolved config equals the ideal plant's
    (an effect at its zero) keeps its place with the ideal's fingerprint, and is run once."""
    registry = selected(cfg, effects() if registry is None else registry)
    out: list[Condition] = []
    for space in cfg.spaces:
        todo: list[tuple[str, str, float | None, list[str]]] = [(f"{space}-{IDEAL}", IDEAL,
                                                                 None, [])]  # fmt: skip
        for e in registry:
            for k, m in enumerate(magnitudes(cfg, e)):
                todo.append((f"{space}-{e.name}-{k}", e.name, m, effect_overrides(e.name, m)))
        if cfg.preset:
            todo.append((f"{space}-{PRESET}", PRESET, None, preset_overrides(cfg.preset)))
        for key, effect, m, sets in todo:
            try:
                c = space_config(cfg, space, sets)
                c.episodes()  # resolves every controller (the study frame validates each episode)
            except ConfigError as exc:
                raise ConfigError(f"condition {key} ({' '.join(sets) or 'ideal'}): {exc}") from None
            out.append(Condition(key, space, effect, m, c, fingerprint(c)))
    return out


# ------------------------------------------------------------------------ running the conditions


def _subject(ep) -> bool:
    from puma_ismc.episode.plan import controller_spec

    return controller_spec(ep)[0].role == "subject"


def pack(units: Sequence[tuple], key: Callable[[tuple], Any], batch_size: int) -> list[list]:
    """Consecutive ``units`` (each ``(..., runs)``, sorted by ``key``, the controller) cut into
    batches of at most ``batch_size`` runs, where a controller's units start a new batch unless
    all of them fit in the one open: a controller split over two batches runs as two smaller
    loops, and one of fewer than ``2 × LANE_MIN_EPISODES`` episodes runs as one lane whose
    Python the other core waits for (:mod:`puma_ismc.episode.runner`). A unit is never cut."""
    left: dict[Any, int] = {}  # runs of each controller not yet placed
    for u in units:
        left[key(u)] = left.get(key(u), 0) + len(u[-1])
    out: list[list] = []
    batch: list = []
    size = 0
    for u in units:
        k, n = key(u), len(u[-1])
        starts = not batch or key(batch[-1]) != k
        if batch and (size + n > batch_size or (starts and size + left[k] > batch_size)):
            out.append(batch)
            batch, size = [], 0
        batch.append(u)
        size += n
        left[k] -= n
    if batch:
        out.append(batch)
    return out


def simulate_group(
    configs: Sequence[ExperimentConfig],
    batch_size: int = BATCH_SIZE,
    progress: Callable[[int, int], None] | None = None,
    run_batch: Callable[..., list] | None = None,
) -> list:
    """The simulation phase of each config, as :func:`experiments.common.simulation.simulate`
    runs it for one (the seeds, the Monte-Carlo robustness draws of the subjects of the first
    group, 24 then up to ``robustness_draws`` while undecided, the K2 and α sweeps, the
    model-free probe; no noise-off twins or long runs, which make no claim), with the episodes
    of every config run together: each controller's seeds and draws over the conditions in
    ``run_batch`` calls of up to ``batch_size`` episodes (an episode's seeds stay together, and a
    controller's episodes where they fit: :func:`pack`), so that the magnitudes of one effect
    share batches. Each recording is measured as its batch
    returns and dropped, but the first seed's. Returns one ``SimulationResult`` per config;
    ``progress(done, total)`` after each batch (episodes of the first stage and the second).
    ``run_batch(configs, tags)`` runs each batch (default
    :func:`experiments.common.batches.run_kept`; the benchmark's ``matrix/floor`` passes one
    that times it)."""
    from experiments.common import simulation as sim_
    from experiments.common.batches import run_kept
    from experiments.common.study import Tagged
    from puma_ismc.claims.model_free import model_calls
    from puma_ismc.episode.plan import context, controller_spec

    plans = [sim_.plan(c) for c in configs]
    out = [sim_.SimulationResult([]) for _ in configs]
    results: list[dict] = [{} for _ in configs]
    # units: (condition, kind, base episode, its runs as Tagged); a unit's runs share a
    # batch; units are sorted by controller so that each batch holds few controllers
    units: list[tuple[int, str, Any, list]] = []
    for k, (cfg, pl) in enumerate(zip(configs, plans, strict=True)):
        first = pl[0].tag.group
        stage = min(sim_.FIRST_DRAWS, cfg.robustness_draws)
        for t in pl:
            runs = [Tagged(c, g) for c, g in zip(sim_.seeded(cfg, t.config, twin=False),
                                                 sim_.seeded_tags(cfg, t, twin=False),
                                                 strict=True)]  # fmt: skip
            units.append((k, "seeds", t, runs))
            if stage and t.tag.group == first and _subject(t.config):
                out[k].robustness[t.config.name] = []
                units += [(k, "draw", t, [d]) for d in sim_._draws(cfg, t, 0, stage)]

    def ctrl_key(u: tuple) -> tuple:
        return (u[2].config.controller.name, u[2].config.controller.label)

    order = {key: i for i, key in enumerate(dict.fromkeys(ctrl_key(u) for u in units))}
    done = 0

    def run(units: list[tuple]) -> None:
        nonlocal done
        units = sorted(units, key=lambda u: (order[ctrl_key(u)], u[0]))
        total = done + sum(len(u[3]) for u in units)
        for batch in pack(units, ctrl_key, batch_size):
            size = sum(len(b[3]) for b in batch)
            # names need only be unique within a batch: the conditions' share them
            cfgs = [dataclasses.replace(r.config, name=f"{r.config.name}~c{b[0]}")
                    for b in batch for r in b[3]]  # fmt: skip
            recs = (run_batch or run_kept)(cfgs, [r.tag for b in batch for r in b[3]])
            recs.reverse()
            for k, kind, t, part in batch:
                mine = [recs.pop() for _ in part]
                if kind == "seeds":
                    results[k][t.config.name] = sim_._result(configs[k], t, mine)
                else:
                    out[k].robustness[t.config.name].append(sim_._draw_values(mine[0], t.tag.start))
            done += size
            if progress is not None:
                progress(done, total)

    run(units)
    more = []
    for k, cfg in enumerate(configs):
        stage = min(sim_.FIRST_DRAWS, cfg.robustness_draws)
        for t in plans[k]:
            vals = out[k].robustness.get(t.config.name)
            if vals is not None and not sim_._decided(vals) and cfg.robustness_draws > stage:
                more += [(k, "draw", t, [d])
                         for d in sim_._draws(cfg, t, stage, cfg.robustness_draws)]  # fmt: skip
    run(more)
    probes: dict[tuple, float] = {}  # the probe is of the controller: once per group
    for k, cfg in enumerate(configs):
        out[k].episodes = [results[k][t.config.name] for t in plans[k]]
        first = plans[k][0].tag.group
        for r in out[k].episodes:
            if r.tag.group != first or r.role != "subject":
                continue
            out[k].sweeps.update(sim_._sweeps(cfg, r))
            spec, params = controller_spec(r.config)
            key = (r.config.controller.name, r.config.controller.label, r.config.space)
            if key not in probes:
                probes[key] = model_calls(
                    lambda c=r.config, s=spec, p=params: s.build(p, context(c)), r.config.space
                )
            out[k].model_calls[r.config.name] = probes[key]
    return out


def run_group(configs: Sequence[ExperimentConfig], batch_size: int = BATCH_SIZE) -> list[dict]:
    """Every claim of a group of conditions (a Dask task): :func:`simulate_group`, then each
    condition's claim rows (:func:`experiments.common.simulation.claim_rows`, the experiments'
    own) as JSON data, with the runs it took; the group's wall time (s) is shared out over its
    conditions by their runs."""
    from experiments.common.simulation import claim_rows
    from puma_ismc import claims
    from puma_ismc.sweep import _release_memory

    t0 = time.perf_counter()
    sims = simulate_group(configs, batch_size)
    res = []
    for sim in sims:
        rows = [json_safe(r.as_json()) for r in claim_rows(sim)]
        runs = sum(len(r.metrics) for r in sim.episodes) + sum(map(len, sim.robustness.values()))
        for (cid, name), seeds in sim.sweeps.items():  # each seed ran the claim's whole grid
            c = claims.get(cid)
            r = next(r for r in sim.episodes if r.config.name == name)
            value = r.config.controller.params[getattr(r.facts, c.sweep_fact)]
            runs += len(c.grid(float(value))) * len(seeds)
        res.append({"rows": rows, "runs": runs})
    del sims
    _release_memory()
    wall = time.perf_counter() - t0
    total = max(1, sum(r["runs"] for r in res))
    for r in res:
        r["seconds"] = wall * r["runs"] / total
    return res


def _stored(out: Path, c: Condition) -> Path:
    return out / "conditions" / f"{c.key}.json"


def store(out: Path, c: Condition, result: dict) -> Path:
    """Write one condition's result atomically, with its fingerprint and a checksum."""
    doc = {"key": c.key, "fingerprint": c.fingerprint, **result}
    doc["check"] = _check(doc)
    path = _stored(out, c)
    path.parent.mkdir(exist_ok=True)
    return write_atomic(path, lambda p: p.write_text(json.dumps(json_safe(doc), indent=1)))


def _check(doc: dict) -> str:
    body = {k: v for k, v in doc.items() if k != "check"}
    return hashlib.sha256(json.dumps(json_safe(body), sort_keys=True).encode()).hexdigest()[:16]


def load_stored(out: Path, conditions: Sequence[Condition]) -> tuple[dict[str, dict], int]:
    """The stored results of ``conditions`` in ``out`` (key → result) and how many files were
    damaged (they are run again). A file whose fingerprint is not its planned condition's came
    from another configuration: ConfigError."""
    done, damaged = {}, 0
    for c in conditions:
        path = _stored(out, c)
        if not path.exists():
            continue
        try:
            doc = json.loads(path.read_text())
            ok = isinstance(doc, dict) and doc.get("check") == _check(doc)
        except (ValueError, OSError):
            ok = False
        if not ok:
            damaged += 1
            continue
        if doc.get("fingerprint") != c.fingerprint:
            raise ConfigError(
                f"--resume {out}: {path.name} came from another configuration (its fingerprint "
                "differs); resume with the options of that run, or start a new one"
            )
        done[c.key] = doc
    return done, damaged


def groups(todo: Sequence[Condition]) -> list[list[Condition]]:
    """The conditions that run together: the magnitudes of one effect in one space (their
    episodes share batches), the ideal plant and the preset alone."""
    out: dict[tuple[str, str], list[Condition]] = {}
    for c in todo:
        out.setdefault((c.space, c.effect), []).append(c)
    return list(out.values())


def run_all(
    todo: Sequence[Condition],
    scheduler: str,
    on_done: Callable[[Condition, dict], None],
    batch_size: int = BATCH_SIZE,
) -> None:
    """Run each group of conditions (:func:`groups`) here, one after another (on ``run_batch``
    over every core), or one Dask task a group on ``scheduler``; ``on_done(condition,
    result)`` for each condition of a group as the group finishes."""
    parts = groups(todo)
    if not parts:
        return
    if scheduler == "local":
        for part in parts:
            for c, res in zip(part, run_group([c.config for c in part], batch_size), strict=True):
                on_done(c, res)
        return
    from puma_ismc.sweep import WORKER_TIMEOUT_S, dask_client

    with dask_client(scheduler, WORKER_TIMEOUT_S) as client:
        from dask.distributed import as_completed

        futures = {
            client.submit(run_group, [c.config for c in part], batch_size, pure=False): part
            for part in parts
        }
        for fut in as_completed(futures):
            for c, res in zip(futures[fut], fut.result(), strict=True):
                on_done(c, res)


# ------------------------------------------------------------------------------------- analyse


@dataclass(frozen=True)
class Break:
    """Where a claim of one controller and reference stops surviving one effect.

    ``status``: ``breaks``: it held on the ideal plant and turns to ``verdict`` at magnitude
    ``at``, the first of the sweep where it fails or depends (or, for a claim that depends on
    its definition on the ideal plant, the first where it fails under every one: the
    definitions under which it held no longer hold); ``survives``: it never does so at the
    magnitudes run (it may turn marginal, an interval straddling its threshold, or undefined);
    ``not held``: it neither holds nor depends on the ideal plant (``ideal`` says what it is
    there), so nothing can break."""

    status: str
    ideal: str
    at: float | None = None
    verdict: str | None = None
    #: the first magnitude, before any break, where the verdict was marginal
    marginal_at: float | None = None


def breaks_at(ideal: str, points: Sequence[tuple[float, str]]) -> Break:
    """The :class:`Break` of a claim whose verdict is ``ideal`` on the ideal plant and
    ``points`` = [(magnitude, verdict), …] along the sweep, mild to strong."""
    if ideal not in ("holds", "depends"):
        return Break("not held", ideal)
    ends = BREAKING if ideal == "holds" else ("fails",)
    marginal = None
    for m, v in points:
        if v in ends:
            return Break("breaks", ideal, m, v, marginal)
        if v == "marginal" and marginal is None:
            marginal = m
    return Break("survives", ideal, marginal_at=marginal)


def _definitions(row: dict) -> str:
    """A depends cell's definitions: under which it holds and fails."""
    parts = [f"{v} under {', '.join(row[k])}" for v, k in
             (("holds", "holds_under"), ("fails", "fails_under")) if row.get(k)]  # fmt: skip
    return "; ".join(parts)


def table(conditions: Sequence[Condition], results: dict[str, dict],
          registry: Sequence[Effect]) -> list[dict]:  # fmt: skip
    """The matrix as flat rows: each claim row of each condition with the condition's space,
    effect, magnitude and unit in front (``matrix.json``; ``matrix.csv`` flattens it)."""
    units = {e.name: e.unit for e in registry}
    out = []
    for c in conditions:
        for r in results[c.fingerprint]["rows"]:
            out.append({
                "space": c.space, "condition": c.column, "effect": c.effect,
                "magnitude": c.magnitude, "magnitude_unit": units.get(c.effect, ""), **r,
            })  # fmt: skip
    return out


def cell_key(r: dict) -> tuple[str, str, str, str]:
    """A claim's identity across conditions: (space, controller, claim, reference)."""
    return (r["space"], r["controller"], r["id"], r["reference"])


def breaks(rows: Sequence[dict], registry: Sequence[Effect]) -> dict[tuple, dict[str, Break]]:
    """Per claim (:func:`cell_key`, not the preconditions) and effect, its :class:`Break`."""
    by: dict[tuple, dict[str, list[dict]]] = {}
    for r in rows:
        if not r["precondition"]:
            by.setdefault(cell_key(r), {}).setdefault(r["effect"], []).append(r)
    out: dict[tuple, dict[str, Break]] = {}
    for key, per in by.items():
        ideal = per.get(IDEAL, [{"verdict": "n/a"}])[0]["verdict"]
        out[key] = {
            e.name: breaks_at(ideal, [(r["magnitude"], r["verdict"]) for r in per[e.name]])
            for e in registry
            if e.name in per
        }
    return out


# --------------------------------------------------------------------------------------- write


MATRIX_COLUMNS = [
    "space", "condition", "effect", "magnitude", "magnitude_unit", "controller", "id",
    "reference", "verdict", "primary_verdict", "mean", "ci95_lo", "ci95_hi", "threshold", "unit",
    "seeds", "holds_under", "fails_under", "precondition", "episode",
]  # fmt: skip


def write_matrix_csv(path: Path, rows: Sequence[dict]) -> Path:
    """The matrix's cells as ``matrix.csv``: the interval as two columns, the definitions
    joined by ";"."""
    return write_csv(path, [
        {**{k: r.get(k) for k in MATRIX_COLUMNS}, "ci95_lo": r["ci95"][0],
         "ci95_hi": r["ci95"][1], "holds_under": ";".join(r["holds_under"]),
         "fails_under": ";".join(r["fails_under"])}
        for r in rows
    ], MATRIX_COLUMNS)  # fmt: skip


#: A verdict's colour in the heat maps.
COLOURS = {"holds": "#4caf50", "fails": "#e53935", "depends": "#fb8c00", "marginal": "#fdd835",
           "n/a": "#bdbdbd"}  # fmt: skip


def heatmaps(rows: Sequence[dict], columns: dict[str, list[str]], out: Path) -> list[Path]:
    """One figure per controller: a panel per space, claims (and references) down, conditions
    across, each cell coloured by its verdict and marked with its symbol."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb
    from matplotlib.patches import Patch

    paths = []
    for ctrl in dict.fromkeys(r["controller"] for r in rows):
        spaces = [s for s in columns if any(r["space"] == s and r["controller"] == ctrl
                                            for r in rows)]  # fmt: skip
        panels = []
        for s in spaces:
            sel = [r for r in rows if r["space"] == s and r["controller"] == ctrl
                   and not r["precondition"]]  # fmt: skip
            claims = list(dict.fromkeys((r["id"], r["reference"]) for r in sel))
            cell = {(r["id"], r["reference"], r["condition"]): r["verdict"] for r in sel}
            panels.append((s, claims, columns[s], cell))
        height = sum(max(2.0, 0.32 * len(p[1]) + 1.6) for p in panels)
        width = max(6.0, 0.42 * max(len(p[2]) for p in panels) + 4.0)
        fig, axes = plt.subplots(len(panels), 1, figsize=(width, height), squeeze=False)
        for ax, (s, claims, cols, cell) in zip(axes[:, 0], panels, strict=True):
            img = [[to_rgb(COLOURS.get(cell.get((cid, ref, col), "n/a"), "#ffffff"))
                    if (cid, ref, col) in cell else (1.0, 1.0, 1.0) for col in cols]
                   for cid, ref in claims]  # fmt: skip
            ax.imshow(img, aspect="auto", interpolation="nearest")
            for i, (cid, ref) in enumerate(claims):
                for j, col in enumerate(cols):
                    v = cell.get((cid, ref, col))
                    if v is not None:
                        ax.text(j, i, SYMBOL[v], ha="center", va="center", fontsize=8)
            ax.set_yticks(range(len(claims)), [f"{cid} ({ref})" for cid, ref in claims],
                          fontsize=7)  # fmt: skip
            ax.set_xticks(range(len(cols)), cols, rotation=60, ha="right", fontsize=7)
            ax.set_title(f"{ctrl}: {s} space", fontsize=9)
        fig.legend(handles=[Patch(color=c, label=v) for v, c in COLOURS.items()],
                   loc="lower right", fontsize=7, ncol=5)  # fmt: skip
        fig.tight_layout(rect=(0, 0.03, 1, 1))
        ep = next(r["episode"] for r in rows if r["controller"] == ctrl)
        slug = ep.split("-", 1)[-1]  # the controller's slug in its episode names
        path = out / f"heatmap-{slug}.png"
        write_atomic(path, lambda p, f=fig: f.savefig(p, dpi=110, format="png"))
        plt.close(fig)
        paths.append(path)
    return paths


def _cell(r: dict | None) -> str:
    if r is None:
        return ""
    text = f"{SYMBOL[r['verdict']]} {show(r['mean'], r['unit'])}"
    if r["verdict"] == "depends":
        text += f" ({_definitions(r)})"
    return text


def _break_cell(b: Break | None, unit: str) -> str:
    if b is None:
        return ""
    if b.status == "not held":
        return f"— ({b.ideal} on the ideal plant)"
    u = f" {unit}" if unit else ""
    if b.status == "survives":
        return "survives" + (f" (marginal from {b.marginal_at:g}{u})" if b.marginal_at is not None
                             else "")  # fmt: skip
    return f"{SYMBOL[b.verdict]} breaks at {b.at:g}{u} ({b.verdict})"


def headline(rows: Sequence[dict], has_preset: bool) -> dict[str, list[tuple]]:
    """The claims (:func:`cell_key`) that hold or depend on the ideal plant, by what
    :func:`breaks_at` makes of them under the preset (or, without one, under every effect at
    every magnitude run): ``survive`` (the same verdict), ``break``, and ``marginal`` (no break,
    but marginal or undefined there). A claim that depends on the ideal plant and holds under
    every definition there survives."""
    ideal = {cell_key(r): r for r in rows if r["effect"] == IDEAL and not r["precondition"]}
    out: dict[str, list[tuple]] = {"survive": [], "break": [], "marginal": []}
    for key, r0 in ideal.items():
        vs = [r["verdict"] for r in rows if cell_key(r) == key and r["effect"] != IDEAL
              and (r["effect"] == PRESET) == has_preset]  # fmt: skip
        b = breaks_at(r0["verdict"], [(0.0, v) for v in vs])
        if b.status == "not held" or not vs:
            continue
        if b.status == "breaks":
            out["break"].append(key)
        elif all(v in (r0["verdict"], "holds") for v in vs):  # the same, or better
            out["survive"].append(key)
        else:
            out["marginal"].append(key)
    return out


def report(
    cfg: MatrixConfig,
    conditions: Sequence[Condition],
    rows: Sequence[dict],
    registry: Sequence[Effect],
    figs: Sequence[Path],
    info: dict,
) -> str:
    """report.md: the headline, where each claim breaks, the matrix per space, the effects."""
    has_preset = any(c.effect == PRESET for c in conditions)
    head = headline(rows, has_preset)
    brk = breaks(rows, registry)
    units = {e.name: e.unit for e in registry}
    against = f"the `{cfg.preset}` preset" if has_preset else "every effect"
    n_cond = len({c.fingerprint for c in conditions})
    md = [
        "# Robustness matrix: the paper's claims under a real PUMA 560's non-idealities",
        "",
        f"`{info['command']}`: {len(conditions)} conditions ({n_cond} distinct plants) in "
        f"{', '.join(cfg.spaces)} space; {cfg.seeds} noise seeds from {cfg.seed}, "
        f"{cfg.duration:g} s episodes, up to {cfg.robustness_draws} robustness draws per "
        f"subject, {cfg.sweep_seeds} seed(s) a K2/α sweep point; {info['episodes']} episodes in "
        f"{info['wall_s']:.0f} s (scheduler `{info['scheduler']}`). Each condition is the "
        "space's own experiment with one non-ideality's overrides (or the preset's), judged "
        "by the claims' own code: a cell's verdict has the fields of `metrics.json`'s claims. "
        f"Verdict symbols: {', '.join(f'{s} {v}' for v, s in SYMBOL.items())}.",
        "",
        f"## Headline: which claims survive the real PUMA ({against})",
        "",
        f"Of the claims that hold (or depend on their definition) on the ideal plant, "
        f"{len(head['survive'])} keep their verdict (or come to hold) under {against}, "
        f"{len(head['break'])} break (a claim that held fails or depends; one that depended "
        f"fails under every definition) and {len(head['marginal'])} turn marginal or undefined.",
        "",
    ]
    for kind, title in (("survive", "Survive"), ("break", "Break"), ("marginal", "Marginal")):
        if head[kind]:
            items = "; ".join(f"{cid} ({ref}) for {ctrl} [{space}]"
                              for space, ctrl, cid, ref in head[kind])  # fmt: skip
            md += [f"- **{title}:** {items}.", ""]
    md += [
        "## Where each claim breaks",
        "",
        "Per claim that holds or depends on the ideal plant, and per effect: the first "
        "magnitude of the sweep at which a claim that held turns to fails or depends (one that "
        "depended: fails under every definition); a marginal verdict before it (an interval "
        "straddling the threshold) is noted, not counted as a break; `survives`: no break at "
        "any magnitude run. A `depends` cell gives the definitions under which it holds and "
        "fails.",
        "",
    ]
    eff_names = [e.name for e in registry if any(r["effect"] == e.name for r in rows)]
    by = {(*cell_key(r), r["effect"], r["magnitude"]): r for r in rows}
    ideal_of = {k[:4]: r["verdict"] for k, r in by.items() if k[4] == IDEAL}
    held = {k: per for k, per in brk.items() if ideal_of.get(k) in ("holds", "depends")}
    body = []
    for key, per in held.items():
        r0 = by[(*key, IDEAL, None)]
        cells = []
        for n in eff_names:
            b = per.get(n)
            text = _break_cell(b, units.get(n, ""))
            if b is not None and b.verdict == "depends":
                text += f": {_definitions(by[(*key, n, b.at)])}"
            cells.append(text)
        ideal = r0["verdict"] + (f" ({_definitions(r0)})" if r0["verdict"] == "depends" else "")
        body.append([*key, ideal, *cells])
    md += [markdown_table(["space", "controller", "claim", "reference", "ideal plant",
                           *eff_names], body), ""]  # fmt: skip
    rest = [k for k in brk if k not in held]
    if rest:
        md += ["Not held on the ideal plant (nothing to break): " + "; ".join(
            f"{k[2]} ({k[3]}) for {k[1]} [{k[0]}]: {ideal_of.get(k, 'not run')}" for k in rest
        ) + ".", ""]  # fmt: skip
    md += ["## The matrix", ""]
    for space in cfg.spaces:
        cols = [c.column for c in conditions if c.space == space]
        sel = [r for r in rows if r["space"] == space]
        cell = {(*cell_key(r), r["condition"]): r for r in sel}
        for ctrl in dict.fromkeys(r["controller"] for r in sel):
            md += [f"### {ctrl}, {space} space", ""]
            keys = list(dict.fromkeys((r["id"], r["reference"]) for r in sel
                                      if r["controller"] == ctrl))  # fmt: skip
            body = [[cid, ref, *(_cell(cell.get((space, ctrl, cid, ref, col))) for col in cols)]
                    for cid, ref in keys]  # fmt: skip
            md += [markdown_table(["claim", "reference", *cols], body), ""]
    md += ["## The non-idealities", "",
           markdown_table(["name", "effect", "unit", "magnitudes run", "source"],
                          [[e.name, e.label, e.unit,
                            ", ".join(f"{m:g}" for m in magnitudes(cfg, e)), e.source]
                           for e in registry]), ""]  # fmt: skip
    md += ["## Heat maps", ""]
    md += [f"![{p.stem}]({p.name})\n" for p in figs]
    return "\n".join(md)


# ---------------------------------------------------------------------------------- the study


def load_config(path: Path | None, overrides: list[str], full: bool = False) -> MatrixConfig:
    cfg_path = path if path is not None else CONFIG_DIR / f"{NAME}.toml"
    return load_experiment(cfg_path, [*(FULL if full else []), *overrides], cls=MatrixConfig)


@dataclass(frozen=True)
class Planned:
    """The loaded study: its config, the effects it runs and every condition."""

    config: MatrixConfig
    registry: tuple[Effect, ...]
    conditions: tuple[Condition, ...]

    @property
    def unique(self) -> list[Condition]:
        """One condition per distinct plant (an effect at its zero is the ideal plant)."""
        return list({c.fingerprint: c for c in self.conditions}.values())


@dataclass
class _Ran:
    results: dict[str, dict]  #: fingerprint → the stored result of its condition
    wall_s: float


class RobustnessMatrix(Study):
    """The study on the frame: :meth:`load` plans every condition (a bad one is refused before
    any folder exists), :meth:`check` gives the budget, :meth:`out_folder` checks a
    ``--resume`` folder, :meth:`run` runs the missing groups of conditions (here or on Dask)
    and stores each condition's rows, :meth:`analyse` makes the matrix's rows and
    :meth:`write` its files."""

    name = NAME
    title = TITLE  # (in the class body, __doc__ is the class's own)
    config_file = f"{NAME}.toml"
    config_class = MatrixConfig

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument(
            "--full",
            action="store_true",
            help="both spaces, every controller, 10 seeds, every magnitude (hours)",
        )
        ap.add_argument(
            "--scheduler", default="local", help="'local' (this process) or tcp://HOST:PORT (Dask)"
        )
        ap.add_argument(
            "--resume",
            type=Path,
            default=None,
            metavar="DIR",
            help="continue the run in DIR: run only the conditions not stored there",
        )
        ap.add_argument("--yes", action="store_true", help="run even if estimated past an hour")
        # fmt: skip

    def check_arguments(self, ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
        if args.resume is not None and args.out is not None and args.out != args.resume:
            ap.error("--resume DIR writes to DIR: leave out --out or give the same folder")

    def overrides(self, args: argparse.Namespace) -> list[str]:
        return []  # --full's come first (load), so that --set can change them

    def load(self, args: argparse.Namespace) -> Planned:
        cfg = load_experiment(args.config, [*(FULL if args.full else []), *args.overrides],
                              cls=MatrixConfig)  # fmt: skip
        check_scheduler(args.scheduler)
        registry = selected(cfg, effects())
        return Planned(cfg, tuple(registry), tuple(plan(cfg, registry)))

    def episodes(self, p: Planned) -> list[Tagged]:
        """Every condition's base episodes (the frame validates each)."""
        from experiments.common.simulation import plan as base_plan

        return [t for c in p.unique for t in base_plan(c.config)]

    def check(self, p: Planned, plan: list[Tagged], args: argparse.Namespace) -> str:
        est = _estimate(p.unique, p.config.batch_size)
        refused = budget.check(est, args.yes, budget.available_bytes())
        if refused:
            raise ConfigError(refused)
        return (f"{len(p.conditions)} conditions ({len(p.unique)} distinct plants) × the claims "
                f"of {', '.join(p.config.spaces)} space: {est.line()}")  # fmt: skip

    def out_folder(self, ap, args, p: Planned, plan: list[Tagged]) -> Path:
        if args.resume is None:
            return super().out_folder(ap, args, p, plan)
        try:  # the folder must hold a run of this study (before run.json is written again)
            _check_resume(args.resume, self.config_dict(p), _fingerprints(p))
            load_stored(args.resume, p.unique)
        except ConfigError as exc:
            ap.exit(2, f"{ap.prog}: error: {exc}\n")
        return args.resume

    def config_dict(self, p: Planned) -> dict:
        return json_safe(to_dict(p.config))

    def run_facts(self, run: Run) -> dict:
        return {"scheduler": run.args.scheduler, "conditions": _fingerprints(run.config)}

    def run(self, p: Planned, plan: list[Tagged], run: Run) -> _Ran:
        out, args = run.out, run.args
        unique = p.unique
        done: dict[str, dict] = {}
        if args.resume is not None:
            stored, damaged = load_stored(out, unique)
            done = {c.fingerprint: stored[c.key] for c in unique if c.key in stored}
            again = f" ({damaged} damaged files are run again)" if damaged else ""
            print(f"resuming {out}: {len(done)} conditions done, {len(unique) - len(done)} to "
                  f"run{again}")  # fmt: skip
        todo = [c for c in unique if c.fingerprint not in done]
        results = dict(done)
        t0 = time.perf_counter()

        def finished(c: Condition, res: dict) -> None:
            store(out, c, res)
            results[c.fingerprint] = {"key": c.key, "fingerprint": c.fingerprint, **res}
            k = len(results) - len(done)
            el = time.perf_counter() - t0
            run.progress(len(results), len(unique), f"{c.key}: {res['runs']} runs, ≈ "
                         f"{el / k * (len(todo) - k):.0f} s to go")  # fmt: skip

        with run.phases("simulation"):
            try:
                run_all(todo, args.scheduler, finished, p.config.batch_size)
            except SchedulerError as exc:
                run.fail(1, str(exc))
        return _Ran(results, time.perf_counter() - t0)

    def analyse(self, p: Planned, ran: _Ran, run: Run) -> tuple[list[dict], dict]:
        """The matrix's rows, and the run's facts for the report (episodes, time)."""
        episodes = sum(r["runs"] for r in ran.results.values())
        seconds = sum(r["seconds"] for r in ran.results.values())  # also those resumed
        facts = {**run.info, "wall_s": seconds, "episodes": episodes}
        return table(p.conditions, ran.results, p.registry), facts

    def write(self, analysed: tuple[list[dict], dict], run: Run) -> int:
        (rows, info), p, out = analysed, run.config, run.out
        with run.phases("write"):
            write_json(out / "matrix.json", {
                "config": run.info["config"],
                "conditions": [{"key": c.key, "space": c.space, "effect": c.effect,
                                "magnitude": c.magnitude, "column": c.column,
                                "fingerprint": c.fingerprint} for c in p.conditions],
                "rows": rows,
            })  # fmt: skip
            write_matrix_csv(out / "matrix.csv", rows)
            columns = {s: [c.column for c in p.conditions if c.space == s] for s in p.config.spaces}
            figs = heatmaps(rows, columns, out)
            md = report(p.config, p.conditions, rows, p.registry, figs, info)
            write_atomic(out / "report.md", lambda f: f.write_text(md))
        head = headline(rows, any(c.effect == PRESET for c in p.conditions))
        against = f"the {p.config.preset} preset" if p.config.preset else "every effect"
        print(
            f"\nclaims that hold or depend on the ideal plant: {len(head['survive'])} survive, "
            f"{len(head['break'])} break, {len(head['marginal'])} marginal ({against})"
        )
        print(f"wrote {out}: matrix.csv, matrix.json, {len(figs)} heat maps, report.md")
        print(run.phases.line())
        return 0


def _fingerprints(p: Planned) -> dict[str, str]:
    return {c.key: c.fingerprint for c in p.conditions}


def _check_resume(out: Path, config: dict, conditions: dict[str, str]) -> None:
    path = out / "run.json"
    if not path.exists():
        raise ConfigError(f"--resume {out}: no run.json there (not a robustness-matrix folder)")
    try:
        old = json.loads(path.read_text())
    except ValueError as exc:
        raise ConfigError(f"--resume {out}: run.json is damaged ({exc})") from None
    if (
        not isinstance(old, dict)
        or old.get("config") != config
        or old.get("conditions") != conditions
    ):
        raise ConfigError(
            f"--resume {out}: the run there had another configuration; resume it with the same "
            "--config, --set and --full options"
        )


def _estimate(conditions: Sequence[Condition], batch_size: int = BATCH_SIZE) -> budget.Estimate:
    """The budget of every condition (``experiments.common.budget``), at the per-step cost of
    the slowest probe among each space's ideal plant and preset; the peak is at least that of
    one batch of ``batch_size`` episodes, the conditions of an effect sharing batches."""
    step: dict[str, float] = {}
    for c in conditions:
        if c.effect in (IDEAL, PRESET):
            s = budget.probe_step_seconds(c.config.episodes()[0])
            step[c.space] = max(step.get(c.space, 0.0), s)
    parts = [budget.estimate(c.config, c.config.episodes(), step.get(c.space, 0.0))
             for c in conditions]  # fmt: skip
    longest = max(budget.episode_steps(c.config) for c in conditions)
    batch = batch_size * longest * budget.BYTES_PER_STEP
    return budget.Estimate(
        sum(p.runs for p in parts), sum(p.steps for p in parts),
        sum(p.seconds for p in parts), max(batch, *(p.peak_bytes for p in parts)),
    )  # fmt: skip


STUDY = RobustnessMatrix()
main = STUDY.main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
