"""The manipulation problem the planner solves (pomdp-py's ``problems/<name>`` in spirit): grasps
over object hypotheses, grasp quality and success, the restricted action set, greedy immediate
values and the manipulation POMDP (model + numba kernel). The generic solver (``planning.ppgi``)
knows nothing of it; the decision methods that use it are ``objcomp_replay.methods``. See
docs/architecture.md."""

from objcomp_replay.planning.manipulation.action_set import ActionSetResult, restrict_action_set
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.grasps import (HypothesisGeometry, grasp_feasible,
                                                         top_down_grasp)
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.planning.manipulation.hypotheses import (HypothesisTable,
                                                             build_hypothesis_table)
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.manipulation.quality import grasp_quality
from objcomp_replay.planning.manipulation.success import (HistorySuccessModel, SuccessParams,
                                                          success_probability)

__all__ = ["ActionSetResult", "GripperSpec", "HistorySuccessModel", "HypothesisGeometry",
           "HypothesisTable", "ManipulationPOMDP", "PlannerConfig", "SuccessParams",
           "build_hypothesis_table", "grasp_feasible", "grasp_quality", "restrict_action_set",
           "success_probability", "top_down_grasp"]
