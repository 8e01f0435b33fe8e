"""Closed-loop physics: analytic steady states, limits, determinism, noise and variations."""

import dataclasses

import mujoco
import numpy as np
import pytest

from puma_ismc import paper_model as pm
from puma_ismc.config import (
    ControllerConfig,
    EpisodeConfig,
    LoadConfig,
    NoiseConfig,
    PhysicsConfig,
    ReferenceConfig,
    VariationConfig,
)
from puma_ismc.disturbances import ModelVariation, build_plant
from puma_ismc.episode import ARRAYS, run_episode
from puma_ismc.metrics import compute
from puma_ismc.model import dynamics_terms, site_jacobian

QUIET = NoiseConfig(enabled=False)
TASK = dict(
    space="task",
    reference=ReferenceConfig(kind="circle"),
)


def _post_mean(rec, window=1.0):
    sel = rec.t >= rec.t[-1] - window
    return (rec.q[sel] - rec.q_ref[sel]).mean(axis=0)


def test_pd_gravity_offset_under_load_is_tau_over_kp(plant):
    # Steady state of eq. 24 with eq. 5 and Ĝ = G: Kp e = −τ_l. Residual sources: the MJCF's
    # G differs from the closed form by ≤ 0.01 N·m (→ 2e-5 rad, 0.1 %), and the transient after
    # the load decays with Kp/Kd = 5 1/s over 5 s (e^-25). So 5 % is a loose bound.
    cfg = EpisodeConfig(controller=ControllerConfig("pd_gravity"), noise=QUIET)
    rec = run_episode(cfg, plant)
    expected = -np.asarray(cfg.load.torque) / rec.config.controller.params["Kp"]
    np.testing.assert_allclose(_post_mean(rec), expected, rtol=0.05)
    # and before the load the PD+G error is (nearly) zero: only the G mismatch remains
    sel = (rec.t > 4.0) & (rec.t < 5.0)
    assert np.abs((rec.q - rec.q_ref)[sel]).max() < 1e-4


def test_ismc_exact_sign_removes_the_load_error(plant):
    cfg = EpisodeConfig(controller=ControllerConfig("ismc/sign"), noise=QUIET)
    rec = run_episode(cfg, plant)
    assert np.abs(_post_mean(rec)).max() < 1e-3
    # eq. 17: the integral term supplies the static torques, −τ0 → G(q) + τ_l
    # (within 5 % of the 10 N·m load: the claims table's tolerance for this claim)
    m = compute(rec)["integral"]
    np.testing.assert_allclose(m["integral_supply"], m["static_target"], atol=0.05 * 10.0)


def test_computed_torque_with_exact_model_tracks_sinusoid(plant):
    # With M, C, G from the closed form and the MJCF matching it (|ΔM| ≤ 1e-3 rel,
    # |ΔG| ≤ 0.01 N·m), the loop is ë + Kd ė + Kp e = d with |d| ≲ 1e-2 N·m / 1 kg·m², so
    # |e| ≲ |d|/Kp = 2.5e-5 rad; 1e-3 rad allows for the 1 ms zero-order hold.
    cfg = EpisodeConfig(
        controller=ControllerConfig("computed_torque"),
        reference=ReferenceConfig(kind="sinusoid"),
        noise=QUIET,
        load=dataclasses.replace(EpisodeConfig().load, enabled=False),
        initial=dataclasses.replace(EpisodeConfig().initial, q0=tuple(pm.Q_REFERENCE)),
        duration=4.0,
    )
    rec = run_episode(cfg, plant)
    sel = rec.t > 1.0
    assert np.abs((rec.q - rec.q_ref)[sel]).max() < 1e-3


@pytest.mark.parametrize("kind", ["pd_gravity", "ismc/sat", "computed_torque"])
def test_applied_torque_never_exceeds_limits(plant, kind):
    rec = run_episode(EpisodeConfig(controller=ControllerConfig(kind), duration=2.0), plant)
    lim = pm.TORQUE_LIMITS[:3]
    assert (np.abs(rec.tau) <= lim).all()
    assert rec.saturated.any(), "the step from q = 0 should saturate some joint"
    np.testing.assert_array_equal(rec.tau, np.clip(rec.tau_cmd, -lim, lim))


