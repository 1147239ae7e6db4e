"""Writing RGB-D frames as a ROS 1 bag or rosbag2 recording (sqlite3 or MCAP storage).

The inverse of the importer: simulated frames (or any Frame list) exported in the encodings real
drivers publish, so ROS tools can look at them and so the importer's every variant -- bgr8,
compressed colour, 32FC1 depth, skewed stamps -- can be exercised on a bag built from known data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from objcomp_replay.depth_codec import depth_to_mm
from objcomp_replay.errors import InputError
from objcomp_replay.types import Frame

KINDS = ("ros1", "ros2-sqlite3", "ros2-mcap")
COLOUR_ENCODINGS = ("rgb8", "bgr8", "jpeg", "png")  # jpeg/png: sensor_msgs/CompressedImage
DEPTH_ENCODINGS = ("16UC1", "32FC1")
CAMERA_FRAME_ID = "camera_rgb_optical_frame"


@dataclass(frozen=True)
class BagLayout:
    """Topic names and encodings of an exported bag."""

    rgb: str = "/camera/rgb/image_raw"
    depth: str = "/camera/depth_registered/image_raw"
    info: str = "/camera/rgb/camera_info"
    labels: str = "/ground_truth/instance_labels"
    pose: str = "/camera/pose"
    colour_encoding: str = "rgb8"
    depth_encoding: str = "16UC1"
    depth_offset_s: float = 0.0  # depth stamps shifted by this (tests clock skew and mismatches)


def _stamp(ns: int, ts: object) -> object:
    Time = ts.types["builtin_interfaces/msg/Time"]
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _header(ns: int, ts: object, ros1: bool) -> object:
    Header = ts.types["std_msgs/msg/Header"]
    if ros1:
        return Header(seq=0, stamp=_stamp(ns, ts), frame_id=CAMERA_FRAME_ID)
    return Header(stamp=_stamp(ns, ts), frame_id=CAMERA_FRAME_ID)


def _image(ts: object, header: object, arr: np.ndarray, encoding: str) -> object:
    Image = ts.types["sensor_msgs/msg/Image"]
    arr = np.ascontiguousarray(arr)
    h, w = arr.shape[:2]
    return Image(header=header, height=h, width=w, encoding=encoding, is_bigendian=0,
                 step=int(arr.strides[0]), data=arr.reshape(-1).view(np.uint8).copy())


def _compressed(ts: object, header: object, rgb: np.ndarray, fmt: str) -> object:
    ok, buf = cv2.imencode(f".{'jpg' if fmt == 'jpeg' else 'png'}",
                           cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise InputError(f"OpenCV could not encode a {fmt} image")
    Compressed = ts.types["sensor_msgs/msg/CompressedImage"]
    return Compressed(header=header, format=fmt, data=buf.reshape(-1).astype(np.uint8))


def _camera_info(ts: object, header: object, K: np.ndarray, w: int, h: int, ros1: bool) -> object:
    Info = ts.types["sensor_msgs/msg/CameraInfo"]
    Roi = ts.types["sensor_msgs/msg/RegionOfInterest"]
    P = np.zeros((3, 4))
    P[:, :3] = K
    fields = {"D": np.zeros(5), "K": np.asarray(K, np.float64).ravel(), "R": np.eye(3).ravel(),
              "P": P.ravel()}
    if not ros1:
        fields = {k.lower(): v for k, v in fields.items()}
    return Info(header=header, height=h, width=w, distortion_model="plumb_bob",
                binning_x=0, binning_y=0,
                roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False), **fields)


def _pose(ts: object, header: object, T: np.ndarray) -> object:
    from scipy.spatial.transform import Rotation

    g = ts.types
    q = Rotation.from_matrix(np.asarray(T)[:3, :3]).as_quat()
    pose = g["geometry_msgs/msg/Pose"](
        position=g["geometry_msgs/msg/Point"](x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        orientation=g["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                       w=float(q[3])))
    return g["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)


def write_rgbd_bag(path: Path | str, frames: Sequence[Frame], *, kind: str = "ros1",
                   layout: BagLayout = BagLayout(), labels: Sequence[np.ndarray] | None = None,
                   with_pose: bool = False) -> Path:
    """Write frames (stamps from ``Frame.stamp``) with colour, depth, camera info, optional labels
    (mono16) and optional camera pose (PoseStamped from ``Frame.T_world_camera``)."""
    if kind not in KINDS:
        raise InputError(f"unknown bag kind {kind!r}; choose one of {', '.join(KINDS)}")
    if layout.colour_encoding not in COLOUR_ENCODINGS:
        raise InputError(f"colour encoding must be one of {', '.join(COLOUR_ENCODINGS)}")
    if layout.depth_encoding not in DEPTH_ENCODINGS:
        raise InputError(f"depth encoding must be one of {', '.join(DEPTH_ENCODINGS)}")
    if labels is not None and len(labels) != len(frames):
        raise InputError(f"{len(labels)} label images for {len(frames)} frames")
    path = Path(path)
    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    compressed = layout.colour_encoding in ("jpeg", "png")
    rgb_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    writer = (Writer1(path) if ros1 else
              Writer2(path, version=8, storage_plugin=StoragePlugin.MCAP if kind == "ros2-mcap"
                      else StoragePlugin.SQLITE3))
    with writer:
        conns = {"rgb": writer.add_connection(layout.rgb, rgb_type, typestore=ts),
                 "depth": writer.add_connection(layout.depth, "sensor_msgs/msg/Image", typestore=ts),
                 "info": writer.add_connection(layout.info, "sensor_msgs/msg/CameraInfo",
                                               typestore=ts)}
        if labels is not None:
            conns["labels"] = writer.add_connection(layout.labels, "sensor_msgs/msg/Image",
                                                    typestore=ts)
        if with_pose:
            conns["pose"] = writer.add_connection(layout.pose, "geometry_msgs/msg/PoseStamped",
                                                  typestore=ts)
        for i, frame in enumerate(frames):
            ns = int(round(frame.stamp * 1e9))
            dns = ns + int(round(layout.depth_offset_s * 1e9))
            hdr = _header(ns, ts, ros1)
            h, w = frame.shape
            msgs: list[tuple[str, int, object, str]] = []
            if compressed:
                msgs.append(("rgb", ns, _compressed(ts, hdr, frame.rgb, layout.colour_encoding),
                             rgb_type))
            else:
                rgb = frame.rgb[:, :, ::-1] if layout.colour_encoding == "bgr8" else frame.rgb
                msgs.append(("rgb", ns, _image(ts, hdr, rgb, layout.colour_encoding), rgb_type))
            depth = (depth_to_mm(frame.depth) if layout.depth_encoding == "16UC1"
                     else np.asarray(frame.depth, np.float32))
            msgs.append(("depth", dns, _image(ts, _header(dns, ts, ros1), depth,
                                              layout.depth_encoding), "sensor_msgs/msg/Image"))
            msgs.append(("info", ns, _camera_info(ts, hdr, frame.K, w, h, ros1),
                         "sensor_msgs/msg/CameraInfo"))
            if labels is not None:
                msgs.append(("labels", ns, _image(ts, hdr, np.asarray(labels[i], np.uint16),
                                                  "mono16"), "sensor_msgs/msg/Image"))
            if with_pose:
                if frame.T_world_camera is None:
                    raise InputError(f"frame {i} has no T_world_camera to write as a pose")
                msgs.append(("pose", ns, _pose(ts, hdr, frame.T_world_camera),
                             "geometry_msgs/msg/PoseStamped"))
            for role, t, msg, typ in sorted(msgs, key=lambda m: m[1]):
                writer.write(conns[role], t, ser(msg, typ))
    return path
