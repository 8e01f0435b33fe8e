"""The robustness matrix (experiments/robustness_matrix.py): where a claim breaks, on synthetic
verdicts whose answer is known; a short study's table, verdict fields, report and heat maps;
the grouped simulation against the experiments' own; --resume; a Dask LocalCluster."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from experiments import robustness_matrix as rm

#: A short study: 1 s episodes with the load at 0.5 s, one seed, two controllers.
SHORT = [
    "--set", "duration=1.0", "--set", "overrides=['load.time=0.5']", "--set", "seeds=1",
    "--set", "robustness_draws=0", "--set", "sweep_seeds=0",
    "--set", "controllers=['pd_gravity', 'ismc/sign']", "--no-progress",
]  # fmt: skip


# ------------------------------------------------------------------- breaks, on known verdicts


def test_breaks_at_is_the_first_magnitude_where_a_held_claim_fails_or_depends():
    b = rm.breaks_at("holds", [(0.25, "holds"), (0.5, "marginal"), (1.0, "fails")])
    assert (b.status, b.at, b.verdict, b.marginal_at) == ("breaks", 1.0, "fails", 0.5)
    b = rm.breaks_at("holds", [(1, "holds"), (2, "depends"), (5, "fails")])
    assert (b.status, b.at, b.verdict, b.marginal_at) == ("breaks", 2, "depends", None)
    # not monotone: the first break counts, whatever comes after it
    b = rm.breaks_at("holds", [(0.9, "fails"), (1.1, "holds"), (1.2, "holds")])
    assert (b.status, b.at) == ("breaks", 0.9)
    # marginal or undefined is no break
    b = rm.breaks_at("holds", [(1, "marginal"), (2, "n/a"), (3, "holds")])
    assert (b.status, b.at, b.marginal_at) == ("survives", None, 1)
    assert rm.breaks_at("holds", [(1, "holds"), (2, "holds")]) == rm.Break("survives", "holds")
    assert rm.breaks_at("holds", []).status == "survives"


def test_a_claim_that_depends_on_the_ideal_plant_breaks_where_no_definition_holds():
    b = rm.breaks_at("depends", [(0.5, "depends"), (1.0, "holds"), (2.0, "fails")])
    assert (b.status, b.at, b.verdict) == ("breaks", 2.0, "fails")
    assert rm.breaks_at("depends", [(0.5, "depends"), (1.0, "marginal")]).status == "survives"


@pytest.mark.parametrize("ideal", ["fails", "marginal", "n/a"])
def test_a_claim_that_does_not_hold_on_the_ideal_plant_cannot_break(ideal):
    b = rm.breaks_at(ideal, [(1.0, "holds"), (2.0, "fails")])
    assert (b.status, b.ideal, b.at) == ("not held", ideal, None)


def _row(effect, magnitude, verdict, claim="zero_error_load", ctrl="ISMC", pre=False):
    return {"space": "joint", "controller": ctrl, "id": claim, "reference": "constant",
            "effect": effect, "magnitude": magnitude, "verdict": verdict, "precondition": pre,
            "holds_under": [], "fails_under": []}  # fmt: skip


def test_breaks_and_headline_on_a_synthetic_matrix():
    reg = [rm.Effect("friction", "joint friction", "×", (0.0, 0.5, 1.0)),
           rm.Effect("delay", "delay", "steps", (0, 1, 2))]  # fmt: skip
    rows = [
        _row("ideal", None, "holds"), _row("friction", 0.5, "holds"),
        _row("friction", 1.0, "fails"), _row("delay", 1, "holds"), _row("delay", 2, "holds"),
        _row("preset", None, "fails"),
        # a second claim: survives everything, the preset too
        _row("ideal", None, "holds", "no_overshoot"), _row("friction", 0.5, "holds",
                                                           "no_overshoot"),
        _row("friction", 1.0, "holds", "no_overshoot"), _row("preset", None, "holds",
                                                             "no_overshoot"),
        # a claim that depends on the ideal plant and comes to hold survives; one that turns
        # marginal is neither
        _row("ideal", None, "depends", "velocity_tracking"),
        _row("preset", None, "holds", "velocity_tracking"),
        _row("ideal", None, "holds", "robustness"), _row("preset", None, "marginal", "robustness"),
        # a third: fails on the ideal plant; a precondition is never judged
        _row("ideal", None, "fails", "load_recovery"), _row("preset", None, "holds",
                                                            "load_recovery"),
        _row("ideal", None, "holds", "completes", pre=True),
        _row("preset", None, "fails", "completes", pre=True),
    ]  # fmt: skip
    brk = rm.breaks(rows, reg)
    key = ("joint", "ISMC", "zero_error_load", "constant")
    assert brk[key]["friction"] == rm.Break("breaks", "holds", 1.0, "fails")
    assert brk[key]["delay"].status == "survives"
    assert brk[("joint", "ISMC", "load_recovery", "constant")] == {}
    assert ("joint", "ISMC", "completes", "constant") not in brk
    head = rm.headline(rows, has_preset=True)
    assert head["break"] == [key]
    assert head["survive"] == [("joint", "ISMC", "no_overshoot", "constant"),
                               ("joint", "ISMC", "velocity_tracking", "constant")]  # fmt: skip
    assert head["marginal"] == [("joint", "ISMC", "robustness", "constant")]


# --------------------------------------------------------------------------------- a short study


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("matrix") / "run"
    args = [*SHORT, "--set", "max_magnitudes=2", "--out", str(out)]
    assert rm.main(args) == 0
    return out


def test_the_table_has_every_claim_of_every_condition_with_the_claims_verdict_fields(short_study):
    from puma_ismc.claims import ClaimRow, DefinitionResult

    doc = json.loads((short_study / "matrix.json").read_text())
    conds, rows = doc["conditions"], doc["rows"]
    registry = rm.effects()
    # the ideal plant, two magnitudes of every registered effect, the preset
    assert len(conds) == 1 + 2 * len(registry) + 1
    assert [c["effect"] for c in conds] == ["ideal", *(e.name for e in registry for _ in "ab"),
                                            "preset"]  # fmt: skip
    for e in registry:
        assert [c["magnitude"] for c in conds if c["effect"] == e.name] == list(e.sweep[-2:])
    fields = set(ClaimRow("x", "c", "e", "r", "joint", "", "≤", False,
                          (DefinitionResult("d", 1, 0.0, (0.0, 0.0), 1.0, "holds"),),
                          "holds").as_json())  # fmt: skip
    by_cond: dict[str, set] = {}
    for r in rows:
        assert fields <= set(r) and {"space", "condition", "effect", "magnitude"} <= set(r)
        assert r["verdict"] in ("holds", "fails", "marginal", "depends", "n/a")
        by_cond.setdefault(r["condition"], set()).add((r["controller"], r["id"], r["reference"]))
    assert len(by_cond) == len(conds)
    ideal = by_cond["ideal"]
    assert {c for c, _, _ in ideal} == {"PD + gravity", "ISMC, sgn(s)"}
    assert all(v == ideal for v in by_cond.values())  # the same cells in every condition
    with open(short_study / "matrix.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) and list(table[0]) == rm.MATRIX_COLUMNS
    assert {r["verdict"] for r in table} <= {"holds", "fails", "marginal", "depends", "n/a"}


def test_the_report_parses_and_names_where_claims_break(short_study):
    from markdown_it import MarkdownIt
    from test_report_markdown import table_problems

    text = (short_study / "report.md").read_text()
    assert table_problems(text) == []
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    heads = [tokens[i + 1].content for i, t in enumerate(tokens) if t.type == "heading_open"]
    assert heads[:3] == [
        "Robustness matrix: the paper's claims under a real PUMA 560's non-idealities",
        "Headline: which claims survive the real PUMA (the `realistic` preset)",
        "Where each claim breaks",
    ]
    images = [c.attrs["src"] for t in tokens if t.children for c in t.children
              if c.type == "image"]  # fmt: skip
    assert sorted(images) == ["heatmap-ismc_sign.png", "heatmap-pd_gravity.png"]
    assert all((short_study / p).stat().st_size > 1000 for p in images)


def test_pack_keeps_a_controllers_units_together_where_they_fit():
    # units (controller, runs), sorted by controller: 3 PD+G units of 6 runs, 15 ISMC sat
    # units of 6, 5 ISMC sign units of 6 and 10 of 1 draw
    units = ([("pd", [0] * 6)] * 3 + [("sat", [0] * 6)] * 15 + [("sign", [0] * 6)] * 5
             + [("sign", [0])] * 10)  # fmt: skip
    key = lambda u: u[0]  # noqa: E731
    # 128: PD+G (18) and sat (90) share one; sign (40) does not fit in the 20 left: the next
    got = rm.pack(units, key, 128)
    assert [[u[0] for u in b] for b in got] == [["pd"] * 3 + ["sat"] * 15, ["sign"] * 15]
    assert [sum(len(u[1]) for u in b) for b in got] == [108, 40]
    # 64: sat (90) cannot join PD+G's batch, nor fit one: it fills one and the rest opens the
    # next; sign (40) does not fit beside sat's 26, so it starts its own
    got = rm.pack(units, key, 64)
    assert [sum(len(u[1]) for u in b) for b in got] == [18, 60, 30, 40]
    assert [{u[0] for u in b} for b in got] == [{"pd"}, {"sat"}, {"sat"}, {"sign"}]
    # a unit is never cut, even one larger than the batch
    assert [len(b) for b in rm.pack([("a", [0] * 9), ("a", [0] * 2)], key, 4)] == [1, 1]
    # every unit once, in order
    for size in (1, 5, 7, 64, 128, 1000):
        assert [u for b in rm.pack(units, key, size) for u in b] == units


def test_the_grouped_simulation_gives_the_experiments_own_claim_rows():
    """Two conditions run together (their episodes share batches, with draws and sweeps) give
    the rows that each gives alone through the experiments' own simulate and claim_rows."""
    from experiments.common.simulation import claim_rows, plan, simulate

    sets = ["duration=1.0", "overrides=['load.time=0.5']", "seeds=2", "robustness_draws=2",
            "sweep_seeds=1", "controllers=['ismc/sign']", "effects=['friction']",
            "max_magnitudes=1", "preset=''"]  # fmt: skip
    cfg = rm.load_config(None, sets)
    conds = rm.plan(cfg)
    assert [c.effect for c in conds] == ["ideal", "friction"]
    together = rm.run_group([c.config for c in conds], batch_size=5)
    for c, res in zip(conds, together, strict=True):
        alone = [rm.json_safe(r.as_json()) for r in claim_rows(simulate(c.config, plan(c.config)))]
        assert res["rows"] == alone
        assert {r["id"] for r in alone} >= {"robustness", "k2_speed", "model_free"}


