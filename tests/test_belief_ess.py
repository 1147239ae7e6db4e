"""The ESS estimator (Geyer initial monotone sequence) against reference computations."""

from __future__ import annotations

import numpy as np

from objcomp_replay.belief.ess import autocorrelation, ess_from_updates, ess_geyer, ess_geyer_fft


def _two_state_chain(rng: np.random.Generator, n: int, a: float, b: float) -> np.ndarray:
    """0/1 Markov chain: 0 -> 1 with prob a, 1 -> 0 with prob b."""
    x = np.empty(n, np.uint8)
    x[0] = 0
    u = rng.random(n)
    for t in range(1, n):
        x[t] = (u[t] < a) if x[t - 1] == 0 else (u[t] >= b)
    return x


def _ess_direct(x: np.ndarray) -> float:
    """Textbook Geyer IMS with autocovariances summed lag by lag (no FFT)."""
    x = x.astype(float) - x.mean()
    n = len(x)
    var = x @ x / n
    rho = lambda k: (x[: n - k] @ x[k:]) / n / var  # noqa: E731
    total, prev = 0.0, np.inf
    for k in range(n // 2):
        g = rho(2 * k) + rho(2 * k + 1)
        if g <= 0:
            break
        prev = min(prev, g)
        total += prev
    return n / max(-1.0 + 2.0 * total, 1.0 / np.log10(n))


def test_fft_autocorrelation_equals_direct_sums() -> None:
    x = (np.random.default_rng(0).random((500, 3)) < 0.3).astype(np.uint8)
    rho = autocorrelation(x)
    for j in range(3):
        xc = x[:, j] - x[:, j].mean()
        for k in (0, 1, 7, 120):
            ref = (xc[: 500 - k] @ xc[k:]) / (xc @ xc)
            assert abs(rho[j, k] - ref) < 1e-10


def test_ess_matches_direct_reference_and_theory() -> None:
    rng = np.random.default_rng(1)
    n = 40000
    cols = [_two_state_chain(rng, n, a, b) for a, b in ((0.05, 0.1), (0.3, 0.3), (0.02, 0.02))]
    x = np.column_stack(cols)
    ess = ess_geyer(x)
    for j, (a, b) in enumerate(((0.05, 0.1), (0.3, 0.3), (0.02, 0.02))):
        assert abs(ess[j] - _ess_direct(x[:, j])) < 1e-6 * n
        lam = 1 - a - b
        theory = n * (1 - lam) / (1 + lam)  # integrated autocorrelation time (1 + lam) / (1 - lam)
        assert abs(ess[j] / theory - 1) < 0.2, (j, ess[j], theory)
    # the FFT implementation of the same estimator agrees to rounding
    assert np.allclose(ess_geyer_fft(x), ess, rtol=1e-9)


def test_independent_draws_have_ess_near_n_and_constant_traces_get_n() -> None:
    rng = np.random.default_rng(2)
    x = (rng.random((20000, 2)) < 0.4).astype(np.uint8)
    x[:, 1] = 1
    ess = ess_geyer(x)
    assert 0.85 * 20000 < ess[0] < 1.15 * 20000
    assert ess[1] == 20000


def test_ess_from_chain_updates_equals_ess_of_the_states() -> None:
    rng = np.random.default_rng(3)
    n, m = 5000, 6
    w = rng.integers(0, m, n - 1)
    vals = (rng.random(n - 1) < 0.35).astype(np.uint8)
    init = np.array([1, 0, 1, 0, 0, 1], np.uint8)
    states = np.empty((n, m), np.uint8)
    states[0] = init
    cur = init.copy()
    for k in range(n - 1):
        cur[w[k]] = vals[k]
        states[k + 1] = cur
    full, low, arg = ess_from_updates(init, w, vals, n, 2, 0.0)
    assert np.allclose(full, ess_geyer(states), rtol=0, atol=1e-9)
    assert low == full.min() and arg == int(np.argmin(full))
    # early stop: evaluation ends at the first connection below the threshold, ``first`` first
    part, low, arg = ess_from_updates(init, w, vals, n, int(np.argmin(full)), full.min() + 1e-9)
    assert np.isnan(part).sum() == m - 1 and arg == int(np.argmin(full))
    assert np.allclose(ess_geyer_fft(states), ess_geyer(states), rtol=1e-9)
