"""The one step loop behind ``simulate`` and every import, fed by a frame source and an outcome
source.

A step: take the source's frame, perceive it, ask the end rule whether anything is left to
decide, believe and decide (``episode.step.run_step``, the sim-free step core), get the step's
outcome from the outcome source (the simulator executes the grasp; an import reads what the robot
did from a sidecar, or knows nothing), take the next frame, turn an executed grasp into the
history that later beliefs are conditioned on, record the step. Before, the simulated loop
(``sim.runner``) and the bag importer were two copies of this; a PNG folder or a dataset
would have needed a third. Sources live in ``objcomp_replay.sources``.

Nothing here imports the simulator: the sim's sources (``sim.sources``) are the only part that does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from objcomp_replay.episode.step import StepWriter, perceive_frame, record_step, run_step
from objcomp_replay.episode_rows import Tally
from objcomp_replay.types import (Belief, Decision, EpisodeConfig, Frame, GraspRecord, Outcome,
                                  Percept, StepRecord, Workspace)

END_OF_FRAMES = "end of recording"  # the stop reason when a source has no further frame
STEP_LIMIT = "step limit"  # the stop reason at ``config.max_steps``


class FrameSource(Protocol):
    """Where an episode's frames come from (``sim.sources``, ``sources.rosbag``,
    ``sources.folder``, ``sources.osd``).

    ``next_frame`` is asked once per step, after the previous step's outcome (a simulator renders
    the world as the grasp left it); None ends the episode (``END_OF_FRAMES``).
    """

    #: name of the stage the loop times ``next_frame`` under (``render`` for the sim)
    stage: str

    def next_frame(self) -> Frame | None: ...

    def state(self) -> np.ndarray | None:
        """The physical state to record with the current frame (a sim snapshot), else None."""
        ...

    def workspace(self) -> Workspace | None:
        """The workspace hallucination uses (None: ``episode.step.step_workspace`` decides)."""
        ...


class OutcomeSource(Protocol):
    """What happened after each decision (``sim.sources.SimOutcomes``,
    ``sources.outcomes.SidecarOutcomes``, ``sources.outcomes.NoOutcomes``)."""

    def outcome(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision) -> tuple[Outcome | None, dict[str, float]]:
        """The step's outcome (None: not known, a decision point only) and stage timings."""
        ...

    def history(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision, outcome: Outcome | None,
                next_frame: Frame | None) -> GraspRecord | None:
        """The executed grasp as a history entry (None when nothing was executed);
        ``next_frame`` is the frame after it (None at the end), for what was seen to move."""
        ...


class EndRule(Protocol):
    """When an episode ends on what the robot sees (``tasks.Task`` is one; imports record every
    frame and use ``RECORD_EVERY_FRAME``)."""

    def over_before_deciding(self, percept: Percept) -> str: ...

    def finished(self, decision: Decision) -> str: ...


class _EveryFrame:
    """The end rule of an import: every frame of the session is a step, whatever it shows."""

    def over_before_deciding(self, percept: Percept) -> str:
        return ""

    def finished(self, decision: Decision) -> str:
        return ""


RECORD_EVERY_FRAME: EndRule = _EveryFrame()


@dataclass
class LoopResult:
    """What the loop did: the tally of the steps (``episode_rows.Tally``), their actions and
    rewards, why it ended and the stage totals (stage -> seconds over the episode)."""

    tally: Tally = field(default_factory=Tally)
    stop_reason: str = ""
    rewards: list[float] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def run_loop(config: EpisodeConfig, frames: FrameSource, outcomes: OutcomeSource,
             writers: Sequence[StepWriter | None], *, ends: EndRule,
             start_step: int = 0, history: list[GraspRecord] | None = None,
             timings: dict[str, float] | None = None,
             on_step: Callable[[StepRecord], None] | None = None) -> LoopResult:
    """Run steps ``start_step``.. until the end rule, the frames or ``config.max_steps`` end it.

    ``history``: the grasps before ``start_step`` (a branch); ``timings``: stage totals to add
    to (e.g. the world's build time). Each step's record holds the history *before* its own grasp.
    """
    result = LoopResult(timings=timings if timings is not None else {})
    history = list(history or [])
    step = start_step
    t = time.perf_counter()
    frame = frames.next_frame()
    read_s = time.perf_counter() - t
    while True:
        if frame is None:
            result.stop_reason = END_OF_FRAMES
            break
        if step >= config.max_steps:
            result.stop_reason = STEP_LIMIT
            break
        step_times: dict[str, float] = {frames.stage: read_s}
        sim_state = frames.state()
        percept, step_times["perceive"] = perceive_frame(frame, config)
        empty = ends.over_before_deciding(percept)
        if empty:  # nothing left to see: ends before a decision is made
            result.stop_reason = empty
            break
        out_step = run_step(config, step, percept, history, frames.workspace())
        belief, decision = out_step.belief, out_step.decision
        step_times.update(out_step.timings)
        outcome, outcome_times = outcomes.outcome(step, frame, percept, belief, decision)
        step_times.update(outcome_times)
        reason = ends.finished(decision)
        next_frame: Frame | None = None
        read_s = 0.0
        if not reason:
            t = time.perf_counter()
            next_frame = frames.next_frame()
            read_s = time.perf_counter() - t
        history_before = list(history)
        grasp = outcomes.history(step, frame, percept, belief, decision, outcome, next_frame)
        if grasp is not None:
            history.append(grasp)
        record = StepRecord(step=step, frame=frame, percept=percept, belief=belief,
                            decision=decision, outcome=outcome, history=history_before,
                            seeds=out_step.seeds, timings=step_times, sim_state=sim_state)
        record_step(record, writers, result.timings)
        result.tally.add(outcome)
        result.actions.append(decision.action.label)
        result.rewards.append(outcome.reward if outcome is not None else 0.0)
        if on_step is not None:
            on_step(record)
        if reason:
            result.stop_reason = reason
            break
        frame = next_frame
        step += 1
    return result


def loop_summary(name: str, result: LoopResult, **extra: object) -> dict[str, object]:
    """The episode summary every loop writes (``extra``: where an import came from)."""
    t = result.tally
    return {"episode": name, **extra, "total_reward": t.reward, "steps": t.steps,
            "successes": t.successes, "failures": t.failures, "multi_lifts": t.multi_lifts,
            "stop_reason": result.stop_reason, "rewards": result.rewards,
            "actions": result.actions, "timings": result.timings}
