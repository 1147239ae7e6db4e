"""Training the pair model on simulated scenes and exporting it as JSON.

Labels come from the simulator's body masks: a patch belongs to its majority body and a pair is
positive when both belong to the same body (multi-colour composites make colour alone
insufficient, which is the point of the paper). Scenes are split into a fitting part and a
calibration part *by scene*, so the isotonic map is fitted on pairs the trees never saw.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from sklearn.ensemble import GradientBoostingClassifier
from sklearn.isotonic import IsotonicRegression

from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.perception.metrics import pair_labels, patch_truth, probability_quality
from objcomp_replay.perception.pair_features import FEATURE_NAMES
from objcomp_replay.perception.pair_model import FORMAT, VERSION, PairModel, model_from_json
from objcomp_replay.perception.pipeline import segment_frame


@dataclass(frozen=True)
class TrainingSettings:
    """What a shipped model was trained with (written beside it)."""

    suites: tuple[str, ...] = ("clearing-v1", "search-v1")
    scenes_per_suite: int = 40  # the first N of each suite; evaluation holds out the last 10
    noise_modes: tuple[bool, ...] = (False, True)  # one clean and one Kinect-noise frame per scene
    width: int = 640
    height: int = 480
    calibration_share: float = 0.25  # of the scenes, for the isotonic map
    n_estimators: int = 200
    max_depth: int = 3
    learning_rate: float = 0.08
    subsample: float = 0.8
    seed: int = 0


@dataclass
class PairDataset:
    """Features and labels of the in-group pairs of many frames."""

    X: np.ndarray
    y: np.ndarray
    scene: np.ndarray  # (p,) frame/scene id, for splits by scene
    info: dict = field(default_factory=dict)


def frame_pairs(frame, cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """(X, y) of the usable in-group pairs of one simulated frame."""
    seg = segment_frame(frame.rgb, frame.depth, frame.K, frame.T_world_camera, cfg)
    truth = patch_truth(seg.percept.patch_labels, frame.gt_body, seg.percept.n_patches, -1)
    y, usable = pair_labels(seg.pairs, truth)
    return seg.features[usable], y[usable]


def collect_sim_pairs(settings: TrainingSettings, cfg: PerceptionConfig,
                      progress: bool = False) -> PairDataset:
    """Render the training scenes (noise-free and noisy) and collect their labelled pairs."""
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene

    Xs, ys, ss = [], [], []
    t0 = time.perf_counter()
    sid = 0
    for suite in settings.suites:
        for idx in range(settings.scenes_per_suite):
            cam = CameraConfig(width=settings.width, height=settings.height, noise=False)
            with SimWorld(load_scene(suite, idx), camera=cam, seed=settings.seed) as world:
                for noise in settings.noise_modes:
                    X, y = frame_pairs(world.render(noise=noise), cfg)
                    Xs.append(X)
                    ys.append(y)
                    ss.append(np.full(len(y), sid))
            sid += 1
            if progress:
                print(f"  {suite} #{idx}: {sum(len(y) for y in ys)} pairs so far", flush=True)
    return PairDataset(np.concatenate(Xs), np.concatenate(ys), np.concatenate(ss),
                       {"n_scenes": sid, "collect_s": time.perf_counter() - t0})


def _tree_json(tree) -> dict:
    t = tree.tree_
    leaf = t.children_left < 0
    return {"feature": np.where(leaf, -1, t.feature).tolist(),
            "threshold": np.where(leaf, 0.0, t.threshold).tolist(),
            "left": np.where(leaf, 0, t.children_left).tolist(),
            "right": np.where(leaf, 0, t.children_right).tolist(),
            "value": t.value[:, 0, 0].astype(np.float64).tolist()}


def fit_pair_model(data: PairDataset, settings: TrainingSettings) -> tuple[PairModel, dict]:
    """Boosted trees on the fitting scenes, isotonic calibration on the calibration scenes."""
    scenes = np.unique(data.scene)
    rng = np.random.default_rng(settings.seed)
    cal_scenes = rng.choice(scenes, size=max(1, int(round(len(scenes) * settings.calibration_share))),
                            replace=False)
    cal = np.isin(data.scene, cal_scenes)
    gb = GradientBoostingClassifier(n_estimators=settings.n_estimators, max_depth=settings.max_depth,
                                    learning_rate=settings.learning_rate,
                                    subsample=settings.subsample, random_state=settings.seed)
    gb.fit(data.X[~cal], data.y[~cal])
    # sklearn's raw score = init + lr * sum(tree outputs); recover init from one decision value
    tree_sum = sum(est[0].predict(data.X[:1])[0] for est in gb.estimators_)
    init_raw = float(gb.decision_function(data.X[:1])[0] - settings.learning_rate * tree_sum)
    doc = {"format": FORMAT, "version": VERSION, "feature_names": list(FEATURE_NAMES),
           "init_raw": init_raw, "learning_rate": settings.learning_rate,
           "depth": settings.max_depth + 1, "trees": [_tree_json(e[0]) for e in gb.estimators_],
           "calibration": {"x": [0.0, 1.0], "y": [0.0, 1.0]}, "meta": {}}
    model = model_from_json(doc)
    p_cal = model.predict_uncalibrated(data.X[cal])
    iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(p_cal, data.y[cal])
    model.calib_x = np.asarray(iso.X_thresholds_, np.float64)
    model.calib_y = np.asarray(iso.y_thresholds_, np.float64)
    check = np.abs(model.raw(data.X[:200]) - gb.decision_function(data.X[:200])).max()
    metrics = {
        "n_pairs_fit": int((~cal).sum()), "n_pairs_calibration": int(cal.sum()),
        "positive_share": float(data.y.mean()),
        "fit": probability_quality(data.y[~cal], model.predict(data.X[~cal], 1e-3)),
        "calibration_uncalibrated": probability_quality(data.y[cal], p_cal),
        "calibration_calibrated": probability_quality(data.y[cal], model.predict(data.X[cal], 1e-3)),
        "numpy_vs_sklearn_max_abs_logit_diff": float(check),
        "feature_importance": dict(zip(FEATURE_NAMES, gb.feature_importances_.round(4).tolist())),
    }
    return model, metrics


def save_pair_model(model: PairModel, path: str | Path, settings: TrainingSettings,
                    metrics: dict, extra: dict | None = None) -> tuple[Path, Path]:
    """Write ``<name>.json`` (the model) and ``<name>.meta.json`` (settings and metrics)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.meta = {"trained_on": "simulation", "settings": asdict(settings)}
    path.write_text(json.dumps(model.to_json(), separators=(",", ":")))
    meta_path = path.with_name(path.stem + ".meta.json")
    meta = {"model": path.name, "settings": asdict(settings), "metrics": metrics, **(extra or {})}
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True))
    return path, meta_path
