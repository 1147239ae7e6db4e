"""Graph bookkeeping for the connection chain: validation, groups, adjacency and labellings.

The chain's state is one bit per candidate direct connection; everything that consumes samples
wants patch labellings instead, so the conversions live in one place.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def validate_graph(pair_prob: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check and normalise the inputs of the sampler; raise InputError with one clear line.

    Returns (pair_prob as float64, edges as (m, 2) int64).
    """
    p = np.asarray(pair_prob, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != p.shape[1]:
        raise InputError(f"pair_prob must be a square n x n array, got shape {p.shape}")
    n = p.shape[0]
    e = np.asarray(edges)
    if e.size == 0:
        e = np.zeros((0, 2), np.int64)
    if e.ndim != 2 or e.shape[1] != 2:
        raise InputError(f"edges must be an (m, 2) array, got shape {e.shape}")
    if not np.issubdtype(e.dtype, np.integer):
        if not np.all(np.equal(np.mod(e, 1), 0)):
            raise InputError("edges must hold integer patch indices")
    e = e.astype(np.int64)
    if len(e) and (e.min() < 0 or e.max() >= n):
        raise InputError(f"edges refer to patches outside 0..{n - 1}")
    if len(e) and np.any(e[:, 0] >= e[:, 1]):
        raise InputError("every edge (i, j) must have i < j")
    if len(np.unique(e[:, 0] * n + e[:, 1])) != len(e):
        raise InputError("edges contain duplicates")
    if not np.all(np.isfinite(p)):
        raise InputError("pair_prob contains NaN or infinite values")
    if not np.allclose(p, p.T, rtol=0, atol=1e-12):
        raise InputError("pair_prob must be symmetric")
    labels = groups_of(n, e)
    same = labels[:, None] == labels[None, :]
    np.fill_diagonal(same, False)
    inside = p[same]
    if inside.size and (inside.min() <= 0.0 or inside.max() >= 1.0):
        raise InputError("pair_prob must lie strictly inside (0, 1) for every pair within a group "
                         "(clip to [eps, 1 - eps]; otherwise the chain is not ergodic)")
    return p, e


def groups_of(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected components of the candidate graph, numbered by first patch; compositions factor
    over them (the labelling of the all-connected state)."""
    from .gibbs import components_batch

    if n == 0:
        return np.zeros(0, np.int64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    on = np.ones((1, len(e)), np.uint8)
    return components_batch(on, n, np.ascontiguousarray(e[:, 0]),
                            np.ascontiguousarray(e[:, 1]))[0].astype(np.int64)


def adjacency(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR adjacency (ptr, neighbour, edge index) so the numba kernels walk only live neighbours."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    m = len(e)
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    eid = np.concatenate([np.arange(m), np.arange(m)])
    order = np.lexsort((eid, src))
    counts = np.bincount(src, minlength=n) if m else np.zeros(n, np.int64)
    ptr = np.zeros(n + 1, np.int64)
    ptr[1:] = np.cumsum(counts)
    return ptr, dst[order].astype(np.int64), eid[order].astype(np.int64)


def canonical_labels(labels: np.ndarray) -> np.ndarray:
    """Renumber each row by first appearance over patch index, so equal partitions compare equal."""
    from .gibbs import canonical_rows

    lab = np.asarray(labels)
    lab = lab.reshape(-1, lab.shape[-1]) if lab.ndim > 1 else lab.reshape(1, -1)
    if lab.size and lab.min() < 0:
        raise InputError("labels must be non-negative")
    return canonical_rows(np.ascontiguousarray(lab, dtype=np.int64))


def states_to_labels(states: np.ndarray, n: int, edges: np.ndarray) -> np.ndarray:
    """Canonical labellings of connection states: connected components of the switched-on edges."""
    from .gibbs import components_batch

    st = np.ascontiguousarray(np.asarray(states, dtype=np.uint8).reshape(-1, len(edges)))
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return components_batch(st, n, np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]))
