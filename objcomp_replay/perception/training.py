"""Training the pair model on simulated scenes and/or real labelled frames, exporting it as JSON.

This module holds the data set, the fit and the export; the labelled pairs are collected by
``evaluation.training_pairs`` (it renders scenes and reads hidden labels, so it sits above the
pipeline, which never imports it). Labels come from the simulator's body masks or, on real OSD frames, from ``label_obj``: a patch
belongs to its majority object and a pair is positive when both belong to the same object
(multi-colour composites make colour alone insufficient, which is the point of the paper). Calibration is cross-fitted by scene (see
``fit_pair_model``), so the Platt map is fitted on scores of pairs the trees never saw.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from sklearn.ensemble import GradientBoostingClassifier
from sklearn.linear_model import LogisticRegression

from objcomp_replay.perception.metrics import probability_quality
from objcomp_replay.perception.pair_features import FEATURE_NAMES
from objcomp_replay.perception.pair_model import FORMAT, VERSION, PairModel, model_from_json


@dataclass(frozen=True)
class TrainingSettings:
    """What a shipped model was trained with (written beside it)."""

    suites: tuple[str, ...] = ("clearing-v1", "search-v1")
    scenes_per_suite: int = 50  # the first N of each suite; evaluation holds out the last 10
    noise_modes: tuple[bool, ...] = (False, True)  # one clean and one Kinect-noise frame per view
    # camera views (azimuth, elevation in degrees) per scene. A second view (135, 60) was tried:
    # sim AUC unchanged (0.952), OSD AUC 0.79 instead of 0.875, so the default is one view
    views: tuple[tuple[float, float], ...] = ((0.0, 50.0),)
    width: int = 640
    height: int = 480
    n_estimators: int = 200
    max_depth: int = 3
    learning_rate: float = 0.08
    subsample: float = 0.8
    n_seeds: int = 3  # boosted models averaged on the log-odds scale (real-data AUC varied +-0.03 by seed)
    seed: int = 0
    # suites whose household boxes and cylinders get printed-packaging textures before rendering
    # (objcomp_replay.sim.household_textures); only the training-only suite training-v1 is meant
    textured_suites: tuple[str, ...] = ()
    # relative total weight of each suite's pairs (empty: every pair weighs 1). The household
    # suite yields ~5x the pairs of a toy-brick suite and would otherwise pull the trees away from
    # the bricks the held-out scenes are made of
    suite_weights: tuple[float, ...] = ()
    # real labelled frames (OSD PNG form) trained on, by name, and the data set they come from
    # (a folder name under the shared data, never a machine path); their pairs form one more
    # "suite" after ``suites`` for ``suite_weights``
    real_frames: tuple[str, ...] = ()
    real_dataset: str = ""


@dataclass
class PairDataset:
    """Features and labels of the in-group pairs of many frames."""

    X: np.ndarray
    y: np.ndarray
    scene: np.ndarray  # (p,) frame/scene id, for splits by scene
    info: dict = field(default_factory=dict)
    suite: np.ndarray | None = None  # (p,) index into settings.suites, for suite balancing

    def weights(self, suite_weights: tuple[float, ...]) -> np.ndarray | None:
        """Per-pair sample weights (mean 1) giving suite k the total share suite_weights[k]."""
        if not suite_weights or self.suite is None:
            return None
        share = np.asarray(suite_weights, dtype=np.float64)
        counts = np.bincount(self.suite, minlength=len(share))
        if len(share) != len(counts) or (share <= 0).any():
            raise ValueError(f"suite_weights {suite_weights} must be one positive number per suite")
        share = share / share[counts > 0].sum()
        per = np.divide(share * len(self.suite), counts, out=np.zeros_like(share), where=counts > 0)
        return per[self.suite]


def concat_datasets(parts: list[PairDataset]) -> PairDataset:
    """One data set of several (scene ids must already be disjoint)."""
    return PairDataset(np.concatenate([p.X for p in parts]), np.concatenate([p.y for p in parts]),
                       np.concatenate([p.scene for p in parts]),
                       {"n_scenes": sum(p.info.get("n_scenes", 0) for p in parts),
                        "collect_s": sum(p.info.get("collect_s", 0.0) for p in parts)},
                       np.concatenate([p.suite for p in parts]))


def subset(data: PairDataset, keep: np.ndarray) -> PairDataset:
    return PairDataset(data.X[keep], data.y[keep], data.scene[keep], dict(data.info),
                       None if data.suite is None else data.suite[keep])


def frame_folds(scenes: np.ndarray, n_folds: int) -> dict[int, int]:
    """Fold of each scene id: sorted ids dealt round-robin (deterministic, no tuning on order)."""
    ids = np.unique(scenes)
    return {int(s): int(k % n_folds) for k, s in enumerate(ids)}


def cross_validated_predictions(data: PairDataset, settings: TrainingSettings, n_folds: int = 5,
                                ) -> tuple[np.ndarray, dict[int, PairModel]]:
    """Out-of-fold calibrated P(same) of every pair, folds grouped by scene (frame), and the fold
    models (fold k never saw a pair of its held-out frames, not even for its Platt map)."""
    fold_of = frame_folds(data.scene, n_folds)
    fold = np.array([fold_of[int(s)] for s in data.scene])
    p = np.zeros(len(data.y))
    models = {}
    for k in range(n_folds):
        held = fold == k
        if not held.any():
            continue
        model, _ = fit_pair_model(subset(data, ~held), settings)
        p[held] = model.predict(data.X[held], 1e-3)
        models[k] = model
    return p, models


def _tree_json(tree) -> dict:
    t = tree.tree_
    leaf = t.children_left < 0
    return {"feature": np.where(leaf, -1, t.feature).tolist(),
            "threshold": np.where(leaf, 0.0, t.threshold).tolist(),
            "left": np.where(leaf, 0, t.children_left).tolist(),
            "right": np.where(leaf, 0, t.children_right).tolist(),
            "value": t.value[:, 0, 0].astype(np.float64).tolist()}


def _boost(X: np.ndarray, y: np.ndarray, settings: TrainingSettings,
           seed: int, weight: np.ndarray | None = None) -> GradientBoostingClassifier:
    return GradientBoostingClassifier(n_estimators=settings.n_estimators,
                                      max_depth=settings.max_depth,
                                      learning_rate=settings.learning_rate,
                                      subsample=settings.subsample,
                                      random_state=seed).fit(X, y, sample_weight=weight)


def _init_raw(gb: GradientBoostingClassifier, X: np.ndarray, lr: float) -> float:
    """sklearn's raw score is init + lr * sum(tree outputs); recover init from one row."""
    tree_sum = sum(est[0].predict(X[:1])[0] for est in gb.estimators_)
    return float(gb.decision_function(X[:1])[0] - lr * tree_sum)


