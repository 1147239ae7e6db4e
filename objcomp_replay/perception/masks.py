"""External instance masks (a label image from any segmenter: SAM, UOIS, a human) -> patches.

The belief then runs on top of the user's own segmentation: each mask instance, cut to the pixels
perception lets form patches (valid depth, above the table, inside the workspace), becomes one
patch per connected piece. An instance split in two by an occluder gives two patches, and the
belief decides whether they are one object, exactly the question the paper's method answers for
its own oversegmentation. Pieces smaller than the fragment size (``min_patch_px``, scaled to the
image) are dropped, as the oversegmenter drops its fragments; label 0 is "no instance".
"""

from __future__ import annotations

import cv2
import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.perception.config import PerceptionConfig


def check_masks(masks: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The masks as (H, W) int32 labels, checked against the frame's shape."""
    m = np.asarray(masks)
    if m.ndim != 2 or not np.issubdtype(m.dtype, np.integer):
        raise InputError(f"instance masks must be an (H, W) integer label image, got "
                         f"{m.dtype} {m.shape}")
    if m.shape != tuple(shape):
        raise InputError(f"instance masks are {m.shape[1]}x{m.shape[0]}, the frame "
                         f"{shape[1]}x{shape[0]}")
    if m.size and int(m.min()) < 0:
        raise InputError("instance masks must be >= 0 (0 = no instance)")
    return m.astype(np.int32, copy=False)


def mask_patches(masks: np.ndarray, support: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """Patch labels (H, W) int32, -1 outside patches, numbered 0.. in raster order of each
    patch's first pixel (the numbering every segmenter uses)."""
    h, w = support.shape
    min_px = cfg.scaled_px(cfg.min_patch_px, h, w)
    inside = support & (masks > 0)
    pieces = np.full((h, w), -1, np.int64)  # a unique id per connected piece of one instance
    next_id = 0
    for inst in np.unique(masks[inside]):
        n, comp, stats, _ = cv2.connectedComponentsWithStats(
            (inside & (masks == inst)).astype(np.uint8), connectivity=4)
        for c in range(1, n):
            if stats[c, cv2.CC_STAT_AREA] >= min_px:
                pieces[comp == c] = next_id
                next_id += 1
    labels = np.full((h, w), -1, np.int32)
    flat = pieces.ravel()
    kept = np.flatnonzero(flat >= 0)
    if kept.size == 0:
        return labels
    ids, first = np.unique(flat[kept], return_index=True)  # first pixel of each piece, raster order
    order = np.argsort(kept[first], kind="stable")
    renumber = np.empty(ids.size, np.int32)
    renumber[order] = np.arange(ids.size, dtype=np.int32)
    labels.ravel()[kept] = renumber[np.searchsorted(ids, flat[kept])]
    return labels
