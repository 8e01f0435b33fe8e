"""Steppers: the physics behind the one control loop, for one episode or a batch.

A stepper exposes live arrays of the true state and of the inputs the loop writes, records the
state that goes into each step, steps one control period and records the applied torque:

* ``qpos``, ``qvel`` (rad, rad/s): the true joint state, shape (nq,) for one episode or
  (B, nq) for a batch; ``ctrl`` (N·m): the commanded torque; ``qfrc`` (N·m): the applied
  generalised force, −τ_l;
* ``state`` (B, n, nstate) and ``tau`` (B, n, nu): the recorded rows (B = 1 for one episode);
* ``advance(k)``: record state row k, step, record the applied torque of step k;
* ``warnings()``: MuJoCo's bad-state warnings so far, per episode, shape (B,);
* ``keep(alive)``: from now on, step only the episodes where ``alive`` is True;
* ``poll()`` (optional; the loop calls it between steps now and then): :class:`BatchStepper`
  takes the threads that the other lanes of its group have handed back (:class:`ThreadShare`).

:class:`MjDataStepper` runs one ``MjData``, :class:`BatchStepper` a ``mujoco.batch.Batch``,
and :class:`ClosedFormStepper` integrates the paper's closed form (eq. 24) with RK4 in numpy,
the way the paper's results would be produced without an engine.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.episode.plan import Plan
from puma_ismc.episode.plant import BAD_STATE_WARNINGS, STATE_SPEC, spec_columns, state_slices


class MjDataStepper:
    """One episode on one ``MjData``."""

    batched = False

    def __init__(self, m: mujoco.MjModel, plan: Plan):
        d = mujoco.MjData(m)
        d.qpos[:] = plan.q0
        d.qvel[:] = plan.qd0
        mujoco.mj_forward(m, d)
        self.m, self.d = m, d
        self.qpos, self.qvel, self.ctrl, self.qfrc = d.qpos, d.qvel, d.ctrl, d.qfrc_applied
        self.state = np.empty((1, plan.n, mujoco.mj_stateSize(m, STATE_SPEC)))
        self.tau = np.empty((1, plan.n, m.nu))
        # one view per row, made once: MuJoCo takes a row view made in advance in half the
        # time of one made by indexing at the call (≈ 0.4 against 0.9 µs)
        rows, taus, force = list(self.state[0]), self.tau[0], d.actuator_force
        get_state, step, substeps = mujoco.mj_getState, mujoco.mj_step, plan.substeps
        self._warnings = [d.warning[i] for i in BAD_STATE_WARNINGS]

        def advance(k: int) -> None:
            get_state(m, d, rows[k], STATE_SPEC)
            step(m, d, substeps)
            taus[k] = force

        self.advance = advance

    def warnings(self) -> np.ndarray:
        return np.array([sum(w.number for w in self._warnings)])

    def keep(self, alive: np.ndarray) -> None:
        """One episode: the loop stops when it ends."""


class ThreadShare:
    """The threads of a batch group's lanes (:func:`puma_ismc.episode.run_batch`). A lane that
    ends hands its threads back; the last lane still stepping takes them all and steps its
    episodes on them from its next :meth:`BatchStepper.poll` on. Lanes take as long as each
    other only on average: on a shared machine one often ends a tenth of a second or more
    before the other (up to 0.6 s of a 3 s tuning batch, measured), and its core would sit idle
    while the other lane finishes alone."""

    def __init__(self, lanes: int):
        self._lock = threading.Lock()
        self._running, self._spare = lanes, 0

    def release(self, nthread: int) -> None:
        """A lane has ended: its ``nthread`` threads are free."""
        with self._lock:
            self._running -= 1
            self._spare += nthread

    def take(self) -> int:
        """The free threads, for the last lane still running (once); 0 for any other."""
        if self._running != 1 or not self._spare:  # the common case, read without the lock
            return 0
        with self._lock:
            n, self._spare = self._spare, 0
            return n


class BatchStepper:
    """B episodes on one ``mujoco.batch.Batch`` (``nthread`` threads, 0: all cores); the
    episodes may have different plants of the same sizes (``set_models``). With a ``share``,
    :meth:`poll` moves the episodes to a batch on more threads once the group's other lanes
    have ended: each simulation is its state row, so the new batch steps on from the rows and
    gives the same bits (``mujoco.batch`` is bit-identical at any thread count)."""

    batched = True

    def __init__(
        self,
        models: Sequence[mujoco.MjModel],
        plans: Sequence[Plan],
        nthread: int = 0,
        share: ThreadShare | None = None,
    ):
        from mujoco.batch import Batch

        B, m = len(plans), models[0]
        batch = Batch(m, nsim=B, nthread=nthread)
        if any(mi is not m for mi in models):
            batch.set_models(list(models))
        self.qpos, self.qvel = batch.bind("qpos"), batch.bind("qvel")
        self.ctrl, self.qfrc = batch.bind("ctrl"), batch.bind("qfrc_applied")
        self.qpos[:] = np.stack([p.q0 for p in plans])
        self.qvel[:] = np.stack([p.qd0 for p in plans])
        batch.forward()
        self.batch, self._models, self._share = batch, models, share
        n, substeps = plans[0].n, plans[0].substeps
        cols = spec_columns(m, STATE_SPEC, int(mujoco.mjtState.mjSTATE_INTEGRATION))
        # stored time-major, (n, B, ...), so that each step writes one contiguous block; the
        # (B, n, ...) views of the interface index the same memory
        rows, taus = np.empty((n, B, len(cols))), np.empty((n, B, m.nu))
        self.state, self.tau = rows.swapaxes(0, 1), taus.swapaxes(0, 1)
        if len(cols) and (np.diff(cols) == 1).all():  # a slice copies without a temporary
            cols = slice(int(cols[0]), int(cols[-1]) + 1)
        # the simulations to step (None: every one) and the batch on more threads once grown
        # (:meth:`poll`), in cells rather than on self: a closure over self would make a
        # reference cycle that keeps the batch's arrays until a full GC
        self._ids: list[np.ndarray | None] = [None]
        self._grown: list = [None]
        ids, grown = self._ids, self._grown
        state, force = batch.state, batch.bind("actuator_force")
        live = state[:, cols] if isinstance(cols, slice) else None  # a view, made once

        def advance(k: int) -> None:
            rows[k] = live if live is not None else state[:, cols]
            if grown[0] is None:
                batch.step(ids[0], nstep=substeps)
                taus[k] = force
            else:  # the same rows, stepped on the grown batch
                big, big_state, big_force = grown[0]
                big_state[...] = state
                big.step(ids[0], nstep=substeps)
                state[...] = big_state
                taus[k] = big_force

        self.advance = advance

    def poll(self) -> None:
        """Between two steps: take the threads the group's ended lanes handed back, if any."""
        extra = self._share.take() if self._share is not None else 0
        if not extra:
            return
        from mujoco.batch import Batch

        self._share = None
        old = self.batch
        big = Batch(old.model, nsim=old.nsim, nthread=old.nthread + extra)
        if any(mi is not old.model for mi in self._models):
            big.set_models(list(self._models))
        big.state[...] = old.state
        self._grown[0] = (big, big.state, big.bind("actuator_force"))

    def warnings(self) -> np.ndarray:
        w = self.batch.warning[:, list(BAD_STATE_WARNINGS), 1].sum(axis=1)
        if self._grown[0] is not None:
            w = w + self._grown[0][0].warning[:, list(BAD_STATE_WARNINGS), 1].sum(axis=1)
        return w

    def keep(self, alive: np.ndarray) -> None:
        self._ids[0] = None if alive.all() else np.nonzero(alive)[0]


