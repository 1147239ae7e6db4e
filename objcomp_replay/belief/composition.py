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
    """np.unique(a, axis=0, return_inverse=True, return_counts=True) for integer rows, via lexsort.

    Same lexicographic order as np.unique, without its slow sort of void-typed rows.
    """
    arr = np.asarray(a)
    N = len(arr)
    if arr.shape[1] == 0:
        return arr[:1], np.zeros(N, np.int64), np.array([N], np.int64)
    order = np.lexsort(arr.T[::-1])  # column 0 is the primary key
    sa = arr[order]
    new = np.empty(N, bool)
    new[0] = True
    new[1:] = np.any(sa[1:] != sa[:-1], axis=1)
    gid = np.cumsum(new) - 1
    inv = np.empty(N, np.int64)
    inv[order] = gid
    return sa[new], inv, np.bincount(gid)


def _pack_members(rows: np.ndarray) -> np.ndarray:
    """Boolean membership rows (N, n) as (N, ceil(n / 64)) uint64 words, for fast grouping."""
    packed = np.packbits(rows, axis=1, bitorder="little")
    width = -(-packed.shape[1] // 8) * 8
    padded = np.zeros((len(rows), width), np.uint8)
    padded[:, :packed.shape[1]] = packed
    return padded.view(np.uint64)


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
    words = _pack_members(rows)
    _, inv, _ = unique_rows(words)
    first = np.full(int(inv.max()) + 1, len(inv), np.int64)
    np.minimum.at(first, inv, np.arange(len(inv)))
    tuples = [tuple(np.flatnonzero(rows[r]).tolist()) for r in first]
    order = sorted(range(len(tuples)), key=tuples.__getitem__)
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    hyps = [tuples[k] for k in order]
    ids = rank[inv]
    splits = np.cumsum(n_lab)[:-1]
    comp_h = [np.sort(chunk) for chunk in np.split(ids, splits)]
    return hyps, comp_h


def marginals(compositions: np.ndarray, weights: np.ndarray, hypotheses: list[tuple[int, ...]],
              comp_h: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Hypothesis marginals P(h is an object) and pairwise same-object marginals.

    Two patches are in one object exactly when some hypothesis holding both is, so
    same[i, j] = sum_h P(h) [i, j in h] = M^T diag(P) M with M the hypothesis membership matrix.
    """
    w = np.asarray(weights, np.float64)
    n = np.asarray(compositions).shape[1]
    hp = np.zeros(len(hypotheses))
    if comp_h:
        lens = np.array([len(ix) for ix in comp_h])
        if lens.sum():
            np.add.at(hp, np.concatenate(comp_h), np.repeat(w, lens))
    M = np.zeros((len(hypotheses), n))
    for k, h in enumerate(hypotheses):
        M[k, list(h)] = 1.0
    return hp, (M * hp[:, None]).T @ M


def make_belief(compositions: np.ndarray, weights: np.ndarray, *, stats: dict[str, Any] | None,
                seed: int, degenerate: bool = False) -> Belief:
    """Assemble a Belief from distinct compositions and their (normalised) weights."""
    hyps, comp_h = hypotheses_of(compositions)
    hp, same = marginals(compositions, weights, hyps, comp_h)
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
