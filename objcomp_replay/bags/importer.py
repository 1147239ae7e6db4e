"""A real RGB-D session (ROS bag) -> an episode MCAP like a simulated one.

Every paired frame becomes one decision step: perception, belief and the configured method's
decision run exactly as in a simulated episode (same seeds per step and stage, through
``episode.step.run_step``, the sim-free step core), so ``verify``, ``counterfactual``, ``compare`` and the
Rerun recorder work on the result. What the robot actually did comes from the optional outcomes
sidecar: a step with a sidecar row gets its Outcome, and the grasp joins the history that later
beliefs are conditioned on; a step without one has ``outcome=None`` (a decision point only).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from objcomp_replay import __version__
from objcomp_replay.bags.episodes_table import episode_row, update_episodes_table
from objcomp_replay.bags.frames import (DEFAULT_TOLERANCE_S, BagFrame, FrameTopics, iter_frames,
                                        plan_frames)
from objcomp_replay.bags.reader import BagSource
from objcomp_replay.bags.sidecar import MOVED_AUTO, SidecarGrasp, assign_steps
from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.episode.step import (grasp_record, hypothesis_points, is_real_session,
                                         moved_points, perceive_frame, real_workspace,
                                         record_step, run_step)
from objcomp_replay.errors import InputError
from objcomp_replay.methods import get as get_method
from objcomp_replay.types import (TASKS, Belief, EpisodeConfig, GraspRecord, Outcome,
                                  Percept, StepRecord)

__all__ = ["ImportOptions", "ImportResult", "import_bag", "is_real_session", "make_real_config",
           "real_workspace"]  # is_real_session/real_workspace live in episode.step (re-exported)

GRASP_PATCH_RADIUS = 0.02  # m beyond half the opening within which a grasp "is on" a patch


@dataclass(frozen=True)
class ImportOptions:
    """Everything that shapes an import besides the bag and the output path."""

    topics: FrameTopics
    tolerance_s: float = DEFAULT_TOLERANCE_S
    camera_pose: np.ndarray | None = None  # fixed T_world_camera for every frame
    outcomes: tuple[SidecarGrasp, ...] = ()
    task: str = "clearing"
    method: str = "max-utility"
    seed: int = 0
    max_frames: int | None = None
    mcmc: dict = field(default_factory=dict)  # MCMCParams fields overriding the paper's values
    planner: dict = field(default_factory=dict)  # PlannerConfig fields


@dataclass
class ImportResult:
    """What an import wrote, one row per step for the command's table."""

    out: Path
    config: EpisodeConfig
    n_frames: int
    dropped: dict[str, int]
    rows: list[dict[str, object]]
    total_reward: float = 0.0
    seconds: float = 0.0
    table: Path | None = None  # the episodes table the row went into
    damage: list[str] = field(default_factory=list)  # what of a damaged bag could not be read


def make_real_config(bag: Path, options: ImportOptions, n_frames: int, width: int,
                     height: int) -> EpisodeConfig:
    """The EpisodeConfig of an imported session: suite ``bag:<name>``, one step per frame."""
    from objcomp_replay.belief import MCMCParams
    from objcomp_replay.planning.manipulation.config import PlannerConfig

    if options.task not in TASKS:
        raise InputError(f"unknown task {options.task!r}; choose one of {', '.join(TASKS)}")
    get_method(options.method)  # InputError for a name the registry does not know
    try:
        mcmc = asdict(MCMCParams(**options.mcmc))
        planner = asdict(PlannerConfig(**options.planner))
    except TypeError as exc:
        raise InputError(f"bad MCMC or planner setting: {exc}") from None
    return EpisodeConfig(task=options.task, method=options.method, suite=f"bag:{bag.name}",
                         scene_index=0, seed=int(options.seed), max_steps=int(n_frames),
                         width=int(width), height=int(height), camera_noise=False, mcmc=mcmc,
                         planner=planner, software_version=__version__)


