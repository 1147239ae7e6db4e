"""Union-find on a parent array, the one form every compiled kernel here uses.

Roots are always the smaller index, so a component's root is its smallest patch: labels built
from roots are then already ordered by first appearance, whichever path a union took.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def find_root(parent, x):
    """Root of ``x``; path halving shortens later searches and never changes a root."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True, nogil=True, inline="always")
def union_to_smaller(parent, a, b):
    """Join the components of ``a`` and ``b`` under the smaller of their roots."""
    a = find_root(parent, a)
    b = find_root(parent, b)
    if a < b:
        parent[b] = a
    elif b < a:
        parent[a] = b


@njit(cache=True, nogil=True, inline="always")
def join_switched_on(parent, n, on, eu, ev):
    """Reset ``parent[:n]`` and join every connection e with ``on[e]`` (one chain state)."""
    for i in range(n):
        parent[i] = i
    for e in range(eu.shape[0]):
        if on[e]:
            union_to_smaller(parent, eu[e], ev[e])


@njit(cache=True, nogil=True, inline="always")
def number_by_first_patch(parent, n, relabel, out):
    """Write into ``out[:n]`` each patch's component numbered by first appearance over patch
    index (the canonical labelling); ``relabel`` is scratch of at least n entries."""
    for i in range(n):
        relabel[i] = -1
    nxt = 0
    for i in range(n):
        a = find_root(parent, i)
        if relabel[a] < 0:
            relabel[a] = nxt
            nxt += 1
        out[i] = relabel[a]
