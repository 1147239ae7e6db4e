"""Conditioning a belief on the grasp history (paper eq. 1-2).

Patches are recomputed every frame, so the history is kept in world coordinates
(``types.GraspRecord``) and re-applied to the current hypotheses through a grasp-success model
supplied by planning. Two kinds of evidence:

* a *failed* unique grasp k multiplies a composition's weight by prod_i (1 - P_k(h_i)) over its
  hypotheses h_i: compositions in which some hypothesis would have been easy to grasp with that
  grasp become unlikely;
* a *successful* grasp with ``moved_points`` removes compositions inconsistent with what moved:
  a patch "moved" when more than ``moved_patch_share`` of its points lie within
  ``moved_point_distance`` of a moved point, and a composition is inconsistent when one of its
  hypotheses mixes moved and unmoved patches (merges the moved object with something that stayed,
  or holds only part of it together with other patches) or, unless ``allow_split_moved``, when the
  moved patches are spread over several hypotheses (splits the moved object). Once the moved
  object has left the scene no patch is "moved" and the record has no effect, as in the paper's
  figure ``fig:condition_on_grasp_success``.

Only unique grasps count: records with the same outcome whose grasp positions are within
``same_grasp_distance`` and yaws within ``same_grasp_yaw`` (mod pi) are one grasp, the earliest
kept (a failed grasp repeated unchanged carries no new information, paper section 4.3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..types import Belief, GraspRecord, Percept
from .composition import make_belief
from .occlusion import hypothesis_occlusion
from .params import HistoryParams


class GraspSuccessModel(Protocol):
    def __call__(self, record: GraspRecord, hypothesis_points: np.ndarray,
                 hypothesis_occlusion: float) -> float:
        """P(the recorded grasp, re-applied now, would have succeeded on this hypothesis)."""


def _yaw_gap(a: float, b: float) -> float:
    d = (a - b) % np.pi
    return float(min(d, np.pi - d))


def unique_grasps(history: Sequence[GraspRecord], params: HistoryParams = HistoryParams()
                  ) -> list[GraspRecord]:
    """The history with repeated grasps (same outcome, same pose within tolerance) removed."""
    kept: list[GraspRecord] = []
    for rec in history:
        pos = np.asarray(rec.grasp.position, np.float64)
        dup = any(k.success == rec.success
                  and np.linalg.norm(np.asarray(k.grasp.position, np.float64) - pos)
                  <= params.same_grasp_distance
                  and _yaw_gap(k.grasp.yaw, rec.grasp.yaw) <= params.same_grasp_yaw
                  for k in kept)
        if not dup:
            kept.append(rec)
    return kept


def moved_patches(percept: Percept, moved_points: np.ndarray,
                  params: HistoryParams = HistoryParams()) -> np.ndarray:
    """Per patch: did it move with the grasped object (majority of its points near moved points)?"""
    mp = np.asarray(moved_points, np.float64).reshape(-1, 3)
    out = np.zeros(percept.n_patches, bool)
    if len(mp) == 0:
        return out
    tree = cKDTree(mp)
    for i, patch in enumerate(percept.patches):
        pts = np.asarray(patch.points, np.float64).reshape(-1, 3)
        if len(pts) == 0:
            continue
        d, _ = tree.query(pts, k=1, distance_upper_bound=params.moved_point_distance)
        out[i] = np.mean(np.isfinite(d)) > params.moved_patch_share
    return out


def hypothesis_points(percept: Percept, hypothesis: Sequence[int]) -> np.ndarray:
    """World points (k, 3) of a patch set (``Percept.points_of``)."""
    return percept.points_of(hypothesis)


def consistent_with_move(belief: Belief, moved: np.ndarray,
                         params: HistoryParams = HistoryParams()) -> np.ndarray:
    """(C,) bool: which compositions agree with the set of moved patches."""
    ok = np.ones(len(belief.weights), bool)
    if not moved.any():
        return ok
    h_moved = np.array([moved[list(h)].sum() for h in belief.hypotheses])
    h_size = np.array([len(h) for h in belief.hypotheses])
    mixed = (h_moved > 0) & (h_moved < h_size)
    all_moved = h_moved == h_size
    for c, idx in enumerate(belief.composition_hypotheses):
        if mixed[idx].any() or (not params.allow_split_moved and all_moved[idx].sum() > 1):
            ok[c] = False
    return ok


def history_log_likelihood(belief: Belief, percept: Percept, history: Sequence[GraspRecord],
                           success_model: GraspSuccessModel | None,
                           params: HistoryParams = HistoryParams()) -> tuple[np.ndarray, dict]:
    """log P(history | composition) for every composition of ``belief``, and a summary."""
    if belief.n_patches != percept.n_patches:
        raise InputError(f"belief has {belief.n_patches} patches but the percept "
                         f"{percept.n_patches}")
    records = unique_grasps(history, params)
    failed = [r for r in records if not r.success]
    succeeded = [r for r in records if r.success and r.moved_points is not None]
    if failed and success_model is None:
        raise InputError("the history holds failed grasps but no grasp-success model was given")
    C = len(belief.weights)
    loglik = np.zeros(C)
    if failed:
        pts = [hypothesis_points(percept, h) for h in belief.hypotheses]
        occ = [hypothesis_occlusion(percept, h) for h in belief.hypotheses]
        log_fail = np.zeros(len(belief.hypotheses))
        for rec in failed:
            for k in range(len(belief.hypotheses)):
                ps = float(success_model(rec, pts[k], occ[k]))  # type: ignore[misc]
                if not np.isfinite(ps) or ps < -1e-9 or ps > 1 + 1e-9:
                    raise InputError(f"grasp-success model returned {ps}, not a probability")
                ps = min(max(ps, 0.0), 1.0)
                log_fail[k] += np.log1p(-ps) if ps < 1.0 else -np.inf
        loglik += np.array([log_fail[idx].sum() for idx in belief.composition_hypotheses])
    n_moved_records = 0
    for rec in succeeded:
        moved = moved_patches(percept, rec.moved_points, params)
        if moved.any():
            n_moved_records += 1
            loglik[~consistent_with_move(belief, moved, params)] = -np.inf
    info = {"n_records": len(history), "n_unique": len(records), "n_failed": len(failed),
            "n_success_with_moved_patches": n_moved_records,
            "n_excluded": int(np.sum(np.isneginf(loglik)))}
    return loglik, info


def condition_on_history(belief: Belief, percept: Percept, history: Sequence[GraspRecord],
                         success_model: GraspSuccessModel | None = None,
                         params: HistoryParams = HistoryParams()) -> Belief:
    """Reweight compositions by the history; all-zero weights -> ``degenerate=True``, prior kept."""
    stats = dict(belief.stats)
    if len(history) == 0:
        stats["history"] = {"n_records": 0, "n_unique": 0, "n_failed": 0,
                            "n_success_with_moved_patches": 0, "n_excluded": 0}
        return replace(belief, stats=stats)
    loglik, info = history_log_likelihood(belief, percept, history, success_model, params)
    with np.errstate(divide="ignore"):
        logw = np.log(belief.weights) + loglik
    degenerate = not np.isfinite(logw).any()
    if degenerate:
        weights = belief.weights.copy()
    else:
        top = logw[np.isfinite(logw)].max()
        weights = np.exp(logw - top)
        weights /= weights.sum()
    info["degenerate"] = bool(degenerate)
    stats["history"] = info
    return make_belief(belief.labels, weights, stats=stats, seed=belief.seed,
                       degenerate=degenerate)
