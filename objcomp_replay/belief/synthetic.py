"""Random patch graphs and percepts shaped like perception's output, for tests and benchmarks.

Belief estimation must be checked and timed before (and independently of) perception, so this
module draws scenes with the same structure: patches laid out in a few clusters (groups),
candidate connections between nearby patches of a cluster, and pair probabilities that are high
inside a hidden true object and low across objects, clipped away from 0 and 1 as perception does.
"""

from __future__ import annotations

import numpy as np

from ..types import Patch, Percept


def random_graph(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """A random graph on n patches with m distinct candidate connections, p uniform in [0.05, 0.95]."""
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)], np.int64)
    pick = np.sort(rng.choice(len(pairs), size=min(m, len(pairs)), replace=False))
    p = rng.uniform(0.05, 0.95, (n, n))
    p = np.triu(p, 1)
    p = p + p.T + 0.5 * np.eye(n)
    return p, pairs[pick]


def clustered_scene(rng: np.random.Generator, group_sizes: list[int], *, eps: float = 0.02,
                    radius: float = 0.045) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """pair_prob, edges and the true object of each patch for a scene of ``group_sizes`` clusters.

    Inside a cluster, patches get positions in a 10 cm square and true objects (2-4 patches);
    nearby patches (closer than ``radius``, plus a spanning chain so each cluster is one group)
    are candidate connections. P(same object) ~ 0.8 for a true pair and ~ 0.2 otherwise, noised.
    """
    n = int(sum(group_sizes))
    pos = np.zeros((n, 2))
    truth = np.zeros(n, np.int64)
    edges: list[tuple[int, int]] = []
    start, obj = 0, 0
    for size in group_sizes:
        idx = np.arange(start, start + size)
        pos[idx] = rng.random((size, 2)) * 0.1
        order = idx[np.argsort(pos[idx, 0])]
        k = 0
        while k < size:
            span = int(rng.integers(2, 5))
            truth[order[k:k + span]] = obj
            obj += 1
            k += span
        for a in range(size):
            for b in range(a + 1, size):
                i, j = int(idx[a]), int(idx[b])
                if np.linalg.norm(pos[i] - pos[j]) < radius:
                    edges.append((i, j))
        for a in range(size - 1):
            i, j = sorted((int(order[a]), int(order[a + 1])))
            edges.append((i, j))
        start += size
    e = np.unique(np.array(edges, np.int64).reshape(-1, 2), axis=0)
    same = truth[:, None] == truth[None, :]
    p = np.where(same, 0.8, 0.2) + rng.normal(0, 0.1, (n, n))
    p = np.clip((p + p.T) / 2, eps, 1 - eps)
    np.fill_diagonal(p, 1 - eps)
    return p, e, truth


def box_patch(index: int, centre: np.ndarray, size: float, rng: np.random.Generator, *,
              n_points: int = 60, p_red: float = 0.0, group: int = 0,
              occlusion: float = 0.0) -> Patch:
    """A flat square patch of points at ``centre`` (world frame), facing up."""
    c = np.asarray(centre, np.float64)
    xy = (rng.random((n_points, 2)) - 0.5) * size
    pts = np.column_stack([c[0] + xy[:, 0], c[1] + xy[:, 1], np.full(n_points, c[2])])
    return Patch(index=index, n_pixels=n_points, points=pts, centroid=pts.mean(axis=0),
                 normal=np.array([0.0, 0.0, 1.0]), mean_rgb=np.array([0.5, 0.5, 0.5]),
                 p_red=p_red, area_m2=size * size, occlusion=occlusion, group=group)


def percept_from(patches: list[Patch], pair_prob: np.ndarray, edges: np.ndarray,
                 camera_height: float = 0.8) -> Percept:
    """A Percept around given patches, the camera looking straight down from ``camera_height``."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera z (forward) = world -z
    T[2, 3] = camera_height
    return Percept(patch_labels=np.full((1, 1), -1, np.int32), patches=patches,
                   pair_prob=np.asarray(pair_prob, np.float64),
                   edges=np.asarray(edges, np.int64).reshape(-1, 2), T_world_camera=T)
