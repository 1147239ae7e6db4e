"""Codec of a ``types.Percept``: the patch table, its point cloud and the candidate connections."""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay import types as T
from objcomp_replay.errors import InputError, RecordingError
from recorders import tagged_json
from recorders.codecs.common import (_extra_kwargs, _extras, _f64, _i64, _mapped, header,
                                     image_array, image_msg)
from recorders.topics import CAMERA_FRAME, TOPIC_CONNECTIONS, TOPIC_PATCHES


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
