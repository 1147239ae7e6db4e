"""numba kernels of Algorithms 2-3 around the chain kernel: CFTP (Algorithm 3), ESS-controlled
sampling and even pruning (Algorithm 2) for one group, and one group of a scene written into the
scene's output arrays (``sample_group_into``, ``finish_groups``), as ``sampler.py`` drives them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import memo
from .ess import changes_of, ess_from_changes
from .gibbs import hash_keys, run_steps, states_at
from .graph import csr_adjacency
from .labelling import canonical_changed, group_labels_into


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
def sample_group_into(rng, g, n_start, p_on_start, t_max, n_ess, dedup_every, patches, pptr,
                      eu_all, ev_all, eptr, lr, labels, changed, states_flat, info, ess):
    """Algorithms 2-3 for group g of a scene, written into the scene's output arrays.

    Group g holds patches ``patches[pptr[g]:pptr[g+1]]`` (sorted) and the local-numbered edges
    ``eu_all/ev_all[eptr[g]:eptr[g+1]]`` (at least one); ``lr`` is its log-odds block (computed
    by numpy, as it always was; non-finite entries are set to 0 here). The sampling is exactly ``algorithms_2_3``; the adjacency, the
    labellings and the bookkeeping around it run here instead of in Python, which was most of
    the cost of a scene of many small groups. Writes the group's pruned states (row-major at
    ``n_samples * eptr[g]``), its labels (``labelling.group_labels_into``), and info[g] = (coalesced,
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
    ptr, nbr, eid = csr_adjacency(ng, eu, ev)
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
    group_labels_into(st, eu, ev, members, labels, changed)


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
    return canonical_changed(labels, changed)
