"""Quality measures of a segmentation and a pair model against ground truth.

Ground truth comes as an object-id image (sim: ``gt_body``, OSD: ``label_obj``); pixels with an id
at or below ``ignore_at_or_below`` carry no truth (sim -1 background, OSD 0 invalid). A patch's
true object is its majority id; a pair is "same object" when the majority ids agree.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class PatchTruth:
    """Majority ground-truth object of every patch and the share of the patch's pixels it holds
    (the one implementation: pair-model training and evaluation, and belief scoring on labelled
    real frames, ``evaluation.labels``).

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


# --- the standard unseen-object segmentation metrics (OSD / OCID papers) -------------------------
#
# Overlap and boundary precision / recall / F-measure with Hungarian matching and the share of
# objects segmented with F > 0.75, as defined by Dave et al. (arXiv 2019) and computed by the
# public evaluation code of UOIS-Net (Xie et al.), which UCN, UOAIS-Net and MSMFormer reuse:
#   * label images use 0 background, 1 table, >= 2 objects; only objects are scored;
#   * F[i, j] is the F-measure of ground-truth object i against predicted object j; predicted and
#     true objects are matched one-to-one by the Hungarian algorithm maximising the summed F;
#   * overlap P = sum of matched true positives / all predicted object pixels, R = the same over
#     all true object pixels, F = 2PR / (P + R);
#   * boundaries are DAVIS boundary maps (``boundary_map``), a boundary pixel counts as matched
#     when it lies within ceil(0.003 * image diagonal) pixels (a disk) of the other boundary;
#     boundary P = matched predicted boundary pixels of matched pairs / all predicted boundary
#     pixels, R likewise over the true boundaries;
#   * a true object is "detected" when its matched F is above 0.75 (strictly).

BACKGROUND_LABEL = 0
TABLE_LABEL = 1
FIRST_OBJECT_LABEL = 2


