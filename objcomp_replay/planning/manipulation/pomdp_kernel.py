"""The compiled inner loop of the manipulation POMDP's grasp step (numba).

PPGI steps about a million particles per decision at paper-like sizes; a vectorised numpy step
still costs tens of microseconds per particle there (dense (P, H) arithmetic where each particle
touches a handful of hypotheses), so the grasp step loops per particle in compiled code, visiting
only the hypotheses the grasp can act on, the moved ones and the ones it may uncover. Random numbers
are drawn by the caller from its numpy Generator, so results stay a function of the seed.

Per-hypothesis state code (one int16): bits 0-2 location + 1 (0 not in the composition, 1 table,
2 red box, 3 green box, 4 off table), bit 3 fully red, bits 4-5 hidden object + 1 (0 none,
1 hidden, 2 revealed, 3 moved), bit 6 hidden object fully red.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

LOC_MASK = 7
ATTR_BIT = 8
HID_SHIFT = 4
HRED_BIT = 64


@njit(cache=True)
def _occlusion(h, occ0, drop, moved, n_moved):
    o = occ0[h]
    for m in range(n_moved):
        o -= drop[h, moved[m]]
    if o < 0.0:
        o = 0.0
    elif o > 1.0:
        o = 1.0
    return o


@njit(cache=True)
def grasp_step(S, slot, o_fx, o_fo, dest, cand, blk, reads, quality_k, k, occ0, drop, p_max, decay,
               tol_q, occ_scale, n_read, acc_a, acc_b, rev_acc, hallucinate, u, u_hid, u_read,
               obs, rew):
    """Step every row of ``S`` (P, D) int16 in place for the grasp in ``slot`` (hypothesis ``k``)."""
    P = S.shape[0]
    H = occ0.shape[0]
    moved = np.empty(H, np.int64)
    top_h = np.empty(max(n_read, 1), np.int64)
    top_v = np.empty(max(n_read, 1), np.float64)
    for p in range(P):
        n_moved = 0
        for g in range(H):
            if (S[p, 1 + g] & LOC_MASK) > 1:
                moved[n_moved] = g
                n_moved += 1
        best = -1
        pb = 0.0
        bocc = 0.0
        for c in range(cand.shape[0]):
            x = cand[c]
            if (S[p, 1 + x] & LOC_MASK) != 1:
                continue
            o = _occlusion(x, occ0, drop, moved, n_moved)
            pr = quality_k[x] * p_max * math.exp(-decay * o)
            if pr > pb:
                pb = pr
                best = x
                bocc = o
        if best < 0:
            continue
        blocked = False
        for b in range(blk.shape[0]):
            if (S[p, 1 + blk[b]] & LOC_MASK) == 1:
                blocked = True
                break
        if blocked:  # the fingers cannot get down: nothing is tried, nothing enters the history
            continue
        fx = S[p, o_fx + slot]
        if fx == -2 or fx == best:
            ref = _occlusion(k, occ0, drop, moved, n_moved) if fx == -2 else bocc
            if abs(round(ref * occ_scale) - S[p, o_fo + slot]) <= tol_q:
                pb = 0.0
        if not u[p] < pb:
            S[p, o_fx + slot] = best
            S[p, o_fo + slot] = int(round(bocc * occ_scale))
            continue
        code = S[p, 1 + best]
        S[p, 1 + best] = (code & ~LOC_MASK) | (dest + 1)
        red = (code & ATTR_BIT) != 0
        if dest == 3:
            rew[p] = 1.0
        elif dest == 1:
            rew[p] = 1.0 if red else -1.0
        obs[p, 0] = best
        if hallucinate and ((code >> HID_SHIFT) & 3) == 1:
            code = S[p, 1 + best]
            S[p, 1 + best] = (code & ~(3 << HID_SHIFT)) | (2 << HID_SHIFT)
            truth = 1 if (code & HRED_BIT) != 0 else 0
            obs[p, 1] = truth if u_hid[p] < rev_acc else 1 - truth
        if n_read == 0:
            continue
        n_top = 0
        for c in range(reads.shape[0]):
            h = reads[c]
            d = drop[h, best]
            if d <= 0.0 or (S[p, 1 + h] & LOC_MASK) != 1:
                continue
            # insert into the top list (descending value, earlier index first on ties)
            pos = n_top
            while pos > 0 and top_v[pos - 1] < d:
                pos -= 1
            if pos >= n_read:
                continue
            last = min(n_top, n_read - 1)
            for j in range(last, pos, -1):
                top_v[j] = top_v[j - 1]
                top_h[j] = top_h[j - 1]
            top_v[pos] = d
            top_h[pos] = h
            if n_top < n_read:
                n_top += 1
        # report readings in hypothesis order
        for a in range(1, n_top):
            j = a
            while j > 0 and top_h[j - 1] > top_h[j]:
                top_h[j - 1], top_h[j] = top_h[j], top_h[j - 1]
                j -= 1
        for j in range(n_top):
            h = top_h[j]
            o = _occlusion(h, occ0, drop, moved, n_moved) - drop[h, best]
            if o < 0.0:
                o = 0.0
            acc = 1.0 - 0.5 * math.exp(acc_a + acc_b * 100.0 * (1.0 - o))
            truth = 1 if (S[p, 1 + h] & ATTR_BIT) != 0 else 0
            obs[p, 2 + 2 * j] = h
            obs[p, 3 + 2 * j] = truth if u_read[p, j] < acc else 1 - truth
