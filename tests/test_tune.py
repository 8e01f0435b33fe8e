"""The tuning study (experiments.tune): the search space from the registry, the declared
objective, reproducible and resumable studies in SQLite, Dask, the outputs, and physics."""

from __future__ import annotations

import csv
import dataclasses
import json
import sys

import numpy as np
import pytest

pytest.importorskip("optuna")

from experiments.common import tuning  # noqa: E402
from experiments.tune import main  # noqa: E402
from puma_ismc.controllers import resolve  # noqa: E402
from puma_ismc.exceptions import ConfigError  # noqa: E402
from puma_ismc.experiment import load_experiment  # noqa: E402

#: Short trials: the constant reference only, one seed, 1.5 s (no load), batches of 2.
SHORT = [
    "--set", "conditions.duration=1.5", "--set", "conditions.seeds=1",
    "--set", "conditions.references=[\"constant\"]", "--set", "study.batch=2",
    "--set", "study.startup_trials=2", "--no-progress",
]  # fmt: skip


class Declared:
    """A user's controller that declares its own search space."""

    search_space = {"Kp": (10, 5000, "log"), "Kd": (1.0, 50.0, "linear")}

    def __init__(self, Kp: float = 100.0, Kd: float = 10.0):
        self.Kp, self.Kd = Kp, Kd

    def reset(self, shape):
        pass

    def __call__(self, t, q, qd, ref_pos, ref_vel, ref_acc):
        return -self.Kp * (q - ref_pos) - self.Kd * (qd - ref_vel)


class Undeclared(Declared):
    search_space = None


