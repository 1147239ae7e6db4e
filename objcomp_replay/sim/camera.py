"""A Kinect-like pinhole RGB-D camera for pybullet's TinyRenderer, with exact intrinsics.

The intrinsics are what perception back-projects with, so they must match what TinyRenderer
actually samples: pixel (u, v) is rendered at cx = w/2, cy = h/2 - 1 in OpenCV terms (docs/field-notes.md;
the usual +0.5 convention biases back-projected depth). Metric depth comes from linearising the
OpenGL depth buffer with the same near/far planes the projection used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from objcomp_replay.errors import InputError

KINECT_FX_640 = 525.0  # Kinect v1 focal length in pixels at 640x480


@dataclass(frozen=True)
class CameraConfig:
    """Where the camera is and what it delivers.

    The camera looks at ``target`` from ``distance`` metres at ``elevation_deg`` above the horizontal,
    from the side given by ``azimuth_deg`` (0: from -x towards +x). ``fx`` scales with the width, as a
    Kinect's does at its lower resolution.
    """

    width: int = 640
    height: int = 480
    noise: bool = False
    elevation_deg: float = 50.0
    azimuth_deg: float = 0.0
    distance: float = 0.75
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    near: float = 0.1
    far: float = 3.0
    min_range: float = 0.4  # Kinect gives no depth nearer than this (noise model only)
    max_range: float = 4.0

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise InputError(f"camera size {self.width}x{self.height} is too small (at least 16x16)")
        if abs(self.width * 3 - self.height * 4) > 4:
            raise InputError(f"camera size {self.width}x{self.height} is not 4:3 like a Kinect's")

    @property
    def fx(self) -> float:
        return KINECT_FX_640 * self.width / 640.0

    @property
    def K(self) -> np.ndarray:
        """OpenCV intrinsics matching TinyRenderer's sampling (cy is h/2 - 1, not h/2 - 0.5)."""
        f = self.fx
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0 - 1.0], [0.0, 0.0, 1.0]])

    @property
    def vertical_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height / 2.0 / self.fx))

    def eye(self) -> np.ndarray:
        el, az = math.radians(self.elevation_deg), math.radians(self.azimuth_deg)
        d = np.array([-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), math.sin(el)])
        return np.asarray(self.target, dtype=np.float64) + self.distance * d

    def T_world_camera(self) -> np.ndarray:
        """Camera -> world with OpenCV camera axes (x right, y down, z forward)."""
        eye = self.eye()
        z = np.asarray(self.target, dtype=np.float64) - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, np.array([0.0, 0.0, 1.0]))
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
        return T

    def view_matrix(self) -> list[float]:
        return list(p.computeViewMatrix(self.eye().tolist(), list(self.target), [0.0, 0.0, 1.0]))

    def projection_matrix(self) -> list[float]:
        return list(p.computeProjectionMatrixFOV(self.vertical_fov_deg, self.width / self.height,
                                                 self.near, self.far))


def linearise_depth(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """OpenGL depth buffer -> metric depth along the optical axis; 0 where nothing was hit."""
    d = np.asarray(buffer, dtype=np.float64)
    z = far * near / (far - (far - near) * d)
    z[d >= 1.0] = 0.0
    return z.astype(np.float32)


def render_raw(cam: CameraConfig, cid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render RGB, metric depth and the raw segmentation buffer (body | (link + 1) << 24)."""
    _, _, rgba, depth_buf, seg = p.getCameraImage(
        cam.width, cam.height, viewMatrix=cam.view_matrix(), projectionMatrix=cam.projection_matrix(),
        renderer=p.ER_TINY_RENDERER, flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        shadow=0, physicsClientId=cid)
    rgb = np.ascontiguousarray(np.reshape(rgba, (cam.height, cam.width, 4))[:, :, :3], dtype=np.uint8)
    depth = linearise_depth(np.reshape(depth_buf, (cam.height, cam.width)), cam.near, cam.far)
    seg = np.reshape(np.asarray(seg, dtype=np.int64), (cam.height, cam.width))
    return rgb, depth, seg


def split_segmentation(seg: np.ndarray, object_bodies: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (body, part) for scene objects; -1 for background, table, boxes and gripper.

    Part ids are link index + 1 so the base brick is part 0 (pybullet's base link is -1).
    """
    valid = seg >= 0
    body = np.where(valid, seg & 0xFFFFFF, -1)
    link = np.where(valid, (seg >> 24) - 1, -2)
    is_obj = valid & np.isin(body, object_bodies)
    gt_body = np.where(is_obj, body, -1).astype(np.int32)
    gt_part = np.where(is_obj, link + 1, -1).astype(np.int32)
    return gt_body, gt_part
