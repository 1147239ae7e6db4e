"""Loader for the OSD/mOSD PNG frames (real Kinect v1 data with object labels).

The frames come without a camera pose (the table must be estimated), depth is uint16 millimetres
with 0 for invalid or cropped pixels, and ``label_obj`` holds 0 invalid, 1 table, 2.. objects.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.types import Frame

#: Kinect v1 intrinsics of the OSD frames (dataset README).
OSD_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def _read(path: Path, flags: int) -> np.ndarray:
    if not path.is_file():
        raise FileNotFoundError(f"OSD file not found: {path}")
    img = cv2.imread(str(path), flags)
    if img is None:
        raise InputError(f"cannot decode image {path}")
    return img


def load_osd_frame(directory: str | Path, name: str) -> tuple[Frame, np.ndarray]:
    """(Frame without pose, label_obj (H, W) int32) of frame ``name`` (e.g. "learn20")."""
    d = Path(directory)
    bgr = _read(d / f"{name}_rgb.png", cv2.IMREAD_COLOR)
    depth_mm = _read(d / f"{name}_depth_mm.png", cv2.IMREAD_UNCHANGED)
    labels = _read(d / f"{name}_label_obj.png", cv2.IMREAD_UNCHANGED)
    if depth_mm.dtype != np.uint16 or depth_mm.ndim != 2:
        raise InputError(f"{name}: depth must be single-channel uint16 millimetres, "
                         f"got {depth_mm.dtype} {depth_mm.shape}")
    if labels.ndim != 2 or labels.shape != depth_mm.shape:
        raise InputError(f"{name}: label shape {labels.shape} and depth shape {depth_mm.shape} differ")
    frame = Frame(rgb=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
                  depth=depth_mm.astype(np.float32) / 1000.0, K=OSD_K.copy())
    return frame, labels.astype(np.int32)


def osd_frame_names(directory: str | Path) -> list[str]:
    """Names of the complete frames (rgb, depth and labels present) in a folder, sorted."""
    d = Path(directory)
    names = sorted(p.name[: -len("_rgb.png")] for p in d.glob("*_rgb.png"))
    return [n for n in names if (d / f"{n}_depth_mm.png").is_file()
            and (d / f"{n}_label_obj.png").is_file()]
