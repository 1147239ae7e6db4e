"""Grasp quality of a grasp made for hypothesis Y when the real object is hypothesis X (§5.1.2).

The same physical grasp is judged against many hypotheses (the belief is over compositions, the
robot executes one grasp); this is the number that says how well a grasp computed for one reading
of the patches would hold a different reading. It follows the paper's seven steps literally on the
uniform wrist-plane footprint of X (grasps.HypothesisGeometry.footprint).
"""

from __future__ import annotations

import numpy as np

from objcomp_replay.planning.manipulation.grasps import HypothesisGeometry, grasp_line
from objcomp_replay.types import Grasp

DEFAULT_LINE_TOLERANCE = 0.004  # metres: footprint points this close to the grasp line lie "on" it


def _segment_box_overlap(a: np.ndarray, b: np.ndarray, bounds: np.ndarray, tol: float) -> bool:
    """Cheap rejection: the segment's bounding box must meet X's footprint box."""
    lo = np.minimum(a, b) - tol
    hi = np.maximum(a, b) + tol
    return bool(lo[0] <= bounds[2] and hi[0] >= bounds[0] and lo[1] <= bounds[3]
                and hi[1] >= bounds[1])


def grasp_quality(grasp: Grasp, target: HypothesisGeometry, *,
                  line_tolerance: float = DEFAULT_LINE_TOLERANCE) -> float:
    """Quality in [0, 1] of ``grasp`` (optimised for Y) applied to hypothesis X = ``target``.

    1. inside X, the first and last footprint points y1, y2 on the line between Y's grasp points
       (its contacts projected on its closing line, grasps.grasp_line);
    2. none: 0 (the grasp line misses X);
    3. c_Y = midpoint of y1 and y2;  4./5. c_Y and X's grasp centroid c_X in the wrist plane;
    6. x1 = the footprint point nearest to a point projected from c_X through c_Y far outside X;
    7. quality = |c_Y - x1| / |c_X - x1|, measured along the ray so that it is 1 at c_X and 0 at
       X's boundary (and 0 beyond it).
    A grasp computed for exactly X's patch set has quality 1 by definition.
    """
    if grasp.hypothesis and tuple(grasp.hypothesis) == tuple(target.patches):
        return 1.0
    a, b = grasp_line(grasp)
    if not _segment_box_overlap(a, b, target.bounds, line_tolerance):
        return 0.0
    seg = b - a
    length = float(np.linalg.norm(seg))
    fp = target.footprint
    if length < 1e-9:
        d = np.linalg.norm(fp - a, axis=1)
        if d.min() > line_tolerance:
            return 0.0
        c_y = a
    else:
        u = seg / length
        rel = fp - a
        t = rel @ u
        off = np.abs(rel @ np.array([-u[1], u[0]]))
        on = (off <= line_tolerance) & (t >= -line_tolerance) & (t <= length + line_tolerance)
        if not on.any():
            return 0.0
        t_on = np.clip(t[on], 0.0, length)
        c_y = a + 0.5 * (t_on.min() + t_on.max()) * u
    c_x = target.grasp.position[:2]
    ray = c_y - c_x
    dist = float(np.linalg.norm(ray))
    if dist < 1e-9:
        return 1.0
    r = ray / dist
    extent = float(np.ptp(fp, axis=0).max()) if fp.shape[0] > 1 else 0.0
    far = c_x + (10.0 * (extent + 1.0)) * r
    x1 = fp[int(np.argmin(np.sum((fp - far) ** 2, axis=1)))]
    full = float(np.dot(x1 - c_x, r))
    if full <= 1e-9:
        return 0.0
    return float(np.clip(np.dot(x1 - c_y, r) / full, 0.0, 1.0))
