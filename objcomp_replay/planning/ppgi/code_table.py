"""A compiled int64 -> int64 hash table: the solver's map from a model's observation codes to its own.

Model codes may be small (RockSample's 0-2) or large (the manipulation POMDP packs a whole
observation row into one mixed-radix int64, beyond any dense look-up table); interning the large
ones per layer with ``pandas.factorize`` plus a Python dictionary was a sixth of a manipulation
plan (564 calls, 0.08 s of 0.47 s). Almost every code a layer makes has been seen before in the
same plan, so the table answers those in compiled code and hands only the new ones back to
Python; it serves small codes as fast as the dense table it replaced (RockSample h20 w6 p100:
0.058-0.063 s per pass with the dense table, 0.059 s with this one).

Open addressing with linear probing and Fibonacci hashing; the table never holds more than half
its slots, growing by re-insertion (``CodeTable.insert``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

_FIB = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True)
def _slot(key: int, shift: np.uint64) -> np.int64:
    return np.int64((uint64(key) * _FIB) >> shift)


@njit(cache=True)
def _lookup(keys: np.ndarray, vals: np.ndarray, used: np.ndarray, shift: np.uint64, query: np.ndarray,
            out: np.ndarray) -> int:
    """``out[i]`` = value of ``query[i]``, -1 where the table lacks it; returns the number of misses."""
    mask = keys.shape[0] - 1
    misses = 0
    for i in range(query.shape[0]):
        q = query[i]
        s = _slot(q, shift)
        v = -1
        while used[s]:
            if keys[s] == q:
                v = vals[s]
                break
            s = (s + 1) & mask
        out[i] = v
        if v < 0:
            misses += 1
    return misses


@njit(cache=True)
def _insert(keys: np.ndarray, vals: np.ndarray, used: np.ndarray, shift: np.uint64, new_keys: np.ndarray,
            new_vals: np.ndarray) -> None:
    mask = keys.shape[0] - 1
    for i in range(new_keys.shape[0]):
        k = new_keys[i]
        s = _slot(k, shift)
        while used[s] and keys[s] != k:
            s = (s + 1) & mask
        keys[s] = k
        vals[s] = new_vals[i]
        used[s] = True


class CodeTable:
    """int64 keys to non-negative int64 values, looked up a whole array at a time."""

    def __init__(self, bits: int = 10) -> None:
        self._alloc(bits)
        self._all_keys: list[int] = []
        self._all_vals: list[int] = []

    def _alloc(self, bits: int) -> None:
        self._bits = bits
        self._keys = np.zeros(1 << bits, np.int64)
        self._vals = np.zeros(1 << bits, np.int64)
        self._used = np.zeros(1 << bits, np.bool_)
        self._shift = np.uint64(64 - bits)

    def __len__(self) -> int:
        return len(self._all_keys)

    def lookup(self, query: np.ndarray) -> tuple[np.ndarray, int]:
        """(values, number of misses): the value of every key of ``query``, -1 for unknown keys."""
        q = np.ascontiguousarray(query, dtype=np.int64)
        out = np.empty(q.size, np.int64)
        misses = _lookup(self._keys, self._vals, self._used, self._shift, q, out)
        return out, int(misses)

    def insert(self, keys: list[int], values: list[int]) -> None:
        """Add keys not in the table yet (values must be >= 0)."""
        self._all_keys.extend(keys)
        self._all_vals.extend(values)
        if 2 * len(self._all_keys) > self._keys.size:
            bits = self._bits
            while 2 * len(self._all_keys) > 1 << bits:
                bits += 1
            self._alloc(bits)
            keys, values = self._all_keys, self._all_vals
        _insert(self._keys, self._vals, self._used, self._shift,
                np.asarray(keys, np.int64), np.asarray(values, np.int64))
