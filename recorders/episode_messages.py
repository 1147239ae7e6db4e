"""The mapping between the pipeline's dataclasses and the recording's ROS 2 messages, both ways.

One module holds both directions so that the writer and the reader cannot drift apart: every field
of every ``types`` dataclass is either mapped to a typed message field or, if this schema version has
no slot for it (a field someone added later), carried in the message's ``extra_json``. Arrays that a
replay compares bit for bit go as typed float64/int arrays or raw little-endian bytes, never through
a lossy conversion; the only lossy encodings (16UC1 depth, the quaternion pose) are for other tools
and have an exact twin next to them. Depth uses ``objcomp_replay.depth_codec``, the quantisation
the episode loop applies before perception, so the 16UC1 image alone is exact for simulated frames.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from objcomp_replay import types as T
from objcomp_replay.depth_codec import depth_from_mm, depth_to_mm
from objcomp_replay.errors import InputError, RecordingError
from recorders import tagged_json
from recorders.msgs import SCHEMA_VERSION

# topic -> ROS 2 type, in the order the messages of one step are written
TOPIC_CONFIG = "/objcomp/episode_config"
TOPIC_RGB = "/camera/color/image_raw"
TOPIC_DEPTH = "/camera/depth/image_raw"
TOPIC_DEPTH_EXACT = "/camera/depth/image_exact"
TOPIC_INFO = "/camera/color/camera_info"
TOPIC_POSE = "/camera/pose"
TOPIC_FRAME = "/objcomp/frame"
TOPIC_PATCHES = "/objcomp/patches"
TOPIC_CONNECTIONS = "/objcomp/connections"
TOPIC_BELIEF = "/objcomp/belief"
TOPIC_HYPOTHESES = "/objcomp/hypotheses"
TOPIC_ACTION_VALUES = "/objcomp/action_values"
TOPIC_DECISION = "/objcomp/decision"
TOPIC_OUTCOME = "/objcomp/outcome"
TOPIC_HISTORY = "/objcomp/history"
TOPIC_SIM_STATE = "/objcomp/sim_state"
TOPIC_STEP_INFO = "/objcomp/step_info"
TOPIC_STEP_END = "/objcomp/step_end"
TOPIC_SUMMARY = "/objcomp/episode_summary"

TOPIC_TYPES: dict[str, str] = {
    TOPIC_CONFIG: "objcomp_msgs/msg/EpisodeConfig",
    TOPIC_RGB: "sensor_msgs/msg/Image",
    TOPIC_DEPTH: "sensor_msgs/msg/Image",
    TOPIC_DEPTH_EXACT: "sensor_msgs/msg/Image",
    TOPIC_INFO: "sensor_msgs/msg/CameraInfo",
    TOPIC_POSE: "geometry_msgs/msg/TransformStamped",
    TOPIC_FRAME: "objcomp_msgs/msg/FrameInfo",
    TOPIC_PATCHES: "objcomp_msgs/msg/Patches",
    TOPIC_CONNECTIONS: "objcomp_msgs/msg/Connections",
    TOPIC_BELIEF: "objcomp_msgs/msg/Belief",
    TOPIC_HYPOTHESES: "objcomp_msgs/msg/Hypotheses",
    TOPIC_ACTION_VALUES: "objcomp_msgs/msg/ActionValues",
    TOPIC_DECISION: "objcomp_msgs/msg/Decision",
    TOPIC_OUTCOME: "objcomp_msgs/msg/Outcome",
    TOPIC_HISTORY: "objcomp_msgs/msg/GraspHistory",
    TOPIC_SIM_STATE: "objcomp_msgs/msg/SimState",
    TOPIC_STEP_INFO: "objcomp_msgs/msg/StepInfo",
    TOPIC_STEP_END: "objcomp_msgs/msg/StepEnd",
    TOPIC_SUMMARY: "objcomp_msgs/msg/EpisodeSummary",
}

WORLD_FRAME = "world"
CAMERA_FRAME = "camera_color_optical_frame"


# ---------------------------------------------------------------- small helpers

def _stamp(seconds: float) -> dict[str, int]:
    if not math.isfinite(seconds) or seconds < 0:
        seconds = 0.0
    sec = int(math.floor(seconds))
    nsec = min(int(round((seconds - sec) * 1e9)), 999_999_999)
    return {"sec": sec, "nanosec": nsec}


def header(seconds: float, frame_id: str = WORLD_FRAME) -> dict[str, Any]:
    """A ``std_msgs/Header`` dict stamped with sim (or sensor) time, never wall clock."""
    return {"stamp": _stamp(seconds), "frame_id": frame_id}


_IMAGE_ENCODINGS = {  # encoding -> (dtype, channels)
    "rgb8": (np.dtype(np.uint8), 3),
    "16UC1": (np.dtype("<u2"), 1),
    "32SC1": (np.dtype("<i4"), 1),
    "32FC1": (np.dtype("<f4"), 1),
    "64FC1": (np.dtype("<f8"), 1),
}


def image_msg(array: np.ndarray, encoding: str, header: dict[str, Any]) -> dict[str, Any]:
    """A ``sensor_msgs/Image`` dict; the array is cast to the encoding's little-endian dtype."""
    dtype, channels = _IMAGE_ENCODINGS[encoding]
    arr = np.ascontiguousarray(array, dtype=dtype)
    h, w = arr.shape[:2]
    return {"header": header, "height": h, "width": w, "encoding": encoding, "is_bigendian": 0,
            "step": w * channels * dtype.itemsize, "data": arr.tobytes()}


