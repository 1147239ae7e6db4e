"""The sampler against the exact law of the Algorithm-1 chain, and its bookkeeping (Algorithms 2-3)."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.belief import MCMCParams, sample_compositions
from objcomp_replay.belief import exact, gibbs
from objcomp_replay.belief.graph import states_to_labels
from objcomp_replay.belief.sampler import _kernel
from objcomp_replay.belief.synthetic import clustered_scene, random_graph
from objcomp_replay.errors import InputError

# Long runs so the sampling noise in TV (about 0.4 sqrt(#partitions / N_eff)) stays well below
# the bound; the independent-connections model misses by 0.4-0.7 on these graphs.
LONG = MCMCParams(n_samples=20000, n_ess=2000, t_max=1 << 20)
TV_BOUND = 0.06


@pytest.mark.parametrize("seed,n", [(0, 5), (1, 6), (2, 7)])
def test_sampler_matches_exact_stationary_law_and_independent_model_fails(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    p, e = random_graph(rng, n, 10)
    law = exact.partition_distribution(p, e)
    res = sample_compositions(p, e, params=LONG, seed=seed)
    tv = exact.total_variation(law, exact.empirical_distribution(res.labels))
    assert tv < TV_BOUND, f"sampler TV {tv:.3f}"
    # a sampler drawing each connection on its own, same sample count, must fail the same check
    pe = p[e[:, 0], e[:, 1]]
    naive = (np.random.default_rng(99).random((LONG.n_samples, len(e))) < pe).astype(np.uint8)
    tv_naive = exact.total_variation(law, exact.empirical_distribution(states_to_labels(naive, n, e)))
    assert tv_naive > 3 * TV_BOUND, f"independent sampler TV {tv_naive:.3f} should fail"
    # and its exact law really differs, so the failure is not noise
    ind = exact.partition_distribution(p, e, exact.independent_state_prob(p, e))
    assert exact.total_variation(law, ind) > 3 * TV_BOUND


def test_stationary_vector_is_stationary() -> None:
    p, e = random_graph(np.random.default_rng(3), 5, 7)
    P = exact.transition_matrix(p, e)
    assert np.allclose(P.sum(axis=1), 1.0)
    pi = exact.stationary(P)
    assert np.allclose(pi @ P, pi, atol=1e-12)


def test_numba_step_equals_plain_python_algorithm_1() -> None:
    """The kernel's decision for one step flips exactly at the plain-Python P(delta_e = 1 | rest)."""
    rng = np.random.default_rng(4)
    p, e = random_graph(rng, 7, 10)
    k = _kernel(p, e)
    one = np.zeros(1, np.int64)
    no_keys = np.zeros(0, np.uint64)
    for _ in range(300):
        state = (rng.random(len(e)) < 0.5).astype(np.uint8)
        edge = int(rng.integers(len(e)))
        ref = exact.p_on_reference(p, e, [bool(s) for s in state], edge)
        for q, expect in ((ref * (1 - 1e-9), 1), (min(ref * (1 + 1e-9), 1.0), 0),
                          (float(rng.random()), None)):
            st = state.reshape(1, -1).copy()
            vals = np.zeros(1, np.uint8)
            gibbs.run_steps(st, one, 1, np.array([edge]), np.array([q]), np.array([0]), vals,
                            k.eu, k.ev, k.ptr, k.nbr, k.eid, k.lr, no_keys, 1,
                            np.empty((1, k.n), np.int64), np.empty((1, k.n, k.n)))
            want = (1 if ref > q else 0) if expect is None else expect
            assert st[0, edge] == want == vals[0]
            other = np.arange(len(e)) != edge
            assert np.array_equal(st[0, other], state[other])


def test_kernel_trajectory_equals_plain_python_steps() -> None:
    """Thousands of steps in a row (merges, splits, label upkeep) match the plain-Python chain."""
    rng = np.random.default_rng(8)
    p, e = random_graph(rng, 7, 10)
    k = _kernel(p, e)
    N = 3000
    w = rng.integers(0, len(e), N)
    q = rng.random(N)
    for start in (np.zeros(len(e), np.uint8), np.ones(len(e), np.uint8)):
        chain = start.reshape(1, -1).copy()
        vals = np.zeros(N, np.uint8)
        gibbs.run_steps(chain, np.zeros(1, np.int64), 1, w, q, np.arange(N), vals, k.eu, k.ev,
                        k.ptr, k.nbr, k.eid, k.lr, np.zeros(0, np.uint64), 1,
                        np.empty((1, k.n), np.int64), np.empty((1, k.n, k.n)))
        state = [bool(x) for x in start]
        for t in range(N):
            state[w[t]] = exact.p_on_reference(p, e, state, int(w[t])) > q[t]
            assert vals[t] == state[w[t]], t
        assert np.array_equal(chain[0], np.array(state, np.uint8))


