"""The sim-free step core: what every path through one decision step shares.

The one step loop (``episode.loop``, behind ``simulate`` and every import) and every replay
(``replay.verify``, ``replay.counterfactual``) call these functions, so a recorded step
re-runs exactly what the episode ran. Nothing here imports the simulator: verifying or
importing a real session never loads pybullet (``tests/test_import_layers.py`` checks it).

Stages below this module: ``belief`` and ``planning``. Stages above: ``episode.loop`` (fed by
``objcomp_replay.sources``), ``replay``. See docs/architecture.md.
"""

from __future__ import annotations

import time
from pathlib import Path
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from objcomp_replay.belief import MCMCParams, estimate_belief
from objcomp_replay.belief.occlusion import hypothesis_occlusion
from objcomp_replay.methods import SharedTables, SolverReplay, decide
from objcomp_replay.methods import get as get_method
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.success import HistorySuccessModel, SuccessParams
from objcomp_replay.seeding import stage_seed
from objcomp_replay.types import (Belief, Decision, EpisodeConfig, Frame, Grasp, GraspRecord,
                                  Percept, StepRecord, Workspace)

MOVED_DEPTH_CHANGE_M = 0.01  # a pixel "moved" when its depth changed by more than this
MOVED_PATCH_SHARE = 0.5  # a patch moved when more than this share of its pixels moved
WORKSPACE_MARGIN = 0.05  # m grown around the objects (and the table extent) for the workspace
WORKSPACE_MIN_Z = 0.3  # m: the workspace is at least this high above the table
STEP_STAGES = ("belief", "decide")  # the stages whose seeds derive from (episode seed, step)


@dataclass(frozen=True)
class StepOutput:
    """The belief and decision of one step with the seeds they drew and their wall times (s)."""

    belief: Belief
    decision: Decision
    seeds: dict[str, int]
    timings: dict[str, float]


class StepWriter(Protocol):
    """A recorder of steps (``recorders.McapEpisodeWriter``, ``recorders.RerunEpisodeWriter``)."""

    def write_step(self, record: StepRecord) -> None: ...


def perceive_frame(frame: Frame, config: EpisodeConfig | None = None,
                   pair_model: Path | None = None) -> tuple[Percept, float]:
    """Perception of a recorded or rendered frame (with the episode's pair model, when
    ``config`` chose one; ``pair_model``: where that file is on this machine) and its wall time
    (s); a frame carrying external instance masks gets its patches from them
    (``perception.segmenters``)."""
    from objcomp_replay.episode.pair_model_choice import perception_config
    from objcomp_replay.perception import perceive  # heavy; loaded when a step runs

    settings = perception_config(config, pair_model)
    t = time.perf_counter()
    percept = perceive(frame.rgb, frame.depth, frame.K, frame.T_world_camera, settings,
                       masks=frame.masks)
    return percept, time.perf_counter() - t


def record_step(record: StepRecord, writers: Sequence[StepWriter | None],
                totals: dict[str, float]) -> None:
    """Write one step to every recorder, time it as the step's ``record`` stage and add the
    step's stage times to ``totals`` (stage -> seconds over the episode)."""
    t = time.perf_counter()
    for writer in writers:
        if writer is not None:
            writer.write_step(record)
    record.timings["record"] = time.perf_counter() - t
    for stage, seconds in record.timings.items():
        totals[stage] = totals.get(stage, 0.0) + seconds


