"""The dominant support plane of a frame without a camera pose, and the world frame it defines.

Real frames (OSD, recorded bags) come without a camera-to-table transform, yet grasp planning and
hallucination work in a frame with z up and the table top at z = 0. RANSAC (open3d) finds the
plane robustly against the objects on it; a least-squares refit on the inliers then makes the
result independent of which random minimal sample won (the refit converges to the same plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from objcomp_replay.errors import NoTablePlaneError
from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.types import Workspace


@dataclass
class TablePlane:
    """Plane n . x + d = 0 in the camera frame with n pointing towards the camera (d > 0)."""

    normal: np.ndarray  # (3,)
    d: float
    inlier_share: float
    T_world_camera: np.ndarray  # (4, 4) world: z = n, origin on the plane below the view centre


def _refit(points: np.ndarray, normal: np.ndarray, d: float, thr: float,
           rounds: int = 3) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane through the inliers, repeated so the inlier set settles."""
    inl = np.abs(points @ normal + d) < thr
    for _ in range(rounds):
        if inl.sum() < 3:
            break
        c = points[inl].mean(axis=0)
        _, _, vt = np.linalg.svd(points[inl] - c, full_matrices=False)
        n = vt[2]
        if n @ normal < 0:
            n = -n
        normal, d = n, float(-n @ c)
        inl = np.abs(points @ normal + d) < thr
    return normal, d, inl


def world_from_plane(normal: np.ndarray, d: float) -> np.ndarray:
    """T_world_camera with world z = plane normal (towards the camera), table top at z = 0.

    The origin is where the optical axis meets the table (the foot of the camera when the axis
    runs parallel to it), world x is the camera x axis projected onto the table: a frame a person
    looking at the image would pick, and fully determined by the plane.
    """
    n = normal / np.linalg.norm(normal)
    if d < 0:
        n, d = -n, -d
    axis = np.array([0.0, 0.0, 1.0])
    denom = n @ axis
    origin = -d * n if abs(denom) < 1e-6 else axis * (-d / denom)
    if abs(denom) >= 1e-6 and -d / denom < 0:  # axis meets the plane behind the camera
        origin = -d * n
    x = np.array([1.0, 0.0, 0.0]) - n * n[0]
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - n * n[1]
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    R_cw = np.stack([x, y, n])  # rows: world axes in camera coordinates
    T = np.eye(4)
    T[:3, :3] = R_cw
    T[:3, 3] = -R_cw @ origin
    return T


def estimate_table_plane(points_cam: np.ndarray, valid: np.ndarray,
                         cfg: PerceptionConfig) -> TablePlane:
    """RANSAC on a regular subsample of the valid points; raises NoTablePlaneError if none."""
    step = 3
    sub_valid = valid[::step, ::step]
    pts = points_cam[::step, ::step][sub_valid].astype(np.float64)
    n_valid = int(sub_valid.sum())
    if n_valid < 100:
        raise NoTablePlaneError(
            f"no table plane: only {int(valid.sum())} valid depth pixels in the frame")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    o3d.utility.random.seed(int(cfg.plane_seed))
    model, _ = pcd.segment_plane(distance_threshold=cfg.plane_distance, ransac_n=3,
                                 num_iterations=cfg.plane_iterations)
    normal = np.asarray(model[:3], dtype=np.float64)
    norm = np.linalg.norm(normal)
    if not np.isfinite(norm) or norm < 1e-9:
        raise NoTablePlaneError("no table plane: RANSAC returned a degenerate plane")
    normal, d = normal / norm, float(model[3]) / norm
    if d < 0:
        normal, d = -normal, -d
    normal, d, inl = _refit(pts, normal, d, cfg.plane_distance)
    share = float(inl.mean())
    if share < cfg.plane_min_inlier_share:
        raise NoTablePlaneError(
            f"no table plane: best plane holds {share:.0%} of the points, "
            f"need {cfg.plane_min_inlier_share:.0%}")
    return TablePlane(normal, d, share, world_from_plane(normal, d))


def workspace_from_table(points_world: np.ndarray, table_mask: np.ndarray,
                         cfg: PerceptionConfig) -> Workspace:
    """A workspace box around the table's visible extent (real frames have no known workspace)."""
    tp = points_world[table_mask]
    if len(tp) < 10:
        return cfg.workspace
    lo = np.percentile(tp[:, :2], 1.0, axis=0) - cfg.real_workspace_margin
    hi = np.percentile(tp[:, :2], 99.0, axis=0) + cfg.real_workspace_margin
    return Workspace(x_min=float(lo[0]), x_max=float(hi[0]), y_min=float(lo[1]),
                     y_max=float(hi[1]), z_max=float(cfg.real_z_max))
