"""Pixel geometry shared by perception, the recorders and the evaluation code.

A leaf (numpy only): the Rerun recorder draws point clouds and patch labels with these, and a
recorder must not import perception (``pyproject.toml``'s import contracts; importing perception
loads its whole pipeline). Perception uses the same functions, so there is one implementation.
"""

from __future__ import annotations

import numpy as np


def backproject(u: np.ndarray, v: np.ndarray, z: np.ndarray, K: np.ndarray,
                dtype: type = np.float64) -> np.ndarray:
    """Pinhole back-projection, the one implementation: pixels (u right, v down) at range z (m)
    -> camera-frame points (..., 3) in OpenCV axes, x = (u - cx) / fx * z, y = (v - cy) / fy * z.

    ``u``, ``v`` and ``z`` broadcast against each other; the ray factors are computed in
    ``dtype`` (float32 for whole images, as perception always did).
    """
    fx, fy, cx, cy = (dtype(K[0, 0]), dtype(K[1, 1]), dtype(K[0, 2]), dtype(K[1, 2]))
    x = (np.asarray(u, dtype) - cx) / fx * z
    y = (np.asarray(v, dtype) - cy) / fy * z
    x, y, z = np.broadcast_arrays(x, y, z)
    return np.stack([x, y, z], axis=-1).astype(dtype, copy=False)


def pixel_centroids(labels: np.ndarray, n: int) -> np.ndarray:
    """(n, 2) mean (u, v) image position of each patch's pixels."""
    v, u = np.nonzero(labels >= 0)
    lab = labels[v, u]
    cnt = np.maximum(np.bincount(lab, minlength=n), 1)
    return np.stack([np.bincount(lab, u, n) / cnt, np.bincount(lab, v, n) / cnt], axis=1)
