"""Reading real recordings: ROS 1 / rosbag2 RGB-D sessions, their pairing, sidecars and camera poses.

Public entry points::

    read_frames(path, FrameTopics(rgb, depth, info, pose=None, labels=None), *, tolerance_s,
                camera_pose=None, max_frames=None) -> list[BagFrame]
    load_sidecar(path) -> list[SidecarGrasp]        # docs/sidecar.md
    load_camera_pose(path) -> (4, 4) T_world_camera

The import of a bag into an episode (``import_bag``) is a frame source of the one step loop:
``objcomp_replay.sources.bag_import``; scoring a belief on labels is evaluation code:
``objcomp_replay.evaluation.labels``.
"""

from objcomp_replay.bags.camera_pose import load_camera_pose
from objcomp_replay.bags.frames import DEFAULT_TOLERANCE_S, BagFrame, FrameTopics, read_frames
from objcomp_replay.bags.reader import BagSource, TopicInfo
from objcomp_replay.bags.sidecar import SidecarGrasp, load_sidecar

__all__ = ["DEFAULT_TOLERANCE_S", "BagFrame", "BagSource", "FrameTopics", "SidecarGrasp", "TopicInfo",
           "load_camera_pose", "load_sidecar", "read_frames"]
