"""benchmarks/profile_loop.py accounts for the loop's whole time, stage by stage and by function."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from profile_loop import PHASES, STAGES, SUITES, main  # noqa: E402


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("profile")
    assert main(["--quick", "--methods", "best-segmentation,pomdp", "--top", "8",
                 "--out", str(out)]) == 0
    return json.loads((out / "profile_loop.json").read_text())


@pytest.mark.slow
def test_the_stage_set_is_complete_and_the_shares_add_up_to_one(report):
    stages = report["stages"]
    assert tuple(stages) == STAGES
    assert sum(v["share"] for v in stages.values()) == pytest.approx(1.0, abs=1e-9)
    assert sum(v["seconds"] for v in stages.values()) == pytest.approx(report["total_s"])
    # every stage the quick run exercises took time: each episode renders, perceives, decides,
    # executes and records; the counterfactual and model phases ran
    for name in ("render", "perceive", "belief", "decide", "execute", "record",
                 "counterfactual", "model protocol"):
        assert stages[name]["seconds"] > 0, name
    # the episodes' recorded stages fit inside the episodes' wall time
    inside = sum(stages[s]["seconds"] for s in STAGES[:8])
    assert inside <= report["phase_wall_s"]["episodes"] * 1.001


@pytest.mark.slow
def test_the_fixed_set_is_training_suites_every_method_and_both_tasks(report):
    assert set(report["settings"]["suites"].values()) == {"search-v1", "clearing-v1"}
    eps = report["episodes"]
    assert {(r["suite"], r["method"]) for r in eps} == {
        (s, m) for s in SUITES.values() for m in ("best-segmentation", "pomdp")}
    assert all(r["steps"] == 1 for r in eps)  # --quick: one move each
    # the counterfactual pass decided with both methods at every recorded step
    assert {(r["recording"], r["method"]) for r in report["counterfactual"]} == {
        (r["mcap"], m) for r in eps for m in ("best-segmentation", "pomdp")}
    assert all(r["decisions"] == 1 for r in report["counterfactual"])
    assert len(report["model"]) == 1 and report["model"][0]["recording"].startswith("search")
    assert report["git_commit"] and "numpy" in report["packages"]


@pytest.mark.slow
def test_function_shares_are_of_the_profiled_total_and_ranked(report):
    functions = report["functions"]
    assert set(functions) == {"all", *PHASES}
    phases_total = sum(functions[p]["profiled_s"] for p in PHASES)
    assert functions["all"]["profiled_s"] == pytest.approx(phases_total, rel=1e-6)
    # the profiler saw (nearly) the whole wall time of the phases: one process, no pool
    assert 0.5 * sum(report["phase_wall_s"].values()) < phases_total
    for tables in functions.values():
        own = tables["by_own"]
        assert len(own) == 8
        assert len({r["function"] for r in own}) == 8  # one row per function
        assert [r["own_s"] for r in own] == sorted((r["own_s"] for r in own), reverse=True)
        assert sum(r["own_share"] for r in own) <= 1.0 + 1e-9
        cum = tables["by_cumulative"]
        assert [r["cum_s"] for r in cum] == sorted((r["cum_s"] for r in cum), reverse=True)
        assert all(0 <= r["own_share"] <= r["cum_share"] + 1e-9 for r in own + cum)
    # the decisions are in the profile: the planner's entry point is among the functions
    names = [r["function"] for r in functions["episodes"]["by_cumulative"]]
    assert any("run_episode" in n for n in names)
    assert not any(n.startswith("/") for n in names)  # package paths, not machine paths


@pytest.mark.slow
def test_the_recorded_decisions_are_broken_down_by_the_methods_own_timings(report):
    parts = {(r["task"], r["method"]): r for r in report["decision_parts"]}
    assert set(parts) == {(t, m) for t in SUITES for m in ("best-segmentation", "pomdp")}
    for (task, method), r in parts.items():
        assert r["decisions"] == 1 and r["n_hypotheses"] > 0 and r["n_candidates"] >= 1
        # the parts the methods time are inside the decision's total
        assert r["tables_s"] <= r["total_s"]
        if method == "pomdp":
            assert r["tables_s"] + r["solver_s"] <= r["total_s"] * 1.001
        # the episode's decide stage is that decision (plus the call around it)
        row = next(e for e in report["episodes"] if (e["task"], e["method"]) == (task, method))
        assert r["total_s"] <= row["decide_s"] * 1.001


def test_bad_methods_are_one_line_and_a_non_zero_exit(capsys, tmp_path):
    assert main(["--quick", "--methods", "nonesuch", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nonesuch" in err
    assert not (tmp_path / "profile_loop.json").exists()
