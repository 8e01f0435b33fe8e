"""Run episodes: one (:func:`run_episode`) or many at once (:func:`run_batch`), on MuJoCo or on
the paper's closed form, all through the one loop of :mod:`puma_ismc.episode.loop`.

A batch groups its episodes by what they must share (controller and its non-gain parameters,
space, physics settings, duration) and runs each group as two lanes side by side, each on one
``mujoco.batch.Batch`` with one controller instance on (B, 3) arrays, gains as (B, 1) arrays:
the same elementwise code as a single episode, so a batched episode's arrays equal
``run_episode``'s bit for bit. A user's controller without ``batchable = True`` runs one
instance per episode inside the batch.
"""

from __future__ import annotations

import contextvars
import dataclasses
import os
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any, Literal

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.config import ControllerConfig, EpisodeConfig
from puma_ismc.controllers.registry import ControllerSpec, instance_spec
from puma_ismc.disturbances import ModelVariation, build_plant
from puma_ismc.episode.loop import run_loop
from puma_ismc.episode.plan import Plan, context, plan_episode, validate
from puma_ismc.episode.plant import prepare_plant, state_slices
from puma_ismc.episode.recording import EpisodeAborted, Recording, finish
from puma_ismc.episode.steppers import BatchStepper, ClosedFormStepper, MjDataStepper, ThreadShare
from puma_ismc.nonidealities import effects as nonideal
from puma_ismc.nonidealities.base import EffectContext
from puma_ismc.typed import freeze

Engine = Literal["mujoco", "closed_form"]
ENGINES = ("mujoco", "closed_form")


class BatchModeWarning(UserWarning):
    """A controller that handles only (3,) arrays runs one instance per episode in a batch."""


def make_controller(cfg: EpisodeConfig, plan: Plan, gains: dict | None = None) -> Any:
    """The controller of ``plan``, bound to the episode (space, control period, limits);
    ``gains`` (optional) replaces some parameters, e.g. with (B, 1) arrays for a batch."""
    return plan.controller.build({**plan.params, **(gains or {})}, context(cfg))


class PerEpisode:
    """B instances of a controller that handles (3,) arrays only, called row by row so that
    the batch sees one controller on (B, 3) arrays."""

    def __init__(self, controllers: list[Any]):
        self.controllers = controllers
        if all(callable(getattr(c, "signals", None)) for c in controllers):
            self.signals = self._signals

    def reset(self, shape: tuple[int, ...]) -> None:
        for c in self.controllers:
            c.reset(shape[1:])

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        return np.stack([
            np.asarray(c(t, q[i], qd[i], ref_pos[i], ref_vel[i], ref_acc[i]), float)
            for i, c in enumerate(self.controllers)
        ])  # fmt: skip

    def _signals(self) -> dict[str, np.ndarray]:
        each = [c.signals() for c in self.controllers]
        return {k: np.stack([np.asarray(s[k]) for s in each]) for k in each[0]}


def group_key(cfg: EpisodeConfig, spec: ControllerSpec, params: dict) -> tuple:
    """Episodes with equal keys can share a batch: the same controller class and non-gain
    parameters (α, switching, …; every parameter of a user's controller), space and physics,
    and the same loop-side non-idealities (:func:`puma_ismc.nonidealities.effects.group_key`)."""
    gains = spec.gain_names()
    fixed = {k: v for k, v in params.items() if k not in gains}
    effects = nonideal.group_key(cfg) if cfg.nonideal.any_on else ()
    return (spec.cls, freeze(fixed), cfg.space, cfg.physics, cfg.duration, cfg.max_qd, effects)


#: Compiled plants kept for reuse, by variation and physics settings: a sweep runs each draw
#: for every controller, and compiling one costs ≈ 6 ms, as much as 700 steps of the arm.
PLANT_CACHE_SIZE = 256
_plant_cache: OrderedDict[tuple, mujoco.MjModel] = OrderedDict()


