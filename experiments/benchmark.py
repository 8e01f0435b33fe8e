"""Speed of the harness: each path over its own floor, measured side by side in one run.

    python -m experiments.benchmark [--out DIR] [--quick] [--repeats N]

On the locked 3-DOF model (RK4, h = 1 ms, 10 s episodes; ``--quick``: 1 s, fewer repeats, a
small sweep), the ratios of issue 11, each a ratio of medians of repeats taken in this run.
Each path's *floor* is :class:`experiments.common.floor.Floor`: ``mujoco.rollout`` of the same
plants from the same first states with the inputs each recorded step gave the engine (ctrl and
qfrc_applied: the torque, the load, a non-ideality's applied force), open loop. It replays the
episodes' own trajectories, which the benchmark checks (``floor_replay_rad``, the largest |Δq|
at the last step, must be 0; a ratio whose floor ran another trajectory has ``met`` None):

* ``joint/floor``: a joint-space paper episode (ISMC with sat, noise, load, recording) over
  its floor. Target ≤ 2.0.
* ``task/floor``: the same for the task-space episode (the circle, ISMC). Target ≤ 2.5.
* ``batch/floor``: ``run_batch`` of 64 Monte-Carlo episodes (the robustness study's draws) over
  their floor (the 64 plants, ``nthread`` = the batch's threads, all cores). Target ≤ 1.25.
* ``mcap/episode``: writing one joint episode's MCAP (``puma_ismc.logs.write_mcap``) over the
  episode's simulation time; met only with a file of at most 2.5 MB. Target ≤ 0.5.
* ``experiment/simulation``: the wall time of ``python -m experiments.task_space --no-serve``
  over its simulation phase, read from the ``phases: simulation X s, …`` line it prints (not
  measured when it prints none). Target ≤ 2.0.
* ``closed_form/episode``: the paper-style closed form with RK4 in numpy over a harness
  episode. Target ≥ 3.
* ``tune/floor``: the first two batches of a tuning study of PD plus gravity in joint space,
  run as ``experiments.tune`` runs them (the default tune config: ``batch`` trials asked at
  once, all their conditions in one ``run_batch``, measured by the objective, pruned and told
  to the SQLite storage), over the floor of every episode they ran. Target ≤ 1.3.
* ``matrix/floor``: the simulation of the robustness matrix (``experiments.robustness_matrix``:
  two of its groups as the study runs them, the friction sweep's magnitudes sharing batches
  and the realistic preset, 3 seeds, the first stage of robustness draws): the time of the
  study's ``run_batch`` calls, over the floor of each batch, run right after it. Target ≤ 1.3.
* ``sweep_memory``: the peak RSS of ``experiments.robustness --episodes 400`` over that of
  ``--episodes 100`` (each in its own process). Target ≤ 1.2.

Repeats of the paths that make a ratio run interleaved (a, b, a, b, …), so that a change of
the machine's load during the run biases neither side: 9 rounds of the single episodes, their
floors and the MCAP write (``--repeats``), 3 of the batch and its floor, and 3 of the closed
form beside the episode. The batch's warm-up,
whose 64 recordings take hundreds of MB, runs after the single episodes have been timed.
Writes ``benchmark.json`` with
``ratios: {name: {"measured": x, "target": "≤ y", "met": bool}}`` (``measured`` None and
``met`` None, with a ``note``, where a ratio could not be measured) and prints the same table.
``measured`` is the ratio of the two sides' medians; a ratio timed in rounds also has each
round's ratio (``round_ratios``: the path over the floor run beside it, in the same phase of
the machine) and their median (``median_of_round_ratios``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from experiments.common.floor import Floor
from puma_ismc.config import ControllerConfig, EpisodeConfig, ReferenceConfig
from puma_ismc.disturbances import build_plant
from puma_ismc.episode import prepare_plant, run_batch, run_episode
from puma_ismc.episode.runner import _plants
from puma_ismc.provenance import versions
from puma_ismc.sweep import draws, episode_for

#: name: (operator, bound) of issue 11.
TARGETS: dict[str, tuple[str, float]] = {
    "joint/floor": ("≤", 2.0),
    "task/floor": ("≤", 2.5),
    "batch/floor": ("≤", 1.25),
    "mcap/episode": ("≤", 0.5),
    "experiment/simulation": ("≤", 2.0),
    "closed_form/episode": ("≥", 3.0),
    "sweep_memory": ("≤", 1.2),
    "tune/floor": ("≤", 1.3),
    "matrix/floor": ("≤", 1.3),
}
#: The largest MCAP of one 10 s episode that meets ``mcap/episode``, bytes.
MCAP_MAX_BYTES = 2.5e6
PHASES_RE = re.compile(r"^phases: simulation ([0-9.eE+-]+) s\b.*$", re.MULTILINE)
ROOT = Path(__file__).resolve().parent.parent


def interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """Wall times (s) of each function, ``repeats`` rounds of one call each, in turn."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return times


