"""Sweeps: seeds from SeedSequence.spawn, local vs Dask results, divergence in a sweep."""

import csv
import dataclasses

import pytest

from puma_ismc.config import EpisodeConfig
from puma_ismc.sweep import Ranges, draws, episode_for, run_sweep

BASE = EpisodeConfig(duration=1.0)


def test_draws_depend_only_on_root_and_index():
    a, b = draws(5, 42), draws(8, 42)
    assert a == b[:5]
    assert draws(5, 43)[0] != a[0]
    r = Ranges()
    for d in b:
        assert r.payload_mass[0] <= d.payload_mass <= r.payload_mass[1]
        assert all(r.load_torque[0] <= v <= r.load_torque[1] for v in d.load_torque)


def test_chunking_does_not_change_results():
    cfgs = [episode_for(BASE, c, d) for c in ("pd_gravity", "ismc/sat") for d in draws(4, 1)]
    assert run_sweep(cfgs, chunk_size=3, progress=False) == run_sweep(
        cfgs, chunk_size=8, progress=False
    )


def test_sweep_goes_on_when_an_episode_diverges():
    ok = episode_for(BASE, "ismc/sat", draws(1, 5)[0])
    # saturated torques alone cannot spin the arm past max_qd; a huge load (qfrc_applied) can
    wild = dataclasses.replace(
        ok, name="wild", max_qd=20.0,
        load=dataclasses.replace(ok.load, time=0.1, torque=(1e5, 1e5, 1e5)),
    )  # fmt: skip
    rows = run_sweep([ok, wild, ok], chunk_size=2, progress=False)
    assert [r["status"] for r in rows] == ["ok", "diverged", "ok"]
    assert rows[0] == rows[2]


@pytest.mark.slow
def test_robustness_study_on_a_local_dask_cluster_equals_local(tmp_path):
    from dask.distributed import LocalCluster

    from experiments.robustness import main

    # chunk_size 2: 9 episodes make 5 Dask tasks, spread over 2 workers
    args = [
        "--episodes", "3", "--set", "episode.duration=1.0", "--set", "worst=0",
        "--set", "chunk_size=2", "--no-progress",
    ]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "local")]) == 0
    with LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert (
            main([*args, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")])
            == 0
        )
    local, dask = (
        list(csv.DictReader((tmp_path / d / "episodes.csv").read_text().splitlines()))
        for d in ("local", "dask")
    )
    assert len(local) == 9 and local == dask


def test_bad_scheduler_and_ranges_fail_before_running(tmp_path, capsys):
    from experiments.robustness import main

    with pytest.raises(SystemExit) as e:
        main(["--scheduler", "http://x", "--out", str(tmp_path / "a")])
    assert e.value.code == 2 and "tcp://HOST:PORT" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--set", "ranges.mass_scale=[1.2, 0.8]", "--out", str(tmp_path / "b")])
    assert "ranges.mass_scale" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
