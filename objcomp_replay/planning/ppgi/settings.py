"""PPGI's settings, declared once: the planner's defaults and the value object that carries them.

``PPGI(model, ...)`` takes these as keyword arguments (its stable interface); callers that keep
settings in a configuration (the manipulation planner's ``PlannerConfig``, the RockSample episodes)
hold a ``PPGISettings`` and build the planner with ``PPGI.from_settings``, so no caller restates a
default and none can drop a setting on the way.
"""

from __future__ import annotations

from dataclasses import dataclass

# Depth of the generic rollouts that value states past the horizon of a model without
# ``leaf_value`` (0 = off). Chosen on training seeds 0-9 of a plain RockSample(7, 8)
# (benchmarks/ppgi_generic_sweep.py; see ROLLOUT_DEPTH_MEASUREMENT below).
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