# --------------------------------------------------------------------------------------- resume


def test_resume_runs_only_the_missing_conditions_and_never_mixes_runs(tmp_path, monkeypatch,
                                                                      capsys):  # fmt: skip
    args = [*SHORT, "--set", "effects=['friction', 'delay']", "--set", "max_magnitudes=1"]
    out = tmp_path / "run"
    assert rm.main([*args, "--out", str(out)]) == 0
    first = (out / "matrix.csv").read_text()
    files = sorted((out / "conditions").glob("*.json"))
    assert [p.stem for p in files] == ["joint-delay-0", "joint-friction-0", "joint-ideal",
                                       "joint-preset"]  # fmt: skip
    # a kill after three conditions: the fourth's file is missing, one is damaged
    (out / "conditions" / "joint-preset.json").unlink()
    damaged = out / "conditions" / "joint-delay-0.json"
    damaged.write_text(damaged.read_text()[:-40])
    kept = {p.name: (p.stat().st_mtime_ns, p.read_text()) for p in files[1:3]}
    ran = []
    real = rm.run_group

    def counting(configs, batch_size=64):
        ran.append(len(configs))
        return real(configs, batch_size)

    monkeypatch.setattr(rm, "run_group", counting)
    capsys.readouterr()
    assert rm.main([*args, "--resume", str(out)]) == 0
    assert "2 conditions done, 2 to run (1 damaged files are run again)" in capsys.readouterr().out
    assert sorted(ran) == [1, 1]  # the delay and the preset, each its own group
    for name, (mtime, text) in kept.items():  # the finished conditions were not rewritten
        p = out / "conditions" / name
        assert p.stat().st_mtime_ns == mtime and p.read_text() == text
    assert (out / "matrix.csv").read_text() == first
    # another configuration is refused, and leaves the folder as it was
    with pytest.raises(SystemExit) as e:
        rm.main([*args, "--set", "seeds=2", "--resume", str(out)])
    assert e.value.code == 2 and "another configuration" in capsys.readouterr().err
    assert (out / "matrix.csv").read_text() == first
    # a new run never writes into a run's folder
    with pytest.raises(SystemExit) as e:
        rm.main([*args, "--out", str(out)])
    assert e.value.code == 2 and "not empty" in capsys.readouterr().err


