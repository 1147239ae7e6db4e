"""One simulated episode: capture, perceive, believe, decide, grasp, observe, reward, record.

Every random stage draws from a seed derived from (episode seed, step, stage) and every stage's
output goes into the recorders before the next step starts, so a process killed mid-episode still
leaves a readable recording and the replay engine can re-enter the loop at any stage.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from objcomp_replay import __version__
from objcomp_replay.belief import MCMCParams
from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.episode.step import (  # noqa: F401  (re-exported: the loop's old names)
    MOVED_DEPTH_CHANGE_M, MOVED_PATCH_SHARE, believe_and_decide, grasp_record, hypothesis_points,
    moved_points, perceive_frame, record_step, run_step, step_workspace)
from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.sim import CameraConfig, SimWorld, load_scene
from objcomp_replay.tasks import OBSERVABLY_EMPTY, get_task  # noqa: F401  (re-exported)
from objcomp_replay.types import (METHODS, TASKS, Decision, EpisodeConfig, Frame,
                                  GraspRecord, Outcome, StepRecord)

if TYPE_CHECKING:
    from recorders.lineage import Lineage

DEFAULT_MAX_STEPS = {"clearing": 6, "search": 8}
#: the held-out evaluation suites (clearing-v1/search-v1 trained the shipped pair model)
DEFAULT_SUITE = {"clearing": "clearing-v2", "search": "search-v2"}


@dataclass
class EpisodeResult:
    """What one episode did, in the form of one row of the episodes table."""

    name: str
    config: EpisodeConfig
    mcap_path: Path
    rrd_path: Path | None
    total_reward: float = 0.0
    steps: int = 0
    successes: int = 0
    failures: int = 0
    multi_lifts: int = 0
    occluders_removed: int = 0  # successful moves into the green box (search)
    stop_reason: str = ""
    rewards: list[float] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)  # stage -> total seconds

    def row(self) -> dict[str, object]:
        """Flat dict for the episodes table (timings as ``time_<stage>_s`` per step on average)."""
        row: dict[str, object] = {
            "episode": self.name, "task": self.config.task, "method": self.config.method,
            "suite": self.config.suite, "scene": self.config.scene_index, "seed": self.config.seed,
            "reward": self.total_reward, "steps": self.steps, "successes": self.successes,
            "failures": self.failures, "multi_lifts": self.multi_lifts,
            "occluders_removed": self.occluders_removed, "stop_reason": self.stop_reason,
            "mcap": self.mcap_path.name,
            "rrd": self.rrd_path.name if self.rrd_path else "",
        }
        for stage, total in sorted(self.timings.items()):
            row[f"time_{stage}_s"] = total / max(self.steps, 1)
        return row


def episode_name(config: EpisodeConfig) -> str:
    """File stem of an episode: readable, unique per (task, method, suite, scene, seed)."""
    return f"{config.task}_{config.method}_{config.suite}_{config.scene_index:03d}_s{config.seed}"


def make_config(task: str, method: str, scene_index: int, seed: int, *, suite: str | None = None,
                max_steps: int | None = None, width: int = 640, height: int = 480,
                camera_noise: bool = False, mcmc: MCMCParams | None = None,
                planner: PlannerConfig | None = None) -> EpisodeConfig:
    """An EpisodeConfig with the task's defaults, validated so a bad option fails before any work."""
    if task not in TASKS:
        raise InputError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if max_steps is not None and max_steps < 1:
        raise InputError(f"--max-steps must be at least 1, got {max_steps}")
    return EpisodeConfig(
        task=task, method=method, suite=suite or DEFAULT_SUITE[task], scene_index=scene_index,
        seed=seed, max_steps=max_steps or DEFAULT_MAX_STEPS[task], width=width, height=height,
        camera_noise=camera_noise, mcmc=asdict(mcmc or MCMCParams()),
        planner=asdict(planner or PlannerConfig()), software_version=__version__)


def capture(world: SimWorld) -> Frame:
    """Render a frame with depth quantised to millimetres, as a Kinect and the recording store it."""
    frame = world.render()
    frame.depth = quantise_depth(frame.depth)
    return frame


def _stop_outcome(sim_time: float) -> Outcome:
    return Outcome(success=False, lifted_bodies=[], destination="", reward=0.0, stopped=True,
                   sim_time=sim_time)


