"""The one control loop, shared by single episodes, batches and the closed-form simulation.

Per control step (zero-order hold, 1 kHz by default) it adds the pre-drawn noise to the true
state, calls the controller with the measurement and the reference, commands the torque (the
engine clamps it to the paper's limits through ``ctrlrange``), sets the load in
``qfrc_applied`` (the plant sees τ − τ_l) where it changes, records the controller's
``signals()``, and advances the stepper. A torque of the wrong shape ends the episode with
status "error" at once. Every ``CHECK_EVERY`` steps (25 ms at 1 kHz) it checks each episode: a
torque that is not finite ends it with status "error" at the step that produced it; |q̇| above
``max_qd`` or a MuJoCo bad-state warning ends it as "diverged".

Arrays are (3,) per step for one episode and (B, 3) for a batch: the same code runs both.
"""

from __future__ import annotations

import time
import warnings as _warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from math import isfinite

import numpy as np
from numpy import ndarray

#: Steps between two health checks of the episodes (divergence, bad torques): one check costs
#: about 5 µs (a few numpy reductions), more than half a physics step of the arm.
CHECK_EVERY = 25
#: A control step slower than this (s, per episode: a batch's step divided by its episodes) on
#: average over SLOW_EVERY steps gets one warning naming the controller and the steps: ten
#: control periods at 1 kHz; a controller that slow could never run in real time, and a 10 s
#: episode would take over 100 s. One clock read per SLOW_EVERY steps, so the steps themselves
#: pay nothing.
SLOW_STEP_S = 0.01
#: Steps over which the slow-step check averages: a second of simulated time at 1 kHz, so that
#: a one-off stall of the machine (a page fault, another process) is not a slow controller.
SLOW_EVERY = 40 * CHECK_EVERY
#: The clock of the slow-step check (tests inject one).
clock = time.perf_counter


class SlowStepWarning(UserWarning):
    """A controller's steps take longer than :data:`SLOW_STEP_S` each."""


@dataclass
class LoopResult:
    """How far each episode got: ``k_end[i]`` steps completed, its status and message."""

    k_end: np.ndarray
    status: list[str]
    messages: list[str]
    signals: dict[str, np.ndarray] = field(default_factory=dict)  #: (B, n, ...) each
    exc: BaseException | None = None  #: what the controller or a callback raised, if anything


def _signal_buffers(sig: dict, B: int, n: int, batched: bool) -> dict[str, np.ndarray]:
    """(n, B, ...) zeros per signal: time-major, so that each step writes one block."""
    out = {}
    for name, value in sig.items():
        shape = np.shape(value)[1:] if batched else np.shape(value)
        out[str(name)] = np.zeros((n, B, *shape))
    return out


