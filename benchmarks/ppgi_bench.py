"""PPGI: the vectorised solver against its previous implementation and against pomdp-py's POMCP.

Four parts, each measured in this run:

1. **Pass speed.** Seconds per improvement pass of the previous implementation (the solver and
   RockSample of git revision ``PREVIOUS_REVISION``, read from this checkout's history with
   ``git show`` into a temporary package, see ``previous_solver``) and of the current one on the
   same model, settings and particles:
   RockSample(7, 8), Tiger and a manipulation POMDP of a synthetic pile. Per pass = (plan with k
   passes - plan with 0 passes) / k, CPU time of this process (the machine is shared). Beside
   it the model's own steps of those passes, replayed alone on the recorded inputs and random
   states: the old pass time over that is the speed-up a solver costing nothing would reach with
   today's models.
2. **RockSample(7, 8) at 1 s per step** (the standard layout, discount 0.95, exact belief outside
   the solver, warm starts, ``--episodes`` episodes): mean discounted return and plan time per step;
   pomdp-py's POMCP on the same episodes (same true rocks, same environment noise) with the
   planning time PPGI actually used per step (its rollouts follow the fully observable policy
   when PPGI's leaf values are the fully observable values, so both know the same).
3. **Tiger** closed loop, PPGI and POMCP at matched planning time, against the exact optimum.
4. **Manipulation:** one pomdp decision at today's default PlannerConfig, previous vs current
   solver, on the scenes of ``planning_bench.py``: solver CPU and wall seconds (median of three
   runs each), and the CPU seconds of the plan's model steps alone (replayed as in part 1).

    .venv/bin/python benchmarks/ppgi_bench.py [--episodes N] [--budget S] [--quick]

Prints tables and writes benchmarks/results/ppgi_bench.json. Wall-clock figures on a shared
machine: read them as rough; CPU seconds are given where they matter.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import dataclasses
import importlib
import io
import json
import math
import random
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

import numpy as np

from objcomp_replay.planning.manipulation import PlannerConfig
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.problems import RockSample, RockSampleMDPLeaf, Tiger
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.problems.rocksample_episode import (
    ROCKSAMPLE_7_8,
    RockSampleSettings,
)
from objcomp_replay.planning.problems.rocksample_episode import (
    run_episode as rocksample_episode,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from planning_bench import scenes as manipulation_scenes

RESULTS = Path(__file__).resolve().parent / "results" / "ppgi_bench.json"

# The last commit before the vectorised passes (the parent of ad29020): its one-module solver
# (objcomp_replay/planning/ppgi.py) and list-based RockSample step are "the previous solver".
PREVIOUS_REVISION = "62295ede91de830eeab188661af8fa4e85be16c3"
PREVIOUS_FILES = {"errors.py": "objcomp_replay/errors.py",
                  "ppgi.py": "objcomp_replay/planning/ppgi.py",
                  "rocksample.py": "objcomp_replay/planning/problems/rocksample.py"}


@dataclass(frozen=True)
class PreviousSolver:
    """The modules of ``PREVIOUS_REVISION`` the benchmark runs: the solver and RockSample."""

    ppgi: ModuleType
    rocksample: ModuleType

    def rocksample_model(self, config: Any) -> Any:
        """The previous RockSample on the same layout (its config has the same fields)."""
        rs = self.rocksample
        return rs.RockSample(rs.RockSampleConfig(**{f.name: getattr(config, f.name)
                                                    for f in dataclasses.fields(config)}))


def _fail(message: str) -> NoReturn:
    """One line on stderr and exit 2, the project's answer to an input it cannot use."""
    print(f"ppgi_bench: {message}", file=sys.stderr)
    raise SystemExit(2)