def _ratio(name: str, measured: float | None, note: str = "", **extra) -> dict:
    """A ratio against its target. ``floor_replay_rad`` (in ``extra``), the largest |Δq| between
    the floor's rollout and the recorded episodes: a ratio whose floor ran another trajectory
    compares unlike work, and is reported with ``met`` None."""
    op, bound = TARGETS[name]
    replay = extra.get("floor_replay_rad")
    if measured is not None and replay:
        met = None
        note = note or f"the floor did not replay the episodes (max |Δq| {replay:.3g} rad)"
    elif measured is None:
        met = None
    else:
        met = bool(measured <= bound) if op == "≤" else bool(measured >= bound)
    out = {"measured": measured, "target": f"{op} {bound:g}", "met": met, **extra}
    if note:
        out["note"] = note
    return out


def experiment_ratio(timeout: float = 900.0) -> dict:
    """``experiment/simulation`` from a run of ``experiments.task_space --no-serve``."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "experiments.task_space", "--no-serve", "--out", tmp + "/run"]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(
                cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, check=False
            )
        except subprocess.TimeoutExpired:
            return _ratio("experiment/simulation", None, f"did not finish in {timeout:g} s")
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or [""]
        return _ratio(
            "experiment/simulation", None, f"exit status {p.returncode}: {tail[0]}", wall_s=wall
        )
    match = PHASES_RE.search(p.stdout + "\n" + p.stderr)
    if match is None:
        return _ratio(
            "experiment/simulation",
            None,
            "not measured: experiments.task_space printed no 'phases: simulation X s, …' line",
            wall_s=wall,
        )
    sim = float(match.group(1))
    return _ratio(
        "experiment/simulation", wall / sim, wall_s=wall, simulation_s=sim, phases=match.group(0)
    )


#: Runs a module and, at exit, writes its own peak resident set (VmHWM of /proc/self/status)
#: to the file named by $PUMA_ISMC_PEAK_RSS. Neither wait4's nor getrusage's ru_maxrss will do:
#: Linux carries the forking parent's RSS into the child's ru_maxrss across exec, so a child of
#: a big benchmark process would report the benchmark's size, whatever it did itself.
_PEAK_WRAPPER = """
import atexit, os, runpy, sys
def _peak():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            open(os.environ["PUMA_ISMC_PEAK_RSS"], "w").write(line.split()[1])
atexit.register(_peak)
sys.argv = sys.argv[1:]
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
"""


def peak_rss(module: str, args: list[str], tmp: str) -> tuple[float, int]:
    """Peak resident set (bytes) of ``python -m module args…`` itself, and its exit status."""
    out = os.path.join(tmp, "peak_rss")
    env = {**os.environ, "PUMA_ISMC_PEAK_RSS": out}
    p = subprocess.run(
        [sys.executable, "-c", _PEAK_WRAPPER, module, *args], cwd=ROOT, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        kib = float(Path(out).read_text())
    except (OSError, ValueError):
        return math.nan, p.returncode or 1
    return kib * 1024.0, p.returncode


def sweep_memory_ratio(small: int, large: int, duration: float | None) -> dict:
    """``sweep_memory``: peak RSS of the robustness study with ``large`` draws over ``small``."""
    rss = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (small, large):
            argv = ["--episodes", str(n), "--no-progress", "--out", f"{tmp}/{n}"]
            if duration is not None:
                argv += ["--set", f"episode.duration={duration}"]
            rss[n], rc = peak_rss("experiments.robustness", argv, tmp)
            if rc != 0:
                return _ratio("sweep_memory", None, f"--episodes {n}: exit status {rc}")
    return _ratio(
        "sweep_memory",
        rss[large] / rss[small],
        episodes=[small, large],
        peak_rss_MB=[rss[small] / 1e6, rss[large] / 1e6],
        episode_duration_s=duration if duration is not None else "config",
    )


def matrix_timings(duration: float, repeats: int, nthread: int) -> dict:
    """``matrix/floor``: the robustness matrix's simulation of two of its groups (the friction
    sweep, whose magnitudes share batches, and the realistic preset), timed at its own
    ``run_batch`` calls, over the :class:`~experiments.common.floor.Floor` of each of those
    batches, each batch's floor run right after it (so that a change of the machine's load
    biases neither side), over ``repeats`` rounds. A first run records what each batch's floor
    needs (not the recordings) and checks that the floors replay the batches' trajectories."""
    from experiments import robustness_matrix as rm
    from experiments.common.batches import run_kept

    sets = [f"duration={duration!r}", "seeds=3", "robustness_draws=24", "sweep_seeds=0"]
    if duration < 10.0:  # the load inside a short episode, as the claims need it
        sets.append(f"overrides=['load.time={duration / 2!r}']")
    conds = [c for c in rm.plan(rm.load_config(None, sets)) if c.effect in ("friction", "preset")]
    parts = [[c.config for c in g] for g in rm.groups(conds)]
    floors: list[Floor] = []
    sizes: list[int] = []

    def record(cfgs, tags):
        recs = run_kept(cfgs, tags)
        floors.append(Floor.of(_plants(cfgs, None), recs, nthread))
        sizes.append(len(cfgs))
        return recs

    for p in parts:
        rm.simulate_group(p, run_batch=record)
    replay = max(f.replays() for f in floors)
    spent = {"matrix": 0.0, "matrix_floor": 0.0}
    calls = [0]
    per_batch = [(0.0, 0.0)] * len(floors)  # (study, floor) s of each batch, the last round

    def timed_batch(cfgs, tags):
        t0 = time.perf_counter()
        recs = run_kept(cfgs, tags)
        t1 = time.perf_counter()
        floors[calls[0]]()
        t2 = time.perf_counter()
        spent["matrix"] += t1 - t0
        spent["matrix_floor"] += t2 - t1
        per_batch[calls[0]] = (t1 - t0, t2 - t1)
        calls[0] += 1
        return recs

    times: dict[str, list[float]] = {k: [] for k in spent}
    for _ in range(repeats):
        spent.update(matrix=0.0, matrix_floor=0.0)
        calls[0] = 0
        for p in parts:
            rm.simulate_group(p, run_batch=timed_batch)
        for k, v in spent.items():
            times[k].append(v)
    return {
        **{k: {"median_s": statistics.median(v), "times_s": v} for k, v in times.items()},
        "episodes": sum(sizes),
        "batches": sizes,
        "batch_times_s": per_batch,
        "conditions": [c.key for c in conds],
        "floor_replay_rad": replay,
    }