def fit_pair_model(data: PairDataset, settings: TrainingSettings) -> tuple[PairModel, dict]:
    """Seed-averaged boosted trees on all scenes, Platt-calibrated on out-of-fold scores.

    Cross-fitting by scene: fold models trained without scene group k score group k; the Platt map
    is fitted on those held-out scores, so calibration never sees a score of a pair its trees were
    fitted on, and the final trees still use every scene.
    """
    scenes = np.unique(data.scene)
    rng = np.random.default_rng(settings.seed)
    k_folds = max(2, settings.n_seeds)
    fold_of_scene = dict(zip(rng.permutation(scenes).tolist(),
                             (np.arange(len(scenes)) % k_folds).tolist()))
    fold = np.array([fold_of_scene[s] for s in data.scene.tolist()])
    w = data.weights(settings.suite_weights)
    oof = np.zeros(len(data.y))
    for k in range(k_folds):
        held = fold == k
        if held.any() and (~held).any():
            gb = _boost(data.X[~held], data.y[~held], settings, settings.seed + 100 + k,
                        None if w is None else w[~held])
            oof[held] = gb.decision_function(data.X[held])
    platt = LogisticRegression(C=1e6).fit(oof[:, None], data.y, sample_weight=w)
    a, b = float(platt.coef_[0, 0]), float(platt.intercept_[0])
    fits = [_boost(data.X, data.y, settings, settings.seed + k, w) for k in range(settings.n_seeds)]
    trees = [_tree_json(e[0]) for gb in fits for e in gb.estimators_]
    inits = [_init_raw(gb, data.X, settings.learning_rate) for gb in fits]
    # the mean of the models' log-odds is one model with all trees and learning_rate / n_seeds
    doc = {"format": FORMAT, "version": VERSION, "feature_names": list(FEATURE_NAMES),
           "init_raw": float(np.mean(inits)), "learning_rate": settings.learning_rate / len(fits),
           "depth": settings.max_depth + 1, "trees": trees,
           "calibration": {"a": a, "b": b}, "meta": {}}
    model = model_from_json(doc)
    sk_raw = np.mean([gb.decision_function(data.X[:200]) for gb in fits], axis=0)
    check = np.abs(model.raw(data.X[:200]) - sk_raw).max()
    p_oof = 1.0 / (1.0 + np.exp(-(a * oof + b)))
    metrics = {
        "n_pairs": int(len(data.y)), "n_scenes": int(len(scenes)), "folds": k_folds,
        "positive_share": float(data.y.mean()), "platt": {"a": a, "b": b},
        "out_of_fold_uncalibrated": probability_quality(data.y, 1.0 / (1.0 + np.exp(-oof))),
        "out_of_fold_calibrated": probability_quality(data.y, np.clip(p_oof, 1e-3, 1 - 1e-3)),
        "in_sample": probability_quality(data.y, model.predict(data.X, 1e-3)),
        "numpy_vs_sklearn_max_abs_logit_diff": float(check),
        "feature_importance": dict(zip(FEATURE_NAMES, np.mean(
            [gb.feature_importances_ for gb in fits], axis=0).round(4).tolist())),
    }
    return model, metrics


#: settings added after models had shipped: written only when set, so the command line that made
#: an older model still reproduces it byte for byte
_LATER_SETTINGS = ("textured_suites", "suite_weights", "real_frames", "real_dataset")


def _settings_doc(settings: TrainingSettings) -> dict:
    doc = asdict(settings)
    for key in _LATER_SETTINGS:
        if not doc[key]:
            del doc[key]
    return doc


def save_pair_model(model: PairModel, path: str | Path, settings: TrainingSettings,
                    metrics: dict, extra: dict | None = None) -> tuple[Path, Path]:
    """Write ``<name>.json`` (the model) and ``<name>.meta.json`` (settings and metrics)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = _settings_doc(settings)
    sources = (["simulation"] if settings.suites else []) + (["real"] if settings.real_frames else [])
    model.meta = {"trained_on": "+".join(sources), "settings": doc}
    path.write_text(json.dumps(model.to_json(), separators=(",", ":")))
    meta_path = path.with_name(path.stem + ".meta.json")
    meta = {"model": path.name, "settings": doc, "metrics": metrics, **(extra or {})}
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True))
    return path, meta_path
