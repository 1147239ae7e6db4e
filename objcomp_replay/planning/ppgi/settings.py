"""PPGI's settings, declared once: the planner's defaults and the value object that carries them.

``PPGI(model, ...)`` takes these as keyword arguments (its stable interface); callers that keep
settings in a configuration (the manipulation planner's ``PlannerConfig``, the RockSample episodes)
hold a ``PPGISettings`` and build the planner with ``PPGI.from_settings``, so no caller restates a
default and none can drop a setting on the way.
"""

from __future__ import annotations

from dataclasses import dataclass

# Depth of the generic rollouts that value states past the horizon of a model without
# ``leaf_value`` (0 = off). Chosen with the defaults below on a plain RockSample(7, 8) (written
# against the protocol only, benchmarks/plain_rocksample.py) on *training* seeds 0-3, 1 s per plan,
# at most 60 steps, on a shared machine (load ~16 on 2 cores): ``benchmarks/ppgi_generic_bench.py
# --train --seeds 0-3 --max-steps 60 --settings ...``; mean discounted return +- 95 % interval,
# horizon,width,particles,depth:
#   5,5,500,10   6.40 +- 14.89      5,4,100,10   9.27 +- 5.42, re-run 2.72 +- 14.34
#   8,4,100,10   4.72 +-  9.94      5,4,100,3    7.37 +- 8.49
#   4,3,50,10    4.61 +-  5.99      5,3,64,20    3.60 +- 8.11
# (the wall-clock budget makes repeats differ: the same setting gave 9.27 and 2.72). No setting
# is ahead beyond the noise, so the documented sizes stay (5, 5, 500: a budget sizes a pass that
# does not fit, see PPGI) and the depth is 10, the shortest that reaches RockSample(7, 8)'s exit
# (seven moves) from the start cell within horizon + depth. Without a budget nothing is sized.
ROLLOUT_DEPTH = 10


@dataclass(frozen=True)
class PPGISettings:
    """Every PPGI setting but the seed (which belongs to each plan) and the model."""

    horizon: int = 5
    width: int = 5
    n_particles: int = 500
    iterations: int = 20
    discount: float = 1.0
    time_budget_s: float | None = None
    rollout_depth: int = ROLLOUT_DEPTH
