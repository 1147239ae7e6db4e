"""Perception on small synthetic RGB-D frames whose right answer is known by construction.

A camera 1 m above the table looks straight down (so depth = 1 - height); boxes are height-map
rectangles with flat colours. This pins down segmentation, the candidate graph, occlusion counts
and the bad-input behaviour without any simulator.
"""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.errors import InputError, NoTablePlaneError
from objcomp_replay.perception import PerceptionConfig
from objcomp_replay.perception import perceive as _perceive
from objcomp_replay.types import Workspace

H, W = 240, 320
K = np.array([[262.5, 0.0, 159.5], [0.0, 262.5, 119.5], [0.0, 0.0, 1.0]])
T_DOWN = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]])
TABLE_RGB = (150, 120, 90)
#: the synthetic table spans about 1.2 m x 0.9 m, wider than the default robot workspace
WIDE = PerceptionConfig(workspace=Workspace(-1.0, 1.0, -1.0, 1.0, 0.5))


def perceive(rgb, depth, K, T):
    return _perceive(rgb, depth, K, T, WIDE)


def scene(boxes: list[tuple[int, int, int, int, float, tuple[int, int, int]]]):
    """rgb, depth of boxes (v0, v1, u0, u1, height m, colour) on a table 1 m below the camera."""
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = TABLE_RGB
    height = np.zeros((H, W), np.float32)
    for v0, v1, u0, u1, h, col in boxes:
        region = (slice(v0, v1), slice(u0, u1))
        higher = height[region] < h
        height[region] = np.where(higher, h, height[region])
        rgb[region][higher] = col
    return rgb, (1.0 - height).astype(np.float32)


RED, BLUE, GREEN = (200, 20, 20), (20, 40, 200), (30, 160, 40)


def test_two_separate_boxes_are_two_groups():
    rgb, depth = scene([(40, 100, 40, 120, 0.08, RED), (140, 200, 180, 280, 0.05, BLUE)])
    pc = perceive(rgb, depth, K, T_DOWN)
    assert pc.n_patches == 2
    assert [p.index for p in pc.patches] == [0, 1]
    assert set(np.unique(pc.patch_labels)) == {-1, 0, 1}
    assert pc.edges.shape == (0, 2)
    assert sorted(pc.groups.tolist()) == [0, 1]
    eps = PerceptionConfig().eps
    assert pc.pair_prob[0, 1] == pytest.approx(eps) and pc.pair_prob[1, 0] == pytest.approx(eps)
    red = next(p for p in pc.patches if p.centroid[2] > 0.07)
    blue = next(p for p in pc.patches if p.centroid[2] < 0.07)
    assert red.centroid[2] == pytest.approx(0.08, abs=2e-3)
    assert red.p_red > 0.8 and blue.p_red < 0.1
    assert red.normal[2] > 0.99  # up, towards the camera
    # 60 x 80 px at 0.92 m with f = 262.5: about 0.21 m x 0.28 m
    assert red.area_m2 == pytest.approx(60 * 80 * (0.92 / 262.5) ** 2, rel=0.05)
    assert red.occlusion == 0.0 and blue.occlusion == 0.0
    assert len(red.points) <= PerceptionConfig().max_points
    assert np.allclose(red.points[:, 2], 0.08, atol=2e-3)


def test_touching_boxes_are_a_candidate_edge_with_probabilities():
    rgb, depth = scene([(60, 160, 60, 140, 0.06, RED), (60, 160, 140, 220, 0.06, GREEN)])
    pc = perceive(rgb, depth, K, T_DOWN)
    assert pc.n_patches == 2
    assert pc.edges.tolist() == [[0, 1]]
    assert pc.occluded_edges.shape == (0, 2)
    p = pc.pair_prob[0, 1]
    eps = PerceptionConfig().eps
    assert eps <= p <= 1 - eps and pc.pair_prob[1, 0] == p
    assert pc.patches[0].group == pc.patches[1].group == 0
    # they touch each other: boundary counts say so, and neither is in front of the other
    assert pc.boundary_pixels[0, 1] > 50 and pc.occluding_pixels[0, 1] == 0


