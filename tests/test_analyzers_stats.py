"""Analyzers on synthetic episode and counterfactual tables with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analyzers.decisions import agreement_matrix, disagreements, finished_early
from analyzers.order import method_order
from analyzers.rewards import mean_ci, reward_summary
from analyzers.significance import kruskal_conover, mann_whitney_one_sided, significance_tests
from analyzers.timing import mean_step_timings
from objcomp_replay.errors import InputError


def episodes_table(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    means = {"best-segmentation": 1.0, "max-utility": 2.0, "pomdp": 3.0,
             "pomdp-hallucination": 3.5}
    for task in ("clearing", "search"):
        for method, mu in means.items():
            for scene in range(12):
                rows.append({"episode": f"{task}_{method}_{scene}", "task": task,
                             "method": method, "scene": scene,
                             "reward": float(rng.poisson(mu)), "steps": 6})
    return pd.DataFrame(rows)


def test_method_order_follows_the_registry_and_refuses_unknown_names():
    assert method_order(["pomdp-hallucination", "pomdp", "best-segmentation", "pomdp"]) == [
        "best-segmentation", "pomdp", "pomdp-hallucination"]
    with pytest.raises(InputError, match="unknown method 'zz'"):
        method_order(["pomdp", "zz"])


def test_mean_ci_matches_t_interval():
    x = np.array([1.0, 2.0, 4.0, 3.0, 5.0])
    mean, lo, hi = mean_ci(x)
    half = stats.t.ppf(0.975, 4) * x.std(ddof=1) / np.sqrt(5)
    assert mean == pytest.approx(3.0)
    assert (lo, hi) == pytest.approx((3.0 - half, 3.0 + half))
    assert np.isnan(mean_ci(np.array([2.0]))[1])
    assert mean_ci(np.array([2.0, 2.0])) == (2.0, 2.0, 2.0)


def test_reward_summary_rows_and_values():
    table = episodes_table()
    summary = reward_summary(table)
    assert len(summary) == 8
    row = summary[(summary.task == "search") & (summary.method == "pomdp")].iloc[0]
    rewards = table[(table.task == "search") & (table.method == "pomdp")].reward
    assert row.reward_mean == pytest.approx(rewards.mean())
    assert row.reward_ci_low < row.reward_mean < row.reward_ci_high
    assert list(summary[summary.task == "clearing"].method) == [
        "best-segmentation", "max-utility", "pomdp", "pomdp-hallucination"]


def test_reward_summary_rejects_non_episode_table():
    with pytest.raises(ValueError, match="lacks column"):
        reward_summary(pd.DataFrame({"x": [1]}))


def test_kruskal_conover_against_scipy():
    table = episodes_table()
    res = kruskal_conover(table, "search")
    sub = table[table.task == "search"]
    groups = [sub[sub.method == m].reward for m in res.methods]
    h, p = stats.kruskal(*groups)
    assert res.statistic == pytest.approx(h) and res.p_value == pytest.approx(p)
    assert list(res.conover.index) == res.methods
    c = res.conover.to_numpy()
    assert np.allclose(c, c.T) and np.all((c >= 0) & (c <= 1))
    # strongly separated methods: best-segmentation vs pomdp-hallucination is significant
    assert res.conover.loc["best-segmentation", "pomdp-hallucination"] < 0.05


def test_kruskal_degenerate_cases_give_nan_with_reason():
    t = pd.DataFrame({"task": "clearing", "method": ["pomdp", "max-utility"] * 3,
                      "reward": 2.0})
    res = kruskal_conover(t, "clearing")
    assert np.isnan(res.p_value) and res.note == "all rewards identical"
    res = kruskal_conover(t[t.method == "pomdp"], "clearing")
    assert res.note == "fewer than two methods"


def test_mann_whitney_one_sided_direction():
    table = episodes_table()
    better = mann_whitney_one_sided(table, "clearing", "pomdp-hallucination", "best-segmentation")
    worse = mann_whitney_one_sided(table, "clearing", "best-segmentation", "pomdp-hallucination")
    assert better.p_value < 0.05 < worse.p_value
    a = table[(table.task == "clearing") & (table.method == "pomdp-hallucination")].reward
    b = table[(table.task == "clearing") & (table.method == "best-segmentation")].reward
    assert better.statistic == pytest.approx(stats.mannwhitneyu(a, b, alternative="greater")[0])


def test_significance_report_has_every_pair_in_paper_direction():
    rep = significance_tests(episodes_table())
    mw = rep.mann_whitney_table()
    assert len(mw) == 2 * 6
    assert set(zip(mw.greater, mw.less)) >= {("max-utility", "best-segmentation"),
                                             ("pomdp-hallucination", "pomdp")}
    assert len(rep.kruskal_table()) == 2


def cf_table() -> pd.DataFrame:
    """Two episodes, three steps, executed method max-utility; best-seg stops early in ep a."""
    rows = []
    plan = {  # (episode, step): {method: action}
        ("a", 0): {"max-utility": "grasp h0 -> off_table", "best-segmentation": "stop",
                   "pomdp": "grasp h0 -> off_table"},
        ("a", 1): {"max-utility": "grasp h1 -> off_table", "best-segmentation": "stop",
                   "pomdp": "grasp h2 -> off_table"},
        ("a", 2): {"max-utility": "stop", "best-segmentation": "stop", "pomdp": "stop"},
        ("b", 0): {"max-utility": "grasp h3 -> off_table",
                   "best-segmentation": "grasp h3 -> off_table", "pomdp": "stop"},
    }
    for (ep, step), choices in plan.items():
        executed = choices["max-utility"]
        for method, action in choices.items():
            rows.append({"episode": ep, "step": step, "method": method, "action": action,
                         "value": 1.0, "stop": action == "stop", "agrees": action == executed,
                         "executed_method": "max-utility", "executed_action": executed,
                         "value_of_executed": 0.5})
    return pd.DataFrame(rows)


def test_agreement_matrix_counts_shared_choices():
    m = agreement_matrix(cf_table())
    assert list(m.index) == ["best-segmentation", "max-utility", "pomdp"]
    assert np.allclose(np.diag(m.to_numpy()), 1.0)
    assert m.loc["max-utility", "best-segmentation"] == pytest.approx(2 / 4)
    assert m.loc["max-utility", "pomdp"] == pytest.approx(2 / 4)
    assert m.loc["pomdp", "best-segmentation"] == pytest.approx(1 / 4)
    assert np.allclose(m.to_numpy(), m.to_numpy().T)


def test_finished_early_counts_steps_and_episodes():
    early = finished_early(cf_table()).set_index("method")
    assert early.loc["best-segmentation", "early_steps"] == 2
    assert early.loc["best-segmentation", "early_episodes"] == 1
    assert early.loc["pomdp", "early_steps"] == 1  # step 0 of episode b
    assert early.loc["pomdp", "early_episodes"] == 1
    assert early.loc["max-utility", "early_steps"] == 0  # the executed method never stops early


def test_finished_early_from_executed_method_only():
    cf = cf_table().drop(columns=["executed_action"])
    assert finished_early(cf).equals(finished_early(cf_table()))


def test_disagreements_value_gap():
    d = disagreements(cf_table())
    assert len(d) == (~cf_table().agrees).sum()
    assert np.allclose(d.value_gap, 0.5)


def test_mean_step_timings_zero_fills_and_orders():
    long = pd.DataFrame([
        {"episode": "e1", "method": "pomdp", "step": 0, "stage": "belief", "seconds": 1.0},
        {"episode": "e1", "method": "pomdp", "step": 0, "stage": "decide", "seconds": 3.0},
        {"episode": "e2", "method": "pomdp", "step": 0, "stage": "belief", "seconds": 2.0},
        {"episode": "e3", "method": "best-segmentation", "step": 1, "stage": "perceive",
         "seconds": 0.5},
        {"episode": "e3", "method": "best-segmentation", "step": 1, "stage": "render",
         "seconds": 9.0},
    ])
    m = mean_step_timings(long)
    assert list(m.columns) == ["perceive", "belief", "decide"]
    assert m.index[0] == ("best-segmentation", 1)
    assert m.loc[("pomdp", 0), "belief"] == pytest.approx(1.5)
    assert m.loc[("pomdp", 0), "decide"] == pytest.approx(1.5)  # e2 ran no decide: counts 0


def test_branch_effects_mean_and_ci():
    from analyzers.decisions import branch_effects

    b = pd.DataFrame({"source_method": "max-utility", "method": ["pomdp"] * 3 + ["best-segmentation"],
                      "at_step": 1, "effect": [1.0, 0.0, 2.0, -1.0]})
    e = branch_effects(b).set_index("method")
    assert e.loc["pomdp", "effect_mean"] == pytest.approx(1.0)
    assert e.loc["pomdp", "branches"] == 3
    assert e.loc["pomdp", "effect_ci_low"] < 1.0 < e.loc["pomdp", "effect_ci_high"]
    assert np.isnan(e.loc["best-segmentation", "effect_ci_low"])
    assert branch_effects(pd.DataFrame()).empty


def test_agreement_with_executed_counts_other_episodes_only():
    from analyzers.decisions import agreement_with_executed

    a = agreement_with_executed(cf_table()).set_index("method")
    assert a.loc["max-utility", "steps"] == 0 and a.loc["max-utility", "own_steps"] == 4
    assert a.loc["max-utility", "own_agree"]
    assert a.loc["best-segmentation", "steps"] == 4
    assert a.loc["best-segmentation", "agrees"] == 2  # step a/2 (stop) and b/0
