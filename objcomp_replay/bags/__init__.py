"""Real recordings: ROS 1 / rosbag2 RGB-D sessions in, episode MCAPs out, beliefs scored on labels.

Public entry points::

    read_frames(path, FrameTopics(rgb, depth, info, pose=None, labels=None), *, tolerance_s,
                camera_pose=None, max_frames=None) -> list[BagFrame]
    import_bag(bag, out, ImportOptions(...), *, rrd=None) -> ImportResult
    load_sidecar(path) -> list[SidecarGrasp]        # docs/sidecar.md
    load_camera_pose(path) -> (4, 4) T_world_camera
    patch_truth(patch_labels, gt_labels, n) -> PatchTruth; score_belief(belief, truth) -> BeliefScore
"""

from objcomp_replay.bags.camera_pose import load_camera_pose
from objcomp_replay.bags.frames import DEFAULT_TOLERANCE_S, BagFrame, FrameTopics, read_frames
from objcomp_replay.bags.ground_truth import BeliefScore, PatchTruth, patch_truth, score_belief
from objcomp_replay.bags.importer import ImportOptions, ImportResult, import_bag
from objcomp_replay.bags.reader import BagSource, TopicInfo
from objcomp_replay.bags.sidecar import SidecarGrasp, load_sidecar

__all__ = ["DEFAULT_TOLERANCE_S", "BagFrame", "BagSource", "BeliefScore", "FrameTopics",
           "ImportOptions", "ImportResult", "PatchTruth", "SidecarGrasp", "TopicInfo",
           "import_bag", "load_camera_pose", "load_sidecar", "patch_truth", "read_frames",
           "score_belief"]
