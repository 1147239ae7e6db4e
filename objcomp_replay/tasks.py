"""The paper's two tasks, each in one typed object: where objects may go, what a grasp earns and
when an episode is over.

This is the one place to change a task's rules: the planner reads ``destinations``
(``planning.manipulation.pomdp_model``), the simulated loop reads ``reward``, ``over_before_deciding`` and ``finished``
(``sim.runner``). A leaf module (it imports only
``types`` and ``errors``) so every stage may use it. See docs/architecture.md ("Adding a task").

Rewards look at the world after the move, not at the intended destination: an object that was
meant for the red box but bounced onto the table earns nothing, as on the real robot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from objcomp_replay.errors import InputError
from objcomp_replay.types import TASKS, Decision, GraspExecution, Percept

OBSERVABLY_EMPTY = "table observably empty"  # the stop reason of a frame without patches


class ObjectColouring(Protocol):
    """What a task may ask about one object of the world (``sim.objects.ObjectInfo``)."""

    @property
    def fully_red(self) -> bool: ...


class TaskWorld(Protocol):
    """The part of a world a task's reward and end rule read (``sim.world.SimWorld``)."""

    @property
    def objects(self) -> Mapping[int, ObjectColouring]: ...

    def on_table(self) -> list[int]: ...

    def location(self, body: int) -> str: ...


@dataclass(frozen=True)
class Task:
    """A task: its name (``types.TASKS``) and the destinations a grasp may carry an object to."""

    name: str
    destinations: tuple[str, ...]

    def reward(self, ex: GraspExecution, world: TaskWorld) -> float:
        """Reward of one executed grasp, read from where the lifted bodies are now."""
        raise NotImplementedError

    def over_before_deciding(self, percept: Percept) -> str:
        """Why the episode ends before this step's decision, or '' to go on: the table is
        observably empty (the frame holds no patch), so there is nothing left to decide about."""
        return OBSERVABLY_EMPTY if percept.n_patches == 0 else ""

    def finished(self, decision: Decision) -> str:
        """Why the episode ends after this step's decision, or '' to go on.

        Only what the robot knows may end an episode: the method's own stop. The other two ends
        are the step cap (the loop's bound) and an observably empty table
        (``over_before_deciding``, checked on the next frame). Hidden truth (which objects remain,
        whether a fully red one is among them) never does: the paper's robot could not know it,
        and stopping on it would hide the mistakes a method makes next.
        """
        return "method stopped" if decision.stop else ""


@dataclass(frozen=True)
class ClearingTask(Task):
    """Clear the table: 1 for a successful move that took an object off the table (the paper:
    "rewarded 1 for a successfully grasped and moved object"), however many bodies came along;
    multi-lifts are counted apart (``EpisodeResult.multi_lifts``)."""

    name: str = "clearing"
    destinations: tuple[str, ...] = ("off_table",)

    def reward(self, ex: GraspExecution, world: TaskWorld) -> float:
        if not ex.success:
            return 0.0
        remaining = set(world.on_table())
        return 1.0 if any(b not in remaining for b in ex.lifted_bodies) else 0.0


@dataclass(frozen=True)
class SearchTask(Task):
    """Find the red objects: +1 per fully red object in the red box, -1 per other object in the red
    box, 0 for anything in the green box or elsewhere."""

    name: str = "search"
    destinations: tuple[str, ...] = ("red_box", "green_box")

    def reward(self, ex: GraspExecution, world: TaskWorld) -> float:
        if not ex.success:
            return 0.0
        reward = 0.0
        for b in ex.lifted_bodies:
            if world.location(b) == "red_box":
                reward += 1.0 if world.objects[b].fully_red else -1.0
        return reward


TASK_OBJECTS: dict[str, Task] = {t.name: t for t in (ClearingTask(), SearchTask())}
if tuple(TASK_OBJECTS) != TASKS:  # pragma: no cover - a programming error caught at import
    raise RuntimeError("types.TASKS and the task objects must name the same tasks")


def get_task(name: str) -> Task:
    """The task object of ``name``; InputError for an unknown task."""
    try:
        return TASK_OBJECTS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}") from None
