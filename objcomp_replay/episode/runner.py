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

import numpy as np

from objcomp_replay import __version__
from objcomp_replay.belief import MCMCParams, estimate_belief
from objcomp_replay.belief.occlusion import hypothesis_occlusion
from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.errors import InputError
from objcomp_replay.perception import perceive
from objcomp_replay.planning.policies import PlannerConfig, decide
from objcomp_replay.planning.success import HistorySuccessModel
from objcomp_replay.seeding import stage_seed
from objcomp_replay.sim import CameraConfig, SimWorld, load_scene, task_reward
from objcomp_replay.types import (METHODS, TASKS, Belief, Decision, EpisodeConfig, Frame,
                                  GraspRecord, Outcome, Percept, StepRecord, Workspace)

DEFAULT_MAX_STEPS = {"clearing": 6, "search": 8}
#: the held-out evaluation suites (clearing-v1/search-v1 trained the shipped pair model)
DEFAULT_SUITE = {"clearing": "clearing-v2", "search": "search-v2"}
OBSERVABLY_EMPTY = "table observably empty"
MOVED_DEPTH_CHANGE_M = 0.01  # a pixel "moved" when its depth changed by more than this
MOVED_PATCH_SHARE = 0.5  # a patch moved when more than this share of its pixels moved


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


def moved_points(percept: Percept, before: Frame, after: Frame) -> np.ndarray:
    """World points of the patches whose depth changed between two frames: what the robot saw move.

    Observed from the images rather than read from the simulator's ground truth, so the same rule
    serves real recordings.
    """
    valid = (before.depth > 0) | (after.depth > 0)
    changed = valid & (np.abs(after.depth - before.depth) > MOVED_DEPTH_CHANGE_M)
    labels = percept.patch_labels
    n = percept.n_patches
    if n == 0:
        return np.zeros((0, 3))
    inside = labels >= 0
    total = np.bincount(labels[inside], minlength=n)
    moved = np.bincount(labels[inside & changed], minlength=n)
    share = moved / np.maximum(total, 1)
    chosen = [percept.patches[i].points for i in range(n) if share[i] > MOVED_PATCH_SHARE]
    return np.concatenate(chosen, axis=0) if chosen else np.zeros((0, 3))


def hypothesis_points(percept: Percept, patch_set: tuple[int, ...]) -> np.ndarray:
    return np.concatenate([percept.patches[i].points for i in patch_set], axis=0)


def _mcmc_params(config: EpisodeConfig) -> MCMCParams:
    return MCMCParams(**config.mcmc) if config.mcmc else MCMCParams()


def _planner_config(config: EpisodeConfig) -> PlannerConfig:
    return PlannerConfig(**config.planner) if config.planner else PlannerConfig()


def step_workspace(config: EpisodeConfig, percept: Percept) -> Workspace:
    """The workspace hallucination uses at a step (nothing else reads it).

    Simulated episodes use the sim's box; a session imported from a bag has no designed
    workspace, so it is rebuilt from the step's own percept, which the recording holds: the live
    loop, the importer and every replay therefore agree without recording it separately.
    """
    from objcomp_replay.bags.importer import is_real_session, real_workspace

    return real_workspace(percept) if is_real_session(config) else Workspace()


def believe_and_decide(config: EpisodeConfig, step: int, percept: Percept,
                       history: list[GraspRecord], workspace: Workspace | None = None,
                       ) -> tuple[Belief, Decision, dict[str, int], dict[str, float]]:
    """The belief and decision stages of one step, from recorded inputs and derived seeds.

    Shared by the live loop, the bag importer and the replay, so `verify` re-runs exactly what
    the episode ran. ``workspace`` defaults to ``step_workspace(config, percept)``.
    """
    if workspace is None:
        workspace = step_workspace(config, percept)
    seeds = {"belief": stage_seed(config.seed, step, "belief"),
             "decide": stage_seed(config.seed, step, "decide")}
    timings: dict[str, float] = {}
    t = time.perf_counter()
    belief = estimate_belief(percept, history, success_model=HistorySuccessModel(),
                             hallucinate=config.method == "pomdp-hallucination",
                             workspace=workspace, params=_mcmc_params(config),
                             seed=seeds["belief"])
    timings["belief"] = time.perf_counter() - t
    t = time.perf_counter()
    decision = decide(config.method, belief, percept, history, config.task,
                      config=_planner_config(config), seed=seeds["decide"])
    timings["decide"] = time.perf_counter() - t
    return belief, decision, seeds, timings