def image_array(msg: Any) -> np.ndarray:
    """Inverse of :func:`image_msg` (a fresh, writable array)."""
    if msg.encoding not in _IMAGE_ENCODINGS:
        raise RecordingError(f"unsupported image encoding {msg.encoding!r}")
    dtype, channels = _IMAGE_ENCODINGS[msg.encoding]
    if msg.is_bigendian:
        dtype = dtype.newbyteorder(">")
    arr = np.frombuffer(bytes(msg.data), dtype=dtype)
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    if arr.size != int(np.prod(shape)):
        raise RecordingError(f"image of {msg.height}x{msg.width} {msg.encoding} has {arr.size} values")
    return arr.reshape(shape).astype(dtype.newbyteorder("="), copy=True)


def _f64(values: Any) -> list[float]:
    return np.asarray(values, dtype=np.float64).ravel().tolist()


def _i64(values: Any) -> list[int]:
    return np.asarray(values, dtype=np.int64).ravel().tolist()


def _extras(obj: Any, mapped: set[str]) -> str:
    """Tagged JSON of the dataclass fields this schema version has no typed slot for."""
    extra = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.name not in mapped}
    return tagged_json.dumps(extra, type(obj).__name__) if extra else ""


def _extra_kwargs(cls: type, text: str) -> dict[str, Any]:
    """Extra fields read back; ones the running code's dataclass lacks are dropped."""
    extra = tagged_json.loads(text) or {}
    known = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in extra.items() if k in known}


def _mapped(cls: type, *names: str) -> set[str]:
    """The field names given, checked against the dataclass so a rename fails loudly in tests."""
    known = {f.name for f in dataclasses.fields(cls)}
    missing = set(names) - known
    if missing:
        raise AssertionError(f"{cls.__name__} has no fields {sorted(missing)}")
    return set(names)


def _timings_fields(timings: dict[str, float]) -> tuple[list[str], list[float]]:
    return [str(k) for k in timings], [float(v) for v in timings.values()]


def _check_int64(name: str, value: int) -> int:
    value = int(value)
    if not -(1 << 63) <= value < (1 << 63):
        raise InputError(f"{name} = {value} does not fit a signed 64-bit integer")
    return value


# ---------------------------------------------------------------- episode config and summary

_CONFIG_FIELDS = _mapped(T.EpisodeConfig, "task", "method", "suite", "scene_index", "seed",
                         "max_steps", "width", "height", "camera_noise", "mcmc", "planner",
                         "software_version")


