"""Graph bookkeeping for the connection chain: validation, groups, adjacency and labellings.

The chain's state is one bit per candidate direct connection; everything that consumes samples
wants patch labellings instead, so the conversions live in one place.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InputError
from .labelling import canonical_labels, components_batch  # noqa: F401  (canonical_labels: old home)
from .unionfind import number_by_first_patch, union_to_smaller


def validate_graph(pair_prob: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check and normalise the inputs of the sampler; raise InputError with one clear line.

    Returns (pair_prob as float64, edges as (m, 2) int64).
    """
    p, e, _ = validate_graph_groups(pair_prob, edges)
    return p, e


def validate_graph_groups(pair_prob: np.ndarray, edges: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``validate_graph`` and the groups (``groups_of``) found on the way."""
    p = np.asarray(pair_prob, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != p.shape[1]:
        raise InputError(f"pair_prob must be a square n x n array, got shape {p.shape}")
    e = np.asarray(edges)
    if e.size == 0:
        e = np.zeros((0, 2), np.int64)
    if e.ndim != 2 or e.shape[1] != 2:
        raise InputError(f"edges must be an (m, 2) array, got shape {e.shape}")
    if not np.issubdtype(e.dtype, np.integer):
        if not np.all(np.equal(np.mod(e, 1), 0)):
            raise InputError("edges must hold integer patch indices")
    return _checked(p, e.astype(np.int64))


_PROBLEMS = {
    2: "every edge (i, j) must have i < j",
    3: "edges contain duplicates",
    4: "pair_prob contains NaN or infinite values",
    5: "pair_prob must be symmetric",
    6: "pair_prob must lie strictly inside (0, 1) for every pair within a group "
       "(clip to [eps, 1 - eps]; otherwise the chain is not ergodic)",
}


def _checked(p: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The value checks of ``validate_graph`` on square float64 p and (m, 2) int64 e, in one
    compiled pass (numpy's separate passes cost more than a small scene's sampling of a group);
    also returns the groups (``groups_of``), which the sampler needs next."""
    n = p.shape[0]
    if len(e) and (e.min() < 0 or e.max() >= n):
        raise InputError(f"edges refer to patches outside 0..{n - 1}")
    labels, problem = _graph_problem(np.ascontiguousarray(p), np.ascontiguousarray(e))
    if problem:
        raise InputError(_PROBLEMS[problem])
    return p, e, labels


@njit(cache=True, nogil=True)
def _graph_problem(p, e):
    """First failing check (codes of ``_PROBLEMS``, 0 = none) in validate_graph's order, and the
    groups of the candidate graph (valid only when no problem is found)."""
    n = p.shape[0]
    m = e.shape[0]
    labels = np.zeros(n, np.int64)
    for k in range(m):
        if e[k, 0] >= e[k, 1]:
            return labels, 2
    if m > 1:
        keys = np.empty(m, np.int64)
        for k in range(m):
            keys[k] = e[k, 0] * n + e[k, 1]
        keys.sort()
        for k in range(1, m):
            if keys[k] == keys[k - 1]:
                return labels, 3
    for i in range(n):
        for j in range(n):
            if not np.isfinite(p[i, j]):
                return labels, 4
    for i in range(n):
        for j in range(n):
            if not abs(p[i, j] - p[j, i]) <= 1e-12:
                return labels, 5
    # groups: union-find with the smaller root, numbered by first patch (as groups_of)
    parent = np.arange(n)
    for k in range(m):
        union_to_smaller(parent, e[k, 0], e[k, 1])
    number_by_first_patch(parent, n, np.empty(n, np.int64), labels)
    for i in range(n):
        for j in range(n):
            if i != j and labels[i] == labels[j] and (p[i, j] <= 0.0 or p[i, j] >= 1.0):
                return labels, 6
    return labels, 0


def groups_of(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected components of the candidate graph, numbered by first patch; compositions factor
    over them (the labelling of the all-connected state)."""
    if n == 0:
        return np.zeros(0, np.int64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    on = np.ones((1, len(e)), np.uint8)
    return components_batch(on, n, np.ascontiguousarray(e[:, 0]),
                            np.ascontiguousarray(e[:, 1]))[0].astype(np.int64)


def adjacency(n: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR adjacency (ptr, neighbour, edge index) so the numba kernels walk only live neighbours
    (``csr_adjacency``, the one builder)."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return csr_adjacency(int(n), np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]))


@njit(cache=True, nogil=True)
def csr_adjacency(n, eu, ev):
    """CSR adjacency (ptr, neighbour, edge index): per patch its (neighbour, edge) pairs by edge index.

    The order matters: Algorithm 1's flood fill visits neighbours in this order, and the order of
    the visited set is the summation order of D, so every caller builds it here.
    """
    m = eu.shape[0]
    ptr = np.zeros(n + 1, np.int64)
    for k in range(m):
        ptr[eu[k] + 1] += 1
        ptr[ev[k] + 1] += 1
    for u in range(n):
        ptr[u + 1] += ptr[u]
    fill = ptr[:n].copy()
    nbr = np.empty(2 * m, np.int64)
    eid = np.empty(2 * m, np.int64)
    for k in range(m):  # increasing edge index, so each patch's list is sorted by edge
        a = eu[k]
        b = ev[k]
        nbr[fill[a]] = b
        eid[fill[a]] = k
        fill[a] += 1
        nbr[fill[b]] = a
        eid[fill[b]] = k
        fill[b] += 1
    return ptr, nbr, eid


def states_to_labels(states: np.ndarray, n: int, edges: np.ndarray) -> np.ndarray:
    """Canonical labellings of connection states: connected components of the switched-on edges."""
    st = np.ascontiguousarray(np.asarray(states, dtype=np.uint8).reshape(-1, len(edges)))
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return components_batch(st, n, np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]))
