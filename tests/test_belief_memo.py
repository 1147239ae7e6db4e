"""The memoised Algorithm-1 path (belief/memo.py) takes exactly run_steps' decisions, or declines."""

from __future__ import annotations

import numpy as np

from objcomp_replay.belief import exact, gibbs, memo
from objcomp_replay.belief.sampler import _kernel
from objcomp_replay.belief.synthetic import random_graph


def _run_steps_vals(k, m, start, w, q):
    chain = start.reshape(1, -1).copy()
    vals = np.zeros(len(w), np.uint8)
    gibbs.run_steps(chain, np.zeros(1, np.int64), 1, w, q, np.arange(len(w)), vals, k.eu, k.ev,
                    k.ptr, k.nbr, k.eid, k.lr, np.zeros(0, np.uint64), 1,
                    np.empty((1, k.n), np.int64), np.empty((1, k.n, k.n)))
    return chain[0], vals


def test_memo_chain_equals_run_steps_on_random_graphs() -> None:
    for seed in range(6):
        rng = np.random.default_rng(seed)
        p, e = random_graph(rng, 7, 9)
        k = _kernel(p, e)
        m = len(e)
        w = rng.integers(0, m, 4000)
        q = rng.random(4000)
        start = (rng.random(m) < 0.5).astype(np.uint8)
        end_ref, vals_ref = _run_steps_vals(k, m, start, w, q)
        vals = np.zeros(4000, np.uint8)
        ok, key = memo.chain_steps(memo.key_of(start), w, q, 0, 4000, vals, k.eu, k.ev, k.lr,
                                   memo.new_table(m))
        assert ok
        assert np.array_equal(vals, vals_ref)
        assert np.array_equal(memo.state_of(key, m), end_ref)


def test_memo_declines_or_agrees_at_the_exact_boundary() -> None:
    """q placed on P(delta_e = 1 | rest) itself (and one ulp either side): the memo either gives
    run_steps' answer or hands the step back (ok False); it never decides differently."""
    rng = np.random.default_rng(12)
    p, e = random_graph(rng, 6, 8)
    k = _kernel(p, e)
    m = len(e)
    declined = 0
    for _ in range(200):
        state = (rng.random(m) < 0.5).astype(np.uint8)
        edge = int(rng.integers(m))
        ref = exact.p_on_reference(p, e, [bool(s) for s in state], edge)
        for q0 in (ref, np.nextafter(ref, 0.0), np.nextafter(ref, 1.0)):
            w = np.array([edge])
            q = np.array([q0])
            _, vals_ref = _run_steps_vals(k, m, state, w, q)
            vals = np.zeros(1, np.uint8)
            ok, _ = memo.chain_steps(memo.key_of(state), w, q, 0, 1, vals, k.eu, k.ev, k.lr,
                                     memo.new_table(m))
            if ok:
                assert vals[0] == vals_ref[0]
            else:
                declined += 1
    assert declined > 0  # the exact boundary is a near tie: the margin test must catch some


def test_memo_cftp_counts_and_state_equal_run_steps() -> None:
    rng = np.random.default_rng(3)
    p, e = random_graph(rng, 7, 10)
    k = _kernel(p, e)
    m = len(e)
    init = (rng.random((30, m)) < 0.5).astype(np.uint8)
    init[0] = 1
    init[1] = 0
    w = rng.integers(0, m, 256)
    q = rng.random(256)
    for T in (2, 8, 32, 128, 256):
        states = init.copy()
        active = np.arange(len(init))
        n_left, steps = gibbs.run_steps(states, active, len(init), w, q, np.arange(T - 1, -1, -1),
                                        np.zeros(0, np.uint8), k.eu, k.ev, k.ptr, k.nbr, k.eid,
                                        k.lr, gibbs.hash_keys(m), 16,
                                        np.empty((len(init), k.n), np.int64),
                                        np.empty((len(init), k.n, k.n)))
        ok, n_fast, steps_fast, key = memo.cftp_steps(init, T, w, q, 16, k.eu, k.ev, k.lr,
                                                      memo.new_table(m))
        assert ok
        assert (n_fast, steps_fast) == (n_left, steps)
        assert np.array_equal(memo.state_of(key, m), states[active[0]])
