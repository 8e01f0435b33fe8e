"""What an episode leaves behind: its recorded arrays, its controller's signals, its status.

The loop records only the MuJoCo state that goes into each step, the applied torque and the
controller's ``signals()``; :func:`finish` assembles the recording from those and from the plan,
and :class:`RecordedArrays` derives everything else (measurements, errors, task positions),
vectorised, the first time each is read.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.atomic import OutputError, atomic_path, describe_os_error
from puma_ismc.config import EpisodeConfig
from puma_ismc.controllers.base import matvec
from puma_ismc.episode.plan import Plan
from puma_ismc.episode.plant import STATE_SPEC, state_slices
from puma_ismc.provenance import versions
from puma_ismc.typed import to_dict


@dataclass(frozen=True)
class EpisodeTag:
    """What an episode is in its study, stated instead of read from its name.

    ``base`` names the study's episode that this run repeats (a seed, the noise-off twin, a
    Monte-Carlo draw, a sweep point or a long run of it); the base's first seed is the run whose
    files keep the base's name."""

    group: str = ""  #: the episodes compared together: a reference and start ("rest", "constant")
    base: str = ""  #: the base episode's name
    seed_index: int = 0  #: k of the seed ``cfg.seed + k``
    twin: bool = False  #: the noise-off twin of the base's first seed
    draw: int | None = None  #: index of the Monte-Carlo robustness draw
    start: str = ""  #: "rest" (at q0 at rest, off the reference), "path" (on it) or ""
    sweep: tuple[str, int] | None = None  #: (claim id, grid index) of a claim's parameter sweep
    long: bool = False  #: the long noise-off, load-off run of the literal reading

    @property
    def primary(self) -> bool:
        """The base's own first-seed run (the one whose files are written)."""
        return (self.seed_index == 0 and not self.twin and self.draw is None
                and self.sweep is None and not self.long)  # fmt: skip


#: Recorded arrays, each with one row per control step (names of the ``.npz`` files).
ARRAYS = (
    "t",  # s
    "q", "qd",  # true joint state, rad, rad/s
    "q_meas", "qd_meas",  # what the controller saw
    "q_ref", "qd_ref",  # joint reference (task space: IK of x_ref)
    "e", "ed",  # true tracking error and its rate in the controller's space (joint: rad, rad/s;
    #            task: x − x_d, m and m/s in eq. 25's frame)
    "e_meas", "ed_meas",  # the same from the measured q, q̇ (what the controller saw)
    "tau_cmd", "tau",  # commanded and applied (engine-clamped) torque, N·m
    "load",  # τ_l, N·m
    "x", "x_ref",  # wrist centre and its reference, m, eq. 25 frame
    "saturated",  # |tau_cmd| > limit, bool
    "state",  # MuJoCo state (STATE_SPEC) input of the step: time, q, q̇, warmstart, ctrl, load
)  # fmt: skip


