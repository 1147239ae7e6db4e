"""Outcome sources of recorded sessions: what the robot did after each decision, from the outcomes
sidecar (``docs/sidecar.md``), or nothing (every step a decision point only).

A sidecar row of a step gives the step its Outcome, and its grasp joins the history that later
beliefs are conditioned on. The robot's own target hypothesis is not in the recording; the grasp
pose is, so the grasped patch set is the most likely composition's object under the fingers
(``grasped_patches``). Used by every import (``sources.importer``): ROS bags, PNG folders, OSD.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from objcomp_replay.bags.sidecar import MOVED_AUTO, SidecarGrasp
from objcomp_replay.episode.step import grasp_record, hypothesis_points, moved_points
from objcomp_replay.errors import InputError
from objcomp_replay.types import Belief, Decision, Frame, GraspRecord, Outcome, Percept

GRASP_PATCH_RADIUS = 0.02  # m beyond half the opening within which a grasp "is on" a patch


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
                   frame: Frame, next_frame: Frame | None) -> GraspRecord:
    """The GraspRecord of an executed grasp, in world coordinates (survives re-segmentation)."""
    target = grasped_patches(percept, belief, row, step)
    moved = None
    if row.success:
        if isinstance(row.moved, str) and row.moved == MOVED_AUTO:
            if next_frame is not None:
                pts = moved_points(percept, frame, next_frame)
                moved = pts if len(pts) else None
        elif row.moved is not None:
            moved = hypothesis_points(percept,
                                      tuple(pixel_patches(percept, np.asarray(row.moved), row)))
    grasp = row.grasp()
    grasp.hypothesis = target
    return grasp_record(step, grasp, row.success, percept, target, moved)


def sidecar_outcome(row: SidecarGrasp, stamp: float) -> Outcome:
    """The Outcome a sidecar row records (reward from the row, or the task's default)."""
    return Outcome(success=row.success, lifted_bodies=[], destination=row.destination,
                   reward=row.outcome_reward(), stopped=False, sim_time=stamp)


class SidecarOutcomes:
    """Outcomes from sidecar rows already assigned to steps (``bags.sidecar.assign_steps``)."""

    def __init__(self, by_step: Mapping[int, SidecarGrasp]) -> None:
        self.by_step = dict(by_step)

    def outcome(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision) -> tuple[Outcome | None, dict[str, float]]:
        row = self.by_step.get(step)
        return (sidecar_outcome(row, frame.stamp) if row is not None else None), {}

    def history(self, step: int, frame: Frame, percept: Percept, belief: Belief,
                decision: Decision, outcome: Outcome | None,
                next_frame: Frame | None) -> GraspRecord | None:
        row = self.by_step.get(step)
        if row is None:
            return None
        return history_record(step, row, percept, belief, frame, next_frame)


class NoOutcomes(SidecarOutcomes):
    """A session without a sidecar: every step is a decision point, nothing was executed."""

    def __init__(self) -> None:
        super().__init__({})
