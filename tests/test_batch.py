"""The batch path gives the single-episode runner's arrays, bit for bit."""

import dataclasses

import numpy as np
import pytest

from puma_ismc.config import (
    ControllerConfig,
    EpisodeConfig,
    LoadConfig,
    ReferenceConfig,
    VariationConfig,
)
from puma_ismc.episode import ARRAYS, run_batch, run_episode


def _mixed():
    base = EpisodeConfig(duration=1.5)
    cfgs = [
        dataclasses.replace(
            base,
            name=f"j{i}",
            seed=i,
            controller=ControllerConfig(
                "ismc/" + ("sat", "sign", "tanh")[i % 3], {"K0": 55.0 + 5 * i}
            ),
            variation=VariationConfig(
                payload_mass=1.5 * (i % 2), mass_scale=(1.0, 0.9, 1.1)[i % 3]
            ),
            load=LoadConfig(time=0.5 + 0.1 * i, torque=(10.0, -5.0 * i, 2.0)),
        )
        for i in range(6)
    ]
    cfgs += [
        dataclasses.replace(
            base,
            name=f"t{i}",
            seed=20 + i,
            space="task",
            reference=ReferenceConfig(kind="circle", radius=0.08 + 0.01 * i),
            controller=ControllerConfig(kind),
        )  # fmt: skip
        for i, kind in enumerate(["ismc/sat", "pd_gravity", "ismc/sign"])
    ]
    cfgs.append(
        dataclasses.replace(base, name="ct", controller=ControllerConfig("computed_torque"))
    )
    return cfgs


def test_batch_equals_single_episode_runner_bit_for_bit():
    cfgs = _mixed()
    batched = run_batch(cfgs)
    for cfg, b in zip(cfgs, batched, strict=True):
        s = run_episode(cfg)
        assert b.name == s.name and b.status == s.status
        for k in ARRAYS:
            np.testing.assert_array_equal(b.arrays[k], s.arrays[k], err_msg=f"{cfg.name}: {k}")


@pytest.mark.parametrize("load", [1e5, 1e9])  # 1e9: MuJoCo flags the state as bad (NaN)
def test_diverging_episode_stops_alone_with_status(load):
    ok = EpisodeConfig(duration=1.0, seed=1)
    # an absurd integral gain and a huge load: the arm spins up past max_qd
    wild = dataclasses.replace(
        ok, name="wild", controller=ControllerConfig("ismc/sat", {"K0": 0.0, "K1": 0.0, "K2": 1e7}),
        load=LoadConfig(time=0.0, torque=(load,) * 3), max_qd=50.0,
    )  # fmt: skip
    a, b = run_batch([ok, wild])
    assert a.status == "ok" and len(a.t) == 1000
    assert b.status == "diverged" and "diverged at t" in b.message and len(b.t) < 1000
    single = run_episode(wild)
    assert single.status == "diverged" and len(single.t) == len(b.t)
    np.testing.assert_array_equal(single.q, b.q)


def test_invalid_config_in_batch_fails_before_running():
    from puma_ismc.exceptions import ConfigError

    bad = EpisodeConfig(space="task")  # constant reference in task space
    with pytest.raises(ConfigError, match="space"):
        run_batch([EpisodeConfig(duration=0.1), bad])


