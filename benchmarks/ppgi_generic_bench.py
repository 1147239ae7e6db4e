"""PPGI as a generic solver: RockSample written against the plain protocol, PPGI at its defaults
against pomdp-py's POMCP at matched wall time; and PPGI with the project's compiled model + leaf.

Parts (``--parts``, all by default):

* ``plain78`` / ``plain1111``: RockSample(7, 8) / RockSample(11, 11) as ``plain_rocksample.py``
  writes them (``step``/``step_batch`` only: no array protocol, no ``leaf_value``). PPGI at its
  defaults (``PPGI(model, discount=0.95, time_budget_s=B)``; the exact belief outside the solver,
  warm starts) and POMCP (pomdp-py, uniform random rollouts, its own particle belief, as in
  ``ppgi_bench.py``) with the same planning time per step. Episodes of the two are interleaved
  seed by seed, so both meet the same machine load.
* ``compiled78`` / ``compiled1111``: PPGI with the project's RockSample (array protocol) and its
  fully observable leaf (``RockSampleMDPLeaf``) at the evaluation settings of ``ppgi_bench.py``.

Every figure: mean discounted return with a 95 % t interval, plan seconds per step (mean, max),
passes per step, and the share of plans over their budget. Evaluation seeds are 1000 + i
(``--first-seed``; 2000 + i is the confirmatory set of ``docs/ppgi-generic.md``); the
environment (true rocks, noise) depends on the seed only, so PPGI and POMCP meet the same episodes.

    python benchmarks/ppgi_generic_bench.py [--episodes 20] [--budget 1.0] [--parts plain78,...]
    python benchmarks/ppgi_generic_bench.py --train --seeds 0-3 --settings "5,5,500,10;5,4,100,10"

``--train`` runs PPGI alone on plain RockSample(7, 8) with the given settings
(``horizon,width,particles,rollout_depth``) on training seeds (< 1000): how the defaults were chosen.
Writes benchmarks/results/ppgi_generic_bench.json (or ppgi_generic_train.json).
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plain_rocksample import RS_7_8, RS_11_11, ExactBelief, Instance, PlainRockSample  # noqa: E402

from objcomp_replay.planning.ppgi import PPGI, PolicyGraph  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
DISCOUNT = 0.95
SLACK_S = 0.05  # the stated slack of the budget (one model call + bookkeeping) when counting overruns


class PlanClock:
    """Wall, this thread's CPU and garbage-collection seconds of each timed ``plan()``.

    Why three clocks: a plan over its budget either did more work than the solver predicted (CPU
    time past the budget), was paused by the collector (gc seconds), or waited for a core (wall
    minus CPU): the solver can act on the first two (it pauses the collector in budgeted plans
    since the overruns were found to be collections), not on the third.
    """

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self.gc_s: list[float] = []
        self._gc_start = 0.0
        self._gc_total = 0.0

    def _on_gc(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._gc_start = time.perf_counter()
        else:
            self._gc_total += time.perf_counter() - self._gc_start

    def time(self, fn: Any, *args: Any, **kw: Any) -> Any:
        self._gc_total = 0.0
        gc.callbacks.append(self._on_gc)
        try:
            c0, t0 = time.thread_time(), time.perf_counter()
            out = fn(*args, **kw)
            self.wall.append(time.perf_counter() - t0)
            self.cpu.append(time.thread_time() - c0)
        finally:
            gc.callbacks.remove(self._on_gc)
        self.gc_s.append(self._gc_total)
        return out


def ci95(x: list[float]) -> tuple[float, float]:
    a = np.asarray(x, float)
    if a.size < 2:
        return float(a.mean()) if a.size else float("nan"), float("nan")
    return float(a.mean()), float(st.t.ppf(0.975, a.size - 1) * a.std(ddof=1) / np.sqrt(a.size))


def ppgi_plain_episode(inst: Instance, seed: int, budget: float, max_steps: int,
                       settings: dict[str, int] | None = None) -> dict[str, Any]:
    """One episode of PPGI on the plain model; ``settings`` None: PPGI's defaults."""
    clock = PlanClock()
    model = PlainRockSample(inst)
    env = np.random.default_rng([seed, 1])
    agent = np.random.default_rng([seed, 2])
    state = model.initial_particles(1, env)[0]
    belief = ExactBelief(model)
    graph: PolicyGraph | None = None
    ret, disc = 0.0, 1.0
    passes, shares = [], []
    kw = dict(settings or {})
    n = kw.get("n_particles", PPGI(model).n_particles)
    for t in range(max_steps):
        planner = PPGI(model, discount=DISCOUNT, seed=seed * 1000 + t, time_budget_s=budget,
                       iterations=10_000, **kw)
        particles = belief.particles(n, agent)  # the belief is the caller's: plan() alone is timed
        graph = clock.time(planner.plan, particles, warm_start=graph)
        assert graph.stats is not None
        passes.append(graph.stats.iterations)
        shares.append(graph.stats.pass_share)
        action = str(graph.action)
        state, obs, r, term = model.step(state, action, env)
        ret += disc * r
        disc *= DISCOUNT
        if term:
            break
        belief.update(action, str(obs))
        graph = graph.advance(obs, use_default=True)
    return {"return": ret, "steps": len(clock.wall), "plan_s": clock.wall, "plan_cpu_s": clock.cpu,
            "plan_gc_s": clock.gc_s, "passes": passes, "pass_share": shares}


