"""A picture of a percept to look at: patches tinted over the image, candidate connections drawn.

Solid lines join the image centroids of patches that touch, dashed ones patches joined only behind
an occluder; line colour goes from red (P = 0) to green (P = 1) so a glance shows where the pair
model is sure, and each line carries its P(c_ij = 1) as a number placed where it covers no
other number (a number with no free place is left out, and the legend says how many). Patch
colours come from a fixed palette indexed by patch id (deterministic). ``render_panel`` crops
the frame to the patches (objects fill a small part of a simulated frame, where the numbers
would pile up) and puts the most likely composition of a belief beside it (objects tinted,
patches of one object outlined together).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.pixels import pixel_centroids
from objcomp_replay.types import Belief, Percept


def _palette(n: int) -> np.ndarray:
    """n well-separated colours (golden-ratio hue steps), uint8 RGB."""
    hue = ((np.arange(n) * 0.618033988749895) % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hue, np.full(n, 200, np.uint8), np.full(n, 255, np.uint8)], axis=1)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


def _tint(out: np.ndarray, rgb: np.ndarray, labels: np.ndarray, palette: np.ndarray,
          alpha: float) -> None:
    """In place: pixels with label k >= 0 blended with palette[k], region outlines in white."""
    m = labels >= 0
    out[m] = (alpha * palette[labels[m]] + (1 - alpha) * rgb[m]).astype(np.uint8)
    contours = np.zeros(labels.shape, bool)
    contours[:, 1:] |= labels[:, 1:] != labels[:, :-1]
    contours[1:, :] |= labels[1:, :] != labels[:-1, :]
    out[contours & m] = 255


FONT = cv2.FONT_HERSHEY_SIMPLEX
P_SCALE, ID_SCALE = 0.42, 0.45  # font scales of the probability numbers and the patch ids
Box = tuple[int, int, int, int]  # x0, y0, x1, y1 pixels


def _overlaps(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def place_label(text: str, a: tuple[int, int], b: tuple[int, int], taken: list[Box],
                size: tuple[int, int], scale: float = P_SCALE) -> Box | None:
    """A free box for ``text`` near the segment a-b: tried at points along the segment and
    offset to either side of it; the first that overlaps no box in ``taken`` and lies inside
    the image (``size`` = (w, h)) is returned and added to ``taken``, None when none is free."""
    (tw, th), base = cv2.getTextSize(text, FONT, scale, 1)
    w, h = size
    d = np.array(b, float) - np.array(a, float)
    normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-9)
    for t in (0.5, 0.38, 0.62, 0.26, 0.74, 0.15, 0.85):
        for off in (0.0, 9.0, -9.0, 18.0, -18.0):
            cx, cy = np.array(a, float) + t * d + off * normal
            box = (int(cx - tw / 2) - 1, int(cy - th / 2) - 1, int(cx + tw / 2) + 1,
                   int(cy + th / 2 + base) + 1)
            if box[0] < 0 or box[1] < 0 or box[2] > w or box[3] > h:
                continue
            if not any(_overlaps(box, o) for o in taken):
                taken.append(box)
                return box
    return None


def _text_box(org: tuple[int, int], text: str, scale: float) -> Box:
    (tw, th), base = cv2.getTextSize(text, FONT, scale, 1)
    return (org[0] - 1, org[1] - th - 1, org[0] + tw + 1, org[1] + base + 1)


def render_overlay(rgb: np.ndarray, percept: Percept, alpha: float = 0.55,
                   placed: list[tuple[str, Box]] | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB overlay. ``placed``, when given, receives every number drawn and its
    box (patch ids first, then probabilities); probabilities with no free place are skipped."""
    labels = percept.patch_labels
    n = percept.n_patches
    out = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    if n == 0:
        return out
    _tint(out, rgb, labels, _palette(n), alpha)
    c = pixel_centroids(labels, n)
    occluded = {tuple(e) for e in percept.occluded_edges.tolist()}
    px = [(int(round(u)), int(round(v))) for u, v in c.tolist()]
    ends = [(px[i], px[j]) for i, j in percept.edges.tolist()]
    for (i, j), (a, b) in zip(percept.edges.tolist(), ends):
        p = float(percept.pair_prob[i, j])
        col = (int(255 * (1 - p)), int(255 * p), 0)
        if (i, j) in occluded:
            k = max(2, int(np.hypot(b[0] - a[0], b[1] - a[1]) // 8))
            pts = np.linspace(a, b, k + 1).round().astype(int)
            for s in range(0, k, 2):
                cv2.line(out, tuple(pts[s]), tuple(pts[s + 1]), col, 2, cv2.LINE_AA)
        else:
            cv2.line(out, a, b, col, 2, cv2.LINE_AA)
    # the ids first (each patch has one), then the numbers wherever they fit around them
    taken: list[Box] = []
    for i in range(n):
        org = tuple(int(x) for x in c[i].round())
        cv2.circle(out, org, 3, (255, 255, 255), -1)
        text_at = (org[0] + 4, org[1] - 4)
        cv2.putText(out, str(i), text_at, FONT, ID_SCALE, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, str(i), text_at, FONT, ID_SCALE, (255, 255, 255), 1, cv2.LINE_AA)
        taken.append(_text_box(text_at, str(i), ID_SCALE))
        if placed is not None:
            placed.append((str(i), taken[-1]))
    size = (out.shape[1], out.shape[0])
    skipped = 0
    for (i, j), (a, b) in zip(percept.edges.tolist(), ends):
        p = float(percept.pair_prob[i, j])
        col = (int(255 * (1 - p)), int(255 * p), 0)
        text = f"{p:.2f}"
        box = place_label(text, a, b, taken, size)
        if box is None:
            skipped += 1
            continue
        (_, th), _ = cv2.getTextSize(text, FONT, P_SCALE, 1)
        org = (box[0] + 1, box[1] + 1 + th)
        # on a dark box, in the line's colour lightened (pure red on a dark scene is unreadable)
        cv2.rectangle(out, box[:2], (box[2] - 1, box[3] - 1), (20, 20, 20), -1)
        light = tuple(int(0.7 * v + 0.3 * 255) for v in col)
        cv2.putText(out, text, org, FONT, P_SCALE, light, 1, cv2.LINE_AA)
        if placed is not None:
            placed.append((text, box))
    if skipped:
        cv2.putText(out, f"{skipped} P values without room (see line colours)",
                    (8, out.shape[0] - 8), FONT, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def focus_box(labels: np.ndarray, margin: float = 0.3, min_share: float = 0.25) -> Box:
    """(u0, v0, u1, v1): the patches' bounds with ``margin`` of their size around them, widened
    to the frame's aspect ratio and to at least ``min_share`` of its width, moved inside the
    frame; the whole frame without patches."""
    h, w = labels.shape
    vs, us = np.nonzero(labels >= 0)
    if vs.size == 0:
        return (0, 0, w, h)
    u0, u1, v0, v1 = us.min(), us.max() + 1, vs.min(), vs.max() + 1
    bw = max((u1 - u0) * (1 + 2 * margin), (v1 - v0) * (1 + 2 * margin) * w / h, min_share * w)
    bw = min(bw, w)
    bh = min(bw * h / w, h)
    cu = min(max((u0 + u1) / 2, bw / 2), w - bw / 2)
    cv = min(max((v0 + v1) / 2, bh / 2), h - bh / 2)
    return (int(round(cu - bw / 2)), int(round(cv - bh / 2)), int(round(cu + bw / 2)),
            int(round(cv + bh / 2)))


def zoom(rgb: np.ndarray, percept: Percept, box: Box,
         size: tuple[int, int]) -> tuple[np.ndarray, Percept]:
    """The crop ``box`` of the image and of the patch labels, scaled to ``size`` = (w, h) pixels
    (labels by nearest neighbour, the image linearly), as an image and a percept for drawing
    only (its patch table still refers to the full frame)."""
    u0, v0, u1, v1 = box
    crop = rgb[v0:v1, u0:u1]
    labels = percept.patch_labels[v0:v1, u0:u1]
    width, height = size
    if crop.shape[:2] == (height, width):
        return crop, dataclasses.replace(percept, patch_labels=labels)
    big = cv2.resize(crop, (width, height), interpolation=cv2.INTER_LINEAR)
    big_labels = cv2.resize(labels.astype(np.int32), (width, height),
                            interpolation=cv2.INTER_NEAREST)
    return big, dataclasses.replace(percept, patch_labels=big_labels)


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


def render_panel(rgb: np.ndarray, percept: Percept, belief: Belief | None = None, *,
                 crop: bool = True) -> np.ndarray:
    """Patches and pair probabilities, beside the belief's most likely composition when given,
    with a legend strip underneath. ``crop``: both panels show only the patches' surroundings
    (``focus_box``), scaled to the frame's width, so numbers and outlines stay readable."""
    if crop and percept.n_patches:
        rgb, percept = zoom(rgb, percept, focus_box(percept.patch_labels),
                             (rgb.shape[1], rgb.shape[0]))
    panel = render_overlay(rgb, percept)
    if belief is not None and belief.labels.shape[0] > 0:
        ml = belief.most_likely()
        right = render_composition(rgb, percept, belief.labels[ml], float(belief.weights[ml]))
        panel = np.concatenate([panel, right], axis=1)
    return np.concatenate([panel, render_legend(panel.shape[1])], axis=0)


def write_overlay(path: str | Path, rgb: np.ndarray, percept: Percept,
                  belief: Belief | None = None, *, crop: bool = True) -> Path:
    """Write the overlay (and the most likely composition, with a belief) as PNG; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = render_panel(rgb, percept, belief, crop=crop)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path