def test_task_kinematics_fast_path_same_bits_single_and_batch_and_equals_eq_25_26():
    from puma_ismc import paper_model as pm
    from puma_ismc.controllers.base import matvec, matvec_t

    rng = np.random.default_rng(3)
    q, qd, f = rng.uniform(-3, 3, (50, 3)), rng.normal(size=(50, 3)), 100 * rng.normal(size=(50, 3))
    x, xd, jt = pm.task_kinematics(q, qd)
    tau = jt(f)
    for i in range(len(q)):
        xi, xdi, jti = pm.task_kinematics(q[i], qd[i])
        np.testing.assert_array_equal(xi, x[i])
        np.testing.assert_array_equal(xdi, xd[i])
        np.testing.assert_array_equal(jti(f[i]), tau[i])
    J = pm.jacobian(q)
    np.testing.assert_allclose(x, pm.forward_kinematics(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(xd, matvec(J, qd), rtol=0, atol=1e-14)
    np.testing.assert_allclose(tau, matvec_t(J, f), rtol=0, atol=1e-12)


@pytest.fixture
def small_lanes(monkeypatch):
    """Lanes of one episode or more, so that a handful of episodes exercises them."""
    from puma_ismc.episode import runner

    monkeypatch.setattr(runner, "LANE_MIN_EPISODES", 1)


def test_a_small_group_runs_as_one_lane_on_every_thread(monkeypatch):
    # fewer than LANES × LANE_MIN_EPISODES episodes: one lane, in the caller's thread, with
    # all the threads for its Batch (two lanes would mostly wait for the GIL)
    import threading

    from puma_ismc.episode import runner

    ran = []
    real = runner._run_group

    def spy(group, *a, **k):
        ran.append((len(group), k["nthread"], threading.current_thread().name))
        return real(group, *a, **k)

    monkeypatch.setattr(runner, "_run_group", spy)
    n = runner.LANES * runner.LANE_MIN_EPISODES - 1
    cfgs = [dataclasses.replace(EpisodeConfig(duration=0.02), name=f"e{i}", seed=i)
            for i in range(n)]  # fmt: skip
    run_batch(cfgs, nthread=2)
    assert ran == [(n, 2, threading.current_thread().name)]
    ran.clear()
    run_batch([*cfgs, dataclasses.replace(cfgs[0], name="one-more")], nthread=2)
    assert sorted(r[:2] for r in ran) == [(n // 2 + 1, 1)] * 2


def test_lanes_do_not_change_the_episodes(monkeypatch, small_lanes):
    # two lanes (the default on ≥ 2 cores) or one (nthread=1): the same arrays, in order
    import threading

    from puma_ismc.episode import runner

    cfgs = [
        dataclasses.replace(EpisodeConfig(duration=0.3), name=f"e{i}", seed=i,
                            controller=ControllerConfig("ismc/sat", {"K0": 50.0 + i}))
        for i in range(5)
    ]  # fmt: skip
    ran: list[tuple[list[str], str]] = []  # each stepped group: its episodes and its thread
    real = runner._run_group

    def spy(group, *a, **k):
        ran.append(([c.name for c in group], threading.current_thread().name))
        return real(group, *a, **k)

    monkeypatch.setattr(runner, "_run_group", spy)
    one = run_batch(cfgs, nthread=1)
    assert ran == [(["e0", "e1", "e2", "e3", "e4"], threading.current_thread().name)]
    ran.clear()
    two = run_batch(cfgs, nthread=2)
    # the group split in two lanes, 3 + 2 episodes (every other one, so that the lanes share
    # a sorted group's costs), each on a lane thread of its own
    assert sorted(names for names, _ in ran) == [["e0", "e2", "e4"], ["e1", "e3"]]
    threads = [th for _, th in ran]
    assert len(set(threads)) == 2 and all(th.startswith("puma-ismc-lane") for th in threads)
    assert [r.name for r in two] == [c.name for c in cfgs]
    for a, b in zip(one, two, strict=True):
        for k in ARRAYS:
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=f"{a.name}: {k}")


def test_the_last_lane_takes_the_threads_of_the_lane_that_ended_and_keeps_the_bits(
    monkeypatch, small_lanes
):
    # One group of four episodes in two lanes. Lane 1 (the odd episodes) diverges in its first
    # steps; lane 0 then steps on both threads. Its episodes have plants of their own (a
    # payload: set_models), and one of them diverges after the hand-over (a 1e9 N·m load at
    # 0.4 s; its message counts MuJoCo's bad-state warnings, which the new batch raised), so
    # that the new batch then steps a subset of the episodes.
    from puma_ismc.episode import steppers

    base = EpisodeConfig(duration=0.8, controller=ControllerConfig("ismc/sat"), max_qd=50.0)
    wild = dataclasses.replace(
        base, controller=ControllerConfig("ismc/sat", {"K0": 0.0, "K1": 0.0, "K2": 1e7}),
        load=LoadConfig(time=0.0, torque=(1e5,) * 3),
    )  # fmt: skip
    late = dataclasses.replace(base, load=LoadConfig(time=0.4, torque=(1e9,) * 3))
    cfgs = [
        dataclasses.replace(base, name="ok", seed=1,
                            variation=VariationConfig(payload_mass=1.5)),
        dataclasses.replace(wild, name="wild1", seed=2),
        dataclasses.replace(late, name="late", seed=3),
        dataclasses.replace(wild, name="wild2", seed=4),
    ]  # fmt: skip
    taken: list[int] = []
    real_take = steppers.ThreadShare.take

    def spy(self):
        n = real_take(self)
        if n:
            taken.append(n)
        return n

    monkeypatch.setattr(steppers.ThreadShare, "take", spy)
    two = run_batch(cfgs, nthread=2)
    assert taken == [1]  # lane 0 took lane 1's thread once
    assert [r.status for r in two] == ["ok", "diverged", "diverged", "diverged"]
    assert len(two[1].t) < 100 and 400 < len(two[2].t) < 800 and len(two[0].t) == 800
    assert "warnings 0" not in two[2].message
    one = run_batch(cfgs, nthread=1)  # one lane, one thread: nothing handed over
    for a, b in zip(one, two, strict=True):
        assert (a.status, a.message) == (b.status, b.message)
        for k in ARRAYS:
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=f"{a.name}: {k}")


def test_thread_share_gives_the_free_threads_to_the_last_lane_only_once():
    from puma_ismc.episode.steppers import ThreadShare

    share = ThreadShare(3)
    assert share.take() == 0  # nothing free yet
    share.release(2)
    assert share.take() == 0  # two lanes still running: neither takes
    share.release(1)
    assert share.take() == 3  # the last lane takes every free thread
    assert share.take() == 0  # once


_CTRL_C = """
import os, signal, sys, threading
import numpy as np
signal.signal(signal.SIGINT, signal.default_int_handler)
from puma_ismc.config import ControllerConfig, EpisodeConfig
from puma_ismc.episode import EpisodeAborted, run_batch, runner

runner.LANE_MIN_EPISODES = 1  # two episodes, two lanes


class SignalsOnceBothLanesRun:
    # batchable; when both lanes have stepped to t = 0.1 s, the second sends SIGINT (Ctrl-C)
    batchable = True
    lock, arrived = threading.Lock(), set()

    def reset(self, shape):
        self.seen = False

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        if t >= 0.1 and not self.seen:
            self.seen = True
            with self.lock:
                self.arrived.add(id(self))
                if len(self.arrived) == 2:
                    os.kill(os.getpid(), signal.SIGINT)
        return np.zeros_like(q)


if __name__ == "__main__":  # the batch imports this file again for its controller
    ctrl = ControllerConfig(sys.argv[0] + ":SignalsOnceBothLanesRun")
    cfgs = [EpisodeConfig(duration=120.0, seed=i, name=f"e{i}", controller=ctrl)
            for i in range(2)]
    try:
        run_batch(cfgs, nthread=2)
        print("finished")
    except EpisodeAborted as exc:
        recs = exc.recordings
        print(type(exc.__cause__).__name__, *sorted(r.status for r in recs),
              *(len(r.t) for r in recs))
"""


def test_ctrl_c_stops_every_lane_and_keeps_their_steps(tmp_path):
    # Ctrl-C reaches the main thread, which waits for the lanes: each lane (one episode each
    # here) must stop at its next step rather than run its 120 000 steps, and hand them back.
    # The signal is sent from inside the loop once both lanes have stepped past t = 0.1 s
    # (no timer): each lane keeps its first 100 steps at least and far fewer than 120 000.
    import subprocess
    import sys

    script = tmp_path / "ctrl_c.py"
    script.write_text(_CTRL_C)
    p = subprocess.run([sys.executable, str(script)], capture_output=True,
                       text=True, timeout=120, check=True)  # fmt: skip
    words = p.stdout.split()
    assert words[:3] == ["KeyboardInterrupt", "interrupted", "interrupted"], p.stdout + p.stderr
    assert all(100 <= int(k) < 120_000 for k in words[3:]) and len(words) == 5


class _FailsInTheSmallerLane:
    """A batchable controller that raises at t = 0.1 s when it runs two episodes (the smaller
    of the lanes of five)."""

    batchable = True

    def reset(self, shape):
        self.B = shape[0]

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        if self.B == 2 and t >= 0.1 - 1e-9:
            raise RuntimeError("forced in one lane")
        return np.zeros_like(q)


def test_a_lane_that_raises_keeps_the_other_lanes_episodes(small_lanes):
    from puma_ismc.episode import EpisodeAborted

    ctrl = ControllerConfig(f"{__name__}:_FailsInTheSmallerLane")
    cfgs = [dataclasses.replace(EpisodeConfig(duration=0.3), name=f"e{i}", seed=i, controller=ctrl)
            for i in range(5)]  # fmt: skip
    with pytest.raises(EpisodeAborted) as exc:
        run_batch(cfgs, nthread=2)
    recs = exc.value.recordings
    assert [r.name for r in recs] == [c.name for c in cfgs]
    # the lane of two holds e1 and e3
    assert [r.status for r in recs] == ["ok", "error", "ok", "error", "ok"]
    assert [len(r.t) for r in recs] == [300, 100, 300, 100, 300]
    assert "forced in one lane" in recs[3].message
    assert isinstance(exc.value.__cause__, RuntimeError)


class _Overflows:
    """A batchable controller whose torque overflows: inf, or FloatingPointError where the
    caller asked numpy to raise."""

    batchable = True

    def reset(self, shape):
        pass

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        return (q + 1.0) * 1e308 * 10.0


def test_lanes_run_in_the_callers_numpy_error_state(small_lanes):
    from puma_ismc.episode import EpisodeAborted

    ctrl = ControllerConfig(f"{__name__}:_Overflows")
    cfgs = [dataclasses.replace(EpisodeConfig(duration=0.1), name=f"e{i}", seed=i, controller=ctrl)
            for i in range(4)]  # fmt: skip
    with np.errstate(over="raise"), pytest.raises(EpisodeAborted) as exc:
        run_batch(cfgs, nthread=2)
    assert isinstance(exc.value.__cause__, FloatingPointError)
    with np.errstate(over="ignore"):
        recs = run_batch(cfgs, nthread=2)  # inf: the loop ends each episode with "error"
    assert [r.status for r in recs] == ["error"] * 4


class _ResetFailsInTheSmallerLane:
    """Batchable; its reset raises for the lane of two episodes. In the other lane its first
    call waits until the batch's stop event (:data:`STOPS`) is set, then it counts its calls."""

    batchable = True
    calls = 0

    def reset(self, shape):
        if shape[0] == 2:
            raise RuntimeError("reset failed in one lane")

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        assert STOPS and STOPS[-1].wait(60.0), "the failing lane never set the stop event"
        type(self).calls += 1
        return np.zeros_like(q)


STOPS: list = []  # the stop events of the batches run under _recorded_stop


def test_a_lane_that_fails_before_its_loop_stops_the_other_lane(monkeypatch, small_lanes):
    # no steps to keep from the failing lane: the error comes out as it is, and the other lane
    # stops at its next step instead of simulating its 60 s episodes. Its controller holds its
    # first step until the failing lane has set the stop event (recorded, not timed): it is
    # then called exactly once.
    import threading
    import types

    from puma_ismc.episode import runner

    def event() -> threading.Event:
        STOPS.append(threading.Event())
        return STOPS[-1]

    monkeypatch.setattr(runner, "threading", types.SimpleNamespace(Event=event))
    ctrl = ControllerConfig(f"{__name__}:_ResetFailsInTheSmallerLane")
    cfgs = [dataclasses.replace(EpisodeConfig(duration=60.0), name=f"e{i}", seed=i, controller=ctrl)
            for i in range(5)]  # fmt: skip
    with pytest.raises(RuntimeError, match="reset failed in one lane"):
        run_batch(cfgs, nthread=2)
    assert len(STOPS) == 1 and STOPS[0].is_set()
    assert _ResetFailsInTheSmallerLane.calls == 1


def test_lanes_plan_with_the_controllers_resolved_before_they_start(monkeypatch, small_lanes):
    # a file.py plugin edited during a long batch must not change the code of later lanes or
    # groups: every controller is resolved once, up front, in the caller's thread
    import threading

    from puma_ismc.episode import plan

    threads = []
    real = plan.resolve

    def spy(name):
        threads.append(threading.current_thread() is threading.main_thread())
        return real(name)

    monkeypatch.setattr(plan, "resolve", spy)
    cfgs = [dataclasses.replace(EpisodeConfig(duration=0.05), name=f"e{i}", seed=i)
            for i in range(4)]  # fmt: skip
    run_batch(cfgs, nthread=2)
    assert threads and all(threads)


def test_closed_form_batch_equals_its_single_episodes_and_mujoco_within_the_model_fit():
    # the batched closed form (ClosedFormStepper with batched=True: eq. 24, RK4 in numpy on
    # (B, 3) rows) gives each episode's arrays as the single closed form does, bit for bit
    # (np.linalg.solve and the paper model act per row); against MuJoCo the plants differ by the
    # fit residuals only (|ΔM|/|M| ≤ 3.6e-4, |ΔG| ≤ 5e-3 N·m, README's model table): over the
    # saturated 1.6 rad transient ≲ 3.6e-4 · 1.6 ≈ 6e-4 rad, plus ΔG/Kp ≤ 2e-5 rad at
    # Kp ≥ 300, so 1e-3 rad bounds q, as for the single episode in test_episode.py
    from puma_ismc.config import NoiseConfig

    quiet = [dataclasses.replace(EpisodeConfig(duration=1.5), name=f"pd{i}", noise=NoiseConfig(
        enabled=False), controller=ControllerConfig("pd_gravity", {"Kp": kp}))
        for i, kp in enumerate((300.0, 700.0))]  # fmt: skip
    noisy = [dataclasses.replace(EpisodeConfig(duration=0.5), name=f"{law}{i}", seed=i,
                                 reference=ReferenceConfig(kind="sinusoid"),
                                 controller=ControllerConfig(f"ismc/{law}", {"K0": 55.0 + 5 * i}))
             for law in ("sat", "sign") for i in range(2)]  # fmt: skip
    cfgs = quiet + noisy
    batch = run_batch(cfgs, engine="closed_form")
    assert all(r.meta["engine"] == "closed_form" and r.meta["batch_mode"] == "vectorised"
               for r in batch)  # fmt: skip
    for c, b in zip(cfgs, batch, strict=True):
        a = run_episode(c, engine="closed_form")
        for k in ARRAYS:
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=f"{c.name}: {k}")
    mj = run_batch(quiet)
    for cf, m in zip(batch[:2], mj, strict=True):
        assert 0 < np.abs(cf.q - m.q).max() < 1e-3, cf.name  # two engines, one arm


def _terms(rec):
    """A measure of a recording: its name, thread, final error and commanded-torque sum."""
    import threading

    return rec.name, threading.current_thread().name, rec.e[-1].tolist(), float(rec.tau_cmd.sum())


@pytest.mark.parametrize("nthread", [1, 2])
def test_measure_gives_each_recordings_value_in_order_from_the_lane_that_ran_it(
    small_lanes, nthread
):
    cfgs = [
        dataclasses.replace(EpisodeConfig(duration=0.3), name=f"e{i}", seed=i,
                            controller=ControllerConfig("pd_gravity", {"Kp": 400.0 + 20 * i}))
        for i in range(5)
    ]  # fmt: skip
    want = [_terms(r) for r in run_batch(cfgs, nthread=nthread)]
    got = run_batch(cfgs, nthread=nthread, measure=_terms)
    assert [g[0] for g in got] == [c.name for c in cfgs]
    assert [(g[2], g[3]) for g in got] == [(w[2], w[3]) for w in want]
    threads = {g[1] for g in got}
    if nthread == 2:  # measured in the two lanes, not after them in the caller's thread
        assert len(threads) == 2 and all(t.startswith("puma-ismc-lane") for t in threads)


def test_with_measure_an_aborted_batch_carries_only_recordings(small_lanes):
    from puma_ismc.episode import EpisodeAborted, Recording

    ctrl = ControllerConfig(f"{__name__}:_FailsInTheSmallerLane")
    cfgs = [dataclasses.replace(EpisodeConfig(duration=0.3), name=f"e{i}", seed=i, controller=ctrl)
            for i in range(5)]  # fmt: skip
    with pytest.raises(EpisodeAborted) as exc:
        run_batch(cfgs, nthread=2, measure=_terms)
    recs = exc.value.recordings
    # the lane of three finished and measured its episodes; the lane of two stopped
    assert all(isinstance(r, Recording) for r in recs)
    assert [r.name for r in recs] == ["e1", "e3"] and {r.status for r in recs} == {"error"}
