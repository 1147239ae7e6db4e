"""PPGI against pomdp-py's POMCP (and a random policy) in closed loop on Tiger and RockSample.

Both planners act on the same simulated episodes (same true initial states, same environment random
streams). PPGI runs first with ``--budget`` seconds per decision; its first pass always runs, so it
may use more. POMCP then gets the wall time PPGI actually used per decision (never less than the
budget): the figure that matters is the mean discounted return each reaches for equal planning
time, i.e. value per second of planning. PPGI re-plans
every step from a rejection particle filter, warm-started from the graph advanced along the real
observation; POMCP keeps its search tree and updates its particle belief the usual way.

    .venv/bin/python benchmarks/ppgi_bench.py [--episodes N] [--budget S] [--quick]

Prints a table and writes benchmarks/results/ppgi_bench.json. Timings are wall clock on a shared
machine: read them as rough.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.problems import RockSample, Tiger

RESULTS = Path(__file__).resolve().parent / "results" / "ppgi_bench.json"

try:  # optional comparison partner; the benchmark still runs PPGI and random without it
    import pomdp_py
except ImportError as exc:  # pragma: no cover - depends on the environment
    pomdp_py = None
    POMDP_PY_ERROR = f"pomdp-py not importable ({exc}); install it with pip into the venv"
else:
    POMDP_PY_ERROR = None


@dataclass(frozen=True)
class Problem:
    """A benchmark problem: the model, its episode length, discount and per-planner settings."""

    name: str
    model: Any
    steps: int
    discount: float
    ppgi_horizon: int
    ppgi_particles: int  # particles PPGI plans with (resampled from the belief's --particles)
    pomcp_depth: int
    exploration_const: float


@dataclass
class EpisodeResult:
    discounted_return: float
    steps: int
    planning_s: float
    decisions: int


def tiger_optimum(steps: int, discount: float, model: Tiger) -> float:
    """Exact optimal expected discounted return of ``steps`` Tiger decisions from the uniform belief.

    The reference the closed-loop returns are read against (a DP over beliefs; no planner is exact
    in closed loop with particles, but none can beat this in expectation).
    """
    c = model.config
    memo: dict[tuple[float, int], float] = {}

    def value(b: float, h: int) -> float:
        if h == 0:
            return 0.0
        key = (round(b, 12), h)
        if key not in memo:
            p_l = b * c.listen_accuracy + (1 - b) * (1 - c.listen_accuracy)
            listen = c.listen_reward + discount * (
                p_l * value(b * c.listen_accuracy / p_l, h - 1)
                + (1 - p_l) * value(b * (1 - c.listen_accuracy) / (1 - p_l), h - 1))
            reset = discount * value(0.5, h - 1)
            open_l = b * c.wrong_door_reward + (1 - b) * c.right_door_reward + reset
            open_r = (1 - b) * c.wrong_door_reward + b * c.right_door_reward + reset
            memo[key] = max(listen, open_l, open_r)
        return memo[key]

    return value(0.5, steps)


# --------------------------------------------------------------------------- belief update
def particle_filter(model: Any, particles: list, action: Any, observation: Any, n: int,
                    rng: np.random.Generator, prior: Callable[[int], list]) -> tuple[list, bool]:
    """Rejection filter: step particles with the real action, keep those that saw the real observation.

    Repeats the pass (up to 20 times) until ``n`` particles agree; when none ever does, the belief
    restarts from the prior (returned flag True) -- counted, since it signals particle deprivation.
    """
    kept: list = []
    for _ in range(20):
        ns, obs, _, term = model.step_batch(particles, action, rng)
        kept.extend(s for s, o, t in zip(ns, obs, term) if o == observation and not t)
        if len(kept) >= n:
            break
    if not kept:
        return prior(n), True
    idx = rng.integers(len(kept), size=n)
    return [kept[i] for i in idx], False


# --------------------------------------------------------------------------- agents
class PPGIAgent:
    """Online PPGI: plan, act on the root action, advance along the real observation, warm-start."""

    name = "ppgi"

    def __init__(self, problem: Problem, budget_s: float, n_particles: int, seed: int) -> None:
        self.p = problem
        self.n = n_particles
        self.budget = budget_s
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.particles = problem.model.initial_particles(n_particles, self.rng)
        self.graph: PolicyGraph | None = None
        self.deprived = 0
        self.step_index = 0

    def act(self) -> Any:
        planner = PPGI(self.p.model, horizon=self.p.ppgi_horizon, width=5, n_particles=self.p.ppgi_particles,
                       iterations=10_000, discount=self.p.discount, seed=self.seed * 1000 + self.step_index,
                       time_budget_s=self.budget)
        self.graph = planner.plan(self.particles, warm_start=self.graph)
        return self.graph.action

    def observe(self, action: Any, observation: Any) -> None:
        self.step_index += 1
        self.particles, restarted = particle_filter(
            self.p.model, self.particles, action, observation, self.n, self.rng,
            lambda k: self.p.model.initial_particles(k, self.rng))
        self.deprived += restarted
        self.graph = self.graph.advance(observation) if self.graph is not None else None


class RandomAgent:
    name = "random"

    def __init__(self, problem: Problem, budget_s: float, n_particles: int, seed: int) -> None:
        self.actions = problem.model.actions()
        self.rng = np.random.default_rng(seed)
        self.deprived = 0

    def act(self) -> Any:
        return self.actions[int(self.rng.integers(len(self.actions)))]

    def observe(self, action: Any, observation: Any) -> None:
        pass


if pomdp_py is not None:
    class _State(pomdp_py.State):
        """A generic model's state inside pomdp-py; ``done`` marks the absorbing state after a terminal step."""

        def __init__(self, value: Any, done: bool = False) -> None:
            self.value, self.done = value, done

        def __hash__(self) -> int:
            return hash((self.value, self.done))

        def __eq__(self, other: object) -> bool:
            return isinstance(other, _State) and (self.value, self.done) == (other.value, other.done)

    class _Action(pomdp_py.Action):
        def __init__(self, value: Any) -> None:
            self.value = value

        def __hash__(self) -> int:
            return hash(self.value)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, _Action) and self.value == other.value

        def __repr__(self) -> str:
            return f"A({self.value})"

    class _Obs(pomdp_py.Observation):
        def __init__(self, value: Any) -> None:
            self.value = value

        def __hash__(self) -> int:
            return hash(self.value)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, _Obs) and self.value == other.value

    class _Joint:
        """One generative step shared by pomdp-py's three model objects.

        pomdp-py samples T, then O from the new state, then R from (s, a, s'); a generic model
        samples all three at once, so the transition call runs ``model.step`` and the two later
        calls read its outcome (they always come right after, on the same objects).
        """

        def __init__(self, model: Any, seed: int) -> None:
            self.model = model
            self.rng = np.random.default_rng(seed)
            self.last: tuple[Any, Any, Any, Any, float] | None = None

        def transition(self, state: "_State", action: "_Action") -> "_State":
            if state.done:
                nxt, obs, rew = state, _Obs("terminal"), 0.0
            else:
                s2, o, r, t = self.model.step(state.value, action.value, self.rng)
                nxt, obs, rew = _State(s2, bool(t)), _Obs(o), float(r)
            self.last = (state, action, nxt, obs, rew)
            return nxt

    class _T(pomdp_py.TransitionModel):
        def __init__(self, joint: "_Joint") -> None:
            self.joint = joint

        def sample(self, state, action):
            return self.joint.transition(state, action)

    class _O(pomdp_py.ObservationModel):
        def __init__(self, joint: "_Joint") -> None:
            self.joint = joint

        def sample(self, next_state, action):
            last = self.joint.last
            if last is None or last[2] is not next_state:
                raise RuntimeError("observation sampled without its transition")
            return last[3]

    class _R(pomdp_py.RewardModel):
        def __init__(self, joint: "_Joint") -> None:
            self.joint = joint

        def sample(self, state, action, next_state):
            last = self.joint.last
            if last is None or last[2] is not next_state:
                raise RuntimeError("reward sampled without its transition")
            return last[4]

    class _Policy(pomdp_py.RolloutPolicy):
        def __init__(self, actions: list) -> None:
            self.actions = actions

        def sample(self, state):
            return random.choice(self.actions)

        def rollout(self, state, history=None):
            return random.choice(self.actions)

        def get_all_actions(self, state=None, history=None):
            return self.actions


