"""Codec of the grasp history, the simulator state and the step info of one step."""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay import types as T
from objcomp_replay.errors import InputError
from recorders.codecs.belief import grasp_from_msg, grasp_msg
from recorders.codecs.common import (_check_int64, _extra_kwargs, _extras, _mapped, _timings_fields,
                                     header)
from recorders.codecs.percept import _POINT_FIELDS
from recorders.topics import TOPIC_HISTORY, TOPIC_SIM_STATE, TOPIC_STEP_INFO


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
