"""The paper's two task rewards, computed from what the gripper did and where bodies ended up.

Rewards look at the world after the move, not at the intended destination: an object that was
meant for the red box but bounced onto the table earns nothing, as on the real robot.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from objcomp_replay.errors import InputError
from objcomp_replay.types import TASKS, GraspExecution

if TYPE_CHECKING:  # pragma: no cover
    from objcomp_replay.sim.world import SimWorld


def task_reward(task: str, ex: GraspExecution, world: "SimWorld") -> float:
    """Clearing: 1 for a successful move that took an object off the table (the paper: "rewarded 1
    for a successfully grasped and moved object"), however many bodies came along; multi-lifts
    are counted apart (``EpisodeResult.multi_lifts``). Search: +1 per fully red object in the red
    box, -1 per other object in the red box, 0 for anything in the green box or elsewhere."""
    if task not in TASKS:
        raise InputError(f"unknown task {task!r}; choose from {', '.join(TASKS)}")
    if not ex.success:
        return 0.0
    if task == "clearing":
        remaining = set(world.on_table())
        return 1.0 if any(b not in remaining for b in ex.lifted_bodies) else 0.0
    reward = 0.0
    for b in ex.lifted_bodies:
        if world.location(b) == "red_box":
            reward += 1.0 if world.objects[b].fully_red else -1.0
    return reward
