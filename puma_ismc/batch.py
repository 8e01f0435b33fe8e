"""Many episodes at once: ``mujoco.batch`` for the physics, one vectorised controller for all.

Episodes may differ in seed, gains, loads, initial state, reference parameters and model
variation; they are grouped by what must be shared (controller kind and switching function,
space, physics settings, duration), and each group runs as one :class:`mujoco.batch.Batch`.
The controllers are the single-episode classes, called on (B, 3) arrays: the same elementwise
code, so for the same config and seed a batched episode's arrays equal ``run_episode``'s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from mujoco.batch import Batch

from puma_ismc.config import EpisodeConfig
from puma_ismc.controllers import Controller
from puma_ismc.disturbances import ModelVariation, build_plant
from puma_ismc.episode import (
    BAD_STATE_WARNINGS,
    GAIN_FIELDS,
    STATE_SPEC,
    Plan,
    Recording,
    divergence_message,
    finish,
    make_controller,
    plan_episode,
    prepare_plant,
    spec_columns,
)


def group_key(cfg: EpisodeConfig) -> tuple:
    """Episodes with equal keys can share a batch."""
    c = cfg.controller
    return (
        c.kind, c.switching, c.gravity_at, c.alpha, cfg.space, cfg.physics, cfg.duration, cfg.max_qd
    )  # fmt: skip


def batched_controller(cfgs: Sequence[EpisodeConfig]) -> Controller:
    """One controller for the whole group, with per-episode gains as (B, 1) arrays."""
    gains = {f: np.array([[getattr(c.controller, f)] for c in cfgs]) for f in GAIN_FIELDS}
    return make_controller(cfgs[0], gains)


def run_batch(
    cfgs: Sequence[EpisodeConfig],
    *,
    nthread: int = 0,
    progress: Callable[[int], None] | None = None,
) -> list[Recording]:
    """Run every episode of ``cfgs``; returns their recordings in the same order.

    ``nthread``: threads of the batch (0: all cores). ``progress(n_done)`` is called as groups
    finish.
    """
    cfgs = list(cfgs)
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cfgs):
        groups.setdefault(group_key(c), []).append(i)
    plans = [plan_episode(c) for c in cfgs]  # validates every config before any simulation
    out: list[Recording | None] = [None] * len(cfgs)
    done = 0
    for idx in groups.values():
        recs = _run_group([cfgs[i] for i in idx], [plans[i] for i in idx], nthread)
        for i, r in zip(idx, recs, strict=True):
            out[i] = r
        done += len(idx)
        if progress is not None:
            progress(done)
    return out  # type: ignore[return-value]


def _plants(cfgs: Sequence[EpisodeConfig]) -> list[mujoco.MjModel]:
    cache: dict = {}
    models = []
    for c in cfgs:
        key = (c.variation.payload_mass, c.variation.mass_scale)
        if key not in cache:
            cache[key] = prepare_plant(c, build_plant(ModelVariation(*key)))
        models.append(cache[key])
    return models


def _run_group(cfgs, plans, nthread: int) -> list[Recording]:
    B = len(cfgs)
    models = _plants(cfgs)
    m = models[0]
    batch = Batch(m, nsim=B, nthread=nthread)
    if any(mi is not m for mi in models):
        batch.set_models(models)
    n, substeps = plans[0].n, plans[0].substeps
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    ctrl_b, qfrc = batch.bind("ctrl"), batch.bind("qfrc_applied")
    force = batch.bind("actuator_force")
    qpos[:] = np.stack([p.q0 for p in plans])
    qvel[:] = np.stack([p.qd0 for p in plans])
    batch.forward()

    def stack(get: Callable[[Plan], np.ndarray]) -> np.ndarray:
        """(n, B, ...) from each plan's (n, ...) array."""
        return np.stack([get(p) for p in plans], axis=1)

    t = plans[0].t
    nq, nqd = stack(lambda p: p.noise_q), stack(lambda p: p.noise_qd)
    neg_load = -stack(lambda p: p.load)
    ref_pos, ref_vel, ref_acc = (
        stack(lambda p, f=f: getattr(p.ref, f)) for f in ("pos", "vel", "acc")
    )
    changes = set().union(*(p.load_changes() for p in plans))

    ctrl = batched_controller(cfgs)
    ctrl.reset((B, 3))
    # (B, n, ...) so that each episode's rows are contiguous at the end
    E, S, TAU0 = (np.empty((B, n, 3)) for _ in range(3))
    TAU = np.empty((B, n, m.nu))
    cols = spec_columns(m, STATE_SPEC, int(mujoco.mjtState.mjSTATE_INTEGRATION))
    STATE = np.empty((B, n, len(cols)))
    state = batch.state
    bad = list(BAD_STATE_WARNINGS)
    max_qd = cfgs[0].max_qd
    alive = np.ones(B, bool)
    k_end = np.full(B, n)
    messages = [""] * B
    ids = None  # all simulations

    for k in range(n):
        u = ctrl(t[k], qpos + nq[k], qvel + nqd[k], ref_pos[k], ref_vel[k], ref_acc[k])
        if ids is None:
            ctrl_b[:] = u
        else:
            ctrl_b[ids] = u[ids]
        if k in changes:
            qfrc[alive] = neg_load[k][alive]
        STATE[:, k] = state[:, cols]
        E[:, k] = ctrl.e
        S[:, k] = ctrl.s
        TAU0[:, k] = ctrl.tau0
        batch.step(ids, nstep=substeps)
        TAU[:, k] = force
        if k % 10 == 9:
            warn = batch.warning[:, bad, 1].sum(axis=1)
            qd_max = np.abs(qvel).max(axis=1)
            newly = alive & ~((qd_max < max_qd) & (warn == 0))
            if newly.any():
                for i in np.nonzero(newly)[0]:
                    k_end[i] = k + 1
                    messages[i] = divergence_message(t[k], qd_max[i], max_qd, int(warn[i]))
                alive &= ~newly
                if not alive.any():
                    break
                ids = np.nonzero(alive)[0]

    recs = []
    for i, (cfg, plan) in enumerate(zip(cfgs, plans, strict=True)):
        sl = slice(0, int(k_end[i]))
        status = "ok" if not messages[i] else "diverged"
        rows = (STATE[i, sl], E[i, sl], S[i, sl], TAU0[i, sl], TAU[i, sl])
        recs.append(finish(cfg, plan, models[i], *rows, status, messages[i]))
    return recs


__all__ = ["batched_controller", "group_key", "run_batch"]
