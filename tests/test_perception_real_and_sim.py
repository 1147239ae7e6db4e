"""Perception end to end on real OSD Kinect frames and on a simulated scene, plus the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.cli import main
from objcomp_replay.perception import perceive
from objcomp_replay.perception.metrics import patch_truth, segmentation_quality
from objcomp_replay.sources.osd import load_osd_frame, osd_frame_names


@pytest.fixture(scope="module")
def osd(shared_data):
    return shared_data / "osd"


def test_osd_loader(osd):
    assert "learn20" in osd_frame_names(osd)
    frame, gt = load_osd_frame(osd, "learn20")
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.dtype == np.float32 and 0.4 < np.median(frame.depth[frame.depth > 0]) < 2.0
    assert frame.T_world_camera is None and frame.K[0, 0] == 525.0
    assert gt.shape == (480, 640) and set(np.unique(gt)) >= {0, 1, 2}
    with pytest.raises(FileNotFoundError):
        load_osd_frame(osd, "learn999")


def test_osd_frame_segments_objects_not_table(osd):
    frame, gt = load_osd_frame(osd, "learn20")
    pc = perceive(frame.rgb, frame.depth, frame.K)
    assert 3 <= pc.n_patches <= 80
    truth = patch_truth(pc.patch_labels, gt, pc.n_patches, 0)
    q = segmentation_quality(truth)
    assert q["purity"] >= 0.85
    assert (truth.majority >= 2).mean() >= 0.9  # patches are objects, not table
    covered = ((pc.patch_labels >= 0) & (gt >= 2)).sum() / (gt >= 2).sum()
    assert covered > 0.8
    zs = np.array([p.centroid[2] for p in pc.patches])
    assert np.all(zs > 0) and np.all(zs < 0.4)  # world frame: above the estimated table


def test_sim_scene_with_pose():
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene

    with SimWorld(load_scene("clearing-v1", 55), camera=CameraConfig(noise=False), seed=0) as w:
        frame = w.render()
    pc = perceive(frame.rgb, frame.depth, frame.K, frame.T_world_camera)
    truth = patch_truth(pc.patch_labels, frame.gt_body, pc.n_patches, -1)
    assert segmentation_quality(truth)["purity"] >= 0.8
    assert np.array_equal(pc.T_world_camera, frame.T_world_camera)
    lab, gt = pc.patch_labels, frame.gt_body
    # patches cover the objects (measured 0.84 of object pixels on this clearing-v1 scene) and
    # every clearly visible object (>= 400 px; 8 of its 13) is the majority of some patch
    assert ((lab >= 0) & (gt >= 0)).sum() / (gt >= 0).sum() > 0.75
    bodies, counts = np.unique(gt[gt >= 0], return_counts=True)
    assert set(bodies[counts >= 400].tolist()) <= set(truth.majority.tolist())
    assert ((lab >= 0) & (frame.gt_body < 0)).sum() < 0.05 * (lab >= 0).sum()  # few table pixels
    assert all(p.group == pc.groups[p.index] for p in pc.patches)


def test_cli_perceive_writes_overlay(osd, tmp_path, capsys):
    out = tmp_path / "o.png"
    code = main(["perceive", "--rgb", str(osd / "test42_rgb.png"), "--depth",
                 str(osd / "test42_depth_mm.png"), "--fx", "525", "--fy", "525", "--cx", "319.5",
                 "--cy", "239.5", "--png", str(out)])
    assert code == 0 and out.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "patches" in text and "most likely composition" in text
    import cv2

    img = cv2.imread(str(out))
    # patches and pair probabilities | most likely composition, the legend strip underneath
    from objcomp_replay.perception.overlay import LEGEND_HEIGHT

    assert img.shape == (480 + LEGEND_HEIGHT, 1280, 3)
    alone = tmp_path / "p.png"
    assert main(["perceive", "--rgb", str(osd / "test42_rgb.png"), "--depth",
                 str(osd / "test42_depth_mm.png"), "--fx", "525", "--fy", "525", "--cx", "319.5",
                 "--cy", "239.5", "--png", str(alone), "--no-belief"]) == 0
    assert cv2.imread(str(alone)).shape == (480 + LEGEND_HEIGHT, 640, 3)


def test_cli_perceive_bad_input(tmp_path, capsys):
    code = main(["perceive", "--rgb", str(tmp_path / "nope.png"), "--depth", str(tmp_path / "d.png"),
                 "--fx", "1", "--fy", "1", "--cx", "1", "--cy", "1", "--png", str(tmp_path / "o.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no such file" in err[0]
    code = main(["perceive", "--rgb", "x.png", "--png", str(tmp_path / "o.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--depth" in err[0]


def test_cli_train_rejects_overlap_with_held_out_scenes(tmp_path, capsys):
    code = main(["train-pair-model", "--scenes", "55", "--out", str(tmp_path / "m.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "held-out" in err[0]


def test_cli_perceive_sim_scene(tmp_path, capsys):
    out = tmp_path / "sim.png"
    assert main(["perceive", "--suite", "search-v1", "--index", "52", "--png", str(out)]) == 0
    assert out.stat().st_size > 10_000 and "groups" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_train_pair_model_small(tmp_path):
    import json

    from objcomp_replay.perception.pair_features import FEATURE_NAMES
    from objcomp_replay.perception.pair_model import load_pair_model

    out = tmp_path / "m.json"
    assert main(["train-pair-model", "--scenes", "3", "--out", str(out), "--quiet"]) == 0
    model = load_pair_model(out, FEATURE_NAMES)
    meta = json.loads((tmp_path / "m.meta.json").read_text())
    assert meta["settings"]["scenes_per_suite"] == 3
    assert meta["metrics"]["numpy_vs_sklearn_max_abs_logit_diff"] < 1e-9
    assert model.feature.shape[0] > 0
