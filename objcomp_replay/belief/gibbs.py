"""numba kernels of Algorithm 1 (one Gibbs step over a direct connection): the chain kernel.

The chain spends its whole life in these loops (hundreds of chains in CFTP, tens of thousands of
steps in the sampling phase), so they are compiled; ``cache=True`` keeps the compile cost out of
every process after the first, and ``nogil`` lets callers run groups in threads.

A chain state is a uint8 vector, one entry per candidate connection (delta_e); a set of chains is
a (chains, m) array. ``run_steps`` is Algorithm 1 for both CFTP (many chains, shared numbers,
merging identical chains) and the sampling chain (one chain, recording each step's value).
CFTP, ESS and pruning around it (Algorithms 2-3) are in ``cftp.py``; labellings in
``labelling.py``; the CSR layout of the candidate graph in ``graph.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .unionfind import find_root, join_switched_on


@njit(cache=True, nogil=True)
def _dedup(states, active, n_active, hrow, slots):
    """Drop chains identical to an earlier one: they stay identical under shared random numbers.

    ``hrow[r]`` is the XOR of the keys of row r's switched-on connections, kept up to date by
    the step. The kept chains sit in an open-addressing table on that hash (``slots``, work
    space of at least 2 * n_active entries), so each chain is compared entry by entry only with
    kept chains of equal hash: O(chains) per merge instead of O(chains^2), same survivors (the
    first of each set of identical chains, in order).
    """
    m = states.shape[1]
    size = 1
    while size < 2 * n_active:
        size *= 2
    mask = np.uint64(size - 1)
    for x in range(size):
        slots[x] = -1
    kept = 0
    for a in range(n_active):
        ra = active[a]
        pos = np.int64(hrow[ra] & mask)
        dup = False
        while slots[pos] >= 0:
            rb = active[slots[pos]]
            if hrow[rb] == hrow[ra]:
                same = True
                for e in range(m):
                    if states[ra, e] != states[rb, e]:
                        same = False
                        break
                if same:
                    dup = True
                    break
            pos = (pos + 1) & (size - 1)
        if not dup:
            active[kept] = ra
            slots[pos] = kept
            kept += 1
    return kept


@njit(cache=True, nogil=True)
def _init_labels(states, active, n_active, eu, ev, lr, comp, LS, parent):
    """Component labels (the smallest patch index of the component) and log-odds row sums of
    each active chain.

    Union-find over the switched-on connections (the smaller root wins, so a root is its
    component's smallest patch, the label a flood fill in patch order would give); rows
    LS[c, v] = sum over u in c of lr[u, v], summed in patch order.
    """
    n = lr.shape[0]
    for a in range(n_active):
        ra = active[a]
        join_switched_on(parent, n, states[ra], eu, ev)
        for v in range(n):
            comp[ra, v] = find_root(parent, v)
        for c in range(n):
            for v in range(n):
                LS[ra, c, v] = 0.0
        for u in range(n):
            c = comp[ra, u]
            for v in range(n):
                LS[ra, c, v] += lr[u, v]


@njit(cache=True, nogil=True)
def run_steps(states, active, n_active, w, q, order, vals, eu, ev, ptr, nbr, eid, lr, keys,
              dedup_every, comp, LS):
    """Apply Algorithm 1 with the numbers (w[t], q[t]), t in ``order``, to every active chain.

    Algorithm 1 for connection e = (i, j): switch it off; if i and j are still connected, only
    P(c_ij) matters; otherwise U, V are the components of i and j and
    P(delta = 1) = P1 / (P1 + P0) = 1 / (1 + exp(D)), D = sum_{U x V} log(P(c=0) / P(c=1))
    (``lr``, the log-odds matrix; one sum in log space, no overflow). delta_e = 1 iff it exceeds q,
    tested as D < log((1 - q) / q).

    What makes it fast: each chain keeps its component labels (``comp``, a member's patch index)
    and, per component c, LS[c, v] = sum_{u in c} lr[u, v]. When e is off (most steps), "still
    connected" is comp[i] == comp[j] and D = sum_{v in V} LS[comp[i], v], no graph search; a
    merge adds two rows. Only when e is on is a flood fill from i needed (stopping at j); if e
    was a bridge and is switched off, the two sides get their own labels and rows. The body is
    written flat and rows are indexed states[r, e] (no helper calls, no views): numba
    reference-counts arrays passed to calls and views, which costs more than the step itself.

    ``vals`` (if non-empty) receives, per t, the value chain ``active[0]`` gave w[t] (the compact
    chain record; meant for a single chain); with several chains, each runs blocks of
    ``dedup_every`` steps on its own and identical ones are merged between blocks.
    ``comp`` (rows, n) int64 and ``LS`` (rows, n, n) float64 are work space (filled here from
    the states), passed in so that CFTP's restarts do not allocate them again.
    Returns (distinct active chains left, chain-steps applied); ``active`` is reordered in place.
    """
    n = ptr.shape[0] - 1
    n_rows, m = states.shape
    visited = np.zeros(n, np.int64)
    ubuf = np.empty(n, np.int64)
    vbuf = np.empty(n, np.int64)
    record = vals.shape[0] > 0
    hashing = n_active > 1
    hrow = np.zeros(n_rows, np.uint64)
    slots = np.empty(4 * n_rows if hashing else 1, np.int64)
    if hashing:
        zero = np.uint64(0)
        for a in range(n_active):
            ra = active[a]
            h = zero
            for e in range(m):  # branch-free: random start states mispredict every other bit
                h ^= keys[e] & (zero - np.uint64(states[ra, e]))
            hrow[ra] = h
    _init_labels(states, active, n_active, eu, ev, lr, comp, LS, ubuf)
    n_order = order.shape[0]
    # P(delta = 1) = 1 / (1 + exp(D)) > q  <=>  D < log((1 - q) / q): one log per time step,
    # shared by every chain, instead of one exp per chain and step
    thr_all = np.empty(n_order)
    for r in range(n_order):
        qq = q[order[r]]
        thr_all[r] = np.log((1.0 - qq) / qq)  # one log (1 - q is exact for q >= 1/2)
    tag = 0
    steps = 0
    if n_active > 1:
        n_active = _dedup(states, active, n_active, hrow, slots)
    r0 = 0
    while r0 < n_order:
        # chain-major blocks: each chain runs the whole block while its rows stay in cache;
        # identical chains are merged between blocks (a single chain runs to the end at once)
        r1 = n_order if n_active == 1 else min(n_order, r0 + dedup_every)
        for a in range(n_active):
            ra = active[a]
            for r in range(r0, r1):
                t = order[r]
                e = w[t]
                thr = thr_all[r]
                i = eu[e]
                j = ev[e]
                ci = comp[ra, i]
                if states[ra, e] == 0:
                    cj = comp[ra, j]
                    if ci == cj:
                        if lr[i, j] < thr:
                            states[ra, e] = 1
                            if hashing:
                                hrow[ra] ^= keys[e]
                    else:
                        d = 0.0
                        for v in range(n):
                            if comp[ra, v] == cj:
                                d += LS[ra, ci, v]
                        if d < thr:  # merge j's component into i's
                            states[ra, e] = 1
                            if hashing:
                                hrow[ra] ^= keys[e]
                            for v in range(n):
                                if comp[ra, v] == cj:
                                    comp[ra, v] = ci
                                LS[ra, ci, v] += LS[ra, cj, v]
                else:
                    # connection is on: is j reachable from i without it?
                    tag += 1
                    ubuf[0] = i
                    visited[i] = tag
                    nu = 1
                    head = 0
                    connected = False
                    while head < nu and not connected:
                        u = ubuf[head]
                        head += 1
                        for k in range(ptr[u], ptr[u + 1]):
                            ed = eid[k]
                            if ed == e or states[ra, ed] == 0:
                                continue
                            v = nbr[k]
                            if visited[v] != tag:
                                if v == j:
                                    connected = True
                                    break
                                visited[v] = tag
                                ubuf[nu] = v
                                nu += 1
                    if connected:
                        if lr[i, j] >= thr:
                            states[ra, e] = 0
                            if hashing:
                                hrow[ra] ^= keys[e]
                    else:
                        nv = 0
                        for v in range(n):
                            if comp[ra, v] == ci and visited[v] != tag:
                                vbuf[nv] = v
                                nv += 1
                        d = 0.0
                        for x in range(nu):
                            u = ubuf[x]
                            for y in range(nv):
                                d += lr[u, vbuf[y]]
                        if d >= thr:  # a bridge switched off: split, the side without the
                            states[ra, e] = 0  # label ci takes a member's index as its own
                            if hashing:
                                hrow[ra] ^= keys[e]
                            holds_u = visited[ci] == tag
                            if holds_u:
                                newl = j
                                for y in range(nv):
                                    comp[ra, vbuf[y]] = newl
                            else:
                                newl = i
                                for x in range(nu):
                                    comp[ra, ubuf[x]] = newl
                            for v in range(n):
                                su = 0.0
                                for x in range(nu):
                                    su += lr[ubuf[x], v]
                                sv = 0.0
                                for y in range(nv):
                                    sv += lr[vbuf[y], v]
                                if holds_u:
                                    LS[ra, ci, v] = su
                                    LS[ra, newl, v] = sv
                                else:
                                    LS[ra, ci, v] = sv
                                    LS[ra, newl, v] = su
                if record and a == 0:
                    vals[t] = states[ra, e]
        steps += n_active * (r1 - r0)
        r0 = r1
        if n_active > 1:
            n_active = _dedup(states, active, n_active, hrow, slots)
    return n_active, steps


@njit(cache=True, nogil=True)
def states_at(init, w, vals, picks):
    """Chain states at the sorted times ``picks`` (t = 0 is ``init``; t >= 1 after step t - 1)."""
    m = init.shape[0]
    out = np.empty((picks.shape[0], m), np.uint8)
    cur = init.copy()
    t = 0
    for r in range(picks.shape[0]):
        while t < picks[r]:
            cur[w[t]] = vals[t]
            t += 1
        out[r, :] = cur
    return out


@njit(cache=True, nogil=True)
def hash_keys(m):
    """Fixed pseudo-random 64-bit keys per connection (splitmix64), for hashing chain states."""
    out = np.empty(m, np.uint64)
    x = np.uint64(0x9E3779B97F4A7C15)
    for e in range(m):
        z = x * np.uint64(e + 1)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        out[e] = z ^ (z >> np.uint64(31))
    return out
