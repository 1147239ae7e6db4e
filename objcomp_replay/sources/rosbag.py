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

import numpy as np

from objcomp_replay.bags.frames import BagFrame, FramePlan, iter_frames
from objcomp_replay.bags.reader import BagSource, bag_kind
from objcomp_replay.depth_codec import quantise_depth
from objcomp_replay.errors import InputError
from objcomp_replay.types import Frame, Workspace


class BagFrames:
    """The planned frames of an open bag (``bags.frames.plan_frames``), in time order."""

    stage = "decode"
    kind = ""  # "ros1" or "ros2" in the two sources below

    def __init__(self, source: BagSource, plan: FramePlan, *,
                 camera_pose: np.ndarray | None = None) -> None:
        if self.kind and source.kind != self.kind:
            raise InputError(f"{source.path.name} is a {source.kind} recording, not {self.kind}")
        self.source = source
        self.plan = plan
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
        self.current.frame.depth = quantise_depth(self.current.frame.depth)
        return self.current.frame

    def state(self) -> np.ndarray | None:
        return None

    def workspace(self) -> Workspace | None:
        return None  # a real session's workspace comes from each percept (episode.step)


class Ros1BagFrames(BagFrames):
    """Frames of a ROS 1 ``.bag`` (a damaged one is read chunk by chunk without its index)."""

    kind = "ros1"


class Rosbag2Frames(BagFrames):
    """Frames of a rosbag2 recording (MCAP storage recovered like an episode; sqlite3 refused
    when damaged)."""

    kind = "ros2"


def bag_frames(source: BagSource, plan: FramePlan, *,
               camera_pose: np.ndarray | None = None) -> BagFrames:
    """The frame source for an open bag of either kind."""
    cls = Ros1BagFrames if bag_kind(source.path) == "ros1" else Rosbag2Frames
    return cls(source, plan, camera_pose=camera_pose)
