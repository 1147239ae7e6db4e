"""The paper's two tasks, each in one typed object: where objects may go, what a grasp earns and
when an episode is over.

This is the one place to change a task's rules: the planner reads ``destinations``
(``planning.manipulation.pomdp_model``), the simulated loop reads ``reward`` and ``finished``
(``episode.runner``), ``sim.task_reward`` forwards to ``reward``. A leaf module (it imports only
``types`` and ``errors``) so every stage may use it. See docs/architecture.md ("Adding a task").

Rewards look at the world after the move, not at the intended destination: an object that was
meant for the red box but bounced onto the table earns nothing, as on the real robot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from objcomp_replay.errors import InputError
from objcomp_replay.types import TASKS, Decision, GraspExecution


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

    def finished(self, decision: Decision, world: TaskWorld) -> str:
        """Why the episode ends after this step, or '' to go on.

        Common to both tasks: the method stopped, or nothing is left inside the workspace; then
        the task's own rule (``ends_with``) on the bodies left.
        """
        if decision.stop:
            return "method stopped"
        remaining = world.on_table()
        if not remaining:
            return "table empty"
        return self.ends_with(remaining, world)

    def ends_with(self, remaining: list[int], world: TaskWorld) -> str:
        """The task's own end rule given the bodies still on the table ('' to go on)."""
        return ""


@dataclass(frozen=True)
class ClearingTask(Task):
    """Clear the table: +1 per lifted object now off the table."""

    name: str = "clearing"
    destinations: tuple[str, ...] = ("off_table",)

    def reward(self, ex: GraspExecution, world: TaskWorld) -> float:
        if not ex.success:
            return 0.0
        remaining = set(world.on_table())
        return float(sum(1 for b in ex.lifted_bodies if b not in remaining))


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

    def ends_with(self, remaining: list[int], world: TaskWorld) -> str:
        """Over when no fully red object is left on the table.

        KNOWN DEFECT, kept for bit-identical episodes: "no red object left" reads the simulator's
        hidden truth (``fully_red`` of objects the robot may never have seen whole), which an
        episode end must not. Issue 11 replaces it with a rule on what the robot observes; this
        method is the one place to do it.
        """
        if not any(world.objects[b].fully_red for b in remaining):
            return "no red object left"
        return ""


TASK_OBJECTS: dict[str, Task] = {t.name: t for t in (ClearingTask(), SearchTask())}
if tuple(TASK_OBJECTS) != TASKS:  # pragma: no cover - a programming error caught at import
    raise RuntimeError("types.TASKS and the task objects must name the same tasks")


def get_task(name: str) -> Task:
    """The task object of ``name``; InputError for an unknown task."""
    try:
        return TASK_OBJECTS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown task {name!r}; choose one of {', '.join(TASKS)}") from None
