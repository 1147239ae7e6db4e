"""Top-down PCA grasps for object hypotheses (paper §5.1) and the test whether they are blocked.

The paper closes the hand across the *narrow* direction of a hypothesis: the second principal axis
of its wrist-plane projection. The projection is made uniform first (one point per grid cell) so
that a densely sampled near face does not pull the axes towards itself; the same uniform
projection is the hypothesis's footprint that grasp quality (quality.py) measures against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.types import Grasp

DEFAULT_CELL = 0.004  # metres; grid of the uniform wrist-plane projection
CONTACT_MARGIN = 0.02  # metres beyond the hypothesis's extent where the far points are placed


@dataclass
class HypothesisGeometry:
    """A hypothesis's points, uniform footprint and own grasp: computed once, reused per pair."""

    patches: tuple[int, ...]
    points: np.ndarray  # (k, 3) world points of the hypothesis (PC1)
    footprint: np.ndarray  # (m, 2) uniform-density wrist-plane projection (PC2)
    grasp: Grasp
    axis: np.ndarray  # (2,) unit closing direction in the wrist plane (second principal axis)
    bounds: np.ndarray  # (4,) xy bounding box of the footprint: x0, y0, x1, y1


def _check_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise InputError(f"hypothesis points must be a non-empty (k, 3) array, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("hypothesis points contain NaN or infinite values")
    return pts


def uniform_projection(points: np.ndarray, cell: float = DEFAULT_CELL) -> np.ndarray:
    """Project on the (horizontal) wrist plane and keep one point per occupied grid cell.

    The cell's point is the mean of the projections falling in it, so small objects keep their
    true extent instead of snapping to cell centres. Cells come out in lexicographic order, which
    keeps every later step deterministic.
    """
    if not cell > 0:
        raise InputError(f"projection cell must be positive, got {cell}")
    xy = _check_points(points)[:, :2]
    keys = np.floor(xy / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((counts.size, 2))
    np.add.at(sums, inverse, xy)
    return sums / counts[:, None]


def _narrow_axis(footprint: np.ndarray) -> np.ndarray:
    """Second principal axis of the footprint, signed canonically (x > 0, or y > 0 if x = 0)."""
    if footprint.shape[0] < 2:
        axis = np.array([1.0, 0.0])
    else:
        centred = footprint - footprint.mean(axis=0)
        cov = centred.T @ centred / footprint.shape[0]
        _, vecs = np.linalg.eigh(cov)  # ascending eigenvalues: column 0 is the narrow direction
        axis = vecs[:, 0]
    if axis[0] < -1e-12 or (abs(axis[0]) <= 1e-12 and axis[1] < 0):
        axis = -axis
    return axis / np.linalg.norm(axis)


def top_down_grasp(points: np.ndarray, patches: Sequence[int] = (), *,
                   cell: float = DEFAULT_CELL) -> HypothesisGeometry:
    """The paper's top-down PCA grasp for one hypothesis (PC1 = ``points``, world frame, z up).

    Grasp centroid: the uniform projection's centroid, lifted back to the mean height of PC1 (the
    paper's "project the centroid of PC2 towards PC1 by the distance between the centroids").
    Contacts: the PC1 points nearest (in the wrist plane) to two points far out along the narrow
    axis on either side. Opening: the contacts' distance along that axis.
    """
    pts = _check_points(points)
    footprint = uniform_projection(pts, cell)
    centre_xy = footprint.mean(axis=0)
    axis = _narrow_axis(footprint)
    # "far enough": just outside the hypothesis along the axis, so that the nearest points are
    # the extremes along the axis *near the grasp line* (a point metres away would pick the
    # extreme anywhere along the object's length and skew the contact line)
    half = float(np.abs((pts[:, :2] - centre_xy) @ axis).max())
    far = half + CONTACT_MARGIN
    d_plus = np.sum((pts[:, :2] - (centre_xy + far * axis)) ** 2, axis=1)
    d_minus = np.sum((pts[:, :2] - (centre_xy - far * axis)) ** 2, axis=1)
    contacts = np.stack([pts[int(np.argmin(d_minus))], pts[int(np.argmin(d_plus))]])
    opening = float(abs(np.dot(contacts[1, :2] - contacts[0, :2], axis)))
    position = np.array([centre_xy[0], centre_xy[1], float(pts[:, 2].mean())])
    yaw = float(np.arctan2(axis[1], axis[0]))
    grasp = Grasp(position=position, yaw=yaw, opening=opening, contacts=contacts,
                  hypothesis=tuple(int(p) for p in patches), top_z=float(pts[:, 2].max()))
    bounds = np.concatenate([footprint.min(axis=0), footprint.max(axis=0)])
    return HypothesisGeometry(patches=grasp.hypothesis, points=pts, footprint=footprint,
                              grasp=grasp, axis=axis, bounds=bounds)


def grasp_axis(grasp: Grasp) -> np.ndarray:
    """Unit closing direction of a grasp in the wrist plane (from its yaw)."""
    return np.array([np.cos(grasp.yaw), np.sin(grasp.yaw)])


def grasp_line(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
    """The closing segment in the wrist plane: the contacts projected on the line through the
    grasp centroid along the closing axis (where the fingers actually travel)."""
    axis = grasp_axis(grasp)
    centre = np.asarray(grasp.position[:2], dtype=np.float64)
    t = (np.asarray(grasp.contacts)[:, :2] - centre) @ axis
    return centre + t.min() * axis, centre + t.max() * axis


def blocking_points(grasp: Grasp, other_points: np.ndarray, gripper: GripperSpec) -> np.ndarray:
    """Boolean mask of ``other_points`` that lie in a finger's vertical path above its contact.

    Each finger descends just outside its contact: a box ``finger_thickness`` deep along the closing
    direction (outwards from the contact) and ``finger_width`` wide across it. A point inside that
    footprint and higher than the contact (beyond ``block_z_tolerance``) is in the way.
    """
    other = np.asarray(other_points, dtype=np.float64).reshape(-1, 3)
    if other.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    axis = grasp_axis(grasp)
    perp = np.array([-axis[1], axis[0]])
    centre = grasp.position[:2]
    mask = np.zeros(other.shape[0], dtype=bool)
    for contact in grasp.contacts:
        outward = axis if np.dot(contact[:2] - centre, axis) >= 0 else -axis
        rel = other[:, :2] - contact[:2]
        along = rel @ outward
        across = np.abs(rel @ perp)
        mask |= ((along >= -0.5 * gripper.finger_thickness) & (along <= gripper.finger_thickness)
                 & (across <= 0.5 * gripper.finger_width)
                 & (other[:, 2] > contact[2] + gripper.block_z_tolerance))
    return mask


def grasp_feasible(grasp: Grasp, other_points: np.ndarray, gripper: GripperSpec) -> bool:
    """False when the opening exceeds the gripper's or another surface blocks a finger's path."""
    if grasp.opening > gripper.max_opening:
        return False
    return not bool(blocking_points(grasp, other_points, gripper).any())