def config_msg(config: T.EpisodeConfig) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION, "software_version": str(config.software_version),
        "task": str(config.task), "method": str(config.method), "suite": str(config.suite),
        "scene_index": _check_int64("scene_index", config.scene_index),
        "seed": _check_int64("seed", config.seed), "max_steps": int(config.max_steps),
        "width": int(config.width), "height": int(config.height),
        "camera_noise": bool(config.camera_noise),
        "mcmc_json": tagged_json.dumps(config.mcmc, "config.mcmc"), "planner_json": tagged_json.dumps(config.planner, "config.planner"),
        "extra_json": _extras(config, _CONFIG_FIELDS),
    }


def config_from_msg(msg: Any) -> T.EpisodeConfig:
    return T.EpisodeConfig(
        task=msg.task, method=msg.method, suite=msg.suite, scene_index=int(msg.scene_index),
        seed=int(msg.seed), max_steps=int(msg.max_steps), width=int(msg.width),
        height=int(msg.height), camera_noise=bool(msg.camera_noise),
        mcmc=tagged_json.loads(msg.mcmc_json) or {}, planner=tagged_json.loads(msg.planner_json) or {},
        software_version=msg.software_version, **_extra_kwargs(T.EpisodeConfig, msg.extra_json))


def summary_msg(summary: dict[str, Any], n_steps: int, total_reward: float,
                stamp: float) -> dict[str, Any]:
    return {"header": header(stamp), "schema_version": SCHEMA_VERSION, "n_steps": int(n_steps),
            "total_reward": float(total_reward), "summary_json": tagged_json.dumps(dict(summary), "summary")}


# ---------------------------------------------------------------- frame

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
        "extra_json": _extras(frame, _FRAME_FIELDS),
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


# ---------------------------------------------------------------- percept

_PATCH_FIELDS = _mapped(T.Patch, "index", "n_pixels", "points", "centroid", "normal", "mean_rgb",
                        "p_red", "area_m2", "occlusion", "bbox", "group")
_PERCEPT_FIELDS = _mapped(T.Percept, "patch_labels", "patches", "pair_prob", "edges",
                          "T_world_camera", "occluded_edges", "boundary_pixels",
                          "occluding_pixels", "timings")
_POINT_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("patch", "<i4")])
_POINT_FIELDS = [{"name": "x", "offset": 0, "datatype": 8, "count": 1},
                 {"name": "y", "offset": 8, "datatype": 8, "count": 1},
                 {"name": "z", "offset": 16, "datatype": 8, "count": 1},
                 {"name": "patch", "offset": 24, "datatype": 5, "count": 1}]


def _patch_cloud(patches: list[T.Patch], header: dict[str, Any]) -> dict[str, Any]:
    """Every patch's points as one float64 PointCloud2 (exact, and viewable in other tools)."""
    clouds = [np.asarray(p.points, dtype=np.float64).reshape(-1, 3) for p in patches]
    n = sum(len(c) for c in clouds)
    pts = np.empty(n, dtype=_POINT_DTYPE)
    at = 0
    for p, c in zip(patches, clouds):
        pts["x"][at:at + len(c)], pts["y"][at:at + len(c)], pts["z"][at:at + len(c)] = c.T
        pts["patch"][at:at + len(c)] = p.index
        at += len(c)
    return {"header": header, "height": 1, "width": n, "fields": _POINT_FIELDS,
            "is_bigendian": False, "point_step": _POINT_DTYPE.itemsize,
            "row_step": _POINT_DTYPE.itemsize * n, "data": pts.tobytes(), "is_dense": True}


def _optional_counts(arr: np.ndarray | None) -> tuple[bool, str, list[int]]:
    if arr is None:
        return False, "", []
    a = np.asarray(arr)
    return True, a.dtype.str, _i64(a)