def pomcp_plain_episode(inst: Instance, seed: int, budget: float, max_steps: int) -> dict[str, Any]:
    from ppgi_bench import POMCPAgent, Problem

    model = PlainRockSample(inst)
    prob = Problem(f"plain rocksample({inst.size},{len(inst.rocks)})", model, steps=max_steps,
                   discount=DISCOUNT, ppgi_horizon=5, ppgi_particles=500, pomcp_depth=30,
                   exploration_const=20.0)
    env = np.random.default_rng([seed, 1])
    state = model.initial_particles(1, env)[0]
    agent = POMCPAgent(prob, budget, 1000, seed)
    ret, disc = 0.0, 1.0
    plan_s = []
    for _ in range(max_steps):
        t0 = time.perf_counter()
        action = agent.act()
        plan_s.append(time.perf_counter() - t0)
        state, obs, r, term = model.step(state, action, env)
        ret += disc * r
        disc *= DISCOUNT
        if term:
            break
        agent.observe(action, obs)
    return {"return": ret, "steps": len(plan_s), "plan_s": plan_s, "belief_restarts": agent.deprived}


_COMPILED: dict[int, Any] = {}  # one compiled model per size: its value table is built once


def compiled_episode(size: int, seed: int, budget: float, max_steps: int) -> dict[str, Any]:
    from ppgi_bench import RS_SETTINGS

    from objcomp_replay.planning.problems import RockSampleConfig
    from objcomp_replay.planning.problems.rocksample_episode import LEAF_MODELS, run_episode

    inst = RS_7_8 if size == 7 else RS_11_11
    cfg = RockSampleConfig(size=inst.size, rocks=inst.rocks, start=inst.start)
    settings = RS_SETTINGS.with_ppgi(time_budget_s=budget, discount=DISCOUNT)
    if size not in _COMPILED:
        _COMPILED[size] = LEAF_MODELS[settings.leaf](cfg)
    r = run_episode(settings, seed, config=cfg, max_steps=max_steps, model=_COMPILED[size])
    return {"return": r.discounted_return, "steps": r.steps, "plan_s": r.plan_s, "passes": r.passes}


