"""Helpers every message codec shares: stamps and headers, images, typed arrays, and the
``extra_json`` slot that carries dataclass fields this schema version has no typed field for."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from objcomp_replay.errors import InputError, RecordingError
from recorders import tagged_json
from recorders.topics import WORLD_FRAME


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
