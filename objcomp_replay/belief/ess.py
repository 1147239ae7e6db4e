"""Effective sample size of the chain's connection traces (Algorithm 2's stopping rule).

Estimator: Geyer's initial monotone sequence (Geyer 1992), the estimator Stan and ArviZ use for a
single chain. For each trace x_t (one 0/1 trace per direct connection) the autocorrelations
rho_k come from an FFT autocovariance (biased, divided by n); the paired sums
Gamma_k = rho_2k + rho_2k+1 are kept while positive and forced non-increasing; then
tau = -1 + 2 * sum_k Gamma_k and ESS = n / tau. A connection whose trace never changed has no
measurable correlation and gets ESS = n (it cannot hold the minimum down forever when its
probability is extreme); with few samples n itself is then below N_ESS and sampling continues.
"""

from __future__ import annotations

import numpy as np
from scipy import fft as sp_fft


def autocorrelation(x: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """Autocorrelation rho_k (k = 0..n-1) of each column of x (n, m), biased estimator, via FFT.

    Returned as (m, n): the FFT runs along contiguous rows, which is several times faster than
    along the columns of the (n, m) trace. ``dtype=np.float32`` halves the cost; the chain's
    stopping rule uses it (a relative error near 1e-6 in rho cannot matter to a threshold test).
    """
    xt = np.ascontiguousarray(np.asarray(x).T, dtype=dtype)
    n = xt.shape[1]
    xt -= xt.mean(axis=1, keepdims=True)
    size = sp_fft.next_fast_len(2 * n, real=True)
    f = sp_fft.rfft(xt, n=size, axis=1)
    acov = sp_fft.irfft(f.real ** 2 + f.imag ** 2, n=size, axis=1)[:, :n] / n
    var = acov[:, :1].copy()
    rho = np.divide(acov, var, out=np.zeros_like(acov), where=var > 0)
    return rho


def ess_geyer(x: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """ESS of each column of x (n, m) by Geyer's initial monotone sequence; constant columns -> n."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    n, m = x.shape
    if n < 4:
        return np.full(m, float(n))
    rho = autocorrelation(x, dtype)  # (m, n)
    n_pairs = n // 2
    gamma = rho[:, 0:2 * n_pairs:2] + rho[:, 1:2 * n_pairs:2]  # (m, n_pairs)
    positive = np.logical_and.accumulate(gamma > 0, axis=1)  # initial positive sequence
    mono = np.minimum.accumulate(np.where(positive, gamma, 0.0), axis=1)  # initial monotone
    tau = -1.0 + 2.0 * np.where(positive, mono, 0.0).sum(axis=1)
    constant = np.ptp(x, axis=0) == 0
    tau = np.maximum(tau, 1.0 / np.log10(max(n, 10)))  # Stan's cap against antithetic blow-ups
    ess = n / tau
    ess[constant] = float(n)
    return ess