def summary(rows: list[dict[str, Any]], budget: float) -> dict[str, Any]:
    m, h = ci95([r["return"] for r in rows])
    plans = [s for r in rows for s in r["plan_s"]]
    out = {"episodes": len(rows), "mean_return": m, "ci95": h,
           "plan_s_mean": float(np.mean(plans)), "plan_s_max": float(np.max(plans)),
           "plans": len(plans), "plans_over_budget": int(sum(s > budget + SLACK_S for s in plans)),
           "over_budget_plan_s": sorted(float(s) for s in plans if s > budget + SLACK_S),
           "returns": [r["return"] for r in rows]}
    if rows and "plan_cpu_s" in rows[0]:
        cpu = [c for r in rows for c in r["plan_cpu_s"]]
        gcs = [g for r in rows for g in r["plan_gc_s"]]
        # every overrun with its three clocks: CPU past budget + slack is the solver's own overrun
        out["over_budget_clocks"] = [{"wall_s": w, "cpu_s": c, "gc_s": g, "waited_s": w - c}
                                     for w, c, g in zip(plans, cpu, gcs) if w > budget + SLACK_S]
        out["plans_cpu_over_budget"] = int(sum(c > budget + SLACK_S for c in cpu))
        out["plan_cpu_s_max"] = float(np.max(cpu))
        out["plan_gc_s_max"] = float(np.max(gcs))
        out["plan_waited_s_max"] = float(np.max(np.subtract(plans, cpu)))
    if rows and "passes" in rows[0]:
        out["passes_per_step"] = float(np.mean([p for r in rows for p in r["passes"]]))
    if rows and "pass_share" in rows[0]:
        out["pass_share_mean"] = float(np.mean([p for r in rows for p in r["pass_share"]]))
    if rows and "belief_restarts" in rows[0]:
        out["belief_restarts"] = int(sum(r["belief_restarts"] for r in rows))
    return out


def line(name: str, s: dict[str, Any]) -> str:
    extra = f", passes/step {s['passes_per_step']:.2f}" if "passes_per_step" in s else ""
    if "plans_cpu_over_budget" in s:
        extra += (f"; CPU over budget+{SLACK_S}s: {s['plans_cpu_over_budget']} (max {s['plan_cpu_s_max']:.3f} s), "
                  f"max gc {s['plan_gc_s_max']:.3f} s, max wait for a core {s['plan_waited_s_max']:.3f} s")
    return (f"  {name:34s} {s['mean_return']:7.2f} +- {s['ci95']:5.2f} (95 %, {s['episodes']} episodes); plan "
            f"{s['plan_s_mean']:.3f} s/step, max {s['plan_s_max']:.3f} s, over budget+{SLACK_S}s: "
            f"{s['plans_over_budget']}/{s['plans']}{extra}")


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    if args.first_seed < 1000:
        raise SystemExit("ppgi_generic_bench: evaluation seeds start at 1000 (below are training seeds)")
    out: dict[str, Any] = {"budget_s": args.budget, "episodes_requested": args.episodes,
                           "first_seed": args.first_seed,
                           "max_steps": args.max_steps, "ppgi_only": args.ppgi_only,
                           "note": "wall-clock budgets; plan_cpu_s is the planning thread's CPU time"}
    parts = [p for p in args.parts.split(",") if p]
    for part in parts:
        t_part = time.perf_counter()
        rows: dict[str, list[dict[str, Any]]] = {}
        for e in range(args.episodes):
            seed = args.first_seed + e
            if part.startswith("plain"):
                inst = RS_7_8 if part == "plain78" else RS_11_11
                a = ppgi_plain_episode(inst, seed, args.budget, args.max_steps)
                rows.setdefault("ppgi", []).append(a)
                versus = ""
                if not args.ppgi_only:
                    matched = max(args.budget, float(np.mean(a["plan_s"])))
                    b = pomcp_plain_episode(inst, seed, matched, args.max_steps)
                    rows.setdefault("pomcp", []).append(b)
                    versus = f"  pomcp {b['return']:6.2f} ({b['steps']} steps)"
                print(f"    {part} seed {seed}: ppgi {a['return']:6.2f} ({a['steps']} steps, "
                      f"{np.mean(a['passes']):.2f} passes/step, max plan {max(a['plan_s']):.3f} s){versus}",
                      flush=True)
            else:
                c = compiled_episode(7 if part == "compiled78" else 11, seed, args.budget, args.max_steps)
                rows.setdefault("ppgi_compiled_mdp_leaf", []).append(c)
                print(f"    {part} seed {seed}: ppgi {c['return']:6.2f} ({c['steps']} steps, "
                      f"{np.mean(c['passes']):.1f} passes/step, max plan {max(c['plan_s']):.3f} s)", flush=True)
            if time.perf_counter() - t_part > args.part_limit_s:
                print(f"    {part}: stopped after {e + 1} episodes (--part-limit-s {args.part_limit_s})")
                break
        res = {k: summary(v, args.budget) for k, v in rows.items()}
        if "ppgi" in res and "pomcp" in res:
            d = np.array(res["ppgi"]["returns"]) - np.array(res["pomcp"]["returns"])
            res["ppgi_minus_pomcp"] = dict(zip(("mean", "ci95"), ci95(d.tolist())))
            if d.size >= 2 and np.any(d != 0):
                # the confirmatory test of docs/ppgi-generic.md: H1 PPGI - POMCP > 0, paired
                res["ppgi_minus_pomcp"]["p_one_sided_t"] = float(st.ttest_1samp(d, 0.0, alternative="greater").pvalue)
                res["ppgi_minus_pomcp"]["p_one_sided_wilcoxon"] = float(st.wilcoxon(d, alternative="greater").pvalue)
        out[part] = res
        for k, v in res.items():
            if isinstance(v, dict) and "mean_return" in v:
                print(line(f"{part} {k}", v), flush=True)
        if "ppgi_minus_pomcp" in res:
            dd = res["ppgi_minus_pomcp"]
            tests = (f", one-sided p: t {dd['p_one_sided_t']:.3f}, Wilcoxon {dd['p_one_sided_wilcoxon']:.3f}"
                     if "p_one_sided_t" in dd else "")
            print(f"  {part} ppgi - pomcp (paired): {dd['mean']:+.2f} +- {dd['ci95']:.2f}{tests}", flush=True)
        RESULTS.mkdir(parents=True, exist_ok=True)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2))
    return out


