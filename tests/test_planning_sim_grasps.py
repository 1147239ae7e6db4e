"""The PCA grasp executed by the simulated gripper (slow: real physics, one clearing scene)."""

from __future__ import annotations

import pytest

from objcomp_replay.planning.config import PlannerConfig

pytest.importorskip("pybullet")


@pytest.mark.slow
def test_pca_grasps_lift_objects_and_the_blocking_rule_predicts_failures() -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from planning_bench import sim_grasps

    out = sim_grasps(2, PlannerConfig())
    feasible, infeasible = out["feasible"], out["infeasible"]
    assert feasible["n"] >= 10
    assert feasible["lift_rate"] >= 0.6
    if infeasible["n"]:
        assert infeasible["lift_rate"] < feasible["lift_rate"]
