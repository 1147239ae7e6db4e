"""Codec of a ``types.Frame``: colour and depth images (16UC1 for other tools plus the exact
float twin), camera info, camera pose and the frame's own extras."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from objcomp_replay import types as T
from objcomp_replay.depth_codec import depth_from_mm, depth_to_mm
from objcomp_replay.errors import InputError
from recorders.codecs.common import (_extra_kwargs, _extras, _f64, _mapped, header, image_array,
                                     image_msg)
from recorders.topics import (CAMERA_FRAME, TOPIC_DEPTH, TOPIC_DEPTH_EXACT, TOPIC_FRAME, TOPIC_INFO,
                              TOPIC_POSE, TOPIC_RGB, WORLD_FRAME)


_FRAME_FIELDS = _mapped(T.Frame, "rgb", "depth", "K", "T_world_camera", "stamp", "gt_body", "gt_part")


def _camera_info(frame: T.Frame, header: dict[str, Any]) -> dict[str, Any]:
    K = np.asarray(frame.K, dtype=np.float64)
    P = np.zeros((3, 4))
    P[:, :3] = K
    h, w = frame.shape
    return {"header": header, "height": h, "width": w, "distortion_model": "plumb_bob",
            "d": [0.0] * 5, "k": _f64(K), "r": _f64(np.eye(3)), "p": _f64(P),
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}


def _pose(T_wc: np.ndarray, header: dict[str, Any]) -> dict[str, Any]:
    T_wc = np.asarray(T_wc, dtype=np.float64)
    x, y, z, w = Rotation.from_matrix(T_wc[:3, :3]).as_quat()
    t = T_wc[:3, 3]
    return {"header": header, "child_frame_id": CAMERA_FRAME,
            "transform": {"translation": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
                          "rotation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}}


def frame_messages(frame: T.Frame) -> list[tuple[str, dict[str, Any]]]:
    """Camera messages for other tools plus ``FrameInfo`` with what they cannot hold exactly."""
    rgb = np.asarray(frame.rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"frame.rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    depth = np.asarray(frame.depth)
    if depth.dtype not in (np.float32, np.float64):
        raise InputError(f"frame.depth must be float32 metres, got {depth.dtype}")
    cam = header(frame.stamp, CAMERA_FRAME)
    mm = depth_to_mm(depth)
    out = [(TOPIC_RGB, image_msg(rgb, "rgb8", cam)), (TOPIC_DEPTH, image_msg(mm, "16UC1", cam))]
    exact = depth_from_mm(mm).astype(depth.dtype)
    if depth.dtype != np.float32 or not np.array_equal(
            exact.view(np.uint8), np.ascontiguousarray(depth).view(np.uint8)):
        # depth not on the millimetre grid: keep the exact values too, so a replay stays exact
        out.append((TOPIC_DEPTH_EXACT, image_msg(depth, "32FC1" if depth.dtype == np.float32
                                                  else "64FC1", cam)))
    out.append((TOPIC_INFO, _camera_info(frame, cam)))
    if frame.T_world_camera is not None:
        out.append((TOPIC_POSE, _pose(frame.T_world_camera, header(frame.stamp, WORLD_FRAME))))
    empty = image_msg(np.zeros((0, 0), np.int32), "32SC1", cam)
    out.append((TOPIC_FRAME, {
        "header": cam, "stamp": float(frame.stamp),
        "has_pose": frame.T_world_camera is not None,
        "t_world_camera": _f64(frame.T_world_camera if frame.T_world_camera is not None
                               else np.zeros((4, 4))),
        "has_gt_body": frame.gt_body is not None,
        "gt_body": image_msg(frame.gt_body, "32SC1", cam) if frame.gt_body is not None else empty,
        "has_gt_part": frame.gt_part is not None,
        "gt_part": image_msg(frame.gt_part, "32SC1", cam) if frame.gt_part is not None else empty,
        # external instance masks travel as an extra only when present, so frames without them
        # (every simulated one) are written byte for byte as before
        "extra_json": _extras(frame, _FRAME_FIELDS | ({"masks"} if frame.masks is None
                                                      else set())),
    }))
    return out


def frame_from_messages(msgs: dict[str, Any]) -> T.Frame:
    info = msgs[TOPIC_FRAME]
    if TOPIC_DEPTH_EXACT in msgs:
        depth = image_array(msgs[TOPIC_DEPTH_EXACT])
    else:
        depth = depth_from_mm(image_array(msgs[TOPIC_DEPTH]))
    return T.Frame(
        rgb=image_array(msgs[TOPIC_RGB]), depth=depth,
        K=np.array(msgs[TOPIC_INFO].k, dtype=np.float64).reshape(3, 3),
        T_world_camera=(np.array(info.t_world_camera, dtype=np.float64).reshape(4, 4)
                        if info.has_pose else None),
        stamp=float(info.stamp),
        gt_body=image_array(info.gt_body) if info.has_gt_body else None,
        gt_part=image_array(info.gt_part) if info.has_gt_part else None,
        **_extra_kwargs(T.Frame, info.extra_json))
