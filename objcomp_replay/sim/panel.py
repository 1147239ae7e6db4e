"""An RGB | depth | ground-truth panel of one frame, for eyes: is the scene what the suite says?

Kept separate from the commands so the episode demo and the recorders' debugging can reuse it.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.types import Frame


def _label_colours(n: int) -> np.ndarray:
    """Distinct, fixed colours for ids 0..n-1 (golden-ratio hues), so panels are reproducible."""
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    hsv = np.stack([hues * 179, np.full(n, 200), np.full(n, 230)], axis=1).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]


def depth_range(depth: np.ndarray, near: float | None = None, far: float | None = None
                ) -> tuple[float, float]:
    """The depth range (metres) the colour map spans: given, or the 1st-99th percentile."""
    valid = depth > 0
    if not valid.any():
        return (near or 0.0, far or 1.0)
    lo = float(np.percentile(depth[valid], 1)) if near is None else near
    hi = float(np.percentile(depth[valid], 99)) if far is None else far
    return lo, max(hi, lo + 1e-6)


def depth_image(depth: np.ndarray, near: float | None = None, far: float | None = None) -> np.ndarray:
    """Depth as a turbo colour map (RGB uint8), invalid pixels black."""
    valid = depth > 0
    if not valid.any():
        return np.zeros((*depth.shape, 3), np.uint8)
    lo, hi = depth_range(depth, near, far)
    scaled = np.clip((depth - lo) / (hi - lo), 0, 1)
    img = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[:, :, ::-1]
    img[~valid] = 0
    return img


def depth_scale(height: int, near: float, far: float, scale: float) -> np.ndarray:
    """A vertical colour bar (RGB uint8) for ``depth_image``: near at the top, far at the bottom,
    both ends and the middle labelled in metres; black below says "no depth"."""
    width = int(130 * scale + 30)
    bar = np.full((height, width, 3), 20, np.uint8)
    top, bottom = int(34 * scale + 10), height - int(60 * scale + 16)
    ramp = np.linspace(0, 255, max(bottom - top, 2)).astype(np.uint8)[:, None]
    colours = cv2.applyColorMap(ramp, cv2.COLORMAP_TURBO)[:, :, ::-1]
    x0, x1 = 8, 8 + int(18 * scale + 8)
    bar[top:top + len(colours), x0:x1] = colours
    font, thick = cv2.FONT_HERSHEY_SIMPLEX, 1
    for frac in (0.0, 0.5, 1.0):
        y = int(top + frac * (len(colours) - 1))
        metres = near + frac * (far - near)
        cv2.line(bar, (x1, y), (x1 + 5, y), (255, 255, 255), 1)
        cv2.putText(bar, f"{metres:.2f} m", (x1 + 8, y + int(6 * scale)), font, 0.6 * scale,
                    (255, 255, 255), thick, cv2.LINE_AA)
    cv2.putText(bar, "depth", (x0, top - int(10 * scale)), font, 0.65 * scale, (255, 255, 255),
                thick, cv2.LINE_AA)
    y = bottom + int(20 * scale + 6)
    cv2.rectangle(bar, (x0, y - int(12 * scale)), (x1, y), (0, 0, 0), -1)
    cv2.rectangle(bar, (x0, y - int(12 * scale)), (x1, y), (120, 120, 120), 1)
    cv2.putText(bar, "none", (x1 + 8, y), font, 0.6 * scale, (255, 255, 255), thick, cv2.LINE_AA)
    return bar


def ground_truth_image(frame: Frame) -> np.ndarray:
    """One colour per object, part borders drawn in white, background dark grey."""
    h, w = frame.depth.shape
    out = np.full((h, w, 3), 40, np.uint8)
    if frame.gt_body is None:
        return out
    body = frame.gt_body
    ids = np.unique(body[body >= 0])
    colours = _label_colours(max(len(ids), 1))
    for k, b in enumerate(ids):
        out[body == b] = colours[k]
    if frame.gt_part is not None:
        key = np.where(body >= 0, body.astype(np.int64) * 16 + frame.gt_part, -1).astype(np.float32)
        edge = (cv2.dilate(key, np.ones((3, 3), np.uint8)) != cv2.erode(key, np.ones((3, 3), np.uint8))) & (body >= 0)
        out[edge] = 255
    return out


def _object_depth_range(frame: Frame) -> tuple[float | None, float | None]:
    """Depth range around the objects, so a few centimetres of relief are visible in the map
    (the full image range, floor included, would squeeze the objects into one colour)."""
    if frame.gt_body is None:
        return None, None
    d = frame.depth[(frame.gt_body >= 0) & (frame.depth > 0)]
    if d.size < 10:
        return None, None
    return float(np.percentile(d, 1)) - 0.02, float(np.percentile(d, 99)) + 0.08


def panel_image(frame: Frame, title: str = "") -> np.ndarray:
    """The three images side by side (RGB uint8), with an optional title bar."""
    h = frame.rgb.shape[0]
    scale = max(0.4, h / 600)
    near, far = depth_range(frame.depth, *_object_depth_range(frame))
    depth_tile = np.concatenate([depth_image(frame.depth, near, far),
                                 depth_scale(h, near, far, scale)], axis=1)
    tiles = [frame.rgb, depth_tile, ground_truth_image(frame)]
    names = ["RGB", "depth", "ground truth (objects, part borders)"]
    labelled = []
    for tile, name in zip(tiles, names):
        t = np.ascontiguousarray(tile.copy())
        cv2.putText(t, name, (8, int(22 * scale + 6)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 2, cv2.LINE_AA)
        labelled.append(t)
    img = np.concatenate(labelled, axis=1)
    if title:
        bar = np.full((int(36 * scale + 10), img.shape[1], 3), 20, np.uint8)
        cv2.putText(bar, title, (8, int(26 * scale + 4)), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 2, cv2.LINE_AA)
        img = np.concatenate([bar, img], axis=0)
    return img


def write_panel(frame: Frame, path: str | Path, title: str = "") -> Path:
    """Write the panel PNG; the folder must exist or be creatable."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"panel path must end in .png, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), panel_image(frame, title)[:, :, ::-1]):
        raise OSError(f"could not write {path}")
    return path
