"""JSON that round-trips the free-form parts of a step exactly (stats, info, timings, summaries).

Plain ``json`` would turn arrays into lists, tuples into lists, numpy scalars into Python numbers
and dataclasses into errors, so a replay comparing ``belief.stats`` or ``decision.info`` bit for bit
would see differences the pipeline never made. Each such value is written as a one-key object
whose key names its type; floats use ``repr`` (shortest exact form), NaN/inf included.
"""

from __future__ import annotations

import base64
import dataclasses
import json
from typing import Any

import numpy as np

from objcomp_replay import types as _types
from objcomp_replay.errors import InputError, RecordingError

_TAGS = ("__nd__", "__np__", "__tuple__", "__dc__", "__dict__", "__bytes__")


def _encode(value: Any, where: str = "value") -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int) and not isinstance(value, np.integer):
        return value
    if isinstance(value, float) and not isinstance(value, np.floating):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            return {"__nd__": {"dtype": "object", "shape": list(value.shape),
                               "items": [_encode(v, f"{where}[{i}]") for i, v in enumerate(value.ravel().tolist())]}}
        le = np.ascontiguousarray(value).astype(value.dtype.newbyteorder("<"), copy=False)
        return {"__nd__": {"dtype": le.dtype.str, "shape": list(le.shape),
                           "b64": base64.b64encode(le.tobytes()).decode("ascii")}}
    if isinstance(value, np.generic):
        return {"__np__": {"dtype": value.dtype.str, "b64": base64.b64encode(
            np.asarray(value).astype(value.dtype.newbyteorder("<")).tobytes()).decode("ascii")}}
    if isinstance(value, bytes):
        return {"__bytes__": base64.b64encode(value).decode("ascii")}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value) and not (len(value) == 1 and next(iter(value)) in _TAGS):
            return {k: _encode(v, f"{where}[{k!r}]") for k, v in value.items()}
        return {"__dict__": [[_encode(k, f"{where} key"), _encode(v, f"{where}[{k!r}]")]
                             for k, v in value.items()]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if getattr(_types, cls.__name__, None) is not cls:
            raise InputError(f"cannot record {where}: dataclass {cls.__qualname__} is not one of "
                             "objcomp_replay.types")
        return {"__dc__": {"type": cls.__name__, "fields": {
            f.name: _encode(getattr(value, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(value)}}}
    raise InputError(f"cannot record {where}: a {type(value).__qualname__} has no exact encoding "
                     "(use numbers, strings, arrays, lists, tuples, dicts or objcomp_replay.types)")


def _decode(value: Any) -> Any:
    if isinstance(value, list):
        return [_decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    if len(value) == 1:
        (tag, body), = value.items()
        if tag == "__nd__":
            if body["dtype"] == "object":
                out = np.empty(len(body["items"]), dtype=object)
                out[:] = [_decode(v) for v in body["items"]]
                return out.reshape(body["shape"])
            raw = base64.b64decode(body["b64"])
            return np.frombuffer(raw, dtype=np.dtype(body["dtype"])).reshape(body["shape"]).copy()
        if tag == "__np__":
            return np.frombuffer(base64.b64decode(body["b64"]), dtype=np.dtype(body["dtype"]))[0]
        if tag == "__bytes__":
            return base64.b64decode(body)
        if tag == "__tuple__":
            return tuple(_decode(v) for v in body)
        if tag == "__dict__":
            return {_decode(k): _decode(v) for k, v in body}
        if tag == "__dc__":
            cls = getattr(_types, body["type"], None)
            if cls is None or not dataclasses.is_dataclass(cls):
                raise RecordingError(f"recording holds an unknown type {body['type']!r}")
            known = {f.name for f in dataclasses.fields(cls)}
            kwargs = {k: _decode(v) for k, v in body["fields"].items() if k in known}
            return cls(**kwargs)
    return {k: _decode(v) for k, v in value.items()}


def dumps(value: Any, where: str = "value") -> str:
    """Serialise ``value`` so that :func:`loads` gives back equal types and bit-identical numbers.

    ``where`` names the value in the ``InputError`` raised for something it cannot encode.
    """
    return json.dumps(_encode(value, where), separators=(",", ":"), allow_nan=True)


def loads(text: str) -> Any:
    """Inverse of :func:`dumps`; an empty string reads as ``None``."""
    if not text:
        return None
    try:
        return _decode(json.loads(text))
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f"recording holds malformed JSON data: {exc}") from exc
