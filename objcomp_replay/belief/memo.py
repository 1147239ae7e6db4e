"""A memoised fast path for Algorithm 1 that reproduces ``gibbs.run_steps`` decision for decision.

Why: a small group's chain lives on few distinct connection states (a 6-connection group has at
most 64), yet ``run_steps`` recomputes D = sum_{U x V} log(P(c=0)/P(c=1)) at every step. Here a
state is a 64-bit key (bit e = delta_e), and D of (state, connection) is computed once and kept,
together with the flipped neighbour state's index; a step is then a table look-up, a compare
and, when delta_e changes, a pointer move. CFTP's chains share the table, and identical chains
are identical keys.

Exactness: ``run_steps`` keeps per-component row sums that it updates by merges and splits, so
its floating-point D of a state depends (in the last bits) on the path that reached it; the
value here is a fresh sum. Both are sums of the same k = |U||V| terms, each within
gamma_{k-1} * A of the exact sum (A = sum of |terms|; any summation order), so they differ by
less than ``margin`` = 4 k 2^-53 A. A decision is taken here only when |D - threshold| exceeds
the margin, where both must agree; otherwise (a near tie, about one step in 10^13) the caller
discards the whole call's result and runs ``run_steps`` for it, which is then the answer. The
same happens when the table is full (chains over many connections that visit many states).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .unionfind import find_root, union_to_smaller

MAX_EDGES = 12  # beyond, chains visit too many states for the memo to pay (measured)
MAX_STATES = 1 << 14
_ULP = 2.0 ** -53
Q_SLACK = 1e-9


@njit(cache=True, nogil=True)
def new_table(m):
    """Empty memo for a group of m connections: (keys, slots, D, margin, next, counter, q_on,
    q_off): per (state, connection) D, its margin, the flipped state's index and the q bounds
    of ``_q_bounds``."""
    cap = MAX_STATES
    if m < 14:
        cap = 1 << m
    size = 2 * cap
    keys = np.empty(cap, np.uint64)
    slots = np.full(size, -1, np.int64)
    dval = np.empty(cap * m)
    marg = np.empty(cap * m)
    nxt = np.empty(cap * m, np.int64)
    count = np.zeros(1, np.int64)
    q_on = np.empty(cap * m)
    q_off = np.empty(cap * m)
    return keys, slots, dval, marg, nxt, count, q_on, q_off


@njit(cache=True, nogil=True)
def _index(key, m, keys, slots, dval, marg, nxt, count):
    """Index of state ``key`` in the memo (added, its entries unknown, if new); -1 when full."""
    size = slots.shape[0]
    h = key * np.uint64(0x9E3779B97F4A7C15)
    pos = np.int64((h >> np.uint64(20)) & np.uint64(size - 1))
    while True:
        s = slots[pos]
        if s < 0:
            break
        if keys[s] == key:
            return s
        pos = (pos + 1) & (size - 1)
    s = count[0]
    if s >= keys.shape[0]:
        return -1
    count[0] = s + 1
    keys[s] = key
    slots[pos] = s
    for e in range(m):
        dval[s * m + e] = np.nan
        nxt[s * m + e] = -1
    return s


@njit(cache=True, nogil=True)
def _fill(key, e, m, eu, ev, lr, parent):
    """(D, margin) of connection e in state ``key`` (Algorithm 1 with delta_e switched off).

    Still connected without e: D is lr[i, j] itself and the decision is exact (margin -1).
    """
    n = parent.shape[0]
    for v in range(n):
        parent[v] = v
    for f in range(m):
        if f != e and (key >> np.uint64(f)) & np.uint64(1):
            union_to_smaller(parent, eu[f], ev[f])
    i = eu[e]
    j = ev[e]
    ri = find_root(parent, i)
    rj = find_root(parent, j)
    if ri == rj:
        return lr[i, j], -1.0
    d = 0.0
    a_abs = 0.0
    k = 0
    for u in range(n):
        if find_root(parent, u) != ri:
            continue
        for v in range(n):
            if find_root(parent, v) == rj:
                x = lr[u, v]
                d += x
                a_abs += abs(x)
                k += 1
    return d, 4.0 * k * _ULP * a_abs * (1.0 + 1e-6)


@njit(cache=True, nogil=True)
def _q_bounds(d, mg):
    """(q_on, q_off): q < q_on certainly switches on, q > q_off certainly off, without a log.

    The threshold log((1 - q) / q) is decreasing in q, so comparing D (plus its margin) with it
    is comparing q with 1 / (1 + exp(D +- margin)). The bounds are moved by Q_SLACK in log-odds
    (far above the rounding of exp, of the division and of the threshold's own log, about
    1e-11 for |log-odds| < 10) and used only for |log-odds| < 10; in between, and beyond, the
    step computes the threshold as ``run_steps`` does.
    """
    g = mg if mg > 0.0 else 0.0
    c1 = d + g + Q_SLACK
    c2 = d - g - Q_SLACK
    q_on = 1.0 / (1.0 + np.exp(c1)) if -10.0 < c1 < 10.0 else -1.0
    q_off = 1.0 / (1.0 + np.exp(c2)) if -10.0 < c2 < 10.0 else 2.0
    return q_on, q_off


@njit(cache=True, nogil=True)
def key_of(state):
    """The 64-bit key of a connection state (bit e = delta_e)."""
    key = np.uint64(0)
    for e in range(state.shape[0]):
        if state[e]:
            key |= np.uint64(1) << np.uint64(e)
    return key


@njit(cache=True, nogil=True)
def state_of(key, m):
    """The connection state (uint8 per connection) of a key."""
    k = np.uint64(key)
    out = np.empty(m, np.uint8)
    for e in range(m):
        out[e] = (k >> np.uint64(e)) & np.uint64(1)
    return out


@njit(cache=True, nogil=True)
def chain_steps(key0, w, q, lo, hi, vals, eu, ev, lr, table):
    """One chain, steps t = lo..hi-1 (``run_steps`` with order arange(lo, hi), recording vals).

    Returns (ok, final key); ok False means the caller must run ``run_steps`` instead.
    """
    keys, slots, dval, marg, nxt, count, q_on, q_off = table
    m = eu.shape[0]
    parent = np.empty(lr.shape[0], np.int64)
    s = _index(key0, m, keys, slots, dval, marg, nxt, count)
    if s < 0:
        return False, key0
    # the step is written out here (and in cftp_steps) rather than called: a call per step
    # with these arrays costs several times the step itself
    for t in range(lo, hi):
        qq = q[t]
        e = w[t]
        at = s * m + e
        d = dval[at]
        if d != d:  # not known yet
            d, mg = _fill(keys[s], e, m, eu, ev, lr, parent)
            dval[at] = d
            marg[at] = mg
            q_on[at], q_off[at] = _q_bounds(d, mg)
        if qq < q_on[at]:
            on = True
        elif qq > q_off[at]:
            on = False
        else:
            thr = np.log((1.0 - qq) / qq)
            mg = marg[at]
            if mg >= 0.0 and abs(d - thr) <= mg:
                return False, key0  # near tie: run_steps decides
            on = d < thr
        bit = (keys[s] >> np.uint64(e)) & np.uint64(1)
        if on != (bit == np.uint64(1)):
            s2 = nxt[at]
            if s2 < 0:
                s2 = _index(keys[s] ^ (np.uint64(1) << np.uint64(e)), m, keys, slots, dval, marg,
                            nxt, count)
                if s2 < 0:
                    return False, key0  # table full
                nxt[at] = s2
                nxt[s2 * m + e] = s
            s = s2
        vals[t] = (keys[s] >> np.uint64(e)) & np.uint64(1)
    return True, keys[s]


@njit(cache=True, nogil=True)
def cftp_steps(init, T, w, q, dedup_every, eu, ev, lr, table):
    """One CFTP horizon: every start chain through times T-1..0 (``run_steps``'s counting).

    Mirrors ``run_steps`` with many chains: identical chains are merged at the start and after
    every block of ``dedup_every`` steps (keeping the first in start order, so the all-connected
    start stays first), and chain-steps are counted per block as ``run_steps`` counts them.
    Returns (ok, chains left, chain-steps, key of the first chain).
    """
    keys, slots, dval, marg, nxt, count, q_on, q_off = table
    m = eu.shape[0]
    n_start = init.shape[0]
    parent = np.empty(lr.shape[0], np.int64)
    cur = np.empty(n_start, np.int64)
    for a in range(n_start):
        s = _index(key_of(init[a]), m, keys, slots, dval, marg, nxt, count)
        if s < 0:
            return False, 0, 0, np.uint64(0)
        cur[a] = s
    thr_all = np.empty(T)
    for r in range(T):
        qq = q[T - 1 - r]
        thr_all[r] = np.log((1.0 - qq) / qq)
    seen = np.zeros(keys.shape[0], np.int64)  # generation stamps for the merge
    gen = 1
    n_active = 0
    for a in range(n_start):
        if seen[cur[a]] != gen:
            seen[cur[a]] = gen
            cur[n_active] = cur[a]
            n_active += 1
    steps = 0
    r0 = 0
    while r0 < T:
        r1 = T if n_active == 1 else min(T, r0 + dedup_every)
        for a in range(n_active):
            s = cur[a]
            for r in range(r0, r1):
                e = w[T - 1 - r]
                thr = thr_all[r]
                at = s * m + e
                d = dval[at]
                if d != d:
                    d, mg = _fill(keys[s], e, m, eu, ev, lr, parent)
                    dval[at] = d
                    marg[at] = mg
                    q_on[at], q_off[at] = _q_bounds(d, mg)
                mg = marg[at]
                if mg >= 0.0 and abs(d - thr) <= mg:
                    return False, 0, 0, np.uint64(0)
                on = d < thr
                bit = (keys[s] >> np.uint64(e)) & np.uint64(1)
                if on != (bit == np.uint64(1)):
                    s2 = nxt[at]
                    if s2 < 0:
                        s2 = _index(keys[s] ^ (np.uint64(1) << np.uint64(e)), m, keys, slots,
                                    dval, marg, nxt, count)
                        if s2 < 0:
                            return False, 0, 0, np.uint64(0)
                        nxt[at] = s2
                        nxt[s2 * m + e] = s
                    s = s2
            cur[a] = s
        steps += n_active * (r1 - r0)
        r0 = r1
        if n_active > 1:
            gen += 1
            kept = 0
            for a in range(n_active):
                if seen[cur[a]] != gen:
                    seen[cur[a]] = gen
                    cur[kept] = cur[a]
                    kept += 1
            n_active = kept
    return True, n_active, steps, keys[cur[0]]