def percept_messages(percept: T.Percept, stamp: float) -> list[tuple[str, dict[str, Any]]]:
    hdr = header(stamp, CAMERA_FRAME)
    n = percept.n_patches
    pair_prob = np.asarray(percept.pair_prob, dtype=np.float64)
    if pair_prob.shape != (n, n):
        raise InputError(f"pair_prob has shape {pair_prob.shape} for {n} patches")
    patches = [{
        "index": int(p.index), "n_pixels": int(p.n_pixels),
        "n_points": int(np.asarray(p.points).reshape(-1, 3).shape[0]),
        "centroid": _f64(p.centroid), "normal": _f64(p.normal), "mean_rgb": _f64(p.mean_rgb),
        "p_red": float(p.p_red), "area_m2": float(p.area_m2), "occlusion": float(p.occlusion),
        "bbox": [int(b) for b in p.bbox], "group": int(p.group),
        "extra_json": _extras(p, _PATCH_FIELDS),
    } for p in percept.patches]
    has_b, b_dtype, b_vals = _optional_counts(percept.boundary_pixels)
    has_o, o_dtype, o_vals = _optional_counts(percept.occluding_pixels)
    return [
        (TOPIC_PATCHES, {
            "header": hdr, "labels": image_msg(percept.patch_labels, "32SC1", hdr),
            "patches": patches, "points": _patch_cloud(percept.patches, header(stamp)),
            "t_world_camera": _f64(percept.T_world_camera),
            "timings_json": tagged_json.dumps(percept.timings, "percept.timings"),
            "extra_json": _extras(percept, _PERCEPT_FIELDS),
        }),
        (TOPIC_CONNECTIONS, {
            "header": hdr, "n_patches": n, "pair_prob": _f64(pair_prob),
            "edges": _i64(percept.edges), "occluded_edges": _i64(percept.occluded_edges),
            "has_boundary_pixels": has_b, "boundary_pixels_dtype": b_dtype, "boundary_pixels": b_vals,
            "has_occluding_pixels": has_o, "occluding_pixels_dtype": o_dtype,
            "occluding_pixels": o_vals,
        }),
    ]


def _counts_back(has: bool, dtype: str, values: list[int], n: int) -> np.ndarray | None:
    if not has:
        return None
    return np.array(values, dtype=np.int64).astype(np.dtype(dtype)).reshape(n, n + 1)


def percept_from_messages(msgs: dict[str, Any]) -> T.Percept:
    pm, cm = msgs[TOPIC_PATCHES], msgs[TOPIC_CONNECTIONS]
    cloud = np.frombuffer(bytes(pm.points.data), dtype=_POINT_DTYPE)
    xyz = np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1)
    patches, at = [], 0
    for p in pm.patches:
        k = int(p.n_points)
        patches.append(T.Patch(
            index=int(p.index), n_pixels=int(p.n_pixels), points=xyz[at:at + k].copy(),
            centroid=np.array(p.centroid, dtype=np.float64), normal=np.array(p.normal, dtype=np.float64),
            mean_rgb=np.array(p.mean_rgb, dtype=np.float64), p_red=float(p.p_red),
            area_m2=float(p.area_m2), occlusion=float(p.occlusion),
            bbox=tuple(int(b) for b in p.bbox), group=int(p.group),
            **_extra_kwargs(T.Patch, p.extra_json)))
        at += k
    if at != len(xyz):
        raise RecordingError(f"patch table counts {at} points, the cloud holds {len(xyz)}")
    n = int(cm.n_patches)
    return T.Percept(
        patch_labels=image_array(pm.labels), patches=patches,
        pair_prob=np.array(cm.pair_prob, dtype=np.float64).reshape(n, n),
        edges=np.array(cm.edges, dtype=np.int64).reshape(-1, 2),
        T_world_camera=np.array(pm.t_world_camera, dtype=np.float64).reshape(4, 4),
        occluded_edges=np.array(cm.occluded_edges, dtype=np.int64).reshape(-1, 2),
        boundary_pixels=_counts_back(cm.has_boundary_pixels, cm.boundary_pixels_dtype,
                                     cm.boundary_pixels, n),
        occluding_pixels=_counts_back(cm.has_occluding_pixels, cm.occluding_pixels_dtype,
                                      cm.occluding_pixels, n),
        timings=tagged_json.loads(pm.timings_json) or {},
        **_extra_kwargs(T.Percept, pm.extra_json))


# ---------------------------------------------------------------- belief

_BELIEF_FIELDS = _mapped(T.Belief, "labels", "weights", "hypotheses", "composition_hypotheses",
                         "hypothesis_prob", "same_object", "stats", "seed", "degenerate",
                         "hidden_prob", "hidden_p_red")
_GRASP_FIELDS = _mapped(T.Grasp, "position", "yaw", "opening", "contacts", "hypothesis", "top_z")