def run_loop(
    stepper,
    controller,
    t: np.ndarray,
    noise_q: np.ndarray,
    noise_qd: np.ndarray,
    ref_pos: np.ndarray,
    ref_vel: np.ndarray,
    ref_acc: np.ndarray,
    neg_load: dict[int, np.ndarray],
    max_qd: float,
    ctrl_cols: slice,
    on_step: Callable[[int], None] | None = None,
) -> LoopResult:
    """Run ``controller`` on ``stepper`` for ``len(t)`` control steps.

    ``noise_*`` and ``ref_*`` have one row per step, (n, 3) for one episode and (n, B, 3) for a
    batch; ``neg_load`` maps each step at which the load changes (and step 0) to −τ_l, (3,) or
    (B, 3) N·m; ``ctrl_cols`` locates ctrl in the stepper's state rows. Exceptions
    of the controller or of ``on_step`` (and Ctrl-C) are returned in ``exc``, with the steps
    that completed, so that the caller can keep them.
    """
    n = len(t)
    B = stepper.state.shape[0]
    batched = stepper.batched
    qpos, qvel, ctrl_buf, qfrc = stepper.qpos, stepper.qvel, stepper.ctrl, stepper.qfrc
    advance, expected = stepper.advance, stepper.ctrl.shape
    poll = getattr(stepper, "poll", None)  # a batch's: more threads when other lanes end
    get_signals = getattr(controller, "signals", None)
    bufs: dict[str, np.ndarray] | None = None
    res = LoopResult(np.full(B, n), ["ok"] * B, [""] * B)
    alive = np.ones(B, bool)

    def end(i: int, k_end: int, status: str, message: str) -> None:
        res.k_end[i], res.status[i], res.messages[i] = k_end, status, message
        alive[i] = False

    state, warnings = stepper.state, stepper.warnings
    add_reduce, max_reduce, absolute = np.add.reduce, np.maximum.reduce, np.abs

    def check(k: int, u) -> bool:
        """Health of each episode after step k; True when none is left."""
        if np.shape(u) != expected:
            for i in np.nonzero(alive)[0]:
                end(i, k, "error", _shape_message(k, t[k], u, expected))
            return True
        lo = max(0, k - CHECK_EVERY + 1)
        cmd = state[:, lo : k + 1, ctrl_cols]
        # quick test of every episode at once (a sum is finite only if its terms are; NaN fails
        # the comparison); the per-episode test below runs only when it fails
        if (
            isfinite(add_reduce(cmd, axis=None))
            and float(max_reduce(absolute(qvel), axis=None)) < max_qd
            and not warnings().any()
        ):
            return False
        finite = np.isfinite(cmd).all(axis=2)  # (B, steps)
        qd_max = np.abs(qvel).reshape(B, -1).max(axis=1)
        warn = warnings()
        for i in np.nonzero(alive)[0]:
            if not finite[i].all():
                j = lo + int(np.argmin(finite[i]))
                # the controller's fault if the state it was given was finite; from a blown-up
                # state any controller returns NaN, and that is a divergence
                if np.isfinite(state[i, j, : ctrl_cols.start]).all():
                    end(i, j, "error", _finite_message(j, t[j], cmd[i, j - lo]))
                    continue
            if not (qd_max[i] < max_qd and warn[i] == 0):  # NaN fails the test too
                end(i, k + 1, "diverged", _divergence_message(t[k], qd_max[i], max_qd, warn[i]))
        if not alive.all():
            stepper.keep(alive)
        return not alive.any()

    # Per-step rows as lists of views (or floats): a list index costs a tenth of an array index
    ts = t.tolist()
    rows_q, rows_qd = list(noise_q), list(noise_qd)
    rows_pos, rows_vel, rows_acc = list(ref_pos), list(ref_vel), list(ref_acc)
    loads = {k: row for k, row in neg_load.items() if k < n}
    dst: list[tuple[str, np.ndarray]] = []  # (signal, (n, ...) view of its buffer)
    k = 0
    call = controller.__call__  # a bound method: calling it skips the type's call slot
    t_block, slow = clock(), False
    try:
        for k in range(n):
            u = call(ts[k], qpos + rows_q[k], qvel + rows_qd[k], rows_pos[k], rows_vel[k],
                     rows_acc[k])  # fmt: skip
            # a torque of another shape would broadcast silently into ctrl: test every step
            # (an ndarray's shape is a cheap tuple compare; anything else takes np.shape)
            if u.shape != expected if u.__class__ is ndarray else np.shape(u) != expected:
                check(k, u)
                break
            ctrl_buf[...] = u  # (an Ellipsis write skips building a slice)
            if k in loads:
                qfrc[...] = loads[k]
            if get_signals is not None:
                sig = get_signals()
                if bufs is None:
                    bufs = _signal_buffers(sig, B, n, batched)
                    dst = [(name, buf[:, 0] if not batched else buf)
                           for name, buf in bufs.items()]  # fmt: skip
                for name, rows in dst:
                    rows[k] = sig[name]
            advance(k)
            if on_step is not None:
                on_step(k)
            if k % CHECK_EVERY == CHECK_EVERY - 1:
                if k % SLOW_EVERY == SLOW_EVERY - 1:
                    now = clock()
                    per_step = (now - t_block) / (SLOW_EVERY * B)  # one episode's step
                    if not slow and per_step > SLOW_STEP_S:
                        slow = True
                        _warnings.warn(_slow_message(controller, k, per_step), SlowStepWarning,
                                       stacklevel=2)  # fmt: skip
                    t_block = now
                if check(k, u):
                    break
                if poll is not None:
                    poll()
        else:
            if n % CHECK_EVERY:  # the last, partial block of steps
                check(n - 1, u)
    except BaseException as exc:  # keep what ran, so that logs can be finalized
        kind = "interrupted" if isinstance(exc, KeyboardInterrupt) else "error"
        msg = f"{kind} at t = {t[k]:.3f} s (step {k}): {type(exc).__name__}: {exc}"
        for i in np.nonzero(alive)[0]:
            end(i, k, kind, msg)  # step k did not complete
        res.exc = exc
    res.signals = {name: buf.swapaxes(0, 1) for name, buf in (bufs or {}).items()}
    return res


def _slow_message(controller, k: int, per_step: float) -> str:
    inner = getattr(controller, "controllers", None)  # one instance per episode in a batch
    name = type(inner[0] if inner else controller).__name__
    return (
        f"controller {name}: steps {k - SLOW_EVERY + 1}–{k} took {per_step * 1e3:.1f} ms each "
        f"(an episode's step; budget {SLOW_STEP_S * 1e3:g} ms)"
    )


def _shape_message(k: int, t: float, u, expected: tuple) -> str:
    return (
        f"error at t = {t:.3f} s (step {k}): the controller returned a torque of shape "
        f"{np.shape(u)}, expected {expected} (N·m per joint)"
    )


def _finite_message(k: int, t: float, u: np.ndarray) -> str:
    return (
        f"error at t = {t:.3f} s (step {k}): the controller returned a non-finite torque "
        f"{np.array2string(np.asarray(u), precision=4)} N·m"
    )


def _divergence_message(t: float, qd_max: float, bound: float, warnings: int) -> str:
    """(The warnings are MuJoCo's bad qpos/qvel/qacc; the closed form has none.)"""
    return (
        f"diverged at t = {t:.3f} s: max |q̇| = {qd_max:.3g} rad/s (bound {bound:g}), "
        f"MuJoCo bad-state warnings {int(warnings)}"
    )
