"""Everything planning needs per hypothesis, computed once per decision (the "hypothesis table").

The POMDP steps thousands of particles per decision; everything that does not depend on the
particle -- each hypothesis's grasp, the quality of every grasp on every hypothesis, which
hypotheses block a grasp, occlusion and how much it drops when a neighbour is moved, the
probability of being fully red -- is tabulated here so that a step is array indexing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from objcomp_replay.belief.occlusion import hypothesis_occlusion
from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.attributes import p_fully_red
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.grasps import (HypothesisGeometry, blocking_points, grasp_line,
                                           top_down_grasp)
from objcomp_replay.planning.manipulation.quality import grasp_quality
from objcomp_replay.planning.manipulation.success import (SuccessParams, occlusion_factor, quality_fit,
                                                          repeats_failed_grasp)
from objcomp_replay.types import Belief, GraspRecord, Percept


@dataclass
class HypothesisTable:
    """Per-decision tables over the belief's H hypotheses (index = index in Belief.hypotheses)."""

    hypotheses: list[tuple[int, ...]]
    geometry: list[HypothesisGeometry | None]  # None for a hypothesis without points
    occlusion: np.ndarray  # (H,) occlusion now
    occlusion_drop: np.ndarray  # (H, H) [x, g]: decrease of x's occlusion when g is moved away
    p_red: np.ndarray  # (H,) P(fully red)
    quality: np.ndarray  # (H, H) [k, x]: quality of hypothesis k's grasp applied to x
    feasible: np.ndarray  # (H,) bool: opening fits the gripper and the grasp has points
    blockers: np.ndarray  # (H, H) bool [k, g]: g holds a patch in the fingers' path of grasp k
    repeat: np.ndarray  # (H,) bool: grasp k already failed with k's occlusion unchanged
    hyp_prob: np.ndarray  # (H,) marginal P(hypothesis is an object)
    membership: np.ndarray  # (C, H) bool: hypothesis h is an object of composition c
    weights: np.ndarray  # (C,) composition weights (normalised)
    success_params: SuccessParams = SuccessParams()

    @property
    def n_hypotheses(self) -> int:
        return len(self.hypotheses)

    def root_success(self) -> np.ndarray:
        """(H, H) [k, x]: P(grasp k succeeds if x is the object it acts on), in the scene now."""
        ok = self.feasible & ~self.blockers.any(axis=1) & ~self.repeat
        f = occlusion_factor(self.occlusion, self.success_params)
        return quality_fit(self.quality, self.success_params) * f[None, :] * ok[:, None]


def _patch_indicator(hypotheses: Sequence[tuple[int, ...]], n: int) -> np.ndarray:
    ind = np.zeros((len(hypotheses), n), dtype=bool)
    for h, patches in enumerate(hypotheses):
        for p in patches:
            if not 0 <= p < n:
                raise InputError(f"hypothesis {h} names patch {p}, but the percept has {n} patches")
            ind[h, p] = True
    return ind


