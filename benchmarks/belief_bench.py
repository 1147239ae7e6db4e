"""Belief estimation speed: the numba sampler against a plain-Python transcription of Algorithms 1-3.

Scenes (paper parameters |H| = 2000, N_ESS = 200, N_start = 100, T_max = 131072):
  * scene30: 30 patches in 5 groups (clustered like perception output, objects of 2-4 patches);
  * group15: one group of 15 patches;
  * growth: 10, 20, 40, 80 patches in groups of 5 patches, and the same counts as one group
    (one dense group of 40 or 80 patches is far beyond what perception produces: CFTP then runs
    to T_max without coalescing, which the table shows).

The plain-Python baseline below transcribes Algorithms 1-3 with lists, tuples and sets (CFTP keeps
the set of distinct chain states, as the pseudocode's set union does) and draws its random numbers
from the same generators in the same order as the library, so both must return identical samples;
the run checks that. Both use the library's compiled ESS (Geyer initial monotone sequence on the
0/1 connection traces; the baseline hands it its list of states as an array), so the ratio
measures the Algorithm 1-3 loops, not a slow ESS.

Timings are CPU seconds of this single-threaded process (BLAS/OpenMP threads pinned to 1), the
minimum over repeats: on a shared machine wall time mostly measures the wait for a core. Wall
time of the same call is printed next to it. Writes benchmarks/results/belief_bench.json.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from objcomp_replay.belief import MCMCParams, estimate_belief, sample_compositions  # noqa: E402
from objcomp_replay.belief.ess import ess_geyer  # noqa: E402
from objcomp_replay.belief.graph import adjacency, groups_of  # noqa: E402
from objcomp_replay.belief.sampler import _canonical_rows, group_seeds  # noqa: E402
from objcomp_replay.belief.synthetic import box_patch, clustered_scene, percept_from  # noqa: E402

PAPER = MCMCParams()
TARGET_S = 0.25
TARGET_RATIO = 50.0


# ---------------------------------------------------------------- plain-Python transcription
def py_sample(state: tuple, e: int, q: float, eu: list, ev: list, adj: list, logp: list,
              log1mp: list) -> tuple:
    """Algorithm 1: switch delta_e off, find U and V, set delta_e by P1 / (P1 + P0) > q."""
    i, j = eu[e], ev[e]
    seen = {i}
    U = [i]
    head = 0
    connected = False
    while head < len(U) and not connected:
        u = U[head]
        head += 1
        for v, ed in adj[u]:
            if ed != e and state[ed] and v not in seen:
                if v == j:
                    connected = True
                    break
                seen.add(v)
                U.append(v)
    if connected:
        l1, l0 = logp[i][j], log1mp[i][j]
    else:
        seen = {j}
        V = [j]
        head = 0
        while head < len(V):
            u = V[head]
            head += 1
            for v, ed in adj[u]:
                if ed != e and state[ed] and v not in seen:
                    seen.add(v)
                    V.append(v)
        l1 = 0.0
        l0 = 0.0
        for u in U:
            for v in V:
                l1 += logp[u][v]
                l0 += log1mp[u][v]
    p_on = 1.0 / (1.0 + math.exp(l0 - l1))
    new = list(state)
    new[e] = 1 if p_on > q else 0
    return tuple(new)


def py_group(p: np.ndarray, edges: np.ndarray, params: MCMCParams, rng: np.random.Generator):
    """Algorithms 3 then 2 for one group, in plain Python."""
    m = len(edges)
    n = p.shape[0]
    ptr, nbr, eid = adjacency(n, edges)
    adj = [[(int(nbr[k]), int(eid[k])) for k in range(ptr[u], ptr[u + 1])] for u in range(n)]
    eu, ev = edges[:, 0].tolist(), edges[:, 1].tolist()
    with np.errstate(divide="ignore"):
        logp, log1mp = np.log(p).tolist(), np.log1p(-p).tolist()
    # Algorithm 3 (CFTP)
    starts = [tuple([1] * m), tuple([0] * m)]
    rand = rng.random((params.n_start - 2, m)) < params.random_start_p_on
    starts += [tuple(int(b) for b in row) for row in rand]
    w: list[int] = []
    u: list[float] = []
    T = 1
    while True:
        T *= 2
        extra = T - len(w)
        w += rng.integers(0, m, size=extra).tolist()
        u += rng.random(extra).tolist()
        H = list(dict.fromkeys(starts))
        for t in range(T - 1, -1, -1):
            H = list(dict.fromkeys(py_sample(h, w[t], u[t], eu, ev, adj, logp, log1mp)
                                   for h in H))
        if len(H) == 1 or T >= params.t_max:
            break
    # Algorithm 2
    h = H[0]
    trace = [h]
    t = 1
    ess_min = 1.0
    while ess_min < params.n_ess and (T < params.t_max or t == 1):
        if t < T:
            ws = rng.integers(0, m, size=T - t).tolist()
            qs = rng.random(T - t).tolist()
            for a, b in zip(ws, qs):
                h = py_sample(h, a, b, eu, ev, adj, logp, log1mp)
                trace.append(h)
            t = T
        T *= 2
        ess_min = float(ess_geyer(np.array(trace, np.uint8)).min())
    pick = [(k * t) // params.n_samples for k in range(params.n_samples)]
    return [trace[k] for k in pick]


def py_labels(n: int, edges: list, state: tuple) -> list[int]:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            a = parent[a]
        return a

    for (i, j), on in zip(edges, state):
        if on:
            a, b = find(i), find(j)
            if a != b:
                parent[max(a, b)] = min(a, b)
    return [find(i) for i in range(n)]


def py_sample_compositions(p: np.ndarray, edges: np.ndarray, params: MCMCParams, seed: int
                           ) -> np.ndarray:
    n = p.shape[0]
    lab = groups_of(n, edges)
    n_groups = int(lab.max()) + 1
    out = np.zeros((params.n_samples, n), np.int64)
    offset = 0
    for g, rng in enumerate(group_seeds(seed, n_groups)):
        patches = np.flatnonzero(lab == g)
        local = np.full(n, -1, np.int64)
        local[patches] = np.arange(len(patches))
        ge = local[edges[np.isin(edges[:, 0], patches)]]
        if len(ge) == 0:
            out[:, patches] = offset
        else:
            states = py_group(p[np.ix_(patches, patches)], ge, params, rng)
            gl = ge.tolist()
            for r, s in enumerate(states):
                out[r, patches] = np.array(py_labels(len(patches), gl, s)) + offset
        offset += len(patches)
    return _canonical_rows(out)


# ---------------------------------------------------------------- measurement
def best_time(fn, repeats: int) -> tuple[float, object]:
    """Minimum CPU seconds of this process over ``repeats`` calls (and the last result).

    CPU time, not wall time: the machine is shared, and a process waiting for a core is not
    computing; the work itself is single-threaded, so CPU time is the one-core cost.
    """
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out


def best_wall(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def scene(group_sizes: list[int], seed: int):
    rng = np.random.default_rng(seed)
    p, e, _ = clustered_scene(rng, group_sizes)
    n = p.shape[0]
    patches = [box_patch(i, np.array([0.01 * (i % 30) - 0.15, 0.01 * (i // 30) - 0.1, 0.04]),
                         0.01, rng) for i in range(n)]
    return p, e, percept_from(patches, p, e)


def main() -> int:
    quick = "--quick" in sys.argv
    repeats = 2 if quick else 5
    # the ratio's two timings: a few-millisecond call needs more repeats than a 0.1-0.6 s one
    # for its minimum to shed the other processes' interruptions on a shared machine
    lib_repeats = 3 if quick else 20
    py_repeats = 1 if quick else 5
    # warm up (and compile or load the numba cache) outside the timings
    p0, e0, _ = scene([5, 5], 0)
    sample_compositions(p0, e0, n_samples=50, n_start=4, seed=0)
    results: dict = {"params": {"n_samples": PAPER.n_samples, "n_ess": PAPER.n_ess,
                                "n_start": PAPER.n_start, "t_max": PAPER.t_max},
                     "target_s": TARGET_S, "target_ratio": TARGET_RATIO, "scenes": {}}
    print(f"paper parameters |H|={PAPER.n_samples} N_ESS={PAPER.n_ess} N_start={PAPER.n_start} "
          f"T_max={PAPER.t_max}; CPU seconds, min over {repeats} runs ({lib_repeats} for the "
          f"sampler, {py_repeats} for plain Python), one thread")
    print(f"{'scene':>9} {'groups':>6} {'edges':>5} {'sampler s':>9} {'estimate s':>10} "
          f"{'(wall s)':>9} {'python s':>9} {'ratio':>7} {'same':>5} {'ess_min':>8} {'steps':>7}")
    for name, sizes, seed in (("scene30", [6, 6, 6, 6, 6], 1), ("group15", [15], 2)):
        p, e, pc = scene(sizes, seed)
        t_lib, res = best_time(lambda: sample_compositions(p, e, seed=seed), lib_repeats)
        t_est, _ = best_time(lambda: estimate_belief(pc, seed=seed), repeats)
        w_est = best_wall(lambda: estimate_belief(pc, seed=seed), repeats)
        t_py, py_lab = best_time(lambda: py_sample_compositions(p, e, PAPER, seed), py_repeats)
        same = bool(np.array_equal(py_lab, res.labels))
        ratio = t_py / t_lib
        st = res.stats
        print(f"{name:>9} {st['n_groups']:>6} {len(e):>5} {t_lib:>9.4f} {t_est:>10.4f} "
              f"{w_est:>9.4f} {t_py:>9.3f} {ratio:>6.1f}x {str(same):>5} {st['ess_min']:>8.1f} "
              f"{st['n_steps']:>7}")
        results["scenes"][name] = {
            "group_sizes": sizes, "n_edges": int(len(e)), "sampler_s": t_lib,
            "estimate_belief_s": t_est, "estimate_belief_wall_s": w_est, "python_s": t_py, "ratio_vs_python": ratio,
            "identical_samples": same, "ess_min": st["ess_min"], "n_steps": st["n_steps"],
            "cftp_T": st["cftp_T"], "cftp_coalesced": st["cftp_coalesced"],
            "meets_time_target": t_est <= TARGET_S, "meets_ratio_target": ratio >= TARGET_RATIO}
    print("\ntime against patch count (estimate_belief, CPU seconds)")
    print(f"{'patches':>7} {'groups of 5':>12} {'edges':>6} | {'one group':>10} {'edges':>6} "
          f"{'steps':>7} {'cftp_T':>7} {'coalesced':>9} {'ess_min':>8}")
    growth = []
    for n in (10, 20, 40, 80):
        p, e, pc = scene([5] * (n // 5), 100 + n)
        t_g, _ = best_time(lambda: estimate_belief(pc, seed=n), repeats)
        p1, e1, pc1 = scene([n], 200 + n)
        t_1, b1 = best_time(lambda: estimate_belief(pc1, seed=n), 1 if n >= 40 else repeats)
        st = b1.stats
        growth.append({"n_patches": n, "grouped_s": t_g, "grouped_edges": int(len(e)),
                       "one_group_s": t_1, "one_group_edges": int(len(e1)),
                       "one_group_steps": st["n_steps"], "one_group_cftp_T": st["cftp_T"],
                       "one_group_coalesced": st["cftp_coalesced"],
                       "one_group_ess_min": st["ess_min"]})
        print(f"{n:>7} {t_g:>12.4f} {len(e):>6} | {t_1:>10.4f} {len(e1):>6} {st['n_steps']:>7} "
              f"{st['cftp_T']:>7} {str(st['cftp_coalesced']):>9} {st['ess_min']:>8.1f}")
    results["growth"] = growth
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    for name, r in results["scenes"].items():
        print(f"{name}: {r['estimate_belief_s'] * 1e3:.1f} ms per estimate "
              f"(target <= {TARGET_S * 1e3:.0f} ms: {'met' if r['meets_time_target'] else 'NOT met'}), "
              f"{r['ratio_vs_python']:.1f}x the plain-Python transcription "
              f"(target >= {TARGET_RATIO:.0f}x: {'met' if r['meets_ratio_target'] else 'NOT met'})")
    (out / "belief_bench.json").write_text(json.dumps(results, indent=2))
    print(f"\nwrote {out / 'belief_bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
