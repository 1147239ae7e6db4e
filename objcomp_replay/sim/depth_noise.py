"""Kinect-style sensor noise, so perception is trained and tested on depth that looks like a Kinect's.

A structured-light Kinect measures disparity, not depth: its error grows with the square of the
distance and comes quantised in 1/8 pixel steps; it loses depth at object edges (the projector and
camera see different sides) and leaves holes on dark, shiny or steep surfaces. Every draw comes from
the generator the caller passes, so noisy frames are as deterministic as clean ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class KinectNoiseConfig:
    """Parameters of the noise model (Kinect v1 figures: 7.5 cm baseline, 525 px focal length)."""

    baseline_m: float = 0.075
    focal_px: float = 525.0  # disparity is computed at the native 640x480, whatever we render
    subpixel: float = 8.0  # disparity quantisation steps per pixel
    disparity_sigma_px: float = 0.07  # Gaussian disparity noise before quantisation
    edge_jump_m: float = 0.01  # a 3x3 depth range above this marks an edge pixel
    edge_dropout: float = 0.5  # probability an edge pixel reads 0
    holes_mean: float = 3.0  # Poisson mean of the number of hole blobs per frame
    hole_radius_px: tuple[float, float] = (2.0, 7.0)  # at 640 px width, scaled with the width
    rgb_sigma: float = 2.5  # Gaussian noise of the colour image, in 8-bit levels


def add_depth_noise(depth: np.ndarray, rng: np.random.Generator, *, min_range: float, max_range: float,
                    cfg: KinectNoiseConfig = KinectNoiseConfig()) -> np.ndarray:
    """Noisy copy of a clean metric depth image (0 = invalid stays invalid)."""
    h, w = depth.shape
    z = depth.astype(np.float64)
    valid = z > 0
    bf = cfg.baseline_m * cfg.focal_px
    disp = np.where(valid, bf / np.where(valid, z, 1.0), 0.0)
    disp = disp + rng.normal(0.0, cfg.disparity_sigma_px, size=z.shape)
    disp_q = np.round(disp * cfg.subpixel) / cfg.subpixel
    out = np.where(valid & (disp_q > 0), bf / np.where(disp_q > 0, disp_q, 1.0), 0.0)

    # edge dropout: where the clean depth jumps within a 3x3 neighbourhood
    kernel = np.ones((3, 3), np.uint8)
    zf = depth.astype(np.float32)
    big = np.float32(1e3)
    zmax = cv2.dilate(np.where(valid, zf, 0).astype(np.float32), kernel)
    zmin = cv2.erode(np.where(valid, zf, big).astype(np.float32), kernel)
    edge = valid & ((zmax - zmin) > cfg.edge_jump_m)
    drop = edge & (rng.random(size=z.shape) < cfg.edge_dropout)
    out[drop] = 0.0

    # holes: a few random ellipses
    n_holes = int(rng.poisson(cfg.holes_mean))
    if n_holes:
        mask = np.zeros((h, w), np.uint8)
        scale = w / 640.0
        centres = rng.random(size=(n_holes, 2)) * np.array([w, h])
        radii = rng.uniform(*cfg.hole_radius_px, size=(n_holes, 2)) * scale
        angles = rng.uniform(0.0, 180.0, size=n_holes)
        for (cx, cy), (rx, ry), ang in zip(centres, radii, angles):
            cv2.ellipse(mask, (int(cx), int(cy)), (max(1, int(rx)), max(1, int(ry))), float(ang), 0, 360, 1, -1)
        out[mask > 0] = 0.0

    out[(out < min_range) | (out > max_range)] = 0.0
    return out.astype(np.float32)


def add_rgb_noise(rgb: np.ndarray, rng: np.random.Generator, cfg: KinectNoiseConfig = KinectNoiseConfig()) -> np.ndarray:
    noisy = rgb.astype(np.float32) + rng.normal(0.0, cfg.rgb_sigma, size=rgb.shape).astype(np.float32)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