def hypothesis_occlusions(percept: Percept, hypotheses: Sequence[tuple[int, ...]]
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Occlusion of each hypothesis and its drop when another hypothesis is moved away.

    Occlusion of a patch set is the belief module's definition (``belief.occlusion``, the one
    implementation: occluding boundary pixels towards outside the set / boundary pixels towards
    outside the set). Moving hypothesis g away frees the boundary pixels where g's patches were
    the nearer surface. Without boundary counts nothing is freed by moves.
    """
    n = percept.n_patches
    ind = _patch_indicator(hypotheses, n)
    H = len(hypotheses)
    occ = np.clip(np.array([hypothesis_occlusion(percept, tuple(h)) for h in hypotheses],
                           dtype=np.float64), 0.0, 1.0)
    bnd, occ_px = percept.boundary_pixels, percept.occluding_pixels
    if bnd is None or occ_px is None:
        return occ, np.zeros((H, H))
    bnd = np.asarray(bnd, dtype=np.float64)
    occ_px = np.asarray(occ_px, dtype=np.float64)
    if bnd.shape != (n, n + 1) or occ_px.shape != (n, n + 1):
        raise InputError(f"boundary/occluding pixel counts must be ({n}, {n + 1}), got "
                         f"{bnd.shape} and {occ_px.shape}")
    fi = ind.astype(np.float64)
    outside = np.concatenate([1.0 - fi, np.ones((H, 1))], axis=1)  # (H, n + 1)
    den = ((fi @ bnd) * outside).sum(1)
    occ_from = fi @ occ_px  # (H, n + 1): occluding pixels of the set, by neighbour
    safe = np.maximum(den, 1.0)
    drop_px = (occ_from[:, :n] * (1.0 - fi)) @ fi.T  # [x, g]: x's pixels occluded by g \ x
    drop = np.where(den[:, None] > 0, drop_px / safe[:, None], 0.0)
    np.fill_diagonal(drop, 0.0)
    return occ, drop


def _quality_matrix(geometry: Sequence[HypothesisGeometry | None], tol: float) -> np.ndarray:
    """Quality of every hypothesis's grasp on every hypothesis; pairs whose grasp segment and
    footprint boxes do not meet are 0 without calling the seven-step function."""
    H = len(geometry)
    quality = np.zeros((H, H))
    seg = np.full((H, 4), np.nan)
    box = np.full((H, 4), np.nan)
    for h, g in enumerate(geometry):
        if g is not None:
            a, b = grasp_line(g.grasp)
            seg[h] = np.r_[np.minimum(a, b) - tol, np.maximum(a, b) + tol]
            box[h] = g.bounds
    meet = ((seg[:, None, 0] <= box[None, :, 2]) & (seg[:, None, 2] >= box[None, :, 0])
            & (seg[:, None, 1] <= box[None, :, 3]) & (seg[:, None, 3] >= box[None, :, 1]))
    for k, x in zip(*np.nonzero(meet)):
        quality[k, x] = 1.0 if k == x else grasp_quality(geometry[k].grasp, geometry[x],
                                                         line_tolerance=tol)
    return quality


def hypothesis_points(percept: Percept, patches: Sequence[int]) -> np.ndarray:
    """World points (k, 3) of a patch set (``Percept.points_of``)."""
    return percept.points_of(patches)


def build_hypothesis_table(percept: Percept, belief: Belief, history: Sequence[GraspRecord] = (),
                           config: PlannerConfig = PlannerConfig()) -> HypothesisTable:
    """Tabulate grasps, qualities, blockers, occlusions and colour for a belief over a percept."""
    hyps = [tuple(int(p) for p in h) for h in belief.hypotheses]
    H, n = len(hyps), percept.n_patches
    if belief.labels.shape[1] != n:
        raise InputError(f"belief is over {belief.labels.shape[1]} patches, percept has {n}")
    gripper, success, attrs = config.gripper(), config.success(), config.attributes()
    geometry: list[HypothesisGeometry | None] = []
    for h in hyps:
        pts = hypothesis_points(percept, h)
        geometry.append(top_down_grasp(pts, h, cell=config.cell) if pts.shape[0] else None)
    occ, drop = hypothesis_occlusions(percept, hyps)
    quality = _quality_matrix(geometry, config.line_tolerance)
    # blockers: patches in a finger's path, then every hypothesis holding such a patch
    all_pts = [np.asarray(p.points, dtype=np.float64).reshape(-1, 3) for p in percept.patches]
    owner = np.concatenate([np.full(len(p), i) for i, p in enumerate(all_pts)]) if n else np.zeros(0, int)
    stacked = np.concatenate(all_pts, axis=0) if n else np.zeros((0, 3))
    ind = _patch_indicator(hyps, n)
    blockers = np.zeros((H, H), dtype=bool)
    feasible = np.zeros(H, dtype=bool)
    repeat = np.zeros(H, dtype=bool)
    for k, gk in enumerate(geometry):
        if gk is None:
            continue
        feasible[k] = gk.grasp.opening <= gripper.max_opening
        mask = blocking_points(gk.grasp, stacked, gripper)
        patches = np.zeros(n, dtype=bool)
        patches[np.unique(owner[mask])] = True
        patches[list(hyps[k])] = False
        blockers[k] = (ind & patches[None, :]).any(axis=1)
        repeat[k] = repeats_failed_grasp(gk.grasp, float(occ[k]), history, success)
    p_red_patch = np.array([p.p_red for p in percept.patches], dtype=np.float64)
    p_red = np.array([p_fully_red(p_red_patch[list(h)], float(occ[i]), attrs)
                      for i, h in enumerate(hyps)])
    C = belief.labels.shape[0]
    membership = np.zeros((C, H), dtype=bool)
    for c, members in enumerate(belief.composition_hypotheses):
        membership[c, np.asarray(members, dtype=np.int64)] = True
    w = np.asarray(belief.weights, dtype=np.float64)
    w = w / w.sum() if w.sum() > 0 else np.full(C, 1.0 / max(C, 1))
    return HypothesisTable(hypotheses=hyps, geometry=geometry, occlusion=occ, occlusion_drop=drop,
                           p_red=p_red, quality=quality, feasible=feasible, blockers=blockers,
                           repeat=repeat, hyp_prob=np.asarray(belief.hypothesis_prob, np.float64),
                           membership=membership, weights=w, success_params=success)


def same_table_beliefs(a: Belief, b: Belief) -> bool:
    """Whether ``build_hypothesis_table`` reads the same from both beliefs (with one percept,
    history and config it then builds the same table): hypotheses, compositions, weights and
    hypothesis marginals. A belief with hidden-object probabilities added to another's samples
    (hallucination) is the same here; keep this in step with what the builder reads."""
    if a is b:
        return True
    return (a.hypotheses == b.hypotheses and a.labels.shape == b.labels.shape
            and np.array_equal(a.weights, b.weights)
            and np.array_equal(a.hypothesis_prob, b.hypothesis_prob)
            and len(a.composition_hypotheses) == len(b.composition_hypotheses)
            and all(np.array_equal(x, y) for x, y in zip(a.composition_hypotheses,
                                                        b.composition_hypotheses)))
