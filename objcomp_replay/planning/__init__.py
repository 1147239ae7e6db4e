"""Planning stage: the generic solver(s) apart from the problem they solve.

- ``planning.ppgi``: PPGI, the point-based policy-graph solver; knows nothing of manipulation.
- ``planning.problems``: small benchmark POMDPs (tiger, rocksample) for the solver.
- ``planning.manipulation``: the manipulation problem (grasps, quality, success, action set,
  the manipulation POMDP, the four decision methods).

The manipulation modules lived directly under ``planning/`` before; their old dotted names
(``objcomp_replay.planning.policies``, ``.config``, ``.grasps``, ...) stay importable as aliases
of the same module objects, so external callers keep working without a second copy of any
module (no files at the old paths, which lets version control follow the moves). See
docs/architecture.md.
"""

import sys
from importlib import import_module

from objcomp_replay.planning.manipulation import (MODULES, ActionSetResult, GripperSpec,
                                                  HistorySuccessModel, HypothesisGeometry,
                                                  HypothesisTable, ManipulationPOMDP,
                                                  PlannerConfig, SuccessParams,
                                                  build_hypothesis_table, decide, grasp_feasible,
                                                  grasp_quality, restrict_action_set,
                                                  success_probability, top_down_grasp)

for _name in MODULES:  # the pre-split dotted names -> the moved modules (same objects)
    _module = import_module(f"{__name__}.manipulation.{_name}")
    sys.modules.setdefault(f"{__name__}.{_name}", _module)
    globals()[_name] = _module
del _name, _module

__all__ = ["ActionSetResult", "GripperSpec", "HistorySuccessModel", "HypothesisGeometry",
           "HypothesisTable", "ManipulationPOMDP", "PlannerConfig", "SuccessParams",
           "build_hypothesis_table", "decide", "grasp_feasible", "grasp_quality",
           "restrict_action_set", "success_probability", "top_down_grasp"]
