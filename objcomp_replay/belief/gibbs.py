"""numba kernels of Algorithm 1 (one Gibbs step over a direct connection) and the loops around it.

The chain spends its whole life in these loops (hundreds of chains in CFTP, tens of thousands of
steps in the sampling phase), so they are compiled; ``cache=True`` keeps the compile cost out of
every process after the first, and ``nogil`` lets callers run groups in threads.

A chain state is a uint8 vector, one entry per candidate connection (delta_e). The step for
connection e = (i, j): switch it off, flood-fill from i over switched-on connections (U); if j is
reached, i and j are already connected and only P(c_ij) matters; otherwise flood-fill from j (V)
and use the products over U x V. The products are sums of logs, and the "on" probability is
P1 / (P1 + P0) = 1 / (1 + exp(L0 - L1)), which cannot overflow.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _flood(start, target, skip, state, ptr, nbr, eid, visited, tag, out):
    """Component of ``start`` over on-edges except ``skip``; returns (size, reached target)."""
    out[0] = start
    visited[start] = tag
    size = 1
    head = 0
    while head < size:
        u = out[head]
        head += 1
        for k in range(ptr[u], ptr[u + 1]):
            ed = eid[k]
            if ed == skip or state[ed] == 0:
                continue
            v = nbr[k]
            if visited[v] != tag:
                if v == target:
                    return size, True
                visited[v] = tag
                out[size] = v
                size += 1
    return size, False


@njit(cache=True, nogil=True)
def p_on(state, e, eu, ev, ptr, nbr, eid, logp, log1mp, visited, tagbox, ubuf, vbuf):
    """P(delta_e = 1 | the other connections) of Algorithm 1, lines 3-7."""
    i = eu[e]
    j = ev[e]
    tagbox[0] += 1
    nu, connected = _flood(i, j, e, state, ptr, nbr, eid, visited, tagbox[0], ubuf)
    if connected:
        l1 = logp[i, j]
        l0 = log1mp[i, j]
    else:
        tagbox[0] += 1
        nv, _ = _flood(j, -1, e, state, ptr, nbr, eid, visited, tagbox[0], vbuf)
        l1 = 0.0
        l0 = 0.0
        for a in range(nu):
            u = ubuf[a]
            for b in range(nv):
                v = vbuf[b]
                l1 += logp[u, v]
                l0 += log1mp[u, v]
    return 1.0 / (1.0 + np.exp(l0 - l1))


@njit(cache=True, nogil=True)
def gibbs_step(state, e, q, eu, ev, ptr, nbr, eid, logp, log1mp, visited, tagbox, ubuf, vbuf):
    """Algorithm 1 in place: delta_e = 1 iff P(delta_e = 1 | rest) > q."""
    p = p_on(state, e, eu, ev, ptr, nbr, eid, logp, log1mp, visited, tagbox, ubuf, vbuf)
    state[e] = 1 if p > q else 0


@njit(cache=True, nogil=True)
def _hash_rows(states, active, n_active, keys, out):
    for a in range(n_active):
        h = np.uint64(0)
        row = states[active[a]]
        for e in range(row.shape[0]):
            if row[e]:
                h ^= keys[e]
        out[a] = h


@njit(cache=True, nogil=True)
def _dedup(states, active, n_active, keys, hashes):
    """Drop chains identical to an earlier one: they stay identical under shared random numbers."""
    _hash_rows(states, active, n_active, keys, hashes)
    kept = 0
    m = states.shape[1]
    for a in range(n_active):
        dup = False
        for b in range(kept):
            if hashes[b] == hashes[a]:
                same = True
                ra = states[active[a]]
                rb = states[active[b]]
                for e in range(m):
                    if ra[e] != rb[e]:
                        same = False
                        break
                if same:
                    dup = True
                    break
        if not dup:
            active[kept] = active[a]
            hashes[kept] = hashes[a]
            kept += 1
    return kept


@njit(cache=True, nogil=True)
def cftp_run(states, w, q, T, eu, ev, ptr, nbr, eid, logp, log1mp, keys, dedup_every):
    """Run every start state from time -T to 0 with the shared numbers w[t], q[t] (index t = time -t-1).

    Returns (number of distinct states at time 0, number of chain-steps applied, index of a
    surviving chain). ``states`` is modified in place.
    """
    n_chains, m = states.shape
    n = ptr.shape[0] - 1
    visited = np.zeros(n, np.int64)
    tagbox = np.zeros(1, np.int64)
    ubuf = np.empty(n, np.int64)
    vbuf = np.empty(n, np.int64)
    active = np.arange(n_chains)
    hashes = np.empty(n_chains, np.uint64)
    n_active = _dedup(states, active, n_chains, keys, hashes)
    steps = 0
    since = 0
    for k in range(T - 1, -1, -1):
        e = w[k]
        qq = q[k]
        for a in range(n_active):
            gibbs_step(states[active[a]], e, qq, eu, ev, ptr, nbr, eid, logp, log1mp,
                       visited, tagbox, ubuf, vbuf)
        steps += n_active
        since += 1
        if n_active > 1 and since >= dedup_every:
            since = 0
            n_active = _dedup(states, active, n_active, keys, hashes)
    if n_active > 1:
        n_active = _dedup(states, active, n_active, keys, hashes)
    return n_active, steps, active[0]


@njit(cache=True, nogil=True)
def chain_run(state, w, q, out, start, eu, ev, ptr, nbr, eid, logp, log1mp):
    """Advance one chain len(w) steps, writing the state after step k into out[start + k]."""
    n = ptr.shape[0] - 1
    visited = np.zeros(n, np.int64)
    tagbox = np.zeros(1, np.int64)
    ubuf = np.empty(n, np.int64)
    vbuf = np.empty(n, np.int64)
    for k in range(w.shape[0]):
        gibbs_step(state, w[k], q[k], eu, ev, ptr, nbr, eid, logp, log1mp, visited, tagbox,
                   ubuf, vbuf)
        out[start + k, :] = state


@njit(cache=True, nogil=True)
def components_batch(states, n, eu, ev):
    """Canonical labellings (first appearance over patch index) of many connection states."""
    n_rows = states.shape[0]
    m = states.shape[1]
    out = np.empty((n_rows, n), np.int32)
    parent = np.empty(n, np.int64)
    relabel = np.empty(n, np.int64)
    for r in range(n_rows):
        for i in range(n):
            parent[i] = i
        for e in range(m):
            if states[r, e]:
                a = eu[e]
                while parent[a] != a:
                    parent[a] = parent[parent[a]]
                    a = parent[a]
                b = ev[e]
                while parent[b] != b:
                    parent[b] = parent[parent[b]]
                    b = parent[b]
                if a != b:
                    if a < b:
                        parent[b] = a
                    else:
                        parent[a] = b
        for i in range(n):
            relabel[i] = -1
        nxt = 0
        for i in range(n):
            a = i
            while parent[a] != a:
                a = parent[a]
            if relabel[a] < 0:
                relabel[a] = nxt
                nxt += 1
            out[r, i] = relabel[a]
    return out
