"""PPGI on the Tiger problem against its exact finite-horizon optimum.

The problem solved is the finite-horizon one (nothing after the last decision counts), so the
planner's generic estimate past the horizon is off (``rollout_depth=0``). The exact optimum is a dynamic programme over beliefs b = P(tiger left) written out here; the PPGI
policy graph is valued exactly the same way (following its edges, default edge for observations it
never sampled), so the comparison has no Monte Carlo noise on the reference side.
"""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.problems import Tiger, TigerConfig

CFG = TigerConfig()
ACTIONS = ("listen", "open-left", "open-right")


def outcomes(b: float, action: str) -> list[tuple[float, str, float]]:
    """(probability, observation, next belief) after ``action`` at belief b."""
    if action == "listen":
        acc = CFG.listen_accuracy
        p_left = b * acc + (1 - b) * (1 - acc)
        return [(p_left, "hear-left", b * acc / p_left),
                (1 - p_left, "hear-right", b * (1 - acc) / (1 - p_left))]
    return [(0.5, "hear-left", 0.5), (0.5, "hear-right", 0.5)]  # reset: noise, uniform belief


def reward(b: float, action: str) -> float:
    if action == "listen":
        return CFG.listen_reward
    p_tiger = b if action == "open-left" else 1 - b
    return p_tiger * CFG.wrong_door_reward + (1 - p_tiger) * CFG.right_door_reward


def optimal_value(b: float, h: int) -> float:
    if h == 0:
        return 0.0
    return max(q_value(b, a, h) for a in ACTIONS)


def q_value(b: float, action: str, h: int) -> float:
    return reward(b, action) + sum(p * optimal_value(b2, h - 1) for p, _, b2 in outcomes(b, action))


def graph_value(graph: PolicyGraph | None, b: float) -> float:
    if graph is None:
        return 0.0
    a = graph.action
    return reward(b, a) + sum(p * graph_value(graph.advance(o, use_default=True), b2)
                              for p, o, b2 in outcomes(b, a))


def test_exact_reference_matches_known_values():
    # Horizon 1: listening (-1) beats opening (-45); horizon 2: listen twice (-2).
    assert optimal_value(0.5, 1) == pytest.approx(-1.0)
    assert optimal_value(0.5, 2) == pytest.approx(-2.0)
    # Horizon 3: listen twice, open when both agree (agreement prob 0.745, then belief 0.9698).
    p_agree = 0.85 ** 2 + 0.15 ** 2
    b_agree = 0.85 ** 2 / p_agree
    v3 = -2 + p_agree * (b_agree * 10 + (1 - b_agree) * -100) + (1 - p_agree) * -1
    assert optimal_value(0.5, 3) == pytest.approx(v3)


@pytest.mark.parametrize("horizon", [2, 3, 4])
def test_ppgi_policy_within_few_percent_of_optimum(horizon):
    model = Tiger()
    n = 2000
    planner = PPGI(model, horizon=horizon, width=5, n_particles=n, iterations=20, seed=horizon,
                   rollout_depth=0)
    graph = planner.plan(model.initial_particles(n, np.random.default_rng(7)))
    opt = optimal_value(0.5, horizon)
    achieved = graph_value(graph, 0.5)
    assert achieved <= opt + 1e-9  # nothing beats the optimum: the evaluator is sound
    assert achieved >= opt - 0.05 * abs(opt), (horizon, achieved, opt)
    assert graph.action == "listen"


def test_action_values_match_exact_q_values():
    model = Tiger()
    n, h = 2000, 3
    graph = PPGI(model, horizon=h, width=5, n_particles=n, iterations=20, seed=1, rollout_depth=0).plan(
        model.initial_particles(n, np.random.default_rng(1)))
    av = graph.action_values
    assert set(av) == set(ACTIONS)
    assert max(av, key=av.get) == graph.action
    # Opening at the uniform belief: -45 now, then the optimal (h-1)-step continuation from the reset.
    # Tolerance: ~3 standard errors of a 2000-particle mean of +10/-100 outcomes.
    for a in ("open-left", "open-right"):
        assert av[a] == pytest.approx(q_value(0.5, a, h), abs=4.0)
    assert av["listen"] > av["open-left"] + 20


def test_confident_weighted_belief_opens_the_safe_door():
    model = Tiger()
    # Tiger almost surely left: opening the right door is worth ~+8.9 > listening.
    graph = PPGI(model, horizon=1, width=1, n_particles=1000, iterations=3, seed=0, rollout_depth=0).plan(
        ([0, 1], [0.99, 0.01]))
    assert graph.action == "open-right"
    assert graph.value == pytest.approx(0.99 * 10 + 0.01 * -100, abs=1.5)
