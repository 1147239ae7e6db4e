"""The candidate direct-connection graph and its groups (paper §6.1, docs/method-notes.md).

The paper connects two patches directly "if they occlude each other or if another object occludes
both". Here two patches may be directly connected when they touch in 3D (a depth-continuous shared
boundary), when one occludes the other along their shared boundary (a self-occluding object: a
cup's rim in front of its inside, a stacked brick overhanging the one below), or when both border
a patch lying in front of them: the object may continue behind that occluder, so the belief must be
allowed to join them. Compositions factor over the connected components of
this graph, which is why the groups are computed here once.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from objcomp_replay.perception.boundaries import BoundaryStats
from objcomp_replay.perception.config import PerceptionConfig


def touching_pairs(stats: BoundaryStats, cfg: PerceptionConfig) -> np.ndarray:
    """(n, n) bool, symmetric: enough depth-continuous boundary in either direction."""
    n = stats.boundary_pixels.shape[0]
    c = stats.continuous_pixels[:, :n]
    c = c + c.T
    t = c >= cfg.min_touch_px
    np.fill_diagonal(t, False)
    return t


def occluded_pairs(stats: BoundaryStats, centroids: np.ndarray, touching: np.ndarray,
                   cfg: PerceptionConfig) -> np.ndarray:
    """(n, n) bool, symmetric: both border a common nearer patch, not already touching."""
    n = stats.boundary_pixels.shape[0]
    behind = stats.occluding_pixels[:, :n] >= cfg.min_occluder_px  # behind[i, k]: k occludes i
    b = behind.astype(np.int64)
    share = (b @ b.T) > 0
    if n:
        d = np.linalg.norm(centroids[:, None, :] - centroids[None, :, :], axis=2)
        share &= d <= cfg.max_occluded_gap
    np.fill_diagonal(share, False)
    return share & ~touching


def occluder_occluded_pairs(stats: BoundaryStats, touching: np.ndarray,
                            cfg: PerceptionConfig) -> np.ndarray:
    """(n, n) bool, symmetric: one patch occludes the other along at least ``min_occluder_px``
    boundary pixels (and they do not already touch); empty when the config turns them off."""
    n = stats.boundary_pixels.shape[0]
    if not cfg.occluder_occluded_candidates:
        return np.zeros((n, n), bool)
    behind = stats.occluding_pixels[:, :n] >= cfg.min_occluder_px  # behind[i, k]: k occludes i
    pair = behind | behind.T
    np.fill_diagonal(pair, False)
    return pair & ~touching


def candidate_edges(stats: BoundaryStats, touching: np.ndarray, occluded: np.ndarray,
                    cfg: PerceptionConfig) -> np.ndarray:
    """(m, 2) candidate direct connections: touching, occluder-occluded and common-occluder pairs."""
    return upper_pairs(touching | occluded | occluder_occluded_pairs(stats, touching, cfg))


def upper_pairs(mask: np.ndarray) -> np.ndarray:
    """(m, 2) int64 pairs i < j of a symmetric boolean matrix, in lexicographic order."""
    i, j = np.nonzero(np.triu(mask, 1))
    return np.stack([i, j], axis=1).astype(np.int64).reshape(-1, 2)


def groups_of(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected component of every patch, numbered by each component's lowest patch index."""
    if n == 0:
        return np.zeros(0, np.int64)
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    _, first = np.unique(comp, return_index=True)
    order = np.argsort(first)
    remap = np.empty(len(first), np.int64)
    remap[comp[first[order]]] = np.arange(len(first))
    return remap[comp]