def grasp_msg(g: T.Grasp | None) -> dict[str, Any]:
    if g is None:
        return {"position": [0.0] * 3, "yaw": 0.0, "opening": 0.0, "contacts": [0.0] * 6,
                "hypothesis": [], "top_z": 0.0, "extra_json": ""}
    return {"position": _f64(g.position), "yaw": float(g.yaw), "opening": float(g.opening),
            "contacts": _f64(g.contacts), "hypothesis": [int(i) for i in g.hypothesis],
            "top_z": float(g.top_z), "extra_json": _extras(g, _GRASP_FIELDS)}


def grasp_from_msg(m: Any) -> T.Grasp:
    return T.Grasp(position=np.array(m.position, dtype=np.float64), yaw=float(m.yaw),
                   opening=float(m.opening),
                   contacts=np.array(m.contacts, dtype=np.float64).reshape(2, 3),
                   hypothesis=tuple(int(i) for i in m.hypothesis), top_z=float(m.top_z),
                   **_extra_kwargs(T.Grasp, m.extra_json))


def _hypothesis_grasps(decision: T.Decision, n_hyp: int) -> list[T.Grasp | None]:
    """Per-hypothesis grasps (``Decision.hypothesis_grasps``), one slot per hypothesis; the chosen
    grasp fills its slot when the decision's maker gave no table."""
    out: list[T.Grasp | None] = [None] * n_hyp
    for h, g in (decision.hypothesis_grasps or {}).items():
        if 0 <= h < n_hyp:
            out[int(h)] = g
    if decision.grasp is not None and 0 <= decision.action.target < n_hyp \
            and out[decision.action.target] is None:
        out[decision.action.target] = decision.grasp
    return out


HYPOTHESIS_GRASPS_KEY = "hypothesis_grasps"  # where info_json carries Decision.hypothesis_grasps


def _info_with_grasps(d: T.Decision) -> dict[str, Any]:
    """``Decision.info`` as recorded: the per-hypothesis grasps ride last under their key."""
    if d.hypothesis_grasps is None:
        return d.info
    return {**d.info, HYPOTHESIS_GRASPS_KEY: d.hypothesis_grasps}


def _split_info(info: dict[str, Any]) -> tuple[dict[str, Any], dict[int, T.Grasp] | None]:
    """The recorded info back into (info, hypothesis_grasps)."""
    info = dict(info)
    raw = info.pop(HYPOTHESIS_GRASPS_KEY, None)
    if raw is None:
        return info, None
    if not isinstance(raw, dict) or not all(isinstance(g, T.Grasp) for g in raw.values()):
        raise RecordingError("decision.info hypothesis_grasps is not a table of grasps")
    return info, {int(h): g for h, g in raw.items()}


def belief_messages(belief: T.Belief, decision: T.Decision,
                    stamp: float) -> list[tuple[str, dict[str, Any]]]:
    hdr = header(stamp)
    labels = np.asarray(belief.labels)
    if labels.ndim != 2:
        raise InputError(f"belief.labels must be (C, n), got shape {labels.shape}")
    C, n = labels.shape
    H = len(belief.hypotheses)
    hyp_prob = np.asarray(belief.hypothesis_prob, dtype=np.float64).reshape(-1)
    hidden = (np.asarray(belief.hidden_prob, dtype=np.float64).reshape(-1)
              if belief.hidden_prob is not None else np.zeros(H))
    if len(hyp_prob) != H or len(hidden) != H:
        raise InputError(f"{H} hypotheses but {len(hyp_prob)} probabilities / {len(hidden)} hidden")
    grasps = _hypothesis_grasps(decision, H)
    members = [np.asarray(c) for c in belief.composition_hypotheses]
    offsets = np.cumsum([0] + [len(m) for m in members]).tolist()
    m_dtype = members[0].dtype.str if members else np.dtype(np.int64).str
    return [
        (TOPIC_BELIEF, {
            "header": hdr, "n_compositions": C, "n_patches": n,
            "labels": np.asarray(labels, dtype=np.int32).ravel().tolist(),
            "weights": _f64(belief.weights), "same_object": _f64(belief.same_object),
            "seed": _check_int64("belief.seed", belief.seed), "degenerate": bool(belief.degenerate),
            "entropy": float(belief.entropy()) if C else 0.0,
            "stats_json": tagged_json.dumps(belief.stats, "belief.stats"), "extra_json": _extras(belief, _BELIEF_FIELDS),
        }),
        (TOPIC_HYPOTHESES, {
            "header": hdr,
            "hypotheses": [{"patches": [int(i) for i in h], "probability": float(hyp_prob[k]),
                            "hidden_prob": float(hidden[k]), "has_grasp": grasps[k] is not None,
                            "grasp": grasp_msg(grasps[k])}
                           for k, h in enumerate(belief.hypotheses)],
            "composition_offsets": offsets,
            "composition_members": _i64(np.concatenate(members)) if members else [],
            "composition_members_dtype": m_dtype,
            "has_hidden_prob": belief.hidden_prob is not None,
            "has_hidden_p_red": belief.hidden_p_red is not None,
            "hidden_p_red": float(belief.hidden_p_red) if belief.hidden_p_red is not None else 0.0,
        }),
    ]


