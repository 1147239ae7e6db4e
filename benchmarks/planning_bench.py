"""Decision time per method at paper-like sizes, and what the vectorised POMDP step buys.

Scenes: synthetic piles of touching box patches (planning.synthetic.pile) with random pair
priors; beliefs from the real belief stage (MCMC + hallucination), so the hypothesis and
composition counts are what the sampler produces (34-46 hypotheses, 130-280 compositions). Figures per method:
median decision time over scenes and tasks, wall clock and CPU time of this process (the machine
is shared, so CPU time is the figure for "one core"); for the POMDP methods also particle steps per second
and the restricted action set's ratio to the full set. Baseline measured in the same run: the same
PPGI plan with the model's per-state ``step`` only (no ``step_batch``), on one scene.

Also, in the pybullet simulator: the top-down PCA grasp computed on each visible body's true
points (ground-truth mask, rendered depth) and executed by the floating gripper, split by what the
planner's feasibility test (opening, blocked finger paths) predicted -- a check on the geometry
that does not depend on perception or belief.

    .venv/bin/python benchmarks/planning_bench.py [--scenes N] [--quick] [--no-sim]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from objcomp_replay.belief import estimate_belief
from objcomp_replay.methods import decide
from objcomp_replay.planning.manipulation import HistorySuccessModel, PlannerConfig
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.ppgi import PPGI
from objcomp_replay.planning.manipulation.synthetic import make_percept, pile
from objcomp_replay.evaluation.grasp_trials import planner_grasp_trials
from objcomp_replay.methods import builtin_names
from objcomp_replay.types import TASKS, Workspace

METHODS = tuple(builtin_names())  # the paper's four

OUT = Path(__file__).resolve().parent / "results" / "planning_bench.json"


class _PerStateOnly:
    """The same model with only actions() and step(): the solver then calls step per particle."""

    def __init__(self, model: ManipulationPOMDP) -> None:
        self._m = model

    def actions(self):
        return self._m.actions()

    def step(self, state, action, rng):
        return self._m.step(state, action, rng)


def scenes(n: int):
    for seed in range(n):
        nx, ny = [(4, 2), (3, 3)][seed % 2]  # 8-9 patches: 34-46 hypotheses from the sampler
        boxes, pair = pile(nx, ny, seed=seed)
        pc = make_percept(boxes, pair_prob=pair)
        belief = estimate_belief(pc, [], success_model=HistorySuccessModel(), hallucinate=True,
                                 workspace=Workspace(), seed=seed)
        yield seed, pc, belief


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--quick", action="store_true", help="one scene, one task")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator grasp check")
    args = ap.parse_args()
    config = PlannerConfig()
    n_scenes = 1 if args.quick else args.scenes
    tasks = ("search",) if args.quick else TASKS
    rows = []
    for seed, pc, belief in scenes(n_scenes):
        for task in tasks:
            for method in METHODS:
                t, c = time.perf_counter(), time.process_time()
                d = decide(method, belief, pc, [], task, config=config, seed=seed)
                rows.append({"scene": seed, "task": task, "method": method,
                             "seconds": time.perf_counter() - t,
                             "cpu_seconds": time.process_time() - c,
                             "n_hypotheses": len(belief.hypotheses),
                             "n_compositions": int(len(belief.weights)),
                             "n_candidates": len(d.candidates), "action": d.action.label,
                             "value": float(d.value), "timings": d.timings,
                             "particle_steps": d.info.get("particle_steps", 0),
                             "action_set_ratio": d.info.get("action_set_ratio")})
    summary = {}
    print(f"planner: horizon {config.horizon}, width {config.width}, particles "
          f"{config.n_particles}, iterations {config.iterations}, max grasps {config.max_grasps}")
    hyps = sorted({r["n_hypotheses"] for r in rows})
    print(f"scenes: {n_scenes}, hypotheses per scene: {hyps}")
    for method in METHODS:
        sel = [r for r in rows if r["method"] == method]
        med = statistics.median(r["seconds"] for r in sel)
        cpu = statistics.median(r["cpu_seconds"] for r in sel)
        entry = {"median_s": med, "max_s": max(r["seconds"] for r in sel), "median_cpu_s": cpu,
                 "max_cpu_s": max(r["cpu_seconds"] for r in sel)}
        line = (f"{method:20s} wall median {med:5.2f} s max {entry['max_s']:5.2f} s | cpu median "
                f"{cpu:5.2f} s max {entry['max_cpu_s']:5.2f} s")
        if any(r["particle_steps"] for r in sel):  # a planning method (its solver reports steps)
            steps = sum(r["particle_steps"] for r in sel)
            solver = sum(r["timings"].get("solver", 0.0) for r in sel)
            ratios = [r["action_set_ratio"] for r in sel]
            entry.update({"particle_steps_per_s": steps / solver if solver else 0.0,
                          "action_set_ratio_min": min(ratios),
                          "action_set_ratio_mean": float(np.mean(ratios)),
                          "under_2s_cpu": sum(r["cpu_seconds"] < 2.0 for r in sel) / len(sel)})
            line += (f"  {entry['particle_steps_per_s'] / 1e3:6.0f}k steps/s  action-set ratio "
                     f"mean {entry['action_set_ratio_mean']:.3f} min {entry['action_set_ratio_min']:.3f}"
                     f"  under 2 s cpu: {entry['under_2s_cpu']:.0%}")
        summary[method] = entry
        print(line)

    # baseline in the same run: PPGI with per-state step vs step_batch, one scene, same seed
    seed, pc, belief = next(scenes(1))
    table = build_hypothesis_table(pc, belief, [], config)
    grasps = restrict_action_set(table.root_success(), table.hyp_prob, config.max_grasps).grasps
    model = ManipulationPOMDP(table, "search", grasps, config)
    particles = model.initial_particles(config.n_particles, np.random.default_rng(0))
    timing = {}
    for name, m in (("step_batch", model), ("per_state_step", _PerStateOnly(model))):
        planner = PPGI(m, horizon=config.horizon, width=config.width,
                       n_particles=config.n_particles, iterations=3, discount=config.discount,
                       seed=1)
        t = time.perf_counter()
        g = planner.plan(particles)
        timing[name] = {"seconds": time.perf_counter() - t, "value": float(g.value),
                        "action": g.action.label}
    speedup = timing["per_state_step"]["seconds"] / timing["step_batch"]["seconds"]
    same = timing["per_state_step"]["action"] == timing["step_batch"]["action"]
    print(f"PPGI (3 iterations) per-state step {timing['per_state_step']['seconds']:.2f} s vs "
          f"step_batch {timing['step_batch']['seconds']:.2f} s: x{speedup:.1f} "
          f"(root actions equal: {same}; the two draw different random streams)")
    sim = None
    if not args.no_sim:
        sim = planner_grasp_trials(1 if args.quick else 2, config)
        f, i = sim["feasible"], sim["infeasible"]
        fmt = lambda e: "n/a" if e["lift_rate"] is None else f"{e['lift_rate']:.0%}"  # noqa: E731
        print(f"simulator, PCA grasp on each visible body (clearing-v1): lifted {fmt(f)} of "
              f"{f['n']} predicted feasible, {fmt(i)} of {i['n']} predicted infeasible")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"config": config.__dict__, "summary": summary, "rows": rows,
                               "baseline": timing, "step_batch_speedup": speedup,
                               "sim_grasps": sim}, indent=2, default=float))
    print(f"wrote {OUT.relative_to(Path.cwd()) if OUT.is_relative_to(Path.cwd()) else OUT.name}")


if __name__ == "__main__":
    main()
