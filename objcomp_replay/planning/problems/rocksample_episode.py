"""Closed-loop RockSample episodes with PPGI planning online, the exact belief kept outside the solver.

RockSample's belief is exact and small: the rover's position is known and rocks are independent a
priori, a check informs only its own rock and sampling makes the rock bad, so the belief is one
probability per rock (Bayes on every check). Each step, PPGI plans on particles drawn from that
belief, warm-started from the previous graph advanced along the real observation; the episode
ends when the rover exits east or after ``max_steps``. This is how online solvers are compared on
RockSample(7, 8) (POMCP 20.71, SARSOP ~21.4, DESPOT ~21 at 1 s per step).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.problems.rocksample import (
    MOVES,
    RockSample,
    RockSampleConfig,
    RockSampleExitLeaf,
    RockSampleMDPLeaf,
)

# The standard RockSample(7, 8) instance (Smith & Simmons 2004; the layout POMCP and DESPOT use).
ROCKSAMPLE_7_8 = RockSampleConfig(size=7, rocks=((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4),
                                                 (5, 5), (1, 6)), start=(0, 3))


LEAF_MODELS: dict[str, type[RockSample]] = {"none": RockSample, "rollout": RockSample,
                                            "exit": RockSampleExitLeaf, "mdp": RockSampleMDPLeaf}


# RockSample's discount in the literature the episodes are compared with (POMCP, DESPOT, SARSOP).
STANDARD_DISCOUNT = 0.95


@dataclass(frozen=True)
class RockSampleSettings:
    """How an online RockSample episode plans: PPGI's own settings, held whole in ``ppgi`` (its
    discount is the episode's too; ``time_budget_s`` is per step, None: fixed iterations), and
    the two choices only this loop makes. No PPGI default is restated here."""

    ppgi: PPGISettings = field(default_factory=lambda: PPGISettings(discount=STANDARD_DISCOUNT))
    warm_start: bool = True
    # What a plan counts beyond its horizon: nothing ("none"), the solver's generic random
    # rollouts ("rollout", PPGI's rollout_depth), driving east ("exit", RockSampleExitLeaf) or the
    # fully observable value ("mdp", RockSampleMDPLeaf). Measured on
    # training seeds 0-9, 25 passes per step (benchmarks/rocksample_sweep.py): horizon 10 none
    # 14.61, exit 15.81; horizon 5 exit 13.21, mdp 17.11; the evaluation's choice is in
    # benchmarks/ppgi_bench.py (RS_SETTINGS).
    leaf: str = "none"

    def solver(self) -> PPGISettings:
        """The settings the planner is built from: ``ppgi``, without the generic estimate past the
        horizon when the leaf is "none" (nothing is counted there)."""
        return replace(self.ppgi, rollout_depth=0) if self.leaf == "none" else self.ppgi

    def with_ppgi(self, **changes: Any) -> RockSampleSettings:
        """These settings with some PPGI settings changed (e.g. ``time_budget_s``)."""
        return replace(self, ppgi=replace(self.ppgi, **changes))


@dataclass
class EpisodeResult:
    discounted_return: float
    steps: int
    plan_s: list[float] = field(default_factory=list)  # wall time of every plan() call
    passes: list[int] = field(default_factory=list)  # improvement passes completed per step
    actions: list[str] = field(default_factory=list)


class RockBelief:
    """The exact RockSample belief: the rover's cell and P(rock i is good) for every rock."""

    def __init__(self, model: RockSample) -> None:
        self.model = model
        self.x, self.y = model.config.start
        self.p_good = np.full(model.n_rocks, 0.5)

    def particles(self, n: int, rng: np.random.Generator) -> list[int]:
        """``n`` states drawn from the belief (rocks independently good with their probability)."""
        good = rng.random((n, self.model.n_rocks)) < self.p_good[None, :]
        masks = (good * (1 << np.arange(self.model.n_rocks))).sum(axis=1)
        return [self.model.encode(self.x, self.y, int(m)) for m in masks]

    def update(self, action: str, observation: str) -> None:
        """Bayes' rule for the executed action and the observation it returned."""
        m = self.model
        if action in MOVES:
            dx, dy = MOVES[action]
            self.x = min(max(self.x + dx, 0), m.config.size - 1)
            self.y = min(max(self.y + dy, 0), m.config.size - 1)
        elif action == "sample":
            rock = m.rock_at(self.x, self.y)
            if rock is not None:
                self.p_good[rock] = 0.0  # sampled: bad from now on, whatever it was
        else:
            rock = m.action_index(action) - len(MOVES) - 1
            eta = m.check_accuracy(self.x, self.y, rock)
            p = self.p_good[rock]
            like_good, like_bad = (eta, 1 - eta) if observation == "good" else (1 - eta, eta)
            z = p * like_good + (1 - p) * like_bad
            self.p_good[rock] = p * like_good / z if z > 0 else p


def run_episode(settings: RockSampleSettings, seed: int, *, config: RockSampleConfig = ROCKSAMPLE_7_8,
                max_steps: int = 100, model: RockSample | None = None) -> EpisodeResult:
    """One episode: the true rocks and all noise depend on ``seed`` only (plans on the budget also
    depend on the clock). The return is discounted by ``settings.ppgi.discount``, the discount the
    plans use. ``model``: one built before (its leaf tables kept across episodes); it must be of
    the class ``settings.leaf`` names and have ``config``."""
    if settings.leaf not in LEAF_MODELS:
        raise InputError(f"leaf must be one of {sorted(LEAF_MODELS)}, got {settings.leaf!r}")
    if model is None:
        model = LEAF_MODELS[settings.leaf](config)
    elif type(model) is not LEAF_MODELS[settings.leaf] or model.config != config:
        raise InputError(f"model must be a {LEAF_MODELS[settings.leaf].__name__} of the episode's config")
    solver = settings.solver()
    discount = solver.discount
    if isinstance(model, RockSampleMDPLeaf):
        model.mdp_values(discount)  # the leaf's table: model set-up, not a plan's time
    env = np.random.default_rng([seed, 1])
    agent = np.random.default_rng([seed, 2])
    state = model.initial_particles(1, env)[0]
    belief = RockBelief(model)
    graph: PolicyGraph | None = None
    res = EpisodeResult(0.0, 0)
    disc = 1.0
    for t in range(max_steps):
        planner = PPGI.from_settings(model, solver, seed=seed * 1000 + t)
        particles = belief.particles(solver.n_particles, agent)  # plan_s times plan() alone
        t0 = time.perf_counter()
        graph = planner.plan(particles, warm_start=graph if settings.warm_start else None)
        res.plan_s.append(time.perf_counter() - t0)
        res.passes.append(graph.stats.iterations if graph.stats is not None else 0)
        action = str(graph.action)
        res.actions.append(action)
        state, obs, reward, terminal = model.step(state, action, env)
        res.discounted_return += disc * reward
        disc *= discount
        res.steps = t + 1
        if terminal:
            break
        belief.update(action, str(obs))
        graph = graph.advance(obs, use_default=True)
    return res