def belief_from_messages(msgs: dict[str, Any]) -> T.Belief:
    bm, hm = msgs[TOPIC_BELIEF], msgs[TOPIC_HYPOTHESES]
    C, n = int(bm.n_compositions), int(bm.n_patches)
    members = np.array(hm.composition_members, dtype=np.int64).astype(
        np.dtype(hm.composition_members_dtype))
    off = list(hm.composition_offsets)
    return T.Belief(
        labels=np.array(bm.labels, dtype=np.int32).reshape(C, n),
        weights=np.array(bm.weights, dtype=np.float64),
        hypotheses=[tuple(int(i) for i in h.patches) for h in hm.hypotheses],
        composition_hypotheses=[members[off[c]:off[c + 1]].copy() for c in range(len(off) - 1)],
        hypothesis_prob=np.array([h.probability for h in hm.hypotheses], dtype=np.float64),
        same_object=np.array(bm.same_object, dtype=np.float64).reshape(n, n),
        stats=tagged_json.loads(bm.stats_json) or {}, seed=int(bm.seed),
        degenerate=bool(bm.degenerate),
        hidden_prob=(np.array([h.hidden_prob for h in hm.hypotheses], dtype=np.float64)
                     if hm.has_hidden_prob else None),
        hidden_p_red=float(hm.hidden_p_red) if hm.has_hidden_p_red else None,
        **_extra_kwargs(T.Belief, bm.extra_json))


# ---------------------------------------------------------------- decision and outcome

_DECISION_FIELDS = _mapped(T.Decision, "method", "action", "value", "candidates", "values", "stop",
                           "grasp", "timings", "seed", "info", "hypothesis_grasps")
_OUTCOME_FIELDS = _mapped(T.Outcome, "success", "lifted_bodies", "destination", "reward",
                          "stopped", "sim_time")


def _action_msg(a: T.Action) -> dict[str, Any]:
    return {"kind": a.kind, "target": int(a.target), "destination": a.destination, "label": a.label}


def _action_from(m: Any) -> T.Action:
    return T.Action(kind=m.kind, target=int(m.target), destination=m.destination)


def decision_messages(d: T.Decision, stamp: float) -> list[tuple[str, dict[str, Any]]]:
    hdr = header(stamp)
    values = np.asarray(d.values, dtype=np.float64).reshape(-1)
    if len(values) != len(d.candidates):
        raise InputError(f"{len(d.candidates)} candidate actions but {len(values)} values")
    chosen = next((i for i, a in enumerate(d.candidates) if a == d.action), -1)
    stages, secs = _timings_fields(d.timings)
    return [
        (TOPIC_ACTION_VALUES, {"header": hdr, "method": d.method,
                               "candidates": [_action_msg(a) for a in d.candidates],
                               "values": values.tolist(), "chosen": chosen}),
        (TOPIC_DECISION, {
            "header": hdr, "method": d.method, "action": _action_msg(d.action),
            "value": float(d.value), "stop": bool(d.stop), "has_grasp": d.grasp is not None,
            "grasp": grasp_msg(d.grasp), "seed": _check_int64("decision.seed", d.seed),
            "timing_stages": stages, "timing_seconds": secs,
            "info_json": tagged_json.dumps(_info_with_grasps(d), "decision.info"), "extra_json": _extras(d, _DECISION_FIELDS),
        }),
    ]


