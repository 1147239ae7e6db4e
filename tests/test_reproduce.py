"""`objcomp-replay reproduce` end to end on two scenes, and the model experiment's pieces."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analyzers.paired import Contrast, PairedReport, paired_analysis
from analyzers.verdicts import NOT_REPRODUCED, REPRODUCED, UNRESOLVED, verdict
from objcomp_replay.cli import main
from objcomp_replay.episode_rows import EPISODE_COLUMNS
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.reproduce.experiments import EXPERIMENTS, model_rows
from objcomp_replay.reproduce.ground_truth import true_scene
from objcomp_replay.reproduce.model_rollout import (TRUTH_BELIEF_DRAW, TRUTH_GROUND, model_scene,
                                                    rollout)
from objcomp_replay.reproduce.registration import HYPOTHESES, verdict_table

# whole experiments at 640x480 on a shared machine: correctness, not speed, is what these check
pytestmark = pytest.mark.timeout(3600)


def _outputs(out, methods, scenes):
    table = pd.read_csv(out / "episodes.csv")
    assert {"method", "reward", "scene"} <= set(table.columns)
    assert sorted(table["method"].unique()) == sorted(methods)
    assert sorted(table["scene"].unique()) == scenes
    assert (out / "rewards.png").stat().st_size > 0
    results = json.loads((out / "results.json").read_text())
    assert results["n_scenes"] == len(scenes)
    assert len(results["summary"]) == len(methods)
    assert "kruskal" in results and "mann_whitney" in results
    assert "== reward per method" in (out / "report.txt").read_text()
    # the paired analysis: every pair of methods, Holm over all of them, a verdict per hypothesis
    paired = results["paired"]
    k = len(methods)
    assert len(paired["contrasts"]) == k * (k - 1) // 2
    assert all(c["scenes"] == len(scenes) for c in paired["contrasts"])
    # each verdict is the registered hypothesis's contrast read by the wording rule on its Holm p,
    # and that Holm p is the step-down of the raw p-values (written out here, not analyzers' own)
    experiment = results["experiment"]
    by_pair = {(c["greater"], c["less"]): c for c in paired["contrasts"]}
    raw = [c["p_value"] for c in paired["contrasts"]]
    assert [c["p_holm"] for c in paired["contrasts"]] == pytest.approx(holm_by_hand(raw),
                                                                       nan_ok=True)
    assert [v["hypothesis"] for v in results["verdicts"]] == [
        h.key for h in HYPOTHESES[experiment]]
    for h, v in zip(HYPOTHESES[experiment], results["verdicts"]):
        c = by_pair[(h.greater, h.less)]
        assert v["mean_diff"] == pytest.approx(c["mean_diff"])
        assert v["p_holm"] == pytest.approx(c["p_holm"], nan_ok=True)
        assert v["verdict"] == verdict(c["p_holm"], c["ci_high"], c["scenes"])
    assert results["verdicts_stand_for"].startswith("the paper's ")
    assert "paired contrasts" in (out / "report.txt").read_text()
    return table, results


def holm_by_hand(p: list[float]) -> list[float]:
    """Holm's step-down written out (NaN: no member of the family)."""
    idx = sorted((i for i, v in enumerate(p) if not np.isnan(v)), key=lambda i: p[i])
    out, running = [float("nan")] * len(p), 0.0
    for r, i in enumerate(idx):
        running = max(running, min(1.0, (len(idx) - r) * p[i]))
        out[i] = running
    return out


# the registration's hypotheses as docs/reproduction.md states them ("A beats B": A earns more
# per scene, one-sided), in the method names of the registry
DOC_NAMES = {"Best segmentation": "best-segmentation", "Maximum utility": "max-utility",
             "POMDP": "pomdp", "POMDP+hallucination": "pomdp-hallucination"}
REGISTERED_SEARCH = {"H1": ("pomdp", "best-segmentation"), "H2": ("pomdp", "max-utility"),
                     "H3": ("pomdp-hallucination", "pomdp"),
                     "H4": ("max-utility", "best-segmentation"),
                     "H5": ("pomdp-hallucination", "best-segmentation"),
                     "H6": ("pomdp-hallucination", "max-utility")}