def test_group_factorisation_gives_the_same_distribution() -> None:
    rng = np.random.default_rng(5)
    pa, ea = random_graph(rng, 4, 5)
    pb, eb = random_graph(rng, 3, 3)
    n = 7
    p = np.full((n, n), 0.5)
    p[:4, :4] = pa
    p[4:, 4:] = pb
    e = np.vstack([ea, eb + 4])
    whole = exact.partition_distribution(p, e)  # the chain over all 8 connections at once
    la = exact.partition_distribution(pa, ea)
    lb = exact.partition_distribution(pb, eb)
    product = {}
    for ka, va in la.items():
        for kb, vb in lb.items():
            key = tuple(ka) + tuple(x + max(ka) + 1 for x in kb)
            product[key] = product.get(key, 0.0) + va * vb
    assert exact.total_variation(whole, product) < 1e-10
    for factorise in (True, False):
        params = MCMCParams(n_samples=20000, n_ess=2000, t_max=1 << 20, factorise_groups=factorise)
        res = sample_compositions(p, e, params=params, seed=11)
        assert res.stats["n_groups"] == (2 if factorise else 1)
        tv = exact.total_variation(whole, exact.empirical_distribution(res.labels))
        assert tv < TV_BOUND, (factorise, tv)


def test_cftp_coalesces_on_easy_graphs() -> None:
    # one connection: its Gibbs update ignores its own value, so any two starts meet at T = 2
    p = np.array([[0.5, 0.3], [0.3, 0.5]])
    res = sample_compositions(p, np.array([[0, 1]]), seed=0)
    assert res.stats["cftp_coalesced"] and res.stats["cftp_T"] == 2
    # a path of 6 patches with decisive probabilities
    n = 6
    p = np.full((n, n), 0.1)
    for i in range(n - 1):
        p[i, i + 1] = p[i + 1, i] = 0.9
    e = np.array([(i, i + 1) for i in range(n - 1)])
    res = sample_compositions(p, e, seed=1)
    assert res.stats["cftp_coalesced"]
    assert res.stats["cftp_T"] <= 1024


def test_doubling_and_pruning_bookkeeping() -> None:
    p, e, _ = clustered_scene(np.random.default_rng(6), [15])
    res = sample_compositions(p, e, n_samples=500, n_ess=100, n_start=20, t_max=1 << 16, seed=3)
    st = res.stats
    assert res.labels.shape == (500, 15)
    assert np.allclose(res.weights, 1 / 500)
    g = st["groups"][0]
    assert g["n_steps"] >= g["cftp_T"] and (g["n_steps"] & (g["n_steps"] - 1)) == 0
    assert st["ess_min"] >= 100 or st["n_steps"] >= (1 << 16) // 2
    # a tight T_max stops the doubling
    capped = sample_compositions(p, e, n_samples=100, n_ess=10**6, n_start=20, t_max=4096, seed=3)
    assert capped.stats["n_steps"] <= 4096 and capped.stats["ess_min"] < 10**6


def test_deterministic_by_seed() -> None:
    p, e, _ = clustered_scene(np.random.default_rng(7), [6, 5, 4])
    a = sample_compositions(p, e, n_samples=300, seed=42)
    b = sample_compositions(p, e, n_samples=300, seed=42)
    c = sample_compositions(p, e, n_samples=300, seed=43)
    assert np.array_equal(a.labels, b.labels)
    assert a.stats == b.stats
    assert not np.array_equal(a.labels, c.labels)


def test_isolated_patches_and_empty_graph() -> None:
    p = np.full((3, 3), 0.5)
    res = sample_compositions(p, np.zeros((0, 2), np.int64), n_samples=10)
    assert np.array_equal(res.labels, np.tile([0, 1, 2], (10, 1)))
    assert res.stats["cftp_coalesced"]
    empty = sample_compositions(np.zeros((0, 0)), np.zeros((0, 2)), n_samples=4)
    assert empty.labels.shape == (4, 0)


@pytest.mark.parametrize("pair_prob,edges,match", [
    (np.array([[0.5, 0.2], [0.3, 0.5]]), [[0, 1]], "symmetric"),
    (np.array([[0.5, 1.0], [1.0, 0.5]]), [[0, 1]], "strictly inside"),
    (np.full((2, 2), 0.5), [[1, 0]], "i < j"),
    (np.full((2, 2), 0.5), [[0, 2]], "outside"),
    (np.full((2, 2), 0.5), [[0, 1], [0, 1]], "duplicates"),
    (np.full((2, 3), 0.5), [[0, 1]], "square"),
])
def test_bad_input_raises_input_error(pair_prob, edges, match) -> None:
    with pytest.raises(InputError, match=match):
        sample_compositions(pair_prob, np.array(edges), n_samples=5)


def test_bad_parameters_raise() -> None:
    with pytest.raises(InputError, match="n_start"):
        sample_compositions(np.full((2, 2), 0.5), np.array([[0, 1]]), n_start=1)
