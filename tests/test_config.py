"""Configuration: TOML files, --set overrides and errors that name the key."""

import subprocess
import sys
from pathlib import Path

import pytest

from puma_ismc.config import ConfigError, ExperimentConfig, load_experiment, parse_override

CONFIGS = Path(__file__).resolve().parent.parent / "experiments" / "configs"


def test_resolved_config_round_trips_through_toml(tmp_path):
    from puma_ismc.config import to_toml

    cfg = load_experiment(CONFIGS / "task_space.toml", ["noise.enabled=false", "seed=7"])
    (tmp_path / "c.toml").write_text(to_toml(cfg))
    assert load_experiment(tmp_path / "c.toml") == cfg


@pytest.mark.parametrize("name", ["joint_space", "task_space"])
def test_shipped_configs_load_with_paper_gains(name):
    cfg = load_experiment(CONFIGS / f"{name}.toml")
    scale = 10.0 if name == "task_space" else 1.0
    assert cfg.controller.Kp == 500.0 * scale and cfg.controller.Kd == 100.0 * scale
    gains = (cfg.controller.K0, cfg.controller.K1, cfg.controller.K2)
    assert gains == (60.0 * scale, 50.0 * scale, 200.0 * scale)
    assert cfg.controller.K == 5.0 and cfg.controller.alpha == 0.5
    assert cfg.load.torque == (10.0, 10.0, 10.0) and cfg.load.time == 5.0


def test_overrides_are_typed():
    cfg = load_experiment(
        CONFIGS / "joint_space.toml",
        ["controller.K0=80", "noise.enabled=false", "controller.gravity_at=reference", "seed=5"],
    )
    assert cfg.controller.K0 == 80.0 and cfg.noise.enabled is False and cfg.seed == 5
    assert cfg.controller.gravity_at == "reference"  # a bare word is read as a string
    assert parse_override("load.torque=[1, 2, 3]") == (["load", "torque"], [1, 2, 3])


def test_expand_gives_one_episode_per_reference_and_controller():
    cfg = load_experiment(CONFIGS / "joint_space.toml")
    eps = cfg.episodes()
    assert len(eps) == len(cfg.references) * len(cfg.controllers)
    assert {e.name for e in eps} >= {"constant-pd_gravity", "sinusoid-ismc_sat"}
    assert all(e.seed == cfg.seed for e in eps)


@pytest.mark.parametrize(
    "override, words",
    [
        ("controller.Kp=-5", ["controller.Kp", "-5", "≥ 0"]),
        ("controller.alpha=1.5", ["controller.alpha", "[0.0, 1.0]"]),
        ("controller.alpha=-0.1", ["controller.alpha"]),
        ("controller.phi=0", ["controller.phi", "> 0"]),
        ("controller.K0=nan", ["controller.K0", "not finite"]),
        ("load.time=inf", ["load.time", "not finite"]),
        ("controller.K1='fast'", ["controller.K1", "'fast'", "finite number"]),
        ("noise.enabled=1", ["noise.enabled", "true or false"]),
        ("seed=1.5", ["seed", "integer"]),
        ("load.torque=[1, 2]", ["load.torque", "3 finite numbers"]),
        ("controller.K9=1", ["unknown key controller.K9", "K0"]),
        ("bogus=1", ["unknown key bogus"]),
        ("controller.switching=sigmoid", ["controller.switching"]),
        ("controllers=['pd_gravity', 'lqr']", ["controllers", "'lqr' is unknown"]),
        ("controllers=['pd_gravity', 'pd_gravity']", ["controllers", "appears twice"]),
        ("duration=1e6", ["duration", "(0.0, 600.0]"]),
        ("controller.switching=sign", ["controller.switching", "`controllers` list"]),
        ("reference.kind=sinusoid", ["reference.kind", "`references` list"]),
        ("reference.center=[5, 5, 5]", ["reference", "reach"]),
    ],
)
def test_invalid_values_name_the_key(override, words):
    from puma_ismc.episode import validate

    name = "task_space" if override.startswith("reference.center") else "joint_space"
    with pytest.raises(ConfigError) as exc:
        for ep in load_experiment(CONFIGS / f"{name}.toml", [override]).episodes():
            validate(ep)
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))


def test_bad_override_syntax():
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_override("controller.K0")


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="nope.toml"):
        load_experiment(tmp_path / "nope.toml")


def test_experiment_cli_fails_before_running(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run(
        [sys.executable, "-m", "experiments.joint_space", "--out", str(out), "--no-serve",
         "--set", "controller.alpha=2"],
        capture_output=True, text=True, cwd=CONFIGS.parent.parent,
    )  # fmt: skip
    assert p.returncode == 2
    assert "controller.alpha" in p.stderr and "[0.0, 1.0]" in p.stderr
    assert not out.exists()


def test_space_and_reference_must_agree():
    from puma_ismc.episode import validate

    cfg = ExperimentConfig(space="task", references=("constant",))
    with pytest.raises(ConfigError, match="space"):
        validate(cfg.episodes()[0])


def test_episode_config_lists_the_allowed_switching_functions():
    from puma_ismc.config import EpisodeConfig, from_dict

    with pytest.raises(
        ConfigError, match=r"controller.switching = 'sigmoid'.*'sign', 'sat', 'tanh'"
    ):
        from_dict(EpisodeConfig, {"controller": {"switching": "sigmoid"}})
