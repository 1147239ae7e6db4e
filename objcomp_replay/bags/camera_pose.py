"""A fixed camera pose for a whole bag, read from a small file the user writes by hand.

A robot with a calibrated, static camera knows T_world_camera once; giving it spares perception
the per-frame table-plane estimate and puts every frame in the robot's world frame (z up, table
top at z = 0, as the rest of the toolkit assumes).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from objcomp_replay.bags.messages import pose_matrix
from objcomp_replay.errors import BagError, InputError

RIGID_TOLERANCE = 1e-4


def validate_rigid(T: np.ndarray, source: str) -> np.ndarray:
    """A 4x4 float64 rigid transform, or an InputError naming what is wrong with it."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{source}: a camera pose must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if (not np.allclose(T[3], [0, 0, 0, 1], atol=RIGID_TOLERANCE)
            or not np.allclose(R @ R.T, np.eye(3), atol=RIGID_TOLERANCE)
            or np.linalg.det(R) < 0):
        raise InputError(f"{source}: the camera pose is not a rigid transform (rotation must be "
                         "orthonormal with determinant 1, last row 0 0 0 1)")
    return T


def load_camera_pose(path: Path | str) -> np.ndarray:
    """T_world_camera from ``.json`` (``{"T_world_camera": 4x4}`` or ``{"translation": [x, y, z],
    "rotation_xyzw": [x, y, z, w]}``) or any other file as 4 whitespace-separated rows of 4 numbers.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"camera pose file {path} is a folder")
    if not path.is_file():
        raise FileNotFoundError(f"camera pose file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text file ({exc})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a JSON object")
        if "T_world_camera" in data:
            try:
                T = np.asarray(data["T_world_camera"], dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"{path}: 'T_world_camera' must be 4 rows of 4 numbers") from None
        elif "translation" in data and "rotation_xyzw" in data:
            try:
                T = pose_matrix(data["translation"], data["rotation_xyzw"])
            except BagError as exc:
                raise InputError(f"{path}: {exc}") from None
        else:
            raise InputError(f"{path}: expected key 'T_world_camera' or keys 'translation' and "
                             "'rotation_xyzw'")
    else:
        try:
            T = np.array([[float(v) for v in line.split()] for line in text.splitlines()
                          if line.strip() and not line.lstrip().startswith("#")])
        except ValueError:
            raise InputError(f"{path}: expected 4 rows of 4 numbers") from None
    return validate_rigid(T, str(path))
