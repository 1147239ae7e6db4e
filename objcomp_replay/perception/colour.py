"""How red a patch is, as a probability (the object-search task's attribute).

A pixel's redness is a product of soft memberships in HSV: hue near 0/360 degrees, saturation high
enough that the hue means something, and value high enough that the pixel is not a shadow. The
logistic widths below were set on the simulator's named colours under its shading (0.5-1.0 of
full brightness): red scores 0.99, brown (hue 26 deg) 0.01, green/blue/yellow/white 0.00, orange
(30 deg) 0.007, the brown table 0.04 (dark, low-saturation pixels). The patch probability is the mean over its pixels, so a patch
that is half red scores ~0.5: "rough calibration", meaning the number tracks the share of red.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class RedModel:
    """Logistic memberships; hue in degrees, saturation and value in 0..255 (OpenCV HSV)."""

    hue_half_width: float = 15.0  # degrees from pure red where membership is 0.5
    hue_softness: float = 3.0
    sat_mid: float = 90.0
    sat_softness: float = 18.0
    val_mid: float = 45.0
    val_softness: float = 12.0


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def red_membership(rgb: np.ndarray, model: RedModel = RedModel()) -> np.ndarray:
    """(H, W) float32 per-pixel redness in [0, 1] of a uint8 RGB image."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float32)
    hue = hsv[..., 0] * 2.0  # OpenCV stores degrees / 2
    dh = np.minimum(hue, 360.0 - hue)
    m = _sigmoid((model.hue_half_width - dh) / model.hue_softness)
    m *= _sigmoid((hsv[..., 1] - model.sat_mid) / model.sat_softness)
    m *= _sigmoid((hsv[..., 2] - model.val_mid) / model.val_softness)
    return m.astype(np.float32)
