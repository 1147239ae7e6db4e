"""Quality measures of a segmentation and a pair model against ground truth.

Ground truth comes as an object-id image (sim: ``gt_body``, OSD: ``label_obj``); pixels with an id
at or below ``ignore_at_or_below`` carry no truth (sim -1 background, OSD 0 invalid). A patch's
true object is its majority id; a pair is "same object" when the majority ids agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PatchTruth:
    """Majority ground-truth object of every patch and the share of the patch's pixels it holds
    (the one implementation: pair-model training and evaluation, and belief scoring on labelled
    real frames, ``bags.ground_truth``).

    ``object_of``, ``purity`` and ``evaluated`` are the names the belief scoring reads.
    """

    majority: np.ndarray  # (n,) int64 majority object, -1 when the patch has none (excluded)
    share: np.ndarray  # (n,) float64 share of the counted pixels carrying that object

    @property
    def object_of(self) -> np.ndarray:
        return self.majority

    @property
    def purity(self) -> np.ndarray:
        return self.share

    @property
    def evaluated(self) -> np.ndarray:
        """Indices of the patches with a majority object."""
        return np.flatnonzero(self.majority >= 0)


def patch_truth(labels: np.ndarray, gt: np.ndarray, n: int, ignore_at_or_below: int, *,
                unlabelled_votes: bool = False) -> PatchTruth:
    """Majority ground-truth object of each of ``n`` patches (one sparse count, no loops over pixels).

    Pixels with an id at or below ``ignore_at_or_below`` carry no truth. By default they are left
    out, so a patch's majority is taken among its labelled pixels (pair-model training and
    evaluation). With ``unlabelled_votes`` they count as one more "object": a patch mostly
    outside the labelled objects then has no majority and is excluded, and ``share`` is over all
    its pixels (the stricter rule for scoring beliefs on real frames).
    """
    m = labels >= 0
    if not unlabelled_votes:
        m = m & (gt > ignore_at_or_below)
    if n == 0 or not m.any():
        return PatchTruth(np.full(n, -1, np.int64), np.zeros(n))
    lab = labels[m].astype(np.int64)
    ids, obj = np.unique(gt[m].astype(np.int64), return_inverse=True)
    counts = np.zeros((n, len(ids)), np.int64)
    np.add.at(counts, (lab, obj), 1)
    tot = counts.sum(axis=1)
    best = counts.argmax(axis=1)
    share = np.where(tot > 0, counts.max(axis=1) / np.maximum(tot, 1), 0.0)
    has = (tot > 0) & (ids[best] > ignore_at_or_below)
    return PatchTruth(np.where(has, ids[best], -1).astype(np.int64), share.astype(np.float64))


def segmentation_quality(truth: PatchTruth, purity_share: float = 0.95) -> dict[str, float]:
    """Purity (patches with >= 95% one object) and under-segmentation (patches spanning two)."""
    has = truth.majority >= 0
    if not has.any():
        return {"n_patches": int(len(truth.share)), "purity": float("nan"),
                "under_segmentation": float("nan")}
    share = truth.share[has]
    return {"n_patches": int(len(truth.share)), "purity": float((share >= purity_share).mean()),
            "under_segmentation": float((share < purity_share).mean())}


def pair_labels(pairs: np.ndarray, truth: PatchTruth) -> tuple[np.ndarray, np.ndarray]:
    """(y, usable): y = both patches' majority objects agree; usable = both have one."""
    a, b = truth.majority[pairs[:, 0]], truth.majority[pairs[:, 1]]
    return (a == b) & (a >= 0), (a >= 0) & (b >= 0)


def expected_calibration_error(y: np.ndarray, p: np.ndarray, bins: int = 10) -> float:
    """Mean |observed frequency - predicted probability| over equal-width bins, weighted by count."""
    if len(y) == 0:
        return float("nan")
    idx = np.minimum((p * bins).astype(np.int64), bins - 1)
    cnt = np.bincount(idx, minlength=bins)
    conf = np.bincount(idx, weights=p, minlength=bins)
    acc = np.bincount(idx, weights=y.astype(np.float64), minlength=bins)
    nz = cnt > 0
    return float((np.abs(acc[nz] - conf[nz])).sum() / len(y))


def probability_quality(y: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """ROC AUC, Brier score and ECE of probabilities ``p`` for binary outcomes ``y``."""
    y = np.asarray(y, bool)
    p = np.asarray(p, np.float64)
    from sklearn.metrics import roc_auc_score  # heavy; only the evaluation needs it

    auc = float(roc_auc_score(y, p)) if 0 < y.sum() < len(y) else float("nan")
    return {"n_pairs": int(len(y)), "positive_share": float(y.mean()) if len(y) else float("nan"),
            "auc": auc, "brier": float(np.mean((p - y) ** 2)) if len(y) else float("nan"),
            "ece": expected_calibration_error(y, p)}