class POMCPAgent:
    """pomdp-py's POMCP on the same generic model, through a joint-sample adapter."""

    name = "pomcp"

    def __init__(self, problem: Problem, budget_s: float, n_particles: int, seed: int) -> None:
        random.seed(seed)
        self.p = problem
        self.rng = np.random.default_rng(seed)
        self.n = n_particles
        joint = _Joint(problem.model, seed + 1)
        self.actions = [_Action(a) for a in problem.model.actions()]
        self.policy = _Policy(self.actions)
        init = pomdp_py.Particles([_State(s) for s in problem.model.initial_particles(n_particles, self.rng)])
        self.agent = pomdp_py.Agent(init, self.policy, _T(joint), _O(joint), _R(joint))
        self.planner = pomdp_py.POMCP(max_depth=problem.pomcp_depth, planning_time=budget_s,
                                      discount_factor=problem.discount,
                                      exploration_const=problem.exploration_const,
                                      rollout_policy=self.policy, show_progress=False)
        self.deprived = 0

    def act(self) -> Any:
        return self.planner.plan(self.agent).value

    def observe(self, action: Any, observation: Any) -> None:
        a, o = _Action(action), _Obs(observation)
        self.agent.update_history(a, o)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # pomdp-py prints every reinvigoration
                self.planner.update(self.agent, a, o)
            ok = len(self.agent.cur_belief) > 0
        except Exception:  # pomdp-py raises on an observation its tree never sampled
            ok = False
        if not ok:
            old = [s.value for s in self.agent.cur_belief.particles if not s.done] \
                if hasattr(self.agent.cur_belief, "particles") else []
            old = old or self.p.model.initial_particles(self.n, self.rng)
            parts, restarted = particle_filter(self.p.model, old, action, observation, self.n, self.rng,
                                               lambda k: self.p.model.initial_particles(k, self.rng))
            self.deprived += 1
            self.agent.set_belief(pomdp_py.Particles([_State(s) for s in parts]), prior=True)
            self.agent.tree = None