def test_occluder_splits_a_box_and_joins_its_halves_behind_it():
    rgb, depth = scene([(60, 180, 60, 260, 0.05, BLUE), (100, 130, 20, 300, 0.15, GREEN)])
    pc = perceive(rgb, depth, K, T_DOWN)
    assert pc.n_patches == 3
    z = np.array([p.centroid[2] for p in pc.patches])
    bar = int(np.argmax(z))
    halves = sorted(set(range(3)) - {bar})
    assert pc.occluded_edges.tolist() == [halves]
    assert halves in pc.edges.tolist()
    # the bar in front touches neither half (a depth jump) but occludes both: as in the paper
    # ("if they occlude each other") it may be one object with them, so all three form one group
    assert [h.group for h in pc.patches] == [0, 0, 0]
    assert sorted([min(bar, i), max(bar, i)] for i in halves) == sorted(
        e for e in pc.edges.tolist() if bar in e)
    # without occluder-occluded candidates (the graph before) the bar stays alone
    from dataclasses import replace
    old = _perceive(rgb, depth, K, T_DOWN, replace(WIDE, occluder_occluded_candidates=False))
    assert old.patches[halves[0]].group == old.patches[halves[1]].group != old.patches[bar].group
    for i in halves:
        assert pc.patches[i].occlusion > 0.1
        assert pc.occluding_pixels[i, bar] > 0
    assert pc.patches[bar].occlusion == 0.0


def test_occlusion_is_consistent_with_boundary_counts():
    rgb, depth = scene([(60, 180, 60, 260, 0.05, BLUE), (100, 130, 20, 300, 0.15, GREEN),
                        (150, 220, 200, 300, 0.04, RED)])
    pc = perceive(rgb, depth, K, T_DOWN)
    n = pc.n_patches
    assert pc.boundary_pixels.shape == (n, n + 1) == pc.occluding_pixels.shape
    assert np.all(pc.occluding_pixels <= pc.boundary_pixels)
    assert np.all(np.diag(pc.boundary_pixels[:, :n]) == 0)
    for i, p in enumerate(pc.patches):
        tot = pc.boundary_pixels[i].sum()
        assert p.occlusion == pytest.approx(pc.occluding_pixels[i].sum() / tot if tot else 0.0)
    assert np.allclose(pc.pair_prob, pc.pair_prob.T)


def test_same_input_same_output_bit_for_bit():
    rgb, depth = scene([(60, 180, 60, 260, 0.05, BLUE), (100, 130, 20, 300, 0.15, GREEN)])
    a = perceive(rgb, depth, K, None)
    b = perceive(rgb, depth, K, None)
    assert np.array_equal(a.patch_labels, b.patch_labels)
    assert np.array_equal(a.pair_prob, b.pair_prob)
    assert np.array_equal(a.T_world_camera, b.T_world_camera)
    assert all(np.array_equal(p.points, q.points) for p, q in zip(a.patches, b.patches))


def test_without_pose_the_table_plane_defines_the_world_frame():
    rgb, depth = scene([(40, 100, 40, 120, 0.08, RED), (140, 200, 180, 280, 0.05, BLUE)])
    pc = perceive(rgb, depth, K, None)
    T = pc.T_world_camera
    assert T[2, :3] @ np.array([0.0, 0.0, 1.0]) < -0.99  # world z points back at the camera
    assert T[2, 3] == pytest.approx(1.0, abs=2e-3)  # camera 1 m above the table top
    assert sorted(round(p.centroid[2], 2) for p in pc.patches) == [0.05, 0.08]
    assert pc.workspace is not None and pc.workspace.x_max > pc.workspace.x_min


def test_nan_and_zero_depth_are_dropped_not_fatal():
    rgb, depth = scene([(40, 100, 40, 120, 0.08, RED), (140, 200, 180, 280, 0.05, BLUE)])
    depth[50:60, 50:60] = np.nan
    depth[150:160, 200:210] = 0.0
    depth[:, :5] = np.inf
    pc = perceive(rgb, depth, K, T_DOWN)
    assert pc.n_patches == 2
    assert np.all(pc.patch_labels[50:60, 50:60] == -1)
    assert np.all(pc.patch_labels[150:160, 200:210] == -1)


def test_empty_table_gives_an_empty_percept():
    rgb, depth = scene([])
    for T in (T_DOWN, None):
        pc = perceive(rgb, depth, K, T)
        assert pc.n_patches == 0
        assert pc.pair_prob.shape == (0, 0)
        assert pc.edges.shape == (0, 2) and pc.occluded_edges.shape == (0, 2)
        assert pc.patch_labels.shape == (H, W) and np.all(pc.patch_labels == -1)


def test_one_patch():
    rgb, depth = scene([(40, 100, 40, 120, 0.08, RED)])
    pc = perceive(rgb, depth, K, T_DOWN)
    assert pc.n_patches == 1
    assert pc.pair_prob.shape == (1, 1) and pc.edges.shape == (0, 2)
    assert pc.boundary_pixels.shape == (1, 2)
    assert pc.boundary_pixels[0, 1] > 0 and pc.patches[0].group == 0


