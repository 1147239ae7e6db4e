"""Labelled pair data for training the pair model: rendered simulated scenes and real OSD frames.

The collecting half of pair-model training. It renders scenes in the simulator and reads the
labels of real frames (hidden truth both), so it sits with the evaluation code above the pipeline;
``perception.training`` keeps the half the pipeline's model comes from (the data set, fitting,
export). Labels come from the simulator's body masks or, on real OSD frames, from ``label_obj``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.perception.metrics import pair_labels, patch_truth
from objcomp_replay.perception.pair_features import FEATURE_NAMES
from objcomp_replay.perception.pipeline import segment_frame
from objcomp_replay.perception.training import PairDataset, TrainingSettings
from objcomp_replay.seeding import stage_rng
from objcomp_replay.sources.osd import load_osd_frame


def load_training_suite(name: str) -> list:
    """A published suite (``datasets/scenes``) or a training-only one (``datasets/scenes/training``).

    Training-only suites sit in a sub-folder so that nothing iterating the published suites
    (demo panels, benchmarks, episodes) picks them up.
    """
    from objcomp_replay.sim import load_suite
    from objcomp_replay.sim.make_suites import TRAINING_SCENES_DIR
    from objcomp_replay.sim.scene_spec import SCENES_DIR

    if (SCENES_DIR / f"{name}.json").is_file():
        return load_suite(name)
    return load_suite(name, TRAINING_SCENES_DIR)


def frame_pairs(frame, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(X, y) of the usable in-group pairs of one simulated frame."""
    seg = segment_frame(frame.rgb, frame.depth, frame.K, frame.T_world_camera, cfg)
    truth = patch_truth(seg.percept.patch_labels, frame.gt_body, seg.percept.n_patches, -1)
    y, usable = pair_labels(seg.pairs, truth)
    return seg.features[usable], y[usable]


def collect_sim_pairs(settings: TrainingSettings, cfg: PerceptionConfig,
                      progress: bool = False) -> PairDataset:
    """Render the training scenes (noise-free and noisy) and collect their labelled pairs."""
    from objcomp_replay.sim import CameraConfig, SimWorld
    from objcomp_replay.sim.household_textures import apply_packaging_textures

    Xs, ys, ss, us = [], [], [], []
    t0 = time.perf_counter()
    sid = 0
    for k_suite, suite in enumerate(settings.suites):
        specs = load_training_suite(suite)
        for idx in range(settings.scenes_per_suite):
            for azimuth, elevation in settings.views:
                cam = CameraConfig(width=settings.width, height=settings.height, noise=False,
                                   azimuth_deg=azimuth, elevation_deg=elevation)
                with SimWorld(specs[idx], camera=cam, seed=settings.seed) as world:
                    if suite in settings.textured_suites:
                        apply_packaging_textures(world, stage_rng(settings.seed, idx, f"texture:{suite}"))
                    for noise in settings.noise_modes:
                        X, y = frame_pairs(world.render(noise=noise), cfg)
                        Xs.append(X)
                        ys.append(y)
                        ss.append(np.full(len(y), sid))
                        us.append(np.full(len(y), k_suite))
            sid += 1
            if progress:
                print(f"  {suite} #{idx}: {sum(len(y) for y in ys)} pairs so far", flush=True)
    return PairDataset(np.concatenate(Xs), np.concatenate(ys), np.concatenate(ss),
                       {"n_scenes": sid, "collect_s": time.perf_counter() - t0}, np.concatenate(us))


def collect_real_pairs(directory: str | Path, names: tuple[str, ...], cfg: PerceptionConfig,
                       first_scene: int = 0, suite_index: int = 0) -> PairDataset:
    """Labelled in-group pairs of real OSD frames, one scene id per frame (for splits by frame).

    Frames have no camera pose, so they are segmented as ``perceive`` segments real frames
    (table estimated; surface patches under ``segmenter="auto"``). The table (label 1) counts as
    an object of its own and unlabelled pixels (0) as no truth, as in ``evaluation.labels``.
    """
    Xs, ys, ss = [], [], []
    t0 = time.perf_counter()
    for k, name in enumerate(names):
        frame, labels = load_osd_frame(directory, name)
        seg = segment_frame(frame.rgb, frame.depth, frame.K, None, cfg)
        truth = patch_truth(seg.percept.patch_labels, labels, seg.percept.n_patches, 0)
        y, usable = pair_labels(seg.pairs, truth)
        Xs.append(seg.features[usable])
        ys.append(y[usable])
        ss.append(np.full(int(usable.sum()), first_scene + k))
    X = np.concatenate(Xs) if Xs else np.zeros((0, len(FEATURE_NAMES)))
    y = np.concatenate(ys) if ys else np.zeros(0, bool)
    scene = np.concatenate(ss) if ss else np.zeros(0, np.int64)
    return PairDataset(X, y, scene, {"n_scenes": len(names), "collect_s": time.perf_counter() - t0},
                       np.full(len(y), suite_index))