def run_episode(config: EpisodeConfig, out_dir: Path, *, rrd: bool = True,
                on_step: Callable[[StepRecord], None] | None = None,
                start_step: int = 0, start_state: np.ndarray | None = None,
                start_history: list[GraspRecord] | None = None,
                name: str | None = None, lineage: Lineage | None = None,
                live: str | None = None) -> EpisodeResult:
    """Run one episode in a fresh simulated world and record it to ``out_dir``.

    Ends when the method stops, when a frame shows no patches (the table is observably empty),
    or at ``config.max_steps`` (``tasks.Task.over_before_deciding`` and ``finished``). A branch (counterfactual rollout) starts at
    ``start_step`` from a recorded physical state ``start_state`` (``SimWorld.snapshot()``) and grasp history; since
    every seed derives from (episode seed, step, stage), a branch with the recorded method
    continues exactly as the recording did. ``lineage`` (a branch's parent) goes into both files.
    ``live``: a Rerun viewer's gRPC address the episode also streams to as it runs.
    """
    from recorders import McapEpisodeWriter, RerunEpisodeWriter  # heavy imports, loop only

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or episode_name(config)
    result = EpisodeResult(name=name, config=config, mcap_path=out_dir / f"{name}.mcap",
                           rrd_path=(out_dir / f"{name}.rrd") if rrd else None)
    timings = result.timings
    task = get_task(config.task)
    spec = load_scene(config.suite, config.scene_index)
    camera = CameraConfig(width=config.width, height=config.height, noise=config.camera_noise)
    history: list[GraspRecord] = list(start_history or [])

    def add(stage: str, seconds: float) -> None:
        timings[stage] = timings.get(stage, 0.0) + seconds

    t = time.perf_counter()
    world = SimWorld(spec, camera=camera, seed=config.seed)
    if start_state is not None:
        world.restore_snapshot(start_state)
    add("build", time.perf_counter() - t)
    mcap = McapEpisodeWriter(result.mcap_path, config, lineage=lineage)
    rerun = (RerunEpisodeWriter(result.rrd_path, config, lineage=lineage, live=live)
             if result.rrd_path or live else None)
    try:
        t = time.perf_counter()
        frame = capture(world)
        pending_render = time.perf_counter() - t
        for step in range(start_step, config.max_steps):
            step_times: dict[str, float] = {"render": pending_render}
            sim_state = world.snapshot()
            percept, step_times["perceive"] = perceive_frame(frame)
            empty = task.over_before_deciding(percept)
            if empty:  # nothing left to see: ends before a decision is made
                result.stop_reason = empty
                break
            out_step = run_step(config, step, percept, history, world.workspace)
            belief, decision, seeds = out_step.belief, out_step.decision, out_step.seeds
            step_times.update(out_step.timings)
            history_before = list(history)
            if decision.stop or decision.grasp is None:
                outcome = _stop_outcome(frame.stamp)
                next_frame = None
                pending_render = 0.0
            else:
                t = time.perf_counter()
                execution = world.execute_grasp(decision.grasp.position, decision.grasp.yaw,
                                                decision.grasp.opening,
                                                decision.action.destination)
                reward = task.reward(execution, world)
                step_times["execute"] = time.perf_counter() - t
                t = time.perf_counter()
                next_frame = capture(world)
                pending_render = time.perf_counter() - t
                outcome = Outcome(success=execution.success,
                                  lifted_bodies=list(execution.lifted_bodies),
                                  destination=execution.destination, reward=float(reward),
                                  sim_time=next_frame.stamp)
                patch_set = belief.hypotheses[decision.action.target]
                history.append(grasp_record(
                    step, decision.grasp, execution.success, percept, patch_set,
                    moved_points(percept, frame, next_frame) if execution.success else None))
            record = StepRecord(step=step, frame=frame, percept=percept, belief=belief,
                                decision=decision, outcome=outcome, history=history_before,
                                seeds=seeds, timings=step_times, sim_state=sim_state)
            record_step(record, (mcap, rerun), timings)
            _account(result, decision, outcome)
            if on_step is not None:
                on_step(record)
            reason = task.finished(decision)
            if reason:
                result.stop_reason = reason
                break
            frame = next_frame
        else:
            result.stop_reason = "step limit"
        mcap.write_summary(_summary(result))
    finally:
        mcap.close()
        if rerun is not None:
            rerun.close()
        world.close()
    return result


def _account(result: EpisodeResult, decision: Decision, outcome: Outcome) -> None:
    result.steps += 1
    result.actions.append(decision.action.label)
    result.rewards.append(outcome.reward)
    result.total_reward += outcome.reward
    if not outcome.stopped:
        if outcome.success:
            result.successes += 1
            if len(outcome.lifted_bodies) > 1:
                result.multi_lifts += 1
            if outcome.destination == "green_box":
                result.occluders_removed += 1
        else:
            result.failures += 1


def _summary(result: EpisodeResult) -> dict[str, object]:
    return {"episode": result.name, "total_reward": result.total_reward, "steps": result.steps,
            "successes": result.successes, "failures": result.failures,
            "multi_lifts": result.multi_lifts, "stop_reason": result.stop_reason,
            "rewards": result.rewards, "actions": result.actions, "timings": result.timings}

