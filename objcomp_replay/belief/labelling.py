"""Canonical labellings of compositions, the one implementation every module calls.

A composition is a labelling of the patches; two labellings are the same partition iff their
canonical forms are equal: labels renumbered 0, 1, ... by first appearance over patch index.
Compiled kernels (``components_batch`` from connection states, ``canonical_rows`` from any
non-negative labels, the per-group helpers the sampler uses) and ``canonical_labels``, the
checked entry point for numpy callers (belief, bag scoring, synthetic beliefs).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InputError
from .unionfind import find_root, join_switched_on, number_by_first_patch


def canonical_labels(labels: np.ndarray) -> np.ndarray:
    """(rows, n) int32: each row renumbered by first appearance over patch index, so equal
    partitions compare equal. A 1-D labelling is one row; labels must be non-negative."""
    lab = np.asarray(labels)
    lab = lab.reshape(-1, lab.shape[-1]) if lab.ndim > 1 else lab.reshape(1, -1)
    if lab.size and lab.min() < 0:
        raise InputError("labels must be non-negative")
    return canonical_rows(np.ascontiguousarray(lab, dtype=np.int64))


@njit(cache=True, nogil=True)
def components_batch(states, n, eu, ev):
    """Canonical labellings (first appearance over patch index) of many connection states."""
    n_rows = states.shape[0]
    out = np.empty((n_rows, n), np.int32)
    parent = np.empty(n, np.int64)
    relabel = np.empty(n, np.int64)
    for r in range(n_rows):
        join_switched_on(parent, n, states[r], eu, ev)
        number_by_first_patch(parent, n, relabel, out[r])
    return out


@njit(cache=True, nogil=True)
def canonical_rows(labels):
    """Renumber each row's non-negative labels by first appearance over patch index."""
    n_rows, n = labels.shape
    out = np.empty((n_rows, n), np.int32)
    big = 0
    for r in range(n_rows):
        for i in range(n):
            if labels[r, i] + 1 > big:
                big = labels[r, i] + 1
    relabel = np.full(max(big, 1), -1, np.int64)
    for r in range(n_rows):
        nxt = 0
        for i in range(n):
            lab = labels[r, i]
            if relabel[lab] < 0:
                relabel[lab] = nxt
                nxt += 1
            out[r, i] = relabel[lab]
        for i in range(n):
            relabel[labels[r, i]] = -1
    return out


@njit(cache=True, nogil=True)
def group_labels_into(states, eu, ev, patches, labels, changed):
    """Write one group's component labels into ``labels``: each patch gets the smallest patch
    index of its component (union-find keeps the smaller root), which is all the canonical
    numbering needs (``canonical_changed``).

    Consecutive pruned samples often hold the same state (the chain changes a connection on a
    minority of steps), so a row equal to the previous one copies its labels instead of running
    union-find again; ``changed[r]`` records rows where this group's state differs from row r-1.
    """
    n_rows, m = states.shape
    ng = patches.shape[0]
    parent = np.empty(ng, np.int64)
    for r in range(n_rows):
        same = r > 0
        if same:
            for e in range(m):
                if states[r, e] != states[r - 1, e]:
                    same = False
                    break
        if same:
            for k in range(ng):
                labels[r, patches[k]] = labels[r - 1, patches[k]]
            continue
        changed[r] = True
        join_switched_on(parent, ng, states[r], eu, ev)
        for k in range(ng):
            labels[r, patches[k]] = patches[find_root(parent, k)]


@njit(cache=True, nogil=True)
def canonical_changed(labels, changed):
    """``canonical_rows`` of rows whose labels are each component's smallest patch index.

    The canonical number of a component is the rank of its smallest patch among the components'
    smallest patches (first appearance over patch index), so one prefix count per row gives
    it without a relabelling table; a row where nothing changed copies the previous row.
    """
    n_rows, n = labels.shape
    out = np.empty((n_rows, n), np.int32)
    rank = np.empty(max(n, 1), np.int64)
    for r in range(n_rows):
        if r > 0 and not changed[r]:
            for i in range(n):
                out[r, i] = out[r - 1, i]
            continue
        c = -1
        for i in range(n):
            if labels[r, i] == i:
                c += 1
            rank[i] = c
        for i in range(n):
            out[r, i] = rank[labels[r, i]]
    return out
