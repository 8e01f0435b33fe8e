"""A paper-style simulation: the closed form of eq. 24 integrated with RK4 in numpy.

This is how the paper's results would be produced without a physics engine. It runs the same
plan (reference, noise, load) and the same controller as :func:`puma_ismc.episode.run_episode`,
with a zero-order hold at the control period, torque saturation at the paper's limits and
τ − τ_l entering eq. 24. It serves as a cross-check of the MuJoCo plant and as the benchmark's
baseline (d).
"""

from __future__ import annotations

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.config import EpisodeConfig
from puma_ismc.episode import make_controller, plan_episode


def acceleration(q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """q̈ from eq. 24: M(q) q̈ = τ − C(q, q̇)q̇ − G(q), τ already net of the load (N·m)."""
    return np.linalg.solve(pm.mass_matrix(q), tau - pm.bias(q, qd))


def simulate(cfg: EpisodeConfig) -> dict[str, np.ndarray]:
    """Closed-form episode; returns t, q, qd, tau (one row per control step, like a Recording)."""
    plan = plan_episode(cfg)
    n, h = plan.n, cfg.physics.timestep
    lim = pm.TORQUE_LIMITS_ARM
    ctrl = make_controller(cfg)
    ctrl.reset((3,))
    q, qd = plan.q0.astype(float), plan.qd0.astype(float)
    Q, QD, TAU = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    ref = plan.ref
    for k in range(n):
        Q[k], QD[k] = q, qd
        u = ctrl(
            plan.t[k],
            q + plan.noise_q[k],
            qd + plan.noise_qd[k],
            ref.pos[k],
            ref.vel[k],
            ref.acc[k],
        )
        tau = np.clip(u, -lim, lim)
        TAU[k] = tau
        net = tau - plan.load[k]
        for _ in range(plan.substeps):
            k1v, k1a = qd, acceleration(q, qd, net)
            k2v, k2a = qd + 0.5 * h * k1a, acceleration(q + 0.5 * h * k1v, qd + 0.5 * h * k1a, net)
            k3v, k3a = qd + 0.5 * h * k2a, acceleration(q + 0.5 * h * k2v, qd + 0.5 * h * k2a, net)
            k4v, k4a = qd + h * k3a, acceleration(q + h * k3v, qd + h * k3a, net)
            q = q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            qd = qd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
    return {"t": plan.t, "q": Q, "qd": QD, "tau": TAU}
