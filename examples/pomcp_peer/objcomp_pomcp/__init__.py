"""POMCP (pomdp-py) as a peer of the paper's POMDP method, on the same manipulation POMDP.

The project's ``pomdp`` method plans with PPGI; this one plans with pomdp-py's POMCP on exactly
what PPGI plans on: the manipulation POMDP of the belief (no hidden objects, like ``pomdp``), the
same restricted action set, the same particles, horizon and discount, and the same stop rule
(stop unless a move's value beats stopping). Only the solver differs, and its time per decision
is PPGI's (``NUM_SIMULATIONS``; with ``PlannerConfig.time_budget_s`` set, the same clock budget).

Settings (chosen on training problems only, see README.md and ``objcomp_pomcp.tune``):
``EXPLORATION``, ``ROLLOUT`` and ``NUM_SIMULATIONS`` below; ``max_depth`` is PPGI's horizon
and the discount PPGI's (``PlannerConfig``), not tuned: the comparison is of solvers on one
planning problem, not of problems.
"""

from __future__ import annotations

import time
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from objcomp_pomcp.adapter import PomcpResult, PomcpSettings, RolloutRule, plan, uniform_rule
from objcomp_replay.methods import Choice, DecisionInputs
from objcomp_replay.methods.pomdp import STOP_TIE_TOLERANCE, sub_seed
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.particles import RestrictedActions, restricted_grasps
from objcomp_replay.planning.manipulation.pomdp_kernel import ATTR_BIT, LOC_MASK
from objcomp_replay.planning.manipulation.pomdp_model import LOC_TABLE, ManipulationPOMDP
from objcomp_replay.types import Action

# ---- the settings, chosen on training scenes only (README.md "Settings"): search-v1 scenes 0-5 in
# the search-model protocol, at most 8 moves, each candidate with PPGI's mean decision time as its
# clock budget (python -m objcomp_pomcp.tune; machine load 20-32 on 2 cores). Mean reward over
# the 6 scenes x world 0 (PPGI 3.17): uniform,1 2.50; grasps,1 2.33; colour,1 2.67; colour,0.3
# 2.50; colour,3 2.50. Second stage, world 1 (PPGI 2.50): colour,1 2.50; uniform,1 2.17. Both
# stages, 12 episodes: PPGI 2.83 +- 0.65, colour,1 2.58 +- 0.57 (- PPGI -0.25 +- 0.29), uniform,1
# 2.33 +- 0.63 (- PPGI -0.50 +- 0.51). Chosen: the highest mean, colour with c = 1; the
# differences are within the noise of 6-12 episodes (a small tuning by design).
EXPLORATION = 1.0
ROLLOUT = "colour"
# simulations colour,1 completed in PPGI's time, scaled by PPGI's time over its own (the plugin's
# per-decision overhead beyond the search), gave 2200: 2820 x 3.50 / 3.81 = 2588 (world 0) and
# 1895 x 4.30 / 4.65 = 1751 (world 1), mean 2170, rounded. Checked with the fixed count,
# episodes interleaved (tune --check-time, world 0): 2200 took 1.44 x PPGI's time per decision
# (4.16 s against 2.90 s); scaled by 1 / 1.44 to 1500, which took 1.04 x (1.90 s against 1.82 s)
# on the loaded machine of the tuning. The registered time check on the final code (an idle
# 2-core machine, docs/pomcp-peer.md) gave 1.29 x (0.596 s against 0.463 s per decision),
# outside [0.8, 1.25]: scaled by 1 / 1.288 to 1165, the one change the registration allows.
NUM_SIMULATIONS = 1165

_STREAM_PARTICLES = 1  # the same streams as the pomdp method: the same particles from one seed
_STREAM_SOLVER = 2


def colour_rule(model: ManipulationPOMDP) -> RolloutRule:
    """Rollout rule "colour": a grasp of a hypothesis still on the table in the simulated state
    (uniformly among them), into the red box if that state has it fully red, else the green box
    (clearing: off the table); stop when no offered grasp's hypothesis is on the table.

    It reads the simulated state, as rollouts in POMCP may (they run in sampled states, never in
    the world): an optimistic, informed default policy against the uninformed ``uniform``.
    """
    lo, H = model.o_code, model.H
    red_box = "red_box" if "red_box" in model.destinations else model.destinations[0]
    other = "green_box" if "green_box" in model.destinations else model.destinations[0]

    def rule(state: Hashable, actions: Sequence[Hashable], rng: np.random.Generator) -> int:
        codes = np.frombuffer(state, dtype=np.int16)[lo:lo + H].astype(np.int64)  # type: ignore[arg-type]
        on_table = ((codes & LOC_MASK) - 1) == LOC_TABLE
        red = (codes & ATTR_BIT) != 0
        picks = [i for i, a in enumerate(actions)
                 if isinstance(a, Action) and a.kind == "grasp" and on_table[a.target]
                 and a.destination == (red_box if red[a.target] else other)]
        if not picks:
            return next(i for i, a in enumerate(actions) if isinstance(a, Action) and a.kind == "stop")
        return picks[int(rng.integers(len(picks)))]

    return rule


def grasps_rule(state: Hashable, actions: Sequence[Hashable], rng: np.random.Generator) -> int:
    """Rollout rule "grasps": any offered grasp, uniformly; never stops (the horizon ends it)."""
    picks = [i for i, a in enumerate(actions) if isinstance(a, Action) and a.kind != "stop"]
    return picks[int(rng.integers(len(picks)))] if picks else 0


