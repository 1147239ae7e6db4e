"""The methods in closed loop against the manipulation POMDP itself ("simulated dynamics").

The paper's simulated object-search experiment runs the methods on recorded scenes with simulated
dynamics and observation probabilities. This is that experiment at the planning level: per
synthetic pile (planning.synthetic.pile, belief from the real MCMC), a true world state is drawn
from the belief, each method acts on a particle belief that is filtered by the observations the
world returns (rejection filtering, resampled to a fixed size), and the episode's reward is summed
over at most six moves. The world is the planner's own model, which favours the model-based
method by construction (as in the paper's simulation); hidden objects are left out (hallucination
would need new hypotheses to appear in the world, which one decision's tables cannot hold).

Greedy methods on particles: max-utility takes the action with the highest mean immediate reward
over the particles; best-segmentation restricts the particles to the most frequent composition
and (search) to grasps of hypotheses observed red, put into the red box. POMDP: PPGI over the
particles with the restricted action set. Every method meets the same worlds (same seeds).
Printed: mean reward per method with a 95% bootstrap CI, and the paired difference to
best-segmentation (the baseline, measured in the same run) with its 95% bootstrap CI.

    .venv/bin/python benchmarks/planning_model_eval.py [--scenes N] [--trials T]
    .venv/bin/python benchmarks/planning_model_eval.py --curve "4,4,300,12" --warm both
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from objcomp_replay.belief import estimate_belief
from objcomp_replay.planning.manipulation import HistorySuccessModel, PlannerConfig
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.manipulation.particles import RestrictedActions
from objcomp_replay.planning.manipulation.synthetic import make_percept, pile
from objcomp_replay.types import Action

OUT = Path(__file__).resolve().parent / "results" / "planning_model_eval.json"
METHODS = ("best-segmentation", "max-utility", "pomdp")
MAX_MOVES = 6


def _mean_rewards(model, particles, actions, rng) -> np.ndarray:
    return np.array([float(model.step_batch(particles, a, rng)[2].mean()) for a in actions])


def choose(method: str, model: ManipulationPOMDP, restricted: RestrictedActions, particles: list,
           config: PlannerConfig, rng: np.random.Generator, seed: int,
           warm: PolicyGraph | None = None) -> tuple[Action, PolicyGraph | None]:
    """The method's action and, for pomdp, its plan (``warm``: the last plan advanced along the
    executed action and the world's observation, the new plan's warm start)."""
    grasps = [a for a in model.actions() if a.kind == "grasp"]
    if method == "pomdp":
        # the restricted action set of the belief now (the loop re-decides every step, as the
        # episode runner does): hypotheses weighted by the share of particles holding them on
        # the table
        codes = np.stack([model.describe(s)["loc"] for s in particles])
        on_table = (codes == 0).mean(axis=0)
        keep = restrict_action_set(model.table.root_success(), on_table, config.max_grasps).grasps
        restricted = RestrictedActions(model, keep)
        planner = PPGI(restricted, horizon=config.horizon, width=config.width,
                       n_particles=config.n_particles, iterations=config.iterations,
                       discount=config.discount, seed=seed)
        graph = planner.plan(particles, warm_start=warm)
        values = graph.action_values
        best = graph.action
        if values.get(best, 0.0) > values.get(Action.stop(), 0.0) + 1e-9:
            return best, graph
        return Action.stop(), None
    if method == "max-utility":
        v = _mean_rewards(model, particles, grasps, rng)
    else:
        comps = np.array([model.state_array(s)[0] for s in particles])
        top = np.bincount(comps).argmax()
        mine = [s for s, c in zip(particles, comps) if c == top]
        if model.task == "search":
            red = model.table.p_red > model.config.attributes().observed_red_threshold
            grasps = [a for a in grasps if a.destination == "red_box" and red[a.target]]
            # observed red is taken as red: the value is the chance the grasp moves something
            v = np.array([np.mean([model.decode_observation(o)[0] >= 0
                                   for o in model.step_batch(mine, a, rng)[1]]) for a in grasps])
        else:
            v = _mean_rewards(model, mine, grasps, rng)
    if not grasps or v.max() <= 1e-9:
        return Action.stop(), None
    return grasps[int(np.argmax(v))], None


def episode(model: ManipulationPOMDP, restricted: RestrictedActions, method: str, config: PlannerConfig,
            seed: int, warm_start: bool = False) -> tuple[float, int]:
    """One closed-loop episode; with ``warm_start`` every plan of the pomdp method starts from the
    previous one advanced along what happened (``PolicyGraph.advance``, default edge for an
    observation the plan never sampled) instead of from a random graph."""
    # separate streams for the world and the agent: every method meets the same world and the
    # same world randomness (common random numbers), whatever its own sampling consumes
    world = np.random.default_rng([seed, 1])
    rng = np.random.default_rng([seed, 2])
    n = config.n_particles
    truth = model.initial_particles(1, world)[0]
    particles = model.initial_particles(n, rng)
    total, moves = 0.0, 0
    graph: PolicyGraph | None = None
    for t in range(MAX_MOVES):
        a, graph = choose(method, model, restricted, particles, config, rng, seed * 100 + t,
                          warm=graph if warm_start else None)
        if a.kind == "stop":
            break
        truth, obs, r, _ = model.step(truth, a, world)
        if graph is not None:
            graph = graph.advance(obs, use_default=True)
        total += r
        moves += 1
        ns, obs_p, _, _ = model.step_batch(particles, a, rng)
        keep = [s for s, o in zip(ns, obs_p) if o == obs]
        if not keep:  # the belief lost the world: carry on with the predicted particles
            keep = ns
        particles = [keep[i] for i in rng.integers(len(keep), size=n)]
    return total, moves


def bootstrap_ci(x: np.ndarray, rng: np.random.Generator, n: int = 2000) -> tuple[float, float]:
    means = rng.choice(x, size=(n, x.size), replace=True).mean(axis=1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def scene_models(scene: int, task: str, config: PlannerConfig) -> tuple[ManipulationPOMDP, RestrictedActions]:
    """The model of synthetic pile ``scene`` (belief from the real MCMC) and its restricted view."""
    nx, ny = [(4, 2), (3, 3)][scene % 2]
    boxes, pair = pile(nx, ny, seed=100 + scene)
    pc = make_percept(boxes, pair_prob=pair)
    belief = estimate_belief(pc, [], success_model=HistorySuccessModel(), seed=scene)
    table = build_hypothesis_table(pc, belief, [], config)
    success = table.root_success()
    graspable = [k for k in range(table.n_hypotheses) if success[k].max() > 0]
    model = ManipulationPOMDP(table, task, graspable, config)
    grasps = restrict_action_set(success, table.hyp_prob, config.max_grasps).grasps
    return model, RestrictedActions(model, grasps)


def value_time_curve(settings: list[tuple[int, int, int, int]], n_scenes: int, trials: int,
                     warm_modes: tuple[bool, ...] = (False,)) -> dict:
    """Mean reward and CPU seconds per decision of the pomdp method for each (horizon, width,
    particles, iterations) and each warm-start mode, on the same synthetic piles and worlds
    (training-safe scenes: no evaluation suite is read)."""
    out = {}
    for (h, w, p, it), warm in itertools.product(settings, warm_modes):
        config = PlannerConfig(horizon=h, width=w, n_particles=p, iterations=it)
        rewards, cpu, decisions = [], 0.0, 0
        for task in ("clearing", "search"):
            for scene in range(n_scenes):
                model, restricted = scene_models(scene, task, config)
                for trial in range(trials):
                    c = time.process_time()
                    r, moves = episode(model, restricted, "pomdp", config, seed=1000 * scene + trial,
                                       warm_start=warm)
                    cpu += time.process_time() - c
                    decisions += moves + (moves < MAX_MOVES)  # every move and the final stop
                    rewards.append(r)
        x = np.array(rewards)
        key = f"h{h} w{w} p{p} i{it}" + (" warm" if warm else "")
        out[key] = {"mean_reward": float(x.mean()), "se": float(x.std(ddof=1) / np.sqrt(x.size)),
                    "cpu_s_per_decision": cpu / max(decisions, 1), "episodes": int(x.size),
                    "warm_start": warm, "rewards": x.tolist()}
        print(f"  {key:22s} mean reward {x.mean():6.3f} +- {out[key]['se']:.3f}  "
              f"{out[key]['cpu_s_per_decision']:6.3f} s CPU per decision", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--trials", type=int, default=8, help="true worlds per scene and task")
    ap.add_argument("--discount", type=float, default=PlannerConfig().discount)
    ap.add_argument("--curve", default="", help="value-versus-time curve of the pomdp method instead: "
                    "semicolon-separated horizon,width,particles,iterations settings")
    ap.add_argument("--warm", choices=("off", "on", "both"), default="off",
                    help="curve: plan each step from a random graph (off), from the previous plan "
                    "advanced along what happened (on), or both on the same worlds")
    args = ap.parse_args()
    if args.curve:
        settings = [tuple(int(v) for v in item.split(",")) for item in args.curve.split(";") if item]
        print(f"pomdp method, {args.scenes} synthetic piles x {args.trials} worlds x 2 tasks, "
              f"at most {MAX_MOVES} moves")
        modes = {"off": (False,), "on": (True,), "both": (False, True)}[args.warm]
        curve = value_time_curve(settings, args.scenes, args.trials, modes)
        if args.warm == "both":
            for key in [k for k in curve if not k.endswith(" warm")]:
                d = np.array(curve[key + " warm"]["rewards"]) - np.array(curve[key]["rewards"])
                lo, hi = bootstrap_ci(d, np.random.default_rng(0))
                curve[key]["warm_minus_cold"] = {"mean": float(d.mean()), "ci95": [lo, hi]}
                print(f"  {key:22s} warm - cold {d.mean():+6.3f}  95% CI [{lo:+.3f}, {hi:+.3f}] (paired)")
        path = OUT.with_name("planning_model_curve.json")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(curve, indent=2))
        return
    config = PlannerConfig(horizon=3, width=3, n_particles=200, iterations=6, discount=args.discount)
    results: dict = {}
    t0 = time.perf_counter()
    for task in ("clearing", "search"):
        rewards = {m: [] for m in METHODS}
        for scene in range(args.scenes):
            model, restricted = scene_models(scene, task, config)
            for trial in range(args.trials):
                for m in METHODS:
                    r, _ = episode(model, restricted, m, config, seed=1000 * scene + trial)
                    rewards[m].append(r)
        rng = np.random.default_rng(0)
        base = np.array(rewards["best-segmentation"])
        print(f"{task}: {args.scenes} scenes x {args.trials} worlds, at most {MAX_MOVES} moves, "
              f"discount {config.discount}")
        results[task] = {}
        for m in METHODS:
            x = np.array(rewards[m])
            lo, hi = bootstrap_ci(x, rng)
            d = x - base
            dlo, dhi = bootstrap_ci(d, rng)
            results[task][m] = {"mean": float(x.mean()), "ci95": [lo, hi],
                                "diff_to_best_segmentation": float(d.mean()),
                                "diff_ci95": [dlo, dhi], "rewards": x.tolist()}
            print(f"  {m:18s} mean reward {x.mean():6.2f}  95% CI [{lo:5.2f}, {hi:5.2f}]  "
                  f"vs best-segmentation {d.mean():+5.2f} [{dlo:+5.2f}, {dhi:+5.2f}]")
    print(f"({time.perf_counter() - t0:.0f} s)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"config": config.__dict__, "results": results}, indent=2))


if __name__ == "__main__":
    main()