@dataclass(frozen=True)
class SegmentationScore:
    """The OSD/OCID figures of one predicted label image against one true label image."""

    overlap_precision: float
    overlap_recall: float
    overlap_f: float
    boundary_precision: float
    boundary_recall: float
    boundary_f: float
    n_predicted: int  # predicted objects
    n_true: int  # true objects
    n_detected: int  # true objects whose matched F exceeds the threshold
    detected_share: float  # n_detected / n_true (the papers' "%75")

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def boundary_map(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool boundary pixels of a binary mask, as DAVIS' ``seg2bmap`` draws them.

    A pixel is on the boundary when it differs from its right, lower or lower-right neighbour
    (so the boundary runs one pixel outside the mask on its right and lower sides); in the last
    row only the right neighbour and in the last column only the lower neighbour count, and the
    corner pixel never does. Matching that convention keeps our boundary figures comparable with
    the published ones.
    """
    seg = np.asarray(mask, bool)
    e = np.zeros_like(seg)
    s = np.zeros_like(seg)
    se = np.zeros_like(seg)
    e[:, :-1] = seg[:, 1:]
    s[:-1, :] = seg[1:, :]
    se[:-1, :-1] = seg[1:, 1:]
    b = (seg ^ e) | (seg ^ s) | (seg ^ se)
    b[-1, :] = seg[-1, :] ^ e[-1, :]
    b[:, -1] = seg[:, -1] ^ s[:, -1]
    b[-1, -1] = False
    return b


def _disk(radius: int) -> np.ndarray:
    """skimage.morphology.disk: the (2r+1)^2 grid points with x^2 + y^2 <= r^2."""
    y, x = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    return ((x * x + y * y) <= radius * radius).astype(np.uint8)


def boundary_tolerance_px(shape: tuple[int, int], bound_th: float = 0.003) -> int:
    """Matching distance of boundary pixels: ceil(0.003 * diagonal) = 3 px at 640x480."""
    return int(bound_th) if bound_th >= 1 else int(np.ceil(bound_th * np.hypot(*shape)))


def _crop_box(masks: list[np.ndarray], margin: int) -> tuple[slice, slice]:
    """Bounding box of the union of masks grown by ``margin`` (clipped to the image)."""
    rows = np.flatnonzero(np.any(np.logical_or.reduce(masks), axis=1))
    cols = np.flatnonzero(np.any(np.logical_or.reduce(masks), axis=0))
    h, w = masks[0].shape
    return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
            slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))


def _boundary_true_positives(pred_mask: np.ndarray, gt_mask: np.ndarray,
                             radius: int) -> tuple[int, int]:
    """(predicted boundary pixels near the true boundary, true boundary pixels near the predicted).

    Computed in the masks' common bounding box grown by radius + 1, which holds both boundary
    maps and their dilations; where the box touches the image's last row or column the crop's
    last row or column is the image's, so ``boundary_map``'s edge rule still applies there.
    """
    box = _crop_box([pred_mask, gt_mask], radius + 1)
    h, w = pred_mask.shape
    p, g = pred_mask[box], gt_mask[box]
    bp, bg = boundary_map(p), boundary_map(g)
    if box[0].stop < h:  # the crop's last row is not the image's: its special rule must not apply
        bp[-1, :] = bg[-1, :] = False  # (both masks are empty there, so the true map is empty too)
    if box[1].stop < w:
        bp[:, -1] = bg[:, -1] = False
    k = _disk(radius)
    gt_dil = cv2.dilate(bg.astype(np.uint8), k) > 0
    pred_dil = cv2.dilate(bp.astype(np.uint8), k) > 0
    return int(np.count_nonzero(bp & gt_dil)), int(np.count_nonzero(bg & pred_dil))


def _label_boundary_total(labels: np.ndarray, ids: np.ndarray) -> int:
    """Sum over ``ids`` of the boundary-map size of each label's mask."""
    total = 0
    for i in ids:
        m = labels == i
        box = _crop_box([m], 1)
        b = boundary_map(m[box])
        if box[0].stop < labels.shape[0]:
            b[-1, :] = False
        if box[1].stop < labels.shape[1]:
            b[:, -1] = False
        total += int(np.count_nonzero(b))
    return total


def _edge_case(n_pred: int, n_true: int) -> SegmentationScore:
    """The evaluation code's fixed answers when one side has no objects."""
    if n_true > 0:  # nothing predicted: all false negatives
        return SegmentationScore(1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0, n_true, 0, 0.0)
    if n_pred > 0:  # nothing there: all false positives
        return SegmentationScore(0.0, 1.0, 0.0, 0.0, 1.0, 0.0, n_pred, 0, 0, 0.0)
    return SegmentationScore(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0, 0, 0, 1.0)


def _f(p: float, r: float) -> float:
    return 2 * p * r / (p + r) if p + r > 0 else 0.0


def osd_scores(predicted: np.ndarray, truth: np.ndarray, threshold: float = 0.75,
               bound_th: float = 0.003) -> SegmentationScore:
    """Overlap and boundary P/R/F and the detected share of one frame (module notes above).

    ``predicted`` and ``truth`` are (H, W) integer label images with 0 background, 1 table and
    object ids from 2 on (OSD's ``label_obj`` is already in this form).
    """
    from scipy.optimize import linear_sum_assignment

    pred = np.asarray(predicted, np.int64)
    gt = np.asarray(truth, np.int64)
    if pred.shape != gt.shape or pred.ndim != 2:
        from objcomp_replay.errors import InputError

        raise InputError(f"predicted {pred.shape} and true {gt.shape} label images differ")
    ids_p = np.unique(pred[pred >= FIRST_OBJECT_LABEL])
    ids_g = np.unique(gt[gt >= FIRST_OBJECT_LABEL])
    if len(ids_p) == 0 or len(ids_g) == 0:
        return _edge_case(len(ids_p), len(ids_g))
    ip = np.searchsorted(ids_p, pred)
    ig = np.searchsorted(ids_g, gt)
    both = (pred >= FIRST_OBJECT_LABEL) & (gt >= FIRST_OBJECT_LABEL)
    tp = np.bincount(ig[both] * len(ids_p) + ip[both],
                     minlength=len(ids_g) * len(ids_p)).reshape(len(ids_g), len(ids_p))
    n_pred_px = np.bincount(ip[pred >= FIRST_OBJECT_LABEL], minlength=len(ids_p))
    n_true_px = np.bincount(ig[gt >= FIRST_OBJECT_LABEL], minlength=len(ids_g))
    prec = tp / n_pred_px[None, :]
    rec = tp / n_true_px[:, None]
    F = np.where(prec + rec > 0, 2 * prec * rec / np.maximum(prec + rec, 1e-300), 0.0)
    rows, cols = linear_sum_assignment(F.max() - F)
    matched_tp = float(tp[rows, cols].sum())
    P = matched_tp / float(n_pred_px.sum())
    R = matched_tp / float(n_true_px.sum())
    radius = boundary_tolerance_px(gt.shape, bound_th)
    bp_tp = br_tp = 0
    for r, c in zip(rows, cols):
        a, b = _boundary_true_positives(pred == ids_p[c], gt == ids_g[r], radius)
        bp_tp += a
        br_tp += b
    bP = bp_tp / max(_label_boundary_total(pred, ids_p), 1)
    bR = br_tp / max(_label_boundary_total(gt, ids_g), 1)
    detected = int(np.count_nonzero(F[rows, cols] > threshold))
    return SegmentationScore(P, R, _f(P, R), bP, bR, _f(bP, bR), len(ids_p), len(ids_g),
                             detected, detected / len(ids_g))


def composition_label_image(patch_labels: np.ndarray, composition: np.ndarray) -> np.ndarray:
    """(H, W) int64 label image of one composition: object k of the labelling -> k + 2, 0 outside
    every patch (the table is not predicted, so label 1 never occurs)."""
    patch_labels = np.asarray(patch_labels)
    comp = np.asarray(composition, np.int64)
    out = np.zeros(patch_labels.shape, np.int64)
    inside = patch_labels >= 0
    out[inside] = comp[patch_labels[inside]] + FIRST_OBJECT_LABEL
    return out


SCORE_FIELDS: tuple[str, ...] = ("overlap_precision", "overlap_recall", "overlap_f",
                                 "boundary_precision", "boundary_recall", "boundary_f",
                                 "detected_share")


def expected_osd_scores(patch_labels: np.ndarray, compositions: np.ndarray, weights: np.ndarray,
                        truth: np.ndarray, mass: float = 0.95, max_compositions: int = 32,
                        ) -> dict[str, float]:
    """E_c[score(c)] over a weighted set of compositions, each figure of ``SCORE_FIELDS``.

    Scoring every composition of a belief would cost seconds per frame; the most probable ones are
    taken until they hold ``mass`` of the probability (at most ``max_compositions``) and their
    weights renormalised. The covered mass is returned as ``covered_mass`` so a reader sees how
    much of the belief the expectation stands for.
    """
    w = np.asarray(weights, np.float64)
    if len(w) == 0:
        return {**{k: float("nan") for k in SCORE_FIELDS}, "covered_mass": 0.0, "n_scored": 0}
    order = np.argsort(-w, kind="stable")
    cum = np.cumsum(w[order])
    k = int(min(np.searchsorted(cum, mass * cum[-1]) + 1, max_compositions, len(w)))
    sel = order[:k]
    ws = w[sel] / w[sel].sum()
    out = dict.fromkeys(SCORE_FIELDS, 0.0)
    for c, wc in zip(sel, ws):
        s = osd_scores(composition_label_image(patch_labels, compositions[c]), truth).as_dict()
        for key in SCORE_FIELDS:
            out[key] += wc * s[key]
    return {**out, "covered_mass": float(w[sel].sum() / w.sum()), "n_scored": k}