def test_the_hypotheses_are_the_registered_contrasts_in_the_registered_direction():
    import re
    from pathlib import Path

    for experiment in ("search-physics", "search-model"):
        assert {h.key: (h.greater, h.less) for h in HYPOTHESES[experiment]} == REGISTERED_SEARCH
    assert [(h.key, h.greater, h.less) for h in HYPOTHESES["clearing"]] == [
        ("H1", "max-utility", "best-segmentation")]
    # the page's registration says the same, hypothesis by hypothesis
    page = (Path(__file__).resolve().parent.parent / "docs" / "reproduction.md").read_text()
    row = next(line for line in page.splitlines() if line.startswith("| `search-physics`, "))
    names = "|".join(re.escape(n) for n in sorted(DOC_NAMES, key=len, reverse=True))
    stated = {f"H{k}": (DOC_NAMES[a], DOC_NAMES[b])
              for k, a, b in re.findall(rf"\bH([1-6]) ({names}) beats ({names})", row)}
    assert stated == REGISTERED_SEARCH
    # and the verdict table takes each hypothesis's numbers from that pair, that way round:
    # method offsets 0 / 1 / 10 / 100 make every difference tell its pair and sign
    offsets = {"best-segmentation": 0.0, "max-utility": 1.0, "pomdp": 10.0,
               "pomdp-hallucination": 100.0}
    rng = np.random.default_rng(0)
    scene = rng.integers(0, 3, 12).astype(float)
    table = pd.DataFrame([{"episode": f"{m}_{i}", "task": "search", "suite": "search-v2",
                           "scene": i, "method": m, "reward": scene[i] + off}
                          for m, off in offsets.items() for i in range(12)])
    rows = verdict_table(paired_analysis(table), "search-physics", "search").set_index(
        "hypothesis")
    for key, (greater, less) in REGISTERED_SEARCH.items():
        assert rows.loc[key, "mean_diff"] == pytest.approx(offsets[greater] - offsets[less])


def test_the_verdict_table_reads_the_holm_p_not_the_raw_one():
    # one clearing contrast whose raw p passes and whose Holm p (as the report would adjust it in
    # a larger family) does not: the verdict follows the Holm p
    c = Contrast("clearing", "max-utility", "best-segmentation", n_scenes=120, mean_diff=0.2,
                 ci_low=0.01, ci_high=0.4, wilcoxon=1.0, p_value=0.03, p_holm=0.09)
    rep = PairedReport(contrasts=[c])
    row = verdict_table(rep, "clearing", "clearing").iloc[0]
    assert row["verdict"] == UNRESOLVED and row["p_holm"] == 0.09
    assert verdict(c.p_value, c.ci_high, c.n_scenes) == REPRODUCED  # what the raw p would say
    c.p_holm = 0.04
    assert verdict_table(rep, "clearing", "clearing").iloc[0]["verdict"] == REPRODUCED
    # not reproduced: Holm p above alpha and the interval's upper end at or below 0
    c.mean_diff, c.ci_low, c.ci_high, c.p_value, c.p_holm = -0.2, -0.4, -0.01, 0.97, 1.0
    assert verdict_table(rep, "clearing", "clearing").iloc[0]["verdict"] == NOT_REPRODUCED



@pytest.mark.slow
def test_reproduce_clearing_on_two_scenes(tmp_path):
    out = tmp_path / "clearing"
    assert main(["reproduce", "--experiment", "clearing", "--scenes", "2", "--first", "3",
                 "--max-steps", "1", "--out", str(out), "--quiet"]) == 0
    table, results = _outputs(out, EXPERIMENTS["clearing"].methods, [3, 4])
    assert set(table["suite"]) == {"clearing-v2"}
    assert (table["steps"] <= 1).all()
    mw = results["mann_whitney"][0]
    assert (mw["greater"], mw["less"]) == ("max-utility", "best-segmentation")
    # every method's decision at every recorded step: agreement and early-stop counts
    cf = pd.read_parquet(out / "counterfactual.parquet")
    assert set(cf["method"]) == set(EXPERIMENTS["clearing"].methods)
    assert results["agreement"] and results["finished_early"]
    assert len(list((out / "episodes").glob("*.mcap"))) == 4


