"""The PCA grasp executed by the simulated gripper (slow: real physics, one clearing scene)."""

from __future__ import annotations

import pytest

from objcomp_replay.planning.manipulation.config import PlannerConfig

pytest.importorskip("pybullet")


@pytest.mark.slow
def test_pca_grasps_lift_objects_and_the_blocking_rule_predicts_failures() -> None:
    from objcomp_replay.evaluation.grasp_trials import planner_grasp_trials

    out = planner_grasp_trials(2, PlannerConfig())
    feasible, infeasible = out["feasible"], out["infeasible"]
    assert feasible["n"] >= 10
    assert feasible["lift_rate"] >= 0.6
    assert infeasible["n"] >= 1, "the scenes must hold a grasp the blocking rule rejects"
    assert infeasible["lift_rate"] < feasible["lift_rate"]
