"""The planning success model inside the belief's history conditioning (the runner's wiring)."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.belief import build_belief, condition_on_history
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.methods import decide
from objcomp_replay.planning.manipulation.success import HistorySuccessModel
from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_percept
from objcomp_replay.types import GraspRecord


def test_a_failed_grasp_lowers_compositions_where_it_was_easy_and_is_not_repeated() -> None:
    pc = make_percept([BoxPatch(-0.05, -0.015, 0.0, 0.015, 0.03, p_red=0.1),
                       BoxPatch(0.0, -0.015, 0.05, 0.015, 0.03, p_red=0.1)])
    prior = build_belief(np.array([[0, 1]] * 50 + [[0, 0]] * 50))
    single = prior.hypotheses.index((0,))
    table = build_hypothesis_table(pc, prior)
    grasp = table.geometry[single].grasp
    rec = GraspRecord(step=0, grasp=grasp, success=False, target_points=pc.patches[0].points,
                      occlusion=float(table.occlusion[single]))
    post = condition_on_history(prior, pc, [rec], HistorySuccessModel())
    separate = [c for c, hs in enumerate(post.composition_hypotheses)
                if single in [int(h) for h in hs]]
    assert len(separate) == 1
    # Bayes with the history model's own failure probabilities: the grasp fits the single patch
    # perfectly (success 0.95), the merged hypothesis less well, so the failure is evidence for it
    model = HistorySuccessModel()
    merged = prior.hypotheses.index((0, 1))
    p_single = model(rec, pc.patches[0].points, float(table.occlusion[single]))
    p_merged = model(rec, np.vstack([pc.patches[0].points, pc.patches[1].points]),
                     float(table.occlusion[merged]))
    assert p_single == 0.95 and p_merged < p_single
    assert prior.weights[separate[0]] == 0.5
    assert post.weights[separate[0]] == pytest.approx((1 - p_single) / ((1 - p_single) + (1 - p_merged)),
                                                      rel=1e-12)
    cfg = PlannerConfig(horizon=2, width=2, n_particles=100, iterations=3)
    d = decide("max-utility", post, pc, [rec], "clearing", config=cfg)
    # the failed grasp is not offered again (its success is 0 while the occlusion is unchanged)
    assert not [a for a in d.candidates if a.kind == "grasp" and a.target == single]
    assert d.action.kind == "grasp" and d.value > 0