def grasped_patches(percept: Percept, belief: Belief, row: SidecarGrasp, step: int) -> tuple[int, ...]:
    """The patch set a recorded grasp was made for: the most likely composition's object that
    contains the patch nearest (in xy) to the grasp centre.

    The robot's own target hypothesis is not in the bag; the grasp pose is, and the object under
    the fingers by the belief's best reading is what the history model needs to re-apply it.
    """
    centre = np.asarray(row.position[:2], dtype=np.float64)
    best, best_d = -1, np.inf
    for p in percept.patches:
        if len(p.points):
            d = float(np.min(np.linalg.norm(p.points[:, :2] - centre, axis=1)))
            if d < best_d:
                best, best_d = p.index, d
    limit = 0.5 * row.opening + GRASP_PATCH_RADIUS
    if best < 0 or best_d > limit:
        raise InputError(f"{row.where}: the grasp at {np.round(row.position, 3).tolist()} "
                         f"is not on any patch seen at step {step} (nearest "
                         f"{best_d * 100:.1f} cm away; is the grasp in the world frame?)")
    comp = belief.labels[belief.most_likely()]
    return tuple(int(i) for i in np.flatnonzero(comp == comp[best]))


def pixel_patches(percept: Percept, pixels: np.ndarray, row: SidecarGrasp) -> list[int]:
    """Patches under the given (u, v) pixels (what the user marked as moved)."""
    h, w = percept.patch_labels.shape
    out = []
    for u, v in pixels:
        if not (0 <= u < w and 0 <= v < h):
            raise InputError(f"{row.where}: moved pixel ({u}, {v}) is outside the "
                             f"{w}x{h} image")
        lab = int(percept.patch_labels[v, u])
        if lab < 0:
            raise InputError(f"{row.where}: moved pixel ({u}, {v}) is on no patch")
        out.append(lab)
    return sorted(set(out))


def history_record(step: int, row: SidecarGrasp, percept: Percept, belief: Belief,
                   frame: BagFrame, next_frame: BagFrame | None) -> GraspRecord:
    """The GraspRecord of an executed grasp, in world coordinates (survives re-segmentation)."""
    target = grasped_patches(percept, belief, row, step)
    moved = None
    if row.success:
        if isinstance(row.moved, str) and row.moved == MOVED_AUTO:
            if next_frame is not None:
                pts = moved_points(percept, frame.frame, next_frame.frame)
                moved = pts if len(pts) else None
        elif row.moved is not None:
            moved = hypothesis_points(percept,
                                      tuple(pixel_patches(percept, np.asarray(row.moved), row)))
    grasp = row.grasp()
    grasp.hypothesis = target
    return grasp_record(step, grasp, row.success, percept, target, moved)


def _outcome(row: SidecarGrasp, stamp: float) -> Outcome:
    return Outcome(success=row.success, lifted_bodies=[], destination=row.destination,
                   reward=row.outcome_reward(), stopped=False, sim_time=stamp)


def _prepare(bf: BagFrame) -> BagFrame:
    """Depth as whole millimetres, as the MCAP stores it: the recorded frame is what perception saw."""
    bf.frame.depth = quantise_depth(bf.frame.depth)
    return bf


def _step_row(record: StepRecord, row: SidecarGrasp | None) -> dict[str, object]:
    """One line of the command's progress table."""
    belief = record.belief
    return {"step": record.step, "stamp": record.frame.stamp, "patches": record.percept.n_patches,
            "compositions": int(belief.labels.shape[0]),
            "p_best": float(belief.weights[belief.most_likely()]) if belief.labels.shape[0] else 0.0,
            "decision": record.decision.action.label, "value": float(record.decision.value),
            "executed": "-" if row is None else ("success" if row.success else "failure"),
            "seconds": sum(record.timings.values())}


def _summary(out: Path, bag: Path, options: ImportOptions, n_frames: int, dropped: dict[str, int],
             result: ImportResult, outcomes: dict[int, SidecarGrasp],
             timings: dict[str, float]) -> dict[str, object]:
    """The EpisodeSummary of an imported session (with where it came from)."""
    return {"episode": out.stem, "source_bag": bag.name, "topics": options.topics.roles(),
            "frames": n_frames, "dropped": dict(dropped), "total_reward": result.total_reward,
            "steps": len(result.rows), "successes": sum(1 for r in outcomes.values() if r.success),
            "failures": sum(1 for r in outcomes.values() if not r.success),
            "stop_reason": "end of recording", "actions": [r["decision"] for r in result.rows],
            "timings": timings}