def test_bad_input_fails_before_any_work(tmp_path, capsys):
    for sets, says in (
        (["effects=['frction']"], "no non-ideality 'frction'"),
        (["magnitudes.delay=[]"], "magnitudes.delay"),
        (["magnitudes.nope=[1.0]"], "magnitudes.nope"),
        (["spaces=['cartesian']"], "spaces"),
        (["overrides=[3]"], "overrides"),
        (["magnitudes.delay=[-1]"], "nonideal.delay.steps"),
    ):
        out = tmp_path / str(len(list(tmp_path.iterdir())))
        with pytest.raises(SystemExit) as e:
            rm.main([*SHORT, *(x for s in sets for x in ("--set", s)), "--out", str(out)])
        assert e.value.code == 2 and says in capsys.readouterr().err
        assert not out.exists()
    with pytest.raises(SystemExit) as e:
        rm.main([*SHORT, "--scheduler", "http://x", "--out", str(tmp_path / "s")])
    assert e.value.code == 2 and "tcp://HOST:PORT" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ Dask


@pytest.mark.slow
def test_the_matrix_on_a_local_dask_cluster_equals_the_local_run(tmp_path):
    from dask.distributed import LocalCluster

    args = [*SHORT, "--set", "effects=['friction', 'delay']", "--set", "max_magnitudes=1"]
    assert rm.main([*args, "--out", str(tmp_path / "local")]) == 0
    with LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        assert rm.main([*args, "--scheduler", cluster.scheduler_address,
                        "--out", str(tmp_path / "dask")]) == 0  # fmt: skip
    local, dask = ((tmp_path / d / "matrix.csv").read_text() for d in ("local", "dask"))
    assert local == dask and len(local.splitlines()) > 10


