"""The plan of an episode: everything drawn or sampled before its loop runs.

:func:`plan_episode` validates the config (every check that needs more than one key, and the
controller with its parameters), then samples the reference at the control instants, draws the
measurement noise for the whole episode from ``numpy.random.default_rng(cfg.seed)`` (and the
rows of the enabled non-idealities that draw any), schedules the step load and picks q(0). The
loop then only indexes rows.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc import references as refs
from puma_ismc.config import EpisodeConfig
from puma_ismc.controllers import ControlContext, ControllerSpec, resolve
from puma_ismc.disturbances import StepLoad
from puma_ismc.exceptions import ConfigError, PluginError
from puma_ismc.nonidealities import effects as nonideal
from puma_ismc.nonidealities.base import EffectContext
from puma_ismc.sensors import GaussianNoise


def make_reference(cfg: EpisodeConfig) -> refs.Reference:
    return _reference(cfg.reference)


def _reference(r) -> refs.Reference:
    """The reference of a ``[reference]`` table (joint rad, or the task circle in m)."""
    if r.kind == "constant":
        return refs.ConstantJoint(r.q_c)
    if r.kind == "sinusoid":
        return refs.SinusoidJoint(r.q_c, r.amplitude, r.omega)
    return refs.Circle(r.center, r.radius, r.omega)


def controller_spec(cfg: EpisodeConfig) -> tuple[ControllerSpec, dict]:
    """The episode's resolved controller and its complete, validated parameters."""
    spec = resolve(cfg.controller.name)
    if not spec.supports(cfg.space):
        raise ConfigError(
            f"controller.name = {cfg.controller.name!r} is "
            f"{'/'.join(spec.entry.spaces)}-space only; set space = {spec.entry.spaces[0]!r}"
        )
    return spec, spec.params(cfg.space, cfg.controller.params, "controller.params")


def context(cfg: EpisodeConfig) -> ControlContext:
    """What ``bind(ctx)`` tells a controller: space, control period (s), torque limits (N·m)."""
    return ControlContext(cfg.space, cfg.physics.control_period, pm.TORQUE_LIMITS_ARM.copy())


def validate(
    cfg: EpisodeConfig, check_controller: bool = True
) -> tuple[ControllerSpec, dict] | None:
    """Checks that need more than one key, and the controller with its parameters; raise
    :class:`ConfigError` before any work. Returns :func:`controller_spec` of ``cfg`` where it
    checked the controller (else None)."""
    ref_space = "task" if cfg.reference.kind == "circle" else "joint"
    if ref_space != cfg.space:
        raise ConfigError(
            f"reference.kind = {cfg.reference.kind!r} is a {ref_space}-space reference but "
            f"space = {cfg.space!r}; use circle with space='task', constant/sinusoid with 'joint'"
        )
    resolved = None
    if check_controller:  # resolve, validate the parameters and build one: fail before any work
        resolved = controller_spec(cfg)
        _check_builds(cfg, *resolved)
    p = cfg.physics
    ratio = p.control_period / p.timestep
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(
            f"physics.control_period / physics.timestep = {ratio:g}: must be a whole number ≥ 1"
        )
    if cfg.duration < p.control_period:
        raise ConfigError(f"duration = {cfg.duration}: must be at least one control period")
    if cfg.space == "task":  # the path's IK, from the reference's own branch (any q(0))
        _check_reachable(cfg.reference, cfg.duration, cfg.initial.ik_guess)
    if cfg.nonideal.any_on:  # users' plug-ins resolved, every effect built and reset once
        nonideal.validate(cfg, EffectContext(p.control_period, pm.TORQUE_LIMITS_ARM.copy()))
    return resolved


#: Controllers (class, parameters, space, control period) that :func:`_check_builds` built and
#: reset once: the seeds, twins and draws of an experiment plan the same controller again.
_BUILT: dict[str, type] = {}
BUILT_MAX = 4096


def _check_builds(cfg: EpisodeConfig, spec: ControllerSpec, params: dict) -> None:
    """Build the controller and reset it for one episode, once per (class, parameters, space,
    control period): a constructor or a reset that raises is a broken plug-in, said before any
    episode runs."""
    key = repr((spec.cls.__module__, spec.cls.__qualname__, sorted(params.items()), cfg.space,
                cfg.physics.control_period))  # fmt: skip
    if _BUILT.get(key) is spec.cls:  # the very class (a file imported anew is checked again)
        return
    obj = spec.build(params, context(cfg))
    try:
        obj.reset((3,))
    except Exception as exc:
        raise PluginError(
            f"controller {cfg.controller.name}: reset((3,)) raised {type(exc).__name__}: {exc}"
        ) from exc
    while len(_BUILT) >= BUILT_MAX:
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[key] = spec.cls


