"""The compiled inner loop of the manipulation POMDP's step (numba).

PPGI steps millions of particles per decision at paper-like sizes; a vectorised numpy step still
costs tens of microseconds per particle there (dense (P, H) arithmetic where each particle touches
a handful of hypotheses), so the step loops per particle in compiled code, visiting only the
hypotheses the grasp can act on, the moved ones and the ones the move uncovers. One call steps a
whole layer of a pass, every row with its own action. Random numbers are drawn by the caller from
its numpy Generator (one block, laid out as documented in ``step_rows``), so results stay a
function of the seed.

The per-row logic is written out inside the loop on purpose: as a separate jitted function called
per row, numba's reference counting of its ~15 array arguments doubled the cost of a step
(measured: 116 -> 250 ns per particle on a 37-hypothesis pile).

Per-hypothesis state code (one int16): bits 0-2 location + 1 (0 not in the composition, 1 table,
2 red box, 3 green box, 4 off table), bit 3 fully red, bits 4-5 hidden object + 1 (0 none,
1 hidden, 2 revealed, 3 moved), bit 6 hidden object fully red.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from objcomp_replay.planning.manipulation.success import success_formula

LOC_MASK = 7
ATTR_BIT = 8
HID_SHIFT = 4
HRED_BIT = 64

KIND_STOP, KIND_GRASP, KIND_REVEALED = 0, 1, 2

# the success model's one formula (success.py), compiled into the loops below (inlined: no call)
_success = njit(inline="always")(success_formula)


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
def unoccluded_success(cand_flat, cand_off, quality, p_max, decay, exponent, occ0):
    """Per (slot, candidate): the success ``step_rows`` computes while nothing covering the
    candidate has moved -- the same expression in the same compiled code, so using it is exact."""
    out = np.empty(cand_flat.shape[0], np.float64)
    for i in range(cand_off.shape[0] - 1):
        for c in range(cand_off[i], cand_off[i + 1]):
            x = cand_flat[c]
            o = occ0[x]
            if o < 0.0:
                o = 0.0
            elif o > 1.0:
                o = 1.0
            out[c] = _success(quality[i, x], o, p_max, decay, exponent)
    return out


@njit(cache=True)
def step_rows(S_in, S, acts, kind, slot_of, dest_of, group_base, group_size, o_fx, o_fo,
              n_comp, mem, mem_off, cand, succ0, sc_pos, sc_bound, sc_off, blk, blk_off, unc,
              unc_drop, unc_off, quality, grasp_h, occ0, drop, p_max, decay, exponent, tol_q, occ_scale,
              n_read, acc_a, acc_b, rev_acc, hallucinate, rev_success, invalid_penalty, U, obs, rew,
              term, radix_off, radix_mult, codes):
    """Step every row of ``S_in`` (P, D) int16 with its own action index ``acts[p]`` into ``S``
    (which may be ``S_in`` itself); ``obs``, ``rew`` and ``term`` are written whole (they may come
    uninitialised): a row is copied, cleared and stepped while it is in cache, instead of numpy
    passes over the whole layer first.

    ``kind`` per action: 0 stop, 1 grasp (slot ``slot_of``, destination code ``dest_of``),
    2 grasp the revealed object. Random numbers: one stream ``U`` in which the rows of action a
    (in array order; ``group_size[a]`` of them) own the block starting at ``group_base[a]`` --
    for a grasp its ``u`` (n), then ``u_hid`` (n), then ``u_read`` (n, max(n_read, 1)) row-major;
    for a revealed-object grasp its ``u`` (n). That is exactly what one ``rng.random`` call per
    block in increasing action order draws, so one call here equals one call per action group.

    A grasp acts on the on-table candidate with the highest success; success is
    ``success.success_formula`` (quality ** exponent x p_max x exp(-decay x occlusion)), the occlusion lowered
    by what has moved; a blocked
    grasp does nothing; a repeat of a failed grasp at an unchanged occlusion cannot succeed. On
    success the object moves, a hidden object behind it is revealed (and read), and the up to
    ``n_read`` hypotheses the move uncovers most are read, reported in hypothesis order.

    With ``radix_mult`` non-empty, ``codes[p]`` receives row p's observation as one int (its digits
    plus ``radix_off`` in that mixed radix), which is what the solver routes particles by.

    A row's hypotheses outside its composition (column 0, one of ``n_comp``) never move, so every
    per-row scan runs over tables cut per composition: ``mem`` (its hypotheses ascending, offsets
    ``mem_off[c]``), ``sc_pos`` (per slot and composition, index ``i * n_comp + c``: the slot's
    candidate positions in the composition, by unoccluded success, with the stopping bound
    ``sc_bound``) and ``unc`` (per composition and moved hypothesis, index ``c * H + b``: the
    composition's hypotheses b's move uncovers, ascending, by ``unc_drop``). They visit the same
    hypotheses in the same order as scans over all H minus those that could only be skipped, so
    results are those of the full scans (measured: 11 candidates visited per grasp row before, most
    of them hypotheses of other compositions).

    Returns -1, or the first row whose composition index is not one of ``n_comp`` (that row and
    the rest are left as they were copied: the caller raises).
    """
    H = occ0.shape[0]
    Rm = max(n_read, 1)
    moved = np.empty(H, np.int64)
    top_h = np.empty(Rm, np.int64)
    top_v = np.empty(Rm, np.float64)
    seen = np.zeros(kind.shape[0], np.int64)  # rows of each action so far: a row's rank in its group
    D = S.shape[1]
    bad = -1
    for p in range(S.shape[0]):
        for c in range(D):
            S[p, c] = S_in[p, c]
        for c in range(obs.shape[1]):
            obs[p, c] = -1
        rew[p] = 0.0
        term[p] = False
        comp = np.int64(S[p, 0])
        if comp < 0 or comp >= n_comp:
            bad = p
            break
        a = acts[p]
        kd = kind[a]
        if kd == KIND_STOP:
            obs[p, 0] = -3
            term[p] = True
            continue
        r = seen[a]
        seen[a] = r + 1
        base = group_base[a]
        dest = dest_of[a]
        if kd == KIND_REVEALED:  # the first revealed object still on the table
            h = -1
            for q in range(mem_off[comp], mem_off[comp + 1]):  # only members hide objects
                g = mem[q]
                if ((S[p, 1 + g] >> HID_SHIFT) & 3) == 2:
                    h = g
                    break
            if h < 0:
                rew[p] = -invalid_penalty
                continue
            if not U[base + r] < rev_success:
                continue
            c0 = S[p, 1 + h]
            S[p, 1 + h] = (c0 & ~(3 << HID_SHIFT)) | (3 << HID_SHIFT)
            if dest == 3:
                rew[p] = 1.0
            elif dest == 1:
                rew[p] = 1.0 if (c0 & HRED_BIT) != 0 else -1.0
            obs[p, 0] = -2 - h
            continue
        # ---- a grasp of slot i
        n = group_size[a]
        i = slot_of[a]
        k = grasp_h[i]
        n_moved = 0
        for q in range(mem_off[comp], mem_off[comp + 1]):
            g = mem[q]
            if (S[p, 1 + g] & LOC_MASK) > 1:
                moved[n_moved] = g
                n_moved += 1
        # The best candidate: highest success, the first in candidate order among equals (as a
        # scan in candidate order with ">" finds it). The composition's candidates are visited by
        # unoccluded success, highest first; one whose occlusion nothing moved has changed keeps
        # that success ``succ0``, the others are valued anew. No success can exceed quality **
        # exponent x p_max, so the visit stops once the best so far beats ``sc_bound[c]``, the
        # largest such among the candidates still to visit: the same choice, usually after a
        # handful of candidates instead of all of them.
        best = -1
        pb = 0.0
        bocc = 0.0
        bpos = 0
        sc_j = i * n_comp + comp
        for c in range(sc_off[sc_j], sc_off[sc_j + 1]):
            if pb > sc_bound[c]:
                break
            pos = sc_pos[c]
            x = cand[pos]
            if (S[p, 1 + x] & LOC_MASK) != 1:
                continue
            o = occ0[x]  # _occlusion(x, ...) written out: the call costs ~5 % of a step
            changed = False
            for m in range(n_moved):
                d = drop[x, moved[m]]
                if d != 0.0:
                    changed = True
                    o -= d
            if o < 0.0:
                o = 0.0
            elif o > 1.0:
                o = 1.0
            pr = _success(quality[i, x], o, p_max, decay, exponent) if changed else succ0[pos]
            if pr > pb or (pr == pb and best >= 0 and pos < bpos):
                pb = pr
                best = x
                bocc = o
                bpos = pos
        if best < 0:
            continue
        blocked = False
        for b in range(blk_off[i], blk_off[i + 1]):
            if (S[p, 1 + blk[b]] & LOC_MASK) == 1:
                blocked = True
                break
        if blocked:  # the fingers cannot get down: nothing is tried, nothing enters the history
            continue
        fx = S[p, o_fx + i]
        if fx == -2 or fx == best:
            ref = _occlusion(k, occ0, drop, moved, n_moved) if fx == -2 else bocc
            if abs(round(ref * occ_scale) - S[p, o_fo + i]) <= tol_q:
                pb = 0.0
        if not U[base + r] < pb:
            S[p, o_fx + i] = best
            S[p, o_fo + i] = int(round(bocc * occ_scale))
            continue
        code = S[p, 1 + best]
        S[p, 1 + best] = (code & ~LOC_MASK) | (dest + 1)
        if dest == 3:
            rew[p] = 1.0
        elif dest == 1:
            rew[p] = 1.0 if (code & ATTR_BIT) != 0 else -1.0
        obs[p, 0] = best
        if hallucinate and ((code >> HID_SHIFT) & 3) == 1:
            code = S[p, 1 + best]
            S[p, 1 + best] = (code & ~(3 << HID_SHIFT)) | (2 << HID_SHIFT)
            truth = 1 if (code & HRED_BIT) != 0 else 0
            obs[p, 1] = truth if U[base + n + r] < rev_acc else 1 - truth
        if n_read == 0:
            continue
        n_top = 0
        unc_j = comp * H + best
        for c in range(unc_off[unc_j], unc_off[unc_j + 1]):  # uncovered by the move, ascending
            h = unc[c]
            d = unc_drop[c]
            if (S[p, 1 + h] & LOC_MASK) != 1:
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
        for q in range(1, n_top):  # report readings in hypothesis order
            j = q
            while j > 0 and top_h[j - 1] > top_h[j]:
                tmp = top_h[j - 1]
                top_h[j - 1] = top_h[j]
                top_h[j] = tmp
                j -= 1
        ub = base + 2 * n + r * Rm
        for j in range(n_top):
            h = top_h[j]
            o = _occlusion(h, occ0, drop, moved, n_moved) - drop[h, best]
            if o < 0.0:
                o = 0.0
            acc = 1.0 - 0.5 * math.exp(acc_a + acc_b * 100.0 * (1.0 - o))
            truth = 1 if (S[p, 1 + h] & ATTR_BIT) != 0 else 0
            obs[p, 2 + 2 * j] = h
            obs[p, 3 + 2 * j] = truth if U[ub + j] < acc else 1 - truth
    if radix_mult.shape[0] and bad < 0:
        for p in range(S.shape[0]):
            v = 0
            for c in range(radix_mult.shape[0]):
                v += (np.int64(obs[p, c]) + radix_off[c]) * radix_mult[c]
            codes[p] = v
    return bad