def _plant(c: EpisodeConfig) -> mujoco.MjModel:
    """The compiled plant of ``c`` (its variation, plant-side non-idealities, timestep and
    integrator), from the cache of
    the last ``PLANT_CACHE_SIZE``; plants are never changed after :func:`prepare_plant`."""
    effects = nonideal.plant_key(c) if c.nonideal.any_on else ()
    key = (c.variation.payload_mass, c.variation.mass_scale, c.physics.timestep,
           c.physics.integrator, effects)  # fmt: skip
    m = _plant_cache.get(key)
    if m is None:
        edits = nonideal.plant_edits(c) if effects else ()
        m = prepare_plant(c, build_plant(ModelVariation(*key[:2]), edits=edits))
        _plant_cache[key] = m
        while len(_plant_cache) > PLANT_CACHE_SIZE:
            _plant_cache.popitem(last=False)
    else:
        _plant_cache.move_to_end(key)
    return m


def _plants(cfgs: Sequence[EpisodeConfig], model: mujoco.MjModel | None) -> list[mujoco.MjModel]:
    """One compiled plant per distinct variation (``model``, if given, serves every episode)."""
    if model is None:
        return [_plant(c) for c in cfgs]
    m = prepare_plant(cfgs[0], model)  # set up in place: one object for every episode
    return [m] * len(cfgs)


def _run_group(
    cfgs: list[EpisodeConfig],
    plans: list[Plan],
    models: list[mujoco.MjModel],
    *,
    batched: bool,
    engine: Engine,
    nthread: int = 0,
    controller: Any = None,
    on_step: Callable[[int], None] | None = None,
    measure: Callable[[Recording], Any] | None = None,
    share: ThreadShare | None = None,
) -> list[Any]:
    """Run one loop of ``cfgs`` and return their recordings, or ``measure`` of each when given
    (an aborted loop raises :class:`EpisodeAborted` with its recordings, unmeasured);
    ``share``: the threads of the group's lanes, for a batched loop."""
    B, spec, p0 = len(cfgs), plans[0].controller, plans[0]
    if engine == "closed_form":
        stepper = ClosedFormStepper(models[0], plans, cfgs[0].physics.timestep, batched)
    elif batched:
        stepper = BatchStepper(models, plans, nthread, share)
    else:
        stepper = MjDataStepper(models[0], p0)
    meta: dict = {"engine": engine}
    if not batched:
        ctrl = controller if controller is not None else make_controller(cfgs[0], p0)
        ctrl.reset((3,))
        rows = {f: getattr(p0, f) for f in ("noise_q", "noise_qd")}
        ref = p0.ref
        ref_rows = (ref.pos, ref.vel, ref.acc)
        neg_load = {k: -p0.load[k] for k in p0.load_changes()}
        if p0.applied is not None:  # a non-ideality's constant force (friction's asymmetry)
            neg_load = {k: v + p0.applied for k, v in neg_load.items()}
    else:
        if spec.batchable:
            gains = {g: np.array([[p.params[g]] for p in plans]) for g in spec.gain_names()}
            ctrl = make_controller(cfgs[0], p0, gains)
            meta["batch_mode"] = "vectorised"
        else:
            ctrl = PerEpisode([make_controller(c, p) for c, p in zip(cfgs, plans, strict=True)])
            meta["batch_mode"] = "per-episode"
        ctrl.reset((B, 3))

        def stack(get: Callable[[Plan], np.ndarray]) -> np.ndarray:
            """(n, B, ...) from each plan's (n, ...) array."""
            return np.stack([get(p) for p in plans], axis=1)

        def shared(get: Callable[[Plan], np.ndarray]) -> np.ndarray:
            """(n, B, ...): a broadcast view when every plan has the same rows (a constant
            reference; plans of one reference share its arrays), else stacked."""
            a0 = get(p0)
            if all(get(p) is a0 or np.array_equal(get(p), a0) for p in plans[1:]):
                return np.broadcast_to(a0[:, None], (a0.shape[0], B, *a0.shape[1:]))
            return stack(get)

        rows = {f: stack(lambda p, f=f: getattr(p, f)) for f in ("noise_q", "noise_qd")}
        ref_rows = tuple(shared(lambda p, f=f: getattr(p.ref, f)) for f in ("pos", "vel", "acc"))
        changes = set().union(*(p.load_changes() for p in plans))
        neg_load = {k: -np.stack([p.load[k] for p in plans]) for k in changes}
        if any(p.applied is not None for p in plans):
            off = np.stack([p.applied if p.applied is not None else np.zeros(p.load.shape[1])
                            for p in plans])  # fmt: skip
            neg_load = {k: v + off for k, v in neg_load.items()}
    effected = None
    if any(c.nonideal.any_on for c in cfgs):  # measurement/command-side effects wrap the call
        ectx = EffectContext(cfgs[0].physics.control_period, pm.TORQUE_LIMITS_ARM.copy(),
                             stepper.qpos)  # fmt: skip
        effected = nonideal.wrap(ctrl, cfgs, ectx, p0.n, batched)
        if effected is not None:
            effected.reset((B, 3) if batched else (3,))
            ctrl = effected
    if callable(getattr(on_step, "bind", None)):  # e.g. the live stream: reads the stepper
        on_step.bind(stepper=stepper, controller=ctrl, plan=p0, model=models[0], config=cfgs[0])
    res = run_loop(
        stepper, ctrl, p0.t, rows["noise_q"], rows["noise_qd"], *ref_rows, neg_load,
        cfgs[0].max_qd, state_slices(models[0])["ctrl"], on_step,
    )  # fmt: skip
    recs = []
    seen = effected.seen() if effected is not None else None
    for i, (cfg, plan) in enumerate(zip(cfgs, plans, strict=True)):
        k = int(res.k_end[i])
        sig = {name: buf[i, :k] for name, buf in res.signals.items()}
        rows = None if seen is None else tuple(a[i, :k] for a in seen)
        recs.append(
            finish(cfg, plan, models[i], stepper.state[i, :k], stepper.tau[i, :k], sig,
                   res.status[i], res.messages[i], meta, seen=rows)
        )  # fmt: skip
    if res.exc is not None:
        raise EpisodeAborted(recs) from res.exc
    return recs if measure is None else _measured(recs, measure)


