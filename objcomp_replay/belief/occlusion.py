"""Occlusion of an object hypothesis (a set of patches), for the grasp-success model.

A hypothesis's image boundary is the boundary of its patches towards everything outside the
set; boundary between two of its own patches is interior and does not count. Its occlusion is the
share of that outer boundary where the neighbour is nearer to the camera (the project's reading
of the paper's occlusion term, see docs/method-notes.md).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..errors import InputError
from ..types import Percept


def hypothesis_occlusion(percept: Percept, patch_set: Iterable[int]) -> float:
    """Occluding boundary pixels towards the outside of ``patch_set`` / all its outer boundary pixels.

    Uses ``Percept.boundary_pixels`` and ``Percept.occluding_pixels`` ((n, n + 1) counts, last
    column = no patch). When a percept lacks them, the patches' own ``occlusion`` figures are
    averaged weighted by pixel count (which counts interior boundaries too, so it overstates the
    occlusion of multi-patch hypotheses); an empty outer boundary gives 0.
    """
    idx = np.unique(np.asarray(list(patch_set), dtype=np.int64))
    n = percept.n_patches
    if idx.size == 0:
        raise InputError("a hypothesis needs at least one patch")
    if idx.min() < 0 or idx.max() >= n:
        raise InputError(f"hypothesis refers to patches outside 0..{n - 1}")
    B, O = percept.boundary_pixels, percept.occluding_pixels
    if B is None or O is None:
        px = np.array([max(percept.patches[i].n_pixels, 1) for i in idx], np.float64)
        occ = np.array([percept.patches[i].occlusion for i in idx], np.float64)
        return float((px * occ).sum() / px.sum())
    B = np.asarray(B)
    O = np.asarray(O)
    if B.shape != (n, n + 1) or O.shape != (n, n + 1):
        raise InputError(f"boundary/occluding pixel tables must be ({n}, {n + 1}), "
                         f"got {B.shape} and {O.shape}")
    outside = np.ones(n + 1, bool)
    outside[idx] = False
    boundary = float(B[idx][:, outside].sum())
    if boundary <= 0:
        return 0.0
    return float(O[idx][:, outside].sum()) / boundary
