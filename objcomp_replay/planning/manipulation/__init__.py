"""The manipulation problem the planner solves (pomdp-py's ``problems/<name>`` in spirit): grasps
over object hypotheses, grasp quality and success, the restricted action set, the manipulation
POMDP (model + numba kernel) and the four decision methods. The generic solver (``planning.ppgi``)
knows nothing of it; see docs/architecture.md."""

from objcomp_replay.planning.manipulation.action_set import ActionSetResult, restrict_action_set
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.grasps import (HypothesisGeometry, grasp_feasible,
                                                         top_down_grasp)
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.planning.manipulation.hypotheses import (HypothesisTable,
                                                             build_hypothesis_table)
from objcomp_replay.planning.manipulation.policies import decide
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.manipulation.quality import grasp_quality
from objcomp_replay.planning.manipulation.success import (HistorySuccessModel, SuccessParams,
                                                          success_probability)

MODULES = ("action_set", "attributes", "config", "grasps", "gripper", "hypotheses", "policies",
           "pomdp_kernel", "pomdp_model", "quality", "success", "synthetic")

__all__ = ["ActionSetResult", "GripperSpec", "HistorySuccessModel", "HypothesisGeometry",
           "HypothesisTable", "ManipulationPOMDP", "MODULES", "PlannerConfig", "SuccessParams",
           "build_hypothesis_table", "decide", "grasp_feasible", "grasp_quality",
           "restrict_action_set", "success_probability", "top_down_grasp"]
