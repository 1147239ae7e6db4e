"""Depth as whole millimetres: what a Kinect delivers and what the MCAP stores (16UC1).

The episode loop quantises simulated depth to millimetres *before* perception, so the recorded
frame is bit for bit what perception saw and a replay can re-run perception exactly. Both
directions live here so the recorder, the reader and the loop cannot drift apart.
"""

from __future__ import annotations

import numpy as np

_MM_PER_M = np.float32(1000.0)
MAX_MM = 65535


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Metres (float, 0 or NaN = invalid) to uint16 millimetres (0 = invalid, far values clipped)."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.rint(d * 1000.0), 0.0)
    return np.clip(mm, 0, MAX_MM).astype(np.uint16)


def depth_from_mm(depth_mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres to float32 metres, the inverse of ``depth_to_mm`` on its image."""
    return np.asarray(depth_mm, dtype=np.uint16).astype(np.float32) / _MM_PER_M


def quantise_depth(depth_m: np.ndarray) -> np.ndarray:
    """Round-trip metres through millimetres, as a Kinect (and the recording) would."""
    return depth_from_mm(depth_to_mm(depth_m))