def test_task_space_applied_torque_within_limits_and_starts_on_path(plant):
    cfg = EpisodeConfig(**TASK, controller=ControllerConfig("ismc/sat"), duration=2.0)
    rec = run_episode(cfg, plant)
    assert (np.abs(rec.tau) <= pm.TORQUE_LIMITS[:3]).all()
    np.testing.assert_allclose(rec.x[0], rec.x_ref[0], atol=1e-9)  # IK at x_d(0)
    # the branch nearest the constant reference, among the solutions from many starts
    from puma_ismc.references import IKError, inverse_kinematics

    sols = []
    for guess in np.random.default_rng(0).uniform(-np.pi, np.pi, (60, 3)):
        try:
            q = inverse_kinematics(rec.x_ref[0], guess)
        except IKError:
            continue
        sols.append(np.angle(np.exp(1j * q)))  # wrap to (−π, π]
    dist = [np.linalg.norm(np.angle(np.exp(1j * (q - pm.Q_REFERENCE)))) for q in sols]
    assert len({tuple(np.round(q, 6)) for q in sols}) >= 2  # several branches exist
    assert np.linalg.norm(rec.q[0] - pm.Q_REFERENCE) <= min(dist) + 1e-9


def test_same_seed_bit_identical_different_seed_differs(plant):
    cfg = EpisodeConfig(duration=1.0, seed=11)
    a, b = run_episode(cfg, plant), run_episode(cfg, plant)
    assert set(a.arrays) == set(ARRAYS)
    for k in ARRAYS:
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=k)
    c = run_episode(dataclasses.replace(cfg, seed=12), plant)
    assert not np.array_equal(a.q, c.q)
    fresh = run_episode(cfg)  # a plant compiled anew gives the same bits
    np.testing.assert_array_equal(fresh.state, a.state)


def test_controller_sees_only_the_noisy_measurement(plant):
    cfg = EpisodeConfig(duration=10.0, seed=3)
    rec = run_episode(cfg, plant)
    nq, nqd = rec.q_meas - rec.q, rec.qd_meas - rec.qd
    # σ estimated from 30 000 samples: standard error σ/√(2n) = 0.4 %, so 5 % is > 10 SE
    np.testing.assert_allclose(nq.std(), np.deg2rad(0.172), rtol=0.05)
    np.testing.assert_allclose(nqd.std(), np.deg2rad(0.5), rtol=0.05)
    # the harness records the error the controller saw, measured q − q_d, and the true one
    np.testing.assert_allclose(rec.e_meas, rec.q_meas - rec.q_ref, atol=1e-15)
    np.testing.assert_array_equal(rec.e, rec.q - rec.q_ref)  # and the true one


def test_load_enters_as_minus_tau_l_through_mujoco(plant):
    # From the recorded state of the first loaded step, M (q̈_loaded − q̈_unloaded) = −τ_l:
    # the load enters eq. 24 as τ − τ_l, through qfrc_applied, from the first instant t ≥ 0.2 s.
    cfg = EpisodeConfig(controller=ControllerConfig("pd_gravity"), noise=QUIET, duration=0.5)
    late = dataclasses.replace(cfg, load=dataclasses.replace(cfg.load, time=0.2))
    rec = run_episode(late, plant)
    k = int(np.argmax(rec.load[:, 0] > 0))
    assert rec.t[k] == pytest.approx(0.2) and not rec.load[:k].any()
    np.testing.assert_array_equal(rec.load[k], [10.0, 10.0, 10.0])
    d = mujoco.MjData(plant)
    mujoco.mj_setState(plant, d, rec.state[k], rec.meta["state_spec"])
    np.testing.assert_array_equal(d.qfrc_applied, -rec.load[k])
    mujoco.mj_forward(plant, d)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(plant, d, M)
    qacc_loaded = d.qacc.copy()
    d.qfrc_applied[:] = 0
    mujoco.mj_forward(plant, d)
    np.testing.assert_allclose(M @ (qacc_loaded - d.qacc), -rec.load[k], atol=1e-9)


def test_payload_adds_point_mass_gravity_at_the_wrist():
    m0, m1 = build_plant(), build_plant(ModelVariation(payload_mass=2.0))
    q = np.array([[0.3, 0.9, -0.4]])
    _, G0, _ = dynamics_terms(m0, q, np.zeros_like(q))
    _, G1, _ = dynamics_terms(m1, q, np.zeros_like(q))
    d = mujoco.MjData(m0)
    d.qpos[:] = q[0]
    mujoco.mj_forward(m0, d)
    # gravity is +z in eq. 25's frame, V = −m g z: the holding torque gains −Jᵀ (0, 0, m g)
    expected = -site_jacobian(m0, d).T @ np.array([0, 0, 2.0 * 9.81])
    np.testing.assert_allclose(G1[0] - G0[0], expected, atol=1e-9)