def decision_from_messages(msgs: dict[str, Any]) -> T.Decision:
    av, dm = msgs[TOPIC_ACTION_VALUES], msgs[TOPIC_DECISION]
    info, grasps = _split_info(tagged_json.loads(dm.info_json) or {})
    return T.Decision(
        method=dm.method, action=_action_from(dm.action), value=float(dm.value),
        candidates=[_action_from(a) for a in av.candidates],
        values=np.array(av.values, dtype=np.float64), stop=bool(dm.stop),
        grasp=grasp_from_msg(dm.grasp) if dm.has_grasp else None,
        timings=dict(zip(dm.timing_stages, (float(s) for s in dm.timing_seconds))),
        seed=int(dm.seed), info=info, hypothesis_grasps=grasps,
        **_extra_kwargs(T.Decision, dm.extra_json))


def outcome_message(o: T.Outcome, stamp: float) -> tuple[str, dict[str, Any]]:
    return (TOPIC_OUTCOME, {
        "header": header(stamp), "success": bool(o.success),
        "lifted_bodies": [int(b) for b in o.lifted_bodies], "destination": o.destination,
        "reward": float(o.reward), "stopped": bool(o.stopped), "sim_time": float(o.sim_time),
        "extra_json": _extras(o, _OUTCOME_FIELDS)})


def outcome_from_msg(m: Any) -> T.Outcome:
    return T.Outcome(success=bool(m.success), lifted_bodies=[int(b) for b in m.lifted_bodies],
                     destination=m.destination, reward=float(m.reward), stopped=bool(m.stopped),
                     sim_time=float(m.sim_time), **_extra_kwargs(T.Outcome, m.extra_json))


# ---------------------------------------------------------------- history, sim state, step info

_RECORD_FIELDS = _mapped(T.GraspRecord, "step", "grasp", "success", "target_points", "occlusion",
                         "moved_points")
_STEP_FIELDS = _mapped(T.StepRecord, "step", "frame", "percept", "belief", "decision", "outcome",
                       "history", "seeds", "timings", "sim_state")


_XYZ_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8")])


def xyz_cloud(points: np.ndarray | None, header: dict[str, Any]) -> dict[str, Any]:
    """(k, 3) float64 points as a ``PointCloud2`` with float64 x, y, z (exact and compact)."""
    pts = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 3)
    data = np.ascontiguousarray(pts, dtype="<f8").tobytes()
    return {"header": header, "height": 1, "width": len(pts), "fields": _POINT_FIELDS[:3],
            "is_bigendian": False, "point_step": _XYZ_DTYPE.itemsize,
            "row_step": _XYZ_DTYPE.itemsize * len(pts), "data": data, "is_dense": True}


def xyz_points(msg: Any) -> np.ndarray:
    """Inverse of :func:`xyz_cloud`; also reads schema version 1's row-major float64[] form."""
    if isinstance(msg, (list, tuple)):
        return np.array(msg, dtype=np.float64).reshape(-1, 3)
    cloud = np.frombuffer(bytes(msg.data), dtype=_XYZ_DTYPE)
    return np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1).reshape(-1, 3)


def history_message(history: list[T.GraspRecord], stamp: float) -> tuple[str, dict[str, Any]]:
    hdr = header(stamp)
    return (TOPIC_HISTORY, {"header": hdr, "records": [{
        "step": int(r.step), "grasp": grasp_msg(r.grasp), "success": bool(r.success),
        "target_points": xyz_cloud(r.target_points, hdr), "occlusion": float(r.occlusion),
        "has_moved_points": r.moved_points is not None,
        "moved_points": xyz_cloud(r.moved_points, hdr),
        "extra_json": _extras(r, _RECORD_FIELDS)} for r in history]})


