"""The OSD/OCID segmentation metrics against hand-made label images whose scores are known.

Label images use 0 background, 1 table, >= 2 objects. Where a figure is easy to count by hand the
test states the count; a literal per-pair, full-image transcription of the published evaluation
procedure (slow loops, no crops) checks the fast implementation on irregular scenes.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from objcomp_replay.errors import InputError
from objcomp_replay.perception.metrics import (boundary_map, boundary_tolerance_px,
                                               composition_label_image, expected_osd_scores,
                                               osd_scores)

H, W = 60, 80


def squares(*boxes: tuple[int, int, int, int, int]) -> np.ndarray:
    """Label image with label ``k`` on rows v0:v1, columns u0:u1 for each (v0, v1, u0, u1, k)."""
    img = np.zeros((H, W), np.int64)
    img[40:, :] = 1  # a table strip, never scored
    for v0, v1, u0, u1, k in boxes:
        img[v0:v1, u0:u1] = k
    return img


def test_boundary_map_of_a_square_is_its_perimeter_shifted_up_left():
    m = np.zeros((12, 12), bool)
    m[2:6, 3:8] = True  # 4 x 5
    b = boundary_map(m)
    # row above (columns 2..7: 6 px, the lower-right neighbour reaches one column further left),
    # column left (rows 2..5: 4 px), the mask's own last row (5 px) and last column (rows 2..4)
    assert b.sum() == 6 + 4 + 5 + 3
    assert b[1, 2:8].all() and b[2:6, 2].all() and b[5, 3:8].all() and b[2:5, 7].all()
    assert not b[3, 4]  # interior
    assert boundary_tolerance_px((480, 640)) == 3


def test_perfect_segmentation_scores_one():
    gt = squares((5, 15, 5, 15, 2), (5, 20, 30, 45, 3))
    pred = squares((5, 15, 5, 15, 7), (5, 20, 30, 45, 4))  # other ids, same masks
    s = osd_scores(pred, gt)
    assert (s.overlap_f, s.boundary_f, s.detected_share) == (1.0, 1.0, 1.0)
    assert (s.n_predicted, s.n_true, s.n_detected) == (2, 2, 2)


def test_two_objects_merged_into_one():
    gt = squares((5, 15, 5, 15, 2), (5, 15, 15, 25, 3))  # 100 px each, side by side
    pred = squares((5, 15, 5, 25, 2))
    s = osd_scores(pred, gt)
    # F of the merged mask against either object: P 1/2, R 1 -> 2/3; one match holds 100 px
    assert s.overlap_precision == pytest.approx(0.5)
    assert s.overlap_recall == pytest.approx(0.5)
    assert s.overlap_f == pytest.approx(0.5)
    assert s.n_detected == 0 and s.detected_share == 0.0


def test_one_object_split_in_two():
    gt = squares((5, 15, 5, 25, 2))
    pred = squares((5, 15, 5, 15, 2), (5, 15, 15, 25, 3))
    s = osd_scores(pred, gt)
    assert s.overlap_precision == pytest.approx(0.5) and s.overlap_recall == pytest.approx(0.5)
    assert s.n_predicted == 2 and s.detected_share == 0.0


def test_one_pixel_shift_keeps_boundaries_within_tolerance():
    gt = squares((5, 15, 5, 15, 2))
    pred = squares((5, 15, 6, 16, 2))
    s = osd_scores(pred, gt)
    assert s.overlap_f == pytest.approx(0.9)  # 90 of 100 px overlap
    assert s.boundary_precision == 1.0 and s.boundary_recall == 1.0
    assert s.n_detected == 1


def test_far_shift_has_no_boundary_match_and_extra_objects_cost_precision():
    gt = squares((5, 15, 5, 15, 2))
    pred = squares((5, 15, 25, 35, 2), (20, 30, 50, 60, 3))  # both 10+ px away from the truth
    s = osd_scores(pred, gt)
    assert s.overlap_f == 0.0 and s.boundary_f == 0.0 and s.detected_share == 0.0


def test_table_and_background_are_not_scored():
    gt = squares((5, 15, 5, 15, 2))
    pred = squares((5, 15, 5, 15, 2))
    pred[40:, :] = 0  # the table predicted as background changes nothing
    pred[0:3, 0:3] = 1  # nor does "table" anywhere
    assert osd_scores(pred, gt).overlap_f == 1.0


def test_edge_cases_follow_the_evaluation_code():
    gt = squares((5, 15, 5, 15, 2))
    empty = squares()
    assert osd_scores(empty, gt).overlap_precision == 1.0
    assert osd_scores(empty, gt).overlap_f == 0.0
    assert osd_scores(gt, empty).overlap_recall == 1.0 and osd_scores(gt, empty).overlap_f == 0.0
    assert osd_scores(empty, empty).overlap_f == 1.0
    with pytest.raises(InputError):
        osd_scores(gt[:10], gt)


def _reference(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Per-pair loops over full-image masks, in the published procedure's order."""
    lg = [k for k in np.unique(gt) if k >= 2]
    lp = [k for k in np.unique(pred) if k >= 2]
    F = np.zeros((len(lg), len(lp)))
    TP = np.zeros_like(F)
    BS = np.zeros((len(lg), len(lp), 2))
    r = int(np.ceil(0.003 * np.linalg.norm(gt.shape)))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    disk = (xx ** 2 + yy ** 2 <= r * r).astype(np.uint8)
    for i, g in enumerate(lg):
        gm = gt == g
        for j, p in enumerate(lp):
            pm = pred == p
            tp = np.logical_and(pm, gm).sum()
            TP[i, j] = tp
            pr, rc = tp / pm.sum(), tp / gm.sum()
            F[i, j] = 2 * pr * rc / (pr + rc) if pr + rc > 0 else 0.0
            fb, gb = boundary_map(pm), boundary_map(gm)
            gd = cv2.dilate(gb.astype(np.uint8), disk) > 0
            fd = cv2.dilate(fb.astype(np.uint8), disk) > 0
            BS[i, j] = (fb & gd).sum(), (gb & fd).sum()
    rows, cols = linear_sum_assignment(F.max() - F)
    P = TP[rows, cols].sum() / (pred >= 2).sum()
    R = TP[rows, cols].sum() / (gt >= 2).sum()
    bpd = sum(boundary_map(pred == p).sum() for p in lp)
    brd = sum(boundary_map(gt == g).sum() for g in lg)
    bP, bR = BS[rows, cols, 0].sum() / bpd, BS[rows, cols, 1].sum() / brd
    return {"overlap_f": 2 * P * R / (P + R), "boundary_f": 2 * bP * bR / (bP + bR),
            "boundary_precision": bP, "detected_share": float((F[rows, cols] > 0.75).sum() / len(lg))}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_scores_equal_the_literal_procedure_on_irregular_scenes(seed):
    rng = np.random.default_rng(seed)
    gt = np.zeros((H, W), np.int64)
    for k in range(2, 6):  # discs, one touching the image's lower right corner
        cy, cx = rng.integers(5, H - 5), rng.integers(5, W - 5)
        yy, xx = np.mgrid[:H, :W]
        gt[(yy - cy) ** 2 + (xx - cx) ** 2 < rng.integers(20, 120)] = k
    gt[H - 6:, W - 9:] = 6
    pred = np.roll(gt, (int(rng.integers(-2, 3)), int(rng.integers(-2, 3))), axis=(0, 1))
    pred[rng.random((H, W)) < 0.03] = 0
    pred[pred == 3] = 4  # two objects merged
    s = osd_scores(pred, gt).as_dict()
    ref = _reference(pred, gt)
    for key, val in ref.items():
        assert s[key] == pytest.approx(val, abs=1e-12), key


def test_expected_scores_weight_each_composition():
    patch_labels = np.full((H, W), -1, np.int64)
    patch_labels[5:15, 5:15] = 0
    patch_labels[5:15, 15:25] = 1
    gt = squares((5, 15, 5, 15, 2), (5, 15, 15, 25, 3))
    comps = np.array([[0, 1], [0, 0]])  # right, merged
    img = composition_label_image(patch_labels, comps[0])
    assert set(np.unique(img)) == {0, 2, 3}
    e = expected_osd_scores(patch_labels, comps, np.array([0.75, 0.25]), gt, mass=1.0)
    assert e["overlap_f"] == pytest.approx(0.75 * 1.0 + 0.25 * 0.5)
    assert e["detected_share"] == pytest.approx(0.75)
    assert e["covered_mass"] == 1.0 and e["n_scored"] == 2
    top = expected_osd_scores(patch_labels, comps, np.array([0.75, 0.25]), gt, mass=0.7)
    assert top["n_scored"] == 1 and top["overlap_f"] == 1.0 and top["covered_mass"] == 0.75