class ClosedFormStepper:
    """The paper's closed form, M(q) q̈ = τ − C(q, q̇)q̇ − G(q) with τ = sat(τ_cmd) + qfrc (eq. 24,
    τ_l subtracted), integrated with classic RK4 at ``timestep`` in numpy, one episode or a
    batch (``batched``). Its rows use the MuJoCo state layout of ``m`` (warmstart 0)."""

    def __init__(self, m: mujoco.MjModel, plans: Sequence[Plan], h: float, batched: bool):
        self.batched = batched
        q0, qd0 = np.stack([p.q0 for p in plans]), np.stack([p.qd0 for p in plans])
        if not batched:
            q0, qd0 = q0[0], qd0[0]
        self.qpos, self.qvel = q0.astype(float), qd0.astype(float)
        self.ctrl, self.qfrc = np.zeros_like(self.qpos), np.zeros_like(self.qpos)
        B, n, substeps = len(plans), plans[0].n, plans[0].substeps
        self.state = np.zeros((B, n, mujoco.mj_stateSize(m, STATE_SPEC)))
        self.tau = np.empty((B, n, m.nu))
        sl = state_slices(m)
        lim = pm.TORQUE_LIMITS[: m.nu]
        q, qd = self.qpos, self.qvel

        def acc(q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
            """q̈ from eq. 24 (rad/s²), τ net of the load (N·m); (3,) or (B, 3)."""
            return np.linalg.solve(pm.mass_matrix(q), (tau - pm.bias(q, qd))[..., None])[..., 0]

        state, taus, ctrl, qfrc = self.state, self.tau, self.ctrl, self.qfrc  # no cycle via self

        def advance(k: int) -> None:
            row = state[:, k]
            row[:, sl["time"]] = k * substeps * h
            row[:, sl["qpos"]], row[:, sl["qvel"]] = q, qd
            row[:, sl["ctrl"]], row[:, sl["qfrc_applied"]] = ctrl, qfrc
            tau = np.minimum(np.maximum(ctrl, -lim), lim)  # the actuators' ctrlrange
            taus[:, k] = tau
            net = tau + qfrc
            for _ in range(substeps):
                k1v, k1a = qd.copy(), acc(q, qd, net)
                k2v = qd + 0.5 * h * k1a
                k2a = acc(q + 0.5 * h * k1v, k2v, net)
                k3v = qd + 0.5 * h * k2a
                k3a = acc(q + 0.5 * h * k2v, k3v, net)
                k4v = qd + h * k3a
                k4a = acc(q + h * k3v, k4v, net)
                q[...] = q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
                qd[...] = qd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)

        self.advance = advance

    def warnings(self) -> np.ndarray:
        return np.zeros(self.state.shape[0], int)

    def keep(self, alive: np.ndarray) -> None:
        """Every episode keeps integrating; the loop cuts the ended ones' rows."""
