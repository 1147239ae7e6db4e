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