@pytest.mark.slow
def test_reproduce_search_model_on_two_scenes_is_deterministic(tmp_path):
    out = tmp_path / "model"
    args = ["reproduce", "--experiment", "search-model", "--scenes", "2", "--max-steps", "2",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    methods = EXPERIMENTS["search-model"].method_names()
    table, results = _outputs(out, methods, [0, 1])
    assert set(table["truth_source"]) == {TRUTH_GROUND}
    # Friedman over the 2 scenes x 4 methods, and Wilcoxon per pair, as scipy computes them
    wide = table.pivot_table(index="scene", columns="method", values="reward").loc[:, list(methods)]
    fr = results["paired"]["friedman"][0]
    if wide.nunique(axis=1).gt(1).any():
        assert fr["p_value"] == pytest.approx(
            stats.friedmanchisquare(*wide.to_numpy().T).pvalue)
    for c in results["paired"]["contrasts"]:
        d = (wide[c["greater"]] - wide[c["less"]]).to_numpy()
        assert c["mean_diff"] == pytest.approx(d.mean())
        if np.any(d != 0):
            assert c["p_value"] == pytest.approx(stats.wilcoxon(d, alternative="greater").pvalue)
    # moves count the grasps, not a final stop decision
    assert ((table["steps"] - table["moves"]) == (table["stop_reason"] == "method stopped")).all()
    assert results["max_steps"] == 2 and results["runs"] == 1
    assert results["truth_source"] == {TRUTH_GROUND: len(table)}
    # the first decisions of the methods on the same initial belief, compared pairwise
    first = pd.DataFrame(results["first_decision_agreement"])
    assert sorted(first.index) == sorted(first.columns) == sorted(methods)
    firsts = table.assign(a=table["actions"].str.split(" | ", regex=False).str[0])
    wide = firsts.pivot_table(index="scene", columns="method", values="a", aggfunc="first")
    for a in methods:  # every pair: the share of scenes whose first actions are equal
        for b in methods:
            if a != b:
                assert first.loc[a, b] == first.loc[b, a] == (wide[a] == wide[b]).mean(), (a, b)
    assert "first-decision agreement" in (out / "report.txt").read_text()
    assert (out / "agreement.png").stat().st_size > 0
    # the same recorded initial scenes again: the same rollouts, bit for bit
    again = tmp_path / "again"
    assert main(["reproduce", "--experiment", "search-model", "--scenes", "2", "--max-steps", "2",
                 "--recordings", str(out / "initial"), "--out", str(again), "--quiet"]) == 0
    cols = ["method", "scene", "reward", "steps", "actions", "seed"]
    pd.testing.assert_frame_equal(table[cols], pd.read_csv(again / "episodes.csv")[cols])


@pytest.mark.slow
def test_a_recording_without_ground_truth_draws_its_world_from_the_belief(tmp_path):
    out = tmp_path / "model"
    assert main(["reproduce", "--experiment", "search-model", "--scenes", "1", "--first", "5",
                 "--max-steps", "1", "--out", str(out), "--quiet"]) == 0
    path = next((out / "initial").glob("*.mcap"))
    reader = EpisodeReader(path)
    record = next(iter(reader.steps()))
    real = replace(record, frame=replace(record.frame, gt_body=None, gt_part=None))
    from objcomp_replay.belief.hallucination import hallucinate

    belief = hallucinate(record.belief, record.percept)
    assert true_scene(real, reader.config, belief) is None
    truth = true_scene(record, reader.config, belief)
    assert truth is not None and 0.0 <= truth.agreement <= 1.0
    assert truth.fully_red.shape == (len(belief.hypotheses),)
    scene = model_scene(record.percept, belief, "search", PlannerConfig(), None)
    assert scene.truth_source == TRUTH_BELIEF_DRAW
    r = rollout(scene, "max-utility", PlannerConfig(), seed=3, max_steps=2)
    assert r.steps >= 1 and len(r.actions) == r.steps
    rows = model_rows(str(path), ("best-segmentation",), 0, 2, 1)
    assert [row["run"] for row in rows] == [0, 1] and rows[0]["seed"] != rows[1]["seed"]
    # the model rows are episode rows: the columns of the table simulate wrote for the initial
    # scene, in its order and of its types, then the model protocol's own
    sim = pd.read_parquet(out / "initial" / "episodes.parquet")
    shared = [c for c in sim.columns if not c.startswith("time_")]
    assert shared == list(EPISODE_COLUMNS)
    model = pd.DataFrame(rows)
    assert list(model.columns[:len(shared)]) == shared
    assert model[shared].dtypes.to_dict() == sim[shared].dtypes.to_dict()
    assert (model["successes"] + model["failures"] == model["moves"]).all()


def test_reproduce_refuses_bad_options(tmp_path, capsys):
    assert main(["reproduce", "--experiment", "clearing", "--scenes", "0",
                 "--out", str(tmp_path)]) == 2
    assert main(["reproduce", "--experiment", "clearing", "--scenes", "1", "--first", "500",
                 "--out", str(tmp_path)]) == 2
    assert main(["reproduce", "--experiment", "clearing", "--scenes", "1",
                 "--recordings", str(tmp_path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "outside suite clearing-v2" in err and "--recordings" in err


@pytest.mark.slow
def test_reproduce_search_physics_on_two_scenes(tmp_path):
    out = tmp_path / "search"
    assert main(["reproduce", "--experiment", "search-physics", "--scenes", "2", "--max-steps",
                 "1", "--out", str(out), "--quiet"]) == 0
    table, _ = _outputs(out, EXPERIMENTS["search-physics"].method_names(), [0, 1])
    assert "occluders_removed" in table.columns


def test_reproduce_refuses_a_bad_pair_model_and_world_options_with_recordings(tmp_path, capsys):
    bad = tmp_path / "model.json"
    bad.write_text("not json")
    for path in (tmp_path / "missing.json", bad):
        assert main(["reproduce", "--experiment", "clearing", "--scenes", "1",
                     "--pair-model", str(path), "--out", str(tmp_path / "o")]) == 2
    assert main(["reproduce", "--experiment", "search-model", "--scenes", "1", "--camera-noise",
                 "--recordings", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("reproduce: error:" in line for line in err)
    assert "pair model" in err[0] and "not JSON" in err[1] and "--camera-noise" in err[2]
    assert not (tmp_path / "o" / "episodes").exists()


@pytest.mark.slow
def test_reproduce_with_camera_noise_and_the_real_pair_model_records_and_uses_them(tmp_path):
    """Issue 23 item 6: the options reach the episodes (recorded in their config) and perception
    really scored the frames with the given model (re-perceiving the recorded frame with it gives
    the recorded pair probabilities; the default model does not)."""
    from pathlib import Path

    from objcomp_replay.episode.pair_model_choice import PAIR_MODEL_KEY, perception_config_for
    from objcomp_replay.perception import perceive

    real = Path(__file__).resolve().parent.parent / "datasets" / "models" / "pair_model_real.json"
    out = tmp_path / "noisy"
    assert main(["reproduce", "--experiment", "clearing", "--scenes", "1", "--max-steps", "1",
                 "--camera-noise", "--pair-model", str(real), "--no-agreement", "--out", str(out),
                 "--quiet"]) == 0
    paths = sorted((out / "episodes").glob("*.mcap"))
    assert len(paths) == 2
    reader = EpisodeReader(paths[0])
    assert reader.config.camera_noise and reader.config.perception[PAIR_MODEL_KEY] == str(real.resolve())
    rec = next(iter(reader.steps()))
    f = rec.frame
    again = perceive(f.rgb, f.depth, f.K, f.T_world_camera, perception_config_for(real))
    default = perceive(f.rgb, f.depth, f.K, f.T_world_camera)
    assert np.array_equal(again.pair_prob, rec.percept.pair_prob)
    assert rec.percept.pair_prob.size > 1 and not np.array_equal(default.pair_prob, again.pair_prob)
    results = json.loads((out / "results.json").read_text())
    assert results["camera_noise"] is True and results["pair_model"] == str(real)
