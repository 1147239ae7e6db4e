"""Scoring a belief against ground-truth object labels of a real frame.

The paper's thesis is that a *distribution* over compositions is better than acting on one best
segmentation. On labelled real frames this can be measured directly: give every patch the
ground-truth object covering most of its pixels, then ask how much probability the belief puts
on exactly that composition, and how well its pairwise same-object marginals predict which patch
pairs truly belong together (Brier score) -- and the same for the single most likely composition
treated as a certain answer.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from objcomp_replay.belief.labelling import canonical_labels
from objcomp_replay.errors import InputError
from objcomp_replay.perception.metrics import PatchTruth
from objcomp_replay.perception.metrics import patch_truth as metrics_patch_truth
from objcomp_replay.types import Belief

UNLABELLED = 0  # label value of pixels with no ground truth (OSD label_obj, the bags' label topic)


@dataclass(frozen=True)
class BeliefScore:
    """How one belief fares against the truth of one frame (on the evaluated patches)."""

    n_patches: int  # patches of the percept
    n_evaluated: int  # patches with a labelled majority object
    n_objects: int  # distinct ground-truth objects among the evaluated patches
    n_pairs: int  # evaluated patch pairs (Brier denominator)
    n_compositions: int  # distinct compositions in the belief
    true_mass: float  # belief probability of the true composition of the evaluated patches
    brier: float  # mean (same_object marginal - truth)^2 over evaluated pairs
    ml_correct: bool  # the most likely composition is the true one (its "mass": 1 or 0)
    ml_weight: float  # the belief's own probability of its most likely composition
    ml_brier: float  # Brier score of the most likely composition's 0/1 same-object matrix
    mean_purity: float  # pixel-weighted agreement of patches with their majority object
    n_groups: int = 0  # candidate-graph groups holding evaluated patches (when groups are given)
    group_true_mass: float = float("nan")  # mean over groups: mass on the group's true composition
    group_ml_correct: float = float("nan")  # share of groups the most likely composition gets right

    def as_dict(self) -> dict[str, float | int | bool]:
        return asdict(self)


def patch_truth(patch_labels: np.ndarray, gt_labels: np.ndarray, n_patches: int) -> PatchTruth:
    """Majority ground-truth label per patch; patches whose majority is unlabelled are excluded
    (``perception.metrics.patch_truth`` with unlabelled pixels voting)."""
    patch_labels = np.asarray(patch_labels)
    gt = np.asarray(gt_labels)
    if patch_labels.shape != gt.shape:
        raise InputError(f"patch labels {patch_labels.shape} and ground truth {gt.shape} differ")
    if gt.size and gt.min() < 0:
        raise InputError("ground-truth labels must be >= 0 (0 = unlabelled)")
    return metrics_patch_truth(patch_labels, gt, n_patches, UNLABELLED, unlabelled_votes=True)


def canonical(labels: np.ndarray) -> np.ndarray:
    """Relabel each row in order of first appearance (``belief.labelling.canonical_labels``)."""
    return canonical_labels(labels)


def same_object_matrix(labels: np.ndarray) -> np.ndarray:
    """(n, n) 0/1 matrix of one labelling: 1 where two patches share a label."""
    labels = np.asarray(labels)
    return (labels[:, None] == labels[None, :]).astype(np.float64)


def _matches(belief: Belief, idx: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(C,) bool: which compositions read exactly the target partition on patches ``idx``."""
    restricted = canonical(belief.labels[:, idx])
    return np.all(restricted == canonical(target)[0][None, :], axis=1)


def group_scores(belief: Belief, truth: PatchTruth, groups: np.ndarray,
                 ) -> tuple[int, float, float]:
    """(groups, mean mass on each group's true composition, share of groups ML gets right).

    Compositions factor over the groups of the candidate graph, so a frame's joint mass is a
    product of per-group masses and vanishes with many groups; the per-group figure shows where
    the belief is right and how sure it is.
    """
    idx = truth.evaluated
    if belief.labels.shape[0] == 0 or idx.size == 0:
        return 0, float("nan"), float("nan")
    weights = np.asarray(belief.weights, dtype=np.float64)
    ml = belief.most_likely()
    masses, correct = [], []
    for g in np.unique(groups[idx]):
        members = idx[groups[idx] == g]
        match = _matches(belief, members, truth.object_of[members])
        masses.append(float(weights[match].sum()))
        correct.append(bool(match[ml]))
    return len(masses), float(np.mean(masses)), float(np.mean(correct))