@lru_cache(maxsize=64)
def _check_reachable(r, duration: float, ik_guess: tuple[float, ...]) -> None:
    """One period of the circle is the whole path (≤ 0.01 rad of phase between samples)."""
    t = np.linspace(0.0, min(duration, 2 * np.pi / max(r.omega, 1e-9)), 629)
    path = refs.Circle(r.center, r.radius, r.omega).sample(t).pos
    try:
        q0 = refs.inverse_kinematics(path[0], np.array(ik_guess))
        refs.joint_path(path, q0)
    except refs.IKError as exc:
        raise ConfigError(
            f"reference.center = {list(r.center)}, reference.radius = {r.radius}: the arm "
            f"cannot reach the whole path ({exc})"
        ) from exc


@lru_cache(maxsize=16)
def _task_joint_path(r, n: int, dt: float, ik_guess: tuple[float, ...], key: str = ""):
    """The joint path of a task reference (IK of every sample from the branch nearest
    ``ik_guess``) and its rates q̇_d = J⁻¹ ẋ_d (eq. 19): the same for every episode of that
    reference, so computed once (read-only arrays); called through :func:`_cached`."""
    ref = refs.Circle(r.center, r.radius, r.omega).sample(np.arange(n) * dt)
    q0 = refs.inverse_kinematics(ref.pos[0], np.array(ik_guess))
    q_ref = refs.joint_path(ref.pos, q0)
    qd_ref = np.einsum("nij,nj->ni", np.linalg.inv(pm.jacobian(q_ref)), ref.vel)
    q_ref.flags.writeable = qd_ref.flags.writeable = False
    return q_ref, qd_ref


@lru_cache(maxsize=16)
def _samples(r, n: int, dt: float, key: str = "") -> tuple[np.ndarray, refs.Samples]:
    """The control times t = k·dt (s) and the reference sampled at them: the same for every
    episode of that reference, so computed once (read-only arrays); called through
    :func:`_cached`."""
    t = np.arange(n) * dt
    ref = _reference(r).sample(t)
    for a in (t, ref.pos, ref.vel, ref.acc):
        a.flags.writeable = False
    return t, ref


@lru_cache(maxsize=16)
def _joint_wrist_path(r, n: int, dt: float, key: str = "") -> np.ndarray:
    """x_d = eq. 25 at a joint reference's samples (m), computed once like :func:`_samples`."""
    x = pm.forward_kinematics(_cached(_samples, r, n, dt)[1].pos)
    x.flags.writeable = False
    return x