def params_and_values(out) -> list[tuple]:
    with open(out / "trials.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return [(r["trial"], r["state"], r["value"], r["param.Kp"], r["param.Kd"]) for r in rows]


def test_search_space_comes_from_the_registered_parameters():
    pd = resolve("pd_gravity")
    assert pd.search_space("joint") == {"Kp": (50.0, 5000.0, True), "Kd": (10.0, 1000.0, True)}
    assert pd.search_space("task")["Kp"] == (500.0, 50000.0, True)
    ismc = resolve("ismc/sign").search_space("joint")
    assert set(ismc) == {"K0", "K1", "K2", "K"}  # α, φ and the switching law are not tuned
    user = resolve(f"{__file__}:Declared").search_space("joint")
    assert user == {"Kp": (10.0, 5000.0, True), "Kd": (1.0, 50.0, False)}
    s = tuning.setup(tuning.load_tune(), f"{__file__}:Declared", "joint")
    assert s.space_params == user and s.stages and s.defaults == {"Kp": 100.0, "Kd": 10.0}


def test_search_space_is_checked_against_the_bounds():
    with pytest.raises(ConfigError, match="Kd"):  # Kd > 0: a range from 0 is refused
        tuning.setup(tuning.load_tune(None, ['search_space.pd_gravity.Kd=[0.0, 10.0, "linear"]']),
                     "pd_gravity", "joint")  # fmt: skip
    with pytest.raises(ConfigError, match="not a gain"):
        tuning.setup(tuning.load_tune(None, ["search_space.ismc.alpha=[0.1, 1.0]"]), "ismc/sat",
                     "joint")  # fmt: skip
    with pytest.raises(ConfigError, match="lo < hi"):
        tuning.setup(tuning.load_tune(None, ["search_space.pd_gravity.Kp=[10.0, 1.0]"]),
                     "pd_gravity", "joint")  # fmt: skip
    with pytest.raises(ConfigError, match="declares no search space"):
        tuning.setup(tuning.load_tune(), f"{__file__}:Undeclared", "joint")


def test_missing_optuna_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(ConfigError, match=r"pip install \"puma-ismc\[tune\]\""):
        tuning.require_optuna()


def test_trials_never_change_the_plant():
    s = tuning.setup(tuning.load_tune(), "pd_gravity", "task")
    assert [st[0].name for st in s.stages] == ["rest-pd_gravity", "circle-pd_gravity"]
    for stage in s.stages:
        for base, t in zip(stage, tuning.trial_episodes(stage, 7, {"Kp": 1234.0}), strict=True):
            assert t.controller.params["Kp"] == 1234.0 and t.name.startswith("t00007-")
            for f in ("variation", "physics", "load", "noise", "seed", "reference", "initial"):
                assert getattr(t, f) == getattr(base, f)


def test_the_objective_penalises_the_overshoot_of_the_paper_s_ismc():
    """The ISMC with sat at the paper's gains overshoots the constant reference by ≈ 9 %
    (the no_overshoot claim's 1 %): infeasible, with the penalty in J; PD+G is feasible."""
    tc = tuning.load_tune(None, ["conditions.duration=1.6", 'conditions.references=["constant"]',
                                 "conditions.seeds=1"])  # fmt: skip
    res = {}
    for name in ("ismc/sat", "pd_gravity"):
        s = tuning.setup(tc, name, "joint")
        res[name] = tuning.evaluate_params(s, {}, tc.objective)[0]
    ismc, pd = res["ismc/sat"], res["pd_gravity"]
    assert ismc["overshoot_pct"] > 5 and not ismc["feasible"]
    over = (ismc["overshoot_pct"] - 1.0) / 1.0 * tc.objective.overshoot_weight
    assert ismc["value"] == pytest.approx(ismc["error"] + ismc["chattering_Nm"] + over)
    assert pd["feasible"] and pd["overshoot_pct"] < 1.0


@pytest.fixture(scope="module")
def reference_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "a"
    assert main(["--controller", "pd_gravity", "--trials", "4", *SHORT, "--out", str(out)]) == 0
    return out


def test_a_study_writes_what_people_look_at(reference_study):
    out = reference_study
    for f in ("study.db", "study.json", "trials.csv", "best.toml", "history.png",
              "importances.png", "report.md"):  # fmt: skip
        assert (out / f).is_file(), f
    doc = json.loads((out / "study.json").read_text())
    assert doc["declaration"]["objective"] == tuning.OBJECTIVE_TEXT
    assert doc["declaration"]["weights"]["chattering_weight"] == 1.0
    assert doc["paper_trial"]["trial"] == 0 and doc["paper_trial"]["param.Kp"] == 500.0
    assert len(doc["trials"]) == 4
    md = (out / "report.md").read_text()
    assert "## Objective" in md and "| trial | J | feasible |" in md
    # best.toml is a config that --config accepts: the paper's gains beside the tuned ones
    cfg = load_experiment(out / "best.toml")
    eps = {e.name: e for e in cfg.episodes()}
    tuned = eps["constant-tuned_pd_gravity"].controller.params
    assert tuned["Kp"] == doc["best_params"]["Kp"] and tuned["Kd"] == doc["best_params"]["Kd"]
    assert eps["constant-pd_gravity"].controller.params["Kp"] == 500.0


def test_the_same_study_and_seed_give_the_same_trials(reference_study, tmp_path):
    out = tmp_path / "b"
    assert main(["--controller", "pd_gravity", "--trials", "4", *SHORT, "--out", str(out)]) == 0
    assert params_and_values(out) == params_and_values(reference_study)
    other = tmp_path / "c"
    assert main(["--controller", "pd_gravity", "--trials", "4", "--seed", "7", *SHORT,
                 "--out", str(other)]) == 0  # fmt: skip
    assert params_and_values(other)[1:] != params_and_values(reference_study)[1:]


def test_a_killed_study_resumes_to_the_same_trials(reference_study, tmp_path, monkeypatch):
    out = tmp_path / "killed"
    calls = {"n": 0}
    real = tuning.Evaluator.__call__

    def dies_in_the_second_batch(self, parts):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(self, parts)

    monkeypatch.setattr(tuning.Evaluator, "__call__", dies_in_the_second_batch)
    args = ["--controller", "pd_gravity", "--trials", "4", *SHORT, "--out", str(out)]
    assert main(args) == 130
    import optuna

    st = optuna.load_study(study_name="joint-pd_gravity", storage=f"sqlite:///{out / 'study.db'}")
    states = [t.state.name for t in st.get_trials()]
    assert states == ["COMPLETE", "COMPLETE"]  # the first batch; the killed one is not stored
    monkeypatch.setattr(tuning.Evaluator, "__call__", real)
    with pytest.raises(SystemExit):  # without --resume the stored study is not overwritten
        main(["--controller", "pd_gravity", "--trials", "4", *SHORT, "--out", str(out),
              "--force"])  # fmt: skip
    assert main([*args, "--resume"]) == 0
    assert params_and_values(out) == params_and_values(reference_study)


def test_each_batch_is_stored_by_the_writer_thread_in_order_and_its_errors_surface(
    tmp_path, monkeypatch
):
    import threading

    tc = tuning.load_tune(None, ["study.trials=6", "study.batch=2", "study.startup_trials=2",
                                 "conditions.duration=1.2", "conditions.seeds=1",
                                 "conditions.references=[\"constant\"]"])  # fmt: skip
    s = tuning.setup(tc, "pd_gravity", "joint")
    saved: list[tuple[str, list[int]]] = []
    real = tuning.TuningStudy.save

    def spy(self, trials):
        saved.append((threading.current_thread().name, [t.number for t in trials]))
        real(self, trials)

    monkeypatch.setattr(tuning.TuningStudy, "save", spy)
    ts = tuning.open_study(tc, s, f"sqlite:///{tmp_path / 'a.db'}", resume=False)
    with tuning.Evaluator(tc.objective) as ev:
        tuning.run_study(tc, s, ts, ev)
    assert [numbers for _, numbers in saved] == [[0, 1], [2, 3], [4, 5]]  # each batch once
    assert all(name.startswith("puma-ismc-storage") for name, _ in saved)
    assert [t.number for t in ts.stored.get_trials()] == [0, 1, 2, 3, 4, 5]  # all, on return

    def fails(self, trials):
        raise OSError("disk full")

    monkeypatch.setattr(tuning.TuningStudy, "save", fails)
    ts = tuning.open_study(tc, s, f"sqlite:///{tmp_path / 'b.db'}", resume=False)
    with tuning.Evaluator(tc.objective) as ev, pytest.raises(OSError, match="disk full"):
        tuning.run_study(tc, s, ts, ev)  # the writer's error is raised, not lost
    assert len(ts.study.get_trials()) == 4  # raised before a third batch was run


def test_resume_refuses_a_study_with_unfinished_trials(tmp_path):
    """An older driver left asked trials RUNNING in the storage; this one writes finished
    batches only, and says so rather than mixing trial numbers."""
    import optuna

    tc = tuning.load_tune(None, TWO_CONDITIONS)
    s = tuning.setup(tc, "pd_gravity", "joint")
    url = f"sqlite:///{tmp_path / 'old.db'}"
    old = optuna.create_study(study_name=s.study_name, storage=url, direction="minimize")
    old.set_user_attr("declaration", tuning.declaration(tc, s))
    old.ask()
    with pytest.raises(ConfigError, match=r"holds unfinished trials \[0\]"):
        tuning.open_study(tc, s, url, resume=True)


def test_trials_on_a_dask_local_cluster_are_the_local_ones(reference_study, tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host="127.0.0.1",
                      protocol="tcp", dashboard_address=None) as cluster:  # fmt: skip
        out = tmp_path / "dask"
        assert main(["--controller", "pd_gravity", "--trials", "4", *SHORT, "--out", str(out),
                     "--scheduler", cluster.scheduler_address]) == 0  # fmt: skip
    assert params_and_values(out) == params_and_values(reference_study)


def test_cmaes_sampler_runs(tmp_path):
    pytest.importorskip("cmaes")
    out = tmp_path / "cma"
    assert main(["--controller", "pd_gravity", "--trials", "3", "--sampler", "cmaes", *SHORT,
                 "--out", str(out)]) == 0  # fmt: skip
    doc = json.loads((out / "study.json").read_text())
    assert doc["declaration"]["sampler"] == "cmaes" and len(doc["trials"]) == 3


@pytest.mark.slow
def test_a_tuned_pd_gravity_keeps_the_offset_at_its_tuned_Kp(tmp_path):
    """Physics holds at the tuned gains: PD plus gravity's steady error under the step load is
    −τ_l/Kp at its *tuned* Kp (eq. 9 with an exact gravity model)."""
    out = tmp_path / "pd"
    cond = ["--set", "conditions.duration=3.5", "--set", "conditions.load.time=1.0",
            "--set", "conditions.seeds=1", "--set", 'conditions.references=["constant"]',
            "--set", "study.start_at_paper=false", "--set", "study.batch=3",
            "--set", "search_space.pd_gravity.Kp=[800.0, 3000.0]",
            "--set", "search_space.pd_gravity.Kd=[40.0, 120.0]"]  # fmt: skip
    assert main(["--controller", "pd_gravity", "--trials", "3", *cond, "--no-progress",
                 "--out", str(out)]) == 0  # fmt: skip
    best = json.loads((out / "study.json").read_text())["best_params"]
    assert best["Kp"] != 500.0
    tc = tuning.load_tune(None, [c for c in cond if c != "--set"])
    s = tuning.setup(tc, "pd_gravity", "joint")
    from puma_ismc.episode import run_batch

    (ep,) = tuning.trial_episodes(s.stages[0], 0, best)
    (rec,) = run_batch([ep])
    tau_l = np.asarray(ep.load.torque)
    measured = rec.e[rec.t >= 2.5].mean(axis=0)
    np.testing.assert_allclose(measured, -tau_l / best["Kp"], rtol=0.03)
    # the plant of the study is the paper's: the same load, noise and physics as joint_space
    base = load_experiment(tuning.SPACE_CONFIGS["joint"]).episode
    assert dataclasses.astuple(ep.physics) == dataclasses.astuple(base.physics)
    assert ep.variation == base.variation and ep.noise == base.noise


@pytest.mark.slow
def test_the_tuned_comparison_puts_paper_and_tuned_side_by_side(tmp_path):
    """Two tiny studies, then the comparison on short joint-space episodes: both gains of
    each controller in one experiment, the claims side by side, a verdict."""
    from experiments.tuned_comparison import main as compare

    short = ["--set", "conditions.duration=2.0", "--set", "conditions.seeds=1",
             "--set", 'conditions.references=["constant"]', "--set", "study.batch=2",
             "--no-progress"]  # fmt: skip
    dirs = []
    for name in ("pd_gravity", "ismc/sat"):
        d = tmp_path / name.replace("/", "_")
        assert main(["--controller", name, "--trials", "2", *short, "--out", str(d)]) == 0
        dirs += ["--study", str(d)]
    out = tmp_path / "cmp"
    assert compare([*dirs, "--spaces", "joint", "--controllers", "pd_gravity", "ismc/sat",
                    "--quick", "--holdout-seeds", "2", "--set", "seeds=2",
                    "--set", "duration=2.0", "--set", 'references=["constant"]',
                    "--out", str(out)]) == 0  # fmt: skip
    doc = json.loads((out / "comparison.json").read_text())
    ents = doc["spaces"]["joint"]["controllers"]
    assert [e["variant"] for e in ents] == ["tuned_pd_gravity", "tuned_ismc_sat"]
    assert all(e["claims"]["paper"] and e["claims"]["tuned"] for e in ents)
    assert doc["verdict"]["overall"] in ("yes", "partly", "no")
    md = (out / "report.md").read_text()
    assert "| PD + gravity | baseline |" in md and "Verdict (joint)" in md
    cfg = load_experiment(out / "joint-config.toml")
    assert cfg.controllers == ("pd_gravity", "tuned_pd_gravity", "ismc/sat", "tuned_ismc_sat")


#: Two conditions (both joint references), one seed, 1.5 s: a trial is two episodes.
TWO_CONDITIONS = ["conditions.duration=1.5", "conditions.seeds=1",
                  'conditions.references=["constant", "sinusoid"]']  # fmt: skip


def _same(a: float, b: float) -> bool:
    """Equal bits, NaN equal to NaN (a term that is not defined for the episode)."""
    return (a == b) or (a != a and b != b)


def test_a_batch_of_trials_gives_the_objective_values_of_trials_run_one_by_one():
    """One run_batch of three trials' episodes of both conditions measures each episode as
    run_episode of it alone does, bit for bit: a batched episode's arrays equal the single
    episode's (the controller, noise and RK4 act elementwise on the batch's rows), and
    episode_terms is the same arithmetic on equal arrays, so no tolerance is needed."""
    from puma_ismc.episode import run_episode

    tc = tuning.load_tune(None, TWO_CONDITIONS)
    s = tuning.setup(tc, "pd_gravity", "joint")
    assert len(s.stages) == 2
    trials = [{"Kp": 500.0, "Kd": 40.0}, {"Kp": 3000.0, "Kd": 15.0}, {"Kp": 80.0, "Kd": 900.0}]
    parts = [[e for st in s.stages for e in tuning.trial_episodes(st, n, p)]
             for n, p in enumerate(trials)]  # fmt: skip
    batched = tuning.Evaluator(tc.objective)(parts)
    for part, got in zip(parts, batched, strict=True):
        alone = [tuning.episode_terms(run_episode(ep), tc.objective) for ep in part]
        assert len(got) == len(alone) == 2
        for g, a in zip(got, alone, strict=True):
            assert g.keys() == a.keys() and all(_same(g[k], a[k]) for k in g), (g, a)
        assert tuning.summarize(got)["value"] == tuning.summarize(alone)["value"]
    values = [tuning.summarize(t)["value"] for t in batched]
    assert len(set(values)) == 3  # the gains reached their own episodes


def _study_of(tc, s, path, evaluate):
    ts = tuning.run_study(tc, s, tuning.open_study(tc, s, f"sqlite:///{path}", resume=False),
                          evaluate)  # fmt: skip
    rows = [[(t.number, t.state.name, t.value, dict(t.params), dict(t.intermediate_values),
              dict(t.user_attrs), dict(t.system_attrs)) for t in st.get_trials()]
            for st in (ts.study, ts.stored)]  # fmt: skip
    assert rows[0] == rows[1]  # the storage holds the study as it ran in memory
    return [r[:6] for r in rows[1]]


def test_one_run_batch_a_batch_prunes_as_the_staged_study_and_gives_its_trials(
    tmp_path, monkeypatch
):
    """A batch's trials run every condition in one run_batch, one batch group of all their
    episodes; pruning after the fact gives the study that running the conditions in turn gives
    (the same trials, states, values, intermediate values and terms), which calls run_batch
    once per condition for the trials left."""
    from puma_ismc.episode import runner

    groups: list[list[int]] = []
    real = runner._run_lanes

    def counted(cfgs, *a, **k):
        groups[-1].append(len(cfgs))
        return real(cfgs, *a, **k)

    real_chunk = tuning.evaluate_chunk

    def chunk(cfgs, oc):
        groups.append([])
        return real_chunk(cfgs, oc)

    monkeypatch.setattr(runner, "_run_lanes", counted)
    monkeypatch.setattr(tuning, "evaluate_chunk", chunk)
    base = [*TWO_CONDITIONS, "study.trials=9", "study.batch=3", "study.startup_trials=3",
            "study.seed=3"]  # fmt: skip
    s = tuning.setup(tuning.load_tune(None, base), "pd_gravity", "joint")
    together = _study_of(tuning.load_tune(None, base), s, tmp_path / "a.db",
                         tuning.Evaluator(tuning.ObjectiveConfig()))  # fmt: skip
    assert groups == [[6], [6], [6]]  # 3 batches: one run_batch, one group of 3 trials × 2
    groups.clear()
    staged = _study_of(tuning.load_tune(None, [*base, "study.staged=true"]), s,
                       tmp_path / "b.db", tuning.Evaluator(tuning.ObjectiveConfig()))  # fmt: skip
    assert together == staged
    states = "".join(t[1][0] for t in together)
    assert states == "CCCCPPPPC"  # seed 3: the pruner stops some trials of batches 2 and 3
    # staged: a batch's second condition runs only for its trials that were not pruned
    assert groups == [[3], [3], [3], [1], [3], [1]]
    assert all(t[5][tuning.RESULT_ATTR]["stages_run"] == (1 if t[1] == "PRUNED" else 2)
               for t in together)  # fmt: skip


def test_trial_rows_read_a_trials_result_stored_as_one_attribute_or_one_each():
    import optuna
    from optuna.distributions import FloatDistribution

    result = {"constraints": [-5.0, 0.0, 0.0], "feasible": True, "error": 0.25,
              "chattering_Nm": 1.5, "overshoot_pct": 0.1, "saturated_pct": 0.0, "diverged": 0,
              "stages_run": 2}  # fmt: skip
    dist = {"Kp": FloatDistribution(50.0, 5000.0, log=True)}
    st = optuna.create_study()
    for attrs in ({tuning.RESULT_ATTR: result}, result):  # as written now, and as before
        st.add_trial(optuna.trial.create_trial(params={"Kp": 700.0}, distributions=dist,
                                               value=3.0, user_attrs=attrs))  # fmt: skip
    rows = tuning.trial_rows(st)
    keys = ("feasible", "error", "chattering_Nm", "overshoot_pct", "saturated_pct", "diverged")
    for r in rows:
        assert {k: r[k] for k in keys} == {k: result[k] for k in keys}
        assert r["param.Kp"] == 700.0 and r["value"] == 3.0 and not r["paper"]
