"""Decoding of the ROS messages an RGB-D session is recorded in, into numpy arrays.

Bags from real robots disagree on almost everything: colour order (rgb8 / bgr8 / with alpha),
depth unit (16UC1 millimetres or 32FC1 metres), byte order, row padding, compressed or raw, upper
or lower case CameraInfo fields (ROS 1 ``K`` vs ROS 2 ``k``). Every such variant is resolved here,
once, so the importer deals only in arrays and every unsupported variant fails with a message that
names it instead of producing a silently wrong image.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from objcomp_replay.errors import BagError

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped",
              "geometry_msgs/msg/PoseWithCovarianceStamped", "nav_msgs/msg/Odometry")
IMAGE_TYPES = (IMAGE, COMPRESSED)

_COLOUR_CHANNELS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False),
                    "bgra8": (4, True), "mono8": (1, False)}
_DEPTH_MM_ENCODINGS = ("16uc1", "mono16")
_DEPTH_M_ENCODINGS = ("32fc1",)
_LABEL_ENCODINGS = {"mono8": np.uint8, "8uc1": np.uint8, "mono16": np.uint16, "16uc1": np.uint16,
                    "32sc1": np.int32}
# compressed_depth_image_transport puts a 12-byte config header (int32 format, float32 depthQuantA,
# float32 depthQuantB) in front of the PNG; a PNG starts with this signature.
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one CameraInfo: what perception needs, plus the distortion to undo first."""

    K: np.ndarray  # (3, 3) float64
    D: np.ndarray  # (k,) float64 distortion coefficients (may be empty)
    distortion_model: str
    width: int
    height: int

    @property
    def distorted(self) -> bool:
        return bool(self.D.size) and bool(np.any(self.D != 0.0))