def moved_points(percept: Percept, before: Frame, after: Frame) -> np.ndarray:
    """World points (k, 3) of the patches whose depth changed between two frames.

    Observed from the images rather than read from the simulator's ground truth, so the same rule
    serves real recordings: a pixel moved when its depth changed by more than
    MOVED_DEPTH_CHANGE_M, a patch when more than MOVED_PATCH_SHARE of its pixels moved.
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
    """World points (k, 3) of a patch set (``Percept.points_of``)."""
    return percept.points_of(patch_set)


def grasp_record(step: int, grasp: Grasp, success: bool, percept: Percept,
                 patch_set: tuple[int, ...], moved: np.ndarray | None) -> GraspRecord:
    """The history entry of an executed grasp, in world coordinates (survives re-segmentation).

    ``patch_set`` is the hypothesis the grasp was made for; ``moved`` the (k, 3) world points
    seen to move (None on failure or when unknown).
    """
    return GraspRecord(step=step, grasp=grasp, success=success,
                       target_points=hypothesis_points(percept, patch_set),
                       occlusion=float(hypothesis_occlusion(percept, patch_set)),
                       moved_points=moved)


#: suite prefixes of imported real sessions: a ROS bag, a PNG folder (``import-frames``), OSD
#: frames, a plugin frame source (``objcomp_replay.sources`` entry points)
REAL_SUITE_PREFIXES = ("bag:", "frames:", "osd:", "source:")


def is_real_session(config: EpisodeConfig) -> bool:
    """True for an imported real session (its suite is ``bag:``, ``frames:`` or ``osd:<name>``,
    or ``source:<source>:<name>`` of a plugin frame source)."""
    return str(config.suite).startswith(REAL_SUITE_PREFIXES)


def real_workspace(percept: Percept) -> Workspace:
    """The workspace of a real frame: the box around the table perception found, grown to hold
    every patch above it with a margin, at least WORKSPACE_MIN_Z high.

    A real bag has no designed workspace; hallucination needs one (hidden volume ends at its
    boundary), and taking it from the data keeps it reproducible from the recorded frame alone.
    """
    base = getattr(percept, "workspace", None)
    pts = [p.points for p in percept.patches if len(p.points)]
    if not pts:
        return base or Workspace()
    allp = np.concatenate(pts, axis=0)
    lo = allp[:, :2].min(axis=0) - WORKSPACE_MARGIN
    hi = allp[:, :2].max(axis=0) + WORKSPACE_MARGIN
    z_max = max(WORKSPACE_MIN_Z, float(allp[:, 2].max()) + WORKSPACE_MARGIN)
    if base is not None:
        lo = np.minimum(lo, [base.x_min, base.y_min])
        hi = np.maximum(hi, [base.x_max, base.y_max])
        z_max = max(z_max, base.z_max)
    return Workspace(x_min=float(lo[0]), x_max=float(hi[0]), y_min=float(lo[1]),
                     y_max=float(hi[1]), z_max=float(z_max))


def step_workspace(config: EpisodeConfig, percept: Percept) -> Workspace:
    """The workspace hallucination uses at a step (nothing else reads it).

    Simulated episodes use the sim's box (``Workspace()``, the world's default); a session
    imported from a bag has no designed workspace, so it is rebuilt from the step's own percept,
    which the recording holds: the live loop, the importer and every replay therefore agree
    without recording it separately.
    """
    return real_workspace(percept) if is_real_session(config) else Workspace()


def mcmc_params(config: EpisodeConfig) -> MCMCParams:
    """The episode's MCMC settings (the paper's when the config records none)."""
    return MCMCParams(**config.mcmc) if config.mcmc else MCMCParams()


def planner_config(config: EpisodeConfig) -> PlannerConfig:
    """The episode's planner settings (a field the config does not record -- a recording made
    before it existed -- takes the value it was planned with, ``PlannerConfig.from_record``)."""
    return PlannerConfig.from_record(config.planner or {})


def step_seeds(config: EpisodeConfig, step: int) -> dict[str, int]:
    """Seeds of the belief and decision stages, derived from (episode seed, step, stage)."""
    return {s: stage_seed(config.seed, step, s) for s in STEP_STAGES}


def believe_and_decide(config: EpisodeConfig, step: int, percept: Percept,
                       history: list[GraspRecord], workspace: Workspace | None = None,
                       solver_replay: SolverReplay | None = None,
                       ) -> tuple[Belief, Decision, dict[str, int], dict[str, float]]:
    """The belief and decision stages of one step, from recorded inputs and derived seeds.

    Returns (belief, decision, seeds, timings). ``workspace`` defaults to
    ``step_workspace(config, percept)``. ``solver_replay``: a replay of a plan made on a time
    budget passes ``SolverReplay.from_info(decision.info)`` (the recorded passes, their share of
    particles and value repeats), so the solver re-runs exactly those passes.
    """
    out = run_step(config, step, percept, history, workspace, solver_replay)
    return out.belief, out.decision, out.seeds, out.timings


def estimate_step_belief(percept: Percept, history: list[GraspRecord], *, hallucinate: bool,
                         workspace: Workspace, params: MCMCParams, seed: int,
                         success: SuccessParams = SuccessParams()) -> Belief:
    """The belief stage: compositions sampled from the percept, reweighted by the grasp history
    with the history success model (``success``: the episode's own success model,
    ``planner_config(config).success()``), hidden objects hallucinated when asked."""
    return estimate_belief(percept, history, success_model=HistorySuccessModel(success),
                           hallucinate=hallucinate, workspace=workspace, params=params, seed=seed)


def decide_step(method: str, belief: Belief, percept: Percept, history: list[GraspRecord],
                config: EpisodeConfig, seed: int, solver_replay: SolverReplay | None = None,
                shared: SharedTables | None = None) -> Decision:
    """The decision stage: ``method`` on ``belief`` with the episode's task and planner settings
    (the live loop decides with ``config.method``; a counterfactual with any method, sharing
    the step's tables between methods through ``shared``)."""
    return decide(method, belief, percept, history, config.task, config=planner_config(config),
                  seed=seed, solver_replay=solver_replay, shared=shared)


def run_step(config: EpisodeConfig, step: int, percept: Percept, history: list[GraspRecord],
             workspace: Workspace | None = None,
             solver_replay: SolverReplay | None = None) -> StepOutput:
    """``believe_and_decide`` as one frozen record."""
    if workspace is None:
        workspace = step_workspace(config, percept)
    seeds = step_seeds(config, step)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    belief = estimate_step_belief(percept, history,
                                  hallucinate=get_method(config.method).hallucinates,
                                  workspace=workspace, params=mcmc_params(config),
                                  seed=seeds["belief"], success=planner_config(config).success())
    timings["belief"] = time.perf_counter() - t
    t = time.perf_counter()
    decision = decide_step(config.method, belief, percept, history, config, seeds["decide"],
                           solver_replay)
    timings["decide"] = time.perf_counter() - t
    return StepOutput(belief=belief, decision=decision, seeds=seeds, timings=timings)
