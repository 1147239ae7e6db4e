"""benchmarks/success_calibration.py and grasp_truth_eval.py count the same grasps, and the
calibration's model variants are the planner's success model where they claim to be."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import grasp_truth_eval  # noqa: E402
import success_calibration  # noqa: E402

from objcomp_replay.planning.manipulation.success import (SuccessParams,  # noqa: E402
                                                          success_probability)
from objcomp_replay.replay.reader import EpisodeReader  # noqa: E402


def test_grasp_class_against_the_truth():
    object_of = np.array([0, 0, 1, 1, -1])
    assert grasp_truth_eval.grasp_class((0, 1), object_of) == "object"
    assert grasp_truth_eval.grasp_class((0,), object_of) == "part"
    assert grasp_truth_eval.grasp_class((1, 2), object_of) == "merged"
    assert grasp_truth_eval.grasp_class((4,), object_of) == "unlabelled"
    assert grasp_truth_eval.grasp_class((0, 4), object_of) == "unlabelled"


SHIPPED = Path(__file__).resolve().parent.parent / "datasets" / "episodes" / \
    "search_pomdp-hallucination_search-v1_000_s0.mcap"  # a training-suite (search-v1) episode


def test_both_benchmarks_take_the_recordings_executed_grasps():
    """One owner picks the grasps: every executed grasp step, and nothing else."""
    reader = EpisodeReader(SHIPPED)
    executed = [rec.step for rec in reader.steps()
                if not rec.decision.stop and rec.decision.action.kind == "grasp"]
    assert executed
    grasps = list(grasp_truth_eval.executed_grasps(SHIPPED))
    assert [g.rec.step for g in grasps] == executed
    for g in grasps:
        assert g.target == g.rec.decision.action.target
        assert g.grasp_class == grasp_truth_eval.grasp_class(g.hypothesis, g.object_of)
    rows = success_calibration.rows_of(SHIPPED)
    assert [r["step"] for r in rows] == executed
    assert [r["class"] for r in rows] == [r["class"] for r in grasp_truth_eval.rows_of(SHIPPED)]
    for r in rows:
        assert 0.0 <= r["truth"] <= 1.0 and 0.0 <= r["hypothesis"] <= 1.0


def test_episodes_of_evaluation_suites_are_refused(clearing_episode):
    with pytest.raises(SystemExit, match="evaluation suite"):
        success_calibration.rows_of(clearing_episode)  # a clearing-v2 recording


def test_the_variants_are_the_planners_success_model():
    """variant(gamma, decay) is ``success_probability`` with those parameters: gamma 1 the model
    the grasps were planned with, any other gamma the model with that ``quality_exponent``."""
    rng = np.random.default_rng(3)
    t = pd.DataFrame({"truth_quality": rng.uniform(0, 1, 50), "truth_occlusion": rng.uniform(0, 1, 50),
                      "feasible": rng.uniform(0, 1, 50) > 0.2})
    for gamma, decay in ((1.0, 1.5), (0.2, 1.5), (0.5, 0.75)):
        params = SuccessParams(occlusion_decay=decay, quality_exponent=gamma)
        want = success_probability(t["truth_quality"].to_numpy(), t["truth_occlusion"].to_numpy(),
                                   params) * t["feasible"].to_numpy()
        got = success_calibration.variant(t, gamma, decay, params.p_max)
        assert np.allclose(got, want, rtol=0, atol=1e-15)


def test_cross_validation_holds_each_scene_out():
    """A scene whose grasps all fail cannot pull its own fold's fit: the variant fitted without
    it is the one fitted on the other scenes alone."""
    rows = []
    for s in range(4):
        for q in (0.2, 0.5, 0.9):
            rows.append({"scene": f"x/{s}", "truth_quality": q, "truth_occlusion": 0.0,
                         "feasible": True, "success": s < 3, "class": "part"})
    t = pd.DataFrame(rows)
    cv = success_calibration.cross_validate(t)
    others = success_calibration.fit(t[t["scene"] != "x/3"])
    assert cv["both fitted"]["chosen"][f"{others[0]:g}/{others[1]:g}"] >= 1
    assert cv["γ fitted"]["full_fit"][1] == 1.5 and cv["decay fitted"]["full_fit"][0] == 1.0


def test_trials_refuse_evaluation_suites():
    with pytest.raises(SystemExit, match="evaluation suite"):
        success_calibration.trial_rows("search-v2", 0)
