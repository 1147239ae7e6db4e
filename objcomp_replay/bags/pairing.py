"""Pairing messages of different topics by time stamp.

Colour and depth of one RGB-D capture carry (nearly) the same sensor stamp but are logged as
separate messages, possibly dropped or reordered; camera info may be published once (latched) or
with every image; a pose may come at a much higher rate. Pairing is therefore two rules:
*one-to-one* (each depth image serves at most one colour image, closest pairs first) and
*nearest* (any number of frames may share one camera info or pose message).
"""

from __future__ import annotations

import numpy as np

NO_MATCH = -1


def _neighbours(anchor: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every anchor stamp the indices of the nearest earlier-or-equal and later ``other`` stamp."""
    order = np.argsort(other, kind="stable")
    sorted_other = other[order]
    pos = np.searchsorted(sorted_other, anchor, side="left")
    left = np.clip(pos - 1, 0, len(other) - 1)
    right = np.clip(pos, 0, len(other) - 1)
    return order[left], order[right]


def pair_nearest(anchor: np.ndarray, other: np.ndarray, tolerance_ns: int | None) -> np.ndarray:
    """Index of the nearest ``other`` stamp for every anchor stamp, NO_MATCH beyond the tolerance.

    ``tolerance_ns=None`` accepts any distance (a latched camera info published once).
    """
    anchor = np.asarray(anchor, dtype=np.int64)
    other = np.asarray(other, dtype=np.int64)
    if other.size == 0:
        return np.full(anchor.shape, NO_MATCH, dtype=np.int64)
    left, right = _neighbours(anchor, other)
    dl = np.abs(other[left] - anchor)
    dr = np.abs(other[right] - anchor)
    best = np.where(dr < dl, right, left)
    if tolerance_ns is not None:
        best = np.where(np.minimum(dl, dr) <= tolerance_ns, best, NO_MATCH)
    return best.astype(np.int64)


def pair_one_to_one(anchor: np.ndarray, other: np.ndarray, tolerance_ns: int) -> np.ndarray:
    """Index of the paired ``other`` message per anchor, each used at most once, closest pairs first.

    Candidates are each anchor's two temporal neighbours; taking them in order of increasing time
    gap (ties: earlier anchor first) is the greedy matching that never pairs a depth image with a
    colour image when a closer colour image wants it.
    """
    anchor = np.asarray(anchor, dtype=np.int64)
    other = np.asarray(other, dtype=np.int64)
    result = np.full(anchor.shape, NO_MATCH, dtype=np.int64)
    if other.size == 0 or anchor.size == 0:
        return result
    left, right = _neighbours(anchor, other)
    a_idx = np.concatenate([np.arange(anchor.size), np.arange(anchor.size)])
    o_idx = np.concatenate([left, right])
    gap = np.abs(other[o_idx] - anchor[a_idx])
    keep = gap <= tolerance_ns
    a_idx, o_idx, gap = a_idx[keep], o_idx[keep], gap[keep]
    used = np.zeros(other.size, dtype=bool)
    for k in np.lexsort((o_idx, a_idx, gap)):
        a, o = a_idx[k], o_idx[k]
        if result[a] == NO_MATCH and not used[o]:
            result[a] = o
            used[o] = True
    return result


def closest_gap_ns(anchor: np.ndarray, other: np.ndarray) -> int | None:
    """The smallest time gap between any anchor and any other stamp (for error messages)."""
    anchor = np.asarray(anchor, dtype=np.int64)
    other = np.asarray(other, dtype=np.int64)
    if anchor.size == 0 or other.size == 0:
        return None
    left, right = _neighbours(anchor, other)
    return int(min(np.abs(other[left] - anchor).min(), np.abs(other[right] - anchor).min()))