@lru_cache(maxsize=16)
def _noise(
    seed: int, n: int, nv: int, sigma_q: float, sigma_qd: float, enabled: bool, key: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """The measurement noise of ``n`` control steps drawn from ``seed``'s generator (rad,
    rad/s; :meth:`GaussianNoise.sample`): the same for every episode of that seed (each
    controller of a comparison, each trial of a study), so drawn once (read-only arrays);
    called through :func:`_cached`."""
    nq, nqd = GaussianNoise(sigma_q, sigma_qd, enabled).sample(np.random.default_rng(seed), n, nv)
    nq.flags.writeable = nqd.flags.writeable = False
    return nq, nqd


@lru_cache(maxsize=16)
def _load(
    time: float, torque: tuple[float, ...], enabled: bool, n: int, dt: float, key: str = ""
) -> np.ndarray:
    """τ_l at the control instants k·dt (N·m, (n, dof); :meth:`StepLoad.schedule`): the same
    for every episode of that load, so computed once (read-only); called through
    :func:`_cached`."""
    load = StepLoad(time, torque, enabled).schedule(np.arange(n) * dt)
    load.flags.writeable = False
    return load


def _cached(fn, *args):
    """``fn(*args)`` of an ``lru_cache`` keyed also on the arguments' ``repr``, which keeps a
    −0.0 apart from a 0.0 (the same config must give the same bits, whatever was planned
    before)."""
    return fn(*args, key=repr(args))


def path_start(cfg: EpisodeConfig, ref: refs.Samples) -> np.ndarray:
    """IK of the reference's first point on the branch nearest ``initial.ik_guess`` (rad)."""
    x0 = ref.pos[0] if cfg.space == "task" else pm.forward_kinematics(ref.pos[0])
    return refs.inverse_kinematics(x0, np.array(cfg.initial.ik_guess))


def initial_state(cfg: EpisodeConfig, ref: refs.Samples) -> np.ndarray:
    """q(0): the configured q0, or IK at x_d(0) from ``initial.ik_guess``."""
    mode = cfg.initial.mode
    if mode == "auto":
        mode = "ik" if cfg.space == "task" else "given"
    if mode == "given":
        return np.array(cfg.initial.q0)
    return path_start(cfg, ref)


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
    q0: np.ndarray  #: rad
    qd0: np.ndarray  #: rad/s
    q_ref: np.ndarray  #: joint reference (task space: IK of the path), (n, 3) rad
    qd_ref: np.ndarray  #: rad/s
    x_ref: np.ndarray  #: wrist-centre reference (joint space: eq. 25 at q_ref), (n, 3) m
    controller: ControllerSpec  #: the resolved controller
    params: dict  #: its complete parameters
    #: constant generalised force of the non-idealities (N·m, (nv,); joint friction's
    #: asymmetry), added to qfrc_applied with the load; None: none
    applied: np.ndarray | None = None

    #: The fields with one row per control step (besides ``ref``), cut by :meth:`steps`.
    PER_STEP = ("t", "noise_q", "noise_qd", "load", "q_ref", "qd_ref", "x_ref")

    def steps(self, sl: slice) -> Plan:
        """The plan of the control steps ``sl`` only: every per-step field cut alike."""
        ref = refs.Samples(self.ref.pos[sl], self.ref.vel[sl], self.ref.acc[sl])
        cut = {name: getattr(self, name)[sl] for name in self.PER_STEP}
        return dataclasses.replace(self, n=len(cut["t"]), ref=ref, **cut)

    def load_changes(self) -> set[int]:
        """Control steps at which τ_l changes (and step 0): the loop writes qfrc_applied there."""
        diff = np.any(self.load[1:] != self.load[:-1], axis=1)
        return {0, *(np.nonzero(diff)[0] + 1).tolist()}


def plan_episode(
    cfg: EpisodeConfig,
    nv: int = 3,
    spec: ControllerSpec | None = None,
    *,
    resolved: tuple[ControllerSpec, dict] | None = None,
) -> Plan:
    """Validate ``cfg`` and sample its reference, noise (from ``cfg.seed``) and load.

    ``spec`` (optional) stands for a controller instance given directly: its name is not
    resolved and its parameters are those of ``cfg.controller.params``. ``resolved`` (optional)
    is ``controller_spec(cfg)`` of a config that has just passed :func:`validate`: neither is
    done again."""
    if resolved is None:
        resolved = validate(cfg, check_controller=spec is None)
    spec, params = resolved or (spec, dict(cfg.controller.params))
    dt = cfg.physics.control_period
    n = int(math.floor(cfg.duration / dt + 1e-9))
    t, ref = _cached(_samples, cfg.reference, n, dt)
    nq, nqd = _cached(_noise, cfg.seed, n, nv, math.radians(cfg.noise.sigma_q_deg),
                      math.radians(cfg.noise.sigma_qd_deg), cfg.noise.enabled)  # fmt: skip
    applied = None
    if cfg.nonideal.any_on:  # drawn rows (coloured noise) and constant forces (friction)
        nq, nqd = nonideal.add_rows(cfg, n, dt, nq, nqd)
        applied = nonideal.applied(cfg)
    sign = -1.0 if cfg.load.added else 1.0  # the text's reading: τ + torque, so τ_l = −torque
    torque = tuple(sign * v for v in cfg.load.torque)
    load = _cached(_load, cfg.load.time, torque, cfg.load.enabled, n, dt)
    q0 = initial_state(cfg, ref)
    if cfg.space == "task":  # the joint path follows the reference's branch, whatever q(0)
        q_ref, qd_ref = _cached(_task_joint_path, cfg.reference, n, dt, tuple(cfg.initial.ik_guess))
        x_ref = ref.pos
    else:
        q_ref, qd_ref = ref.pos, ref.vel
        x_ref = _cached(_joint_wrist_path, cfg.reference, n, dt)
    substeps = round(dt / cfg.physics.timestep)
    qd0 = np.array(cfg.initial.qd0)
    return Plan(
        n, substeps, t, ref, nq, nqd, load, q0, qd0, q_ref, qd_ref, x_ref, spec, params, applied
    )
