"""The same-object pair classifier as plain JSON, evaluated with numpy.

Training (scikit-learn gradient boosting + Platt calibration, see ``training.py``) exports the
fitted trees and the two calibration numbers; loading never unpickles or executes anything, so a
model file from anywhere is safe to open. Prediction walks all trees in lock-step over all pairs
(one vectorised step per tree level).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from objcomp_replay.errors import PerceptionError

FORMAT = "objcomp-replay/pair-model"
VERSION = 2  # 2: Platt calibration (isotonic steps tied many real pairs, costing AUC)


class PairModelError(PerceptionError):
    """The pair model file is missing, malformed, or made for other features."""


@dataclass
class PairModel:
    """Boosted regression trees on the log-odds scale, then P = sigmoid(a * logit + b).

    A strictly increasing (Platt) map keeps the trees' ranking of pairs: isotonic calibration was
    tried first and its flat steps tied pairs, costing 0.045 ROC AUC on the real OSD frames.
    """

    feature_names: tuple[str, ...]
    init_raw: float
    learning_rate: float
    feature: np.ndarray  # (T, nodes) int64, -1 at leaves (trees padded to equal node counts)
    threshold: np.ndarray  # (T, nodes) float64
    left: np.ndarray  # (T, nodes) int64
    right: np.ndarray  # (T, nodes) int64
    value: np.ndarray  # (T, nodes) float64 leaf outputs
    depth: int
    calib_a: float  # Platt slope (> 0) on the boosted log-odds
    calib_b: float
    meta: dict
    n_nodes: np.ndarray  # (T,) real node count of each tree

    def raw(self, X: np.ndarray) -> np.ndarray:
        """Boosted log-odds of (p, F) features."""
        X = np.asarray(X, dtype=np.float64)
        T = self.feature.shape[0]
        node = np.zeros((T, X.shape[0]), np.int64)
        rows = np.arange(T)[:, None]
        cols = np.arange(X.shape[0])[None, :]
        for _ in range(self.depth):
            f = self.feature[rows, node]
            leaf = f < 0
            x = X[cols, np.maximum(f, 0)]
            go_left = x <= self.threshold[rows, node]
            nxt = np.where(go_left, self.left[rows, node], self.right[rows, node])
            node = np.where(leaf, node, nxt)
        return self.init_raw + self.learning_rate * self.value[rows, node].sum(axis=0)

    def predict_uncalibrated(self, X: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp(-self.raw(X)))

    def predict(self, X: np.ndarray, eps: float) -> np.ndarray:
        """Calibrated P(same object), clipped to [eps, 1 - eps]."""
        if len(X) == 0:
            return np.zeros(0)
        p = 1.0 / (1.0 + np.exp(-(self.calib_a * self.raw(X) + self.calib_b)))
        return np.clip(p, eps, 1.0 - eps)

    def to_json(self) -> dict:
        trees = []
        for t in range(self.feature.shape[0]):
            m = int(self.n_nodes[t])
            trees.append({"feature": self.feature[t, :m].tolist(),
                          "threshold": self.threshold[t, :m].tolist(),
                          "left": self.left[t, :m].tolist(), "right": self.right[t, :m].tolist(),
                          "value": self.value[t, :m].tolist()})
        return {"format": FORMAT, "version": VERSION, "feature_names": list(self.feature_names),
                "init_raw": self.init_raw, "learning_rate": self.learning_rate, "depth": self.depth,
                "trees": trees, "calibration": {"a": self.calib_a, "b": self.calib_b},
                "meta": self.meta}


def model_from_json(doc: dict) -> PairModel:
    """Build a model from its JSON document, checking every field it needs."""
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise PairModelError(f"not a pair model of format {FORMAT} v{VERSION}")
    try:
        trees = doc["trees"]
        size = max(len(t["feature"]) for t in trees)
        T = len(trees)
        feature = np.full((T, size), -1, np.int64)
        threshold = np.zeros((T, size))
        left = np.zeros((T, size), np.int64)
        right = np.zeros((T, size), np.int64)
        value = np.zeros((T, size))
        for t, tr in enumerate(trees):
            m = len(tr["feature"])
            feature[t, :m] = tr["feature"]
            threshold[t, :m] = tr["threshold"]
            left[t, :m] = tr["left"]
            right[t, :m] = tr["right"]
            value[t, :m] = tr["value"]
        return PairModel(tuple(doc["feature_names"]), float(doc["init_raw"]),
                         float(doc["learning_rate"]), feature, threshold, left, right, value,
                         int(doc["depth"]), float(doc["calibration"]["a"]),
                         float(doc["calibration"]["b"]), dict(doc.get("meta", {})),
                         np.array([len(t["feature"]) for t in trees], np.int64))
    except (KeyError, TypeError, ValueError) as exc:
        raise PairModelError(f"malformed pair model: {exc}") from exc


def load_pair_model(path: str | Path, feature_names: tuple[str, ...]) -> PairModel:
    """Load and check that the model was trained on exactly these features."""
    path = Path(path)
    if not path.is_file():
        raise PairModelError(f"pair model not found at {path}; "
                             "create it with `objcomp-replay train-pair-model`")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PairModelError(f"pair model {path} is not JSON: {exc}") from exc
    model = model_from_json(doc)
    if model.feature_names != tuple(feature_names):
        raise PairModelError(f"pair model {path} was trained on other features; retrain it")
    return model