# ------------------------------------------------------------------- the experiments' section


@pytest.mark.slow
def test_the_experiments_reports_put_the_realistic_preset_beside_the_ideal_plant(
    tmp_path_factory,
):
    from _short_runs import short_run

    result, out, _ = short_run("joint_space", tmp_path_factory)
    text = (out / "report.md").read_text()
    assert "## On a real PUMA 560: the `realistic` preset" in text
    section = text.split("## On a real PUMA 560")[1].split("\n## ")[0]
    real = json.loads((out / "metrics.json").read_text())["realistic"]
    assert {r["controller"] for r in real} == {"PD + gravity", "ISMC, sat(s/φ)", "ISMC, sgn(s)"}
    assert {r["reference"] for r in real} == {"constant", "sinusoid"}  # not the fig. 9 group
    for r in real:
        if not r["precondition"]:
            assert f"| {r['id']} | {r['reference']} | {r['controller']} |" in section
    assert Path(out / "metrics.json").exists()


def test_the_realistic_preset_keeps_the_paper_controllers_and_their_tables_only():
    """The report section's config: the preset's plant, the paper's controllers with the
    run's own parameters, the main groups; the tables of the other entries are dropped (no entry
    reads them), and the run's seeds and draws are kept."""
    from experiments.common import realistic
    from experiments.common.cli import CONFIG_DIR
    from puma_ismc.experiment import load_experiment

    cfg = load_experiment(CONFIG_DIR / "joint_space.toml", [
        "controller.pid_gravity.Kp=400.0", "controller.pd_gravity.Kp=450.0", "seeds=4",
    ])  # fmt: skip
    assert realistic.applies(cfg)
    real = realistic.preset_config(cfg, ["pd_gravity", "ismc/sign"])
    assert not realistic.applies(real) and real.episode.nonideal.preset == "realistic"
    assert real.controllers == ("pd_gravity", "ismc/sign") and real.seeds == 4
    assert set(real.controller.tables) == {"pd_gravity"}
    eps = real.episodes()
    assert {e.name.split("-")[0] for e in eps} == {"constant", "sinusoid"}  # no fig. 9 group
    assert next(e for e in eps if e.controller.name == "pd_gravity").controller.params["Kp"] == 450
    assert (real.noise_off_twins, real.long_run_s, real.sweep_seeds) == (False, 0.0, 0)


def test_the_budget_counts_a_whole_batch_of_episodes_at_the_peak():
    from experiments.common import budget

    sets = ["duration=2.0", "overrides=['load.time=1.0']", "seeds=1", "robustness_draws=0",
            "sweep_seeds=0", "controllers=['pd_gravity']", "effects=['friction']",
            "max_magnitudes=1", "preset=''"]  # fmt: skip
    conds = rm.plan(rm.load_config(None, sets))
    one = budget.estimate(conds[0].config, conds[0].config.episodes(), 0.0).peak_bytes
    for size in (8, 128, 512):  # 2000 steps an episode, BYTES_PER_STEP each
        got = rm._estimate(conds, size).peak_bytes
        assert got == max(one, size * 2000 * budget.BYTES_PER_STEP)
    assert rm._estimate(conds, 512).peak_bytes > one  # a batch of 512 is the larger here
