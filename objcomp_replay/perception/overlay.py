"""A picture of a percept to look at: patches tinted over the image, candidate connections drawn.

Solid lines join the image centroids of patches that touch, dashed ones patches joined only behind
an occluder; line colour goes from red (P = 0) to green (P = 1) so a glance shows where the pair
model is sure. Patch colours come from a fixed palette indexed by patch id (deterministic).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.types import Percept


def _palette(n: int) -> np.ndarray:
    """n well-separated colours (golden-ratio hue steps), uint8 RGB."""
    hue = ((np.arange(n) * 0.618033988749895) % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hue, np.full(n, 200, np.uint8), np.full(n, 255, np.uint8)], axis=1)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


def _pixel_centroids(labels: np.ndarray, n: int) -> np.ndarray:
    v, u = np.nonzero(labels >= 0)
    lab = labels[v, u]
    cnt = np.maximum(np.bincount(lab, minlength=n), 1)
    return np.stack([np.bincount(lab, u, n) / cnt, np.bincount(lab, v, n) / cnt], axis=1)


def render_overlay(rgb: np.ndarray, percept: Percept, alpha: float = 0.55) -> np.ndarray:
    """(H, W, 3) uint8 RGB overlay."""
    labels = percept.patch_labels
    n = percept.n_patches
    out = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    if n == 0:
        return out
    pal = _palette(n)
    m = labels >= 0
    out[m] = (alpha * pal[labels[m]] + (1 - alpha) * rgb[m]).astype(np.uint8)
    contours = np.zeros(labels.shape, bool)
    contours[:, 1:] |= labels[:, 1:] != labels[:, :-1]
    contours[1:, :] |= labels[1:, :] != labels[:-1, :]
    out[contours & m] = 255
    c = _pixel_centroids(labels, n)
    occluded = {tuple(e) for e in percept.occluded_edges.tolist()}
    for i, j in percept.edges.tolist():
        p = float(percept.pair_prob[i, j])
        col = (int(255 * (1 - p)), int(255 * p), 0)
        a = tuple(int(x) for x in c[i].round())
        b = tuple(int(x) for x in c[j].round())
        if (i, j) in occluded:
            k = max(2, int(np.hypot(b[0] - a[0], b[1] - a[1]) // 8))
            pts = np.linspace(a, b, k + 1).round().astype(int)
            for s in range(0, k, 2):
                cv2.line(out, tuple(pts[s]), tuple(pts[s + 1]), col, 2, cv2.LINE_AA)
        else:
            cv2.line(out, a, b, col, 2, cv2.LINE_AA)
    for i in range(n):
        org = tuple(int(x) for x in c[i].round())
        cv2.circle(out, org, 3, (255, 255, 255), -1)
        cv2.putText(out, str(i), (org[0] + 4, org[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return out


def write_overlay(path: str | Path, rgb: np.ndarray, percept: Percept) -> Path:
    """Write the overlay as PNG (folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(render_overlay(rgb, percept), cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path