def previous_solver() -> PreviousSolver:
    """The previous PPGI solver and RockSample, exactly as committed at ``PREVIOUS_REVISION``.

    The files are read with ``git show`` into a temporary package; the only edit is their import
    of the package's errors module, pointed at the copy beside them, so nothing of the live package
    runs (checked: no other import of it is left). Exits with one line when this is not a git
    checkout holding that revision (a release archive, a shallow clone).
    """
    root = Path(__file__).resolve().parents[1]
    tmp = Path(tempfile.mkdtemp(prefix="ppgi_previous_"))
    atexit.register(shutil.rmtree, tmp, True)  # imported modules stay loaded; the files can go
    pkg = tmp / "_ppgi_previous"
    pkg.mkdir()
    for name, path in PREVIOUS_FILES.items():
        try:
            text = subprocess.run(["git", "-C", str(root), "show", f"{PREVIOUS_REVISION}:{path}"],
                                  check=True, capture_output=True, text=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = (getattr(exc, "stderr", None) or str(exc)).strip().splitlines()
            _fail(f"the previous solver is read from git revision {PREVIOUS_REVISION[:7]} ({path}), "
                  f"which needs a git checkout with that history: "
                  f"{detail[0] if detail else type(exc).__name__}")
        text = text.replace("from objcomp_replay.errors import", "from _ppgi_previous.errors import")
        if any(line.lstrip().startswith(("import objcomp_replay", "from objcomp_replay"))
               for line in text.splitlines()):
            _fail(f"{path} at {PREVIOUS_REVISION[:7]} imports more of the package than its errors "
                  "module; the loader does not handle that")
        (pkg / name).write_text(text)
    (pkg / "__init__.py").write_text('"""The PPGI solver of one earlier git revision."""\n')
    sys.path.insert(0, str(tmp))
    try:
        return PreviousSolver(importlib.import_module("_ppgi_previous.ppgi"),
                              importlib.import_module("_ppgi_previous.rocksample"))
    finally:
        sys.path.remove(str(tmp))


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
    # POMCP's rollout action for a (not terminal) model state; None: uniformly random actions
    rollout_action: Callable[[Any], Any] | None = None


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

        def transition(self, state: _State, action: _Action) -> _State:
            if state.done:
                nxt, obs, rew = state, _Obs("terminal"), 0.0
            else:
                s2, o, r, t = self.model.step(state.value, action.value, self.rng)
                nxt, obs, rew = _State(s2, bool(t)), _Obs(o), float(r)
            self.last = (state, action, nxt, obs, rew)
            return nxt

    class _T(pomdp_py.TransitionModel):
        def __init__(self, joint: _Joint) -> None:
            self.joint = joint

        def sample(self, state, action):
            return self.joint.transition(state, action)

    class _O(pomdp_py.ObservationModel):
        def __init__(self, joint: _Joint) -> None:
            self.joint = joint

        def sample(self, next_state, action):
            last = self.joint.last
            if last is None or last[2] is not next_state:
                raise RuntimeError("observation sampled without its transition")
            return last[3]

    class _R(pomdp_py.RewardModel):
        def __init__(self, joint: _Joint) -> None:
            self.joint = joint

        def sample(self, state, action, next_state):
            last = self.joint.last
            if last is None or last[2] is not next_state:
                raise RuntimeError("reward sampled without its transition")
            return last[4]

    class _Policy(pomdp_py.RolloutPolicy):
        def __init__(self, actions: list, rollout_action: Callable[[Any], Any] | None = None) -> None:
            self.actions = actions
            self.rollout_action = rollout_action

        def sample(self, state):
            return random.choice(self.actions)

        def rollout(self, state, history=None):
            if self.rollout_action is None or state.done:
                return random.choice(self.actions)
            return _Action(self.rollout_action(state.value))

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
        self.policy = _Policy(self.actions, problem.rollout_action)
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
def run_closed_loop(problem: Problem, agent_cls: type, budget_s: float, n_particles: int, seed: int
                    ) -> tuple[EpisodeResult, int]:
    """One closed-loop episode; the true state and the environment stream depend only on ``seed``
    (the same convention as ``rocksample_episode.run_episode``: environment stream [seed, 1])."""
    env_rng = np.random.default_rng([seed, 1])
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


def summarise(results: list[EpisodeResult], deprived: int = 0) -> dict[str, float]:
    r = np.array([e.discounted_return for e in results])
    plan = sum(e.planning_s for e in results)
    dec = sum(e.decisions for e in results)
    return {"mean_return": float(r.mean()), "se_return": float(r.std(ddof=1) / math.sqrt(len(r))) if len(r) > 1 else 0.0,
            "episodes": len(r), "mean_steps": float(np.mean([e.steps for e in results])),
            "planning_s_per_decision": plan / max(dec, 1), "belief_restarts": deprived,
            "returns": r.tolist()}


def _line(name: str, who: str, s: dict) -> str:
    return (f"  {name:16s} {who:7s} return {s['mean_return']:8.3f} +- {s['se_return']:6.3f}"
            f"  steps {s['mean_steps']:5.1f}  plan {1000 * s['planning_s_per_decision']:7.1f} ms/step")


# --------------------------------------------------------------------------- 1. pass speed
def _cpu_plan(planner_cls: type, model: Any, particles: list, kw: dict, iterations: int) -> float:
    planner = planner_cls(model, iterations=iterations, **kw)
    c = time.process_time()
    planner.plan(particles)
    return time.process_time() - c


class _RecordedSteps:
    """The model as the solver sees it, keeping a copy of every step call (inputs and the
    generator's state before it) so that the model's own share of a plan can be timed alone.
    ``step_array`` is only used when the model has the rest of the array protocol, as for the
    model itself (the simulator looks for ``states_array`` and ``observation`` too)."""

    def __init__(self, model: Any) -> None:
        self._model = model
        self.calls: list[tuple[str, Any, Any, dict]] = []

    def __getattr__(self, name: str) -> Any:  # everything but the steps is the model's own
        return getattr(self._model, name)

    def step_array(self, S: np.ndarray, actions: np.ndarray, rng: np.random.Generator) -> Any:
        self.calls.append(("step_array", np.array(S), np.array(actions), rng.bit_generator.state))
        return self._model.step_array(S, actions, rng)

    def step_batch(self, states: list, action: Any, rng: np.random.Generator) -> Any:
        self.calls.append(("step_batch", list(states), action, rng.bit_generator.state))
        return self._model.step_batch(states, action, rng)


def _model_cpu(model: Any, parts: list, kw: dict, iterations: int) -> float:
    """CPU seconds of the model's own step calls in one plan, replayed alone on the same inputs
    and random states: what the plan would cost with a solver that cost nothing."""
    rec = _RecordedSteps(model)
    PPGI(rec, iterations=iterations, **kw).plan(parts)
    rngs = []
    for _, _, _, state in rec.calls:
        rng = np.random.default_rng()
        rng.bit_generator.state = state
        rngs.append(rng)
    c = time.process_time()
    for (method, x, a, _), rng in zip(rec.calls, rngs):
        getattr(model, method)(x, a, rng)
    return time.process_time() - c


def pass_speed(quick: bool, previous: PreviousSolver) -> dict[str, Any]:
    OldPPGI = previous.ppgi.PPGI
    rs = RockSample(ROCKSAMPLE_7_8)
    tiger = Tiger()
    seed, pc, belief = next(manipulation_scenes(1))
    cfg = PlannerConfig()
    table = build_hypothesis_table(pc, belief, [], cfg)
    grasps = restrict_action_set(table.root_success(), table.hyp_prob, cfg.max_grasps).grasps
    manip = ManipulationPOMDP(table, "search", grasps, cfg)
    old_rs = previous.rocksample_model(ROCKSAMPLE_7_8)
    rs10 = {"horizon": 10, "width": 4, "n_particles": 200, "discount": 0.95}
    rs20 = {"horizon": 20, "width": 4, "n_particles": 300, "discount": 0.95}
    # (name, previous model, current model, settings, passes timed previous / current); "as run"
    # rows give each solver the model code of its time (previous: list step_batch in numpy),
    # "same model" rows give both the current model
    cases = [
        ("rocksample(7,8) h10 w4 p200 as run", old_rs, rs, rs10, 1, 5),
        ("rocksample(7,8) h20 w4 p300 as run", old_rs, rs, rs20, 1, 3),
        ("rocksample(7,8) h10 w4 p200 same model", rs, rs, rs10, 1, 5),
        ("tiger h4 w4 p300", tiger, tiger, {"horizon": 4, "width": 4, "n_particles": 300, "discount": 0.95}, 3, 20),
        ("manipulation default", manip, manip, {"horizon": cfg.horizon, "width": cfg.width,
                                                "n_particles": cfg.n_particles, "discount": cfg.discount}, 2, 6),
    ]
    if quick:
        cases = cases[:1] + cases[3:4]
    out = {}
    print("1. seconds (CPU) per improvement pass, previous vs vectorised solver, same model and settings")
    for name, old_model, model, kw, k_old, k_new in cases:
        parts = model.initial_particles(kw["n_particles"], np.random.default_rng(0))
        kw = kw | {"seed": 1}
        PPGI(model, iterations=1, **kw).plan(parts)  # compile kernels before timing
        OldPPGI(old_model, iterations=1, **kw).plan(parts)
        old = (_cpu_plan(OldPPGI, old_model, parts, kw, k_old)
               - _cpu_plan(OldPPGI, old_model, parts, kw, 0)) / k_old
        new = (_cpu_plan(PPGI, model, parts, kw, k_new) - _cpu_plan(PPGI, model, parts, kw, 0)) / k_new
        floor = (_model_cpu(model, parts, kw, k_new) - _model_cpu(model, parts, kw, 0)) / k_new
        out[name] = {"old_s_per_pass": old, "new_s_per_pass": new, "speedup": old / max(new, 1e-9),
                     "model_s_per_pass": floor, "speedup_bound": old / max(floor, 1e-9)}
        print(f"  {name:40s} previous {old:8.3f} s  vectorised {new:8.4f} s  x{old / max(new, 1e-9):6.1f}"
              f"   model steps alone {floor:8.4f} s: bound x{old / max(floor, 1e-9):6.1f}", flush=True)
    return out


# --------------------------------------------------------------------------- 2. RockSample(7,8)
def rocksample_78(episodes: int, budget: float, settings: RockSampleSettings) -> dict[str, Any]:
    ppgi = settings.ppgi
    print(f"2. RockSample(7,8), {episodes} episodes, {budget:.2f} s budget per step, PPGI horizon "
          f"{ppgi.horizon} width {ppgi.width} particles {ppgi.n_particles}, leaf {settings.leaf}, warm starts")
    rs = RockSample(ROCKSAMPLE_7_8)
    PPGI(rs, horizon=2, width=2, n_particles=10, iterations=1).plan([rs.encode(0, 3, 0)])  # compile
    eps = []
    plan_times: list[float] = []
    for e in range(episodes):
        r = rocksample_episode(settings, seed=1000 + e)
        eps.append(EpisodeResult(r.discounted_return, r.steps, sum(r.plan_s), len(r.plan_s)))
        plan_times.extend(r.plan_s)
        print(f"    episode {e:2d}: return {r.discounted_return:7.2f} in {r.steps:3d} steps, plan mean "
              f"{np.mean(r.plan_s):.3f} s max {np.max(r.plan_s):.3f} s, passes per step "
              f"{np.mean(r.passes):.1f}", flush=True)
    res: dict[str, Any] = {"ppgi": summarise(eps) | {"plan_s_max": float(np.max(plan_times)),
                                                     "plan_s_p95": float(np.quantile(plan_times, 0.95))},
                           "settings": dataclasses.asdict(settings)}
    print(_line("rocksample(7,8)", "ppgi", res["ppgi"]) + f"  max {res['ppgi']['plan_s_max']:.3f} s", flush=True)
    if pomdp_py is not None:
        matched = max(budget, res["ppgi"]["planning_s_per_decision"])
        # POMCP gets the knowledge PPGI's leaf values carry: with the fully observable values,
        # rollouts follow the fully observable policy (the published POMCP used domain rollouts too)
        rollout = None
        if settings.leaf == "mdp":
            mdp = RockSampleMDPLeaf(ROCKSAMPLE_7_8)
            rollout = partial(mdp.greedy_action, discount=ppgi.discount)
        prob = Problem("rocksample(7,8)", rs, steps=100, discount=ppgi.discount, ppgi_horizon=ppgi.horizon,
                       ppgi_particles=ppgi.n_particles, pomcp_depth=30, exploration_const=20.0,
                       rollout_action=rollout)
        pe, dep = [], 0
        for e in range(episodes):
            ep, d = run_closed_loop(prob, POMCPAgent, matched, 1000, seed=1000 + e)
            pe.append(ep)
            dep += d
        res["pomcp"] = summarise(pe, dep)
        print(_line("rocksample(7,8)", "pomcp", res["pomcp"]) + f"  belief restarts {dep}", flush=True)
        res["ppgi_minus_pomcp"] = res["ppgi"]["mean_return"] - res["pomcp"]["mean_return"]
    return res


# --------------------------------------------------------------------------- 3. Tiger
def tiger(episodes: int, budget: float) -> dict[str, Any]:
    print(f"3. Tiger, {episodes} episodes of 10 steps, {budget:.2f} s per step")
    prob = Problem("tiger", Tiger(), steps=10, discount=0.95, ppgi_horizon=4, ppgi_particles=300,
                   pomcp_depth=10, exploration_const=110.0)
    agents: list[type] = [PPGIAgent] + ([POMCPAgent] if pomdp_py is not None else []) + [RandomAgent]
    res: dict[str, Any] = {}
    for agent_cls in agents:
        b = budget if agent_cls is not POMCPAgent else max(budget, res["ppgi"]["planning_s_per_decision"])
        eps, dep = [], 0
        for e in range(episodes):
            ep, d = run_closed_loop(prob, agent_cls, b, 400, seed=1000 + e)
            eps.append(ep)
            dep += d
        res[agent_cls.name] = summarise(eps, dep)
        print(_line("tiger", agent_cls.name, res[agent_cls.name]), flush=True)
    res["exact_optimum"] = tiger_optimum(prob.steps, prob.discount, prob.model)
    print(f"  tiger            exact optimum of the 10-step episode: {res['exact_optimum']:.3f}")
    return res


# --------------------------------------------------------------------------- 4. manipulation
def manipulation(n_scenes: int, previous: PreviousSolver) -> dict[str, Any]:
    OldPPGI = previous.ppgi.PPGI
    cfg = PlannerConfig()
    print(f"4. manipulation pomdp decision at the default settings (horizon {cfg.horizon}, width "
          f"{cfg.width}, particles {cfg.n_particles}, iterations {cfg.iterations}), solver CPU seconds")
    rows = []
    for seed, pc, belief in manipulation_scenes(n_scenes):
        table = build_hypothesis_table(pc, belief, [], cfg)
        grasps = restrict_action_set(table.root_success(), table.hyp_prob, cfg.max_grasps).grasps
        for task in ("clearing", "search"):
            model = ManipulationPOMDP(table, task, grasps, cfg)
            parts = model.initial_particles(cfg.n_particles, np.random.default_rng(seed))
            kw = {"horizon": cfg.horizon, "width": cfg.width, "n_particles": cfg.n_particles,
                  "discount": cfg.discount, "seed": seed}
            PPGI(model, iterations=1, **kw).plan(parts)  # compile kernels before timing
            old = _cpu_plan(OldPPGI, model, parts, kw, cfg.iterations)
            cpu, wall = [], []
            for _ in range(3):  # the median of three: wall time on a shared machine is noisy
                t = time.perf_counter()
                cpu.append(_cpu_plan(PPGI, model, parts, kw, cfg.iterations))
                wall.append(time.perf_counter() - t)
            new, new_wall = float(np.median(cpu)), float(np.median(wall))
            floor = _model_cpu(model, parts, kw, cfg.iterations)
            rows.append({"scene": seed, "task": task, "old_cpu_s": old, "new_cpu_s": new, "new_wall_s": new_wall,
                         "model_cpu_s": floor})
            print(f"  scene {seed} {task:8s} previous {old:6.3f} s  vectorised {new:6.3f} s CPU, "
                  f"{new_wall:6.3f} s wall  x{old / max(new, 1e-9):5.1f}   model steps alone {floor:6.3f} s",
                  flush=True)
    new = [r["new_cpu_s"] for r in rows]
    wall = [r["new_wall_s"] for r in rows]
    floor = [r["model_cpu_s"] for r in rows]
    return {"rows": rows, "new_cpu_s_median": float(np.median(new)), "new_cpu_s_max": float(np.max(new)),
            "new_wall_s_median": float(np.median(wall)), "new_wall_s_max": float(np.max(wall)),
            "model_cpu_s_median": float(np.median(floor))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20, help="RockSample(7,8) episodes")
    ap.add_argument("--budget", type=float, default=1.0, help="RockSample(7,8) seconds per step")
    ap.add_argument("--tiger-episodes", type=int, default=20)
    ap.add_argument("--tiger-budget", type=float, default=0.1)
    ap.add_argument("--scenes", type=int, default=2, help="manipulation scenes")
    ap.add_argument("--skip", default="", help="comma list of parts to skip: pass,rocksample,tiger,manipulation")
    ap.add_argument("--quick", action="store_true", help="a smoke run: 2 episodes, short budgets")
    args = ap.parse_args(argv)
    if args.quick:
        args.episodes, args.budget, args.tiger_episodes, args.tiger_budget, args.scenes = 2, 0.2, 4, 0.05, 1
    skip = set(filter(None, args.skip.split(",")))
    if pomdp_py is None:
        print(f"NOTE: {POMDP_PY_ERROR}; POMCP is left out")
    out: dict[str, Any] = {"pomdp_py": None if pomdp_py is None else getattr(pomdp_py, "__version__", "installed"),
                           "pomdp_py_error": POMDP_PY_ERROR}
    previous = previous_solver() if {"pass", "manipulation"} - skip else None
    if previous is not None:
        out["previous_solver_revision"] = PREVIOUS_REVISION
    if previous is not None and "pass" not in skip:
        out["pass_speed"] = pass_speed(args.quick, previous)
    if "rocksample" not in skip:
        out["rocksample_7_8"] = rocksample_78(args.episodes, args.budget,
                                              RS_SETTINGS.with_ppgi(time_budget_s=args.budget))
    if "tiger" not in skip:
        out["tiger"] = tiger(args.tiger_episodes, args.tiger_budget)
    if previous is not None and "manipulation" not in skip:
        out["manipulation"] = manipulation(args.scenes, previous)
    print("summary (targets of issue 14):")
    if "pass_speed" in out:
        for k, v in out["pass_speed"].items():
            print(f"  pass speed-up {k}: x{v['speedup']:.1f} (target >= 20; x{v['speedup_bound']:.1f} "
                  "if the solver cost nothing beyond the model's steps)")
    if "rocksample_7_8" in out:
        r = out["rocksample_7_8"]
        print(f"  RockSample(7,8) PPGI mean return {r['ppgi']['mean_return']:.2f} (target >= 20), mean plan "
              f"{r['ppgi']['planning_s_per_decision']:.3f} s/step (target <= 1.1)"
              + (f"; POMCP {r['pomcp']['mean_return']:.2f}" if "pomcp" in r else ""))
    if "tiger" in out and "pomcp" in out["tiger"]:
        t = out["tiger"]
        print(f"  Tiger PPGI {t['ppgi']['mean_return']:.2f} vs POMCP {t['pomcp']['mean_return']:.2f} "
              f"(optimum {t['exact_optimum']:.2f})")
    if "manipulation" in out:
        m = out["manipulation"]
        print(f"  manipulation decision: wall median {m['new_wall_s_median']:.3f} s, max "
              f"{m['new_wall_s_max']:.3f} s (target <= 0.25); solver CPU "
              f"median {m['new_cpu_s_median']:.3f} s, max {m['new_cpu_s_max']:.3f} s; the model's steps "
              f"alone median {m['model_cpu_s_median']:.3f} s")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2, default=float))
    print(f"wrote {RESULTS.relative_to(Path(__file__).resolve().parents[1])}")
    return 0


# PPGI settings of the RockSample(7,8) evaluation, chosen on training seeds 0-19 with 25 passes
# per step (benchmarks/rocksample_sweep.py; evaluated on seeds 1000+): with the fully observable
# leaf value, horizon 5 width 10 300 particles 21.35 and horizon 4 width 6 100 particles 20.96
# mean return, against 16.71 for horizon 10 width 6 100 particles without a leaf; longer
# horizons did worse with the leaf (horizon 20: -3.9 +- 0.7 against 10, paired, seeds 0-9).
# Until stop 3 the evaluation ran horizon 20, width 6, 100 particles, no leaf (chosen on seeds
# 0-2): 14.91 and 15.26.
# Passes per step are bounded by the 1 s budget (``--budget``), not by ``iterations``.
RS_SETTINGS = RockSampleSettings(PPGISettings(horizon=5, width=10, n_particles=300, iterations=10_000,
                                              discount=0.95, time_budget_s=1.0), leaf="mdp")


if __name__ == "__main__":
    sys.exit(main())
