"""RGB-D frames out of a bag: pick the topics, pair by time stamp, decode, undistort.

The result is the pipeline's own :class:`~objcomp_replay.types.Frame`, so everything downstream
(perception, belief, planning, recorders) treats a real capture exactly like a simulated one.
Pairing is planned from the stamps alone before any image is decoded, so a bad pairing fails in
seconds with a message, and a long bag streams through with only a few frames in memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from objcomp_replay.bags.messages import (CAMERA_INFO, IMAGE_TYPES, POSE_TYPES,
                                          CameraModel, camera_model, image_to_depth_m,
                                          image_to_labels, image_to_rgb, pose_to_matrix)
from objcomp_replay.bags.pairing import NO_MATCH, closest_gap_ns, pair_nearest, pair_one_to_one
from objcomp_replay.bags.reader import BagSource
from objcomp_replay.errors import BagError, InputError
from objcomp_replay.types import Frame

DEFAULT_TOLERANCE_S = 0.02  # Kinect-style drivers stamp registered colour and depth < 17 ms apart
_UNDISTORTABLE = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class FrameTopics:
    """Which topic plays which role. ``pose`` and ``labels`` are optional."""

    rgb: str
    depth: str
    info: str
    pose: str | None = None
    labels: str | None = None

    def roles(self) -> dict[str, str]:
        out = {"rgb": self.rgb, "depth": self.depth, "info": self.info}
        if self.pose:
            out["pose"] = self.pose
        if self.labels:
            out["labels"] = self.labels
        return out


@dataclass
class BagFrame:
    """One paired capture: the frame, the stamps of its parts and the raw ground-truth labels."""

    index: int  # position among the paired frames (the episode step)
    frame: Frame  # gt_body: label per pixel, -1 where unlabelled (label 0)
    stamps: dict[str, int]  # role -> nanosecond stamp of the message used
    labels: np.ndarray | None = None  # (H, W) int32 raw labels of the label topic, when given


@dataclass
class FramePlan:
    """Which message of every role forms each frame, and what could not be paired."""

    topics: FrameTopics
    msgtypes: dict[str, str]
    stamps: dict[str, np.ndarray]  # role -> stamps of all messages
    rows: np.ndarray  # (F, n_roles) message index per role for each frame, in time order
    roles: tuple[str, ...]
    dropped: dict[str, int] = field(default_factory=dict)  # reason -> colour images dropped

    @property
    def n_frames(self) -> int:
        return int(self.rows.shape[0])


def _ms(ns: int) -> str:
    return f"{ns / 1e6:.1f} ms"


def plan_frames(source: BagSource, topics: FrameTopics, *, tolerance_s: float = DEFAULT_TOLERANCE_S,
                max_frames: int | None = None) -> FramePlan:
    """Check the topics and pair their messages by stamp (colour is the anchor).

    Depth pairs one-to-one within the tolerance; camera info with the nearest message (any gap
    when all info messages hold the same intrinsics, as with a latched topic); pose and labels
    with the nearest message within the tolerance. Colour images without a partner are dropped
    and counted; no pair at all is an error.
    """
    if not tolerance_s >= 0:
        raise InputError(f"pairing tolerance must be >= 0 seconds, got {tolerance_s}")
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max frames must be at least 1, got {max_frames}")
    tol = int(round(tolerance_s * 1e9))
    roles = topics.roles()
    allowed = {"rgb": IMAGE_TYPES, "depth": IMAGE_TYPES, "info": (CAMERA_INFO,),
               "pose": POSE_TYPES, "labels": IMAGE_TYPES}
    msgtypes = {r: source.require(t, allowed[r], {"rgb": "colour"}.get(r, r)).msgtype
                for r, t in roles.items()}
    if len(set(roles.values())) != len(roles):
        raise InputError(f"the same topic is given for two roles: {roles}")
    by_topic = source.stamps(list(roles.values()))
    stamps = {r: by_topic[t] for r, t in roles.items()}
    rgb = stamps["rgb"]
    cols = {"rgb": np.arange(rgb.size)}
    cols["depth"] = pair_one_to_one(rgb, stamps["depth"], tol)
    if not np.any(cols["depth"] != NO_MATCH):
        gap = closest_gap_ns(rgb, stamps["depth"])
        raise BagError(
            f"depth ({topics.depth}) and colour ({topics.rgb}) never pair within "
            f"{_ms(tol)}: colour stamps {rgb.min() / 1e9:.3f}..{rgb.max() / 1e9:.3f} s, depth "
            f"{stamps['depth'].min() / 1e9:.3f}..{stamps['depth'].max() / 1e9:.3f} s, closest "
            f"gap {_ms(gap or 0)} (raise the tolerance if the clocks differ that much)")
    cols["info"] = pair_nearest(rgb, stamps["info"], None if _info_is_static(source, topics)
                                else tol)
    for role in ("pose", "labels"):
        if role in roles:
            cols[role] = pair_nearest(rgb, stamps[role], tol)
    order = tuple(roles)
    table = np.stack([cols[r] for r in order], axis=1)
    dropped: dict[str, int] = {}
    ok = np.ones(rgb.size, dtype=bool)
    for j, role in enumerate(order):
        miss = ok & (table[:, j] == NO_MATCH)
        if miss.any():
            dropped[f"no {role} within {_ms(tol)}"] = int(miss.sum())
        ok &= table[:, j] != NO_MATCH
    if not ok.any():
        raise BagError(f"no colour image of {topics.rgb} pairs with all of "
                       f"{', '.join(roles.values())}: {dropped}")
    rows = table[ok]
    rows = rows[np.argsort(rgb[rows[:, 0]], kind="stable")]
    if max_frames is not None:
        rows = rows[:max_frames]
    return FramePlan(topics=topics, msgtypes=msgtypes, stamps=stamps, rows=rows, roles=order,
                     dropped=dropped)


def _info_is_static(source: BagSource, topics: FrameTopics) -> bool:
    """True when every camera info message holds the same intrinsics (latched or repeated)."""
    first: CameraModel | None = None
    for _, _, _, msg in source.messages([topics.info]):
        cam = camera_model(msg)
        if first is None:
            first = cam
        elif not (np.array_equal(cam.K, first.K) and np.array_equal(cam.D, first.D)
                  and (cam.width, cam.height) == (first.width, first.height)):
            return False
    return True


def undistort(rgb: np.ndarray, depth: np.ndarray, labels: np.ndarray | None, cam: CameraModel,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Remove lens distortion (same K), so perception's pinhole back-projection is right.

    Depth and labels use nearest-neighbour sampling: interpolating across a depth jump would
    invent surfaces between foreground and background.
    """
    if cam.distortion_model not in _UNDISTORTABLE:
        raise BagError(f"camera distortion model {cam.distortion_model!r} is not supported "
                       f"(use {' or '.join(_UNDISTORTABLE)}, or rectified images)")
    h, w = depth.shape
    map1, map2 = cv2.initUndistortRectifyMap(cam.K, cam.D, None, cam.K, (w, h), cv2.CV_32FC1)
    rgb_u = cv2.remap(rgb, map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    depth_u = cv2.remap(depth, map1, map2, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    labels_u = None
    if labels is not None:
        labels_u = cv2.remap(labels.astype(np.float32), map1, map2, cv2.INTER_NEAREST,
                             borderMode=cv2.BORDER_CONSTANT).astype(np.int32)
    return rgb_u, depth_u, labels_u


def _decode(role: str, msg: object, msgtype: str) -> object:
    if role == "rgb":
        return image_to_rgb(msg, msgtype)
    if role == "depth":
        return image_to_depth_m(msg, msgtype)
    if role == "labels":
        return image_to_labels(msg, msgtype)
    if role == "info":
        return camera_model(msg)
    return pose_to_matrix(msg, msgtype)


def _assemble(index: int, parts: dict[str, object], stamps: dict[str, int],
              camera_pose: np.ndarray | None) -> BagFrame:
    rgb, depth = parts["rgb"], parts["depth"]
    labels = parts.get("labels")
    cam: CameraModel = parts["info"]
    if rgb.shape[:2] != depth.shape:
        raise BagError(f"frame {index}: colour is {rgb.shape[1]}x{rgb.shape[0]} but depth is "
                       f"{depth.shape[1]}x{depth.shape[0]}; the depth topic must be registered "
                       "to the colour camera")
    if cam.width and cam.height and (cam.width, cam.height) != (depth.shape[1], depth.shape[0]):
        raise BagError(f"frame {index}: camera info is for {cam.width}x{cam.height} images but "
                       f"the images are {depth.shape[1]}x{depth.shape[0]}")
    if labels is not None and labels.shape != depth.shape:
        raise BagError(f"frame {index}: labels are {labels.shape[1]}x{labels.shape[0]}, images "
                       f"{depth.shape[1]}x{depth.shape[0]}")
    if cam.distorted:
        rgb, depth, labels = undistort(rgb, depth, labels, cam)
    pose = parts.get("pose", camera_pose)
    gt = None if labels is None else np.where(labels > 0, labels, -1).astype(np.int32)
    frame = Frame(rgb=rgb, depth=depth.astype(np.float32), K=cam.K.copy(),
                  T_world_camera=None if pose is None else np.asarray(pose, dtype=np.float64),
                  stamp=stamps["rgb"] / 1e9, gt_body=gt)
    return BagFrame(index=index, frame=frame, stamps=stamps, labels=labels)


def iter_frames(source: BagSource, plan: FramePlan, *, camera_pose: np.ndarray | None = None,
                ) -> Iterator[BagFrame]:
    """Decode the planned frames in time order, holding only frames still waiting for a part."""
    wanted: dict[str, dict[int, list[int]]] = {r: {} for r in plan.roles}
    for f, row in enumerate(plan.rows):
        for j, role in enumerate(plan.roles):
            wanted[role].setdefault(int(row[j]), []).append(f)
    # Each message is decoded once; a camera info or pose used by several frames is shared.
    parts: dict[int, dict[str, object]] = {}
    next_frame = 0
    roles_by_topic = {plan.topics.roles()[r]: r for r in plan.roles}
    for topic, idx, _, msg in source.messages(list(roles_by_topic)):
        role = roles_by_topic[topic]
        users = wanted[role].get(idx)
        if not users:
            continue
        value = _decode(role, msg, plan.msgtypes[role])
        for f in users:
            parts.setdefault(f, {})[role] = value
        while next_frame < plan.n_frames and len(parts.get(next_frame, {})) == len(plan.roles):
            row = plan.rows[next_frame]
            stamps = {r: int(plan.stamps[r][row[j]]) for j, r in enumerate(plan.roles)}
            yield _assemble(next_frame, parts.pop(next_frame), stamps, camera_pose)
            next_frame += 1
    if next_frame < plan.n_frames:
        raise BagError(f"the bag ended before frame {next_frame} of {plan.n_frames} was complete")


def read_frames(path: Path | str, topics: FrameTopics, *,
                tolerance_s: float = DEFAULT_TOLERANCE_S, camera_pose: np.ndarray | None = None,
                max_frames: int | None = None) -> list[BagFrame]:
    """All paired frames of a bag (convenience for small bags, tests and the evaluation); a
    damaged bag is a BagError here (import-bag recovers its whole frames and reports the rest)."""
    with BagSource(path, recover=False) as source:
        plan = plan_frames(source, topics, tolerance_s=tolerance_s, max_frames=max_frames)
        return list(iter_frames(source, plan, camera_pose=camera_pose))
