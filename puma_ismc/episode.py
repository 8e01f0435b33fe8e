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
    "state",  # MuJoCo mjSTATE_INTEGRATION vector at the start of the step (exact replay)
)  # fmt: skip

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass
class Recording:
    """The recorded arrays of one episode plus what produced them."""

    name: str
    config: EpisodeConfig
    arrays: dict[str, np.ndarray]
    status: str = "ok"  #: "ok" or "diverged"
    message: str = ""
    meta: dict = field(default_factory=dict)

    def __getattr__(self, key: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][key]
        except KeyError:
            raise AttributeError(key) from None

    @property
    def dt(self) -> float:
        return self.config.physics.control_period

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **self.arrays)
        return path


class EpisodeError(RuntimeError):
    """The episode cannot run (raised before the simulation starts)."""


def make_controller(cfg: EpisodeConfig) -> Controller:
    c = cfg.controller
    if c.kind == "pd_gravity":
        return pd_gravity_controller(c.Kp, c.Kd, cfg.space, c.gravity_at)
    if c.kind == "ismc":
        dt = cfg.physics.control_period
        return ismc_controller(c.K0, c.K1, c.K2, c.K, c.alpha, dt, c.switching, c.phi, cfg.space)
    if c.kind == "computed_torque":
        return ComputedTorque(c.ct_Kp, c.ct_Kd)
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
    """The plant for ``cfg`` (variations applied) with the configured timestep and integrator."""
    v = cfg.variation
    m = model if model is not None else build_plant(ModelVariation(v.payload_mass, v.mass_scale))
    m.opt.timestep = cfg.physics.timestep
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.physics.integrator.upper()}")
    return m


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
    validate(cfg)
    m = prepare_plant(cfg, model)
    d = mujoco.MjData(m)
    dt = cfg.physics.control_period
    substeps = round(dt / cfg.physics.timestep)
    n = int(math.floor(cfg.duration / dt + 1e-9))
    t = np.arange(n) * dt

    reference = make_reference(cfg)
    ref = reference.sample(t)
    rng = np.random.default_rng(cfg.seed)
    noise = GaussianNoise(
        math.radians(cfg.noise.sigma_q_deg), math.radians(cfg.noise.sigma_qd_deg), cfg.noise.enabled
    )
    nq, nqd = noise.sample(rng, n, m.nv)
    load = StepLoad(cfg.load.time, cfg.load.torque, cfg.load.enabled).schedule(t)
    neg_load = -load
    q0 = initial_state(cfg, ref)
    if cfg.space == "task":
        q_ref = refs.joint_path(ref.pos, q0)
        qd_ref = np.einsum("nij,nj->ni", np.linalg.inv(pm.jacobian(q_ref)), ref.vel)
    else:
        q_ref, qd_ref = ref.pos, ref.vel

    d.qpos[:] = q0
    d.qvel[:] = cfg.initial.qd0
    mujoco.mj_forward(m, d)
    ctrl = make_controller(cfg)
    ctrl.reset()

    nv = m.nv
    Q = np.empty((n, nv))
    QD = np.empty((n, nv))
    E = np.empty((n, 3))
    S = np.empty((n, 3))
    TAU0 = np.empty((n, 3))
    TAU_CMD = np.empty((n, m.nu))
    TAU = np.empty((n, m.nu))
    STATE = np.empty((n, mujoco.mj_stateSize(m, STATE_SPEC)))
    ref_pos, ref_vel, ref_acc = ref.pos, ref.vel, ref.acc
    qpos, qvel, ctrl_buf, qfrc, force = d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.actuator_force
    max_qd = cfg.max_qd
    get_state, step = mujoco.mj_getState, mujoco.mj_step
    status, message, k_end = "ok", "", n
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)

    for k in range(n):
        Q[k] = qpos
        QD[k] = qvel
        get_state(m, d, STATE[k], STATE_SPEC)
        u = ctrl(t[k], qpos + nq[k], qvel + nqd[k], ref_pos[k], ref_vel[k], ref_acc[k])
        TAU_CMD[k] = u
        E[k] = ctrl.e
        S[k] = ctrl.s
        TAU0[k] = ctrl.tau0
        ctrl_buf[:] = u
        qfrc[:] = neg_load[k]
        step(m, d, substeps)
        TAU[k] = force
        if on_step is not None:
            on_step(k)
        if k % 10 == 9 and not (np.abs(qvel).max() < max_qd and d.warning[bad_qacc].number == 0):
            status = "diverged"
            message = (
                f"diverged at t = {t[k]:.3f} s: max |q̇| = {np.abs(qvel).max():.3g} rad/s "
                f"(bound {max_qd:g}), MuJoCo bad-qacc warnings {d.warning[bad_qacc].number}"
            )
            k_end = k + 1
            break

    sl = slice(0, k_end)
    Q, QD = Q[sl], QD[sl]
    arrays = {
        "t": t[sl],
        "q": Q,
        "qd": QD,
        "q_meas": Q + nq[sl],
        "qd_meas": QD + nqd[sl],
        "q_ref": q_ref[sl],
        "qd_ref": qd_ref[sl],
        "e": E[sl],
        "s": S[sl],
        "tau_cmd": TAU_CMD[sl],
        "tau": TAU[sl],
        "tau0": TAU0[sl],
        "load": load[sl],
        "x": pm.forward_kinematics(Q[:, :3]),
        "x_ref": ref_pos[sl] if cfg.space == "task" else pm.forward_kinematics(q_ref[sl]),
        "saturated": np.abs(TAU_CMD[sl]) > pm.TORQUE_LIMITS[: m.nu],
        "state": STATE[sl],
    }
    meta = {
        "seed": cfg.seed,
        "config": to_dict(cfg),
        "versions": versions(),
        "timestep": m.opt.timestep,
        "integrator": cfg.physics.integrator,
        "substeps": substeps,
        "state_spec": int(STATE_SPEC),
    }
    return Recording(cfg.name, cfg, arrays, status, message, meta)


def with_overrides(cfg: EpisodeConfig, **sections) -> EpisodeConfig:
    """``cfg`` with some sections' fields replaced.

    Example: ``with_overrides(cfg, noise={"enabled": False})``."""
    changes = {}
    for name, value in sections.items():
        cur = getattr(cfg, name)
        changes[name] = dataclasses.replace(cur, **value) if isinstance(value, dict) else value
    return dataclasses.replace(cfg, **changes)