def _stop_outcome(sim_time: float) -> Outcome:
    return Outcome(success=False, lifted_bodies=[], destination="", reward=0.0, stopped=True,
                   sim_time=sim_time)


def run_episode(config: EpisodeConfig, out_dir: Path, *, rrd: bool = True,
                on_step: Callable[[StepRecord], None] | None = None,
                start_step: int = 0, start_state: np.ndarray | None = None,
                start_history: list[GraspRecord] | None = None,
                name: str | None = None) -> EpisodeResult:
    """Run one episode in a fresh simulated world and record it to ``out_dir``.

    Ends when the method stops, when a frame shows no patches (the table is observably empty),
    or at ``config.max_steps`` (see ``_finished``). A branch (counterfactual rollout) starts at
    ``start_step`` from a recorded physical state ``start_state`` (``SimWorld.snapshot()``) and grasp history; since
    every seed derives from (episode seed, step, stage), a branch with the recorded method
    continues exactly as the recording did.
    """
    from recorders import McapEpisodeWriter, RerunEpisodeWriter  # heavy imports, loop only

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or episode_name(config)
    result = EpisodeResult(name=name, config=config, mcap_path=out_dir / f"{name}.mcap",
                           rrd_path=(out_dir / f"{name}.rrd") if rrd else None)
    timings = result.timings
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
    mcap = McapEpisodeWriter(result.mcap_path, config)
    rerun = RerunEpisodeWriter(result.rrd_path, config) if result.rrd_path else None
    try:
        t = time.perf_counter()
        frame = capture(world)
        pending_render = time.perf_counter() - t
        for step in range(start_step, config.max_steps):
            step_times: dict[str, float] = {"render": pending_render}
            sim_state = world.snapshot()
            t = time.perf_counter()
            percept = perceive(frame.rgb, frame.depth, frame.K, frame.T_world_camera)
            step_times["perceive"] = time.perf_counter() - t
            if percept.n_patches == 0:  # nothing left to see: ends before a decision is made
                result.stop_reason = OBSERVABLY_EMPTY
                break
            belief, decision, seeds, stage_times = believe_and_decide(
                config, step, percept, history, world.workspace)
            step_times.update(stage_times)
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
                reward = task_reward(config.task, execution, world)
                step_times["execute"] = time.perf_counter() - t
                t = time.perf_counter()
                next_frame = capture(world)
                pending_render = time.perf_counter() - t
                outcome = Outcome(success=execution.success,
                                  lifted_bodies=list(execution.lifted_bodies),
                                  destination=execution.destination, reward=float(reward),
                                  sim_time=next_frame.stamp)
                patch_set = belief.hypotheses[decision.action.target]
                history.append(GraspRecord(
                    step=step, grasp=decision.grasp, success=execution.success,
                    target_points=hypothesis_points(percept, patch_set),
                    occlusion=hypothesis_occlusion(percept, patch_set),
                    moved_points=(moved_points(percept, frame, next_frame)
                                  if execution.success else None)))
            record = StepRecord(step=step, frame=frame, percept=percept, belief=belief,
                                decision=decision, outcome=outcome, history=history_before,
                                seeds=seeds, timings=step_times, sim_state=sim_state)
            t = time.perf_counter()
            mcap.write_step(record)
            if rerun is not None:
                rerun.write_step(record)
            step_times["record"] = time.perf_counter() - t
            for stage, seconds in step_times.items():
                add(stage, seconds)
            _account(result, decision, outcome)
            if on_step is not None:
                on_step(record)
            reason = _finished(decision)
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


def _finished(decision: Decision) -> str:
    """Why the episode ends after this step's decision, or '' to go on.

    Only what the robot knows may end an episode: the method's own stop. The other two ends are
    the step cap (the loop's bound) and a table observably empty (no patches in the next frame,
    checked before the next decision). Hidden truth (which objects remain, whether a fully red one
    is among them) never does: the paper's robot could not know it, and stopping on it would hide
    the mistakes a method makes next.
    """
    if decision.stop:
        return "method stopped"
    return ""


def _summary(result: EpisodeResult) -> dict[str, object]:
    return {"episode": result.name, "total_reward": result.total_reward, "steps": result.steps,
            "successes": result.successes, "failures": result.failures,
            "multi_lifts": result.multi_lifts, "stop_reason": result.stop_reason,
            "rewards": result.rewards, "actions": result.actions, "timings": result.timings}