def train(args: argparse.Namespace) -> dict[str, Any]:
    lo, hi = (int(v) for v in args.seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    if max(seeds) >= 1000:
        raise SystemExit("ppgi_generic_bench: seeds from 1000 on are the evaluation's")
    out: dict[str, Any] = {"seeds": seeds, "budget_s": args.budget, "settings": {}}
    for text in args.settings.split(";"):
        h, w, n, d = (int(v) for v in text.split(","))
        rows = [ppgi_plain_episode(RS_7_8, s, args.budget, args.max_steps,
                                   {"horizon": h, "width": w, "n_particles": n, "rollout_depth": d})
                for s in seeds]
        out["settings"][text] = summary(rows, args.budget)
        print(line(f"train {text}", out["settings"][text]), flush=True)
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "ppgi_generic_train.json").write_text(json.dumps(out, indent=2))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--budget", type=float, default=1.0, help="seconds per plan")
    ap.add_argument("--max-steps", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=1000,
                    help="first evaluation seed (episodes use first-seed + i; 2000- is the confirmatory set)")
    ap.add_argument("--parts", default="plain78,compiled78,plain1111,compiled1111")
    ap.add_argument("--part-limit-s", type=float, default=float("inf"),
                    help="stop a part after the episode that passes this many seconds")
    ap.add_argument("--out", default=str(RESULTS / "ppgi_generic_bench.json"), help="JSON written")
    ap.add_argument("--ppgi-only", action="store_true",
                    help="plain parts: PPGI alone (a budget check; no POMCP, no comparison)")
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--seeds", default="0-3")
    ap.add_argument("--settings", default="5,5,500,10;5,4,100,10")
    args = ap.parse_args(argv)
    PPGI(PlainRockSample(RS_7_8), horizon=2, width=2, n_particles=10, iterations=1).plan(
        PlainRockSample(RS_7_8).initial_particles(10, np.random.default_rng(0)))
    if args.train:
        train(args)
    else:
        evaluate(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
