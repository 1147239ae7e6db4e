"""A picture of a percept to look at: patches tinted over the image, candidate connections drawn.

Solid lines join the image centroids of patches that touch, dashed ones patches joined only behind
an occluder; line colour goes from red (P = 0) to green (P = 1) so a glance shows where the pair
model is sure, and each line carries its P(c_ij = 1) as a number. Patch colours come from a fixed
palette indexed by patch id (deterministic). ``render_panel`` puts the most likely composition of
a belief beside it (objects tinted, patches of one object outlined together).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.types import Belief, Percept


def _palette(n: int) -> np.ndarray:
    """n well-separated colours (golden-ratio hue steps), uint8 RGB."""
    hue = ((np.arange(n) * 0.618033988749895) % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hue, np.full(n, 200, np.uint8), np.full(n, 255, np.uint8)], axis=1)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


def pixel_centroids(labels: np.ndarray, n: int) -> np.ndarray:
    """(n, 2) mean (u, v) image position of each patch's pixels."""
    v, u = np.nonzero(labels >= 0)
    lab = labels[v, u]
    cnt = np.maximum(np.bincount(lab, minlength=n), 1)
    return np.stack([np.bincount(lab, u, n) / cnt, np.bincount(lab, v, n) / cnt], axis=1)


def _tint(out: np.ndarray, rgb: np.ndarray, labels: np.ndarray, palette: np.ndarray,
          alpha: float) -> None:
    """In place: pixels with label k >= 0 blended with palette[k], region outlines in white."""
    m = labels >= 0
    out[m] = (alpha * palette[labels[m]] + (1 - alpha) * rgb[m]).astype(np.uint8)
    contours = np.zeros(labels.shape, bool)
    contours[:, 1:] |= labels[:, 1:] != labels[:, :-1]
    contours[1:, :] |= labels[1:, :] != labels[:-1, :]
    out[contours & m] = 255


def render_overlay(rgb: np.ndarray, percept: Percept, alpha: float = 0.55) -> np.ndarray:
    """(H, W, 3) uint8 RGB overlay."""
    labels = percept.patch_labels
    n = percept.n_patches
    out = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    if n == 0:
        return out
    _tint(out, rgb, labels, _palette(n), alpha)
    c = pixel_centroids(labels, n)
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
        mid = ((a[0] + b[0]) // 2 + 3, (a[1] + b[1]) // 2 + 3)
        cv2.putText(out, f"{p:.2f}", mid, cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(out, f"{p:.2f}", mid, cv2.FONT_HERSHEY_SIMPLEX, 0.35, col, 1, cv2.LINE_AA)
    for i in range(n):
        org = tuple(int(x) for x in c[i].round())
        cv2.circle(out, org, 3, (255, 255, 255), -1)
        cv2.putText(out, str(i), (org[0] + 4, org[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return out


def render_composition(rgb: np.ndarray, percept: Percept, composition: np.ndarray,
                       weight: float | None = None, alpha: float = 0.6) -> np.ndarray:
    """(H, W, 3) uint8: each object of one composition (patch -> object labels) in one colour,
    object outlines in white, its probability in the corner."""
    labels = percept.patch_labels
    out = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    if percept.n_patches:
        comp = np.asarray(composition, np.int64)
        obj = np.where(labels >= 0, comp[np.maximum(labels, 0)], -1)
        _tint(out, rgb, obj, _palette(int(comp.max()) + 1), alpha)
    text = "most likely composition" + ("" if weight is None else f"  P = {weight:.3f}")
    cv2.putText(out, text, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


LEGEND_HEIGHT = 44  # pixels of the strip under the panels that explains the line colours


def render_legend(width: int) -> np.ndarray:
    """(LEGEND_HEIGHT, width, 3) uint8 strip that says what the overlay's marks mean: the colour
    scale of P(c_ij = 1) (red 0 to green 1, as the lines), solid vs dashed lines, patch ids."""
    out = np.full((LEGEND_HEIGHT, width, 3), 32, np.uint8)
    white = (255, 255, 255)
    font = cv2.FONT_HERSHEY_SIMPLEX
    x0, bar_w = 8, min(200, max(width // 4, 60))
    cv2.putText(out, "P(same object)", (x0, 14), font, 0.4, white, 1, cv2.LINE_AA)
    p = np.linspace(0.0, 1.0, bar_w)
    out[20:30, x0:x0 + bar_w] = np.stack([255 * (1 - p), 255 * p, np.zeros_like(p)],
                                         axis=1).astype(np.uint8)[None]
    cv2.putText(out, "0", (x0, 41), font, 0.35, white, 1, cv2.LINE_AA)
    cv2.putText(out, "1", (x0 + bar_w - 8, 41), font, 0.35, white, 1, cv2.LINE_AA)
    x = x0 + bar_w + 16
    if x + 150 < width:
        cv2.line(out, (x, 18), (x + 30, 18), white, 2, cv2.LINE_AA)
        cv2.putText(out, "touching", (x + 36, 22), font, 0.4, white, 1, cv2.LINE_AA)
        for s in range(x, x + 30, 10):
            cv2.line(out, (s, 34), (s + 5, 34), white, 2, cv2.LINE_AA)
        cv2.putText(out, "behind an occluder", (x + 36, 38), font, 0.4, white, 1, cv2.LINE_AA)
    x += 200
    if x + 120 < width:
        cv2.circle(out, (x + 4, 18), 3, white, -1)
        cv2.putText(out, "patch id", (x + 12, 22), font, 0.4, white, 1, cv2.LINE_AA)
    return out


def render_panel(rgb: np.ndarray, percept: Percept, belief: Belief | None = None) -> np.ndarray:
    """Patches and pair probabilities, beside the belief's most likely composition when given,
    with a legend strip underneath."""
    panel = render_overlay(rgb, percept)
    if belief is not None and belief.labels.shape[0] > 0:
        ml = belief.most_likely()
        right = render_composition(rgb, percept, belief.labels[ml], float(belief.weights[ml]))
        panel = np.concatenate([panel, right], axis=1)
    return np.concatenate([panel, render_legend(panel.shape[1])], axis=0)


def write_overlay(path: str | Path, rgb: np.ndarray, percept: Percept,
                  belief: Belief | None = None) -> Path:
    """Write the overlay (and the most likely composition, with a belief) as PNG; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = render_panel(rgb, percept, belief)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path
