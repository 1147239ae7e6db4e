"""The paired analysis on hand-made tables: scipy's values, runs nested in scenes, Holm, wording."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analyzers.compare import build_report, format_report
from analyzers.paired import (holm, interaction, paired_analysis, paired_t_power, rank_biserial,
                              scene_flags, scenes_for_power)
from analyzers.rewards import reward_summary
from analyzers.significance import kruskal_conover, mann_whitney_one_sided
from analyzers.verdicts import NOT_REPRODUCED, REPRODUCED, UNRESOLVED, verdict

M = ("best-segmentation", "max-utility", "pomdp")
# scenes x methods, by hand: a scene effect (rows) plus a method effect, with ties and one zero
HAND = np.array([[0, 1, 2],
                 [1, 1, 3],
                 [2, 3, 3],
                 [0, 2, 1],
                 [1, 2, 4],
                 [3, 3, 5],
                 [0, 0, 2],
                 [2, 4, 3]], dtype=float)


def long_table(values: np.ndarray, methods=M, runs: int = 1, noise=None) -> pd.DataFrame:
    """Episodes table: scene i, method j, run r earns values[i, j] (+ noise[r] when given)."""
    rows = []
    for i, row in enumerate(values):
        for j, m in enumerate(methods):
            for r in range(runs):
                extra = 0.0 if noise is None else noise[r]
                rows.append({"episode": f"e{i}_{m}_{r}", "task": "search", "suite": "search-v2",
                             "scene": i, "run": r, "method": m, "reward": row[j] + extra})
    return pd.DataFrame(rows)


def test_friedman_and_wilcoxon_match_scipy_on_a_hand_made_table():
    rep = paired_analysis(long_table(HAND))
    f = rep.friedman[0]
    chi2, p = stats.friedmanchisquare(HAND[:, 0], HAND[:, 1], HAND[:, 2])
    assert (f.statistic, f.p_value) == pytest.approx((chi2, p))
    assert f.n_scenes == 8 and f.kendall_w == pytest.approx(chi2 / (8 * 2))
    assert [(c.greater, c.less) for c in rep.contrasts] == [
        ("max-utility", "best-segmentation"), ("pomdp", "best-segmentation"),
        ("pomdp", "max-utility")]
    for c in rep.contrasts:
        d = HAND[:, M.index(c.greater)] - HAND[:, M.index(c.less)]
        w = stats.wilcoxon(d, alternative="greater")
        assert (c.wilcoxon, c.p_value) == pytest.approx((w.statistic, w.pvalue))
        assert c.mean_diff == pytest.approx(d.mean())
        assert c.d_z == pytest.approx(d.mean() / d.std(ddof=1))
        assert c.ci_low <= c.mean_diff <= c.ci_high
        assert c.n_scenes == 8
    # Holm across all three contrasts of the report
    assert [c.p_holm for c in rep.contrasts] == pytest.approx(
        list(holm([c.p_value for c in rep.contrasts])))


def test_the_r_runs_of_a_scene_count_as_one_sample():
    once = long_table(HAND)
    # three runs per scene whose noise averages to zero: the scene means are HAND again
    thrice = long_table(HAND, runs=3, noise=[-1.0, 0.0, 1.0])
    a, b = paired_analysis(once), paired_analysis(thrice)
    assert b.friedman[0].n_scenes == 8 and b.friedman[0].p_value == pytest.approx(
        a.friedman[0].p_value)
    for ca, cb in zip(a.contrasts, b.contrasts):
        assert cb.n_scenes == 8
        assert (cb.p_value, cb.mean_diff, cb.ci_low, cb.ci_high) == pytest.approx(
            (ca.p_value, ca.mean_diff, ca.ci_low, ca.ci_high))
    # the paper's unpaired tests see scenes too, not 24 episodes per method
    mw = mann_whitney_one_sided(thrice, "search", "pomdp", "best-segmentation")
    assert (mw.n_greater, mw.n_less) == (8, 8)
    assert mw.p_value == pytest.approx(
        stats.mannwhitneyu(HAND[:, 2], HAND[:, 0], alternative="greater").pvalue)
    kw = kruskal_conover(thrice, "search")
    assert kw.p_value == pytest.approx(stats.kruskal(*HAND.T).pvalue)
    summary = reward_summary(thrice)
    assert list(summary["scenes"]) == [8, 8, 8] and list(summary["episodes"]) == [24, 24, 24]
    half = stats.t.ppf(0.975, 7) * HAND[:, 0].std(ddof=1) / np.sqrt(8)
    assert summary["reward_ci_high"].iloc[0] == pytest.approx(HAND[:, 0].mean() + half)


def test_holm_against_a_hand_computation():
    # sorted 0.01, 0.03, 0.04, 0.20 times 4, 3, 2, 1 = 0.04, 0.09, 0.08, 0.20; monotone: 0.09, 0.09
    assert holm([0.01, 0.04, 0.03, 0.20]) == pytest.approx([0.04, 0.09, 0.09, 0.20])
    out = holm([0.02, float("nan"), 0.5])  # NaN is no member of the family
    assert out[0] == pytest.approx(0.04) and np.isnan(out[1]) and out[2] == pytest.approx(0.5)
    assert holm([0.4, 0.6]) == pytest.approx([0.8, 0.8])


def test_wording_rule_on_constructed_cases():
    assert verdict(0.01, 1.2, 30) == REPRODUCED
    assert verdict(0.049, -0.1, 30) == REPRODUCED  # the adjusted primary test decides first
    assert verdict(0.05, 0.5, 30) == UNRESOLVED  # not below alpha, interval holds positive effects
    assert verdict(0.30, 0.0, 30) == NOT_REPRODUCED  # the interval excludes every advantage
    assert verdict(0.30, -0.2, 30) == NOT_REPRODUCED
    assert verdict(0.30, -0.2, 5) == UNRESOLVED  # too few scenes to exclude anything
    assert verdict(float("nan"), float("nan"), 30) == UNRESOLVED
    assert verdict(0.02, 0.3, 30, alpha=0.01) == UNRESOLVED


def test_bootstrap_is_seeded_and_power_is_the_noncentral_t():
    # continuous rewards: with HAND's few integer values the interval ends sit on a coarse grid
    t = long_table(HAND + np.random.default_rng(0).normal(0, 0.5, HAND.shape))
    a, b, c = paired_analysis(t, seed=1), paired_analysis(t, seed=1), paired_analysis(t, seed=2)
    assert [x.ci_low for x in a.contrasts] == [x.ci_low for x in b.contrasts]
    assert [x.ci_low for x in a.contrasts] != [x.ci_low for x in c.contrasts]
    # power of a one-sided paired t: d = 0.5 at 30 scenes, by the noncentral t directly
    crit = stats.t.ppf(0.95, 29)
    assert paired_t_power(0.5, 30) == pytest.approx(stats.nct.sf(crit, 29, 0.5 * np.sqrt(30)))
    assert paired_t_power(0.0, 30) == pytest.approx(0.05)
    n = scenes_for_power(0.4)
    assert paired_t_power(0.4, int(n)) >= 0.8 > paired_t_power(0.4, int(n) - 1)
    assert np.isnan(scenes_for_power(-0.1))


def test_rank_biserial():
    assert rank_biserial(np.array([1.0, 2.0, 0.0])) == 1.0
    assert rank_biserial(np.array([-1.0, -2.0])) == -1.0
    # ranks of |d| = 1, 2, 3: (3 + 1 - 2) / 6
    assert rank_biserial(np.array([1.0, -2.0, 3.0])) == pytest.approx(2 / 6)


def test_no_paired_analysis_when_methods_ran_on_different_scenes():
    t = long_table(HAND)
    t = t[~((t["method"] == "pomdp") & (t["scene"] == 0))]
    rep = paired_analysis(t)
    assert rep.contrasts == [] and rep.unpaired == {"search": "the methods ran on different scenes"}
    text = format_report(build_report(t, pd.DataFrame()))
    assert "no paired analysis for search: the methods ran on different scenes" in text


def test_two_methods_have_a_contrast_and_no_friedman():
    t = long_table(HAND[:, :2], methods=M[:2])
    rep = paired_analysis(t)
    assert np.isnan(rep.friedman[0].p_value) and "two methods" in rep.friedman[0].note
    assert len(rep.contrasts) == 1 and rep.contrasts[0].p_holm == rep.contrasts[0].p_value


def test_interaction_permutation_test_finds_a_gain_confined_to_the_subgroup():
    rng = np.random.default_rng(0)
    n = 24
    base = rng.integers(0, 3, n).astype(float)
    inside = np.arange(n) < 12
    gain = np.where(inside, 2.0, 0.0) + rng.normal(0, 0.3, n)
    t = long_table(np.c_[base, base + gain], methods=("pomdp", "pomdp-hallucination"))
    t["hides_fully_red"] = t["scene"] < 12
    flags = scene_flags(t, "search", "hides_fully_red")
    res = interaction(t, "search", "pomdp-hallucination", "pomdp", flags, "hides_fully_red",
                      seed=0)
    assert (res.n_in, res.n_out) == (12, 12)
    assert res.statistic == pytest.approx(gain[inside].mean() - gain[~inside].mean())
    assert res.p_value < 0.01
    # the same gain everywhere: no interaction
    t2 = long_table(np.c_[base, base + 1.0 + rng.normal(0, 0.3, n)],
                    methods=("pomdp", "pomdp-hallucination"))
    t2["hides_fully_red"] = t2["scene"] < 12
    res2 = interaction(t2, "search", "pomdp-hallucination", "pomdp",
                       scene_flags(t2, "search", "hides_fully_red"), "hides_fully_red", seed=0)
    assert res2.p_value > 0.05


def test_compare_report_prints_the_paired_analysis_and_labels_the_papers_tests():
    text = format_report(build_report(long_table(HAND), pd.DataFrame()))
    assert "paired analysis: Friedman" in text and "Wilcoxon signed-rank" in text
    assert "the paper's test: Kruskal-Wallis" in text
    assert "the paper's test: one-sided Mann-Whitney U" in text


def test_identical_rewards_stay_in_the_family_with_p_one():
    values = np.c_[HAND[:, 0], HAND[:, 0], HAND[:, 0] + 1.0]  # max-utility ties, pomdp +1 always
    rep = paired_analysis(long_table(values))
    tie = rep.contrast("search", "max-utility", "best-segmentation")
    assert tie is not None and tie.p_value == 1.0 and (tie.ci_low, tie.ci_high) == (0.0, 0.0)
    plus = rep.contrast("search", "pomdp", "best-segmentation")
    assert plus is not None and (plus.ci_low, plus.ci_high) == (1.0, 1.0)
    # three contrasts in the family: the smallest p is multiplied by 3
    smallest = min(c.p_value for c in rep.contrasts)
    assert min(c.p_holm for c in rep.contrasts) == pytest.approx(min(1.0, 3 * smallest))
    assert verdict(tie.p_holm, tie.ci_high, tie.n_scenes) == UNRESOLVED  # 8 scenes < 10


def test_episodes_without_a_scene_are_units_of_their_own():
    from analyzers.scenes import per_scene

    t = pd.DataFrame({"task": "search", "suite": "s", "method": ["pomdp"] * 3,
                      "scene": [1, np.nan, np.nan], "reward": [1.0, 2.0, 3.0]})
    long = per_scene(t, "search")
    assert len(long) == 3 and list(long["runs"]) == [1, 1, 1]
    assert "s/1" in set(long["unit"])
    no_column = per_scene(t.drop(columns=["scene"]), "search")
    assert len(no_column) == 3
