"""The paper's two task rewards for the simulator: ``objcomp_replay.tasks`` owns the rules.

Kept as the ``sim.task_reward`` entry point (tests and scripts call it); the reward itself is
``get_task(task).reward``, the one place a task's rules live.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from objcomp_replay.tasks import get_task
from objcomp_replay.types import GraspExecution

if TYPE_CHECKING:  # pragma: no cover
    from objcomp_replay.sim.world import SimWorld


def task_reward(task: str, ex: GraspExecution, world: "SimWorld") -> float:
    """Clearing: 1 per successful move that took an object off the table. Search: +1 per fully
    red object in the red box, -1 per other object in the red box, 0 for anything in the green
    box or elsewhere (``objcomp_replay.tasks``); InputError for an unknown task."""
    return get_task(task).reward(ex, world)