def test_mass_scale_scales_link_dynamics_not_armature():
    m0, m1 = build_plant(), build_plant(ModelVariation(mass_scale=1.2))
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (5, 3))
    M0, G0, _ = dynamics_terms(m0, q, np.zeros_like(q))
    M1, G1, _ = dynamics_terms(m1, q, np.zeros_like(q))
    arm = np.diag(pm.TABLE1.armature[:3])
    np.testing.assert_allclose(M1 - arm, 1.2 * (M0 - arm), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(G1, 1.2 * G0, rtol=1e-9, atol=1e-12)


def test_variation_reaches_the_plant_only():
    # PD+G's Ĝ is the nominal closed form, so the payload's holding torque ΔG = −Jᵀ(0, 0, m g)
    # is uncompensated: Kp e = −ΔG at steady state, e = Jᵀ(0, 0, m g)/Kp. Linearising ΔG about
    # q_d errs by |e|·|∂ΔG/∂q|/|ΔG| ≈ |e| ≈ 3 %, so 10 % is the bound.
    m = 3.0
    cfg = EpisodeConfig(variation=VariationConfig(payload_mass=m), noise=QUIET, duration=5.0)
    cfg = dataclasses.replace(cfg, controller=ControllerConfig("pd_gravity"))
    rec = run_episode(cfg)
    sel = (rec.t > 4.0) & (rec.t < 5.0)
    offset = (rec.q - rec.q_ref)[sel].mean(axis=0)
    expected = (
        pm.jacobian(pm.Q_REFERENCE).T
        @ np.array([0, 0, m * 9.81])
        / rec.config.controller.params["Kp"]
    )
    np.testing.assert_allclose(offset, expected, rtol=0.10, atol=1e-4)


def test_the_default_physics_is_converged(plant):
    # issue #3: at the integrator and timestep every episode runs with unless told otherwise,
    # halving the timestep changes q by < 1e-5 rad over a 10 s paper episode; and the plant an
    # episode steps is set to those (not only the config's defaults)
    from experiments.convergence import halving_error
    from puma_ismc.episode import prepare_plant

    phys = PhysicsConfig()
    err, _ = halving_error(phys.integrator, phys.timestep)
    assert err < 1e-5
    m = prepare_plant(EpisodeConfig(), build_plant())
    assert m.opt.timestep == phys.timestep
    assert m.opt.integrator == getattr(mujoco.mjtIntegrator, f"mjINT_{phys.integrator}")


def test_episode_that_raises_keeps_its_completed_steps(plant):
    from puma_ismc.episode import EpisodeAborted

    def boom(k):
        if k == 300:
            raise RuntimeError("forced")

    with pytest.raises(EpisodeAborted) as exc:
        run_episode(EpisodeConfig(duration=1.0), plant, on_step=boom)
    rec = exc.value.recording
    assert rec.status == "error" and "RuntimeError: forced" in rec.message
    assert len(rec.t) == 300 and isinstance(exc.value.__cause__, RuntimeError)


def test_mujoco_plant_agrees_with_the_closed_form_simulation(plant):
    # The paper-style simulation integrates eq. 24 itself. The plants differ only by the
    # fit residuals (|ΔM|/|M| ≤ 4e-4, |ΔG| ≤ 5e-3 N·m): over the saturated 1.6 rad transient
    # that is ≲ 4e-4 · 1.6 ≈ 6e-4 rad, plus ΔG/Kp ≈ 1e-5 rad at rest, so 1e-3 rad is the bound.
    cfg = EpisodeConfig(controller=ControllerConfig("pd_gravity"), noise=QUIET, duration=1.5)
    a, b = run_episode(cfg, engine="closed_form"), run_episode(cfg, plant)
    assert np.abs(a.q - b.q).max() < 1e-3


def test_a_negative_zero_in_the_reference_is_kept_whatever_was_planned_before():
    # the reference's samples are cached per reference; -0.0 == 0.0 must not share an entry
    from puma_ismc.episode import plan_episode

    pos = plan_episode(EpisodeConfig(reference=ReferenceConfig(q_c=(0.0, 1.0, 0.0))))
    neg = plan_episode(EpisodeConfig(reference=ReferenceConfig(q_c=(-0.0, 1.0, 0.0))))
    assert not np.signbit(pos.q_ref[0, 0]) and np.signbit(neg.q_ref[0, 0])


def test_episodes_of_one_seed_and_load_share_their_noise_and_load_drawn_once():
    # the noise is drawn from the seed's generator once and shared, read-only, by every
    # episode of that seed and noise (another controller, other gains); other seeds or σ
    # draw their own
    from puma_ismc.episode import plan_episode
    from puma_ismc.sensors import GaussianNoise

    cfg = EpisodeConfig(duration=0.5, seed=41)
    a = plan_episode(cfg)
    b = plan_episode(dataclasses.replace(cfg, controller=ControllerConfig("ismc/sat")))
    assert a.noise_q is b.noise_q and a.noise_qd is b.noise_qd
    assert not a.noise_q.flags.writeable and not a.noise_qd.flags.writeable
    want = GaussianNoise(np.deg2rad(0.172), np.deg2rad(0.5)).sample(np.random.default_rng(41), 500)
    np.testing.assert_array_equal(a.noise_q, want[0])
    np.testing.assert_array_equal(a.noise_qd, want[1])
    other = plan_episode(dataclasses.replace(cfg, seed=42))
    louder = plan_episode(dataclasses.replace(cfg, noise=NoiseConfig(sigma_q_deg=0.5)))
    assert not np.array_equal(other.noise_q, a.noise_q)
    np.testing.assert_allclose(louder.noise_q, a.noise_q * (0.5 / 0.172), rtol=1e-12)
    assert louder.noise_q is not a.noise_q
    # the load's schedule likewise (τ_l = 10 N·m from 5 s on by default; here from 0.25 s)
    from puma_ismc.disturbances import StepLoad

    at = dataclasses.replace(cfg, load=LoadConfig(time=0.25))
    la, lb = plan_episode(at), plan_episode(dataclasses.replace(at, seed=42))
    assert la.load is lb.load and not la.load.flags.writeable
    np.testing.assert_array_equal(la.load, StepLoad(0.25).schedule(np.arange(500) * 1e-3))
    assert la.load[249].sum() == 0.0 and (la.load[250] == 10.0).all()


def test_a_recording_keeps_the_controllers_complete_parameters_once(plant):
    # run from Python with no parameters, or with an instance: the recording's config holds the
    # complete set (the figures and facts read it), its metadata the facts, not a second copy
    from puma_ismc.controllers.ismc import ISMC

    short = dict(duration=0.01, noise=QUIET)
    rec = run_episode(EpisodeConfig(**short), plant)
    assert rec.config.controller.params["K0"] == 60.0 and len(rec.config.controller.params) == 8
    assert "params" not in rec.meta["controller"]
    assert rec.meta["controller"]["facts"]["surface_pole"] == 5.0
    inst = run_episode(EpisodeConfig(**short), plant, controller=ISMC(K=7.0))
    assert inst.config.controller.params["K"] == 7.0
    assert inst.meta["controller"]["facts"]["surface_pole"] == 7.0


def test_a_slow_controller_step_is_warned_once_naming_the_controller(plant, monkeypatch):
    # an injected clock that advances 20 s a read (one read every 1000 steps: 20 ms a step,
    # twice the budget): the warning comes once and names the controller; the numbers do not
    # change. A clock that advances 5 s a read (5 ms a step) stays silent.
    import warnings

    from puma_ismc.episode import loop

    cfg = EpisodeConfig(duration=2.0, noise=QUIET)
    base = run_episode(cfg, plant)
    ticks = iter(range(10**6))
    monkeypatch.setattr(loop, "clock", lambda: 20.0 * next(ticks))
    with pytest.warns(
        loop.SlowStepWarning, match=r"controller ISMC: steps 0–999 took 20\.0 ms"
    ) as w:
        rec = run_episode(cfg, plant)
    assert len([x for x in w if issubclass(x.category, loop.SlowStepWarning)]) == 1
    np.testing.assert_array_equal(rec.q, base.q)
    ticks = iter(range(10**6))
    monkeypatch.setattr(loop, "clock", lambda: 5.0 * next(ticks))
    with warnings.catch_warnings():
        warnings.simplefilter("error", loop.SlowStepWarning)
        run_episode(cfg, plant)