#: Batches of the study that ``tune/floor`` times: the first (random trials, the paper's gains)
#: and one the sampler models, with the pruner at work.
TUNE_BATCHES = 2


def tune_timing(
    duration: float,
    repeats: int,
    nthread: int,
    batches: int = TUNE_BATCHES,
    overrides: tuple[str, ...] = (),
) -> tuple[dict[str, Callable[[], object]], dict]:
    """``tune/floor``'s two sides: ``tune`` runs the first ``batches`` batches of a fresh study of
    PD plus gravity in joint space as ``experiments.tune`` does (the default tune config, its
    SQLite storage, sampler, ``run_batch`` calls, objective, pruner and tells; one study made
    beforehand per repeat, so that creating the storage is not timed), ``tune_floor`` is
    ``mujoco.rollout`` of every episode those batches ran, one call a batch, open loop. Also
    returns what was run (trials, batches, ``run_batch`` calls, episodes). ``overrides``:
    ``--set`` items of the tune config, e.g. ``("study.staged=true",)`` for an A/B."""
    import tempfile

    from experiments.common import tuning

    batch = tuning.load_tune(None, list(overrides)).study.batch
    over = [*overrides, f"study.trials={batches * batch}"]
    if duration < 10.0:
        over.append(f"conditions.duration={duration}")
    tc = tuning.load_tune(None, over)
    st = tuning.setup(tc, "pd_gravity", "joint")
    tmp = tempfile.TemporaryDirectory(prefix="puma-ismc-tune-")  # removed with the closures
    studies = [
        tuning.open_study(tc, st, f"sqlite:///{tmp.name}/study{i}.db", resume=False)
        for i in range(repeats + 1)
    ]
    calls: list[list] = []

    class Recorder(tuning.Evaluator):
        def __call__(self, parts):
            calls.append([c for p in parts for c in p])
            return super().__call__(parts)

    with Recorder(tc.objective) as ev:  # warm-up, and the episodes it runs
        tuning.run_study(tc, st, studies.pop(), ev)
    floors = []
    for eps in calls:  # each call's torques, then its recordings are dropped
        recs = run_batch(eps, nthread=nthread)
        floors.append(Floor.of(_plants(eps, None), recs, nthread))
        del recs
    ev = tuning.Evaluator(tc.objective)
    info = {
        "floor_replay_rad": max(f.replays() for f in floors),
        "trials": batches * batch, "batches": batches, "run_batch_calls": len(calls),
        "episodes": sum(len(c) for c in calls), "staged": tc.study.staged,
        "episode_duration_s": st.experiment.episode.duration,
    }  # fmt: skip
    return {
        "tune_floor": lambda: [f() for f in floors],
        "tune": lambda _keep=tmp: tuning.run_study(tc, st, studies.pop(), ev),
    }, info


