"""numba kernels of Algorithm 1 (one Gibbs step over a direct connection) and the loops around it.

The chain spends its whole life in these loops (hundreds of chains in CFTP, tens of thousands of
steps in the sampling phase), so they are compiled; ``cache=True`` keeps the compile cost out of
every process after the first, and ``nogil`` lets callers run groups in threads.

A chain state is a uint8 vector, one entry per candidate connection (delta_e); a set of chains is
a (chains, m) array. ``run_steps`` is Algorithm 1 for both CFTP (many chains, shared numbers,
merging identical chains) and the sampling chain (one chain, recording each step's value).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import memo
from .ess import changes_of, ess_from_changes
from .unionfind import find_root, join_switched_on, number_by_first_patch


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


@njit(cache=True, nogil=True)
def _grown(a, need):
    """``a`` or a copy with room for ``need`` entries (capacity doubles): most groups need a few
    thousand steps, and allocating T_max-sized buffers per group costs more than sampling them."""
    if a.shape[0] >= need:
        return a
    size = a.shape[0]
    while size < need:
        size *= 2
    out = np.empty(size, a.dtype)
    out[:a.shape[0]] = a
    return out


@njit(cache=True, nogil=True)
def algorithms_2_3(rng, m, n_start, p_on_start, t_max, n_ess, n_samples, dedup_every,
                   eu, ev, ptr, nbr, eid, lr):
    """CFTP (Algorithm 3) then ESS-controlled sampling and even pruning (Algorithm 2), one group.

    Random numbers come from ``rng`` (a numpy Generator; numba draws the same streams as numpy)
    in this order: the random start states, then per CFTP doubling the w's and q's of the new,
    older half of the horizon, then per sampling round its w's and q's.
    Returns (pruned states (n_samples, m), coalesced, CFTP T, min ESS, chain length, CFTP steps).
    """
    keys = hash_keys(m)
    # the memoised path (memo.py) gives the same decisions; it hands a call back to run_steps
    # on a near tie or a full table, and is then left off for the rest of the group
    use_memo = m <= memo.MAX_EDGES
    table = memo.new_table(m if use_memo else 0)
    init = np.empty((n_start, m), np.uint8)
    init[0, :] = 1
    init[1, :] = 0
    if n_start > 2:
        r = rng.random((n_start - 2) * m)
        for a in range(n_start - 2):
            for e in range(m):
                init[a + 2, e] = 1 if r[a * m + e] < p_on_start else 0
    w = np.empty(1024, np.int64)
    q = np.empty(1024, np.float64)
    no_record = np.zeros(0, np.uint8)
    n = ptr.shape[0] - 1
    comp = np.empty((n_start, n), np.int64)
    LS = np.empty((n_start, n, n))
    T = 1
    n_drawn = 0
    spent = 0
    while True:
        T *= 2
        extra = T - n_drawn
        w = _grown(w, T)
        q = _grown(q, T)
        w[n_drawn:T] = rng.integers(0, m, size=extra)
        q[n_drawn:T] = rng.random(extra)
        n_drawn = T
        done = False
        if use_memo:
            done, n_left, steps, first_key = memo.cftp_steps(init, T, w, q, dedup_every, eu, ev,
                                                             lr, table)
            use_memo = done
            if done:
                start = memo.state_of(first_key, m)
        if not done:
            states = init.copy()
            active = np.arange(n_start)
            n_left, steps = run_steps(states, active, n_start, w, q, np.arange(T - 1, -1, -1),
                                      no_record, eu, ev, ptr, nbr, eid, lr, keys, dedup_every,
                                      comp, LS)
            start = states[active[0]].copy()
        spent += steps
        if n_left == 1 or T >= t_max:
            break
    coalesced = n_left == 1
    cftp_T = T
    chain = start.reshape(1, m).copy()
    one = np.zeros(1, np.int64)
    w_all = np.empty(4096, np.int64)
    q_all = np.empty(4096, np.float64)
    vals = np.empty(4096, np.uint8)
    t = 1
    ess_min = 1.0
    first = 0
    cur = start.copy()  # the chain's changes so far, extended round by round for the ESS tests
    ch_t = np.empty(1024, np.int64)
    ch_c = np.empty(1024, np.int64)
    n_ch = 0
    scanned = 0
    while ess_min < n_ess and (T < t_max or t == 1):
        if t < T:
            w_all = _grown(w_all, T)
            q_all = _grown(q_all, T)
            vals = _grown(vals, T)
            w_all[t - 1:T - 1] = rng.integers(0, m, size=T - t)
            q_all[t - 1:T - 1] = rng.random(T - t)
            done = False
            if use_memo:
                done, end_key = memo.chain_steps(memo.key_of(chain[0]), w_all, q_all, t - 1,
                                                 T - 1, vals, eu, ev, lr, table)
                use_memo = done
                if done:
                    chain[0, :] = memo.state_of(end_key, m)
            if not done:
                run_steps(chain, one, 1, w_all, q_all, np.arange(t - 1, T - 1), vals, eu, ev,
                          ptr, nbr, eid, lr, keys, 1, comp, LS)
            t = T
        T *= 2
        # the last round (T_max reached) needs every connection's ESS for the stats; earlier
        # rounds only need to know whether some connection is still below N_ESS
        last = not (T < t_max or t == 1)
        ch_t = _grown(ch_t, n_ch + t - 1 - scanned)
        ch_c = _grown(ch_c, n_ch + t - 1 - scanned)
        n_ch = changes_of(w_all, vals, scanned, t - 1, cur, ch_t, ch_c, n_ch)
        scanned = t - 1
        _, low, first = ess_from_changes(start, ch_t, ch_c, n_ch, t, first,
                                         0.0 if last else float(n_ess))
        ess_min = low
    pick = (np.arange(n_samples) * t) // n_samples
    return states_at(start, w_all, vals, pick), coalesced, cftp_T, ess_min, t, spent


@njit(cache=True, nogil=True)
def _csr(n, eu, ev):
    """CSR adjacency of ``graph.adjacency``: per patch its (neighbour, edge) pairs by edge index.

    The order matters: Algorithm 1's flood fill visits neighbours in this order, and the order of
    the visited set is the summation order of D, so it must equal the Python builder's order.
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