def history_from_msg(m: Any) -> list[T.GraspRecord]:
    return [T.GraspRecord(
        step=int(r.step), grasp=grasp_from_msg(r.grasp), success=bool(r.success),
        target_points=xyz_points(r.target_points), occlusion=float(r.occlusion),
        moved_points=xyz_points(r.moved_points) if r.has_moved_points else None,
        **_extra_kwargs(T.GraspRecord, r.extra_json)) for r in m.records]


def sim_state_message(state: np.ndarray | None, stamp: float) -> tuple[str, dict[str, Any]]:
    if state is None:
        return (TOPIC_SIM_STATE, {"header": header(stamp), "has_state": False, "dtype": "",
                                  "shape": [], "data": b""})
    a = np.asarray(state)
    if a.dtype.hasobject:
        raise InputError("sim_state must be a numeric array, not an object array")
    le = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<"), copy=False)
    return (TOPIC_SIM_STATE, {"header": header(stamp), "has_state": True, "dtype": le.dtype.str,
                              "shape": list(le.shape), "data": le.tobytes()})


def sim_state_from_msg(m: Any) -> np.ndarray | None:
    if not m.has_state:
        return None
    dtype = np.dtype(m.dtype)
    return np.frombuffer(bytes(m.data), dtype=dtype).reshape(list(m.shape)).astype(
        dtype.newbyteorder("="), copy=True)


def step_info_message(record: T.StepRecord, stamp: float) -> tuple[str, dict[str, Any]]:
    stages, secs = _timings_fields(record.timings)
    return (TOPIC_STEP_INFO, {
        "header": header(stamp), "step": int(record.step),
        "seed_stages": [str(k) for k in record.seeds],
        "seed_values": [_check_int64(f"seeds[{k!r}]", v) for k, v in record.seeds.items()],
        "timing_stages": stages, "timing_seconds": secs,
        "extra_json": _extras(record, _STEP_FIELDS)})


# ---------------------------------------------------------------- whole steps

def step_messages(record: T.StepRecord) -> list[tuple[str, dict[str, Any]]]:
    """Every message of one step in writing order, the ``StepEnd`` marker excluded."""
    stamp = float(record.frame.stamp)
    msgs = frame_messages(record.frame)
    msgs += percept_messages(record.percept, stamp)
    msgs += belief_messages(record.belief, record.decision, stamp)
    msgs += decision_messages(record.decision, stamp)
    if record.outcome is not None:
        msgs.append(outcome_message(record.outcome, stamp))
    msgs.append(history_message(record.history, stamp))
    msgs.append(sim_state_message(record.sim_state, stamp))
    msgs.append(step_info_message(record, stamp))
    return msgs


REQUIRED_STEP_TOPICS = (TOPIC_RGB, TOPIC_DEPTH, TOPIC_INFO, TOPIC_FRAME, TOPIC_PATCHES,
                        TOPIC_CONNECTIONS, TOPIC_BELIEF, TOPIC_HYPOTHESES, TOPIC_ACTION_VALUES,
                        TOPIC_DECISION, TOPIC_HISTORY, TOPIC_SIM_STATE, TOPIC_STEP_INFO)


def step_from_messages(msgs: dict[str, Any]) -> T.StepRecord:
    """Rebuild a ``StepRecord`` from the decoded messages of one complete step, keyed by topic."""
    missing = [t for t in REQUIRED_STEP_TOPICS if t not in msgs]
    if missing:
        raise RecordingError(f"step lacks the messages {', '.join(missing)}")
    si = msgs[TOPIC_STEP_INFO]
    return T.StepRecord(
        step=int(si.step), frame=frame_from_messages(msgs), percept=percept_from_messages(msgs),
        belief=belief_from_messages(msgs), decision=decision_from_messages(msgs),
        outcome=outcome_from_msg(msgs[TOPIC_OUTCOME]) if TOPIC_OUTCOME in msgs else None,
        history=history_from_msg(msgs[TOPIC_HISTORY]),
        seeds=dict(zip(si.seed_stages, (int(v) for v in si.seed_values))),
        timings=dict(zip(si.timing_stages, (float(s) for s in si.timing_seconds))),
        sim_state=sim_state_from_msg(msgs[TOPIC_SIM_STATE]),
        **_extra_kwargs(T.StepRecord, si.extra_json))