def import_bag(bag: Path | str, out: Path | str, options: ImportOptions, *,
               rrd: Path | str | None = None, table: bool = True,
               progress: Callable[[dict[str, object]], None] | None = None) -> ImportResult:
    """Import one bag into an episode MCAP (and optionally a Rerun .rrd); see the module doc.

    With ``table`` the episode's row goes into ``out``'s folder's episodes table, so ``compare``
    finds it next to simulated episodes.
    """
    from recorders import McapEpisodeWriter

    bag, out = Path(bag), Path(out)
    if out.exists() and out.is_dir():
        raise InputError(f"--out {out} is a folder; give the episode file name (.mcap)")
    if out.suffix != ".mcap":
        raise InputError(f"--out must end in .mcap, got {out.name}")
    t_start = time.perf_counter()
    with BagSource(bag) as source:
        plan = plan_frames(source, options.topics, tolerance_s=options.tolerance_s,
                           max_frames=options.max_frames)
        stamps = np.array([plan.stamps["rgb"][r[0]] / 1e9 for r in plan.rows])
        outcomes = assign_steps(list(options.outcomes), stamps, tolerance_s=options.tolerance_s)
        frames = iter_frames(source, plan, camera_pose=options.camera_pose)
        first = next(frames)
        h, w = first.frame.shape
        config = make_real_config(bag, options, plan.n_frames, w, h)
        result = ImportResult(out=out, config=config, n_frames=plan.n_frames,
                              dropped=dict(plan.dropped), rows=[], damage=list(source.damage))
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".partial")
        mcap = McapEpisodeWriter(tmp, config)
        rerun = None
        if rrd is not None:
            from recorders import RerunEpisodeWriter
            rerun = RerunEpisodeWriter(Path(rrd), config)
        history: list[GraspRecord] = []
        pending: tuple[int, SidecarGrasp, Percept, Belief, BagFrame] | None = None
        stage_totals: dict[str, float] = {}
        try:
            current: BagFrame | None = _prepare(first)
            while current is not None:
                step = current.index
                nxt = next(frames, None)
                if pending is not None:
                    p_step, p_row, p_percept, p_belief, p_frame = pending
                    history.append(history_record(p_step, p_row, p_percept, p_belief, p_frame,
                                                  current))
                    pending = None
                frame = current.frame
                times: dict[str, float] = {}
                percept, times["perceive"] = perceive_frame(frame)
                out_step = run_step(config, step, percept, history)
                belief, decision, seeds = out_step.belief, out_step.decision, out_step.seeds
                times.update(out_step.timings)
                row = outcomes.get(step)
                outcome = _outcome(row, frame.stamp) if row is not None else None
                record = StepRecord(step=step, frame=frame, percept=percept, belief=belief,
                                    decision=decision, outcome=outcome, history=list(history),
                                    seeds=seeds, timings=times, sim_state=None)
                record_step(record, (mcap, rerun), stage_totals)
                if row is not None and outcome is not None:
                    result.total_reward += outcome.reward
                    pending = (step, row, percept, belief, current)  # joins the history next step
                result.rows.append(_step_row(record, row))
                if progress is not None:
                    progress(result.rows[-1])
                current = _prepare(nxt) if nxt is not None else None
            if pending is not None:  # the last frame's grasp: checked, though no step follows
                history_record(*pending, None)
            mcap.write_summary(_summary(out, bag, options, plan.n_frames, plan.dropped, result,
                                        outcomes, stage_totals))
        except BaseException:  # leave no half-written episode behind
            mcap.close()
            if rerun is not None and rrd is not None:
                rerun.close()
                Path(rrd).unlink(missing_ok=True)
            tmp.unlink(missing_ok=True)
            raise
        mcap.close()
        if rerun is not None:
            rerun.close()
        tmp.replace(out)
    result.seconds = time.perf_counter() - t_start
    if table:
        result.table = update_episodes_table(out.parent, episode_row(
            out.stem, config, reward=result.total_reward, steps=len(result.rows),
            successes=sum(1 for r in outcomes.values() if r.success),
            failures=sum(1 for r in outcomes.values() if not r.success), mcap=out,
            rrd=Path(rrd) if rrd is not None else None, timings=stage_totals))
    return result
