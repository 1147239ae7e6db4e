"""`objcomp-replay reproduce` end to end on two scenes, and the model experiment's pieces."""

from __future__ import annotations

import json
from dataclasses import replace

import pandas as pd
import pytest

from objcomp_replay.cli import main
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.reproduce.experiments import EXPERIMENTS, model_rows
from objcomp_replay.reproduce.ground_truth import true_scene
from objcomp_replay.reproduce.model_rollout import (TRUTH_BELIEF_DRAW, TRUTH_GROUND, model_scene,
                                                    rollout)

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
    return table, results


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


def test_reproduce_search_model_on_two_scenes_is_deterministic(tmp_path):
    out = tmp_path / "model"
    args = ["reproduce", "--experiment", "search-model", "--scenes", "2", "--max-steps", "2",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    methods = EXPERIMENTS["search-model"].method_names()
    table, results = _outputs(out, methods, [0, 1])
    assert set(table["truth_source"]) == {TRUTH_GROUND}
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
