"""The benchmark's floor replays the recorded episodes: same plants, states and engine inputs."""

import dataclasses

import pytest

from experiments.common.floor import Floor
from puma_ismc.config import EpisodeConfig, LoadConfig
from puma_ismc.episode import run_batch, run_episode
from puma_ismc.episode.runner import _plants
from puma_ismc.nonidealities.config import NonidealConfig

#: A short joint-space episode with the load stepping in half-way.
BASE = EpisodeConfig(duration=0.4, load=LoadConfig(time=0.2))


def _with(tables: dict) -> EpisodeConfig:
    return dataclasses.replace(BASE, nonideal=NonidealConfig.from_data(tables, "nonideal."))


@pytest.mark.parametrize(
    "cfg",
    [BASE, _with({"friction": {"enabled": True}}), _with({"preset": "realistic"})],
    ids=["paper", "friction", "realistic"],
)
def test_floor_replays_an_episode_bit_for_bit(cfg):
    rec = run_episode(cfg)
    floor = Floor.of(_plants([cfg], None), [rec], 1)
    assert floor.replays() == 0.0


def test_floor_replays_a_batch_of_distinct_plants():
    fr = _with({"friction": {"enabled": True}})
    cfgs = [dataclasses.replace(c, name=f"e{i}", seed=i) for i, c in enumerate([BASE, fr, fr])]
    recs = run_batch(cfgs, nthread=2)
    assert Floor.of(_plants(cfgs, None), recs, 2).replays() == 0.0


def test_floor_without_the_load_runs_another_trajectory():
    """What the check is for: leaving the load (qfrc_applied) out changes the trajectory."""
    rec = run_episode(BASE)
    plant = _plants([BASE], None)[0]
    floor = Floor.of([plant], [rec], 1)
    floor.control[:, :, plant.nu :] = 0.0  # qfrc_applied dropped: no load
    # 10 N·m on each joint for 0.2 s, open loop: ½·(τ_l/M22)·t² ≈ 0.03 rad on joint 2 alone
    assert floor.replays() > 1e-3