def test_image_and_depth_of_different_sizes():
    rgb, depth = scene([])
    with pytest.raises(ValueError, match=r"\(240, 320\).*\(120, 160\)") as info:
        perceive(rgb, depth[:120, :160], K, T_DOWN)
    assert isinstance(info.value, InputError)


@pytest.mark.parametrize("bad", ["zeros", "wall"])
def test_no_table_plane_without_pose(bad):
    rgb, depth = scene([])
    if bad == "zeros":
        depth[:] = 0.0
    else:  # a jumble of depths: no plane holds enough points
        depth = np.random.default_rng(0).uniform(0.5, 3.0, depth.shape).astype(np.float32)
    with pytest.raises(NoTablePlaneError):
        perceive(rgb, depth, K, None)


def test_bad_intrinsics_and_pose():
    rgb, depth = scene([])
    with pytest.raises(InputError):
        perceive(rgb, depth, np.eye(2), T_DOWN)
    with pytest.raises(InputError):
        perceive(rgb, depth, K, np.eye(3))


def test_default_workspace_crops_what_lies_outside_it():
    rgb, depth = scene([(40, 100, 0, 60, 0.08, RED), (100, 140, 140, 180, 0.05, BLUE)])
    pc = _perceive(rgb, depth, K, T_DOWN)  # default workspace: +-0.2 m around the origin
    assert pc.n_patches == 1 and pc.patches[0].centroid[2] == pytest.approx(0.05, abs=2e-3)


def test_set_occlusion_of_a_hypothesis():
    from objcomp_replay.perception.boundaries import set_occlusion

    rgb, depth = scene([(60, 180, 60, 260, 0.05, BLUE), (100, 130, 20, 300, 0.15, GREEN)])
    pc = perceive(rgb, depth, K, T_DOWN)
    for p in pc.patches:
        assert set_occlusion(pc.boundary_pixels, pc.occluding_pixels, [p.index]) == pytest.approx(
            p.occlusion)
    bar = int(np.argmax([p.centroid[2] for p in pc.patches]))
    halves = [i for i in range(3) if i != bar]
    both = set_occlusion(pc.boundary_pixels, pc.occluding_pixels, halves)
    assert 0.0 < both < 1.0
    assert set_occlusion(pc.boundary_pixels, pc.occluding_pixels, [0, 1, 2]) == 0.0


def test_without_pose_only_what_stands_on_the_table_is_kept():
    rgb, depth = scene([(40, 100, 40, 120, 0.08, RED)])
    depth[:, 214:] = 1.5  # floor beyond the table's right edge, 0.5 m lower
    depth[100:140, 260:300] = 0.9  # a box on the floor rising above the table's height
    rgb[100:140, 260:300] = BLUE
    pc = perceive(rgb, depth, K, None)
    assert pc.n_patches == 1
    assert pc.patches[0].p_red > 0.8
    assert np.all(pc.patch_labels[100:140, 260:300] == -1)


def test_pair_features_name_what_they_measure():
    from objcomp_replay.perception import segment_frame
    from objcomp_replay.perception.pair_features import FEATURE_NAMES

    rgb, depth = scene([(60, 180, 60, 260, 0.05, BLUE), (100, 130, 20, 300, 0.15, GREEN),
                        (150, 220, 200, 300, 0.05, RED)])
    seg = segment_frame(rgb, depth, K, T_DOWN, WIDE)
    f = {name: seg.features[:, k] for k, name in enumerate(FEATURE_NAMES)}
    assert seg.features.shape == (len(seg.pairs), len(FEATURE_NAMES))
    assert np.all(np.isfinite(seg.features))
    occ = seg.percept.occluded_edges.tolist()
    for k, (i, j) in enumerate(seg.pairs.tolist()):
        # graph_hops counts in the touching / common-occluder graph the pair model was trained on
        # (occluder-occluded candidates widen the groups but not this feature)
        direct = bool(f["touching"][k] or f["occluder_flag"][k])
        assert f["graph_hops"][k] == (1 if direct else f["graph_hops"][k]) and f["graph_hops"][k] >= 1
        assert f["occluder_flag"][k] == ([i, j] in occ)
        if f["touching"][k]:  # blue half and red box: same height, flat, different colour
            assert f["boundary_share"][k] > 0 and f["normal_cos"][k] > 0.99
            assert f["colour_delta_e"][k] > 50 and abs(f["coplanarity"][k]) < 0.01
