"""Super-twisting (a built-in added as one module): it reaches s = 0 and rejects the load."""

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.config import ControllerConfig, EpisodeConfig, NoiseConfig
from puma_ismc.episode import run_episode


def test_super_twisting_reaches_the_surface_and_v_carries_gravity_and_load(plant):
    # Noise off. After the load (5 s) the integral v must supply G(q) + τ_l (the steady state
    # of eq. 24 with s = 0); with sgn at 1 kHz, s chatters in a band of about dt·k2/M_min
    # (≈ 1e-3 · 200 / 1 = 0.2 rad/s), so the bounds are: |mean s| small against that band,
    # the position error ≤ 1 mrad (the harness' zero-error threshold) and v within 5 % of the
    # 10 N·m load of G + τ_l.
    cfg = EpisodeConfig(controller=ControllerConfig("super_twisting"), noise=NoiseConfig(False))
    rec = run_episode(cfg, plant)
    assert rec.status == "ok"
    last = rec.t >= rec.t[-1] - 1.0
    assert np.abs(rec.e[last].mean(axis=0)).max() < 1e-3
    assert np.abs(rec.signals["s"][last].mean(axis=0)).max() < 0.05
    need = pm.gravity(rec.q[last, :3]).mean(axis=0) + rec.load[last].mean(axis=0)
    np.testing.assert_allclose(rec.signals["v"][last].mean(axis=0), need, atol=0.5)
