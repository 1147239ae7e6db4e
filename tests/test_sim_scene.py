"""Scenes: suites load, objects settle inside the workspace, the camera is metric, masks are right."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.sim import CameraConfig, ObjectSpec, PartSpec, SceneSpec, SimWorld, load_scene, load_suite
from objcomp_replay.sim.scene_spec import BRICK_HEIGHT, BRICK_SIZES


def backproject(frame) -> np.ndarray:
    """(H, W, 3) world points of every pixel (garbage where depth is 0)."""
    h, w = frame.depth.shape
    v, u = np.mgrid[0:h, 0:w]
    z = frame.depth.astype(np.float64)
    K = frame.K
    cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    T = frame.T_world_camera
    return cam @ T[:3, :3].T + T[:3, 3]


def test_suites_have_50_scenes_of_8_to_15_objects():
    for name, task in (("search-v1", "search"), ("clearing-v1", "clearing")):
        scenes = load_suite(name)
        assert len(scenes) >= 50
        assert all(s.task == task and 8 <= len(s.objects) <= 15 for s in scenes)
    search = load_suite("search-v1")
    for s in search:
        assert any(o.fully_red for o in s.objects)
        assert any("red" in o.part_colors and not o.fully_red for o in s.objects)
        assert any("red" not in o.part_colors for o in s.objects)
    for s in load_suite("clearing-v1"):
        assert all(o.kind in ("brick", "composite") for o in s.objects)
        for o in s.objects:
            assert len(set(o.part_colors)) == len(o.part_colors)


def test_unknown_suite_and_index_name_the_choices():
    with pytest.raises(InputError, match="search-v1"):
        load_suite("nope")
    with pytest.raises(InputError, match="0..59"):
        load_scene("search-v1", 60)


@pytest.mark.parametrize("suite,index", [("search-v1", 0), ("search-v1", 3), ("clearing-v1", 1)])
def test_scene_settles_inside_workspace(suite, index):
    with SimWorld(load_scene(suite, index), camera=CameraConfig(320, 240), seed=0) as world:
        assert world.at_rest()
        assert sorted(world.on_table()) == sorted(world.objects)
        for b in world.objects:
            lo, hi = world.body_aabb(b)
            assert world.workspace.contains_xy(np.array([lo[:2], hi[:2]])).all()


def test_table_pixels_back_project_to_z0_and_masks_match_bodies():
    with SimWorld(load_scene("search-v1", 3), seed=0) as world:
        f = world.render()
        assert f.rgb.shape == (480, 640, 3) and f.rgb.dtype == np.uint8
        assert f.depth.dtype == np.float32 and f.gt_body.dtype == np.int32 and f.gt_part.dtype == np.int32
        assert abs(f.K[0, 0] - 525.0) < 1e-9
        pts = backproject(f)
        ws = world.workspace
        table = (f.gt_body == -1) & (f.depth > 0) & ws.contains_xy(pts[..., :2])
        assert table.sum() > 10000
        assert np.abs(pts[..., 2][table]).max() < 1e-3
        assert set(np.unique(f.gt_body)) - {-1} == set(world.objects)
        # every object pixel back-projects into its own body's box, and into its own part's box
        for b, info in world.objects.items():
            sel = f.gt_body == b
            lo, hi = world.body_aabb(b)
            q = pts[sel]
            assert np.all((q >= lo - 3e-3) & (q <= hi + 3e-3))
            parts = np.unique(f.gt_part[sel])
            assert parts.min() >= 0 and parts.max() < info.n_parts
            for part in parts:
                plo, phi = (np.array(v) for v in p.getAABB(b, int(part) - 1, physicsClientId=world.cid))
                qp = pts[sel & (f.gt_part == part)]
                assert np.all((qp >= plo - 3e-3) & (qp <= phi + 3e-3))
        assert np.all(f.gt_part[f.gt_body == -1] == -1)


def test_brick_top_back_projects_to_its_true_height():
    spec = SceneSpec(suite="test", index=0, task="clearing", seed=1, drop_radius=0.05,
                     objects=[ObjectSpec(kind="brick", name="b", parts=[PartSpec("2x2", "red")])])
    with SimWorld(spec, seed=0) as world:
        (body,) = world.objects
        pos, orn = world.body_pose(body)
        R = np.array(p.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)
        half = np.array([BRICK_SIZES["2x2"][0] / 2, BRICK_SIZES["2x2"][1] / 2, BRICK_HEIGHT / 2])
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        true_top = float((corners @ R.T + pos)[:, 2].max())
        f = world.render()
        z = backproject(f)[..., 2][f.gt_body == body]
        assert z.size > 50
        assert abs(np.percentile(z, 99) - true_top) < 1e-3
        assert abs(z.max() - true_top) < 1e-3


def test_low_resolution_and_noise_are_deterministic():
    spec = load_scene("clearing-v1", 2)
    frames = []
    for _ in range(2):
        with SimWorld(spec, camera=CameraConfig(320, 240, noise=True), seed=5) as world:
            frames.append(world.render())
    a, b = frames
    assert a.rgb.shape == (240, 320, 3) and abs(a.K[0, 0] - 262.5) < 1e-9
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
    assert np.array_equal(a.gt_body, b.gt_body)
    with SimWorld(spec, camera=CameraConfig(320, 240, noise=False), seed=5) as world:
        clean = world.render()
    valid = (a.depth > 0) & (clean.depth > 0)
    assert (clean.depth > 0).sum() > (a.depth > 0).sum()  # dropouts and holes
    err = np.abs(a.depth[valid] - clean.depth[valid])
    assert 0.0 < np.median(err) < 0.005  # millimetre-scale disparity noise at 0.75 m


def test_committed_suites_are_what_the_generator_writes(tmp_path):
    import json

    from objcomp_replay.sim.make_suites import main as make_suites
    from objcomp_replay.sim.scene_spec import SCENES_DIR

    assert make_suites(["--out", str(tmp_path)]) == 0
    for name in ("search-v1", "clearing-v1"):
        assert json.loads((tmp_path / f"{name}.json").read_text()) == json.loads((SCENES_DIR / f"{name}.json").read_text())


@pytest.mark.slow
def test_every_scene_of_both_suites_settles_inside_the_workspace():
    for suite in ("search-v1", "clearing-v1"):
        for spec in load_suite(suite):
            with SimWorld(spec, camera=CameraConfig(320, 240), seed=0) as world:
                assert world.at_rest(), (suite, spec.index)
                assert sorted(world.on_table()) == sorted(world.objects), (suite, spec.index)


@pytest.mark.parametrize("width,height", [(640, 480), (320, 240)])
def test_whole_workspace_is_in_view_at_kinect_range(width, height):
    cam = CameraConfig(width, height)
    T_camera_world = np.linalg.inv(cam.T_world_camera())
    ws = CameraConfig().target  # the camera looks at the workspace centre
    assert ws == (0.0, 0.0, 0.0)
    corners = np.array([[x, y, z, 1.0] for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (0.0, 0.1)])
    q = corners @ T_camera_world.T
    uv = q[:, :3] @ cam.K.T
    uv = uv[:, :2] / uv[:, 2:]
    assert np.all(q[:, 2] > cam.min_range) and np.all(q[:, 2] < 1.2)
    assert np.all((uv >= 0) & (uv < [width, height]))
    # ~50 degrees down from the horizontal
    optical_axis = cam.T_world_camera()[:3, 2]
    assert abs(np.degrees(np.arcsin(-optical_axis[2])) - 50.0) < 1e-6


def test_noisy_depth_is_quantised_in_disparity_like_a_kinect():
    from objcomp_replay.sim.depth_noise import KinectNoiseConfig

    cfg = KinectNoiseConfig()
    with SimWorld(load_scene("search-v1", 5), camera=CameraConfig(320, 240, noise=True), seed=0) as world:
        f = world.render()
    z = f.depth[f.depth > 0].astype(np.float64)
    steps = cfg.baseline_m * cfg.focal_px / z * cfg.subpixel  # disparity in 1/8 pixel units
    assert np.abs(steps - np.round(steps)).max() < 1e-3
    assert z.min() >= world.camera.min_range and z.max() <= world.camera.max_range
    # the depth step between neighbouring disparity levels grows with distance squared
    near, far = np.unique(np.round(z[z < 0.7], 6)), np.unique(np.round(z[z > 1.0], 6))
    assert np.median(np.diff(far)) > 2 * np.median(np.diff(near))