def header_stamp_ns(msg: object) -> int:
    """The sensor time stamp of a stamped message in nanoseconds (0 when it has no header)."""
    header = getattr(msg, "header", None)
    if header is None:
        return 0
    stamp = header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _raw_rows(msg: object, channels: int, dtype: np.dtype, what: str) -> np.ndarray:
    """The (H, W, C) pixel array of an Image, honouring ``step`` padding and ``is_bigendian``."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    itemsize = np.dtype(dtype).itemsize
    row_bytes = w * channels * itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if h == 0 or w == 0:
        raise BagError(f"{what} image is empty ({w}x{h})")
    if step < row_bytes or data.size < step * (h - 1) + row_bytes:
        raise BagError(f"{what} image of {w}x{h} {msg.encoding} has {data.size} bytes with step "
                       f"{step}; expected at least {row_bytes} bytes a row")
    rows = np.lib.stride_tricks.as_strided(data, shape=(h, row_bytes), strides=(step, 1))
    big = bool(msg.is_bigendian)
    pixel = np.dtype(dtype).newbyteorder(">" if big else "<") if itemsize > 1 else np.dtype(dtype)
    arr = np.ascontiguousarray(rows).view(pixel).reshape(h, w, channels)
    return arr.astype(np.dtype(dtype).newbyteorder("="), copy=False)


def _decode_compressed(msg: object, what: str) -> np.ndarray:
    """Bytes of a CompressedImage through OpenCV (any depth: 8-bit colour or 16-bit PNG)."""
    buf = np.asarray(msg.data, dtype=np.uint8)
    if "compresseddepth" in str(msg.format).lower():
        buf = buf[12:] if bytes(buf[12:20]) == _PNG_SIGNATURE else buf
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise BagError(f"{what} CompressedImage (format {msg.format!r}) cannot be decoded")
    return img


def image_to_rgb(msg: object, msgtype: str) -> np.ndarray:
    """An Image (rgb8, bgr8, rgba8, bgra8, mono8) or CompressedImage as (H, W, 3) uint8 RGB."""
    if msgtype == COMPRESSED:
        img = _decode_compressed(msg, "colour")
        if img.dtype != np.uint8:
            raise BagError(f"colour CompressedImage decodes to {img.dtype}, expected 8-bit")
        if img.ndim == 2:
            return np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))
        code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
        return cv2.cvtColor(img, code)
    enc = str(msg.encoding).lower()
    if enc not in _COLOUR_CHANNELS:
        raise BagError(f"colour encoding {msg.encoding!r} is not supported "
                       f"(use one of {', '.join(_COLOUR_CHANNELS)} or a CompressedImage)")
    channels, bgr = _COLOUR_CHANNELS[enc]
    arr = _raw_rows(msg, channels, np.uint8, "colour")
    if channels == 1:
        return np.ascontiguousarray(np.repeat(arr, 3, axis=2))
    arr = arr[:, :, :3]
    return np.ascontiguousarray(arr[:, :, ::-1] if bgr else arr)


def _compressed_depth_m(msg: object) -> np.ndarray:
    """compressed_depth_image_transport or plain 16-bit PNG/TIFF depth, in metres."""
    buf = np.asarray(msg.data, dtype=np.uint8)
    fmt = str(msg.format).lower()
    img = _decode_compressed(msg, "depth")
    if img.ndim != 2:
        raise BagError(f"depth CompressedImage (format {msg.format!r}) decodes to "
                       f"{img.shape[2]} channels, expected one")
    if "32fc1" in fmt and "compresseddepth" in fmt:
        # Inverse-depth quantisation of compressed_depth_image_transport: d = A / (v - B).
        _, quant_a, quant_b = struct.unpack("<iff", bytes(buf[:12]))
        v = img.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(v > 0, quant_a / (v - quant_b), 0.0)
        return np.where(np.isfinite(d) & (d > 0), d, 0.0).astype(np.float32)
    if img.dtype == np.uint16:
        return img.astype(np.float32) / np.float32(1000.0)
    if img.dtype == np.float32:
        return np.where(np.isfinite(img) & (img > 0), img, 0.0).astype(np.float32)
    raise BagError(f"depth CompressedImage (format {msg.format!r}) decodes to {img.dtype}; "
                   "expected 16-bit millimetres")


def image_to_depth_m(msg: object, msgtype: str) -> np.ndarray:
    """A depth Image (16UC1/mono16 millimetres or 32FC1 metres) as (H, W) float32 metres, 0 = invalid."""
    if msgtype == COMPRESSED:
        return _compressed_depth_m(msg)
    enc = str(msg.encoding).lower()
    if enc in _DEPTH_MM_ENCODINGS:
        mm = _raw_rows(msg, 1, np.uint16, "depth")[:, :, 0]
        return mm.astype(np.float32) / np.float32(1000.0)
    if enc in _DEPTH_M_ENCODINGS:
        m = _raw_rows(msg, 1, np.float32, "depth")[:, :, 0]
        return np.where(np.isfinite(m) & (m > 0), m, np.float32(0.0)).astype(np.float32)
    raise BagError(f"depth encoding {msg.encoding!r} is not supported "
                   "(use 16UC1 millimetres or 32FC1 metres)")


def image_to_labels(msg: object, msgtype: str) -> np.ndarray:
    """A label Image (mono8/mono16/32SC1) as (H, W) int32 labels."""
    if msgtype == COMPRESSED:
        img = _decode_compressed(msg, "label")
        if img.ndim != 2:
            raise BagError("label CompressedImage has several channels, expected one")
        return img.astype(np.int32)
    enc = str(msg.encoding).lower()
    if enc not in _LABEL_ENCODINGS:
        raise BagError(f"label encoding {msg.encoding!r} is not supported "
                       f"(use one of {', '.join(_LABEL_ENCODINGS)})")
    return _raw_rows(msg, 1, _LABEL_ENCODINGS[enc], "label")[:, :, 0].astype(np.int32)


def camera_model(msg: object) -> CameraModel:
    """Intrinsics from a ROS 1 (``K``, ``D``) or ROS 2 (``k``, ``d``) CameraInfo."""
    k = getattr(msg, "k", None)
    if k is None:
        k = msg.K
    d = getattr(msg, "d", None)
    if d is None:
        d = getattr(msg, "D", np.zeros(0))
    K = np.asarray(k, dtype=np.float64).reshape(3, 3)
    if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1.0):
        raise BagError(f"camera info holds no valid intrinsics (K = {K.ravel().tolist()}); "
                       "is the camera calibrated?")
    return CameraModel(K=K, D=np.asarray(d, dtype=np.float64).ravel(),
                       distortion_model=str(msg.distortion_model), width=int(msg.width),
                       height=int(msg.height))


def pose_to_matrix(msg: object, msgtype: str) -> np.ndarray:
    """A PoseStamped / TransformStamped / PoseWithCovarianceStamped / Odometry as a 4x4 matrix."""
    if msgtype == "geometry_msgs/msg/TransformStamped":
        t, q = msg.transform.translation, msg.transform.rotation
    elif msgtype == "geometry_msgs/msg/PoseStamped":
        t, q = msg.pose.position, msg.pose.orientation
    elif msgtype in ("geometry_msgs/msg/PoseWithCovarianceStamped", "nav_msgs/msg/Odometry"):
        t, q = msg.pose.pose.position, msg.pose.pose.orientation
    else:
        raise BagError(f"pose message type {msgtype} is not supported "
                       f"(use one of {', '.join(POSE_TYPES)})")
    return pose_matrix([t.x, t.y, t.z], [q.x, q.y, q.z, q.w])


def pose_matrix(translation: list[float] | np.ndarray, quat_xyzw: list[float] | np.ndarray,
                ) -> np.ndarray:
    """4x4 rigid transform from a translation and a unit quaternion (x, y, z, w), validated."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64)
    if q.shape != (4,) or t.shape != (3,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise BagError(f"pose needs a finite translation (3) and quaternion (4), got {t} and {q}")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise BagError(f"pose quaternion {q.tolist()} is not unit length (norm {norm:.4f})")
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(q / norm).as_matrix()
    T[:3, 3] = t
    return T
