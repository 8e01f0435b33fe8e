"""The engine's floor under a set of recorded episodes, for the benchmark's ratios.

The floor is ``mujoco.rollout`` of the episodes' own plants, from their own first state, with
the inputs each recorded step gave the engine (``ctrl`` and ``qfrc_applied``: the commanded
torque, the load and a non-ideality's applied force), each held over its control period, open
loop. It therefore runs the very steps the episodes ran (the same trajectory, bit for bit:
:meth:`Floor.replays` checks it), without what the harness adds around them (the controller,
the noise, the non-idealities' wrappers, the records). A floor that left out the load or the
friction's applied force would run another trajectory, whose cost can differ (a joint held by
MuJoCo's friction constraint, say), and its ratio would not compare like with like.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from puma_ismc.episode.plant import STATE_SPEC, state_slices

_S = mujoco.mjtState
#: What ``mujoco.rollout`` sets before each step: the recorded rows' ctrl and qfrc_applied.
CONTROL_SPEC = int(_S.mjSTATE_CTRL | _S.mjSTATE_QFRC_APPLIED)
FULL = int(_S.mjSTATE_FULLPHYSICS)


@dataclass(frozen=True)
class Inputs:
    """What the floor needs of one recording (not the recording itself, which is large)."""

    x0: np.ndarray  #: the full physics state going into step 0
    control: np.ndarray  #: (n, nu + nv): ctrl (N·m) and qfrc_applied (N·m) of each control step
    q_last: np.ndarray  #: qpos (rad) going into the last recorded step
    substeps: int  #: physics steps per control step


def inputs(rec, model: mujoco.MjModel) -> Inputs:
    """The floor's inputs from a recording of ``model`` (its ``state`` rows, STATE_SPEC)."""
    sl = state_slices(model)
    rows = np.asarray(rec.state)
    if len(rows) == 0:
        raise ValueError(f"{rec.name}: no recorded steps to replay")
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, rows[0], STATE_SPEC)
    x0 = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, d, x0, FULL)
    control = np.concatenate([rows[:, sl["ctrl"]], rows[:, sl["qfrc_applied"]]], axis=1)
    return Inputs(x0, control, rows[-1, sl["qpos"]].copy(), int(rec.meta["substeps"]))


class Floor:
    """One ``mujoco.rollout`` call of ``inputs`` (one per episode) on ``models`` (one per
    episode, or one for all) with ``nthread`` threads. Episodes that ended early are padded
    with their last inputs, so that the call keeps one length; the check reads each at its own
    end."""

    def __init__(self, models: Sequence[mujoco.MjModel], ins: Sequence[Inputs], nthread: int):
        subs = {i.substeps for i in ins}
        if len(subs) != 1:
            raise ValueError(f"episodes of different substeps {sorted(subs)} in one floor")
        self.substeps = subs.pop()
        self.lengths = [len(i.control) for i in ins]
        n = max(self.lengths)
        ctrl = np.stack([np.pad(i.control, ((0, n - len(i.control)), (0, 0)), mode="edge")
                         for i in ins])  # fmt: skip
        self.control = np.repeat(ctrl, self.substeps, axis=1)  # held over each control period
        self.x0 = np.stack([i.x0 for i in ins])
        self.q_last = [i.q_last for i in ins]
        self.model = list(models) if len(models) > 1 else models[0]
        self.datas = [mujoco.MjData(models[0]) for _ in range(max(1, nthread))]
        self.qpos = state_slices(models[0], FULL)["qpos"]

    @classmethod
    def of(cls, models: Sequence[mujoco.MjModel], recs: Sequence, nthread: int) -> Floor:
        """The floor of recordings ``recs``, each of its plant in ``models``."""
        return cls(models, [inputs(r, m) for r, m in zip(recs, models, strict=True)], nthread)

    def __call__(self) -> np.ndarray:
        """The rollout's states, (B, steps, FULLPHYSICS)."""
        state, _ = rollout.rollout(
            self.model, self.datas, self.x0, self.control, control_spec=CONTROL_SPEC
        )
        return state

    def replays(self) -> float:
        """Run once and return the largest |qpos − recorded qpos| (rad) at each episode's last
        recorded step: 0.0 when the floor ran the episodes' own trajectories."""
        state = self()
        worst = 0.0
        for i, (n, q) in enumerate(zip(self.lengths, self.q_last, strict=True)):
            if n < 2:
                continue
            # rollout's row j is the state after physics step j; the recording's row n − 1 is
            # the state going into control step n − 1, i.e. after physics step (n − 1)·sub − 1
            got = state[i, (n - 1) * self.substeps - 1, self.qpos]
            worst = max(worst, float(np.max(np.abs(got - q))))
        return worst
