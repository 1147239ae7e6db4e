"""The exact stationary law of the Algorithm-1 chain on small graphs, for validating the sampler.

With m candidate connections the chain lives on 2^m connection states; for m up to ~14 its
transition matrix can be written down (each step picks a connection with probability 1/m and
sets it by P(delta = 1 | rest)), solved for its stationary vector and pushed to partitions of the
patches. This is a plain-Python transcription of Algorithm 1's probabilities, independent of the
numba kernels, so agreement between the two is evidence for both.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import InputError
from .graph import validate_graph

MAX_EXACT_EDGES = 14


def _components(n: int, edges: np.ndarray, on: list[bool]) -> list[int]:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for (i, j), o in zip(edges.tolist(), on):
        if o:
            a, b = find(i), find(j)
            if a != b:
                parent[max(a, b)] = min(a, b)
    root = [find(i) for i in range(n)]
    first: dict[int, int] = {}
    return [first.setdefault(r, len(first)) for r in root]


def p_on_reference(pair_prob: np.ndarray, edges: np.ndarray, on: list[bool], e: int) -> float:
    """Algorithm 1, lines 2-7, for connection e of state ``on``, in plain Python."""
    n = pair_prob.shape[0]
    off = list(on)
    off[e] = False
    lab = _components(n, edges, off)
    i, j = int(edges[e, 0]), int(edges[e, 1])
    if lab[i] == lab[j]:
        U, V = [i], [j]
    else:
        U = [u for u in range(n) if lab[u] == lab[i]]
        V = [v for v in range(n) if lab[v] == lab[j]]
    l1 = sum(np.log(pair_prob[u, v]) for u in U for v in V)
    l0 = sum(np.log1p(-pair_prob[u, v]) for u in U for v in V)
    return float(1.0 / (1.0 + np.exp(l0 - l1)))


def transition_matrix(pair_prob: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(2^m, 2^m) transition matrix; state s has connection e on iff bit e of s is set."""
    p, e = validate_graph(pair_prob, edges)
    m = len(e)
    if m > MAX_EXACT_EDGES:
        raise InputError(f"exact enumeration is limited to {MAX_EXACT_EDGES} connections, got {m}")
    S = 1 << m
    P = np.zeros((S, S))
    for s in range(S):
        on = [bool((s >> k) & 1) for k in range(m)]
        for k in range(m):
            p1 = p_on_reference(p, e, on, k)
            s1 = s | (1 << k)
            s0 = s & ~(1 << k)
            P[s, s1] += p1 / m
            P[s, s0] += (1.0 - p1) / m
    return P


def stationary(P: np.ndarray) -> np.ndarray:
    """Stationary row vector pi (pi P = pi, sum 1) by a direct linear solve."""
    S = P.shape[0]
    A = P.T - np.eye(S)
    A[-1, :] = 1.0
    b = np.zeros(S)
    b[-1] = 1.0
    pi = scipy.linalg.solve(A, b)
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum()


def partition_distribution(pair_prob: np.ndarray, edges: np.ndarray,
                           state_prob: np.ndarray | None = None) -> dict[tuple[int, ...], float]:
    """Law over canonical labellings: the chain's stationary law, or ``state_prob`` if given."""
    p, e = validate_graph(pair_prob, edges)
    n, m = p.shape[0], len(e)
    pi = stationary(transition_matrix(p, e)) if state_prob is None else state_prob
    out: dict[tuple[int, ...], float] = {}
    for s in range(1 << m):
        key = tuple(_components(n, e, [bool((s >> k) & 1) for k in range(m)]))
        out[key] = out.get(key, 0.0) + float(pi[s])
    return out


def independent_state_prob(pair_prob: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Law of connection states when each connection is on with P(c_ij) on its own (the naive model)."""
    p, e = validate_graph(pair_prob, edges)
    m = len(e)
    pe = p[e[:, 0], e[:, 1]]
    s = np.arange(1 << m)
    bits = (s[:, None] >> np.arange(m)[None, :]) & 1
    return np.prod(np.where(bits == 1, pe[None, :], 1.0 - pe[None, :]), axis=1)


def empirical_distribution(labels: np.ndarray, weights: np.ndarray | None = None
                           ) -> dict[tuple[int, ...], float]:
    """Law over canonical labellings of weighted samples (rows must already be canonical)."""
    lab = np.asarray(labels)
    w = np.full(len(lab), 1.0 / len(lab)) if weights is None else np.asarray(weights, float)
    out: dict[tuple[int, ...], float] = {}
    for row, wi in zip(map(tuple, lab.tolist()), w.tolist()):
        out[row] = out.get(row, 0.0) + wi
    return out


def total_variation(a: dict, b: dict) -> float:
    """Total variation distance between two laws given as {outcome: probability}."""
    keys = set(a) | set(b)
    return 0.5 * sum(abs(a.get(k, 0.0) - b.get(k, 0.0)) for k in keys)
