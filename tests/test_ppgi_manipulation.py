"""PPGI on the manipulation POMDP: the array path plans exactly as the list path, and a decision
made on a time budget is reproduced bit for bit by re-running its recorded pass count."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_planning_pomdp import pile
from test_ppgi_solver import StepOnly

from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.methods import SolverReplay, decide
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.ppgi import PPGI


class BatchOnly(StepOnly):
    """The model without the array protocol: the solver then uses step_batch lists."""

    def step_batch(self, states, action, rng):
        return self._inner.step_batch(states, action, rng)


def signature(graph):
    return [[(n.action, tuple(sorted(n.edges.items())), n.default, n.value) for n in layer]
            for layer in graph.layers]


@pytest.mark.parametrize("task,hallucinate", [("clearing", False), ("search", True)])
def test_array_path_plans_exactly_as_the_list_path(task, hallucinate):
    pc, belief = pile()
    table = build_hypothesis_table(pc, belief)
    kw = dict(hidden_prob=belief.hidden_prob, hidden_p_red=belief.hidden_p_red) if hallucinate else {}
    model = ManipulationPOMDP(table, task, range(table.n_hypotheses), PlannerConfig(), **kw)
    parts = model.initial_particles(120, np.random.default_rng(0))
    settings = {"horizon": 3, "width": 3, "n_particles": 120, "iterations": 4, "discount": 0.9, "seed": 5}
    a = PPGI(model, **settings).plan(parts)
    b = PPGI(BatchOnly(model), **settings).plan(parts)
    assert signature(a) == signature(b)
    assert a.value == b.value and a.action_values == b.action_values
    # observations on the edges are the model's bytes, as step_batch reports them
    obs = [o for layer in a.layers for n in layer for o in n.edges]
    assert obs and all(isinstance(o, bytes) and len(o) == 2 * model._obs_len for o in obs)


def test_budgeted_decision_replays_from_its_recorded_pass_count():
    pc, belief = pile()
    config = PlannerConfig(horizon=3, width=3, n_particles=100, iterations=10_000, time_budget_s=0.3)
    d = decide("pomdp-hallucination", belief, pc, [], "search", config=config, seed=7)
    assert d.info["stopped_by_budget"] and d.info["iterations"] < 10_000
    # the recorded passes, their share of particles and value repeats, as verify reads them
    replay = SolverReplay.from_info(json.loads(json.dumps(d.info)))
    assert replay is not None and replay.iterations == d.info["iterations"]
    again = decide("pomdp-hallucination", belief, pc, [], "search", config=config, seed=7,
                   solver_replay=replay)
    assert not again.info["stopped_by_budget"] and again.info["iterations"] == d.info["iterations"]
    assert again.info["pass_share"] == d.info["pass_share"]
    assert again.action == d.action and np.array_equal(again.values, d.values, equal_nan=True)
    assert again.value == d.value


def test_a_budgeted_plan_sized_to_fit_replays_only_with_its_recorded_share():
    """A plan whose passes used a share of the particles (sized to fit the budget) re-runs to the
    same values only when the replay uses that share too: what SolverReplay carries."""
    pc, belief = pile()
    config = PlannerConfig(horizon=3, width=3, n_particles=100, iterations=10_000, time_budget_s=0.3)
    d = decide("pomdp-hallucination", belief, pc, [], "search", config=config, seed=7)
    replay = SolverReplay.from_info(d.info)
    assert replay is not None
    sized = SolverReplay(replay.iterations, 0.5, replay.eval_repeats)
    a = decide("pomdp-hallucination", belief, pc, [], "search", config=config, seed=7, solver_replay=sized)
    b = decide("pomdp-hallucination", belief, pc, [], "search", config=config, seed=7, solver_replay=sized)
    assert a.info["pass_share"] == 0.5 and np.array_equal(a.values, b.values, equal_nan=True)
    assert SolverReplay.from_info({"iterations": 3}) == SolverReplay(3, 1.0, None)  # older recordings
    assert SolverReplay.from_info({}) is None


def test_a_restricted_action_set_plans_through_the_array_path_as_through_lists():
    """The model experiment's restricted view passes the array protocol on; its plans are the
    list path's, bit for bit (its action indices map monotonically onto the model's)."""
    from objcomp_replay.planning.manipulation.particles import RestrictedActions

    pc, belief = pile()
    table = build_hypothesis_table(pc, belief)
    model = ManipulationPOMDP(table, "search", range(table.n_hypotheses), PlannerConfig(),
                              hidden_prob=belief.hidden_prob, hidden_p_red=belief.hidden_p_red)
    view = RestrictedActions(model, [1, 3, 4])
    assert 2 < len(view.actions()) < len(model.actions())
    parts = model.initial_particles(100, np.random.default_rng(2))
    settings = {"horizon": 3, "width": 3, "n_particles": 100, "iterations": 4, "discount": 0.9, "seed": 8}
    a = PPGI(view, **settings).plan(parts)
    b = PPGI(BatchOnly(view), **settings).plan(parts)
    assert signature(a) == signature(b) and a.action_values == b.action_values
    assert all(n.action in view.actions() for layer in a.layers for n in layer)