def evaluated_pairs(belief: Belief, truth: PatchTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(belief marginal, most likely composition's 0/1, truth 0/1) for every evaluated pair."""
    idx = truth.evaluated
    iu = np.triu_indices(idx.size, k=1)
    true_pairs = same_object_matrix(truth.object_of[idx])[iu]
    if belief.labels.shape[0] == 0:
        return np.zeros(true_pairs.shape), np.zeros(true_pairs.shape), true_pairs
    marg = np.asarray(belief.same_object, dtype=np.float64)[np.ix_(idx, idx)][iu]
    ml_pairs = same_object_matrix(belief.labels[belief.most_likely(), idx])[iu]
    return marg, ml_pairs, true_pairs


def reliability(pred: np.ndarray, truth: np.ndarray, n_bins: int = 10,
                ) -> tuple[list[dict[str, float]], float]:
    """Reliability table (per probability bin: count, mean prediction, observed frequency) and the
    expected calibration error (count-weighted mean |prediction - frequency|)."""
    pred = np.asarray(pred, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if pred.size == 0:
        return [], float("nan")
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    which = np.clip(np.digitize(pred, edges[1:-1]), 0, n_bins - 1)
    rows, ece = [], 0.0
    for b in range(n_bins):
        sel = which == b
        if not sel.any():
            continue
        mp, fr = float(pred[sel].mean()), float(truth[sel].mean())
        rows.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": int(sel.sum()),
                     "mean_pred": mp, "freq": fr})
        ece += sel.sum() * abs(mp - fr)
    return rows, float(ece / pred.size)


def score_belief(belief: Belief, truth: PatchTruth, patch_pixels: np.ndarray | None = None,
                 groups: np.ndarray | None = None) -> BeliefScore:
    """Score one belief on the evaluated patches of ``truth``.

    ``patch_pixels`` (n,) weights the purity summary by patch size; it does not enter the scores,
    which treat every evaluated patch pair alike. ``groups`` (n,) adds the per-group figures.
    """
    n = belief.n_patches
    if truth.object_of.shape != (n,):
        raise InputError(f"truth covers {truth.object_of.shape[0]} patches, belief {n}")
    idx = truth.evaluated
    t = truth.object_of[idx]
    m = idx.size
    iu = np.triu_indices(m, k=1)
    true_pairs = same_object_matrix(t)[iu]
    weights = np.asarray(belief.weights, dtype=np.float64)
    if belief.labels.shape[0] == 0 or m == 0:
        true_mass, ml_correct, ml_weight = (1.0 if m == 0 else 0.0), m == 0, 0.0
        marg = np.zeros(true_pairs.shape)
        ml_pairs = np.zeros(true_pairs.shape)
    else:
        match = _matches(belief, idx, t)
        true_mass = float(weights[match].sum())
        ml = belief.most_likely()
        ml_correct = bool(match[ml])
        ml_weight = float(weights[ml])
        marg = np.asarray(belief.same_object, dtype=np.float64)[np.ix_(idx, idx)][iu]
        ml_pairs = same_object_matrix(belief.labels[ml, idx])[iu]
    n_pairs = int(true_pairs.size)
    brier = float(np.mean((marg - true_pairs) ** 2)) if n_pairs else float("nan")
    ml_brier = float(np.mean((ml_pairs - true_pairs) ** 2)) if n_pairs else float("nan")
    sizes = (np.ones(n) if patch_pixels is None else np.asarray(patch_pixels, np.float64))[idx]
    purity = float(np.sum(truth.purity[idx] * sizes) / sizes.sum()) if m else float("nan")
    n_groups, g_mass, g_ml = (group_scores(belief, truth, np.asarray(groups)) if groups is not None
                              else (0, float("nan"), float("nan")))
    return BeliefScore(n_patches=n, n_evaluated=int(m), n_objects=int(np.unique(t).size),
                       n_pairs=n_pairs, n_compositions=int(belief.labels.shape[0]),
                       true_mass=true_mass, brier=brier, ml_correct=ml_correct,
                       ml_weight=ml_weight, ml_brier=ml_brier, mean_purity=purity,
                       n_groups=n_groups, group_true_mass=g_mass, group_ml_correct=g_ml)
