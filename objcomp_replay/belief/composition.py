"""From sample labellings to a ``types.Belief``: distinct compositions, hypotheses and marginals.

Planning works per object hypothesis (a grasp per distinct patch set), so the belief is stored
as distinct compositions with weights plus an index of the distinct hypotheses; repeated samples
collapse into counts, which is also what the history likelihood multiplies.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..types import Belief
from .sampler import _canonical_rows


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """np.unique(a, axis=0, return_inverse=True, return_counts=True) for small non-negative ints.

    Rows become byte strings (uint8, or big-endian uint16 beyond 255 so byte order is numeric
    order) and a dict does the grouping; sorting the few distinct keys keeps the lexicographic
    order of np.unique at a fraction of its cost on void-typed rows.
    """
    arr = np.asarray(a)
    narrow = arr.astype(np.uint8) if arr.max(initial=0) < 256 else arr.astype(">u2")
    narrow = np.ascontiguousarray(narrow)
    keys = [r.tobytes() for r in narrow]
    first: dict[bytes, int] = {}
    for k, key in enumerate(keys):
        first.setdefault(key, k)
    ordered = sorted(first)
    rank = {key: r for r, key in enumerate(ordered)}
    inv = np.fromiter((rank[k] for k in keys), np.int64, len(keys))
    uniq = arr[[first[k] for k in ordered]]
    counts = np.bincount(inv, minlength=len(ordered))
    return uniq, inv, counts


def distinct_compositions(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct canonical rows (lexicographic order) and how many samples each had."""
    lab = np.asarray(labels)
    if lab.ndim != 2:
        raise InputError(f"sample labels must be a (n_samples, n_patches) array, got {lab.shape}")
    if len(lab) == 0:
        raise InputError("no samples to build a belief from")
    if lab.shape[1] == 0:
        return np.zeros((1, 0), np.int32), np.array([len(lab)], np.int64)
    canon = _canonical_rows(lab.astype(np.int64))
    uniq, _, counts = unique_rows(canon)
    return uniq.astype(np.int32), counts.astype(np.int64)


def hypotheses_of(compositions: np.ndarray) -> tuple[list[tuple[int, ...]], list[np.ndarray]]:
    """Distinct patch sets (sorted tuples, sorted lexicographically) and each composition's indices.

    Vectorised: every (composition, label) pair becomes a membership row; np.unique over those
    rows finds the distinct hypotheses at once.
    """
    comps = np.asarray(compositions, np.int64)
    C, n = comps.shape
    if n == 0:
        return [], [np.zeros(0, np.int64) for _ in range(C)]
    n_lab = comps.max(axis=1) + 1
    L = int(n_lab.max())
    member = comps[:, None, :] == np.arange(L)[None, :, None]  # (C, L, n)
    valid = np.arange(L)[None, :] < n_lab[:, None]  # (C, L)
    rows = member[valid]  # (sum n_lab, n), composition-major, label order
    uniq, inv, _ = unique_rows(rows)
    tuples = [tuple(np.flatnonzero(r).tolist()) for r in uniq]
    order = sorted(range(len(tuples)), key=tuples.__getitem__)
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    hyps = [tuples[k] for k in order]
    ids = rank[inv]
    splits = np.cumsum(n_lab)[:-1]
    comp_h = [np.sort(chunk) for chunk in np.split(ids, splits)]
    return hyps, comp_h


def marginals(compositions: np.ndarray, weights: np.ndarray, n_hyp: int,
              comp_h: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Hypothesis marginals and pairwise same-object marginals under ``weights``."""
    w = np.asarray(weights, np.float64)
    hp = np.zeros(n_hyp)
    if comp_h:
        lens = np.array([len(ix) for ix in comp_h])
        if lens.sum():
            np.add.at(hp, np.concatenate(comp_h), np.repeat(w, lens))
    comps = np.asarray(compositions, np.int64)
    C, n = comps.shape
    if n == 0:
        return hp, np.zeros((0, 0))
    L = int(comps.max()) + 1
    onehot = (comps[:, :, None] == np.arange(L)[None, None, :]).astype(np.float64)  # (C, n, L)
    same = np.einsum("c,cil,cjl->ij", w, onehot, onehot, optimize=True)
    return hp, same


def make_belief(compositions: np.ndarray, weights: np.ndarray, *, stats: dict[str, Any] | None,
                seed: int, degenerate: bool = False) -> Belief:
    """Assemble a Belief from distinct compositions and their (normalised) weights."""
    hyps, comp_h = hypotheses_of(compositions)
    hp, same = marginals(compositions, weights, len(hyps), comp_h)
    return Belief(labels=compositions.astype(np.int32), weights=np.asarray(weights, np.float64),
                  hypotheses=hyps, composition_hypotheses=comp_h, hypothesis_prob=hp,
                  same_object=same, stats=dict(stats or {}), seed=int(seed),
                  degenerate=bool(degenerate))


def build_belief(sample_labels: np.ndarray, *, stats: dict[str, Any] | None = None,
                 seed: int = 0) -> Belief:
    """The prior belief of equally weighted samples: weight = sample count / number of samples."""
    comps, counts = distinct_compositions(sample_labels)
    st = dict(stats or {})
    st["n_compositions"] = int(len(comps))
    return make_belief(comps, counts / counts.sum(), stats=st, seed=seed)
