"""The OSD/mOSD PNG frames (real Kinect v1 data with object labels): a loader and a frame source.

The frames come without a camera pose (the table must be estimated), depth is uint16 millimetres
with 0 for invalid or cropped pixels, ``label_obj`` holds 0 invalid, 1 table, 2.. objects and
``label_raw`` the parts: 0 invalid, 1-9 table parts, 20-29 parts of object 1, 30-39 object 2, ...

``OsdFrames`` feeds a list of OSD frames to the step loop (each a still scene, one step each), with
the object labels as the frames' ground truth and, optionally, the raw part labels as external
instance masks: patches = the dataset's parts, for checking the belief on top of a given
segmentation (``tests/test_segmenters.py``).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.errors import InputError
from objcomp_replay.sources.recorded import IndexedFrames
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


def load_osd_parts(directory: str | Path, name: str) -> np.ndarray:
    """The raw part labels ``label_raw`` (H, W) int32 of frame ``name`` (0 invalid, 1-9 table
    parts, 20-29 parts of object 1, 30-39 of object 2, ...)."""
    raw = _read(Path(directory) / f"{name}_label_raw.png", cv2.IMREAD_UNCHANGED)
    if raw.ndim != 2:
        raise InputError(f"{name}: label_raw must be one channel, got shape {raw.shape}")
    return raw.astype(np.int32)


class OsdFrames(IndexedFrames):
    """OSD frames as a frame source: ``names`` in order, one step each (timed as ``read``;
    ``next_frame`` is ``IndexedFrames``')."""

    def __init__(self, directory: str | Path, names: list[str] | None = None, *,
                 part_masks: bool = False) -> None:
        self.directory = Path(directory)
        available = osd_frame_names(self.directory)
        self.names = list(names) if names is not None else available
        missing = [n for n in self.names if n not in available]
        if missing:
            raise InputError(f"{self.directory}: no complete OSD frame {missing[0]!r}")
        if not self.names:
            raise InputError(f"{self.directory}: no OSD frames (<name>_rgb.png, "
                             "_depth_mm.png, _label_obj.png)")
        self.part_masks = part_masks

    @property
    def n_frames(self) -> int:
        return len(self.names)

    @property
    def shape(self) -> tuple[int, int]:
        return self.load(0).shape

    def load(self, i: int) -> Frame:
        """Frame ``i``: object labels as ``gt_body`` (table 1 included, -1 unlabelled, as a
        bag's label topic), part labels as ``masks`` when asked; stamp = index (s)."""
        name = self.names[i]
        frame, labels = load_osd_frame(self.directory, name)
        frame.gt_body = np.where(labels > 0, labels, -1).astype(np.int32)
        frame.stamp = float(i)
        frame.depth = quantise_depth(frame.depth)
        if self.part_masks:
            frame.masks = load_osd_parts(self.directory, name)
        return frame

