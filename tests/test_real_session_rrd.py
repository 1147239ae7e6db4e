"""The .rrd of an imported real session draws one frame per 3D view (issue 26, item 3).

Read back with Rerun's own reader (``rerun.chunk.RrdReader``): the scene cloud and the patch
points must be in the same frame -- the camera frame when the bag has no camera pose, the world
frame when it has one. Patch points are back-projected depth pixels, so in the right frame every
one lies on the (subsampled) cloud; in the wrong one they float decimetres away.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader
from scipy.spatial import cKDTree

from objcomp_replay.bags import FrameTopics, read_frames
from objcomp_replay.sources.bag_import import ImportOptions, import_bag
from objcomp_replay.bags.writer import BagLayout, write_rgbd_bag
from recorders import rerun_blueprint as bp

TOPICS = FrameTopics(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                     info="/camera/rgb/camera_info", labels="/ground_truth/instance_labels")
FAST_MCMC = {"n_samples": 400, "n_ess": 50, "n_start": 20}
BAG = "osd_rgbd_2frames.bag"


def _points(rrd: Path, entity: str) -> np.ndarray:
    """Every Points3D position logged at ``entity`` (all steps)."""
    out = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == f"/{entity}" and not chunk.is_static:
            batch = chunk.to_record_batch()
            if "Points3D:positions" in batch.schema.names:
                for row in batch.column("Points3D:positions").to_pylist():
                    if row:
                        out.append(np.asarray(row, dtype=np.float64).reshape(-1, 3))
    return np.concatenate(out) if out else np.zeros((0, 3))


def _strips(rrd: Path, entity: str) -> list[np.ndarray]:
    found = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == f"/{entity}" and not chunk.is_static:
            batch = chunk.to_record_batch()
            if "LineStrips3D:strips" in batch.schema.names:
                for row in batch.column("LineStrips3D:strips").to_pylist():
                    found += [np.asarray(s, dtype=np.float64).reshape(-1, 3) for s in row or []]
    return found


def _transforms(rrd: Path, entity: str) -> list[np.ndarray]:
    found = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == f"/{entity}":
            batch = chunk.to_record_batch()
            if "Transform3D:translation" in batch.schema.names:
                found += [np.asarray(t, dtype=np.float64).reshape(-1)
                          for t in batch.column("Transform3D:translation").to_pylist() if t]
    return found


def _gap(patch: np.ndarray, cloud: np.ndarray) -> float:
    """Median distance (m) from a patch point to the nearest cloud point."""
    return float(np.median(cKDTree(cloud).query(patch)[0]))


def test_unposed_session_draws_cloud_and_patches_in_the_camera_frame(
        shared_data: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "real.rrd"
    import_bag(shared_data / "rosbags" / BAG, tmp_path / "real.mcap",
               ImportOptions(topics=TOPICS, mcmc=FAST_MCMC, seed=7, max_frames=1), rrd=rrd)
    cloud = _points(rrd, bp.CLOUD)
    patches = _points(rrd, bp.PATCH_POINTS)
    assert len(cloud) > 1000 and len(patches) > 100
    # no camera transform: the 3D view is the camera frame (points in front of the camera)
    assert _transforms(rrd, bp.CAMERA) == []
    assert np.median(cloud[:, 2]) > 0.3 and np.median(patches[:, 2]) > 0.3
    assert _gap(patches, cloud) < 0.01, (cloud.mean(0), patches.mean(0))
    # the chosen grasp (contacts, grasp point, approach) is at the patches too
    strips = _strips(rrd, bp.CHOSEN_GRASP)
    assert strips, "no grasp drawn"
    for strip in strips:
        assert cKDTree(patches).query(strip[2])[0] < 0.05, (strip, patches.mean(0))


def test_posed_session_draws_cloud_and_patches_in_the_world_frame(
        shared_data: Path, tmp_path: Path) -> None:
    from objcomp_replay.perception import perceive

    bf = read_frames(shared_data / "rosbags" / BAG, TOPICS)[0]
    T = perceive(bf.frame.rgb, bf.frame.depth, bf.frame.K).T_world_camera
    bag = tmp_path / "posed.bag"
    write_rgbd_bag(bag, [dataclasses.replace(bf.frame, T_world_camera=T, stamp=7.0)],
                   with_pose=True)
    rrd = tmp_path / "posed.rrd"
    import_bag(bag, tmp_path / "posed.mcap",
               ImportOptions(topics=FrameTopics(TOPICS.rgb, TOPICS.depth, TOPICS.info,
                                                pose=BagLayout().pose), mcmc=FAST_MCMC), rrd=rrd)
    (t,) = _transforms(rrd, bp.CAMERA)
    np.testing.assert_allclose(t, T[:3, 3], atol=1e-6)
    cloud = _points(rrd, bp.CLOUD) @ T[:3, :3].T + T[:3, 3]  # the camera's transform applied
    patches = _points(rrd, bp.PATCH_POINTS)
    assert np.all(patches[:, 2] > -0.01)  # world frame: objects on the table at z = 0
    assert _gap(patches, cloud) < 0.01, (cloud.mean(0), patches.mean(0))
