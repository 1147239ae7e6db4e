"""Effective sample size of the chain's connection traces (Algorithm 2's stopping rule).

Estimator: Geyer's initial monotone sequence (Geyer 1992), the estimator Stan and ArviZ use for a
single chain. For each trace x_t (one 0/1 trace per direct connection) the autocorrelations
rho_k use the biased autocovariance c_k = (1/n) sum_{t<n-k} (x_t - mu)(x_{t+k} - mu); the paired
sums Gamma_j = rho_2j + rho_2j+1 are kept while positive and forced non-increasing; then
tau = -1 + 2 sum_j Gamma_j and ESS = n / max(tau, 1 / log10 n) (Stan's cap). A connection whose
trace never changed has no measurable correlation and gets ESS = n; with few samples n itself
is below N_ESS and sampling continues.

Two implementations of the same estimator:

* ``ess_geyer_fft``: all lags by FFT (numpy/scipy), the reference;
* ``ess_geyer`` / ``ess_from_updates``: numba, only as many lags as Geyer's rule reads, with
  sum_t x_t x_{t+k} computed from the runs of ones (a 0/1 trace of a Gibbs chain over m
  connections changes rarely, so it has few runs): each pair of nearby runs adds a trapezoid in
  k, so all lags up to K cost O(pairs + K). ``ess_from_updates`` reads the chain's compact record
  (one (connection, new value) pair per step) without ever building the n x m trace.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy import fft as sp_fft


def autocorrelation(x: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """Autocorrelation rho_k (k = 0..n-1) of each column of x (n, m), biased estimator, via FFT.

    Returned as (m, n): the FFT runs along contiguous rows.
    """
    xt = np.ascontiguousarray(np.asarray(x).T, dtype=dtype)
    n = xt.shape[1]
    xt -= xt.mean(axis=1, keepdims=True)
    size = sp_fft.next_fast_len(2 * n, real=True)
    f = sp_fft.rfft(xt, n=size, axis=1)
    acov = sp_fft.irfft(f.real ** 2 + f.imag ** 2, n=size, axis=1)[:, :n] / n
    var = acov[:, :1].copy()
    return np.divide(acov, var, out=np.zeros_like(acov), where=var > 0)


def ess_geyer_fft(x: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """Reference ESS of each column of x (n, m) with FFT autocorrelations; constant columns -> n."""
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None]
    n, m = x.shape
    if n < 4:
        return np.full(m, float(n))
    rho = autocorrelation(x, dtype)
    n_pairs = n // 2
    gamma = rho[:, 0:2 * n_pairs:2] + rho[:, 1:2 * n_pairs:2]
    positive = np.logical_and.accumulate(gamma > 0, axis=1)
    mono = np.minimum.accumulate(np.where(positive, gamma, 0.0), axis=1)
    tau = -1.0 + 2.0 * np.where(positive, mono, 0.0).sum(axis=1)
    tau = np.maximum(tau, 1.0 / np.log10(max(n, 10)))
    ess = n / tau
    ess[np.ptp(x, axis=0) == 0] = float(n)
    return ess


@njit(cache=True, nogil=True)
def _lag_products(s, e, R, K, out):
    """out[k] = S_k = sum_t x_t x_{t+k} for k = 0..K, from the runs, in O(pairs + K).

    For runs I_i, I_j (j >= i) the overlap |I_i & (I_j - k)| is a trapezoid in k with
    breakpoints a = s_j - e_i, b, c (the two of s_j - s_i, e_j - e_i) and d = e_j - s_i:
    ramp(k - a) - ramp(k - b) - ramp(k - c) + ramp(k - d). Only pairs with a < K matter; the
    slope changes are accumulated per lag and integrated once (breakpoints below 0 fold into a
    constant and an initial slope).
    """
    slope_at = np.zeros(K + 1, np.int64)
    const = 0
    for i in range(R):
        for j in range(i, R):
            a = s[j] - e[i]
            if a >= K:
                break
            x = s[j] - s[i]
            y = e[j] - e[i]
            b = x if x < y else y
            c = y if x < y else x
            d = e[j] - s[i]
            for p, sign in ((a, 1), (b, -1), (c, -1), (d, 1)):
                if p < 0:
                    const += sign * (-p)
                    slope_at[0] += sign
                elif p <= K:
                    slope_at[p] += sign
    val = const
    slope = 0
    for k in range(K + 1):
        slope += slope_at[k]
        out[k] = val
        val += slope


@njit(cache=True, nogil=True)
def _geyer_runs(s, e, R, n):
    """Geyer IMS ESS of one 0/1 trace of length n given as R sorted disjoint runs [s_i, e_i) of ones.

    Lag by lag: c_k = (S_k - mu (A_k + B_k) + (n - k) mu^2) / n with S_k = sum_t x_t x_{t+k}
    (``_lag_products``, for a window of lags that doubles when Geyer's rule reads past it),
    A_k = sum_{t<n-k} x_t and B_k = sum_{t>=k} x_t (updated by reading x at positions k and
    n-k-1 through two run pointers), stopping at Geyer's first non-positive pair.
    """
    ones = 0
    for i in range(R):
        ones += e[i] - s[i]
    if ones == 0 or ones == n or n < 4:
        return float(n)
    mu = ones / n
    A = float(ones)
    B = float(ones)
    c0 = (ones - 2.0 * mu * ones + n * mu * mu) / n
    total = 0.0
    prev = np.inf
    k = 0
    fwd = 0  # first run with e > position k
    bwd = R - 1  # last run with s <= position n - k - 1
    K = min(n - 1, 256)
    S = np.empty(K + 1, np.int64)
    _lag_products(s, e, R, K, S)
    for j in range(n // 2):
        g = 0.0
        for half in range(2):
            kk = 2 * j + half
            if kk > K:
                K = min(n - 1, 2 * K)
                S = np.empty(K + 1, np.int64)
                _lag_products(s, e, R, K, S)
            while k < kk:  # A, B from lag k to k + 1: drop x_{n-k-1} from A and x_k from B
                pos = k
                while fwd < R and e[fwd] <= pos:
                    fwd += 1
                if fwd < R and s[fwd] <= pos:
                    B -= 1.0
                pos = n - k - 1
                while bwd >= 0 and s[bwd] > pos:
                    bwd -= 1
                if bwd >= 0 and e[bwd] > pos:
                    A -= 1.0
                k += 1
            c = (S[kk] - mu * (A + B) + (n - kk) * mu * mu) / n
            g += c / c0
        if g <= 0.0:
            break
        if g < prev:
            prev = g
        total += prev
    tau = -1.0 + 2.0 * total
    cap = 1.0 / np.log10(max(n, 10))
    if tau < cap:
        tau = cap
    return n / tau


@njit(cache=True, nogil=True)
def _runs_of(dense, n, s, e):
    R = 0
    t = 0
    while t < n:
        if dense[t]:
            start = t
            while t < n and dense[t]:
                t += 1
            s[R] = start
            e[R] = t
            R += 1
        else:
            t += 1
    return R


@njit(cache=True, nogil=True)
def _ess_dense(x):
    n, m = x.shape
    out = np.empty(m)
    dense = np.empty(n, np.uint8)
    s = np.empty(n // 2 + 1, np.int64)
    e = np.empty(n // 2 + 1, np.int64)
    for c in range(m):
        for t in range(n):
            dense[t] = x[t, c]
        R = _runs_of(dense, n, s, e)
        out[c] = _geyer_runs(s, e, R, n)
    return out


@njit(cache=True, nogil=True)
def changes_of(w, vals, lo, hi, cur, ch_t, ch_c, n_ch):
    """Append the chain record's changes at steps lo..hi-1 to (ch_t, ch_c); returns the count.

    ``cur`` is the state before step lo (updated in place); a change at step k is stored as time
    k + 1 and its connection. The arrays need room for n_ch + (hi - lo) entries (the caller
    grows them outside: a loop that may reallocate an array pays reference counting on every
    iteration). The sampler extends the list round by round instead of rescanning the whole
    record for every ESS test.
    """
    for k in range(lo, hi):
        c = w[k]
        if vals[k] != cur[c]:
            cur[c] = vals[k]
            ch_t[n_ch] = k + 1
            ch_c[n_ch] = c
            n_ch += 1
    return n_ch


@njit(cache=True, nogil=True)
def ess_from_changes(init, ch_t, ch_c, n_ch, n, first, stop_below):
    """``ess_from_updates`` from the chain's list of changes (time order) instead of its record."""
    m = init.shape[0]
    out = np.full(m, np.nan)
    counts = np.zeros(m + 1, np.int64)
    for k in range(n_ch):
        counts[ch_c[k] + 1] += 1
    ptr = np.cumsum(counts)
    times = np.empty(ptr[m], np.int64)
    fill = ptr[:m].copy()
    for k in range(n_ch):
        c = ch_c[k]
        times[fill[c]] = ch_t[k]
        fill[c] += 1
    size = 1
    for c in range(m):
        if ptr[c + 1] - ptr[c] + 2 > size:
            size = ptr[c + 1] - ptr[c] + 2
    s = np.empty(size, np.int64)
    e = np.empty(size, np.int64)
    best = np.inf
    arg = -1
    for oc in range(m):
        if oc == 0:
            c = first
        elif oc <= first:
            c = oc - 1
        else:
            c = oc
        R = 0
        v = init[c]
        start = 0
        for q in range(ptr[c], ptr[c + 1]):
            t1 = times[q]
            if v == 1:
                s[R] = start
                e[R] = t1
                R += 1
            v = 1 - v
            start = t1
        if v == 1:
            s[R] = start
            e[R] = n
            R += 1
        out[c] = _geyer_runs(s, e, R, n)
        if out[c] < best:
            best = out[c]
            arg = c
        if stop_below > 0 and out[c] < stop_below:
            break
    return out, best, arg


@njit(cache=True, nogil=True)
def ess_from_updates(init, w, vals, n, first, stop_below):
    """ESS per connection of the chain record: state ``init`` at t = 0, then at step t (1..n-1)
    connection w[t-1] was set to vals[t-1]. Returns (ess (m,), min, argmin over those computed).

    Connection ``first`` is evaluated first, then the others in index order; with ``stop_below``
    > 0 the evaluation stops at the first connection whose ESS is below it (the others are left
    NaN): Algorithm 2 only asks whether the minimum reaches N_ESS, and the connection that held
    it down last time (pass it as ``first``) usually answers at once.
    """
    size = max(n - 1, 0)
    ch_t = np.empty(size, np.int64)
    ch_c = np.empty(size, np.int64)
    n_ch = changes_of(w, vals, 0, n - 1, init.copy(), ch_t, ch_c, 0)
    return ess_from_changes(init, ch_t, ch_c, n_ch, n, first, stop_below)


def ess_geyer(x: np.ndarray) -> np.ndarray:
    """ESS of each 0/1 column of x (n, m) (run-based numba implementation; see module doc)."""
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None]
    if x.size and not np.all((x == 0) | (x == 1)):
        raise ValueError("ess_geyer expects 0/1 traces; use ess_geyer_fft for general ones")
    return _ess_dense(np.ascontiguousarray(x, dtype=np.uint8))
