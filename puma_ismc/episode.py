"""One episode: config → plant + controller + disturbances → control loop → recorded arrays.

The loop is thin: references, noise and loads are sampled for the whole episode before it, the
task position and the measurements are derived after it. Per control step (zero-order hold, 1 kHz
by default) it reads the true state, adds the pre-drawn noise, calls the controller, commands the
torque (the engine clamps it to the paper's limits through ``ctrlrange``), sets the load in
``qfrc_applied`` (the plant sees τ − τ_l), records, and steps the physics.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc import references as refs
from puma_ismc.config import ConfigError, EpisodeConfig, to_dict
from puma_ismc.controllers import ComputedTorque, Controller, ismc_controller, pd_gravity_controller
from puma_ismc.disturbances import ModelVariation, StepLoad, build_plant
from puma_ismc.provenance import versions
from puma_ismc.sensors import GaussianNoise

#: Recorded arrays, each with one row per control step (names of the ``.npz`` files).
ARRAYS = (
    "t",  # s
    "q", "qd",  # true joint state, rad, rad/s
    "q_meas", "qd_meas",  # what the controller saw
    "q_ref", "qd_ref",  # joint reference (task space: IK of x_ref)
    "e", "s",  # controller error and sliding variable (joint: rad; task: m, eq. 25 frame)
    "tau_cmd", "tau",  # commanded and applied (engine-clamped) torque, N·m
    "tau0",  # ISMC integral state (joint: N·m, task: N); zeros for other controllers
    "load",  # τ_l, N·m
    "x", "x_ref",  # wrist centre and its reference, m, eq. 25 frame
    "saturated",  # |tau_cmd| > limit, bool
    "state",  # MuJoCo state (STATE_SPEC) input of the step: time, q, q̇, warmstart, ctrl, load
)  # fmt: skip

_S = mujoco.mjtState
#: What ``state`` records per step: every part of mjSTATE_INTEGRATION that can change in an
#: episode of this harness. The rest (xfrc_applied, mocap, eq_active, userdata, plugin state)
#: keeps its model default, and leaving it out cuts the record from 70 to 16 numbers per step.
STATE_SPEC = int(
    _S.mjSTATE_TIME | _S.mjSTATE_QPOS | _S.mjSTATE_QVEL | _S.mjSTATE_ACT | _S.mjSTATE_HISTORY
    | _S.mjSTATE_WARMSTART | _S.mjSTATE_CTRL | _S.mjSTATE_QFRC_APPLIED
)  # fmt: skip


def spec_columns(m: mujoco.MjModel, spec: int, within: int) -> np.ndarray:
    """Columns of a ``within`` state vector (mj_getState layout) that make up ``spec``."""
    cols = []
    for i in range(int(_S.mjNSTATE)):
        bit = 1 << i
        if spec & bit:
            start = mujoco.mj_stateSize(m, within & (bit - 1))
            cols.append(np.arange(start, start + mujoco.mj_stateSize(m, bit)))
    return np.concatenate(cols)


class ArraysByName:
    """Attribute access to ``self.arrays``: ``rec.q`` is ``rec.arrays["q"]``."""

    arrays: dict[str, np.ndarray]

    def __getattr__(self, key: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][key]
        except KeyError:
            raise AttributeError(key) from None


@dataclass
class Recording(ArraysByName):
    """The recorded arrays of one episode plus what produced them."""

    name: str
    config: EpisodeConfig
    arrays: dict[str, np.ndarray]
    status: str = "ok"  #: "ok" or "diverged"
    message: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return self.config.physics.control_period

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **self.arrays)
        return path


class EpisodeAborted(Exception):
    """The episode's loop raised (or was interrupted by Ctrl-C) after ``recording.t[-1]``.

    ``recording`` holds every step that completed, with status "error" or "interrupted", so
    that callers can still log it; the original exception is the ``__cause__``.
    """

    def __init__(self, recording: Recording):
        super().__init__(recording.message)
        self.recording = recording


#: Controller fields that are gains: a batch may give each episode its own (as (B, 1) arrays).
#: α is not among them: np.power takes different code paths for a scalar and an array
#: exponent, which would break the batch's bit-identity with ``run_episode``.
GAIN_FIELDS = ("Kp", "Kd", "K0", "K1", "K2", "K", "phi", "ct_Kp", "ct_Kd")


def make_controller(cfg: EpisodeConfig, gains: dict | None = None) -> Controller:
    """The controller of ``cfg``; ``gains`` (optional) replaces some of its GAIN_FIELDS, e.g.
    with per-episode arrays for a batch."""
    c = cfg.controller
    g = {f: getattr(c, f) for f in GAIN_FIELDS} | (gains or {})
    if c.kind == "pd_gravity":
        return pd_gravity_controller(g["Kp"], g["Kd"], cfg.space, c.gravity_at)
    if c.kind == "ismc":
        dt = cfg.physics.control_period
        return ismc_controller(
            g["K0"], g["K1"], g["K2"], g["K"], c.alpha, dt, c.switching, g["phi"], cfg.space
        )
    if c.kind == "computed_torque":
        return ComputedTorque(g["ct_Kp"], g["ct_Kd"])
    raise ConfigError(f"controller.kind = {c.kind!r} is unknown")  # pragma: no cover


def make_reference(cfg: EpisodeConfig) -> refs.Reference:
    r = cfg.reference
    if r.kind == "constant":
        return refs.ConstantJoint(r.q_c)
    if r.kind == "sinusoid":
        return refs.SinusoidJoint(r.q_c, r.amplitude, r.omega)
    return refs.Circle(r.center, r.radius, r.omega)


def validate(cfg: EpisodeConfig) -> None:
    """Checks that need more than one key; raise :class:`ConfigError` before any work."""
    ref_space = "task" if cfg.reference.kind == "circle" else "joint"
    if ref_space != cfg.space:
        raise ConfigError(
            f"reference.kind = {cfg.reference.kind!r} is a {ref_space}-space reference but "
            f"space = {cfg.space!r}; use circle with space='task', constant/sinusoid with 'joint'"
        )
    if cfg.controller.kind == "computed_torque" and cfg.space != "joint":
        raise ConfigError(
            "controller.kind = 'computed_torque' is joint-space only; set space='joint'"
        )
    if cfg.space == "task" and cfg.controller.gravity_at == "reference":
        raise ConfigError(
            "controller.gravity_at = 'reference' needs a joint reference; "
            "use 'measured' in task space"
        )
    p = cfg.physics
    ratio = p.control_period / p.timestep
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(
            f"physics.control_period / physics.timestep = {ratio:g}: must be a whole number ≥ 1"
        )
    if cfg.duration < p.control_period:
        raise ConfigError(f"duration = {cfg.duration}: must be at least one control period")
    if cfg.space == "task" and cfg.initial.mode != "given":
        r = cfg.reference
        # one period of the circle is the whole path (≤ 0.01 rad of phase between samples)
        t = np.linspace(0.0, min(cfg.duration, 2 * np.pi / max(r.omega, 1e-9)), 629)
        path = make_reference(cfg).sample(t).pos
        try:
            q0 = refs.inverse_kinematics(path[0], np.array(cfg.initial.ik_guess))
            refs.joint_path(path, q0)
        except refs.IKError as exc:
            raise ConfigError(
                f"reference.center = {list(r.center)}, reference.radius = {r.radius}: the arm "
                f"cannot reach the whole path ({exc})"
            ) from exc


def initial_state(cfg: EpisodeConfig, ref: refs.Samples) -> np.ndarray:
    """q(0): the configured q0, or IK at x_d(0) from ``initial.ik_guess``."""
    mode = cfg.initial.mode
    if mode == "auto":
        mode = "ik" if cfg.space == "task" else "given"
    if mode == "given":
        return np.array(cfg.initial.q0)
    x0 = ref.pos[0] if cfg.space == "task" else pm.forward_kinematics(ref.pos[0])
    return refs.inverse_kinematics(x0, np.array(cfg.initial.ik_guess))


def prepare_plant(cfg: EpisodeConfig, model: mujoco.MjModel | None = None) -> mujoco.MjModel:
    """The plant for ``cfg`` (variations applied) with the configured timestep and integrator.

    A given ``model`` is set up in place (timestep, integrator, auto-reset off) and returned,
    so that one compiled plant serves many episodes. MuJoCo's auto-reset is disabled: a
    blown-up state must end the episode as "diverged", not be silently reset to q = 0.
    """
    v = cfg.variation
    m = model if model is not None else build_plant(ModelVariation(v.payload_mass, v.mass_scale))
    m.opt.timestep = cfg.physics.timestep
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.physics.integrator.upper()}")
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return m


@dataclass(frozen=True)
class Plan:
    """Everything an episode draws or samples before its loop runs (one row per control step)."""

    n: int  #: control steps
    substeps: int  #: physics steps per control step
    t: np.ndarray  #: (n,) s
    ref: refs.Samples  #: the controller's reference (joint rad or task m), (n, 3) each
    noise_q: np.ndarray  #: (n, nv) rad
    noise_qd: np.ndarray  #: (n, nv) rad/s
    load: np.ndarray  #: (n, nv) N·m
    q0: np.ndarray
    qd0: np.ndarray
    q_ref: np.ndarray  #: joint reference (task space: IK of the path), (n, 3)
    qd_ref: np.ndarray

    def load_changes(self) -> set[int]:
        """Control steps at which τ_l changes (and step 0): the loop writes qfrc_applied there."""
        diff = np.any(self.load[1:] != self.load[:-1], axis=1)
        return {0, *(np.nonzero(diff)[0] + 1).tolist()}


def plan_episode(cfg: EpisodeConfig, nv: int = 3) -> Plan:
    """Validate ``cfg`` and sample its reference, noise (from ``cfg.seed``) and load."""
    validate(cfg)
    dt = cfg.physics.control_period
    n = int(math.floor(cfg.duration / dt + 1e-9))
    t = np.arange(n) * dt
    ref = make_reference(cfg).sample(t)
    rng = np.random.default_rng(cfg.seed)
    noise = GaussianNoise(
        math.radians(cfg.noise.sigma_q_deg), math.radians(cfg.noise.sigma_qd_deg), cfg.noise.enabled
    )
    nq, nqd = noise.sample(rng, n, nv)
    load = StepLoad(cfg.load.time, cfg.load.torque, cfg.load.enabled).schedule(t)
    q0 = initial_state(cfg, ref)
    if cfg.space == "task":
        q_ref = refs.joint_path(ref.pos, q0)
        qd_ref = np.einsum("nij,nj->ni", np.linalg.inv(pm.jacobian(q_ref)), ref.vel)
    else:
        q_ref, qd_ref = ref.pos, ref.vel
    substeps = round(dt / cfg.physics.timestep)
    return Plan(n, substeps, t, ref, nq, nqd, load, q0, np.array(cfg.initial.qd0), q_ref, qd_ref)


def state_slices(m: mujoco.MjModel, spec: int = STATE_SPEC) -> dict[str, slice]:
    """Where qpos, qvel and ctrl sit in a state vector of ``spec`` (mj_getState's layout)."""
    out = {}
    for name in ("qpos", "qvel", "ctrl"):
        cols = spec_columns(m, int(getattr(mujoco.mjtState, f"mjSTATE_{name.upper()}")), spec)
        out[name] = slice(int(cols[0]), int(cols[-1]) + 1)
    return out


#: MuJoCo warnings that mean the state blew up (bad qpos, qvel or qacc). The plant has
#: auto-reset disabled (``prepare_plant``), so such a state is kept and caught here.
BAD_STATE_WARNINGS = tuple(
    int(getattr(mujoco.mjtWarning, f"mjWARN_BAD{w}")) for w in ("QPOS", "QVEL", "QACC")
)


def divergence_message(t: float, qd_max: float, bound: float, warnings: int) -> str:
    return (
        f"diverged at t = {t:.3f} s: max |q̇| = {qd_max:.3g} rad/s (bound {bound:g}), "
        f"MuJoCo bad-state warnings {warnings}"
    )


def finish(
    cfg: EpisodeConfig,
    plan: Plan,
    m: mujoco.MjModel,
    state: np.ndarray,
    e: np.ndarray,
    s: np.ndarray,
    tau0: np.ndarray,
    tau: np.ndarray,
    status: str = "ok",
    message: str = "",
) -> Recording:
    """Assemble the recording from the loop's rows (already cut to the steps that ran).

    ``state[k]`` is the STATE_SPEC input of step k (time, q, q̇, warmstart, ctrl,
    qfrc_applied), so q, q̇ and the commanded torque are read from it.
    """
    k_end = len(state)
    sl = slice(0, k_end)
    idx = state_slices(m)
    Q, QD, TAU_CMD = state[:, idx["qpos"]], state[:, idx["qvel"]], state[:, idx["ctrl"]]
    arrays = {
        "t": plan.t[sl],
        "q": Q,
        "qd": QD,
        "q_meas": Q + plan.noise_q[sl],
        "qd_meas": QD + plan.noise_qd[sl],
        "q_ref": plan.q_ref[sl],
        "qd_ref": plan.qd_ref[sl],
        "e": e,
        "s": s,
        "tau_cmd": TAU_CMD,
        "tau": tau,
        "tau0": tau0,
        "load": plan.load[sl],
        "x": pm.forward_kinematics(Q[:, :3]),
        "x_ref": plan.ref.pos[sl] if cfg.space == "task" else pm.forward_kinematics(plan.q_ref[sl]),
        "saturated": np.abs(TAU_CMD) > pm.TORQUE_LIMITS[: m.nu],
        "state": state,
    }
    meta = {
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "versions": versions(),
        "timestep": m.opt.timestep,
        "integrator": cfg.physics.integrator,
        "substeps": plan.substeps,
        "state_spec": STATE_SPEC,
    }
    return Recording(cfg.name, cfg, arrays, status, message, meta)


def run_episode(
    cfg: EpisodeConfig,
    model: mujoco.MjModel | None = None,
    *,
    on_step: Callable[[int], None] | None = None,
) -> Recording:
    """Simulate one episode and return its recording.

    ``model`` (optional) is a compiled plant to reuse; it must already carry ``cfg.variation``.
    ``on_step(k)``, if given, is called after step k (used by tests to interrupt an episode).
    """
    plan = plan_episode(cfg)
    m = prepare_plant(cfg, model)
    d = mujoco.MjData(m)
    n = plan.n
    d.qpos[:] = plan.q0
    d.qvel[:] = plan.qd0
    mujoco.mj_forward(m, d)
    ctrl = make_controller(cfg)
    ctrl.reset((3,))

    E = np.empty((n, 3))
    S = np.empty((n, 3))
    TAU0 = np.empty((n, 3))
    TAU = np.empty((n, m.nu))
    STATE = np.empty((n, mujoco.mj_stateSize(m, STATE_SPEC)))
    t, nq, nqd, neg_load = plan.t, plan.noise_q, plan.noise_qd, -plan.load
    ref_pos, ref_vel, ref_acc = plan.ref.pos, plan.ref.vel, plan.ref.acc
    qpos, qvel, ctrl_buf, qfrc, force = d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.actuator_force
    changes = plan.load_changes()
    get_state, step, substeps, max_qd = (
        mujoco.mj_getState,
        mujoco.mj_step,
        plan.substeps,
        cfg.max_qd,
    )
    warnings = [d.warning[i] for i in BAD_STATE_WARNINGS]
    status, message, k_end = "ok", "", n

    k = 0
    try:
        for k in range(n):
            ctrl_buf[:] = ctrl(
                t[k], qpos + nq[k], qvel + nqd[k], ref_pos[k], ref_vel[k], ref_acc[k]
            )
            if k in changes:
                qfrc[:] = neg_load[k]
            get_state(m, d, STATE[k], STATE_SPEC)
            E[k] = ctrl.e
            S[k] = ctrl.s
            TAU0[k] = ctrl.tau0
            step(m, d, substeps)
            TAU[k] = force
            if on_step is not None:
                on_step(k)
            if k % 10 == 9:
                bad = sum(w.number for w in warnings)
                if not (np.abs(qvel).max() < max_qd and bad == 0):  # NaN fails the test too
                    status = "diverged"
                    message = divergence_message(t[k], np.abs(qvel).max(), max_qd, bad)
                    k_end = k + 1
                    break
    except BaseException as exc:  # keep what ran, so that logs can be finalized
        kind = "interrupted" if isinstance(exc, KeyboardInterrupt) else "error"
        sl = slice(0, k)  # step k did not complete
        msg = f"{kind} at t = {t[k]:.3f} s: {type(exc).__name__}: {exc}"
        partial = finish(cfg, plan, m, STATE[sl], E[sl], S[sl], TAU0[sl], TAU[sl], kind, msg)
        raise EpisodeAborted(partial) from exc

    sl = slice(0, k_end)
    return finish(cfg, plan, m, STATE[sl], E[sl], S[sl], TAU0[sl], TAU[sl], status, message)


def with_overrides(cfg: EpisodeConfig, **sections) -> EpisodeConfig:
    """``cfg`` with some sections' fields replaced.

    Example: ``with_overrides(cfg, noise={"enabled": False})``."""
    changes = {}
    for name, value in sections.items():
        cur = getattr(cfg, name)
        changes[name] = dataclasses.replace(cur, **value) if isinstance(value, dict) else value
    return dataclasses.replace(cfg, **changes)
