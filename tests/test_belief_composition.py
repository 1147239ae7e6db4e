"""Belief building from samples: distinct compositions, hypotheses, marginals."""

from __future__ import annotations

import numpy as np

from objcomp_replay.belief import build_belief, sample_compositions
from objcomp_replay.belief.synthetic import clustered_scene


def test_belief_summarises_samples_exactly() -> None:
    p, e, _ = clustered_scene(np.random.default_rng(0), [6, 5])
    res = sample_compositions(p, e, n_samples=1000, n_start=20, seed=1)
    b = build_belief(res.labels, stats=res.stats, seed=1)
    assert abs(b.weights.sum() - 1) < 1e-12
    assert len(np.unique(b.labels, axis=0)) == len(b.labels)  # distinct
    for row in b.labels:  # canonical: labels appear in order 0, 1, 2, ...
        first = [int(row[np.flatnonzero(row == k)[0]]) for k in range(row.max() + 1)]
        assert first == list(range(row.max() + 1))
        assert np.all(np.diff([np.flatnonzero(row == k)[0] for k in range(row.max() + 1)]) > 0)
    # weights are sample frequencies
    for row, w in zip(b.labels, b.weights):
        assert abs(w - np.mean((res.labels == row).all(axis=1))) < 1e-12
    # hypotheses: sorted tuples, in sorted order; each composition's hypotheses partition the patches
    assert b.hypotheses == sorted(b.hypotheses)
    for row, idx in zip(b.labels, b.composition_hypotheses):
        got = sorted(p for h in idx for p in b.hypotheses[h])
        assert got == list(range(11))
        assert {b.hypotheses[h] for h in idx} == {tuple(np.flatnonzero(row == k)) for k in
                                                   range(row.max() + 1)}
    # marginals against direct sample averages
    same = (res.labels[:, :, None] == res.labels[:, None, :]).mean(axis=0)
    assert np.allclose(b.same_object, same)
    assert np.allclose(np.diag(b.same_object), 1)
    for h, ph in zip(b.hypotheses, b.hypothesis_prob):
        inside = np.all(res.labels[:, list(h)] == res.labels[:, [h[0]]], axis=1)
        others = np.delete(np.arange(11), list(h))
        alone = ~np.any(res.labels[:, others] == res.labels[:, [h[0]]], axis=1)
        assert abs(ph - np.mean(inside & alone)) < 1e-12
    assert 0 <= b.most_likely() < len(b.weights) and b.entropy() > 0
