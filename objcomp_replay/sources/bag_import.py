"""A real RGB-D session (ROS bag) -> an episode MCAP like a simulated one.

The bag's planned frames (``sources.rosbag``) and the outcomes sidecar's rows
(``sources.outcomes``) feed the one step loop through ``sources.importer.import_episode``, the
import every source shares: every paired frame becomes one decision step, a step with a sidecar
row gets its Outcome and its grasp joins the history later beliefs are conditioned on, a step
without one has ``outcome=None`` (a decision point only). This module holds what is particular
to bags: the options (topics, pairing tolerance) and the episode config (suite ``bag:<name>``).
Reading the bag itself (topics, pairing, the sidecar) is ``objcomp_replay.bags``, a layer below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from objcomp_replay.bags.frames import DEFAULT_TOLERANCE_S, FrameTopics, plan_frames
from objcomp_replay.bags.reader import BagSource
from objcomp_replay.bags.sidecar import SidecarGrasp, assign_steps
from objcomp_replay.sources.importer import ImportResult, check_out, import_episode, real_config
from objcomp_replay.sources.outcomes import SidecarOutcomes
from objcomp_replay.sources.rosbag import bag_frames
from objcomp_replay.types import EpisodeConfig

__all__ = ["ImportOptions", "ImportResult", "import_bag", "make_real_config"]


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
    masks: Path | None = None  # folder of instance label PNGs, one per paired frame (name order)
    mcmc: dict = field(default_factory=dict)  # MCMCParams fields overriding the paper's values
    planner: dict = field(default_factory=dict)  # PlannerConfig fields
    pair_model: Path | None = None  # --pair-model: scores every frame's patches (recorded)


def make_real_config(bag: Path, options: ImportOptions, n_frames: int, width: int,
                     height: int, has_pose: bool | None = None) -> EpisodeConfig:
    """The EpisodeConfig of an imported session: suite ``bag:<name>``, one step per frame.

    Frames the real-frame pair model scores (``has_pose`` False, or None and no pose given) get
    the belief's real-frame pair log-odds scale unless ``options.mcmc`` sets one
    (``belief.params.real_frame_mcmc``); the config records it, so a replay never depends on
    the current default.
    """
    from objcomp_replay.belief.params import real_frame_mcmc

    posed = (options.camera_pose is not None or bool(options.topics.pose)) if has_pose is None \
        else has_pose
    return real_config(f"bag:{bag.name}", task=options.task, method=options.method,
                       seed=options.seed, n_frames=n_frames, width=width, height=height,
                       mcmc=real_frame_mcmc(options.mcmc, posed, options.pair_model),
                       planner=options.planner, pair_model=options.pair_model)


def import_bag(bag: Path | str, out: Path | str, options: ImportOptions, *,
               rrd: Path | str | None = None, table: bool = True,
               progress: Callable[[dict[str, object]], None] | None = None) -> ImportResult:
    """Import one bag into an episode MCAP (and optionally a Rerun .rrd); see the module doc.

    With ``table`` the episode's row goes into ``out``'s folder's episodes table, so ``compare``
    finds it next to simulated episodes.
    """
    bag, out = Path(bag), Path(out)
    check_out(out)
    with BagSource(bag) as source:
        plan = plan_frames(source, options.topics, tolerance_s=options.tolerance_s,
                           max_frames=options.max_frames)
        frames = bag_frames(source, plan, camera_pose=options.camera_pose, masks=options.masks)
        outcomes = assign_steps(list(options.outcomes), frames.stamps(),
                                tolerance_s=options.tolerance_s)
        h, w = frames.shape
        config = make_real_config(bag, options, plan.n_frames, w, h)
        return import_episode(frames, SidecarOutcomes(outcomes), config, out,
                              n_frames=plan.n_frames,
                              source={"source_bag": bag.name, "topics": options.topics.roles(),
                                      **({"masks_folder": options.masks.name}
                                         if options.masks is not None else {})},
                              dropped=plan.dropped, damage=source.damage, rrd=rrd, table=table,
                              progress=progress)
