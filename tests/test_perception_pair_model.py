"""The JSON pair model: numpy prediction equals scikit-learn's, files load safely, output is clipped."""

from __future__ import annotations

import json

import numpy as np
import pytest

from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL
from objcomp_replay.perception.metrics import expected_calibration_error, probability_quality
from objcomp_replay.perception.pair_features import FEATURE_NAMES
from objcomp_replay.perception.pair_model import PairModelError, load_pair_model, model_from_json
from objcomp_replay.perception.training import PairDataset, TrainingSettings, fit_pair_model


def _toy(n: int = 600, seed: int = 0) -> PairDataset:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, len(FEATURE_NAMES)))
    y = (X[:, 0] + 0.5 * X[:, 3] - X[:, 7] + 0.3 * rng.normal(size=n)) > 0
    return PairDataset(X, y, np.arange(n) % 20)


def test_numpy_trees_reproduce_sklearn_and_calibration_keeps_the_ranking():
    settings = TrainingSettings(n_estimators=30, max_depth=3, n_seeds=2)
    data = _toy()
    model, metrics = fit_pair_model(data, settings)
    assert metrics["numpy_vs_sklearn_max_abs_logit_diff"] < 1e-9
    assert model.calib_a > 0  # strictly increasing: no ties introduced
    raw, p = model.raw(data.X), model.predict(data.X, 0.0)
    order = np.argsort(raw)
    assert np.all(np.diff(p[order]) >= 0)
    assert metrics["out_of_fold_calibrated"]["auc"] > 0.9
    assert metrics["out_of_fold_calibrated"]["ece"] < 0.1


def test_json_round_trip_and_clipping(tmp_path):
    model, _ = fit_pair_model(_toy(), TrainingSettings(n_estimators=20, n_seeds=2))
    path = tmp_path / "m.json"
    path.write_text(json.dumps(model.to_json()))
    back = load_pair_model(path, FEATURE_NAMES)
    X = _toy(seed=1).X
    assert np.array_equal(back.predict(X, 1e-3), model.predict(X, 1e-3))
    p = back.predict(X * 100.0, 0.01)
    assert p.min() >= 0.01 and p.max() <= 0.99
    assert back.predict(np.zeros((0, len(FEATURE_NAMES))), 1e-3).shape == (0,)


def test_bad_model_files(tmp_path):
    with pytest.raises(PairModelError, match="not found"):
        load_pair_model(tmp_path / "missing.json", FEATURE_NAMES)
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(PairModelError, match="not JSON"):
        load_pair_model(tmp_path / "junk.json", FEATURE_NAMES)
    (tmp_path / "other.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(PairModelError, match="format"):
        load_pair_model(tmp_path / "other.json", FEATURE_NAMES)
    model, _ = fit_pair_model(_toy(), TrainingSettings(n_estimators=5, n_seeds=2))
    doc = model.to_json()
    doc["feature_names"] = doc["feature_names"][:-1]
    (tmp_path / "feat.json").write_text(json.dumps(doc))
    with pytest.raises(PairModelError, match="other features"):
        load_pair_model(tmp_path / "feat.json", FEATURE_NAMES)
    del doc["trees"]
    with pytest.raises(PairModelError, match="malformed"):
        model_from_json(doc)


def test_shipped_model_loads_with_its_metadata():
    model = load_pair_model(DEFAULT_PAIR_MODEL, FEATURE_NAMES)
    meta = json.loads(DEFAULT_PAIR_MODEL.with_name("pair_model.meta.json").read_text())
    assert meta["settings"]["scenes_per_suite"] <= 50  # disjoint from the held-out last 10
    assert meta["metrics"]["numpy_vs_sklearn_max_abs_logit_diff"] < 1e-9
    assert model.feature.shape[0] == meta["settings"]["n_estimators"] * meta["settings"]["n_seeds"]


def test_calibration_metrics_on_known_cases():
    y = np.array([0, 0, 1, 1], bool)
    assert probability_quality(y, np.array([0.1, 0.2, 0.8, 0.9]))["auc"] == 1.0
    assert expected_calibration_error(y, np.array([0.0, 0.0, 1.0, 1.0]) * 0.999) < 1e-2
    assert expected_calibration_error(y, np.full(4, 0.5)) == pytest.approx(0.0)
    assert expected_calibration_error(np.ones(4, bool), np.full(4, 0.25)) == pytest.approx(0.75)