@njit(cache=True, nogil=True)
def _group_labels_into(states, eu, ev, patches, labels, changed):
    """Write one group's component labels into ``labels``: each patch gets the smallest patch
    index of its component (union-find keeps the smaller root), which is all the canonical
    numbering needs (``_canonical_changed``).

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
def _canonical_changed(labels, changed):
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


@njit(cache=True, nogil=True)
def sample_group_into(rng, g, n_start, p_on_start, t_max, n_ess, dedup_every, patches, pptr,
                      eu_all, ev_all, eptr, lr, labels, changed, states_flat, info, ess):
    """Algorithms 2-3 for group g of a scene, written into the scene's output arrays.

    Group g holds patches ``patches[pptr[g]:pptr[g+1]]`` (sorted) and the local-numbered edges
    ``eu_all/ev_all[eptr[g]:eptr[g+1]]`` (at least one); ``lr`` is its log-odds block (computed
    by numpy, as it always was; non-finite entries are set to 0 here). The sampling is exactly ``algorithms_2_3``; the adjacency, the
    labellings and the bookkeeping around it run here instead of in Python, which was most of
    the cost of a scene of many small groups. Writes the group's pruned states (row-major at
    ``n_samples * eptr[g]``), its labels (``_group_labels_into``), and info[g] = (coalesced,
    cftp_T, n_steps, cftp_steps), ess[g] = min ESS.
    """
    n_samples = labels.shape[0]
    p0 = pptr[g]
    ng = pptr[g + 1] - p0
    members = patches[p0:p0 + ng].copy()
    e0 = eptr[g]
    m = eptr[g + 1] - e0
    for a in range(ng):
        for b in range(ng):
            if not np.isfinite(lr[a, b]):
                lr[a, b] = 0.0
    eu = eu_all[e0:e0 + m].copy()
    ev = ev_all[e0:e0 + m].copy()
    ptr, nbr, eid = _csr(ng, eu, ev)
    st, coalesced, cftp_T, ess_min, t, spent = algorithms_2_3(
        rng, m, n_start, p_on_start, t_max, n_ess, n_samples, dedup_every,
        eu, ev, ptr, nbr, eid, lr)
    info[g, 0] = 1 if coalesced else 0
    info[g, 1] = cftp_T
    info[g, 2] = t
    info[g, 3] = spent
    ess[g] = ess_min
    base = n_samples * e0
    for r in range(n_samples):
        for e in range(m):
            states_flat[base + r * m + e] = st[r, e]
    _group_labels_into(st, eu, ev, members, labels, changed)


@njit(cache=True, nogil=True)
def finish_groups(patches, pptr, eptr, labels, changed, info):
    """Labels of the groups without edges (each patch alone), then the canonical rows."""
    n_samples = labels.shape[0]
    changed[0] = True
    for g in range(pptr.shape[0] - 1):
        if eptr[g + 1] > eptr[g]:
            continue
        info[g, 0] = 1
        for r in range(n_samples):
            for k in range(pptr[g], pptr[g + 1]):
                labels[r, patches[k]] = patches[k]
    return _canonical_changed(labels, changed)