#: A batch group of at least ``LANES * LANE_MIN_EPISODES`` episodes runs as this many lanes,
#: each on its own Python thread with its own ``mujoco.batch.Batch`` and a share of the
#: threads. The engine releases the GIL while it steps, so while one lane's Python (controller,
#: noise, records) runs, the other lane's physics does: no step waits at the barrier of one
#: shared ``Batch``, though each lane still pays its own Python between its steps.
LANES = 2
#: Fewest episodes a lane of a split group gets. A smaller group runs as one lane on all the
#: threads: with few episodes a lane's physics between two steps is shorter than its Python,
#: and two lanes then mostly wait for the GIL and for each other's wake-up. Measured on 2 cores
#: (5 s joint-space episodes, µs per control step, one lane on 2 threads against two lanes):
#: PD+G on the realistic preset, 6 episodes 78 against 179, 16: 174 against 182, 32: 291
#: against 312, 64: 575 against 578; the paper's ISMC, 32: 202 against 237, 64: 382 against
#: 355 (``python -m experiments.benchmark``'s batch/floor is a group of 64).
LANE_MIN_EPISODES = 32


def _run_lanes(
    cfgs: list[EpisodeConfig],
    models: list[mujoco.MjModel],
    resolved: list[tuple[ControllerSpec, dict]],
    *,
    engine: Engine,
    nthread: int,
    measure: Callable[[Recording], Any] | None = None,
) -> list[Any]:
    """Plan and run a batch group (validated configs, with their resolved controller spec and
    parameters), split into up to :data:`LANES` lanes of :data:`LANE_MIN_EPISODES` or more run
    side by side; each lane plans its own episodes (the noise of a seed is drawn once and
    shared: :func:`~puma_ismc.episode.plan.plan_episode`), applies ``measure`` (if given) to its
    recordings as soon as its loop ends, while the other lanes may still step, and then hands
    its threads to the last lane still stepping (:class:`ThreadShare`).
    The closed form, numpy under the GIL, runs as one lane. The episodes' arrays do not depend
    on how the group is split: each is computed elementwise. Each lane runs in a copy of the
    caller's context (``np.errstate`` included)."""
    spec = resolved[0][0]
    if not spec.batchable:
        warnings.warn(
            f"controller {spec.name} handles (3,) arrays only (no `batchable = True`): its "
            f"{len(cfgs)} episodes run one by one inside the batch",
            BatchModeWarning,
            stacklevel=3,
        )
    threads = nthread if nthread > 0 else os.cpu_count() or 1
    fits = max(1, len(cfgs) // LANE_MIN_EPISODES)
    lanes = min(LANES, threads, fits) if engine == "mujoco" else 1
    if lanes == 1:
        plans = [plan_episode(c, resolved=r) for c, r in zip(cfgs, resolved, strict=True)]
        return _run_group(cfgs, plans, models, batched=True, engine=engine, nthread=nthread,
                          measure=measure)  # fmt: skip
    # every lanes-th episode: a group is often sorted by a magnitude that sets the cost of its
    # physics (friction, say), and the lanes should take as long as each other
    parts = [np.arange(i, len(cfgs), lanes) for i in range(lanes)]
    shares = [threads // lanes + (i < threads % lanes) for i in range(lanes)]
    stop = threading.Event()
    share = ThreadShare(lanes)  # the last lane stepping takes the threads of those that ended

    def interrupt(k: int) -> None:
        """Ctrl-C reaches the main thread only: the lanes stop at their next step."""
        if stop.is_set():
            raise KeyboardInterrupt

    def lane(ix: np.ndarray, nth: int) -> list[Any]:
        pick = ix.tolist()
        try:
            return _run_group(
                [cfgs[i] for i in pick],
                [plan_episode(cfgs[i], resolved=resolved[i]) for i in pick],
                [models[i] for i in pick],
                batched=True, engine=engine, nthread=nth, on_step=interrupt, measure=measure,
                share=share,
            )  # fmt: skip
        except EpisodeAborted:
            raise  # its steps are kept; the other lanes finish theirs
        except BaseException:
            stop.set()  # failed outside the loop (no steps to keep): the others stop too
            raise
        finally:  # its recordings measured too: its threads are free
            share.release(nth)

    with ThreadPoolExecutor(lanes, thread_name_prefix="puma-ismc-lane") as pool:
        futures = [
            pool.submit(contextvars.copy_context().run, lane, ix, nth)
            for ix, nth in zip(parts, shares, strict=True)
        ]
        cause: BaseException | None = None
        try:
            wait(futures)
        except BaseException as exc:  # Ctrl-C (or another signal's exception) while waiting
            stop.set()
            wait(futures)
            cause = exc
    recs: list[Recording] = [None] * len(cfgs)  # type: ignore[list-item]  # filled below
    for ix, f in zip(parts, futures, strict=True):
        try:
            got = f.result()
        except EpisodeAborted as exc:
            got = exc.recordings  # a lane's every episode, cut where it stopped
            cause = cause or exc.__cause__
        for i, r in zip(ix.tolist(), got, strict=True):  # back in the order of cfgs
            recs[i] = r
    if cause is not None:  # even if every lane had finished: the caller asked to stop
        # (a lane that finished has measured its recordings: the others' are carried)
        raise EpisodeAborted([r for r in recs if isinstance(r, Recording)]) from cause
    return recs


def _measured(recs: list[Recording], measure: Callable[[Recording], Any]) -> list[Any]:
    """``measure`` of each recording, in order; each recording is dropped once measured."""
    recs.reverse()
    out = []
    while recs:
        out.append(measure(recs.pop()))
    return out


def _check_engine(engine: str, cfgs: Sequence[EpisodeConfig]) -> None:
    from puma_ismc.exceptions import ConfigError

    if engine not in ENGINES:
        raise ConfigError(f"engine = {engine!r}: must be one of {', '.join(ENGINES)}")
    nonideal.check_engine(cfgs, engine)
    if engine == "closed_form":
        for c in cfgs:
            v = c.variation
            if v.payload_mass != 0.0 or v.mass_scale != 1.0:
                raise ConfigError(
                    f"{c.name}: variation = payload {v.payload_mass} kg, mass scale "
                    f"{v.mass_scale}: the closed form is Table 1's nominal arm; use the MuJoCo "
                    "engine for model variations"
                )


def run_episode(
    cfg: EpisodeConfig,
    model: mujoco.MjModel | None = None,
    *,
    controller: Any = None,
    engine: Engine = "mujoco",
    on_step: Callable[[int], None] | None = None,
) -> Recording:
    """Simulate one episode and return its recording.

    ``model`` (optional): a compiled plant to reuse; it must already carry ``cfg.variation``
    and ``cfg``'s plant-side non-idealities (``prepare_plant(cfg)`` makes such a plant).
    ``controller`` (optional): a controller instance to run instead of ``cfg.controller``.
    ``engine``: "mujoco" or "closed_form" (the paper's eq. 24 with RK4 in numpy).
    ``on_step(k)``, if given, is called after step k. If the controller or ``on_step`` raises
    (or Ctrl-C), :class:`EpisodeAborted` carries the steps that completed.
    """
    _check_engine(engine, [cfg])
    spec: ControllerSpec | None = None
    if controller is not None:
        spec = instance_spec(controller)
        # a built-in instance knows its complete parameters; a user's instance is what it is
        params = dict(getattr(controller, "params", None) or {}) if spec.builtin else {}
        cfg = dataclasses.replace(cfg, controller=ControllerConfig(spec.name, params))
        bind = getattr(controller, "bind", None)
        if callable(bind):  # the same facts a controller built by name gets
            bind(context(cfg))
    plan = plan_episode(cfg, spec=spec)
    models = _plants([cfg], model)
    return _run_group(
        [cfg], [plan], models, batched=False, engine=engine, controller=controller, on_step=on_step
    )[0]


def run_batch(
    cfgs: Sequence[EpisodeConfig],
    *,
    nthread: int = 0,
    engine: Engine = "mujoco",
    progress: Callable[[int], None] | None = None,
    measure: Callable[[Recording], Any] | None = None,
) -> list[Any]:
    """Run every episode of ``cfgs``; returns their recordings in the same order.

    ``nthread``: threads in all (0: all cores), shared by the :data:`LANES` lanes that run each
    group side by side. ``progress(n_done)`` is called as groups finish. ``measure``
    (optional): a function of a recording whose value is returned instead of the recording;
    each lane measures its episodes as soon as its loop ends, side by side with the lanes still
    stepping, and drops them (a study that keeps a few numbers an episode needs no more); an
    :class:`EpisodeAborted` then carries the recordings that were not measured. Every config is
    validated before any simulation. If a group raises (or Ctrl-C), :class:`EpisodeAborted`
    carries the recordings of the finished groups and the steps that completed in the running
    one: a lane whose controller raises while stepping stops there and the other lane finishes
    its episodes; a lane that fails before its loop (a controller's ``reset``, say) stops the
    others and its exception comes out as it is; Ctrl-C stops every lane at its next step.
    """
    cfgs = list(cfgs)
    _check_engine(engine, cfgs)
    groups: dict[tuple, list[int]] = {}
    resolved = []
    for i, c in enumerate(cfgs):
        resolved.append(validate(c))  # the controller resolved once: the lanes plan with it
        groups.setdefault(group_key(c, *resolved[-1]), []).append(i)
    out: list[Any] = [None] * len(cfgs)
    done = 0
    for idx in groups.values():
        sub = [cfgs[i] for i in idx]
        try:
            recs = _run_lanes(
                sub, _plants(sub, None), [resolved[i] for i in idx], engine=engine,
                nthread=nthread, measure=measure,
            )  # fmt: skip
        except EpisodeAborted as exc:
            done_recs = [r for r in out if r is not None] if measure is None else []
            kept = done_recs + exc.recordings
            raise EpisodeAborted(kept) from exc.__cause__
        for i, r in zip(idx, recs, strict=True):
            out[i] = r
        done += len(idx)
        if progress is not None:
            progress(done)
    return out