def run(
    repeats: int = 9,
    episodes: int = 64,
    duration: float = 10.0,
    *,
    experiment: bool = True,
    sweep: tuple[int, int, float | None] = (100, 400, None),
) -> dict:
    nthread = os.cpu_count() or 1
    joint = EpisodeConfig(duration=duration)
    task = dataclasses.replace(
        joint, space="task", reference=ReferenceConfig(kind="circle"),
        controller=ControllerConfig("ismc/sat"),
    )  # fmt: skip
    plant = prepare_plant(joint, build_plant())
    tplant = prepare_plant(task, build_plant())
    rec, trec = run_episode(joint, plant), run_episode(task, tplant)  # warm-up, and torques
    log: dict[str, dict] = {}
    med: dict[str, float] = {}

    def timed(fns: dict[str, Callable[[], object]], reps: int) -> None:
        for k, ts in interleaved(fns, reps).items():
            med[k] = statistics.median(ts)
            log[k] = {"median_s": med[k], "times_s": ts}
            print(f"  {k}: median {med[k] * 1e3:.1f} ms over {reps}", flush=True)

    floors = {"floor": Floor.of([plant], [rec], 1), "task_floor": Floor.of([tplant], [trec], 1)}
    replay = {k: f.replays() for k, f in floors.items()}  # each floor runs its episode's steps
    n_steps = rec.meta["substeps"] * len(rec.t)
    print(f"benchmark: {n_steps} physics steps per episode, {nthread} threads", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        from puma_ismc.logs import write_mcap

        path = Path(tmp) / "episode.mcap"
        timed(
            {
                "floor": floors["floor"],
                "joint": lambda: run_episode(joint, plant),
                "mcap": lambda: write_mcap(rec, path, model=plant),
                "task_floor": floors["task_floor"],
                "task": lambda: run_episode(task, tplant),
            },
            repeats,
        )
        mcap_bytes = path.stat().st_size
    timed(
        {
            "closed_form": lambda: run_episode(joint, engine="closed_form"),
            "joint_beside_closed_form": lambda: run_episode(joint, plant),
        },
        max(1, min(3, repeats // 2)),
    )
    # the batch's warm-up and its torques come last: its 64 recordings (hundreds of MB) are
    # not held while the single episodes are timed
    mc = [episode_for(joint, "ismc_sat", d) for d in draws(episodes, root_seed=2026)]
    mc_models = _plants(mc, None)
    mc_recs = run_batch(mc, nthread=nthread)
    floors["batch_floor"] = Floor.of(mc_models, mc_recs, nthread)
    replay["batch_floor"] = floors["batch_floor"].replays()
    timed(
        {
            "batch_floor": floors["batch_floor"],
            "batch": lambda: run_batch(mc, nthread=nthread),
        },
        max(1, min(3, repeats)),
    )
    del mc_recs
    # batches of a tuning study as experiments.tune runs them (ask, run, measure, prune, tell)
    tune_s = max(duration, 2.0)  # a --quick run's 1 s episodes are too short for the transient
    tune_fns, tune_info = tune_timing(tune_s, max(1, min(3, repeats)), nthread)
    timed(tune_fns, max(1, min(3, repeats)))
    mx = matrix_timings(duration, max(1, min(3, repeats)), nthread)
    for k in ("matrix", "matrix_floor"):
        med[k], log[k] = mx[k]["median_s"], mx[k]
        print(f"  {k}: median {med[k] * 1e3:.1f} ms over {len(mx[k]['times_s'])}", flush=True)
    mcap_ratio = med["mcap"] / med["joint"]

    def rounds(a: str, b: str) -> dict:
        """Each round's ratio a/b, of the calls timed side by side in that round (a floor and
        its path run one after the other, in the same phase of the machine), and their median:
        beside the ratio of medians, which pairs a median path with a median floor that may
        have run in another phase."""
        per = [x / y for x, y in zip(log[a]["times_s"], log[b]["times_s"], strict=True)]
        return {"round_ratios": per, "median_of_round_ratios": statistics.median(per)}

    ratios = {
        "joint/floor": _ratio(
            "joint/floor",
            med["joint"] / med["floor"],
            floor_replay_rad=replay["floor"],
            **rounds("joint", "floor"),
        ),
        "task/floor": _ratio(
            "task/floor",
            med["task"] / med["task_floor"],
            floor_replay_rad=replay["task_floor"],
            **rounds("task", "task_floor"),
        ),
        "batch/floor": _ratio(
            "batch/floor",
            med["batch"] / med["batch_floor"],
            episodes=episodes,
            nthread=nthread,
            floor_replay_rad=replay["batch_floor"],
            **rounds("batch", "batch_floor"),
        ),
        "mcap/episode": _ratio("mcap/episode", mcap_ratio, mcap_bytes=mcap_bytes),
        "experiment/simulation": (
            experiment_ratio()
            if experiment
            else _ratio("experiment/simulation", None, "not measured (skipped)")
        ),
        "closed_form/episode": _ratio(
            "closed_form/episode", med["closed_form"] / med["joint_beside_closed_form"]
        ),
        "sweep_memory": sweep_memory_ratio(*sweep),
        "tune/floor": _ratio(
            "tune/floor",
            med["tune"] / med["tune_floor"],
            **tune_info,
            **rounds("tune", "tune_floor"),
        ),
        "matrix/floor": _ratio(
            "matrix/floor",
            med["matrix"] / med["matrix_floor"],
            episodes=mx["episodes"],
            batches=mx["batches"],
            conditions=mx["conditions"],
            floor_replay_rad=mx["floor_replay_rad"],
            **rounds("matrix", "matrix_floor"),
        ),  # fmt: skip
    }
    mc_ = ratios["mcap/episode"]
    if mc_["met"] and mcap_bytes > MCAP_MAX_BYTES * duration / 10.0:
        mc_["met"] = False
        mc_["note"] = f"file of {mcap_bytes / 1e6:.2f} MB > {MCAP_MAX_BYTES / 1e6:g} MB"
    step_us: dict = {k: med[k] / n_steps * 1e6 for k in ("floor", "joint", "task_floor", "task")}
    step_us["nonideal"] = nonideal_costs(joint, max(1, min(5, repeats)))
    return {
        "ratios": ratios,
        "results": log,
        "per_step_us": step_us,
        "config": {
            "repeats": repeats,
            "episodes": episodes,
            "duration_s": duration,
            "nthread": nthread,
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        },  # fmt: skip
        "versions": versions(),
    }


def nonideal_costs(joint: EpisodeConfig, repeats: int) -> dict[str, float]:
    """µs per control step that each non-ideality adds alone, at its default magnitude (its
    registry entry's), over the same joint-space episode without it, timed interleaved with
    it. Payload and link mass only change the plant's numbers (no cost of their own): not
    timed."""
    from puma_ismc.nonidealities import entries
    from puma_ismc.nonidealities.config import NonidealConfig

    cfgs = {"plain": joint}
    for e in entries():
        if not e.config_key:
            tables = NonidealConfig.from_data({e.name: {"enabled": True}}, "nonideal.")
            cfgs[e.name] = dataclasses.replace(joint, nonideal=tables)
    plants = {k: _plants([c], None)[0] for k, c in cfgs.items()}
    warm = run_episode(joint, plants["plain"])
    n = warm.meta["substeps"] * len(warm.t)  # physics steps per episode
    fns = {k: (lambda c=c, m=plants[k]: run_episode(c, m)) for k, c in cfgs.items()}
    med = {k: statistics.median(ts) for k, ts in interleaved(fns, repeats).items()}
    return {k: (med[k] - med["plain"]) / n * 1e6 for k in cfgs if k != "plain"}


def table(report: dict) -> str:
    """The ratios, their targets and verdicts, and (where the two sides ran in rounds) each
    round's ratio."""
    lines = [f"{'ratio':24s} {'measured':>9s}  {'target':8s} met   by round", "-" * 62]
    for k, v in report["ratios"].items():
        x = "—" if v["measured"] is None else f"{v['measured']:.2f}"
        met = {True: "yes", False: "NO", None: "—"}[v["met"]]
        per = " ".join(f"{r:.2f}" for r in v.get("round_ratios", ()))
        note = f"  ({v['note']})" if v.get("note") else ""
        lines.append(f"{k:24s} {x:>9s}  {v['target']:8s} {met:5s} {per}{note}".rstrip())
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m experiments.benchmark", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--out", type=Path, default=Path("logs/benchmark"), help="benchmark.json here")
    ap.add_argument(
        "--quick", action="store_true",
        help="1 s episodes, 2 repeats, 8 batch episodes, a small sweep, no experiment run",
    )  # fmt: skip
    ap.add_argument("--repeats", type=int, default=None, help="repeats per timing (default 9)")
    ap.add_argument("--episodes", type=int, default=None, help="batch episodes (default 64)")
    ap.add_argument("--duration", type=float, default=None, help="episode length, s (default 10)")
    args = ap.parse_args(argv)
    for name in ("repeats", "episodes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            ap.error(f"--{name} must be ≥ 1, got {getattr(args, name)}")
    if args.duration is not None and not args.duration > 0:
        ap.error(f"--duration must be > 0, got {args.duration}")
    if args.quick:
        report = run(
            args.repeats or 2, args.episodes or 8, args.duration or 1.0, experiment=False,
            sweep=(2, 8, 0.2),
        )  # fmt: skip
    else:
        report = run(args.repeats or 9, args.episodes or 64, args.duration or 10.0)
    if os.environ.get("OPENBLAS_CORETYPE"):
        print(f"note: OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']} is set (slows numpy)")
    print()
    print(table(report))
    costs = report["per_step_us"]["nonideal"]
    print("\nnon-ideality, alone: µs per step over the plain joint episode")
    print("\n".join(f"  {k:16s} {v:+7.2f}" for k, v in costs.items()))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "benchmark.json"
    path.write_text(json.dumps(report, indent=2, ensure_ascii=False))
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
