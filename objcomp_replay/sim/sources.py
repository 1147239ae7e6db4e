"""The simulated world as a frame source and an outcome source of the one step loop.

``SimFrames`` renders the world as the last grasp left it (depth quantised to millimetres, as a
Kinect and the recording store it) and records the physical state with each frame, so ``branch``
can restore it. ``SimOutcomes`` executes the decided grasp with the floating gripper and rewards
it by the task's rule, read from where the bodies are now. Both share one ``SimWorld``. This is
the only source that imports the simulator (and with it pybullet).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import cast

import numpy as np

from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.episode.step import grasp_record, moved_points
from objcomp_replay.sim import SimWorld
from objcomp_replay.tasks import Task
from objcomp_replay.types import (Belief, Decision, Frame, GraspRecord, Outcome, Percept,
                                  Workspace)


def capture(world: SimWorld) -> Frame:
    """Render a frame with depth quantised to millimetres, as a Kinect and the recording store it."""
    frame = world.render()
    frame.depth = quantise_depth(frame.depth)
    return frame


class SimFrames:
    """Frames rendered from a ``SimWorld`` (timed as the ``render`` stage)."""

    stage = "render"

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def next_frame(self) -> Frame | None:
        return capture(self.world)

    def state(self) -> np.ndarray | None:
        return self.world.snapshot()

    def workspace(self) -> Workspace | None:
        return self.world.workspace


def stop_outcome(sim_time: float) -> Outcome:
    """The outcome of a step whose method stopped (or planned no grasp): nothing moved."""
    return Outcome(success=False, lifted_bodies=[], destination="", reward=0.0, stopped=True,
                   sim_time=sim_time)


class SimOutcomes:
    """Outcomes of grasps executed in a ``SimWorld`` (timed as the ``execute`` stage)."""

    def __init__(self, world: SimWorld, task: Task) -> None:
        self.world = world
        self.task = task
        self._success = False

    def outcome(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision) -> tuple[Outcome | None, dict[str, float]]:
        if decision.stop or decision.grasp is None:
            return stop_outcome(frame.stamp), {}
        t = time.perf_counter()
        position = cast(Sequence[float], decision.grasp.position)  # (3,) array, as ever
        execution = self.world.execute_grasp(position, decision.grasp.yaw,
                                             decision.grasp.opening, decision.action.destination)
        reward = self.task.reward(execution, self.world)
        seconds = time.perf_counter() - t
        return Outcome(success=execution.success, lifted_bodies=list(execution.lifted_bodies),
                       destination=execution.destination, reward=float(reward),
                       sim_time=self.world.sim_time), {"execute": seconds}

    def history(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision, outcome: Outcome | None,
                next_frame: Frame | None) -> GraspRecord | None:
        if outcome is None or outcome.stopped or decision.grasp is None:
            return None
        moved = None
        if outcome.success and next_frame is not None:
            moved = moved_points(percept, frame, next_frame)
        return grasp_record(step, decision.grasp, outcome.success, percept,
                            belief.hypotheses[decision.action.target], moved)
