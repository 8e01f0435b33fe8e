"""The benchmark's report: every ratio of issue 11, with its target and verdict (no timing is
asserted: times depend on the machine)."""

import json

import pytest

from experiments.benchmark import PHASES_RE, TARGETS, _ratio, main, nonideal_costs, table


@pytest.mark.slow
def test_quick_benchmark_reports_every_ratio(tmp_path):
    assert main(["--quick", "--repeats", "1", "--duration", "0.2", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "benchmark.json").read_text())
    assert set(report["ratios"]) == set(TARGETS)
    for name, r in report["ratios"].items():
        assert set(r) >= {"measured", "target", "met"}
        assert r["target"].startswith(TARGETS[name][0])
        if r["measured"] is None:  # --quick skips the experiment run
            assert r["met"] is None and r["note"]
        else:
            assert r["measured"] > 0 and isinstance(r["met"], bool)
    assert report["ratios"]["experiment/simulation"]["measured"] is None
    assert "joint/floor" in table(report)
    for name in ("joint/floor", "task/floor", "batch/floor", "tune/floor", "matrix/floor"):
        r = report["ratios"][name]  # one round: its ratio is the ratio of the medians
        assert r["round_ratios"] == [pytest.approx(r["measured"])]
        assert r["median_of_round_ratios"] == pytest.approx(r["measured"])


def test_the_table_shows_each_rounds_ratio():
    r = {**_ratio("tune/floor", 1.296), "round_ratios": [1.18, 1.297, 1.19]}
    line = next(x for x in table({"ratios": {"tune/floor": r}}).splitlines() if "tune" in x)
    assert line.split()[1:] == ["1.30", "≤", "1.3", "yes", "1.18", "1.30", "1.19"]


def test_ratio_verdicts_and_the_phases_line():
    assert _ratio("joint/floor", 1.5)["met"] is True
    assert _ratio("closed_form/episode", 2.0)["met"] is False
    r = _ratio("experiment/simulation", None, "not measured")
    assert r["met"] is None and r["note"] == "not measured"
    line = "phases: simulation 3.25 s, analysis 1 s, figures 2 s, mcap 0.5 s, html 0.1 s, total 7 s"
    m = PHASES_RE.search(f"something\n{line}\nmore")
    assert m is not None and float(m.group(1)) == 3.25


def test_nonideal_costs_name_every_effect_that_runs():
    from puma_ismc.config import EpisodeConfig
    from puma_ismc.nonidealities import entries

    costs = nonideal_costs(EpisodeConfig(duration=0.05), repeats=1)
    assert set(costs) == {e.name for e in entries() if not e.config_key}
    assert all(isinstance(v, float) and abs(v) < 1e6 for v in costs.values())
