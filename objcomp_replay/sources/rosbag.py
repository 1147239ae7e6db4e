"""ROS 1 bags and rosbag2 recordings as frame sources of the one step loop.

The bag layer (``objcomp_replay.bags``: rosbags' AnyReader with recovery readers for damaged
files, stamp pairing, decoding, undistortion) plans which messages form each frame before any
image is decoded; these sources stream the planned frames into the loop, depth rounded to whole
millimetres as the episode MCAP stores it (the recorded frame is what perception saw). The two
kinds differ in how they are opened and repaired: a ROS 1 ``.bag`` file, a rosbag2 folder (or a
bare ``.mcap`` / ``.db3`` file).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from objcomp_replay.bags.frames import BagFrame, FramePlan, iter_frames
from objcomp_replay.bags.reader import BagSource, bag_kind
from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.errors import InputError
from objcomp_replay.sources.folder import read_mask
from objcomp_replay.sources.recorded import RecordedFrames
from objcomp_replay.types import Frame


class BagFrames(RecordedFrames):
    """The planned frames of an open bag (``bags.frames.plan_frames``), in time order."""

    stage = "decode"
    kind = ""  # "ros1" or "ros2" in the two sources below

    def __init__(self, source: BagSource, plan: FramePlan, *,
                 camera_pose: np.ndarray | None = None, masks: Path | None = None) -> None:
        if self.kind and source.kind != self.kind:
            raise InputError(f"{source.path.name} is a {source.kind} recording, not {self.kind}")
        self.source = source
        self.plan = plan
        self.masks = mask_files(masks, plan.n_frames) if masks is not None else None
        self._frames: Iterator[BagFrame] = iter_frames(source, plan, camera_pose=camera_pose)
        # the first frame is decoded now: the episode config needs the image size
        self._first: BagFrame | None = next(self._frames, None)
        self.current: BagFrame | None = None  # the frame last handed out (with its raw labels)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the frames (from the first one)."""
        if self._first is None and self.current is None:
            raise InputError(f"{self.source.path.name}: no frame could be decoded")
        bf = self._first or self.current
        assert bf is not None
        return bf.frame.shape

    def stamps(self) -> np.ndarray:
        """The colour stamps (s) of the planned frames: what sidecar rows are matched to."""
        return np.array([self.plan.stamps["rgb"][r[0]] / 1e9 for r in self.plan.rows])

    def next_frame(self) -> Frame | None:
        if self._first is not None:
            self.current, self._first = self._first, None
        else:
            self.current = next(self._frames, None)
        if self.current is None:
            return None
        frame = self.current.frame
        frame.depth = quantise_depth(frame.depth)
        if self.masks is not None:
            frame.masks = read_mask(self.masks[self.current.index], frame.shape)
        return frame


class Ros1BagFrames(BagFrames):
    """Frames of a ROS 1 ``.bag`` (a damaged one is read chunk by chunk without its index)."""

    kind = "ros1"


class Rosbag2Frames(BagFrames):
    """Frames of a rosbag2 recording (MCAP storage recovered like an episode; sqlite3 refused
    when damaged)."""

    kind = "ros2"


def mask_files(folder: Path, n_frames: int) -> list[Path]:
    """The instance mask PNGs of a bag's frames: the folder's ``.png`` files in name order, the
    i-th for the i-th paired frame (name them by step, e.g. ``000000.png``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"--masks {folder}: no such folder")
    files = sorted(folder.glob("*.png"))
    if len(files) < n_frames:
        raise InputError(f"--masks {folder}: {len(files)} mask image(s) for {n_frames} paired "
                         "frame(s); give one label PNG per frame, in frame order by name")
    return files[:n_frames]


def bag_frames(source: BagSource, plan: FramePlan, *, camera_pose: np.ndarray | None = None,
               masks: Path | None = None) -> BagFrames:
    """The frame source for an open bag of either kind (``masks``: a folder of instance label
    PNGs, one per paired frame in name order)."""
    cls = Ros1BagFrames if bag_kind(source.path) == "ros1" else Rosbag2Frames
    return cls(source, plan, camera_pose=camera_pose, masks=masks)
