"""A recording's derived arrays are computed when first read, with the bits of an eager one."""

import dataclasses
import pickle

import numpy as np

from puma_ismc import paper_model as pm
from puma_ismc.config import ControllerConfig, EpisodeConfig, ReferenceConfig
from puma_ismc.episode import ARRAYS, run_episode
from puma_ismc.episode.plan import plan_episode
from puma_ismc.episode.recording import DERIVED, RecordedArrays


def _task():
    return dataclasses.replace(
        EpisodeConfig(duration=0.4), space="task", reference=ReferenceConfig(kind="circle"),
        controller=ControllerConfig("ismc/sat"),
    )  # fmt: skip


def test_derived_arrays_wait_for_their_first_read_and_are_kept():
    rec = run_episode(_task())
    a = rec.arrays
    assert isinstance(a, RecordedArrays)
    assert not set(DERIVED) & set(a._arrays)  # nothing derived yet
    assert list(a) == list(ARRAYS) and len(a) == len(ARRAYS) and "e_meas" in a
    e = rec.e
    assert {"e", "ed", "x"} <= set(a._arrays)  # e in task space is eq. 25's x − x_d
    assert rec.e is e and "e_meas" not in a._arrays


def test_derived_arrays_are_the_physics_of_the_stored_ones():
    rec = run_episode(_task())
    q, qd = rec.q[:, :3], rec.qd[:, :3]
    np.testing.assert_array_equal(rec.x, pm.forward_kinematics(q))
    np.testing.assert_array_equal(rec.e, rec.x - rec.x_ref)  # the circle's reference is x_ref
    np.testing.assert_allclose(rec.ed[1:], (pm.jacobian(q) @ qd[..., None])[1:, :, 0]
                               - np.gradient(rec.x_ref, rec.dt, axis=0)[1:], atol=2e-3)  # fmt: skip
    plan = plan_episode(rec.config)  # the same seed: the same noise
    np.testing.assert_array_equal(rec.q_meas, rec.q + plan.noise_q)
    np.testing.assert_array_equal(rec.qd_meas, rec.qd + plan.noise_qd)
    assert np.abs(rec.q_meas - rec.q).max() > 0  # the paper's noise is on
    np.testing.assert_array_equal(rec.saturated, np.abs(rec.tau_cmd) > pm.TORQUE_LIMITS[:3])


def test_read_order_does_not_change_the_bits_and_pickles_as_a_plain_dict():
    cfg = _task()
    a, b = run_episode(cfg), run_episode(cfg)
    for k in reversed(ARRAYS):  # b read in the other order
        b.arrays[k]
    for k in ARRAYS:
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=k)
    fresh = run_episode(cfg)
    got = pickle.loads(pickle.dumps(fresh.arrays))
    assert type(got) is dict and list(got) == list(ARRAYS)
    for k in ARRAYS:
        np.testing.assert_array_equal(got[k], a.arrays[k], err_msg=k)