@dataclass
class _Derivation:
    """What :class:`RecordedArrays` needs to derive its arrays: the episode's config, its plan
    (the noise and the reference) cut to the steps that ran, and the actuators' count. Each
    method computes a group of arrays together from the arrays ``a``, read through ``a`` so
    that each is computed once."""

    cfg: EpisodeConfig
    plan: Plan
    sl: slice
    nu: int

    def measured(self, a: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The true state plus the noise the controller saw."""
        p, sl = self.plan, self.sl
        return {"q_meas": a["q"] + p.noise_q[sl], "qd_meas": a["qd"] + p.noise_qd[sl]}

    def wrist(self, a: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Eq. 25 at the true q."""
        return {"x": pm.forward_kinematics(a["q"][:, :3])}

    def true_errors(self, a: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        x = a["x"] if self.cfg.space == "task" else None
        e, ed = errors(self.cfg, a["q"][:, :3], a["qd"][:, :3], self.plan, self.sl, x)
        return {"e": e, "ed": ed}

    def measured_errors(self, a: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        e, ed = errors(self.cfg, a["q_meas"][:, :3], a["qd_meas"][:, :3], self.plan, self.sl)
        return {"e_meas": e, "ed_meas": ed}

    def saturation(self, a: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"saturated": np.abs(a["tau_cmd"]) > pm.TORQUE_LIMITS[: self.nu]}


#: The arrays :class:`RecordedArrays` derives on first read, each with the method of
#: :class:`_Derivation` that computes it (and the others of its group).
DERIVED = {
    "q_meas": _Derivation.measured, "qd_meas": _Derivation.measured,
    "x": _Derivation.wrist,
    "e": _Derivation.true_errors, "ed": _Derivation.true_errors,
    "e_meas": _Derivation.measured_errors, "ed_meas": _Derivation.measured_errors,
    "saturated": _Derivation.saturation,
}  # fmt: skip


class RecordedArrays(Mapping[str, np.ndarray]):
    """An episode's arrays by name, in the order of :data:`ARRAYS`: the loop's rows and the
    plan's as they are, and the arrays derived from them (:data:`DERIVED`: the measurements,
    the errors, the wrist centre, saturation) computed the first time one is read, then kept.
    A study that reads a few arrays of many episodes (the tuning objective reads four) pays for
    those only. Each is computed as :func:`finish` always did, so its bits do not depend on
    when it is read. Pickled (to a Dask worker, say) as a plain dict of every array."""

    def __init__(self, stored: dict[str, np.ndarray], derive: _Derivation):
        self._arrays = stored
        self._derive: _Derivation | None = derive

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._arrays[name]
        except KeyError:
            if name not in DERIVED or self._derive is None:
                raise
        got = DERIVED[name](self._derive, self)
        self._arrays.update(got)
        if all(k in self._arrays for k in DERIVED):
            self._derive = None  # every array is here: the plan's noise can go
        return got[name]

    def __iter__(self) -> Iterator[str]:
        return iter(ARRAYS)  # the loop's and the plan's arrays are stored, the rest derived

    def __len__(self) -> int:
        return len(ARRAYS)

    def __contains__(self, name: object) -> bool:
        return name in ARRAYS

    def __reduce__(self):
        return dict, (dict(self.items()),)


#: Prefix of the controller's signals in a ``.npz`` (``signal.tau0``).
SIGNAL_PREFIX = "signal."


class ArraysByName:
    """Attribute access to ``self.arrays``: ``rec.q`` is ``rec.arrays["q"]``."""

    arrays: Mapping[str, np.ndarray]

    def __getattr__(self, key: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][key]
        except KeyError:
            raise AttributeError(key) from None


@dataclass
class Recording(ArraysByName):
    """The recorded arrays of one episode plus what produced them.

    ``signals`` holds the controller's own recorded states (``signals()``), one row per step,
    e.g. the ISMC's ``s`` and ``tau0``; it is empty for a controller without signals.

    ``tag`` says what the episode is in the study that ran it (:class:`EpisodeTag`): its name
    only identifies it.

    ``t``, ``q_ref``, ``qd_ref`` and ``x_ref`` are read-only views of arrays that every episode
    of the same reference shares (computed once); copy them to change them.
    """

    name: str
    config: EpisodeConfig
    arrays: Mapping[str, np.ndarray]  #: a :class:`RecordedArrays` as :func:`finish` makes it
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = "ok"  #: "ok", "diverged", "error" or "interrupted"
    message: str = ""
    meta: dict = field(default_factory=dict)
    #: what the episode is in its study (group, seed, twin, draw, start); None outside a study
    tag: EpisodeTag | None = None

    @property
    def dt(self) -> float:
        return self.config.physics.control_period

    def save_npz(self, path: str | Path) -> Path:
        """Every array, and each signal as ``signal.<name>``; written to a temporary name in
        the same folder and renamed, so that ``path`` never holds a cut-off file."""
        path = Path(path)
        sig = {f"{SIGNAL_PREFIX}{k}": v for k, v in self.signals.items()}
        try:
            with atomic_path(path) as tmp, open(tmp, "wb") as f:
                np.savez_compressed(f, **self.arrays, **sig)
        except OutputError:
            raise
        except OSError as exc:
            raise OutputError(describe_os_error(path, exc)) from exc
        return path


class EpisodeAborted(Exception):
    """The loop raised (or was interrupted by Ctrl-C) after some steps.

    ``recordings`` hold every step that completed, one per episode of the batch, with status
    "error" or "interrupted", so that callers can still log them; the original exception is
    the ``__cause__``.
    """

    def __init__(self, recordings: list[Recording]):
        bad = [r for r in recordings if r.status in ("error", "interrupted")]
        super().__init__(bad[0].message if bad else "aborted")
        self.recordings = recordings

    @property
    def recording(self) -> Recording:
        """The recording that was cut (for a single episode: the only one)."""
        bad = [r for r in self.recordings if r.status in ("error", "interrupted")]
        return bad[0] if bad else self.recordings[0]


def errors(
    cfg: EpisodeConfig,
    q: np.ndarray,
    qd: np.ndarray,
    plan: Plan,
    sl: slice,
    x: np.ndarray | None = None,
):
    """Tracking error and its rate in the controller's space: joint q − q_d, q̇ − q̇_d (rad,
    rad/s); task x − x_d from eq. 25 and J q̇ − ẋ_d from eq. 19 (m, m/s, eq. 25 frame).
    ``x``: eq. 25 at ``q`` where the caller has it already."""
    if cfg.space == "task":
        return (
            (pm.forward_kinematics(q) if x is None else x) - plan.ref.pos[sl],
            matvec(pm.jacobian(q), qd) - plan.ref.vel[sl],
        )
    return q - plan.ref.pos[sl], qd - plan.ref.vel[sl]


def finish(
    cfg: EpisodeConfig,
    plan: Plan,
    m: mujoco.MjModel,
    state: np.ndarray,
    tau: np.ndarray,
    signals: dict[str, np.ndarray],
    status: str = "ok",
    message: str = "",
    extra_meta: dict | None = None,
    seen: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Recording:
    """Assemble the recording from the loop's rows (already cut to the steps that ran).

    ``state[k]`` is the STATE_SPEC input of step k (time, q, q̇, warmstart, ctrl,
    qfrc_applied), so q, q̇ and the commanded torque are read from it. ``seen``: (q_meas,
    qd_meas, tau_cmd) as recorded around the controller where non-idealities changed what it
    saw or what reached the actuator (then the state's ctrl is the actuator's input). The
    derived arrays are computed when first read (:class:`RecordedArrays`).
    """
    sl = slice(0, len(state))
    idx = state_slices(m)
    Q, QD, TAU_CMD = state[:, idx["qpos"]], state[:, idx["qvel"]], state[:, idx["ctrl"]]
    if seen is not None:
        TAU_CMD = seen[2]
    stored = {
        "t": plan.t[sl],
        "q": Q,
        "qd": QD,
        "q_ref": plan.q_ref[sl],
        "qd_ref": plan.qd_ref[sl],
        "tau_cmd": TAU_CMD,
        "tau": tau,
        "load": plan.load[sl],
        "x_ref": plan.x_ref[sl],
        "state": state,
    }
    if seen is not None:
        stored["q_meas"], stored["qd_meas"] = seen[0], seen[1]
    arrays = RecordedArrays(stored, _Derivation(cfg, plan, sl, m.nu))
    spec = plan.controller
    # the recording keeps the controller's complete parameters once: in its config
    cfg = dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, params=dict(plan.params))
    )
    meta = {
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "controller": {
            "name": cfg.controller.name,
            "label": cfg.controller.label or spec.label,
            "role": spec.role,
            "facts": spec.facts(plan.params, cfg.space).as_dict(),
            "signals": sorted(signals),
        },
        "versions": versions(),
        "timestep": m.opt.timestep,
        "integrator": cfg.physics.integrator,
        "substeps": plan.substeps,
        "state_spec": STATE_SPEC,
        **(extra_meta or {}),
    }
    return Recording(cfg.name, cfg, arrays, dict(signals), status, message, meta)