ROLLOUTS = ("uniform", "grasps", "colour")


def rollout_rule(name: str, model: ManipulationPOMDP) -> RolloutRule:
    if name == "uniform":
        return uniform_rule
    if name == "grasps":
        return grasps_rule
    if name == "colour":
        return colour_rule(model)
    raise ValueError(f"unknown rollout {name!r}; choose one of {', '.join(ROLLOUTS)}")


def stop_or_best(result: PomcpResult) -> Action:
    """The plan's action, unless its value does not beat stopping (the pomdp method's rule)."""
    best = result.action
    stop = result.values.get(Action.stop(), 0.0)
    stop = 0.0 if np.isnan(stop) else stop
    value = result.values.get(best, float("nan"))
    return best if isinstance(best, Action) and value > stop + STOP_TIE_TOLERANCE else Action.stop()  # type: ignore[return-value]


class Pomcp:
    """The POMCP method (see the module docstring). ``exploration``, ``rollout`` and
    ``num_sims`` default to the chosen settings; other values are for the tuning run only."""

    name = "pomcp"
    hallucinates = False
    colour = (110, 110, 200)
    # between Maximum utility (1) and POMDP (2): the one-sided tests of the report then state
    # the pre-registered hypothesis "PPGI's POMDP earns more than POMCP" (docs/pomcp-peer.md)
    # and that planning beats the greedy methods
    order = 1.5

    def __init__(self, exploration: float = EXPLORATION, rollout: str = ROLLOUT,
                 num_sims: int = NUM_SIMULATIONS, planning_time: float | None = None,
                 name: str = "pomcp") -> None:
        if rollout not in ROLLOUTS:
            raise ValueError(f"unknown rollout {rollout!r}; choose one of {', '.join(ROLLOUTS)}")
        self.exploration, self.rollout, self.name = exploration, rollout, name
        self.num_sims, self.planning_time = num_sims, planning_time
        self.last: PomcpResult | None = None  # the last plan (the tuning run reads its work)

    def simulations(self, config: PlannerConfig) -> int | None:
        """Simulations of a plan under ``config``; None: plan on the clock (the config's
        ``time_budget_s``, as PPGI does, or this object's ``planning_time``)."""
        if self.planning_time is not None or config.time_budget_s is not None:
            return None
        return self.num_sims

    def _plan(self, model: ManipulationPOMDP, planning: Any, particles: list[bytes],
              config: PlannerConfig, seed: int, sims: int | None) -> PomcpResult:
        """POMCP on ``planning`` (the model or its restricted view) with PPGI's horizon and
        discount; ``sims`` simulations, or None: on the clock."""
        if sims is not None:
            settings = PomcpSettings(config.horizon, config.discount, self.exploration, num_sims=sims)
        else:
            seconds = self.planning_time if self.planning_time is not None else config.time_budget_s
            settings = PomcpSettings(config.horizon, config.discount, self.exploration,
                                     planning_time=float(seconds))  # type: ignore[arg-type]
        self.last = plan(planning, particles, settings, rollout_rule(self.rollout, model), seed)
        return self.last

    def decide(self, inputs: DecisionInputs) -> Choice:
        config, table, info, timings = inputs.config, inputs.table, inputs.info, inputs.timings
        t = time.perf_counter()
        restricted = restrict_action_set(inputs.success, table.hyp_prob, config.max_grasps)
        timings["action_set"] = time.perf_counter() - t
        info.update({"action_set": list(restricted.grasps), "action_set_value": restricted.value,
                     "action_set_full_value": restricted.full_value,
                     "action_set_ratio": restricted.ratio})
        if not restricted.grasps:
            return Choice([Action.stop()], np.zeros(1), 0)
        model = ManipulationPOMDP(table, inputs.task, restricted.grasps, config)
        rng = np.random.default_rng(sub_seed(inputs.seed, _STREAM_PARTICLES))
        particles = model.initial_particles(config.n_particles, rng)
        # a replay of a budgeted decision re-runs the simulations it recorded, without a clock
        sims = (inputs.solver_replay.iterations if inputs.solver_replay is not None
                else self.simulations(config))
        t = time.perf_counter()
        result = self._plan(model, model, particles, config, sub_seed(inputs.seed, _STREAM_SOLVER), sims)
        timings["solver"] = time.perf_counter() - t
        candidates = list(model.actions())
        values = np.array([result.values.get(a, float("nan")) for a in candidates])
        action = stop_or_best(result)
        info.update({"solver": "pomcp (pomdp-py)", "iterations": result.simulations,
                     "simulations": result.simulations, "particle_steps": result.model_steps,
                     "solver_action": getattr(result.action, "label", str(result.action)),
                     "exploration": self.exploration, "rollout": self.rollout,
                     "visits": [result.visits.get(a, 0) for a in candidates]})
        return Choice(candidates, values, candidates.index(action))

    def choose(self, model: ManipulationPOMDP, particles: list[bytes], config: PlannerConfig,
               rng: np.random.Generator, seed: int) -> Action:
        keep = restricted_grasps(model, particles, config)
        result = self._plan(model, RestrictedActions(model, keep), particles, config, seed,
                            self.simulations(config))
        return stop_or_best(result)


METHOD = Pomcp()
