"""Surface patches on synthetic RGB-D frames whose surfaces are known by construction.

A camera 1 m above the table looks straight down (depth = 1 - height). A printed box top is one
surface with many colours, a lying cylinder one curved surface; touching boxes of different
heights are separated by the depth jump. The surface segmenter must follow the surfaces, the
colour segmenter (simulated episodes) still cuts at colour edges.
"""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.perception import PerceptionConfig, segment_frame
from objcomp_replay.perception.surfaces import _fit
from objcomp_replay.types import Workspace

H, W = 240, 320
K = np.array([[262.5, 0.0, 159.5], [0.0, 262.5, 119.5], [0.0, 0.0, 1.0]])
T_DOWN = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]])
WS = Workspace(-1.0, 1.0, -1.0, 1.0, 0.5)
SURFACE = PerceptionConfig(workspace=WS, segmenter="surface")
COLOUR = PerceptionConfig(workspace=WS, segmenter="colour")


def frame(height: np.ndarray, rgb: np.ndarray):
    return rgb, (1.0 - height).astype(np.float32)


def printed_box():
    """A 10 cm high box whose top carries a checkerboard print of strongly different colours."""
    height = np.zeros((H, W), np.float32)
    rgb = np.full((H, W, 3), (150, 120, 90), np.uint8)
    height[60:180, 80:240] = 0.10
    yy, xx = np.mgrid[60:180, 80:240]
    check = ((yy // 20 + xx // 20) % 2).astype(bool)
    rgb[60:180, 80:240][check] = (220, 30, 30)
    rgb[60:180, 80:240][~check] = (20, 40, 200)
    return frame(height, rgb)


def lying_cylinder(radius_m: float = 0.05):
    """A cylinder of radius 5 cm lying along the image rows, its left half red, right half green."""
    height = np.zeros((H, W), np.float32)
    rgb = np.full((H, W, 3), (150, 120, 90), np.uint8)
    x = (np.arange(W) - K[0, 2]) / K[0, 0] * 0.9  # metres at the cylinder's depth (~0.9 m)
    h = np.sqrt(np.clip(radius_m ** 2 - x ** 2, 0.0, None))
    cols = h > 0.01  # the grazing flanks are too steep to see
    height[50:190, cols] = h[cols]
    rgb[50:190, cols] = (200, 30, 30)
    rgb[50:190, cols & (np.arange(W) > K[0, 2])] = (30, 160, 40)
    return frame(height, rgb)


def test_printed_box_top_is_one_surface_patch_but_many_colour_patches():
    rgb, depth = printed_box()
    surf = segment_frame(rgb, depth, K, T_DOWN, SURFACE).percept
    col = segment_frame(rgb, depth, K, T_DOWN, COLOUR).percept
    assert surf.n_patches == 1
    assert col.n_patches > 10
    box = np.zeros((H, W), bool)
    box[60:180, 80:240] = True
    assert ((surf.patch_labels == 0) & box).sum() > 0.97 * box.sum()  # leftovers assigned
    assert not ((surf.patch_labels >= 0) & ~box).any()


def test_two_coloured_cylinder_side_is_one_patch():
    rgb, depth = lying_cylinder()
    pc = segment_frame(rgb, depth, K, T_DOWN, SURFACE).percept
    assert pc.n_patches == 1
    assert segment_frame(rgb, depth, K, T_DOWN, COLOUR).percept.n_patches >= 2


def test_touching_boxes_of_different_height_stay_apart():
    height = np.zeros((H, W), np.float32)
    rgb = np.full((H, W, 3), (150, 120, 90), np.uint8)
    height[60:180, 60:160] = 0.10
    height[60:180, 160:260] = 0.06
    rgb[60:180, 60:260] = (90, 90, 90)  # one colour: only geometry can separate them
    pc = segment_frame(rgb, *frame(height, rgb)[1:], K, T_DOWN, SURFACE).percept
    assert pc.n_patches == 2
    lab = pc.patch_labels
    assert len(np.unique(lab[60:180, 70:150])) == 1 and len(np.unique(lab[60:180, 170:250])) == 1
    assert lab[100, 100] != lab[100, 200]


def test_model_selection_plane_quadric_and_crease():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-0.1, 0.1, (2, 500))
    plane = np.stack([u, v, 0.9 + 0.2 * u + 0.001 * rng.standard_normal(500)], axis=1)
    rms, normal = _fit(plane)
    assert rms == pytest.approx(0.001, rel=0.15)
    assert abs(normal @ np.array([-0.2, 0, 1]) / np.hypot(0.2, 1)) > 0.999
    a = rng.uniform(-1.2, 1.2, 500)  # a cylinder side seen from above: curved, still smooth
    cyl = np.stack([0.05 * np.sin(a), rng.uniform(-0.1, 0.1, 500), 0.9 - 0.05 * np.cos(a)], axis=1)
    assert _fit(cyl)[0] < 0.002
    x = rng.uniform(-0.08, 0.08, 500)  # two faces meeting at a right-angled edge
    roof = np.stack([x, rng.uniform(-0.1, 0.1, 500), 0.9 + np.abs(x)], axis=1)
    assert _fit(roof)[0] > 0.004


def test_auto_uses_surfaces_only_without_a_pose():
    cfg = PerceptionConfig()
    assert cfg.uses_surfaces(has_pose=False) and not cfg.uses_surfaces(has_pose=True)
    assert cfg.pair_model_for(False) == cfg.surface_pair_model_path
    assert cfg.pair_model_for(True) == cfg.pair_model_path
    with pytest.raises(InputError):
        PerceptionConfig(segmenter="bogus").uses_surfaces(True)
