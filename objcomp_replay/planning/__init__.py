"""Planning stage: grasps over hypotheses, grasp quality and success, the restricted action set,
the manipulation POMDP and the four decision methods (see ARCHITECTURE.md). The PPGI solver lives
in ``planning.ppgi`` and knows nothing of the rest."""

from objcomp_replay.planning.action_set import ActionSetResult, restrict_action_set
from objcomp_replay.planning.config import PlannerConfig
from objcomp_replay.planning.grasps import HypothesisGeometry, grasp_feasible, top_down_grasp
from objcomp_replay.planning.gripper import GripperSpec
from objcomp_replay.planning.hypotheses import HypothesisTable, build_hypothesis_table
from objcomp_replay.planning.policies import decide
from objcomp_replay.planning.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.quality import grasp_quality
from objcomp_replay.planning.success import HistorySuccessModel, SuccessParams, success_probability

__all__ = ["ActionSetResult", "GripperSpec", "HistorySuccessModel", "HypothesisGeometry",
           "HypothesisTable", "ManipulationPOMDP", "PlannerConfig", "SuccessParams",
           "build_hypothesis_table", "decide", "grasp_feasible", "grasp_quality",
           "restrict_action_set", "success_probability", "top_down_grasp"]