# --------------------------------------------------------------------------- episodes
def run_episode(problem: Problem, agent_cls: type, budget_s: float, n_particles: int, seed: int
                ) -> tuple[EpisodeResult, int]:
    """One closed-loop episode; the true state and the environment stream depend only on ``seed``."""
    env_rng = np.random.default_rng([seed, 7])
    state = problem.model.initial_particles(1, env_rng)[0]
    agent = agent_cls(problem, budget_s, n_particles, seed)
    total, disc, planning, decisions, t = 0.0, 1.0, 0.0, 0, 0
    for t in range(problem.steps):
        t0 = time.perf_counter()
        action = agent.act()
        planning += time.perf_counter() - t0
        decisions += 1
        state, obs, reward, terminal = problem.model.step(state, action, env_rng)
        total += disc * reward
        disc *= problem.discount
        if terminal:
            break
        agent.observe(action, obs)
    return EpisodeResult(total, t + 1, planning, decisions), agent.deprived


def summarise(results: list[EpisodeResult], deprived: int) -> dict[str, float]:
    r = np.array([e.discounted_return for e in results])
    plan = sum(e.planning_s for e in results)
    dec = sum(e.decisions for e in results)
    return {"mean_return": float(r.mean()), "se_return": float(r.std(ddof=1) / math.sqrt(len(r))) if len(r) > 1 else 0.0,
            "episodes": len(r), "mean_steps": float(np.mean([e.steps for e in results])),
            "planning_s_per_decision": plan / max(dec, 1), "belief_restarts": deprived}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--budget", type=float, default=0.1, help="planning seconds per decision")
    ap.add_argument("--particles", type=int, default=400)
    ap.add_argument("--quick", action="store_true", help="4 episodes, 0.05 s: a smoke run")
    args = ap.parse_args(argv)
    if args.quick:
        args.episodes, args.budget = 4, 0.05
    problems = [
        Problem("tiger", Tiger(), steps=10, discount=0.95, ppgi_horizon=4, ppgi_particles=300,
                pomcp_depth=10, exploration_const=110.0),
        Problem("rocksample(4,4)", RockSample(), steps=30, discount=0.95, ppgi_horizon=6, ppgi_particles=100,
                pomcp_depth=20, exploration_const=20.0),
    ]
    agents: list[type] = [PPGIAgent, RandomAgent]
    if pomdp_py is not None:
        agents.insert(1, POMCPAgent)

    else:
        print(f"NOTE: {POMDP_PY_ERROR}; comparing against the random policy only")
    out: dict[str, Any] = {"budget_s_per_decision": args.budget, "episodes": args.episodes,
                           "particles": args.particles, "pomdp_py": None if pomdp_py is None else
                           getattr(pomdp_py, "__version__", "installed"),
                           "pomdp_py_error": POMDP_PY_ERROR, "problems": {}}
    print(f"closed-loop episodes: {args.episodes} per planner, {args.budget:.3f} s planning per decision, "
          f"{args.particles} belief particles, discount 0.95")
    for prob in problems:
        res: dict[str, Any] = {}
        budget = args.budget
        for agent_cls in agents:
            eps, dep = [], 0
            if agent_cls is POMCPAgent:  # equal time: what PPGI really used per decision
                budget = max(args.budget, res["ppgi"]["planning_s_per_decision"])
            for e in range(args.episodes):
                ep, d = run_episode(prob, agent_cls, budget, args.particles, seed=1000 + e)
                eps.append(ep)
                dep += d
            res[agent_cls.name] = summarise(eps, dep)
            s = res[agent_cls.name]
            print(f"  {prob.name:16s} {agent_cls.name:7s} return {s['mean_return']:8.3f} +- {s['se_return']:6.3f}"
                  f"  steps {s['mean_steps']:5.1f}  plan {1000 * s['planning_s_per_decision']:6.1f} ms/decision"
                  f"  belief restarts {s['belief_restarts']}", flush=True)
        if "pomcp" in res:
            a, b = res["ppgi"], res["pomcp"]
            diff = a["mean_return"] - b["mean_return"]
            se = math.hypot(a["se_return"], b["se_return"])
            time_ratio = a["planning_s_per_decision"] / max(b["planning_s_per_decision"], 1e-9)
            res["ppgi_minus_pomcp_return"] = diff
            res["ppgi_minus_pomcp_se"] = se
            res["ppgi_over_pomcp_time"] = time_ratio
            print(f"  {prob.name:16s} PPGI - POMCP return at matched planning time: {diff:+.3f} +- {se:.3f} "
                  f"(PPGI/POMCP time per decision {time_ratio:.2f}x; PPGI/random return gap "
                  f"{a['mean_return'] - res['random']['mean_return']:+.1f})")
        if prob.name == "tiger":
            res["exact_optimum"] = tiger_optimum(prob.steps, prob.discount, prob.model)
            print(f"  {prob.name:16s} exact optimum of the {prob.steps}-step episode: {res['exact_optimum']:.3f}")
        out["problems"][prob.name] = res
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"wrote {RESULTS.relative_to(Path(__file__).resolve().parents[1])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
